"""The switching baseline of the paper's ref. [28]: a first phase, then LQR (Lyapunov redesign).

Two named first phases, both of the law below (they differ in their gains only):

- **collocated** (:func:`collocated_gains`, the paper-faithful one: Figs. 5-8): Spong's
  collocated PFL of the actuated link alone (M. W. Spong, "Partial feedback linearization of
  underactuated mechanical systems", IROS 1994; the pendubot swing-up of M. W. Spong and
  D. J. Block, "The Pendubot: a mechatronic system for control research and education",
  IEEE CDC 1995), ``v = -lam^2 x1 - 2 lam x2``, ``kq = kw = 0``. It brings the actuated link
  to the upright and leaves the passive link to its own (unstable) dynamics: it is not a
  stabilizer of the upright, and the switch to LQR has to catch whatever state it finds, as
  the paper's "the variation ... is inappropriate particularly at the switching time" says.
  Its speed ``lam`` comes from the baselines' tuning grid ``switching-collocated``.
- **holding** (:func:`first_phase_gains`, the controller's defaults and the ``baselines``
  figure): the same PFL with passive-link feedback placing the eigenvalues of the
  linearized loop. It is itself a stabilizer of the upright (from Fig. 5's state it settles
  by 1.2 s), so the switch then changes almost nothing: the strongest switching baseline,
  not the paper's.

The law of both first phases: partial feedback linearization of ``x1`` (Spong's collocated
PFL; for the Furuta pendulum, whose ``x1`` is the pendulum, the non-collocated form of the
same law), ``u = (v - f1) / g1`` so that ``x1'' = v``, with an outer loop that may also feed
back the passive coordinate (``kq = kw = 0`` in the collocated variant):

    v = -kp x1 - kd x2 - kq x3 - kw x4.

The holding variant's gains: :func:`first_phase_gains` places the eigenvalues of the
PFL-linearized loop (``x1'' = v``, ``x3'' = a x + b v``), and the controller's defaults are
the best of a stated grid of such placements (:mod:`.tuning`). Why PFL and not the
energy-based law of Fantoni, Lozano and Spong: it needs only ``f1, g1`` of the affine form
(2), so one law serves every system of the class; the energy law needs each system's energy
function, which the affine form does not carry.

Second phase: :mod:`.lqr` (``u = -K x + v``, ``v`` Khalil's redesign term). The switch happens
at ``t >= t_switch`` (if ``t_switch > 0``) or as soon as ``V(x) = x^T P x <= v_switch`` (if
``v_switch > 0``: the state has entered the LQR's estimated region of attraction, a level set
of its Lyapunov function), whichever comes first; it never switches back.

Both phases see the angles ``x1, x3`` wrapped into ``[-pi, pi)``: a link that turned over is
caught at the same upright, a whole turn away.

Internal state: ``x5`` is the latch, exactly 0.0 (first phase) or 1.0 (switched); ``x6`` is
unused and held. The law returns the latch as ``zeta`` and :func:`advance_latch` stores it.
At ``t = 0`` the initial ``x5, x6`` (whatever the caller set) are ignored. Outputs:
``s = V(x)``, ``S`` = the phase (0 or 1), so ``Trajectory.S`` shows when it switched.
"""

from __future__ import annotations

import math

import numpy as np

from ...jit import register_jitable
from ..hierarchical import G1_REF, N_COMMON, OK, SINGULAR_G1, SINGULAR_TOL
from .lqr import PARAMETERS as LQR_PARAMETERS
from .lqr import lqr_input, lyapunov_redesign, lyapunov_value
from .lqr import prepare as lqr_prepare

#: First-phase gains, the switching rule, then the LQR stage's (see :mod:`.lqr`).
FIRST_PHASE = ("kp", "kd", "kq", "kw")
PARAMETERS = (*FIRST_PHASE, "t_switch", "v_switch", *LQR_PARAMETERS)


def prepare(model, gains):
    """``[K (4), P (16)]`` of the LQR stage (see :func:`.lqr.prepare`)."""
    return lqr_prepare(model, gains)


