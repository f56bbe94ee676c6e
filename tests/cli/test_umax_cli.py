"""Issue 21.4 on the command line: one meaning of --u-max (the actuator's limit, told to the
law with its anti-windup acting) in simulate, roa and rate-sweep; roa --board; --velocity's
help names every estimator."""

import json

import pytest
from typer.testing import CliRunner

from hsmc import control, systems
from hsmc.analysis.roa import roa_sample
from hsmc.cli import app
from hsmc.cli import options as opts
from hsmc.sim.estimators import KINDS
from hsmc.sim.imperfections import Imperfections

runner = CliRunner()
WIDE = {"terminal_width": 400, "max_content_width": 400}
PENDUBOT = systems.get("pendubot")
BOX = ["--box", "x1=-0.6:0.6", "--box", "x2=-0.5:0.5", "--box", "x3=-0.6:0.6"]


def said(result) -> str:
    return " ".join(result.output.split())


def test_velocity_help_names_every_estimator():
    assert opts.ESTIMATORS == tuple(KINDS)
    for cmd in ("simulate", "rate-sweep"):
        text = " ".join(runner.invoke(app, [cmd, "--help"], **WIDE).stdout.split())
        assert "estimator of the rates x2, x4: " + " | ".join(KINDS) in text, cmd


def test_u_max_help_says_one_meaning():
    for cmd in ("simulate", "roa", "rate-sweep"):
        text = " ".join(runner.invoke(app, [cmd, "--help"], **WIDE).stdout.split())
        assert "the actuator's limit |u| <= U_MAX" in text and "the law is told it" in text
        assert "--no-anti-windup" in text, cmd


def test_simulate_u_max_tells_the_law():
    args = ["simulate", "pendubot", "--switch", "sat:0.05", "--u-max", "2.6", "--t-final", "1"]
    out = json.loads(runner.invoke(app, [*args, "--json"]).stdout)
    assert out["limit"] == {"actuator_u_max": 2.6, "law_u_max": 2.6, "anti_windup": True}
    assert out["imperfections"]["u_max"] == 2.6  # and the actuator saturates there
    r = runner.invoke(app, [*args, "--no-anti-windup", "--json"])
    out = json.loads(r.stdout)
    assert out["limit"] == {"actuator_u_max": 2.6, "law_u_max": None, "anti_windup": False}
    # a law without a limit of its own: the actuator alone (no refusal)
    r = runner.invoke(app, [*args[:2], "--controller", "lqr", *args[4:], "--json"])
    assert r.exit_code in (0, 1), r.output
    assert json.loads(r.stdout)["limit"]["law_u_max"] is None


def test_a_board_limit_with_a_law_without_one():
    # lqr has no limit of its own: the board's actuator alone saturates (once refused, exit 2)
    args = ["simulate", "pendubot", "--controller", "lqr", "--board", "pendubot-2048"]
    r = runner.invoke(app, [*args, "--t-final", "3", "--json"])
    assert r.exit_code in (0, 1), r.output
    out = json.loads(r.stdout)
    assert out["limit"] == {"actuator_u_max": 3.0, "law_u_max": None, "anti_windup": False}
    assert out["max_abs_u"] <= 3.0 + 1e-12


def test_rate_sweep_u_max_tells_the_law():
    args = ["rate-sweep", "pendubot", "--switch", "sat:0.05", "--rates", "1000"]
    args += ["--u-max", "2.6", "--t-final", "3", "--json"]
    told = json.loads(runner.invoke(app, args).stdout)
    assert told["limit"] == {"actuator_u_max": 2.6, "law_u_max": 2.6, "anti_windup": True}
    untold = json.loads(runner.invoke(app, [*args, "--no-anti-windup"]).stdout)
    assert untold["limit"]["law_u_max"] is None
    # as simulate (tests/cli/test_limits_cli.py): the law that knows converges, the other not
    assert told["rows"][0]["status"] == "converged"
    assert untold["rows"][0]["status"] == "diverged"


