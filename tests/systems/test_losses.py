"""The plant with the rotor's inertia and joint friction (hsmc.systems.losses) against the
pendubot's equations written out by hand, a closed-form damped swing and an energy balance."""

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

from hsmc import systems
from hsmc.systems.losses import COULOMB_SPEED, with_joint_losses

PEND = systems.get("pendubot")
LOSSY = with_joint_losses(PEND)
T1, T2, T3, T4, T5, G = (PEND.params[k] for k in ("theta1", "theta2", "theta3", "theta4",
                                                   "theta5", "g"))  # fmt: skip


def by_hand(x, u, ir, b, fc):
    """x' of the pendubot (46) with a rotor on joint 1 and friction, from Table I's D, C, G."""
    q1, dq1, q2, dq2 = x[0] + np.pi / 2, x[1], x[2], x[3]
    D = np.array([[T1 + T2 + 2 * T3 * np.cos(q2) + ir, T2 + T3 * np.cos(q2)],
                  [T2 + T3 * np.cos(q2), T2]])  # fmt: skip
    h = np.array([-T3 * np.sin(q2) * dq2 * dq1 - T3 * np.sin(q2) * (dq1 + dq2) * dq2,
                  T3 * np.sin(q2) * dq1 * dq1])  # fmt: skip
    grav = np.array([T4 * G * np.cos(q1) + T5 * G * np.cos(q1 + q2), T5 * G * np.cos(q1 + q2)])
    v = np.array([dq1, dq2])
    fric = np.asarray(b) * v + np.asarray(fc) * np.tanh(v / COULOMB_SPEED)
    qdd = np.linalg.solve(D, np.array([u, 0.0]) - h - grav - fric)
    return np.array([dq1, qdd[0], dq2, qdd[1]])


def test_zero_losses_are_the_nominal_plant_and_values_match_the_equations():
    rng = np.random.default_rng(0)
    for _ in range(5):
        x, u = rng.uniform(-1, 1, 4), rng.uniform(-2, 2)
        np.testing.assert_allclose(LOSSY.dynamics(x, u), PEND.dynamics(x, u), rtol=1e-12)
        p = LOSSY.param_vector(
            {"rotor_inertia": 0.02, "b1": 0.1, "b2": 0.03, "fc1": 0.05, "fc2": 0.02}
        )
        want = by_hand(x, u, 0.02, (0.1, 0.03), (0.05, 0.02))
        np.testing.assert_allclose(LOSSY.dynamics(x, u, p), want, rtol=1e-10, atol=1e-12)


def test_a_small_damped_swing_is_the_closed_form():
    """Hanging down (x1 = -pi), 1e-4 rad: the linear swing expm(A t) x0 of M q'' + Bv q' +
    K q = 0, with the rotor in M and the viscous friction in Bv, to 1e-7 over 3 s."""
    ir, b1, b2 = 0.01, 0.05, 0.02
    p = LOSSY.param_vector({"rotor_inertia": ir, "b1": b1, "b2": b2})
    M = np.array([[T1 + T2 + 2 * T3 + ir, T2 + T3], [T2 + T3, T2]])
    K = G * np.array([[T4 + T5, T5], [T5, T5]])
    Minv = np.linalg.inv(M)
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-Minv @ K, -Minv @ np.diag([b1, b2])]])
    d0 = np.array([1e-4, -0.5e-4, 0.0, 0.0])  # (q1, q2, dq1, dq2) offsets

    def rhs(_t, x):
        return LOSSY.dynamics(x, 0.0, p)

    x0 = np.array([-np.pi + d0[0], d0[2], d0[1], d0[3]])
    ts = np.linspace(0, 3, 31)
    sol = solve_ivp(rhs, (0, 3), x0, t_eval=ts, rtol=1e-11, atol=1e-14, method="DOP853")
    for k, t in enumerate(ts):
        d = expm(A * t) @ d0
        got = sol.y[:, k] - np.array([-np.pi, 0, 0, 0])
        np.testing.assert_allclose(got, [d[0], d[2], d[1], d[3]], atol=1e-9)
    # the friction damps the swing: the closed form decays
    assert np.max(np.abs(np.linalg.eigvals(A).real)) > 0.1


def test_coulomb_and_viscous_friction_dissipate_the_energy_they_should():
    """E(0) - E(T) equals the friction's work, integrated beside the motion (a large swing)."""
    vals = {"rotor_inertia": 0.005, "b1": 0.02, "b2": 0.01, "fc1": 0.03, "fc2": 0.01}
    p = LOSSY.param_vector(vals)
    b = np.array([vals["b1"], vals["b2"]])
    fc = np.array([vals["fc1"], vals["fc2"]])

    def rhs(_t, y):
        v = y[[1, 3]]
        power = np.sum(b * v * v + fc * v * np.tanh(v / COULOMB_SPEED))
        return np.r_[LOSSY.dynamics(y[:4], 0.0, p), power]

    y0 = np.array([-np.pi + 0.8, 0.0, 0.4, 0.0, 0.0])
    sol = solve_ivp(rhs, (0, 4), y0, rtol=1e-11, atol=1e-12, method="DOP853")
    e0, e1 = LOSSY.energy(y0[:4], p), LOSSY.energy(sol.y[:4, -1], p)
    work = sol.y[4, -1]
    assert work > 0.05 * (e0 - LOSSY.energy(np.array([-np.pi, 0, 0, 0]), p))
    assert e0 - e1 == pytest.approx(work, rel=1e-6)


def test_bad_input_is_named():
    with pytest.raises(ValueError, match=r"already has parameter\(s\) \['b1'"):
        with_joint_losses(LOSSY)


def test_without_a_single_actuated_joint_only_the_friction_is_added():
    """The quadrotor stand (B = (1, 1)): no rotor inertia, and the friction's accelerations
    are -D^-1 (b q' + fc tanh(q' / v0)) beside the nominal plant (D from the system,
    solved with numpy)."""
    stand = systems.get("quadrotor-stand")
    lossy = with_joint_losses(stand)
    assert "rotor_inertia" not in lossy.params
    assert {"b1", "b2", "fc1", "fc2"} <= set(lossy.params)
    rng = np.random.default_rng(1)
    b, fc = np.array([0.2, 0.05]), np.array([0.03, 0.01])
    p = lossy.param_vector({"b1": b[0], "b2": b[1], "fc1": fc[0], "fc2": fc[1]})
    for _ in range(4):
        x, u = rng.uniform(-0.5, 0.5, 4), rng.uniform(-1, 1)
        np.testing.assert_allclose(lossy.dynamics(x, u), stand.dynamics(x, u), rtol=1e-12)
        v = np.array([x[1], x[3]])
        extra = -np.linalg.solve(stand.inertia(x), b * v + fc * np.tanh(v / COULOMB_SPEED))
        got = lossy.dynamics(x, u, p) - stand.dynamics(x, u)
        np.testing.assert_allclose(got[[1, 3]], extra, rtol=1e-9, atol=1e-13)
        np.testing.assert_allclose(got[[0, 2]], 0.0, atol=0)
