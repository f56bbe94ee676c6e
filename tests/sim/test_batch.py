"""The batch engine against the single-trajectory path, case by case."""

import numpy as np
import pytest

from hsmc import control, systems
from hsmc.sim import simulate
from hsmc.sim.batch import run_batch
from hsmc.sim.compose import build
from hsmc.sim.disturbance import make
from hsmc.sim.kernel import STATUS_NAMES

PENDUBOT = systems.get("pendubot")


def _compare(res, i, traj):
    assert STATUS_NAMES[int(res.status[i])] == traj.status
    np.testing.assert_allclose(res.final[i], traj.x[-1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.metrics_vector[i], traj.metrics_vector, rtol=1e-12, atol=1e-12)
    assert res.t_end[i] == pytest.approx(traj.t_event, abs=1e-12)
    st = traj.settling_time
    if st is None:
        assert np.isnan(res.settling_time[i])
    else:
        assert res.settling_time[i] == pytest.approx(st, abs=1e-12)


def test_batch_equals_single_path_per_case():
    """Mixed outcomes (converged, singular, diverged), per-case plant mismatch, gains with
    different switching functions and D2, and disturbance amplitudes: each case equals
    simulate(..., stop_on_converge=True) from the same inputs."""
    ctrl = control.get("smc-smc", PENDUBOT, switch="sat:0.05")
    rng = np.random.default_rng(11)
    n = 24
    x0 = np.column_stack(
        [
            rng.uniform(-0.8, 0.8, n),
            rng.uniform(-1, 1, n),
            rng.uniform(-0.9, 0.9, n),
            rng.uniform(-1, 1, n),
        ]
    )
    names = list(PENDUBOT.params)
    P = np.tile(PENDUBOT.p, (n, 1))
    P[:, names.index("theta1")] *= rng.uniform(0.8, 1.2, n)
    G = np.tile(ctrl.gains_vector, (n, 1))
    G[::2, 0] = 0.0  # every other case switches with sgn
    d2_col = 4 + list(ctrl.spec.parameters).index("D2")
    G[:, d2_col] = rng.uniform(0.0, 1.5, n)
    dp = rng.uniform(0.0, 1.0, (n, 1))
    res = run_batch(
        PENDUBOT,
        ctrl,
        x0,
        t_final=3.0,
        dt=1e-3,
        disturbance="paper-sin",
        plant_params=P,
        gains=G,
        dp=dp,
    )
    counts = res.counts()
    assert counts["converged"] > 0 and counts["singular"] + counts["diverged"] > 0, counts
    for i in range(n):
        n_par = len(ctrl.spec.parameters)  # the gains vector goes on with its tail
        gains = dict(zip(ctrl.spec.parameters, G[i, 4 : 4 + n_par], strict=True))
        switch = "sgn" if G[i, 0] == 0 else "sat:0.05"
        ci = control.get("smc-smc", PENDUBOT, switch=switch, **gains)
        plant = dict(zip(names, P[i], strict=True))
        traj = simulate(
            PENDUBOT,
            ci,
            x0[i],
            t_final=3.0,
            dt=1e-3,
            disturbance="paper-sin" if dp[i, 0] == 0.5 else _dist(dp[i, 0]),
            plant_params=plant,
            stop_on_converge=True,
        )
        _compare(res, i, traj)


def _dist(a):
    from hsmc.sim import disturbance

    return disturbance.make("paper-sin", amplitude=float(a))


def test_sampled_data_and_full_horizon_and_plain_path():
    """control_period > dt and stop_on_converge=False; the plain (uncompiled) runner gives
    the compiled one's numbers."""
    ctrl = control.get("pfl-smc", PENDUBOT, switch="tanh:0.05")
    x0 = np.array([[0.4, 0.2, -0.55, 0.2], [0.1, 0.0, 0.2, 0.0], [0.9, 0.0, -0.9, 0.0]])
    kw = dict(t_final=1.0, dt=1e-3, control_period=5e-3, stop_on_converge=False)
    res = run_batch(PENDUBOT, ctrl, x0, **kw)
    plain = run_batch(PENDUBOT, ctrl, x0, jit=False, **kw)
    for i in range(len(x0)):
        traj = simulate(PENDUBOT, ctrl, x0[i], **kw)
        _compare(res, i, traj)
    np.testing.assert_allclose(plain.final, res.final, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(plain.status, res.status)


def test_blocks_do_not_change_results():
    ctrl = control.get("pfl-smc", PENDUBOT, switch="sat:0.05")
    x0 = np.random.default_rng(3).uniform(-0.5, 0.5, (37, 4))
    a = run_batch(PENDUBOT, ctrl, x0, t_final=1.0, dt=1e-3)
    seen = []
    b = run_batch(PENDUBOT, ctrl, x0, t_final=1.0, dt=1e-3, block=5, progress=seen.append)
    assert seen == [5, 10, 15, 20, 25, 30, 35, 37]
    np.testing.assert_array_equal(a.final, b.final)
    np.testing.assert_array_equal(a.status, b.status)


def test_shared_and_per_case_rows_are_one_compilation(monkeypatch):
    """A shared row (copied from its broadcast) and per-case rows (a view of the caller's
    array) reach the compiled loop as one type: one signature of the entry point, not two
    compilations (hsmc benchmark compiled every law twice)."""
    monkeypatch.setenv("HSMC_AOT", "0")  # numba's loop (not a library built from it)
    ctrl = control.get("pfl-smc", PENDUBOT, switch="sat:0.05")
    x0 = np.random.default_rng(4).uniform(-0.3, 0.3, (6, 4))
    kw = dict(t_final=0.05, dt=1e-3, vector=False)  # one case at a time: run_batch
    shared = run_batch(PENDUBOT, ctrl, x0, **kw)
    rows = np.tile(PENDUBOT.p, (6, 1))
    per_case = run_batch(PENDUBOT, ctrl, x0, plant_params=rows, gains=np.tile(
        ctrl.gains_vector, (6, 1)), **kw)  # fmt: skip
    np.testing.assert_array_equal(shared.final, per_case.final)
    k = build(PENDUBOT.affine_kernel, ctrl.spec.law, ctrl.spec.advance, make(None).piece)
    # a small block: loop called case by case in Python threads (batch.PRANGE_MIN)
    assert len(k.loop.signatures) == 1, k.loop.signatures
    assert rows.flags.writeable  # the caller's array is left as it was


def test_a_small_batch_runs_the_loop_simulate_compiled(monkeypatch):
    """A small block calls the very ``loop`` ``simulate`` runs (batch.one_at_a_time), with
    the same argument types: one compilation for both, and case i of the batch is
    ``simulate`` from the same state, bit for bit."""
    monkeypatch.setenv("HSMC_AOT", "0")  # numba's loop for both: its types counted
    ctrl = control.get("smc-smc", PENDUBOT)
    x0 = np.random.default_rng(6).uniform(-0.2, 0.2, (3, 4))
    res = run_batch(PENDUBOT, ctrl, x0, t_final=0.3, dt=1e-3, vector=False)
    k = build(PENDUBOT.affine_kernel, ctrl.spec.law, ctrl.spec.advance, make(None).piece)
    before = set(k.loop.signatures)
    for i in range(3):
        traj = simulate(PENDUBOT, ctrl, x0[i], t_final=0.3, dt=1e-3)
        np.testing.assert_array_equal(traj.x[-1], res.final[i])
    assert len(before) == 1 and set(k.loop.signatures) == before, k.loop.signatures


def test_a_large_block_takes_numbas_threads_with_the_same_numbers(monkeypatch):
    """From PRANGE_MIN cases a block runs numba's parallel kernel (run_batch), below in
    Python threads calling loop case by case (one_at_a_time): the same numbers, case for
    case, and one signature of each."""
    from hsmc.sim import batch

    ctrl = control.get("pfl-smc", PENDUBOT, switch="sat:0.05")
    x0 = np.random.default_rng(5).uniform(-0.3, 0.3, (7, 4))
    kw = dict(t_final=0.2, dt=1e-3, vector=False, imperfections=None)
    ran, real = [], batch._in_threads

    def record(calls, threads):  # which kernel ran, in how many calls
        ran.append(([getattr(fn, "py_func", fn).__name__ for fn, _ in calls], threads))
        real(calls, threads)

    monkeypatch.setattr(batch, "_in_threads", record)
    small = run_batch(PENDUBOT, ctrl, x0, **kw)
    monkeypatch.setattr(batch, "PRANGE_MIN", 4)
    large = run_batch(PENDUBOT, ctrl, x0, **kw)
    serial = run_batch(PENDUBOT, ctrl, x0, parallel=False, **kw)
    threads = batch._threads()
    chunks = len(range(0, 7, -(-7 // threads)))  # the small block's, one a thread
    one = "run_one_at_a_time"
    big = "run_batch" if threads > 1 else one  # one thread: no parallel kernel
    assert ran == [([one] * chunks, threads), ([big], threads), ([one], 1)]
    for res in (large, serial):
        np.testing.assert_array_equal(res.final, small.final)
        np.testing.assert_array_equal(res.status, small.status)
        np.testing.assert_array_equal(res.metrics_vector, small.metrics_vector)
    k = build(PENDUBOT.affine_kernel, ctrl.spec.law, ctrl.spec.advance, make(None).piece)
    assert len(k.run_batch.signatures) == 1 and len(k.loop.signatures) == 1


@pytest.mark.parametrize(
    "kw, msg",
    [
        (dict(x0=np.zeros((3, 5))), "x0 must have shape"),
        (dict(plant_params=np.ones((2, 6))), r"plant_params must have shape \(6,\) or \(3, 6\)"),
        (dict(gains=np.ones(3)), "gains must have shape"),
        (dict(x0=np.array([[0, 0, np.nan, 0]] * 3)), "x0 must be finite"),
        (dict(t_final=1.0, dt=0.3), "t_final = 1.0 must be a whole multiple"),
        (dict(block=0), "block must be a positive integer"),
    ],
)
def test_bad_input_is_named(kw, msg):
    ctrl = control.get("pfl-smc", PENDUBOT)
    args = dict(x0=np.zeros((3, 4)), t_final=0.1, dt=1e-3) | kw
    with pytest.raises(ValueError, match=msg):
        run_batch(PENDUBOT, ctrl, args.pop("x0"), **args)
