"""python-control both ways: linearization, LQR, plants and controllers as I/O systems."""

import control as ct
import numpy as np
import pytest

from hsmc import control, interop, sim, systems
from hsmc.control.baselines import lqr as lqr_mod

PEND = systems.get("pendubot")
FUR = systems.get("furuta")
X0 = [0.4, 0.2, -0.55, 0.2]


@pytest.mark.parametrize("system", [PEND, FUR])
def test_linearize_against_finite_differences(system):
    """Away from the equilibrium, with an input: the exact Jacobian against central
    differences of ``MechanicalSystem.dynamics``."""
    x, u, h = np.array([0.2, -0.3, 0.4, 0.5]), 0.7, 1e-6
    lin = system.linearize(x, u)
    assert isinstance(lin, ct.StateSpace)
    assert lin.state_labels == ["x1", "x2", "x3", "x4"] and lin.input_labels == ["u"]
    A_fd = np.column_stack(
        [
            (system.dynamics(x + h * e, u) - system.dynamics(x - h * e, u)) / (2 * h)
            for e in np.eye(4)
        ]
    )
    B_fd = (system.dynamics(x, u + h) - system.dynamics(x, u - h)) / (2 * h)
    np.testing.assert_allclose(lin.A, A_fd, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(lin.B.ravel(), B_fd, rtol=1e-6, atol=1e-8)
    np.testing.assert_array_equal(lin.C, np.eye(4))
    np.testing.assert_array_equal(lin.D, np.zeros((4, 1)))


def test_hsmc_lqr_is_python_controls_lqr_on_the_linearization():
    Q, R = np.diag([3.0, 0.5, 7.0, 0.2]), 2.0
    ctrl = control.get("lqr", PEND, q1=3.0, q2=0.5, q3=7.0, q4=0.2, r=2.0)
    K, _, _ = ct.lqr(PEND.linearize(), Q, R)
    off = 4 + len(lqr_mod.PARAMETERS)
    np.testing.assert_allclose(ctrl.gains_vector[off : off + 4], np.ravel(K), rtol=1e-10)


def test_continuous_closed_loop_matches_hsmcs_adaptive_run():
    """python-control's input_output_response (RK45, rtol 1e-10) on the exported closed loop
    against ``simulate(method="RK45")`` (rtol 1e-8): both integrate the same continuous
    law (sat switching); they agree to 1e-6 over 2 s."""
    ctrl = control.get("pfl-smc", PEND, switch="sat:0.05")
    loop = interop.closed_loop_iosys(PEND, ctrl)
    assert loop.state_labels[:4] == [f"plant_x{i}" for i in range(1, 5)]
    T = np.linspace(0.0, 2.0, 201)
    r = ct.input_output_response(
        loop, T, 0.0, sim.augmented_x0(X0), solve_ivp_kwargs=dict(rtol=1e-10, atol=1e-12)
    )
    traj = sim.simulate(PEND, ctrl, X0, t_final=2.0, dt=1e-2, method="RK45")
    np.testing.assert_allclose(r.states.T, traj.x, rtol=0, atol=1e-6)
    np.testing.assert_allclose(r.outputs[4], traj.u, rtol=0, atol=1e-5)


@pytest.mark.parametrize("n_sub", [1, 5])
def test_sampled_closed_loop_matches_simulate_exactly(n_sub):
    """The sampled export (plant: the kernel's held-input RK4; controller: the law's
    ``advance``) under python-control's discrete simulation equals hsmc's fixed-step loop,
    disturbance included, to rounding."""
    ctrl = control.get("smc-smc", PEND, switch="sat:0.05")
    x0, period = [0.4, 0.3, -0.65, 0.31], 5e-3
    loop = interop.closed_loop_iosys(PEND, ctrl, disturbance="paper-sin", dt=period, n_sub=n_sub)
    T = np.arange(201) * period
    r = ct.input_output_response(loop, T, 0.0, sim.augmented_x0(x0))
    traj = sim.simulate(
        PEND, ctrl, x0, t_final=1.0, dt=period / n_sub, control_period=period,
        disturbance="paper-sin",
    )  # fmt: skip
    np.testing.assert_allclose(r.states.T, traj.x, rtol=0, atol=1e-12)
    np.testing.assert_allclose(r.outputs[4], traj.u, rtol=0, atol=1e-10)


def test_exported_law_stops_on_the_singular_set():
    """From x1d(0) = 0 (docs/method.md, section 5) the exported loop raises where
    ``simulate`` stops: the same time and the same divisor."""
    ctrl = control.get("pfl-smc", PEND)
    traj = sim.simulate(PEND, ctrl, X0, t_final=1.0, dt=1e-3, x1d0=0.0, dx1d0=0.0)
    assert traj.status == "singular"
    loop = interop.closed_loop_iosys(PEND, ctrl, dt=1e-3)
    with pytest.raises(sim.SingularLaw) as err:
        ct.input_output_response(loop, np.arange(1001) * 1e-3, 0.0, [*X0, 0.0, 0.0])
    assert err.value.t == pytest.approx(traj.t_event, abs=1e-12)
    assert f"code {err.value.code}" in str(err.value)
    assert ("g1" if err.value.code == 1 else "alpha g2/g1 + 1") in traj.reason


def test_refusals():
    with pytest.raises(ValueError, match="sgn"):
        interop.controller_iosys(control.get("pfl-smc", PEND))  # continuous sgn
    with pytest.raises(ValueError, match="discrete internal state"):
        interop.controller_iosys(control.get("switching", PEND))
    with pytest.raises(ValueError, match="n_sub"):
        interop.plant_iosys(PEND, dt=1e-3, n_sub=0)
    with pytest.raises(ValueError, match="x must be 4 finite"):
        PEND.linearize([0.0, 0.0, np.nan, 0.0])
