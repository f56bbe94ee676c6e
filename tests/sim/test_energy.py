"""Open-loop checks of the plant integration: energy conservation and RK4's order."""

import numpy as np

from hsmc import control, systems
from hsmc.sim import compose, disturbance


def pendubot_energy(x, t1, t2, t3, t4, t5, g):
    """Kinetic + potential energy of the pendubot (46), q1 = x1 + pi/2, q2 = x3."""
    q1, dq1, q2, dq2 = x[0] + np.pi / 2, x[1], x[2], x[3]
    D = np.array(
        [[t1 + t2 + 2 * t3 * np.cos(q2), t2 + t3 * np.cos(q2)], [t2 + t3 * np.cos(q2), t2]]
    )
    dq = np.array([dq1, dq2])
    return 0.5 * dq @ D @ dq + t4 * g * np.sin(q1) + t5 * g * np.sin(q1 + q2)


def open_loop(system, x0, dt, n):
    ctrl = control.get("pfl-smc", system)
    k = compose.build(
        system.affine_kernel, ctrl.spec.law, ctrl.spec.advance, disturbance.make().kernel, True
    )
    x = tuple(x0)
    dp = np.zeros(0)
    out = [x]
    for i in range(n):
        x = k.rk4(i * dt, *x, 0.0, 0.0, 0.0, dt, system.p, dp)
        out.append(x)
    return np.array(out)


def energy_drift(system, x0, dt, n):
    xs = open_loop(system, x0, dt, n)
    E = np.array([pendubot_energy(x, *system.p) for x in xs])
    return np.max(np.abs(E - E[0])) / abs(E[0]), xs


def test_rk4_keeps_pendubot_energy_over_10s():
    """A large swing about the hanging position (q1 = -pi/2): relative drift below 1e-8."""
    system = systems.get("pendubot")
    drift, xs = energy_drift(system, [-np.pi + 1.0, 0.0, 0.8, 0.0], 1e-3, 10_000)
    assert drift < 1e-8
    assert np.ptp(xs[:, 2]) > 1.0  # the passive link swings: not a trivial run


def test_rk4_energy_error_is_fourth_order():
    """From the paper's x0 the open-loop links whirl (|q'| up to 45 rad/s); the drift at
    dt = 1e-3 is 2.4e-8 and halving the step divides it by about 2^4."""
    system = systems.get("pendubot")
    x0 = [0.4, 0.2, -0.55, 0.2]
    d1, _ = energy_drift(system, x0, 1e-3, 10_000)
    d2, _ = energy_drift(system, x0, 5e-4, 20_000)
    assert 12 < d1 / d2 < 20
