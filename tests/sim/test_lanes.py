"""The vector kernel (cases in lanes) against the one-case-at-a-time loop, and its sin/cos
against libm."""

import numpy as np
import pytest

from hsmc import control, systems
from hsmc.sim.batch import run_batch
from hsmc.sim.imperfections import Imperfections
from hsmc.sim.kmath import kcos, ksin

PEND = systems.get("pendubot")
FUR = systems.get("furuta")


def _compiled(fn):
    """``fn(x, p)`` over an array, compiled as the lanes compile it (``p`` a tuple)."""
    from hsmc.jit import numba as load_numba

    numba = load_numba()  # with hsmc's helpers registered

    @numba.njit(error_model="numpy")
    def run(x):
        out = np.empty(x.size)
        for i in range(x.size):
            out[i] = fn(x[i], (0.0,))
        return out

    return run


def test_kernel_sin_cos_are_libm_to_1e_15_over_the_range_states_reach():
    """Every argument the kernels see before a run is declared diverged (|x| <= 100 with the
    default bound, sums of two angles, 2 pi f t over long horizons) lies in |x| <= 1e6.
    Compiled, as the lanes run them, over the whole range; plain calls (which run the
    compiled functions) give the same bits."""
    rng = np.random.default_rng(0)
    x = np.concatenate(
        [
            np.linspace(-1e6, 1e6, 400_001),
            rng.uniform(-200, 200, 400_000),
            np.arange(-64, 65) * (np.pi / 4),  # the quadrant boundaries of the reduction
            np.nextafter(np.arange(-64, 65) * (np.pi / 4), np.inf),
            [0.0, -0.0, 1e-300, -1e-300],
        ]
    )
    for fn, ref in ((ksin, np.sin), (kcos, np.cos)):
        got = _compiled(fn)(x)
        assert np.max(np.abs(got - ref(x))) <= 1e-15
        some = x[::1999]
        assert np.array_equal(fn(some).view(np.int64), got[::1999].view(np.int64))
    assert ksin(0.3) == pytest.approx(np.sin(0.3), abs=1e-16)  # floats as well as arrays


def test_kernel_affine_forms_take_the_sine_of_a_sum_by_the_identities_within_1e_15():
    """``sin(x1 + x3)`` and ``cos(x1 - x3)`` of two names become the angle-sum identities over
    ``ksin``/``kcos`` of each (nothing else is rewritten), within 1e-15 of the exact value
    (extended precision, where ``x1 + x3`` is exact) over the angles states reach."""
    from hsmc.sim.kernel import _angle_sums, kernel_affine

    src = "a = ksin(x1 + x3, p) * kcos(x1 - x3, p) + ksin(2*x1, p) + kcos(x1 + x3 + x4, p)"
    assert _angle_sums(src) == (
        "a = (ksin(x1, p) * kcos(x3, p) + kcos(x1, p) * ksin(x3, p)) * "
        "(kcos(x1, p) * kcos(x3, p) + ksin(x1, p) * ksin(x3, p)) + ksin(2*x1, p) + "
        "kcos(x1 + x3 + x4, p)"
    )
    assert "ksin(x1 + x3" not in kernel_affine(PEND.affine_kernel).__hsmc_source__

    from hsmc.jit import numba as load_numba

    numba = load_numba()

    @numba.njit(error_model="numpy")
    def both(a, b):
        out = np.empty((a.size, 2))
        for i in range(a.size):
            sa, ca, sb, cb = (
                ksin(a[i], (0.0,)),
                kcos(a[i], (0.0,)),
                ksin(b[i], (0.0,)),
                kcos(b[i], (0.0,)),
            )
            out[i, 0], out[i, 1] = sa * cb + ca * sb, ca * cb - sa * sb
        return out

    rng = np.random.default_rng(5)
    for box in (4.0, 100.0):
        a, b = rng.uniform(-box, box, (2, 200_000))
        got = both(a, b)
        exact = np.longdouble(a) + np.longdouble(b)
        assert np.max(np.abs(got[:, 0] - np.sin(exact))) <= 1e-15
        assert np.max(np.abs(got[:, 1] - np.cos(exact))) <= 1e-15


def test_the_kernels_fma_rounds_once():
    """The double nearest 0.1 is 0.1 + 2^-54 / 10: times 10, minus 1, is exactly 2^-54 fused
    and 0 as a multiply then an add."""
    from hsmc.jit import numba as load_numba
    from hsmc.sim.kmath import fma

    fused = load_numba().njit(lambda a, b, c: fma(a, b, c))
    assert fused(0.1, 10.0, -1.0) == 2.0**-54 and 0.1 * 10.0 - 1.0 == 0.0


