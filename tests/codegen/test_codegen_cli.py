"""``hsmc codegen``, ``hsmc rate-sweep`` and the imperfection options of ``hsmc simulate``."""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from hsmc import codegen, control, systems
from hsmc.cli import app
from hsmc.sim import simulate
from hsmc.sim.hardware import Imperfections

runner = CliRunner()


def run_json(*args):
    result = runner.invoke(app, [*args, "--json"])
    return result, (json.loads(result.stdout) if result.exit_code == 0 else None)


def test_codegen_writes_compiles_and_bakes_the_gains(tmp_path):
    out = tmp_path / "stand"
    result, info = run_json(
        "codegen",
        "quadrotor-stand",
        "--out",
        str(out),
        "--float",
        "--rate",
        "250",
        "--param",
        "eta=1.5",
    )
    assert result.exit_code == 0, result.output
    assert info["precision"] == "float" and info["gains"]["eta"] == 1.5
    assert sorted(p.name for p in out.iterdir()) == [
        "hsmc_controller.c",
        "hsmc_controller.h",
        "libhsmc_controller.so",
        "stand.ino",
    ]
    src = (out / "hsmc_controller.c").read_text()
    assert "gain_eta = 1.5F" in src  # recorded; folded into the expressions
    assert "#define HSMC_RATE_HZ 250.0F" in (out / "hsmc_controller.h").read_text()
    # the compiled library is the controller with that gain
    c = codegen.CController(out / "libhsmc_controller.so", "float")
    ctrl = control.get("pfl-smc", systems.get("quadrotor-stand"), eta=1.5)
    z = [0.1, -0.2, 0.05, 0.3, 0.08, -0.1]
    assert c.eval(z[:4], z[4], z[5])[0] == pytest.approx(ctrl(0.0, z)[0], rel=1e-5)
    assert ctrl(0.0, z)[0] != pytest.approx(
        control.get("pfl-smc", systems.get("quadrotor-stand"))(0.0, z)[0], rel=1e-3
    )


def test_codegen_reports_operations_and_warns_or_refuses_over_half_the_period(tmp_path):
    from hsmc.codegen import avr

    result, info = run_json("codegen", "pendubot", "--out", str(tmp_path / "a"), "--float")
    assert result.exit_code == 0, result.output
    ops = info["operations"]
    assert ops["sincos"] == 2 and ops["div"] == 1 and ops["mul"] > 10
    if avr.available() is not None:
        pytest.skip(avr.available())
    args = ["codegen", "pendubot", "--float", "--target", "atmega2560", "--rate"]
    result, info = run_json(*args, "100", "--out", str(tmp_path / "b"))
    assert result.exit_code == 0, result.output
    cyc = info["cycles_per_step"]["max"]
    assert info["period_fraction"] == pytest.approx(cyc / 16e6 * 100)
    # a rate at which one step takes more than half the period: warned, refused under --strict
    fast = 16e6 / cyc * 1.5
    result = runner.invoke(app, [*args, f"{fast:.0f}", "--out", str(tmp_path / "c")])
    assert result.exit_code == 0 and "more than half" in result.output
    result = runner.invoke(app, [*args, f"{fast:.0f}", "--strict", "--out", str(tmp_path / "d")])
    assert result.exit_code == 1 and "more than half" in result.output


def test_codegen_fixed_is_the_default_for_the_board_and_states_its_bounds(tmp_path):
    """--target atmega2560 without a precision flag writes the fixed-point law, the --json
    summary carries its derived bounds; what --fixed cannot bound (a tanh switch) exits 2
    saying why, and falls back to --float when no precision was asked."""
    out = tmp_path / "a"
    result, info = run_json("codegen", "pendubot", "--target", "atmega2560", "--out", str(out))
    assert result.exit_code == 0, result.output
    assert info["precision"] == "fixed" and "hsmc_mulhi" in (out / "hsmc_controller.c").read_text()
    b = info["fixed_bounds"]
    assert 0 < b["u0"] < b["u"] and b["zeta_num"] > 0 and len(b["dead_band"]) == 1
    if info["cycles_per_step"] is not None:  # simavr present: the target
        assert info["cycles_per_step"]["max"] <= 8_000
    result, info = run_json("codegen", "pendubot", "--float", "--out", str(tmp_path / "b"))
    assert info["precision"] == "float" and info["fixed_bounds"] is None
    # the Furuta law too (its cos x1 divisor bounded by the accepted range of x1)
    args = ["codegen", "furuta", "--controller", "smc-smc", "--fixed"]
    result, info = run_json(*args, "--out", str(tmp_path / "f"))
    assert result.exit_code == 0 and info["precision"] == "fixed", result.output
    result = runner.invoke(
        app, ["codegen", "pendubot", "--switch", "tanh:0.05", "--fixed", "--out", str(tmp_path)]
    )
    assert result.exit_code == 2 and "sgn and sat switches" in result.output
    # without --fixed, the board's default falls back to soft float for it, and says so
    args = ["codegen", "pendubot", "--switch", "tanh:0.05", "--target", "atmega2560"]
    result, info = run_json(*args, "--out", str(tmp_path / "c"))
    assert result.exit_code == 0 and info["precision"] == "float" and info["fixed_bounds"] is None
    assert "generating --float instead" in result.output


