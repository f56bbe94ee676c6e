"""Every built-in disturbance through one compiled piece (``disturbance.builtin``, the kind a
run-time argument): the same bits as each kind's own kernel, and one module per system and
law whatever the disturbance."""

import numpy as np
import pytest

from hsmc import control, systems
from hsmc.jit import numba as load_numba
from hsmc.sim import disturbance as D
from hsmc.sim import kernel_cache, simulate
from hsmc.sim.batch import build_batch, run_batch
from hsmc.sim.compose import build, build_lanes
from hsmc.sim.kernel import kernel_affine

PEND = systems.get("pendubot")
CTRL = control.get("pfl-smc", PEND, switch="sat:0.05")
X0 = [0.4, 0.2, -0.55, 0.2]
# every kind, with parameters away from the defaults; pulses with one, three and no pulse
CASES = [
    D.make("none"),
    D.make("paper-sin", amplitude=0.7),
    D.make("paper-varying", amplitude=3.0, frequency=1.3),
    D.make("constant", d1=0.2, d2=-0.15),
    D.make("pulses", width=0.1, time=0.3, a1=2.0, a2=-1.0),
    D.pulses([0.05, 0.2, 1.0, -2.0, 0.5, -0.5, 0.25, 0.9, 3.0, 1.5]),
    D.pulses([0.05]),
]
IDS = ["none", "paper-sin", "paper-varying", "constant", "pulse", "three-pulses", "no-pulse"]


def test_the_kinds_are_the_named_disturbances_in_order():
    assert set(D.KINDS) == set(D.NAMED)
    for i, name in enumerate(D.KINDS):
        dist = D.make(name)
        assert dist.kind == i and dist.piece is D.builtin
        kdp = dist.kernel_dp()
        assert kdp[0] == i and np.array_equal(kdp[1 : 1 + dist.dp.size], dist.dp)
        width = D.NONE_WIDTH if name == "none" else max(D.KERNEL_DP_MIN, dist.dp.size + 1)
        assert kdp.size == width
    rows = D.pulses_dp(np.random.default_rng(0), 3, 2, 1.0, (0.0, 1.0), 0.05)
    k = D.pulses(rows[0]).kernel_dp(rows)
    assert k.shape == (3, 8) and np.all(k[:, 0] == 4.0) and np.array_equal(k[:, 1:], rows)


def test_a_user_callable_keeps_its_own_plain_kernel():
    dist = D.make(lambda x, t: (0.1 * x[0], t))
    assert dist.kind is None and dist.piece is dist.kernel
    assert dist.kernel_dp() is dist.dp
    assert dist.piece(2.0, 3.0, 0.0, 0.0, 0.0, dist.kernel_dp()) == (0.30000000000000004, 2.0)


@pytest.mark.parametrize("dist", CASES, ids=IDS)
def test_the_one_piece_gives_each_kinds_bits(dist):
    """Compiled ``builtin`` (the kind read from an array, and from a tuple as the lanes pass
    it) against the kind's own kernel compiled alone, and plain against plain, at random
    points."""
    numba = load_numba()
    own = numba.njit(dist.kernel)
    one = numba.njit(D.builtin)
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(0, 2, 200), rng.normal(0, 2, (200, 4))])
    kdp = dist.kernel_dp()
    for t, x1, x2, x3, x4 in pts:
        want = own(t, x1, x2, x3, x4, dist.dp)
        assert one(t, x1, x2, x3, x4, kdp) == want
        assert one(t, x1, x2, x3, x4, tuple(kdp)) == want
        # plain against plain (NumPy's exp and numba's may differ in the last bit)
        assert D.builtin(t, x1, x2, x3, x4, kdp) == dist.kernel(t, x1, x2, x3, x4, dist.dp)
    if dist.name == "pulses" and dist.dp.size > 1:  # the pulses are felt: not all zero
        assert any(one(t, 0.0, 0.0, 0.0, 0.0, kdp) != (0.0, 0.0) for t in pts[:, 0])


@pytest.fixture
def fresh_build():
    """``compose.build``, ``build_lanes`` and ``build_batch`` forget the kernels of earlier
    tests (and this test's, after it): the modules are loaded again, whatever ran before."""
    for f in (build, build_lanes, build_batch):
        f.cache_clear()
    yield
    for f in (build, build_lanes, build_batch):
        f.cache_clear()


def test_one_compiled_module_for_every_kind(monkeypatch, fresh_build):
    """``simulate`` and ``run_batch`` (lanes and one case at a time) of every kind load the
    same two cached modules (from the session's cache: compiled once in a suite): the
    module of every built-in law, and the lanes' module of this law; the batch gives
    ``simulate``'s final states."""
    monkeypatch.setattr(kernel_cache, "_LOADED", {})
    monkeypatch.setenv("HSMC_AOT", "0")  # numba's loop: the module itself
    kw = dict(t_final=0.5, dt=1e-3)
    x0 = np.array(X0) + np.linspace(-0.02, 0.02, 6)[:, None]
    for dist in CASES:
        tr = simulate(PEND, CTRL, X0, disturbance=dist, stop_on_converge=False, **kw)
        assert tr.info["disturbance"] == dist.name
        for vector in (True, False, None):
            b = run_batch(PEND, CTRL, np.vstack([X0, x0]), disturbance=dist, vector=vector,
                          stop_on_converge=False, **kw)  # fmt: skip
            assert b.info["vector"] is (vector if vector is not None else dist.name != "pulses")
            np.testing.assert_array_equal(b.final[0], tr.x[-1])
    pieces = (kernel_affine(PEND.affine_kernel), CTRL.spec.law, CTRL.spec.advance, D.builtin)
    stems = {kernel_cache._named(*pieces, lanes)[1] for lanes in (False, True)}
    assert len(stems) == 2 and set(kernel_cache._LOADED) == stems


@pytest.mark.slow
@pytest.mark.parametrize("dist", CASES[:6], ids=IDS[:6])
def test_every_kind_through_the_one_kernel_equals_its_own_module(dist, monkeypatch):
    """Whole trajectories: ``simulate`` (the one module) against today's path, a module
    compiled for the kind's own kernel and its vector as it is, bit for bit (one
    compilation per kind: the slow pass)."""
    kw = dict(t_final=2.0, dt=1e-3, stop_on_converge=False, disturbance=dist, jit=True)
    one = simulate(PEND, CTRL, X0, **kw)
    with monkeypatch.context() as m:
        m.setattr(D.Disturbance, "piece", property(lambda self: self.kernel))
        m.setattr(D.Disturbance, "kernel_dp", lambda self, dp=None: self.dp)
        own = simulate(PEND, CTRL, X0, **kw)
    assert one.status == own.status
    np.testing.assert_array_equal(one.x, own.x)
    np.testing.assert_array_equal(one.u, own.u)
    np.testing.assert_array_equal(one.s, own.s)
