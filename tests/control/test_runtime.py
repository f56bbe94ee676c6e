"""RuntimeController: an hsmc law in loops hsmc does not run, matching ``simulate``."""

import math

import control as ct
import numpy as np
import pytest

from hsmc import control, interop, sim, systems
from hsmc.runtime import RuntimeController, wrap_angle

PEND = systems.get("pendubot")
X0 = [0.4, 0.2, -0.55, 0.2]
PEND_GAINS = control.get("pfl-smc", PEND).gains


def rk4_step(system, x, u, h):
    """A plain RK4 step with the input held, on ``MechanicalSystem.dynamics`` (not the
    kernel's step)."""
    f = lambda z: system.dynamics(z, u)  # noqa: E731
    a = f(x)
    b = f(x + 0.5 * h * a)
    c = f(x + 0.5 * h * b)
    d = f(x + h * c)
    return x + h / 6.0 * (a + 2 * b + 2 * c + d)


def outside_loop(system, rc, x0, t_final, period, n_sub):
    """Another project's simulator: RK4 with the input held, the law called once a period."""
    x = np.asarray(x0, float)
    rc.reset(x)
    xs, us, statuses = [x], [], []
    for _ in range(int(round(t_final / period))):
        u, status = rc.step(x, period)
        statuses.append(status)
        for _ in range(n_sub):
            x = rk4_step(system, x, u, period / n_sub)
        xs.append(x)
        us.append(u)
    return np.array(xs), np.array(us), statuses


@pytest.mark.parametrize(
    "name,switch,n_sub,jit",
    [("pfl-smc", "sat:0.05", 1, True), ("smc-smc", "sgn", 4, False), ("lqr", "sgn", 2, False)],
)
def test_plain_rk4_loop_matches_simulate(name, switch, n_sub, jit):
    """Compiled law against the compiled kernel; the others on the plain path (the same
    functions uncompiled, cheaper to test)."""
    ctrl = control.get(name, PEND, switch=switch)
    period = 2e-3
    rc = RuntimeController(ctrl, jit=jit)
    xs, us, statuses = outside_loop(PEND, rc, X0, 1.0, period, n_sub)
    traj = sim.simulate(
        PEND, ctrl, X0, t_final=1.0, dt=period / n_sub, control_period=period, jit=jit
    )
    assert all(s.ok and not s.saturated for s in statuses)
    # the same held-input RK4 loop: equal to rounding (plain NumPy plant against the kernel)
    np.testing.assert_allclose(xs, traj.x[:, :4], rtol=0, atol=1e-12)
    np.testing.assert_allclose(us, traj.u[:-1], rtol=0, atol=1e-10)


def test_python_control_plant_in_the_loop_matches_simulate():
    """The plant simulated by python-control (continuous, RK45 at rtol 1e-10, one call per
    sample with the input held), the law by the RuntimeController: equal to hsmc's
    fixed-step loop (RK4 at 1e-4 s inside 2 ms holds) to its integration error."""
    ctrl = control.get("smc-smc", PEND, switch="sat:0.05")
    plant = interop.plant_iosys(PEND, disturbance="paper-sin", jit=False)
    period, x = 2e-3, np.array([0.4, 0.3, -0.65, 0.31])
    rc = RuntimeController(ctrl, jit=False)
    rc.reset(x)
    xs = [x]
    for _ in range(150):
        u, status = rc.step(x, period)
        assert status.ok
        r = ct.input_output_response(
            plant, [0.0, period], [u, u], x, solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-12)
        )
        x = r.states[:, -1]
        xs.append(x)
    traj = sim.simulate(
        PEND,
        ctrl,
        xs[0],
        t_final=0.3,
        dt=1e-4,
        control_period=period,
        disturbance="paper-sin",
        jit=False,
    )
    np.testing.assert_allclose(np.array(xs), traj.x[:, :4], rtol=0, atol=1e-8)


