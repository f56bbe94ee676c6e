"""Issue 14.5, rerun: help lists every accepted name and unit, results rerun from their
JSON, defaults never make a valid choice fail, output for pipes is not wrapped."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest
from typer.testing import CliRunner

from hsmc.cli import app
from hsmc.cli import options as opts

runner = CliRunner()
# help text on one line per option: names are not cut at hyphens
WIDE = {"terminal_width": 400, "max_content_width": 400}


def one_line(text: str) -> str:
    return " ".join(text.split())


def test_names_in_help_are_the_registries():
    """options.py writes the names out (no heavy imports for --help): they must match."""
    from hsmc import control, systems
    from hsmc.sim.disturbance import NAMED

    assert list(opts.CONTROLLERS) == control.names()
    assert list(opts.SYSTEMS) == systems.names()
    assert {k: tuple(v.parameters) for k, v in NAMED.items()} == opts.DISTURBANCES
    switched = [n for n in control.names() if control.REGISTRY[n].uses_switch]
    assert list(opts.SWITCHED_CONTROLLERS) == switched


def test_help_lists_names_and_units():
    text = one_line(runner.invoke(app, ["simulate", "--help"], **WIDE).stdout)
    for name in (*opts.CONTROLLERS, "sgn | sat:EPS | tanh:EPS", *opts.DISTURBANCES):
        assert name in text
    for unit in ("horizon [s]", "[controller samples]", "time constant [s]", "[rad, rad/s"):
        assert unit in text
    assert "--x0 X1 X2 X3 X4" in text and "separated by spaces" in text
    for cmd in ("roa", "sweep", "rate-sweep", "animate"):
        assert "classic-hsmc" in runner.invoke(app, [cmd, "--help"], **WIDE).stdout


def test_help_imports_neither_numba_nor_sympy():
    code = (
        "import sys; from hsmc.cli import app\n"
        "try: app(['--help'])\n"
        "except SystemExit: pass\n"
        "heavy = [m for m in ('numba', 'sympy', 'scipy', 'matplotlib', 'control', 'dask', "
        "'xarray', 'zarr') if m in sys.modules]\n"
        "print('HEAVY', heavy)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert "HEAVY []" in out.stdout, out.stdout + out.stderr


def test_result_json_reruns_with_from(tmp_path):
    args = ["simulate", "pendubot", "--controller", "smc-smc", "--x0", "0.3", "0.1", "-0.4",
            "0.1", "--t-final", "0.5", "--dt", "1e-3", "--switch", "sat:0.05",
            "--disturbance", "paper-sin:amplitude=0.5", "--param", "k=3", "--json"]  # fmt: skip
    first = runner.invoke(app, args)
    assert first.exit_code == 0, first.output
    result = json.loads(first.stdout)
    inputs = result["inputs"]
    assert inputs["x0"] == [0.3, 0.1, -0.4, 0.1] and inputs["dt"] == 1e-3
    assert inputs["switch"] == "sat:0.05" and inputs["param"] == {"k": 3.0}
    path = tmp_path / "r.json"
    path.write_text(first.stdout)
    again = runner.invoke(app, ["simulate", "--from", str(path), "--json"])
    assert again.exit_code == 0, again.output
    rerun = json.loads(again.stdout)
    assert rerun["final_state"] == result["final_state"]
    assert rerun["inputs"] == inputs
    # an option on the command line overrides the file
    longer = json.loads(
        runner.invoke(app, ["simulate", "--from", str(path), "--t-final", "1", "--json"]).stdout
    )
    assert longer["inputs"]["t_final"] == 1.0 and longer["t_end"] == pytest.approx(1.0)


def test_from_refuses_what_is_not_a_result(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text("__import__('os')")
    res = runner.invoke(app, ["simulate", "--from", str(bad)])
    assert res.exit_code == 2 and "is not JSON" in res.stderr
    bad.write_text(json.dumps({"inputs": {"evil": 1}}))
    res = runner.invoke(app, ["simulate", "--from", str(bad)])
    assert res.exit_code == 2 and "unknown inputs ['evil']" in res.stderr


def test_default_switch_does_not_fail_lqr():
    res = runner.invoke(
        app,
        ["roa", "pendubot", "--controller", "lqr", "--grid", "x1=-0.05:0.05:2 x3=-0.05:0.05:2",
         "--t-final", "0.5", "--json", "--no-progress"],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    assert sum(json.loads(res.stdout)["counts"].values()) == 4
    res = runner.invoke(app, ["simulate", "pendubot", "--controller", "lqr", "--t-final", "0.2"])
    assert res.exit_code in (0, 1), res.output  # a verdict, not a refusal of the default


def test_wrote_messages_and_unwrapped_output(tmp_path):
    plot = tmp_path / "run.png"
    res = runner.invoke(app, ["simulate", "pendubot", "--t-final", "0.2", "--plot", str(plot)])
    assert res.exit_code == 0 and plot.exists()
    assert f"wrote {plot} (plot)" in res.stdout
    first = res.stdout.splitlines()[0]
    assert len(first) > 80 and first.endswith(")")  # the whole status line, not cut at 80
    res = runner.invoke(
        app,
        ["simulate", "pendubot", "--t-final", "0.2", "--plot", str(plot), "--json", "--overwrite"],
    )  # the plot of the first run is there: replaced only with --overwrite
    json.loads(res.stdout)  # stdout stays one JSON object
    assert f"wrote {plot}" in res.stderr
