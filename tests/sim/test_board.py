"""The board record: files, presets, validation, and the pendubot balanced on its encoders."""

import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from hsmc import control, systems
from hsmc.cli import app
from hsmc.sim import simulate
from hsmc.sim.board import BoardRecord, from_mapping, load, presets
from hsmc.sim.estimators import Estimator

PEND = systems.get("pendubot")
COUNT = 2 * math.pi / 2048
#: Theorem 1 as hsmc recommends it for pendubot-2048 (docs/hardware.md, "The board in the
#: loop"; benchmarks/board_pendubot.py's RECOMMENDED): the paper's design (alpha, c1, c2),
#: the reaching law and inner loop re-tuned under the board's one period of delay, sgn
TUNED = {"k": 6.6, "eta": 0.1, "k1": 35.0, "k2": 16.0}
TUNED_SWITCH = "sgn"


def test_presets_are_shipped_and_say_where_their_numbers_come_from():
    assert {"ideal", "pendubot-2048", "stand-imu"} <= set(presets())
    for name in presets():
        b = load(name)
        assert b.name == name and b.source
    p = load("pendubot-2048")
    imp = p.imperfections()
    assert imp.quanta == (COUNT, COUNT)
    # one period of delay: the sketch writes each command at the tick after its read
    assert (imp.u_max, imp.pwm_steps, p.rate_hz, imp.delay) == (3.0, 255, 1000.0, 1)
    assert p.delay_s == 0.001 and "at the next tick" in p.source
    assert p.estimator == Estimator("filtered", order=2, cutoff_hz=75.0)
    assert p.band == pytest.approx((3 * COUNT, 3 * COUNT))
    assert 3 * COUNT == pytest.approx(9.2e-3, abs=1e-4)
    s = load("stand-imu").imperfections()
    # noise std = density sqrt(bandwidth); the gyro's bias on the rates
    assert s.std == pytest.approx([4e-4 * math.sqrt(184), 8.7e-5 * math.sqrt(184)] * 2)
    assert tuple(s.bias) == (0.0, 3.5e-3, 0.0, 3.5e-3) and s.delay == 2


def test_toml_and_json_files_load_the_same_record(tmp_path):
    d = load("pendubot-2048").describe()
    (tmp_path / "b.json").write_text(json.dumps(d))
    toml = tmp_path / "b.toml"
    toml.write_text(
        'name = "mine"\nrate_hz = 500.0\ndelay_s = 0.004\npredictor = true\n'
        '[sensors]\nkind = "encoder"\n'
        'counts_per_rev = [4096, 1024]\n[estimator]\nkind = "levant"\norder = 1\nL = 80.0\n'
        "[actuator]\nu_max = 2.0\ntau = 0.005\npwm_steps = 1023\n"
    )
    assert load(str(tmp_path / "b.json")) == load("pendubot-2048")
    b = load(toml)
    imp = b.imperfections()
    assert (
        imp.delay == 2 and imp.predictor and imp.quanta == (2 * math.pi / 4096, 2 * math.pi / 1024)
    )
    assert (imp.u_max, imp.tau, imp.pwm_steps, b.period) == (2.0, 0.005, 1023, 2e-3)
    assert b.estimator == Estimator("levant", order=1, L=80.0)


@pytest.mark.parametrize(
    ("data", "match"),
    [
        ({"rate_hz": 0}, r"rate_hz \[Hz\] must be a positive finite number, got 0"),
        ({"rate_hz": 1000, "delay_s": 0.0015}, "delay_s = 0.0015 s must be a whole number"),
        ({"sensors": {"kind": "sonar"}}, "sensors.kind must be one of"),
        ({"sensors": {"kind": "encoder", "counts_per_rev": [2048, -1]}}, "counts_per_rev must"),
        ({"sensors": {"kind": "encoder", "lines": 3}}, r"unknown key\(s\) \['lines'\] in"),
        ({"sensors": {"kind": "imu", "attitude_noise_density": -1e-4, "gyro_noise_density": 1e-4,
                      "bandwidth_hz": 40}}, r"attitude_noise_density must be a finite number >= 0"),
        ({"sensors": {"kind": "imu", "attitude_noise_density": 1e-4, "gyro_noise_density": 1e-4,
                      "bandwidth_hz": 900}}, "bandwidth_hz = 900 must not exceed half"),
        ({"estimator": {"kind": "filtered", "cutoff_hz": "fast"}}, "cutoff_hz must be a positive"),
        ({"estimator": {"kind": "kalman", "gain": 1}}, r"unknown key\(s\) \['gain'\]"),
        ({"actuator": {"u_max": math.inf}}, "u_max must be a positive finite number, got inf"),
        ({"actuator": {"pwm_steps": 255}}, "pwm_steps = 255 needs u_max"),
        ({"actuator": {"tau": -0.01}}, r"tau \[s\] must be a finite number >= 0"),
        ({"speed": 3}, r"unknown key\(s\) \['speed'\]; accepted"),
        ({"name": 5}, "board 5: name must be text, got 5"),
        ({"description": [1]}, r"description must be text, got \[1\]"),
    ],
)  # fmt: skip
def test_bad_fields_are_refused_with_the_value_and_what_is_accepted(data, match):
    with pytest.raises(ValueError, match=match):
        from_mapping(data)


