"""LQR on the linearization, made robust by Lyapunov redesign (Khalil, Nonlinear Systems, 14.2).

``u = -K x + v`` with ``K`` from python-control's ``lqr`` on the exact linearization at the
upright (:func:`hsmc.design.lqr_gain`), and the redesign term

    v = -eta sat(eta w / eps),   w = dV/dx b(x) = 2 x^T P b(x),   b(x) = (0, g1, 0, g2)

where ``V = x^T P x`` is the Lyapunov function of the nominal closed loop
(``(A - B K)^T P + P (A - B K) = -(Q + K^T R K)``, python-control ``lyap``) and ``eta`` bounds
the disturbance expressed in input units. ``eta = 0`` gives plain LQR.

Gains vector: ``[common 4, q1, q2, q3, q4, r, eta_lyap, eps_lyap, K (4), P (16, row-major)]``;
the LQR weights are ``Q = diag(q1..q4)``, ``R = r``.
"""

from __future__ import annotations

import numpy as np

from ...jit import register_jitable
from ..hierarchical import N_COMMON, OK

#: Law-specific entries of the gains vector (before the extra K, P).
PARAMETERS = ("q1", "q2", "q3", "q4", "r", "eta_lyap", "eps_lyap")
N_EXTRA = 4 + 16


def prepare(model, gains) -> np.ndarray:
    """``[K (4), P (16)]`` for the model's linearization and the weights in ``gains``."""
    import control as ct

    from ...design import linearization, lqr_gain

    Q = np.diag([gains["q1"], gains["q2"], gains["q3"], gains["q4"]])
    R = gains["r"]
    K = lqr_gain(model, Q, R)
    A, B = linearization(model)
    Acl = A - B @ K[None, :]
    # why: V = x^T P x of the nominal closed loop is the V of Khalil's redesign (14.2)
    P = np.asarray(ct.lyap(Acl.T, Q + R * np.outer(K, K)), dtype=float)
    return np.concatenate([K, P.ravel()])


@register_jitable
def lqr_input(x1, x2, x3, x4, gains, off):
    """``-K x`` with ``K`` at ``gains[off:off + 4]``."""
    return -(gains[off] * x1 + gains[off + 1] * x2 + gains[off + 2] * x3 + gains[off + 3] * x4)


@register_jitable
def lyapunov_value(x1, x2, x3, x4, gains, off):
    """``V = x^T P x`` with ``P`` row-major at ``gains[off:off + 16]``."""
    x = (x1, x2, x3, x4)
    v = 0.0
    for i in range(4):
        for j in range(4):
            v += x[i] * gains[off + 4 * i + j] * x[j]
    return v


@register_jitable
def lyapunov_redesign(x1, x2, x3, x4, g1, g2, eta, eps, gains, off):
    """Khalil's ``v = -eta sat(eta w / eps)``, ``w = 2 x^T P (0, g1, 0, g2)``."""
    if eta <= 0.0:
        return 0.0
    x = (x1, x2, x3, x4)
    w = 0.0
    for i in range(4):
        w += 2.0 * x[i] * (gains[off + 4 * i + 1] * g1 + gains[off + 4 * i + 3] * g2)
    z = eta * w / eps
    return -eta * min(max(z, -1.0), 1.0)


@register_jitable
def advance_hold(x5, x6, zeta, h):
    """The internal state of a law that has none: ``(x5, x6)`` kept as they are."""
    return x5, x6


def law(t, x1, x2, x3, x4, x5, x6, f1, f2, g1, g2, gains):
    """LQR with Lyapunov redesign at one instant.

    Returns ``(u, zeta, s, S, code)`` with ``zeta = 0``, ``s = V(x) = x^T P x`` and
    ``S = v`` (the redesign term); ``code`` is always 0 (the law has no singular set).
    """
    n = N_COMMON
    eta, eps = gains[n + 5], gains[n + 6]
    k_off = n + len(PARAMETERS)
    p_off = k_off + 4
    v = lyapunov_redesign(x1, x2, x3, x4, g1, g2, eta, eps, gains, p_off)
    u = lqr_input(x1, x2, x3, x4, gains, k_off) + v
    return u, 0.0, lyapunov_value(x1, x2, x3, x4, gains, p_off), v, OK