def pfl_linearization(system) -> tuple[np.ndarray, np.ndarray]:
    """``(A, b)`` of the first phase's plant at ``x = 0``: with ``u = (v - f1) / g1``,
    ``x1'' = v`` and ``x3'' = f2 - (g2/g1) f1 + (g2/g1) v``, linearized (sympy).

    Returns
    -------
    A : ndarray, shape (4, 4)
    b : ndarray, shape (4,)
        The state order ``[x1, x2, x3, x4]``, input ``v`` [rad/s^2].
    """
    import sympy as sp

    from ...systems.mechanical import X

    f1, f2, g1, g2 = system.affine_exprs
    ratio = g2 / g1
    rhs = sp.Matrix([X[1], 0, X[3], f2 - ratio * f1])
    at0 = {x: 0 for x in X} | dict(zip(system.param_symbols, system.p, strict=True))
    A = np.array(rhs.jacobian(X).subs(at0).evalf(), dtype=float)
    b = np.array([0.0, 1.0, 0.0, float(ratio.subs(at0))])
    return A, b


def first_phase_gains(system, poles) -> dict:
    """``kp, kd, kq, kw`` placing the PFL-linearized first phase's eigenvalues at ``poles``
    (python-control ``place``; 4 distinct values, left half-plane)."""
    import control as ct

    poles = np.asarray(poles, dtype=complex)
    if poles.shape != (4,) or not np.all(poles.real < 0):
        raise ValueError(f"first-phase poles must be 4 values with Re < 0, got {poles.tolist()}")
    A, b = pfl_linearization(system)
    k = np.ravel(ct.place(A, b[:, None], poles))
    return dict(zip(FIRST_PHASE, map(float, k), strict=True))


def collocated_gains(lam: float) -> dict:
    """``kp, kd, kq, kw`` of the collocated first phase at speed ``lam`` [1/s]: ``x1'' = v =
    -lam^2 x1 - 2 lam x2`` (a double eigenvalue at ``-lam``), no passive-link feedback."""
    lam = float(lam)
    if not (math.isfinite(lam) and lam > 0):
        raise ValueError(f"the collocated first phase's speed lam must be > 0, got {lam}")
    return dict(kp=lam * lam, kd=2.0 * lam, kq=0.0, kw=0.0)


@register_jitable
def advance_latch(x5, x6, zeta, h):
    """Store the latch the law returned as ``zeta``; ``x6`` held."""
    return zeta, x6


@register_jitable
def wrap_angle(a):
    """``a`` [rad] moved into ``[-pi, pi)`` by whole turns."""
    return (a + math.pi) % (2.0 * math.pi) - math.pi


@register_jitable
def first_phase(x1, x2, x3, x4, f1, g1, kp, kd, kq, kw):
    """PFL of ``x1`` with ``x1'' = v = -kp x1 - kd x2 - kq x3 - kw x4``."""
    return (-kp * x1 - kd * x2 - kq * x3 - kw * x4 - f1) / g1


def law(t, x1, x2, x3, x4, x5, x6, f1, f2, g1, g2, gains):
    """The switching controller at one instant; returns ``(u, zeta, s, S, code)``.

    ``zeta`` is the latch after this instant (1.0 once switched), ``s = V(x)``, ``S`` the
    phase; ``code`` is 1 (``SINGULAR_G1``) if the first phase meets ``|g1|`` below tolerance.
    """
    n = N_COMMON
    kp, kd, kq, kw = gains[n], gains[n + 1], gains[n + 2], gains[n + 3]
    t_switch, v_switch = gains[n + 4], gains[n + 5]
    m = n + len(FIRST_PHASE) + 2
    eta, eps = gains[m + 5], gains[m + 6]
    k_off = m + len(LQR_PARAMETERS)
    p_off = k_off + 4
    # why: the links may turn over in the first phase; both phases and V see the angles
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
    return first_phase(y1, x2, y3, x4, f1, g1, kp, kd, kq, kw), 0.0, V, 0.0, OK