def test_bad_files_and_names(tmp_path):
    with pytest.raises(ValueError, match="neither a preset .*pendubot-2048.* nor a file"):
        load("pendubot-4096")
    bad = tmp_path / "b.toml"
    bad.write_text("rate_hz = = 3")
    with pytest.raises(ValueError, match="is not valid TOML"):
        load(bad)
    other = tmp_path / "b.yaml"
    other.write_text("x")
    with pytest.raises(ValueError, match=r"must end in \.toml or \.json"):
        load(other)
    with pytest.raises(ValueError, match="give neither imperfections nor control_period"):
        ctrl = control.get("pfl-smc", PEND)
        simulate(PEND, ctrl, [0.1, 0, 0, 0], t_final=1.0, board="ideal", control_period=1e-3)


def test_a_run_shorter_than_the_band_keeps_its_status():
    ctrl = control.get("pfl-smc", PEND, u_max=3.0, anti_windup=True)
    tr = simulate(PEND, ctrl, [0.4, 0.2, -0.55, 0.2], t_final=1.0, board="pendubot-2048")
    assert tr.status == "finished" and "band" not in tr.info
    assert "tested over the last 2 s: the run is shorter" in tr.reason


def test_ideal_board_is_the_ideal_sampled_loop():
    ctrl = control.get("pfl-smc", PEND)
    x0 = [0.4, 0.2, -0.55, 0.2]
    a = simulate(PEND, ctrl, x0, t_final=6.0, board="ideal")
    b = simulate(PEND, ctrl, x0, t_final=6.0, control_period=1e-3)
    np.testing.assert_array_equal(a.x, b.x)
    assert a.status == "converged" and a.info["band"]["held"]


def balanced(x0, t_final=10.0):
    b = load("pendubot-2048")
    ctrl = control.get("pfl-smc", PEND, switch=TUNED_SWITCH, u_max=b.u_max, anti_windup=True,
                       **TUNED)  # fmt: skip
    return simulate(PEND, ctrl, x0, t_final=t_final, board=b)


def states_within(n, radius, seed):
    """``n`` states at rest with (x1, x3) uniform in the disk of ``radius`` [rad]."""
    rng = np.random.default_rng(seed)
    r, th = radius * np.sqrt(rng.uniform(0, 1, n)), rng.uniform(0, 2 * np.pi, n)
    return [[a, 0.0, c, 0.0] for a, c in zip(r * np.cos(th), r * np.sin(th), strict=True)]


def test_the_pendubot_balances_on_its_encoders():
    """Issue 21: pendubot-2048, Theorem 1 tuned for the board and the recommended estimator:
    from the paper's x(0), a 0.3 rad/s kick at the upright and 10 seeded states within 0.1
    rad, it stays balanced and keeps both angles within 3 counts over the last 2 s."""
    starts = [[0.4, 0.2, -0.55, 0.2], [0.0, 0.3, 0.0, 0.0], *states_within(10, 0.1, seed=0)]
    amplitude = []
    for x0 in starts:
        tr = balanced(x0)
        assert tr.status == "converged", (x0, tr.reason)
        tail = tr.t >= 8.0
        a = np.max(np.abs(tr.x[tail][:, [0, 2]]), axis=0)
        assert np.all(a <= 3 * COUNT), (x0, a / COUNT)
        assert tr.info["band"]["amplitude"] == pytest.approx(a.tolist())
        assert np.max(np.abs(tr.x[:, [0, 2]])) < 0.8  # never fell
        amplitude.append(a / COUNT)
    # the residual limit cycle: about 2 counts (docs/hardware.md)
    assert 0.5 < np.median(amplitude) < 2.5


