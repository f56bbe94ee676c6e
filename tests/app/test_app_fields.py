"""The tuning page's logic without a browser: fields -> library objects, the per-field
messages (the library's own), the plotted envelope, the singular lines, the exports."""

import dataclasses

import numpy as np
import pytest
from typer.testing import CliRunner

from hsmc import control, design, sim, systems
from hsmc.app import export, fields, results
from hsmc.cli import app as cli
from hsmc.control.gains_file import load_gains
from hsmc.sim import disturbance as disturbances
from hsmc.sim import imperfections
from hsmc.sim.simulate import steps

BASE = fields.defaults("pendubot", "pfl-smc")


def message(fn):
    with pytest.raises(ValueError) as e:
        fn()
    return str(e.value)


def errors(**changes):
    with pytest.raises(fields.Invalid) as e:
        fields.build(dataclasses.replace(BASE, **changes))
    return e.value.errors


def test_default_fields_place_the_inner_loop_and_keep_the_paper_outer_loop():
    setup = fields.build(BASE)
    plant = systems.get("pendubot")
    placed = [p for p in design.place(plant, [-7, -8, -9]) if p.positive][0]
    assert setup.inner == pytest.approx((placed.alpha, placed.c1, placed.c2), rel=1e-12)
    paper = control.get("pfl-smc", plant)
    for k in ("k", "eta", "k1", "k2"):
        assert setup.controller.gains[k] == paper.gains[k]
    assert str(setup.controller.switch) == "sat:0.05"
    assert setup.x0.tolist() == list(control.paper_x0("pendubot", "pfl-smc"))
    assert setup.options["imperfections"] is None  # nothing asked: the ideal loop


def test_bad_fields_get_the_library_messages():
    plant = systems.get("pendubot")
    want = {
        "gain:k": message(lambda: control.get("pfl-smc", plant, k=-1.0)),
        "eps": message(lambda: control.Switch.parse("sat:0")),
        "noise": message(lambda: imperfections.from_options(noise="1,2")),
        "t_final": message(lambda: steps(0.33, 0.1)),
        "disturbance_params": message(lambda: disturbances.parse("paper-sin:amp=3")),
    }
    got = errors(
        gains={**BASE.gains, "k": "-1"},
        eps="0",
        noise="1,2",
        t_final="0.33",
        dt="0.1",
        disturbance="paper-sin",
        disturbance_params="amp=3",
    )
    assert got == want  # every bad field at once, each with its own message


def test_the_cli_prints_the_same_message_as_the_page():
    page = errors(gains={**BASE.gains, "k": "-1"})["gain:k"]
    out = CliRunner().invoke(cli, ["simulate", "pendubot", "--param", "k=-1"])
    assert out.exit_code == 2
    assert page in " ".join(out.output.split())


@pytest.mark.parametrize(
    ("changes", "key", "words"),
    [
        (dict(gains={**BASE.gains, "k": "abc"}), "gain:k", "'abc' is not a number"),
        (dict(x0=("0.4", "nan", "0", "0")), "x0:1", "must be finite"),
        # the CLI's (hsmc design --poles 7 -8 -9) message, not a search for a placement
        (dict(poles=(7.0, -8.0, -9.0)), "poles", "must have negative real parts ((10)"),
        # sized before the run allocates its delay line (a crash once: MemoryError)
        (dict(delay="1e9"), "delay", "in [0, 1,000,000], got 1,000,000,000"),
        (dict(delay="200000"), "delay", "delay = 200000 samples is longer than the run"),
        (dict(mu2="-1"), "mu2", ">= 0"),
        (dict(delay="1.5"), "delay", "whole number"),
        (dict(singular_policy="bound:5"), "singular_policy", "the band must be below"),
        (dict(singular_policy="always"), "singular_policy", "unknown singular policy"),
        (dict(u_max="-3"), "u_max", "u_max must be a positive finite number, got -3.0"),
        (dict(tau="-1"), "tau", "tau must be a finite number of seconds >= 0"),
        (dict(counts_per_rev="0"), "counts_per_rev", "counts_per_rev must be a whole number"),
        (
            dict(inner="alpha, c1, c2", gains={**BASE.gains, "alpha": "-0.2"}),
            "gain:alpha",
            "gain alpha must be > 0",
        ),  # fmt: skip
    ],
)
def test_each_bad_field_is_named(changes, key, words):
    got = errors(**changes)
    assert list(got) == [key]
    assert words in got[key]


def test_poles_with_no_positive_placement_list_the_real_solutions():
    plant = systems.get("crane")  # stable poles, but no placement with alpha, c1, c2 > 0
    found = design.place(plant, [-7.0, -8.0, -9.0])
    assert found and not any(p.positive for p in found)
    text = errors(system="crane", poles=(-7.0, -8.0, -9.0))["poles"]
    for p in found:
        assert f"alpha={p.alpha:.6g}" in text