def test_python_control_sampled_plant_exact():
    """The sampled plant of interop (the kernel's RK4 step) under python-control's discrete
    simulation, one sample per call: equal to ``simulate`` to rounding."""
    ctrl = control.get("pfl-smc", PEND, switch="sat:0.05")
    period = 1e-3
    plant = interop.plant_iosys(PEND, dt=period)
    x = np.array(X0)
    rc = RuntimeController(ctrl)
    rc.reset(x)
    xs = [x]
    for k in range(200):
        u, _ = rc.step(x, period)
        r = ct.input_output_response(plant, np.array([k, k + 1]) * period, [u, u], x)
        x = r.states[:, -1]
        xs.append(x)
    traj = sim.simulate(PEND, ctrl, X0, t_final=0.2, dt=period)
    np.testing.assert_allclose(np.array(xs), traj.x[:, :4], rtol=0, atol=1e-12)


def test_singular_set_is_never_a_silent_zero():
    """From x1d(0) = 0 the pendubot crosses the singular set (docs/method.md, section 5):
    the status says so at the sample where ``simulate`` stops, and each policy acts."""
    ctrl = control.get("pfl-smc", PEND)
    traj = sim.simulate(PEND, ctrl, X0, t_final=1.0, dt=1e-3, x1d0=0.0, dx1d0=0.0)
    assert traj.status == "singular"
    results = {}
    for policy in ("hold", "zero"):
        rc = RuntimeController(ctrl, on_singular=policy)
        rc.reset(X0, x1d0=0.0, dx1d0=0.0)
        x = np.array(X0)
        while True:
            u, status = rc.step(x, 1e-3)
            if not status.ok:
                break
            last_ok = u
            x = rk4_step(PEND, x, u, 1e-3)
        assert status.t == pytest.approx(traj.t_event, abs=1e-12)
        assert status.code == 2 and "alpha g2/g1 + 1" in status.reason
        assert policy in status.reason and math.isnan(status.u_command)
        results[policy] = (u, last_ok)
    assert results["hold"][0] == results["hold"][1] != 0.0  # the last input, held
    assert results["zero"][0] == 0.0
    rc = RuntimeController(ctrl, on_singular="raise")
    rc.reset(traj.x[-1])  # the state simulate stopped at, its x5, x6 included
    with pytest.raises(sim.SingularLaw):
        rc.step(traj.x[-1, :4], 1e-3)


def test_input_limit_is_reported_and_told_to_the_law():
    ctrl = control.get("smc-smc", PEND, switch="sat:0.05")
    u_free = ctrl(0.0, sim.augmented_x0(X0))[0]
    limit = 0.5 * abs(u_free)
    rc = RuntimeController(ctrl, u_max=limit)
    # the law runs with the limit and its anti-windup; the controller given is unchanged
    assert rc.controller.u_max == limit and rc.controller.anti_windup
    assert ctrl.u_max is None and not ctrl.anti_windup
    rc.reset(X0)
    u, status = rc.step(X0, 1e-3)
    assert status.ok and status.saturated
    assert u == math.copysign(limit, u_free)
    assert abs(status.u_command) <= limit


def test_a_limit_never_winds_up_silently():
    """Issue 21: Fig. 5's law (smc-smc, sat:0.05) limited to 5 N m by the runtime diverged
    in 0.4 s with the unlimited command reaching 1e9 and status.ok True. Told the limit, it
    runs what control.get(..., u_max=5, anti_windup=True) runs in simulate."""
    x0 = [0.4, 0.3, -0.65, 0.31]
    ctrl = control.get("smc-smc", PEND, switch="sat:0.05")
    rc = RuntimeController(ctrl, u_max=5.0, jit=False)
    xs, us, statuses = outside_loop(PEND, rc, x0, 3.0, 1e-3, 1)
    assert all(s.ok for s in statuses)
    assert max(abs(s.u_command) for s in statuses) <= 5.0
    assert np.max(np.abs(xs[-1])) < 1e-2
    told = control.get("smc-smc", PEND, switch="sat:0.05", u_max=5.0, anti_windup=True)
    traj = sim.simulate(PEND, told, x0, t_final=3.0, dt=1e-3, jit=False)
    np.testing.assert_allclose(xs, traj.x[:, :4], rtol=0, atol=1e-12)


