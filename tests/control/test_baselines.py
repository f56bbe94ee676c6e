"""The baselines: LQR (+ Lyapunov redesign), ref. [28]'s switching controller, classic HSMC."""

import control as ct
import numpy as np
import pytest
from scipy.linalg import expm

from hsmc import control, design, sim, systems
from hsmc.control.baselines import lqr as lqr_mod


@pytest.fixture(scope="module")
def pendubot():
    return systems.get("pendubot")


def law_at(ctrl, x, t=0.1, x5=0.0, x6=0.0):
    """(u, zeta, s, S, code) of the controller at plant state x (x5, x6 given)."""
    return ctrl(t, np.r_[np.asarray(x, float), x5, x6])


def test_lqr_gain_and_lyapunov_matrix_against_python_control(pendubot):
    ctrl = control.get("lqr", pendubot, q1=3.0, q2=0.5, q3=7.0, q4=0.2, r=2.0)
    A, B = design.linearization(pendubot)
    Q, R = np.diag([3.0, 0.5, 7.0, 0.2]), 2.0
    K, S, _ = ct.lqr(A, B, Q, R)  # independent: the Riccati solution S
    off = 4 + len(lqr_mod.PARAMETERS)
    np.testing.assert_allclose(ctrl.gains_vector[off : off + 4], np.ravel(K), rtol=1e-8)
    # the closed loop's Lyapunov matrix equals the Riccati solution for the LQR gain
    P = ctrl.gains_vector[off + 4 : off + 20].reshape(4, 4)
    np.testing.assert_allclose(P, S, rtol=1e-6)
    x = np.array([0.05, -0.1, 0.02, 0.3])
    u, zeta, V, v, code = law_at(ctrl, x)
    assert (zeta, v, code) == (0.0, 0.0, 0)
    assert u == pytest.approx(-float(np.ravel(K) @ x), rel=1e-12)
    assert V == pytest.approx(float(x @ S @ x), rel=1e-6)


def test_lyapunov_redesign_is_khalils_term(pendubot):
    eta, eps = 0.3, 0.05
    ctrl = control.get("lqr", pendubot, eta_lyap=eta, eps_lyap=eps)
    plain = control.get("lqr", pendubot)
    for x in ([0.01, 0.0, -0.01, 0.02], [0.2, -0.3, 0.1, 0.5], [-1e-4, 0.0, 0.0, 0.0]):
        f1, f2, g1, g2 = pendubot.affine(x)
        b = np.array([0.0, g1, 0.0, g2])
        # w = dV/dx b by central differences of V (the law's s output)
        h = 1e-6
        grad = np.array(
            [
                (law_at(plain, x + h * e)[2] - law_at(plain, x - h * e)[2]) / (2 * h)
                for e in np.eye(4)
            ]
        )
        w = grad @ b
        expected = -eta * np.clip(eta * w / eps, -1.0, 1.0)
        u, _, _, v, _ = law_at(ctrl, x)
        assert v == pytest.approx(expected, rel=1e-5, abs=1e-9)
        assert u == pytest.approx(law_at(plain, x)[0] + expected, rel=1e-9)


def test_lqr_small_motion_follows_the_linear_closed_loop(pendubot):
    ctrl = control.get("lqr", pendubot)
    x0 = np.array([0.01, 0.0, -0.01, 0.0])
    traj = sim.simulate(pendubot, ctrl, x0, t_final=2.0, dt=1e-3)
    A, B = design.linearization(pendubot)
    K = ctrl.gains_vector[4 + len(lqr_mod.PARAMETERS) :][:4]
    x_lin = expm((A - B @ K[None, :]) * 2.0) @ x0
    np.testing.assert_allclose(traj.x[-1, :4], x_lin, atol=2e-4 * np.max(np.abs(x0)) * 10)
    assert np.max(np.abs(traj.x[-1, :4])) < 0.2 * np.max(np.abs(x0))