def test_arithmetic_tanh_is_libm_to_3_ulp_and_the_same_compiled():
    """The tanh switch's tanh (vectorizable arithmetic, control.switching.tanh) against
    libm over the arguments S / eps reaches, tiny to saturated, signed zero and NaN."""
    import math

    from hsmc.control.switching import tanh
    from hsmc.jit import numba as load_numba

    rng = np.random.default_rng(1)
    x = np.concatenate(
        [
            np.linspace(-25, 25, 100_001),
            rng.uniform(-1, 1, 50_000),
            10.0 ** np.arange(-300, 2, 0.25),
            -(10.0 ** np.arange(-300, 2, 0.25)),
            [0.0, -0.0, 19.99, 20.0, 20.01, np.inf, -np.inf],
        ]
    )
    got = _compiled(load_numba().njit(lambda v, p: tanh(v)))(x)
    ref = np.tanh(x)
    assert np.max(np.abs(got - ref)) <= 2.3e-16
    assert np.max(np.abs(got - ref) / np.spacing(np.maximum(np.abs(ref), 1e-300))) <= 3.0
    plain = np.array([tanh(float(v)) for v in x[::97]])
    assert np.array_equal(plain.view(np.int64), got[::97].view(np.int64))
    assert math.isnan(tanh(math.nan)) and math.copysign(1.0, tanh(-0.0)) == -1.0