def test_envelope_keeps_the_extremes_of_a_chattering_signal():
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 10.0, 100_001)
    y = np.sin(t) + 0.05 * np.sign(rng.standard_normal(t.size))  # chattering around sin
    tt, yy = results.envelope(t, y, 4000)
    assert len(tt) <= 4000 and np.all(np.diff(tt) >= 0)
    assert yy.max() == y.max() and yy.min() == y.min()
    k = int(np.ceil(t.size / 1999))  # bucket width: each bucket's min and max are kept
    for b in (0, 777, t.size // k - 1, t.size // k):
        seg = y[b * k : (b + 1) * k]
        sel = yy[(tt >= t[b * k]) & (tt <= t[min((b + 1) * k, t.size) - 1])]
        assert seg.max() in sel and seg.min() in sel
    tt, yy = results.envelope(t[:12_345], y[:12_345], 100)
    assert len(tt) <= 100 and yy.max() == y[:12_345].max()
    short = np.arange(10.0)
    assert results.envelope(short, short)[1].tolist() == short.tolist()


def test_singular_lines_lie_on_the_singular_set():
    plant = systems.get("pendubot")
    alpha = fields.build(BASE).inner[0]
    lines = results.singular_lines(plant, alpha, 1.5)
    xs, ys = np.concatenate(lines["den"][0]), np.concatenate(lines["den"][1])
    assert xs.size > 100
    pts = np.stack([xs, np.zeros_like(xs), ys, np.zeros_like(xs)], -1)
    _, _, g1, g2 = plant.affine(pts)  # independent of the contour tracing
    scale = np.abs(alpha * g2).max()
    assert np.abs(alpha * g2 + g1).max() < 2e-3 * scale
    # the nearest point the design tools find (Newton on the set) is on the traced line
    near = design.nearest_singular(plant, alpha, [0.4, 0.2, -0.55, 0.2])[0]
    d = np.hypot(xs - near.point[0], ys - near.point[1]).min()
    assert d < 0.01
    assert lines["g1"] == ([], [])  # the pendubot's g1 does not vanish in view


def test_gains_file_rebuilds_the_same_controller(tmp_path):
    setup = fields.build(
        dataclasses.replace(BASE, poles=(-5.0, -6.0, -7.5), eps="0.02", u_max="3",
                            anti_windup=True, singular_policy="bound:0.05")
    )  # fmt: skip
    path = tmp_path / "gains.json"
    path.write_text(export.gains_json(setup.controller))
    system, name, switch, gains = load_gains(path)
    assert (system, name, switch) == ("pendubot", "pfl-smc", "sat:0.02")
    assert gains["u_max"] == 3.0 and gains["anti_windup"] is True
    again = control.get(name, systems.get(system), switch=switch, **gains)
    np.testing.assert_array_equal(again.gains_vector, setup.controller.gains_vector)


def test_the_anti_windup_is_on_whenever_a_limit_is_given():
    """As the CLI's --u-max (cli.setup.law_limit): on by default, a limit given is told to
    the law with its anti-windup; off, the actuator alone saturates; without a limit the
    box has nothing to act on (no error, the law has no limit)."""
    from hsmc.cli.setup import law_limit

    assert fields.Fields().anti_windup is True and BASE.anti_windup is True
    assert not fields.limit_given(BASE) and fields.build(BASE).controller.u_max is None
    for on in (True, False):
        setup = fields.build(dataclasses.replace(BASE, u_max="2.6", anti_windup=on))
        assert fields.limit_given(dataclasses.replace(BASE, u_max="2.6"))
        want = law_limit(2.6, on)  # what simulate --u-max 2.6 [--no-anti-windup] builds
        assert (setup.controller.u_max, setup.controller.anti_windup) == (
            want["u_max"],
            want["anti_windup"],
        )
        assert setup.options["imperfections"].u_max == 2.6  # the actuator saturates either way
        ref = control.get(
            "pfl-smc", systems.get("pendubot"), switch="sat:0.05", **want,
            **{k: setup.controller.gains[k] for k in control.REGISTRY["pfl-smc"].parameters},
        )  # fmt: skip
        np.testing.assert_array_equal(ref.gains_vector, setup.controller.gains_vector)
    # a board's limit the same (simulate --board [--no-anti-windup]); a board without one
    on = fields.build(dataclasses.replace(BASE, board="pendubot-2048"))
    off = fields.build(dataclasses.replace(BASE, board="pendubot-2048", anti_windup=False))
    assert (on.controller.u_max, on.controller.anti_windup) == (3.0, True)
    assert (off.controller.u_max, off.controller.anti_windup) == (None, False)
    assert off.options["board"].u_max == 3.0  # its actuator still saturates at 3 N m
    assert fields.limit_given(dataclasses.replace(BASE, board="pendubot-2048"))
    assert not fields.limit_given(dataclasses.replace(BASE, board="ideal"))
    assert fields.build(dataclasses.replace(BASE, board="ideal")).controller.u_max is None


def test_figures_png_is_a_png():
    setup = fields.build(dataclasses.replace(BASE, t_final="1"))
    png = export.figures_png(setup, results.evaluate(setup), dpi=40)
    assert png[:8] == b"\x89PNG\r\n\x1a\n"


def test_app_command_rejects_bad_options(tmp_path):
    out = CliRunner().invoke(cli, ["app", "--port", "70000"])
    assert out.exit_code == 2 and "70000" in out.output
    out = CliRunner().invoke(cli, ["app", "--screenshot", str(tmp_path / "page.jpg")])
    assert out.exit_code == 2 and ".png" in out.output
    (tmp_path / "page.png").write_bytes(b"mine")
    out = CliRunner().invoke(cli, ["app", "--screenshot", str(tmp_path / "page.png")])
    assert out.exit_code == 2 and "does not overwrite" in out.output
    assert (tmp_path / "page.png").read_bytes() == b"mine"


def test_a_board_sets_the_pipeline_rate_and_the_laws_limit():
    """``board``: the record in the options, no imperfections, the law told its limit with
    the anti-windup (``hsmc simulate --board``); a field the board sets is refused on
    ``board``, as an unknown board."""
    setup = fields.build(dataclasses.replace(fields.defaults(), board="pendubot-2048"))
    rec = setup.options["board"]
    assert rec.name == "pendubot-2048" and setup.options["imperfections"] is None
    assert setup.controller.options["u_max"] == 3.0 and setup.controller.options["anti_windup"]
    assert (
        fields.build(
            dataclasses.replace(
                fields.defaults("quadrotor-stand"), board="stand-imu", inner="alpha, c1, c2"
            )
        )
        .options["board"]
        .delay_s
        == 0.002
    )
    assert (
        fields.build(dataclasses.replace(fields.defaults(), board="pendubot-2048", seed="5"))
        .options["board"]
        .seed
        == 5
    )
    for changes, words in (
        (
            dict(board="pendubot-2048", counts_per_rev="4096", tau="0.01"),
            "clear counts_per_rev, tau",
        ),
        (dict(board="pendubot-2048", control_period="2e-3"), "clear control_period"),
        (dict(board="no-such"), "neither a preset"),
        (dict(board="pendubot-2048", dt="3e-4"), "whole multiple"),
    ):
        with pytest.raises(fields.Invalid) as err:
            fields.build(dataclasses.replace(fields.defaults(), **changes))
        assert words in err.value.errors["board" if "dt" not in changes else "dt"], changes


def test_the_pages_board_run_is_hsmc_simulate_board():
    """The page's pendubot-2048 run and ``hsmc simulate --board pendubot-2048`` with the same
    gains and switch: the same status, reason, band and final state."""
    import json

    f = dataclasses.replace(fields.defaults(), board="pendubot-2048", t_final="3")
    setup = fields.build(f)
    traj = results.run(setup)
    g = setup.controller.gains
    args = ["simulate", "pendubot", "--board", "pendubot-2048", "--switch", "sat:0.05",
            "--t-final", "3", "--json"]  # fmt: skip
    for k in ("alpha", "c1", "c2"):
        args += ["--param", f"{k}={g[k]!r}"]
    out = CliRunner().invoke(cli, args)
    assert out.exit_code == 0, out.output
    d = json.loads(out.stdout)
    assert (d["status"], d["reason"]) == (traj.status, traj.reason)
    assert d["band"] == traj.info["band"]
    np.testing.assert_allclose(d["final_state"], traj.x[-1], rtol=0, atol=1e-12)


def test_roa_map_runs_the_boards_pipeline():
    """The page's ROA map with a board: each cell the library's run of the board's pipeline
    at its rate (``imperfections``, ``control_period``), not the ideal loop's."""
    f = dataclasses.replace(fields.defaults(), board="pendubot-2048", t_final="2")
    setup = fields.build(f)
    rec = setup.options["board"]
    ds = results.roa_map(setup, 0.3, 2)
    names = {v: k for k, v in sim.STATUS_NAMES.items()}
    ideal_ends = []
    for i, x1 in enumerate((-0.3, 0.3)):
        for j, x3 in enumerate((-0.3, 0.3)):
            x0 = [x1, setup.x0[1], x3, setup.x0[3]]
            kw = dict(t_final=2.0, dt=1e-4, stop_on_converge=True)
            pipeline = dict(imperfections=rec.imperfections(), control_period=rec.period)
            run = sim.simulate(setup.system, setup.controller, x0, **kw, **pipeline)
            assert ds["status"].values[i, j] == names[run.status], (x1, x3)
            assert ds["t_end"].values[i, j] == pytest.approx(run.t[-1], abs=1e-9)
            ideal_ends.append(sim.simulate(setup.system, setup.controller, x0, **kw).t[-1])
    assert not np.allclose(ds["t_end"].values.ravel(), ideal_ends)  # the board ran