def test_the_paper_gains_do_not_hold_the_band():
    """The paper's Theorem 1 (sgn, k = 2.5) on the same board from the 0.3 rad/s kick:
    balanced, 5.8 counts from the upright in the last 2 s (benchmarks/board_pendubot.py)."""
    b = load("pendubot-2048")
    ctrl = control.get("pfl-smc", PEND, u_max=b.u_max, anti_windup=True)
    tr = simulate(PEND, ctrl, [0.0, 0.3, 0.0, 0.0], t_final=10.0, board=b)
    assert tr.status == "finished" and not tr.info["band"]["held"]
    assert max(tr.info["band"]["amplitude"]) / COUNT == pytest.approx(5.82, abs=0.01)
    assert np.max(np.abs(tr.x[:, [0, 2]])) < 0.8  # balanced (never fell), not held
    assert "not held within the band" in tr.reason and "3 counts of 2048, 2048" in tr.reason


def test_the_stand_holds_on_its_imu():
    """The paper's experiment: the stand (Theorem 1, the paper's gains) from x(0) = (10 deg,
    0, 10 deg, 0) with stand-imu's noise, bias and 2 ms delay: held within 3 standard
    deviations of the attitude noise (the ideal loop itself settles 0.0068 rad = 0.39 deg
    off the upright at r = 0, docs/hardware.md)."""
    stand = systems.get("quadrotor-stand")
    tr = simulate(stand, control.get("pfl-smc", stand), np.radians([10, 0, 10, 0]),
                  t_final=10.0, board="stand-imu")  # fmt: skip
    band = tr.info["band"]
    assert tr.status == "converged" and band["held"]
    assert band["x1"] == pytest.approx(3 * 4e-4 * math.sqrt(184))
    assert max(band["amplitude"]) < 0.6 * band["x1"]
    # the noise the law saw: the attitude's std, the gyro's bias on the rates
    e = tr.y - tr.x[:, :4]
    assert np.std(e[:, 0]) == pytest.approx(4e-4 * math.sqrt(184), rel=0.05)
    assert np.mean(e[:, 1]) == pytest.approx(3.5e-3, abs=3e-4)


runner = CliRunner()


def test_cli_simulate_with_the_board():
    args = ["simulate", "pendubot", "--board", "pendubot-2048", "--x0", "0", "0.3", "0", "0",
            "--t-final", "4", "--switch", TUNED_SWITCH]  # fmt: skip
    for k, v in TUNED.items():
        args += ["--param", f"{k}={v}"]
    res = runner.invoke(app, [*args, "--json"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert out["status"] == "converged" and out["band"]["held"]
    assert out["band"]["x1"] == pytest.approx(3 * COUNT)
    assert out["board"]["name"] == "pendubot-2048" and out["gains"]["k"] == 6.6
    human = runner.invoke(app, args)
    assert human.exit_code == 0
    text = " ".join(human.stdout.split())
    assert "converged" in text and "resolution band |x1| <= 0.0092" in text


@pytest.mark.parametrize(
    ("extra", "match"),
    [
        (["--counts-per-rev", "4096"], "give --counts-per-rev in the board file instead"),
        (["--control-period", "0.002"], "give --control-period in the board file"),
        (["--velocity", "difference"], "give --velocity in the board file"),
    ],
)
def test_cli_board_refuses_options_it_sets(extra, match):
    res = runner.invoke(app, ["simulate", "pendubot", "--board", "pendubot-2048", *extra])
    assert res.exit_code == 2
    assert match in " ".join(res.output.split())


def test_cli_bad_board():
    res = runner.invoke(app, ["simulate", "pendubot", "--board", "nope"])
    assert res.exit_code == 2 and "neither a preset" in " ".join(res.output.split())


def test_describe_reads_back():
    for name in presets():
        b = load(name)
        assert from_mapping(b.describe()) == b
    assert isinstance(load(load("ideal")), BoardRecord)
