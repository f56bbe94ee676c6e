"""--u-max, --anti-windup, --singular-policy and --gains FILE on simulate and roa."""

import json

import pytest
from typer.testing import CliRunner

from hsmc import control, systems
from hsmc.cli import app
from hsmc.control.gains_file import save_gains

runner = CliRunner()


def said(result) -> str:
    """The output with rich's line wrapping undone."""
    return " ".join(result.output.split())


BOX = ["--box", "x1=-0.6:0.6", "--box", "x2=-0.5:0.5", "--box", "x3=-0.6:0.6"]


def test_simulate_saturated_with_and_without_anti_windup():
    args = ["simulate", "pendubot", "--switch", "sat:0.05", "--u-max", "2.6", "--t-final", "3"]
    without = runner.invoke(app, [*args, "--no-anti-windup", "--json"])
    assert without.exit_code == 1
    assert json.loads(without.stdout)["status"] == "diverged"
    # --u-max alone tells the law the limit: its anti-windup acts (docs/hardware.md)
    for extra in ([], ["--anti-windup"]):
        with_aw = runner.invoke(app, [*args, *extra, "--json"])
        assert with_aw.exit_code == 0, with_aw.output
        out = json.loads(with_aw.stdout)
        assert out["status"] == "converged" and out["max_abs_u"] <= 2.6 + 1e-12


def test_anti_windup_without_limit_is_bad_input():
    r = runner.invoke(app, ["simulate", "pendubot", "--anti-windup"])
    assert r.exit_code == 2 and "needs an actuator limit" in said(r)


def test_gains_file_drives_simulate_and_roa(tmp_path):
    ctrl = control.get("smc-smc", systems.get("pendubot"), switch="sat:0.05", k=3.0)
    path = str(save_gains(tmp_path / "g.json", ctrl))
    r = runner.invoke(app, ["simulate", "pendubot", "--gains", path, "--t-final", "2", "--json"])
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["controller"] == "smc-smc" and out["gains"]["k"] == 3.0
    # --param overrides the file
    r = runner.invoke(
        app, ["simulate", "pendubot", "--gains", path, "--param", "k=2", "--t-final", "1", "--json"]
    )
    assert json.loads(r.stdout)["gains"]["k"] == 2.0
    r = runner.invoke(
        app,
        ["roa", "pendubot", "--gains", path, "--samples", "40", *BOX, "--json", "--no-progress"],
    )
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["controller"] == "smc-smc" and out["switch"] == "sat:0.05"


def test_gains_file_for_another_system_or_controller_is_refused(tmp_path):
    path = str(save_gains(tmp_path / "g.json", control.get("pfl-smc", systems.get("furuta"))))
    r = runner.invoke(app, ["simulate", "pendubot", "--gains", path])
    assert r.exit_code == 2 and "is for system 'furuta'" in said(r)
    r = runner.invoke(app, ["simulate", "furuta", "--gains", path, "--controller", "smc-smc"])
    assert r.exit_code == 2 and "is for controller 'pfl-smc'" in said(r)
    bad = tmp_path / "bad.json"
    bad.write_text("[1, 2")
    r = runner.invoke(app, ["roa", "furuta", "--gains", str(bad), "--samples", "4", *BOX])
    assert r.exit_code == 2 and "not JSON" in said(r)


@pytest.mark.slow
def test_codegen_and_benchmark_take_a_gains_file(tmp_path):
    ctrl = control.get("smc-smc", systems.get("pendubot"), switch="sat:0.05", k=3.0)
    path = str(save_gains(tmp_path / "g.json", ctrl))
    r = runner.invoke(
        app,
        ["codegen", "pendubot", "--gains", path, "--out", str(tmp_path / "c"), "--no-check"]
        + ["--no-sketch", "--json"],
    )
    assert r.exit_code == 0, r.output
    out = json.loads(r.stdout)
    assert out["controller"] == "smc-smc" and out["gains"]["k"] == 3.0
    assert out["switch"] == "sat:0.05"
    r = runner.invoke(
        app,
        ["benchmark", "pendubot", "--controllers", "lqr", "--gains", path, "--quick"]
        + ["--no-progress", "--json"],
    )
    assert r.exit_code == 0, r.output
    assert list(json.loads(r.stdout)["controllers"]) == ["lqr", "smc-smc"]
