"""The switching baseline of the paper's ref. [28]: a first phase, then LQR (Lyapunov redesign).

First phase: Spong's collocated partial feedback linearization, ``x1'' = -kp x1 - kd x2``,
i.e. ``u = (-kp x1 - kd x2 - f1) / g1``. Why this one and not the energy-based law of Fantoni,
Lozano and Spong: it needs only ``f1, g1`` of the affine form (2), so one law serves every
system of the class (pendubot, Furuta, quadrotor stand); the energy law needs each system's
energy function, which the affine form does not carry. The paper's initial states start near
the upright, where the first phase only has to keep ``x1`` near 0 until the switch.

Second phase: :mod:`.lqr` (``u = -K x + v``, ``v`` Khalil's redesign term). The switch happens
at ``t >= t_switch`` (if ``t_switch > 0``) or as soon as ``V(x) = x^T P x <= v_switch`` (if
``v_switch > 0``), whichever comes first; it never switches back.

The LQR stage and ``V`` use the angles ``x1, x3`` wrapped into ``[-pi, pi)``: a link that
turned over in the first phase is caught at the same upright, one turn away.

Internal state: ``x5`` is the latch, exactly 0.0 (first phase) or 1.0 (switched); ``x6`` is
unused and held. The law returns the latch as ``zeta`` and :func:`advance_latch` stores it.
At ``t = 0`` the initial ``x5, x6`` (whatever the caller set) are ignored. Outputs:
``s = V(x)``, ``S`` = the phase (0 or 1), so ``Trajectory.S`` shows when it switched.
"""

from __future__ import annotations

import math

from numba.extending import register_jitable

from ..hierarchical import G1_REF, N_COMMON, OK, SINGULAR_G1, SINGULAR_TOL
from .lqr import PARAMETERS as LQR_PARAMETERS
from .lqr import lqr_input, lyapunov_redesign, lyapunov_value
from .lqr import prepare as lqr_prepare

PARAMETERS = ("kp", "kd", "t_switch", "v_switch", *LQR_PARAMETERS)


def prepare(model, gains):
    """``[K (4), P (16)]`` of the LQR stage (see :func:`.lqr.prepare`)."""
    return lqr_prepare(model, gains)


@register_jitable
def advance_latch(x5, x6, zeta, h):
    """Store the latch the law returned as ``zeta``; ``x6`` held."""
    return zeta, x6


@register_jitable
def wrap_angle(a):
    """``a`` [rad] moved into ``[-pi, pi)`` by whole turns."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@register_jitable
def collocated_pfl(x1, x2, f1, g1, kp, kd):
    """Spong's collocated PFL: ``u`` with ``x1'' = f1 + g1 u = -kp x1 - kd x2``."""
    return (-kp * x1 - kd * x2 - f1) / g1


def law(t, x1, x2, x3, x4, x5, x6, f1, f2, g1, g2, gains):
    """The switching controller at one instant; returns ``(u, zeta, s, S, code)``.

    ``zeta`` is the latch after this instant (1.0 once switched), ``s = V(x)``, ``S`` the
    phase; ``code`` is 1 (``SINGULAR_G1``) if the first phase meets ``|g1|`` below tolerance.
    """
    n = N_COMMON
    kp, kd, t_switch, v_switch = gains[n], gains[n + 1], gains[n + 2], gains[n + 3]
    eta, eps = gains[n + 4 + 5], gains[n + 4 + 6]
    k_off = n + 4 + len(LQR_PARAMETERS)
    p_off = k_off + 4
    # why: the links may turn over in the first phase; the LQR stage and V see the angles
    # modulo whole turns (the same upright), as in every swing-up-and-catch controller
    y1, y3 = wrap_angle(x1), wrap_angle(x3)
    V = lyapunov_value(y1, x2, y3, x4, gains, p_off)
    switched = t > 0.0 and x5 == 1.0
    if (t_switch > 0.0 and t >= t_switch) or (v_switch > 0.0 and V <= v_switch):
        switched = True
    if switched:
        v = lyapunov_redesign(y1, x2, y3, x4, g1, g2, eta, eps, gains, p_off)
        return lqr_input(y1, x2, y3, x4, gains, k_off) + v, 1.0, V, 1.0, OK
    if not abs(g1) >= gains[SINGULAR_TOL] * abs(gains[G1_REF]):
        return 0.0, 0.0, V, 0.0, SINGULAR_G1
    return collocated_pfl(x1, x2, f1, g1, kp, kd), 0.0, V, 0.0, OK