def test_a_limit_on_a_law_without_anti_windup():
    from hsmc.control import LawSpec
    from hsmc.control.pfl_smc import PARAMETERS, law

    # a law that integrates its desired trajectory with no limits of its own: refused
    spec = LawSpec("bare", "bare Theorem 1", law, PARAMETERS)
    bare = control.Controller(spec, PEND, **PEND_GAINS)
    with pytest.raises(ValueError, match=r"bare integrates its desired trajectory.*u_max = 2"):
        RuntimeController(bare, u_max=2.0)
    # LQR holds no integrator: limited outside, nothing to wind up
    lqr = control.get("lqr", PEND)
    rc = RuntimeController(lqr, u_max=0.1)
    assert rc.controller is lqr
    rc.reset(X0)
    u, status = rc.step(X0, 1e-3)
    assert abs(u) == 0.1 and status.saturated and abs(status.u_command) > 0.1


def test_the_controllers_own_limit_is_reported():
    """A controller that limits its input itself (anti-windup): the runtime reports the
    samples at the limit, and reproduces simulate's run of that controller."""
    ctrl = control.get("pfl-smc", PEND, switch="sat:0.05", u_max=2.5, anti_windup=True)
    rc = RuntimeController(ctrl, jit=False)
    xs, us, statuses = outside_loop(PEND, rc, X0, 0.3, 2e-3, 1)
    traj = sim.simulate(PEND, ctrl, X0, t_final=0.3, dt=2e-3, jit=False)
    np.testing.assert_allclose(xs, traj.x[:, :4], rtol=0, atol=1e-12)
    at_limit = [s.saturated for s in statuses]
    assert any(at_limit) and at_limit == [abs(u) >= 2.5 for u in us]
    assert np.max(np.abs(us)) == 2.5


def test_angle_wrapping():
    ctrl = control.get("pfl-smc", PEND, switch="sat:0.05")
    y = np.array([0.3, 0.1, -0.4, 0.2])
    ref = RuntimeController(ctrl)
    ref.reset(y)
    u_ref, _ = ref.step(y, 1e-3)
    for shift in (
        [2 * math.pi, 0, 0, 0],
        [0, 0, -4 * math.pi, 0],
        [2 * math.pi, 0, 2 * math.pi, 0],
    ):
        rc = RuntimeController(ctrl, wrap=True)
        rc.reset(y)  # x1d(0) in the wrapped coordinate
        u, status = rc.step(y + np.array(shift), 1e-3)
        assert status.ok and u == pytest.approx(u_ref, abs=1e-9)
    # not asked: no wrapping
    rc = RuntimeController(ctrl)
    rc.reset(y)
    assert rc.step(y + np.array([0, 0, 2 * math.pi, 0]), 1e-3)[0] != pytest.approx(u_ref)
    assert wrap_angle(math.pi + 0.1) == pytest.approx(-math.pi + 0.1)


def test_bad_input_is_refused():
    ctrl = control.get("pfl-smc", PEND)
    with pytest.raises(ValueError, match="on_singular"):
        RuntimeController(ctrl, on_singular="ignore")
    with pytest.raises(ValueError, match="u_max"):
        RuntimeController(ctrl, u_max=-1.0)
    with pytest.raises(ValueError, match="wrap"):
        RuntimeController(ctrl, wrap=(True,))
    rc = RuntimeController(ctrl)
    with pytest.raises(RuntimeError, match="reset"):
        rc.step(X0, 1e-3)
    rc.reset(X0)
    with pytest.raises(ValueError, match="finite"):
        rc.step([0.1, np.nan, 0.0, 0.0], 1e-3)
    with pytest.raises(ValueError, match="dt"):
        rc.step(X0, 0.0)


@pytest.mark.parametrize("dt", [1e300, math.inf, math.nan, -1e-3, 11.0, True, "1e-3"])
def test_a_refused_step_changes_no_state(dt):
    """Issue 27: step(y, dt=1e300) drove the state to -inf; a refused reset(t0=nan) still
    changed the desired state."""
    ctrl = control.get("pfl-smc", PEND, switch="sat:0.05")
    rc = RuntimeController(ctrl, jit=False)
    rc.reset(X0)
    rc.step(X0, 1e-3)
    before = (rc.state.tolist(), rc.t, rc.u, rc.zeta)
    with pytest.raises(ValueError, match=r"dt must be a number of seconds in \(0, 10\]"):
        rc.step(X0, dt)
    with pytest.raises(ValueError, match="finite"):
        rc.step([0.1, math.inf, 0.0, 0.0], 1e-3)
    assert (rc.state.tolist(), rc.t, rc.u, rc.zeta) == before
    # and the next step is the one it would have been
    ref = RuntimeController(ctrl, jit=False)
    ref.reset(X0)
    ref.step(X0, 1e-3)
    assert rc.step(X0, 1e-3)[0] == ref.step(X0, 1e-3)[0]