def test_codegen_rejects_bad_input(tmp_path):
    for args, word in [
        (["--controller", "lqr"], "pfl-smc or smc-smc"),
        (["--rate", "0"], "--rate"),
        (["--param", "k1=-3"], "k1"),
        (["--target", "esp32"], "--target"),
        (["--u-max", "0"], "--u-max"),
    ]:
        result = runner.invoke(app, ["codegen", "pendubot", "--out", str(tmp_path), *args])
        assert result.exit_code == 2
        assert word in result.output
    # a rate whose period rounds to 0 us: refused before the folder is made (it was a raw
    # ValueError, exit 1, after the C files were written)
    out = tmp_path / "fast"
    result = runner.invoke(app, ["codegen", "pendubot", "--out", str(out), "--rate", "1e9"])
    assert result.exit_code == 2, result.output
    assert "a sketch's period is a whole number of microseconds" in result.output
    assert not out.exists()
    # without a sketch, the C alone at that rate
    result = runner.invoke(app, ["codegen", "pendubot", "--out", str(out), "--rate", "1e9",
                                 "--no-sketch", "--no-check"])  # fmt: skip
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == ["hsmc_controller.c", "hsmc_controller.h"]


def test_rate_sweep_shows_where_the_pendubot_loop_stops_converging():
    result, info = run_json("rate-sweep", "pendubot", "--rates", "10,50,1000", "--t-final", "4")
    assert result.exit_code == 0, result.output
    rows = {r["rate_hz"]: r for r in info["rows"]}
    assert rows[10.0]["status"] == "diverged"
    assert rows[50.0]["status"] == "finished"  # bounded, but sampled-sgn ripple above 1e-3
    assert rows[1000.0]["status"] == "converged"
    assert info["converged_from_hz"] == 1000.0 and info["breaks_down_at_or_below_hz"] == 10.0
    # the ripple of the velocities shrinks with the period: about 20x from 50 Hz to 1 kHz
    ratio = rows[50.0]["ripple"][1] / rows[1000.0]["ripple"][1]
    assert 10 < ratio < 40
    # each row is the library's sampled run at that rate
    plant = systems.get("pendubot")
    ref = simulate(
        plant,
        control.get("pfl-smc", plant),
        control.paper_x0("pendubot"),
        t_final=4.0,
        dt=1e-4,
        control_period=1e-3,
    )
    assert rows[1000.0]["final_max_abs_x"] == float(np.max(np.abs(ref.x[-1, :4])))
    assert rows[1000.0]["chattering"] == ref.metrics()["chattering"]


def test_rate_sweep_with_sensor_imperfections_and_plot(tmp_path):
    plot = tmp_path / "sweep.png"
    result, info = run_json(
        "rate-sweep",
        "quadrotor-stand",
        "--rates",
        "100,500",
        "--t-final",
        "3",
        "--noise",
        "0,0.002,0,0.002",
        "--counts-per-rev",
        "4096",
        "--plot",
        str(plot),
    )
    assert result.exit_code == 0, result.output
    assert plot.stat().st_size > 1000
    assert info["imperfections"]["counts_per_rev"] == 4096
    for r in info["rows"]:
        assert r["status"] == "finished"
        # docs/method.md section 5: -0.39 and +0.39 deg, to within about a count (0.088 deg)
        assert math.degrees(r["offset"][0]) == pytest.approx(-0.39, abs=0.09)
        assert math.degrees(r["offset"][2]) == pytest.approx(0.39, abs=0.09)


def test_simulate_cli_imperfections_equal_the_library():
    result, out = run_json(
        "simulate",
        "pendubot",
        "--t-final",
        "1",
        "--control-period",
        "0.002",
        "--noise",
        "1e-4,1e-3,1e-4,1e-3",
        "--counts-per-rev",
        "8192",
        "--delay",
        "1",
        "--u-max",
        "5",
        "--tau",
        "0.001",
        "--seed",
        "4",
        "--plant-param",
        "theta1=0.035",
    )
    assert result.exit_code == 0, result.output
    plant = systems.get("pendubot")
    imp = Imperfections((1e-4, 1e-3, 1e-4, 1e-3), 8192, "measured", 1, 5.0, 1e-3, 4)
    ref = simulate(
        plant,
        # --u-max is the actuator's limit told to the law, its anti-windup on (hardware.md)
        control.get("pfl-smc", plant, u_max=5.0, anti_windup=True),
        control.paper_x0("pendubot"),
        t_final=1.0,
        control_period=2e-3,
        imperfections=imp,
        plant_params={"theta1": 0.035},
    )
    assert out["final_state"] == [float(v) for v in ref.final_state]
    assert out["imperfections"]["delay"] == 1
    assert out["saturated_fraction"] == ref.metrics()["saturated_fraction"]


def test_simulate_cli_bad_imperfection_exits_2():
    for args, word in [
        (["--noise", "1,2"], "noise"),
        (["--velocity", "gyro"], "velocity"),
        (["--counts-per-rev", "0"], "counts_per_rev"),
        (["--tau", "-1"], "tau"),
    ]:
        result = runner.invoke(app, ["simulate", "pendubot", "--t-final", "0.1", *args])
        assert result.exit_code == 2, (args, result.output)
        assert word in result.output


def test_a_board_estimator_without_a_fixed_point_form_is_refused_before_the_folder(tmp_path):
    """pendubot-2048 with a Kalman filter under --fixed: no bound holds for its wrapped
    angles, so no sketch; said with exit 2 before --out is made (it was made, then left
    empty)."""
    from importlib import resources

    text = (resources.files("hsmc.sim") / "boards" / "pendubot-2048.toml").read_text()
    text = text.replace('kind = "filtered"', 'kind = "kalman"')
    text = "\n".join(k for k in text.splitlines() if not k.startswith(("order", "cutoff_hz")))
    board = tmp_path / "kalman.toml"
    board.write_text(text)
    out = tmp_path / "sketch"
    args = ["codegen", "pendubot", "--board", str(board), "--fixed", "--out", str(out)]
    result = runner.invoke(app, args)
    assert result.exit_code == 2, result.output
    said = " ".join(result.output.split())
    assert "--fixed kalman: the observer's nearest-upright offset" in said
    assert not out.exists()