def test_roa_u_max_tells_the_law():
    args = ["roa", "pendubot", "--samples", "40", *BOX, "--u-max", "2.6", "--json"]
    r = runner.invoke(app, [*args, "--no-progress"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["u_max"] == 2.6 and out["anti_windup"] and out["actuator_u_max"] == 2.6
    # the same sample from the library, the law built with the limit and its anti-windup
    ctrl = control.get("pfl-smc", PENDUBOT, switch="sat:0.05", u_max=2.6, anti_windup=True)
    box = {"x1": (-0.6, 0.6), "x2": (-0.5, 0.5), "x3": (-0.6, 0.6)}
    ref = roa_sample(PENDUBOT, ctrl, box, 40, 0, imperfections=Imperfections(u_max=2.6))
    assert out["counts"] == ref["counts"]
    r = runner.invoke(app, [*args, "--no-anti-windup", "--no-progress"])
    out = json.loads(r.stdout)
    assert out["u_max"] is None and not out["anti_windup"] and out["actuator_u_max"] == 2.6


def test_anti_windup_without_a_limit_is_refused():
    for cmd in (["roa", "pendubot", "--samples", "4", *BOX], ["rate-sweep", "pendubot"]):
        r = runner.invoke(app, [*cmd, "--anti-windup"])
        assert r.exit_code == 2 and "--anti-windup needs an actuator limit" in said(r), cmd


def test_roa_board_equals_the_library():
    box = ["--box", "x1=-0.1:0.1", "--box", "x2=-0.3:0.3", "--box", "x3=-0.1:0.1"]
    r = runner.invoke(
        app,
        ["roa", "pendubot", "--board", "pendubot-2048", "--samples", "8", "--seed", "3", *box]
        + ["--json", "--no-progress"],
    )
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["board"]["name"] == "pendubot-2048" and out["control_period"] == 1e-3
    assert out["u_max"] == 3.0 and out["anti_windup"]  # the law told the board's limit
    assert out["band"]["x1"] == pytest.approx(3 * 2 * 3.141592653589793 / 2048)
    # tests/analysis/test_roa_board.py: each case of this equals simulate(board=...)
    ctrl = control.get("pfl-smc", PENDUBOT, switch="sat:0.05", u_max=3.0, anti_windup=True)
    ref = roa_sample(
        PENDUBOT,
        ctrl,
        {"x1": (-0.1, 0.1), "x2": (-0.3, 0.3), "x3": (-0.1, 0.1)},
        8,
        3,
        board="pendubot-2048",
    )
    assert out["counts"] == ref["counts"] and ref["counts"]["converged"] >= 1


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--u-max", "2"], "give --u-max in the board file instead"),
        (["--control-period", "0.002"], "give --control-period in the board file instead"),
        (["--t-final", "1"], "shorter than the board's band window"),
    ],
)
def test_roa_board_refuses_what_it_sets(extra, match):
    r = runner.invoke(
        app,
        ["roa", "pendubot", "--board", "pendubot-2048", "--samples", "4", *BOX, *extra],
    )
    assert r.exit_code == 2 and match in said(r), r.output


def test_roa_bad_board():
    r = runner.invoke(app, ["roa", "pendubot", "--board", "nope", "--samples", "4", *BOX])
    assert r.exit_code == 2 and "neither a preset" in said(r)


def test_simulate_from_reruns_the_limit_as_it_ran(tmp_path):
    args = ["simulate", "pendubot", "--switch", "sat:0.05", "--u-max", "2.6", "--t-final", "1"]
    for extra, law in (([], 2.6), (["--no-anti-windup"], None)):
        first = runner.invoke(app, [*args, *extra, "--json"])
        path = tmp_path / "run.json"
        path.write_text(first.stdout)
        again = json.loads(runner.invoke(app, ["simulate", "--from", str(path), "--json"]).stdout)
        assert again["limit"]["law_u_max"] == law
        assert again["final_state"] == json.loads(first.stdout)["final_state"]


TUNE_SMALL = ["--budget", "4", "--samples", "10", "--fresh-samples", "10", "--popsize", "4"]
#: Each command with a limit of 2.6 N m, run short, and where its --json says what the law
#: was told: ``(actuator's limit, law's u_max, anti-windup)``.
FIVE = {
    "simulate": (["simulate", "pendubot", "--switch", "sat:0.05", "--t-final", "0.2"], "limit"),
    "roa": (["roa", "pendubot", "--samples", "4", *BOX, "--t-final", "0.2"], None),
    "rate-sweep": (
        ["rate-sweep", "pendubot", "--rates", "1000", "--t-final", "0.2", "--tail", "0.1"],
        "limit",
    ),
    "tune": (["tune", "pendubot", *TUNE_SMALL, "--t-final", "0.2"], "limit"),
    "codegen": (["codegen", "pendubot", "--no-check", "--no-sketch"], "limit"),
}


def _told(name, args, tmp_path, extra):
    args = [*args, "--u-max", "2.6", *extra, "--json"]
    if name == "codegen":
        args += ["--out", str(tmp_path / f"c{len(extra)}")]
    if name in ("roa", "tune"):
        args.append("--no-progress")
    r = runner.invoke(app, args)
    assert r.exit_code in (0, 1), (name, r.output)
    out = json.loads(r.stdout)
    if FIVE[name][1] is None:  # roa: beside the law's own options
        return out["actuator_u_max"], out["u_max"], out["anti_windup"]
    lim = out[FIVE[name][1]]
    return lim["actuator_u_max"], lim["law_u_max"], lim["anti_windup"]