@pytest.mark.parametrize("t0", [math.nan, math.inf, "0"])
def test_a_refused_reset_changes_no_state(t0):
    ctrl = control.get("pfl-smc", PEND, switch="sat:0.05")
    rc = RuntimeController(ctrl, jit=False)
    rc.reset(X0)
    rc.step(X0, 1e-3)
    before = (rc.state.tolist(), rc.t, rc.u, rc.zeta)
    with pytest.raises(ValueError, match="t0 must be a finite number"):
        rc.reset([0.1, 0.0, 0.2, 0.0], t0=t0)
    with pytest.raises(ValueError, match="finite"):
        rc.reset([0.1, 0.0, math.nan, 0.0])
    assert (rc.state.tolist(), rc.t, rc.u, rc.zeta) == before


@pytest.mark.parametrize(
    "estimator",
    [
        "difference",
        sim.estimators.Estimator("filtered", order=2, cutoff_hz=60.0),
        sim.estimators.Estimator("levant", order=1, L=200.0),
        "kalman",
    ],
    ids=lambda e: getattr(e, "kind", e),
)
def test_an_estimator_in_the_loop_matches_simulate(estimator):
    """Issue 21.1: the simulator's estimators run in RuntimeController too. Another
    project's RK4 loop reads 65,536-count encoders and gives only the angles; the law sees
    the estimator's state (``rc.seen``), as ``simulate`` with ``Imperfections(velocity=
    ...)`` runs it: the same estimates (``traj.y``), inputs and states."""
    from hsmc.sim.imperfections import Imperfections

    # Levant with L = 200: L = 50 (its default) does not hold the paper's x(0)
    period, q = 1e-3, 2 * math.pi / 65536
    ctrl = control.get("pfl-smc", PEND, switch="sat:0.05")
    rc = RuntimeController(ctrl, estimator=estimator, period=period, quantum=q)
    x = np.asarray(X0, float)
    rc.reset(x)
    xs, us, seen = [x], [], []
    for _ in range(500):
        counts = np.round(x[[0, 2]] / q) * q  # the encoders; the rates are not measured
        u, status = rc.step([counts[0], 0.0, counts[1], 0.0], period)
        assert status.ok
        seen.append(rc.seen)
        x = rk4_step(PEND, x, u, period)
        xs.append(x)
        us.append(u)
    imp = Imperfections(counts_per_rev=65536, velocity=estimator)
    traj = sim.simulate(
        PEND, ctrl, X0, t_final=0.5, dt=period, control_period=period, imperfections=imp
    )
    np.testing.assert_allclose(np.array(seen), traj.y[:-1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(us, traj.u[:-1], rtol=0, atol=1e-9)
    np.testing.assert_allclose(xs, traj.x[:, :4], rtol=0, atol=1e-9)
    # the estimate is not the true rate (quantized angles), and not what was passed in
    assert np.all(np.isfinite(seen)) and np.max(np.abs(np.array(seen)[:, 1] - traj.x[:-1, 1])) > 0


def test_an_estimator_is_refused_without_its_period():
    ctrl = control.get("pfl-smc", PEND, switch="sat:0.05")
    with pytest.raises(ValueError, match="give period"):
        RuntimeController(ctrl, estimator="filtered")
    with pytest.raises(ValueError, match="estimator must be one of"):
        RuntimeController(ctrl, estimator="gyro", period=1e-3)
    with pytest.raises(ValueError, match="quantum must be"):
        RuntimeController(ctrl, estimator="kalman", period=1e-3, quantum=-1.0)
    rc = RuntimeController(ctrl, estimator="difference", period=1e-3)
    rc.reset(X0)
    with pytest.raises(ValueError, match="differs from the difference estimator's period"):
        rc.step(X0, 2e-3)
    u, _ = rc.step(X0, 1e-3)  # the refused step changed nothing: the first sample, rate 0
    assert rc.seen.tolist() == [X0[0], 0.0, X0[2], 0.0]
