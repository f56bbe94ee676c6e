"""Theorem 1, PFL-SMC: collocated partial feedback linearization (5) around the inner loop."""

from __future__ import annotations

from .hierarchical import N_COMMON, OK, inner_zeta, limit_input, singular_code, sliding_surface

#: Law-specific entries of the gains vector, after the common ones.
PARAMETERS = ("alpha", "c1", "c2", "k", "eta", "k1", "k2")


def law(t, x1, x2, x3, x4, x5, x6, f1, f2, g1, g2, gains):
    """Theorem 1 at one instant.

    Returns
    -------
    u : float
        ``(zeta - k1 (x1 - x5) - k2 (x2 - x6) - f1) / g1`` of (5), within ``|u| <= u_max``
        (:func:`hsmc.control.hierarchical.limit_input`).
    zeta : float
        ``x1d''`` of (6) (conditioned to the saturated u with the anti-windup).
    s : float
        Outer-loop variable: the tracking error ``e = x1 - x5``.
    S : float
        Inner sliding variable (9).
    code : int
        0, or the singular-set code (then u = zeta = 0 and the run must stop).
    """
    n = N_COMMON
    alpha, c1, c2 = gains[n], gains[n + 1], gains[n + 2]
    k, eta, k1, k2 = gains[n + 3], gains[n + 4], gains[n + 5], gains[n + 6]
    S = sliding_surface(x3, x4, x5, x6, alpha, c1, c2)
    code = singular_code(g1, g2, alpha, gains)
    if code != OK:
        return 0.0, 0.0, x1 - x5, S, code
    zeta = inner_zeta(x4, x6, S, f1, f2, g1, g2, alpha, c1, c2, k, eta, gains)
    u = (zeta - k1 * (x1 - x5) - k2 * (x2 - x6) - f1) * (1.0 / g1)
    u, zeta = limit_input(u, zeta, g1, gains)
    return u, zeta, x1 - x5, S, OK