@pytest.mark.parametrize(
    "system, name, switch, dist, kw",
    [
        (PEND, "pfl-smc", "sat:0.05", None, dict(dt=1e-3)),
        (PEND, "smc-smc", "sgn", "paper-varying", dict(dt=1e-3, control_period=2e-3)),
        (FUR, "smc-smc", "tanh:0.05", "paper-sin", dict(dt=1e-3, stop_on_converge=False)),
    ],
)
def test_lanes_equal_the_scalar_loop_per_case(system, name, switch, dist, kw):
    """Mixed outcomes and early stops in one block of lanes; every case within 1e-12 of
    the one-case-at-a-time loop (in practice bit for bit)."""
    ctrl = control.get(name, system, switch=switch)
    rng = np.random.default_rng(5)
    x0 = rng.uniform([-0.8, -1, -0.9, -1], [0.8, 1, 0.9, 1], (150, 4))
    args = dict(t_final=2.0, disturbance=dist, **kw)
    vec = run_batch(system, ctrl, x0, vector=True, **args)
    one = run_batch(system, ctrl, x0, vector=False, **args)
    assert vec.info["vector"] and not one.info["vector"]
    counts = vec.counts()
    assert counts["converged"] > 0 and counts["singular"] + counts["diverged"] > 0, counts
    np.testing.assert_array_equal(vec.status, one.status)
    np.testing.assert_array_equal(vec.code, one.code)
    np.testing.assert_array_equal(vec.n_samples, one.n_samples)
    np.testing.assert_allclose(vec.final, one.final, rtol=0, atol=1e-12)
    np.testing.assert_allclose(vec.metrics_vector, one.metrics_vector, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(vec.actuator, one.actuator)


def test_lanes_that_take_the_next_case_give_each_case_its_own_numbers():
    """1,024 cases of the ROA box (converging, diverging and hitting the singular set at
    different times) in one thread: chunks of more cases than lanes, so finished lanes
    take the next case mid-run, each lane at its own sample. Every case equals the
    one-case-at-a-time loop bit for bit, and so do two threads."""
    from hsmc.sim.batch import lane_chunk
    from hsmc.sim.closed_loop import LANES

    ctrl = control.get("pfl-smc", PEND, switch="sat:0.05")
    rng = np.random.default_rng(11)
    x0 = np.column_stack([rng.uniform(-1, 1, 1024), np.zeros(1024), rng.uniform(-1, 1, 1024),
                          np.zeros(1024)])  # fmt: skip
    assert lane_chunk(len(x0), 1) == 2 * LANES
    kw = dict(t_final=3.0, dt=1e-3)
    one = run_batch(PEND, ctrl, x0, vector=False, **kw)
    counts = one.counts()
    assert counts["converged"] > 100 and counts["diverged"] + counts["singular"] > 100
    assert np.ptp(one.n_samples) > 1000  # the cases stop at very different samples
    for parallel in (False, True):
        lanes = run_batch(PEND, ctrl, x0, vector=True, parallel=parallel, **kw)
        for name in ("status", "code", "n_samples", "final", "metrics_vector", "actuator"):
            got, want = getattr(lanes, name), getattr(one, name)
            assert np.array_equal(got.view(np.int64), want.view(np.int64)), name


def test_lanes_group_cases_by_parameters_and_keep_the_actuator_limit():
    """Per-case plant parameters in three groups and a torque limit: the lanes run each
    group at once and give the scalar loop's numbers."""
    ctrl = control.get("pfl-smc", PEND, switch="sat:0.05")
    n = 96
    x0 = np.array([0.4, 0.2, -0.55, 0.2]) + np.random.default_rng(2).uniform(-0.1, 0.1, (n, 4))
    P = np.tile(PEND.p, (n, 1))
    P[:, 0] *= np.array([0.9, 1.0, 1.1])[np.arange(n) % 3]
    imp = Imperfections(u_max=2.0)
    args = dict(t_final=1.0, dt=1e-3, plant_params=P, imperfections=imp)
    vec = run_batch(PEND, ctrl, x0, **args)
    one = run_batch(PEND, ctrl, x0, vector=False, **args)
    assert vec.info["vector"]
    assert np.sum(vec.actuator[:, 0] > 0) > n // 4  # the limit was reached
    np.testing.assert_allclose(vec.final, one.final, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(vec.actuator, one.actuator)
    with pytest.raises(ValueError, match="vector=True needs"):
        run_batch(PEND, ctrl, x0[:2], t_final=0.1, dt=1e-3, vector=True,
                  imperfections=Imperfections(noise_std=1e-3))  # fmt: skip


def _ramp_by_shape(t, x1, x2, x3, x4, dp):
    # a user's kernel that reads dp.shape: the lanes (tuples) cannot compile it
    d = 0.0
    for j in range(dp.shape[0]):
        d += dp[j] * t
    return d, d


def test_a_piece_that_needs_arrays_runs_one_case_at_a_time():
    """A disturbance kernel that reads ``dp.shape``: the lanes (tuples) cannot compile it,
    the batch runs it case by case instead, with the same numbers as asked for explicitly.
    The built-in pulses (one piece with every built-in kind) run in lanes when asked (not by
    default: a compilation per pulse count), with the bits of one case at a time."""
    from hsmc.sim import disturbance

    ctrl = control.get("pfl-smc", PEND, switch="sat:0.05")
    x0 = np.array([[0.4, 0.2, -0.55, 0.2], [0.3, 0.0, -0.4, 0.0]])
    ramp = disturbance.Disturbance("ramp", _ramp_by_shape, np.array([0.1, 0.05]))
    args = dict(t_final=0.5, dt=1e-3, disturbance=ramp)
    auto = run_batch(PEND, ctrl, x0, **args)
    one = run_batch(PEND, ctrl, x0, vector=False, **args)
    assert not auto.info["vector"]
    np.testing.assert_array_equal(auto.final, one.final)
    dp = disturbance.pulses_dp(np.random.default_rng(1), 1, 1, 0.5, (0.1, 0.4), 0.02)[0]
    args = dict(t_final=0.5, dt=1e-3, disturbance="pulses", dp=dp)
    auto = run_batch(PEND, ctrl, x0, **args)
    lanes = run_batch(PEND, ctrl, x0, vector=True, **args)
    assert not auto.info["vector"] and lanes.info["vector"]
    np.testing.assert_array_equal(auto.final, lanes.final)


def test_the_small_angle_shortcut_gives_the_full_paths_bits():
    # |x| < 0.78: one case at a time (a float, p an array) skips the reduction and the
    # quadrant selection; the lanes (p a tuple) and arrays take the full path: the same bits
    from hsmc.jit import numba as load_numba

    numba = load_numba()  # with hsmc's helpers registered

    rng = np.random.default_rng(3)
    edge = np.nextafter(0.78, 0.0)
    x = np.concatenate([rng.uniform(-0.78, 0.78, 20_000), [0.0, -0.0, 1e-310, -edge, edge]])
    p_arr, p_tup = np.zeros(1), (0.0,)

    @numba.njit
    def both(x, p_arr, p_tup):
        out = np.empty((x.size, 4))
        for i in range(x.size):
            out[i, 0], out[i, 1] = ksin(x[i], p_arr), kcos(x[i], p_arr)  # shortcut
            out[i, 2], out[i, 3] = ksin(x[i], p_tup), kcos(x[i], p_tup)  # full path
        return out

    out = both(x, p_arr, p_tup)
    assert np.array_equal(out[:, :2].view(np.int64), out[:, 2:].view(np.int64))
    # the plain path: a float takes the shortcut, an array the full path
    plain = np.array([[ksin(float(v)), kcos(float(v))] for v in x[:500]])
    full = np.stack([ksin(x[:500]), kcos(x[:500])], axis=1)
    assert np.array_equal(plain.view(np.int64), full.view(np.int64))