def test_switching_first_phase_is_collocated_pfl(pendubot):
    ctrl = control.get("switching", pendubot, kp=40.0, kd=9.0, kq=-5.0, kw=2.0, t_switch=3.0)
    x = np.array([0.3, -0.2, 0.4, 0.1])
    u, latch, _, phase, code = law_at(ctrl, x, t=1.0)
    assert (latch, phase, code) == (0.0, 0.0, 0)
    x2dot = pendubot.dynamics(x, u)[1]
    assert x2dot == pytest.approx(-40.0 * 0.3 - 9.0 * -0.2 + 5.0 * 0.4 - 2.0 * 0.1, rel=1e-9)


@pytest.mark.parametrize("name", ["pendubot", "furuta"])
def test_first_phase_placement_against_the_numerical_jacobian(name):
    """The PFL-linearized plant by central differences of the true dynamics under
    u = (v - f1)/g1, and the placed eigenvalues by numpy."""
    from hsmc.control.baselines import switched

    plant = systems.get(name)
    A, b = switched.pfl_linearization(plant)

    def rhs(x, v):
        f1, _, g1, _ = plant.affine(x)
        return plant.dynamics(x, (v - f1) / g1)

    h = 1e-6
    A_num = np.column_stack([(rhs(h * e, 0.0) - rhs(-h * e, 0.0)) / (2 * h) for e in np.eye(4)])
    b_num = (rhs(np.zeros(4), h) - rhs(np.zeros(4), -h)) / (2 * h)
    np.testing.assert_allclose(A, A_num, rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(b, b_num, rtol=1e-6, atol=1e-9)
    poles = [-2.0, -2.4, -2.8, -3.2]
    k = switched.first_phase_gains(plant, poles)
    K = np.array([k["kp"], k["kd"], k["kq"], k["kw"]])
    eig = np.sort(np.linalg.eigvals(A - np.outer(b, K)).real)
    np.testing.assert_allclose(eig, np.sort(poles), rtol=1e-8)
    with pytest.raises(ValueError, match="Re < 0"):
        switched.first_phase_gains(plant, [1.0, -2.0, -3.0, -4.0])


def test_switching_second_phase_latches_and_wraps_angles(pendubot):
    ctrl = control.get("switching", pendubot, t_switch=2.0)
    weights = {k: ctrl.gains[k] for k in ("q1", "q2", "q3", "q4", "r")}
    lqr = control.get("lqr", pendubot, **weights)
    x = np.array([0.1, 0.0, -0.2 - 2 * np.pi, 0.3])  # one turn of the passive link away
    u, latch, _, phase, _ = law_at(ctrl, x, t=2.5)
    assert (latch, phase) == (1.0, 1.0)
    assert u == pytest.approx(law_at(lqr, [0.1, 0.0, -0.2, 0.3])[0], rel=1e-9)
    # state-based switch: inside the level set it switches, and then never switches back
    sb = control.get("switching", pendubot, t_switch=0.0, v_switch=0.01)
    assert law_at(sb, [0.001, 0, 0.001, 0], t=0.5)[1] == 1.0
    far = [0.5, 0.0, 0.5, 0.0]
    assert law_at(sb, far, t=0.6, x5=0.0)[3] == 0.0
    assert law_at(sb, far, t=0.6, x5=1.0)[3] == 1.0
    # at t = 0 the caller's x5 is not taken for the latch
    assert law_at(sb, far, t=0.0, x5=1.0)[3] == 0.0


def test_switching_simulation_switches_at_t_switch(pendubot):
    ctrl = control.get("switching", pendubot, t_switch=0.5)
    traj = sim.simulate(pendubot, ctrl, [0.1, 0.0, -0.1, 0.0], t_final=1.0, dt=1e-3)
    first = traj.t[np.flatnonzero(traj.S == 1.0)[0]]
    assert first == pytest.approx(0.5, abs=1e-9)
    assert np.all(traj.S[traj.t >= 0.5] == 1.0) and np.all(traj.S[traj.t < 0.5] == 0.0)
    assert np.all(traj.x[1:, 4] == traj.S[:-1])  # x5 stores the latch of the previous sample


def test_classic_hsmc_reaching_law(pendubot):
    ctrl = control.get("classic-hsmc", pendubot, switch="sat:0.5")
    g = ctrl.gains
    for x in ([0.05, 0.1, -0.05, 0.2], [-0.1, 0.0, 0.1, -0.3]):
        u, _, s1, S, code = law_at(ctrl, x)
        assert code == 0
        xd = pendubot.dynamics(np.asarray(x), u)
        S_dot = g["alpha"] * (g["c1"] * x[1] + xd[1]) + g["c2"] * x[3] + xd[3]
        expected = -g["k"] * S - g["eta"] * np.clip(S / 0.5, -1, 1)
        assert S_dot == pytest.approx(expected, rel=1e-9, abs=1e-9)
        assert s1 == pytest.approx(g["c1"] * x[0] + x[1])


def test_classic_hsmc_singular_where_alpha_g1_plus_g2_vanishes(pendubot):
    x = np.array([0.0, 0.0, 0.3, 0.0])
    _, _, g1, g2 = pendubot.affine(x)
    ctrl = control.get("classic-hsmc", pendubot, alpha=-g2 / g1)
    assert law_at(ctrl, x)[4] == 3
    assert law_at(ctrl, [0.0, 0.0, 0.0, 0.0])[4] == 0


@pytest.mark.parametrize("name", ["lqr", "switching", "classic-hsmc"])
@pytest.mark.parametrize("system", ["pendubot", "furuta"])
def test_tuned_baselines_converge_from_the_papers_initial_states(name, system):
    """The tuning procedure demands it (on the batch engine at 1 ms); rechecked here with
    simulate at a 10x finer step."""
    from hsmc.tune import baselines as tuning

    plant = systems.get(system)
    switch = "sat:0.05" if control.REGISTRY[name].uses_switch else "sgn"
    ctrl = control.get(name, plant, switch=switch)
    paper, _ = tuning.states(system)
    assert len(paper) >= 1
    for x0 in paper:
        traj = sim.simulate(plant, ctrl, x0, t_final=8.0, dt=1e-4, stop_on_converge=True)
        assert traj.status == "converged", (system, name, x0, traj.reason)


def test_bad_gains_are_named(pendubot):
    with pytest.raises(ValueError, match="r must be > 0"):
        control.get("lqr", pendubot, r=0.0)
    with pytest.raises(ValueError, match="unknown parameter.*'kz'"):
        control.get("switching", pendubot, kz=1.0)
    with pytest.raises(ValueError, match="no default"):
        control.get("classic-hsmc", systems.get("quadrotor-stand"))


def test_registered_for_the_cli():
    assert {"lqr", "switching", "classic-hsmc"} <= set(control.names())


def test_laws_without_a_switching_function_refuse_one():
    plant = systems.get("pendubot")
    for name in ("lqr", "switching"):
        with pytest.raises(ValueError, match=f"controller {name} has no switching function"):
            control.get(name, plant, switch="sat:0.1")


def test_classic_hsmc_singular_reason_names_its_divisor():
    from hsmc.sim.simulate import singular_reason

    ctrl = control.get("classic-hsmc", systems.get("pendubot"))
    assert "alpha g1 + g2" in singular_reason(ctrl, [0, 0, 0, 0, 0, 0], 3)


def test_roa_level_bounds_the_failures_of_the_lqr_stage(pendubot):
    """Below the estimated level the LQR stage balances (rechecked with simulate on fresh
    states of that level set); the experiments' switch level is that estimate, rounded."""
    from hsmc.paper import experiments
    from hsmc.tune import roa_level

    ctrl = control.get("switching", pendubot)
    level = roa_level(pendubot, ctrl, n=60, seed=2)
    assert level > 0
    weights = {k: ctrl.gains[k] for k in ("q1", "q2", "q3", "q4", "r", "eta_lyap", "eps_lyap")}
    stage = control.get("lqr", pendubot, **weights)
    P = stage.gains_vector[4 + 7 + 4 : 4 + 7 + 20].reshape(4, 4)
    rng = np.random.default_rng(7)
    x = rng.normal(size=4)
    x *= np.sqrt(0.5 * level / (x @ P @ x))  # on the level set V = level / 2
    traj = sim.simulate(pendubot, stage, x, t_final=6.0, dt=1e-3, stop_on_converge=True)
    assert traj.status == "converged"
    assert experiments.V_SWITCH <= roa_level(pendubot, ctrl)
