"""The counter-based noise, the board in the batch engine, metrics that mean what they say,
and the recording bounds."""

import math

import numpy as np
import pytest
from scipy import stats

from hsmc import control, systems
from hsmc.sim import simulate
from hsmc.sim.batch import check_batch_size, run_batch
from hsmc.sim.imperfections import Imperfections
from hsmc.sim.kernel import CH_TORQUE, normal, offset

PEND = systems.get("pendubot")
CTRL = control.get("pfl-smc", PEND, switch="sat:0.05")
X0 = np.array([0.4, 0.2, -0.55, 0.2])


def test_normal_draws_are_standard_normal_and_independent():
    """The generator against scipy's normal distribution: Kolmogorov-Smirnov per channel,
    and no correlation between channels, neighbouring samples or neighbouring cases."""
    n = 4000
    z = np.array([[normal(7, 0, c // 5, k, c % 5) for c in range(10)] for k in range(n)])
    for c in range(10):
        assert stats.kstest(z[:, c], "norm").pvalue > 1e-3
    corr = np.corrcoef(np.column_stack([z[1:], z[:-1]]).T)
    off = corr[~np.eye(corr.shape[0], dtype=bool)]
    assert np.max(np.abs(off)) < 5.0 / math.sqrt(n)  # about 0.08; real ones are 0.02 or less


def test_normal_is_the_same_compiled():
    from hsmc.jit import numba as load_numba

    numba = load_numba()  # with hsmc's helpers registered

    jitted = numba.njit(lambda a, b, c, k, ch: normal(a, b, c, k, ch))
    for args in [(0, 0, 0, 0, 0), (2**32 - 1, 5, 3, 10**10, 4), (11, 0, 123456, 77, 2)]:
        assert jitted(*args) == normal(*args)


def test_batch_with_imperfections_equals_simulate_case_zero_and_is_order_free():
    imp = Imperfections(
        noise_std=(1e-3, 1e-2, 1e-3, 1e-2),
        counts_per_rev=4096,
        delay=2,
        u_max=4.0,
        tau=5e-3,
        torque_noise_std=0.05,
        seed=2**40 + 9,
    )
    x0 = X0 + np.random.default_rng(4).uniform(-0.05, 0.05, (6, 4))
    kw = dict(t_final=0.5, dt=1e-3, imperfections=imp, stop_on_converge=True)
    res = run_batch(PEND, CTRL, x0, **kw)
    traj = simulate(PEND, CTRL, x0[0], **kw)
    np.testing.assert_allclose(res.final[0], traj.x[-1], rtol=0, atol=1e-12)
    np.testing.assert_allclose(res.metrics_vector[0], traj.metrics_vector, rtol=1e-12, atol=1e-12)
    np.testing.assert_array_equal(res.actuator[0], traj.actuator)
    # another case's noise is its own: not the same run from the same x0
    same = run_batch(PEND, CTRL, np.vstack([x0[0], x0[0]]), **kw)
    assert not np.array_equal(same.final[0], same.final[1])
    # blocks, threads and the plain path do not change any case
    blocks = run_batch(PEND, CTRL, x0, block=4, parallel=False, **kw)
    plain = run_batch(PEND, CTRL, x0, jit=False, **kw)
    np.testing.assert_array_equal(blocks.final, res.final)
    np.testing.assert_allclose(plain.final, res.final, rtol=0, atol=1e-12)


def test_torque_noise_is_added_to_what_the_actuator_delivers():
    std, imp_seed = 0.2, 3
    imp = Imperfections(u_max=1.0, torque_noise_std=std, seed=imp_seed)
    traj = simulate(PEND, CTRL, X0, t_final=0.2, dt=1e-3, imperfections=imp)
    sat = np.clip(traj.u_command, -1.0, 1.0)
    k = np.arange(len(traj.t) - 1)
    expected = std * np.array([normal(imp_seed, 0, 0, int(i), CH_TORQUE) for i in k])
    np.testing.assert_allclose(traj.u[:-1] - sat[:-1], expected, rtol=0, atol=1e-13)
    with pytest.raises(ValueError, match="torque_noise_std"):
        Imperfections(torque_noise_std=-1.0)


def _at_rest(x3):
    """A plant state at rest at x3 (x5, x6 at zero tracking error)."""
    return np.array([0.0, 0.0, x3, 0.0, 0.0, 0.0])


def test_rest_at_an_equivalent_equilibrium_is_converged_and_named():
    """A run started (and staying, over one sample) at rest 2 pi away in x3 from the upright:
    every state there is an equilibrium of the plant, so the run converges there."""
    for x3, name in ((-2 * math.pi, "x3 = -2 pi"), (4 * math.pi, "x3 = 4 pi")):
        traj = simulate(PEND, CTRL, _at_rest(x3), t_final=1e-3, dt=1e-3, stop_on_converge=True)
        assert traj.status == "converged", traj.reason
        assert name in traj.reason and traj.info["equilibrium"] == name
        res = run_batch(PEND, CTRL, _at_rest(x3)[None], t_final=1e-3, dt=1e-3)
        assert res.status[0] == 1 and res.equilibrium[0].tolist() == [0, round(x3 / math.pi / 2)]
    # a position (not revolute) 2 pi away is not an equilibrium reached
    prism = PEND.with_params()
    prism.revolute = (True, False)
    traj = simulate(
        prism, CTRL, _at_rest(-2 * math.pi), t_final=1e-3, dt=1e-3, stop_on_converge=True
    )
    assert traj.status == "finished"


def test_offset_is_the_distance_to_the_nearest_equivalent():
    assert offset(2 * math.pi + 0.1, 2 * math.pi) == pytest.approx(0.1, abs=1e-15)
    assert offset(-2 * math.pi - 0.1, 2 * math.pi) == pytest.approx(-0.1, abs=1e-15)
    assert offset(3.0, 0.0) == 3.0


def test_settling_time_is_on_the_coordinates_and_chattering_is_reported():
    """Recomputed from the recorded series: the first sample after which |x1|, |x3| stay in
    the band, and the velocities' peak after it."""
    ctrl = control.get("smc-smc", PEND)  # sgn switching: velocities chatter
    traj = simulate(PEND, ctrl, X0, t_final=3.0, dt=1e-3)
    band = np.maximum(np.abs(traj.x[:, 0]), np.abs(traj.x[:, 2])) <= traj.settle_tol
    outside = np.flatnonzero(~band)
    k = outside[-1] + 1
    m = traj.metrics()
    assert m["settling_time"] == pytest.approx(traj.t[k], abs=1e-12)
    peak = np.max(np.maximum(np.abs(traj.x[k:, 1]), np.abs(traj.x[k:, 3])))
    assert m["chattering_amplitude"] == pytest.approx(peak, rel=1e-12)
    assert m["u_ripple"] == pytest.approx(np.ptp(traj.u[k:-1]), rel=1e-12)
    # the batch reports the same numbers through the same function
    res = run_batch(PEND, ctrl, X0[None], t_final=3.0, dt=1e-3, stop_on_converge=False)
    bm = res.metrics()
    for key in ("settling_time", "chattering_amplitude", "u_ripple", "control_energy"):
        assert bm[key][0] == pytest.approx(m[key], rel=1e-12), key


def test_decimated_recording_keeps_the_metrics_and_the_end():
    full = simulate(PEND, CTRL, X0, t_final=1.0, dt=1e-3)
    dec = simulate(PEND, CTRL, X0, t_final=1.0, dt=1e-3, record_every=7)
    np.testing.assert_array_equal(dec.t[:-1], full.t[::7])
    np.testing.assert_array_equal(dec.x[-1], full.x[-1])
    assert dec.t[-1] == full.t[-1]
    assert dec.metrics() == full.metrics()
    assert dec.status == full.status


def test_a_recording_too_large_is_refused_with_its_size_and_the_fix():
    with pytest.raises(ValueError, match=r"needs 12,000,000,240 bytes.*--record-every 12"):
        simulate(PEND, CTRL, X0, t_final=1000.0, dt=1e-5)
    with pytest.raises(ValueError, match="record_every must be a whole number"):
        simulate(PEND, CTRL, X0, t_final=0.1, dt=1e-3, record_every=0)


def test_a_batch_too_large_is_refused_before_allocating():
    with pytest.raises(ValueError, match=r"10,000,000,000 cases needs .* bytes"):
        check_batch_size(10**10)
    with pytest.raises(ValueError, match="whole number"):
        check_batch_size(2.5)
    with pytest.raises(ValueError, match="cases needs"):
        run_batch(PEND, CTRL, np.zeros((10, 4)), t_final=0.1, dt=1e-3, max_bytes=100)


def test_kernel_cache_is_verified_before_use(tmp_path, monkeypatch):
    """The generated module is rewritten when its file differs from what hsmc generates, and
    numba files the manifest does not vouch for are removed before anything is imported."""
    from hsmc.sim import kernel_cache

    monkeypatch.setenv("HSMC_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(kernel_cache, "_LOADED", {})
    pieces = (PEND.affine_kernel, CTRL.spec.law, CTRL.spec.advance, _none_kernel())
    text, modules = kernel_cache.generated_text(*pieces)
    stem = f"hsmc_loop_{kernel_cache.key_of(text, modules)}"
    d = tmp_path / "kernels"
    (d / "__pycache__").mkdir(parents=True)
    (d / f"{stem}.py").write_text("raise SystemExit('tampered')\n")
    planted = d / "__pycache__" / f"{stem}.loop-1.py311.nbi"
    planted.write_bytes(b"not a pickle hsmc wrote")
    mod = kernel_cache.load(*pieces)
    assert mod is not None and (d / f"{stem}.py").read_text() == text
    assert not planted.exists()
    # another built-in law is the same module (every built-in law in one, chosen at run
    # time); the lanes kernel's module holds one law: another law's is another key
    other = kernel_cache.generated_text(PEND.affine_kernel, _smc_law(), CTRL.spec.advance,
                                        _none_kernel())  # fmt: skip
    assert kernel_cache.key_of(*other) == kernel_cache.key_of(text, modules)
    lanes = [kernel_cache.generated_text(PEND.affine_kernel, law, CTRL.spec.advance,
                                         _none_kernel(), lanes=True)
             for law in (CTRL.spec.law, _smc_law())]  # fmt: skip
    assert kernel_cache.key_of(*lanes[0]) != kernel_cache.key_of(*lanes[1])
    assert kernel_cache.key_of(*lanes[0]) != kernel_cache.key_of(text, modules)
    # a piece that cannot be imported by name is not cached (compiled for the process)
    assert kernel_cache.load(PEND.affine_kernel, lambda *a: a, CTRL.spec.advance,
                             _none_kernel()) is None  # fmt: skip


def _none_kernel():
    from hsmc.sim import disturbance

    return disturbance.make(None).kernel


def _smc_law():
    return control.get("smc-smc", PEND).spec.law


def test_a_second_process_loads_the_compiled_loop_from_the_cache(monkeypatch):
    import os
    import subprocess
    import sys

    # numba's loop here too: a library another test built (from the shipped IR, numba
    # compiling nothing) would run instead, and leave numba's loop uncompiled
    monkeypatch.setenv("HSMC_AOT", "0")
    simulate(PEND, CTRL, X0, t_final=0.01, dt=1e-3)  # compiled (and cached) in this process
    code = (
        "from hsmc import control, sim, systems; from hsmc.sim.compose import build;"
        "p = systems.get('pendubot'); c = control.get('pfl-smc', p, switch='sat:0.05');"
        "sim.simulate(p, c, [0.4, 0.2, -0.55, 0.2], t_final=0.01, dt=1e-3);"
        "k = build(p.affine_kernel, c.spec.law, c.spec.advance,"
        " sim.disturbance.make(None).piece, True);"
        "s = k.loop.stats; print(sum(s.cache_hits.values()), sum(s.cache_misses.values()))"
    )
    # HSMC_AOT=0: the numba loop, not an ahead-of-time one another test may have built
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True,
        env={**os.environ, "HSMC_AOT": "0"},
    )  # fmt: skip
    assert out.returncode == 0, out.stderr
    hits, misses = map(int, out.stdout.split())
    assert hits >= 1 and misses == 0