@pytest.mark.parametrize("name", list(FIVE))
def test_u_max_is_told_to_the_law_in_every_command(name, tmp_path):
    """--u-max 2.6 in each of the five commands: the actuator's limit told to the law (its
    anti-windup on); --no-anti-windup keeps it from the law, the actuator still at 2.6."""
    args = FIVE[name][0]
    assert _told(name, args, tmp_path, []) == (2.6, 2.6, True)
    assert _told(name, args, tmp_path, ["--no-anti-windup"]) == (2.6, None, False)
    text = " ".join(runner.invoke(app, [args[0], "--help"], **WIDE).stdout.split())
    assert "the actuator's limit |u| <= U_MAX" in text and "the law is told it" in text
    assert "--no-anti-windup" in text
    if name == "codegen":  # the C itself: the law's conditioning of zeta, and the clamp
        told, untold = ((tmp_path / d / "hsmc_controller.c").read_text() for d in ("c0", "c1"))
        assert "zeta = zeta + " in told and "/* anti-windup */" in told
        assert "/* anti-windup */" not in untold and "no anti-windup" in untold
        for d in ("c0", "c1"):
            assert "#define HSMC_U_MAX 2.6" in (tmp_path / d / "hsmc_controller.h").read_text()


def test_tune_and_codegen_take_a_board_limit_as_simulate_does(tmp_path):
    """A board's u_max (pendubot-2048: 3 N m) is told to the law in tune and codegen as in
    simulate --board; --no-anti-windup keeps it from the law; --u-max beside it is refused."""
    board = ["--board", "pendubot-2048"]
    tune = ["tune", "pendubot", *board, *TUNE_SMALL, "--t-final", "1", "--json", "--no-progress"]
    code = ["codegen", "pendubot", *board, "--no-check", "--json"]
    for extra, law in (([], (3.0, True)), (["--no-anti-windup"], (None, False))):
        out = json.loads(runner.invoke(app, [*tune, *extra]).stdout)
        assert (out["limit"]["law_u_max"], out["limit"]["anti_windup"]) == law
        assert (out["options"]["u_max"], out["options"]["anti_windup"]) == law
        r = runner.invoke(app, [*code, *extra, "--out", str(tmp_path / f"b{len(extra)}")])
        assert r.exit_code == 0, r.output
        out = json.loads(r.stdout[r.stdout.index("{") :])
        assert out["limit"] == {"actuator_u_max": 3.0, "law_u_max": law[0], "anti_windup": law[1]}
    for cmd in (tune, code):
        r = runner.invoke(app, [*cmd, "--u-max", "2", "--out", str(tmp_path / "x")])
        assert r.exit_code == 2 and "--u-max" in said(r), r.output


@pytest.mark.parametrize("extra", [["--fixed"], ["--target", "atmega2560"]])
def test_codegen_fixed_tells_the_law_its_limit_as_the_other_commands(extra, tmp_path):
    """--fixed (also the default of --target atmega2560) has the fixed-point anti-windup: the
    limit is told to the law as everywhere (zeta corrected in the C); --no-anti-windup gives
    the law the C clamps after."""
    args = ["codegen", "pendubot", *extra, "--u-max", "3", "--no-check", "--no-sketch", "--json"]
    for told, more, name in ((True, [], "a"), (False, ["--no-anti-windup"], "b")):
        r = runner.invoke(app, [*args, *more, "--out", str(tmp_path / name)])
        assert r.exit_code == 0, r.output
        out = json.loads(r.stdout[r.stdout.index("{") :])
        assert out["precision"] == "fixed"
        assert out["limit"] == {
            "actuator_u_max": 3.0,
            "law_u_max": 3.0 if told else None,
            "anti_windup": told,
        }
        c = (tmp_path / name / "hsmc_controller.c").read_text()
        assert ("anti-windup" in c) is told, c[:200]
        assert "#define HSMC_U_MAX 3.0" in (tmp_path / name / "hsmc_controller.h").read_text()


def test_anti_windup_without_a_limit_is_refused_in_tune_and_codegen(tmp_path):
    for cmd in (["tune", "pendubot"], ["codegen", "pendubot", "--out", str(tmp_path)]):
        r = runner.invoke(app, [*cmd, "--anti-windup"])
        assert r.exit_code == 2 and "--anti-windup needs an actuator limit" in said(r), cmd
