"""The estimators, the command's resolution and the gyro's bias inside the closed loop."""

import math

import numpy as np
import pytest

from hsmc import control, systems
from hsmc.sim import estimators as es
from hsmc.sim import simulate
from hsmc.sim.batch import run_batch
from hsmc.sim.hardware import Imperfections
from hsmc.sim.kernel import TWO_PI

PEND = systems.get("pendubot")
CTRL = control.get("pfl-smc", PEND, switch="sat:0.05", u_max=3.0, anti_windup=True)
X0 = [0.05, 0.3, -0.04, 0.0]
ESTIMATORS = [
    es.Estimator("difference"),
    es.Estimator("filtered", order=2, cutoff_hz=60.0),
    es.Estimator("filtered", order=1, cutoff_hz=20.0),
    es.Estimator("levant", order=1, L=50.0),
    es.Estimator("levant", order=2, L=300.0),
    es.Estimator("kalman", q_torque=0.05),
    es.Estimator("luenberger", poles=(0.9, 0.91, 0.92, 0.93)),
]


def quantize(v, q):
    return np.floor(v / q + 0.5) * q


def run(imp, jit=None, t_final=0.5):
    return simulate(
        PEND, CTRL, X0, t_final=t_final, dt=2.5e-4, control_period=1e-3, imperfections=imp,
        jit=jit,
    )  # fmt: skip


@pytest.mark.parametrize("est", ESTIMATORS, ids=lambda e: f"{e.kind}-{e.order}")
def test_the_loop_runs_the_estimator_on_what_the_sensors_read(est):
    imp = Imperfections(counts_per_rev=2048, velocity=est, u_max=3.0, pwm_steps=255)
    tr = run(imp)
    q = TWO_PI / 2048
    par = est.parameters(1e-3, CTRL.model, imp.quanta)
    E = np.zeros(es.N_EST_STATE)
    for k in range(len(tr.t)):
        x = tr.x[k]
        u_sent = tr.u[k - 1] if k else 0.0  # no torque noise: the input applied is the one sent
        want = es.estimate(
            est.code, par, E, k, quantize(x[0], q), x[1], quantize(x[2], q), x[3], u_sent,
            1e-3, TWO_PI, TWO_PI,
        )  # fmt: skip
        np.testing.assert_allclose(tr.y[k], want, rtol=0, atol=1e-12)
    # the command in steps of u_max / 255
    steps = tr.u / (3.0 / 255)
    np.testing.assert_allclose(steps, np.round(steps), rtol=0, atol=1e-9)
    assert np.max(np.abs(tr.u)) <= 3.0 + 1e-12


@pytest.mark.parametrize("est", ESTIMATORS[1::2], ids=lambda e: e.kind)
def test_plain_compiled_and_batch_paths_agree(est):
    imp = Imperfections(counts_per_rev=(2048, 4096), velocity=est, u_max=3.0, pwm_steps=255)
    a, b = run(imp), run(imp, jit=False, t_final=0.2)
    np.testing.assert_allclose(a.x[: len(b.x)], b.x, rtol=0, atol=1e-12)
    res = run_batch(
        PEND, CTRL, np.array([X0, X0]), t_final=0.5, dt=2.5e-4, control_period=1e-3,
        imperfections=imp, stop_on_converge=False,
    )  # fmt: skip
    np.testing.assert_array_equal(res.final[0, :4], a.x[-1, :4])


def test_gyro_bias_and_noise_reach_the_measured_rates():
    imp = Imperfections(noise_std=(1e-3, 2e-3, 1e-3, 2e-3), bias=(0.0, 0.05, 0.0, -0.05), seed=3)
    tr = run(imp, t_final=0.2)
    draws = imp.noise(len(tr.t))
    np.testing.assert_allclose(tr.y[:, [1, 3]] - tr.x[:, [1, 3]], draws[:, [1, 3]] + [0.05, -0.05],
                               rtol=0, atol=1e-14)  # fmt: skip
    np.testing.assert_allclose(tr.y[:, [0, 2]] - tr.x[:, [0, 2]], draws[:, [0, 2]], atol=1e-15)


def test_the_ideal_board_is_the_ideal_loop_bit_for_bit():
    ideal = simulate(PEND, CTRL, X0, t_final=0.5, dt=2.5e-4, control_period=1e-3)
    hw = run(Imperfections(velocity="measured"))
    np.testing.assert_array_equal(hw.x, ideal.x)


@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"pwm_steps": 255}, "pwm_steps = 255 needs u_max"),
        ({"pwm_steps": 0, "u_max": 1.0}, "pwm_steps must be a whole number >= 1, got 0"),
        ({"counts_per_rev": (2048, 0)}, r"counts_per_rev must be .*got \(2048, 0\)"),
        ({"bias": (0.0, math.nan, 0.0, 0.0)}, "bias must be one or 4 finite numbers"),
        ({"velocity": "median"}, "velocity must be one of"),
    ],
)
def test_bad_pipeline_values_are_refused(kw, match):
    with pytest.raises(ValueError, match=match):
        Imperfections(**kw)


def test_an_observer_needs_the_sample_time():
    with pytest.raises(ValueError, match="kalman estimator needs the controller's sample time"):
        Imperfections(velocity="kalman").board()


def test_the_predictor_undoes_a_known_delay_on_the_exact_model():
    """Exact sensors, the model is the plant, one plant step a period: carried over the
    delay with the inputs sent, the delayed state is the state now, so the delayed loop with
    the predictor is the loop without delay (to rounding)."""
    ideal = simulate(PEND, CTRL, X0, t_final=1.0, dt=1e-3, control_period=1e-3)
    late = Imperfections(delay=5)
    pred = simulate(
        PEND, CTRL, X0, t_final=1.0, dt=1e-3, imperfections=Imperfections(delay=5, predictor=True)
    )
    np.testing.assert_allclose(pred.x, ideal.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(pred.u, ideal.u, rtol=0, atol=1e-10)
    without = simulate(PEND, CTRL, X0, t_final=1.0, dt=1e-3, imperfections=late)
    assert np.max(np.abs(without.x - ideal.x)) > 1e-3


@pytest.mark.parametrize("name", ["pfl-smc", "lqr"])
def test_the_predictor_rescues_a_10_ms_delay(name):
    """10 ms of measurement delay: the paper's design and LQR diverge from 0.1 rad; the
    same predictor (the model's step, one a period, against four plant steps) brings
    both back: converged with exact sensors, balanced within 0.02 rad on 2048 counts and the
    filtered difference (measured: 1.6e-2 and 1.1e-2 rad)."""
    ctrl = control.get(name, PEND, **({"switch": "sat:0.05"} if name == "pfl-smc" else {}))
    x0 = [0.1, 0.0, -0.1, 0.0]
    kw = dict(t_final=5.0, dt=2.5e-4, control_period=1e-3)
    encoder = dict(counts_per_rev=2048, velocity=es.Estimator("filtered", cutoff_hz=60.0))
    for board in ({}, encoder):
        late = simulate(PEND, ctrl, x0, imperfections=Imperfections(**board, delay=10), **kw)
        assert late.status == "diverged"
        imp = Imperfections(**board, delay=10, predictor=True)
        pred = simulate(PEND, ctrl, x0, imperfections=imp, **kw)
        if not board:
            assert pred.status == "converged"
        tail = pred.t >= 4.0
        assert np.max(np.abs(pred.x[tail][:, [0, 2]])) < 0.02
