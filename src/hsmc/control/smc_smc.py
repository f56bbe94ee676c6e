"""Theorem 2, SMC-SMC: a sliding-mode outer loop (23)-(24) around the inner loop (25).

The paper renames the constants in Theorem 2; hsmc does not. Paper -> API:
``c1 -> c_outer``, ``k1 -> k_outer``, ``eta1 -> eta_outer``, ``D1 -> D1``,
``c2 -> c1``, ``c3 -> c2``, ``k2 -> k``, ``eta2 -> eta``, ``D2 -> D2``, ``alpha -> alpha``.
"""

from __future__ import annotations

from .hierarchical import (
    N_COMMON,
    OK,
    SWITCH_EPS,
    SWITCH_KIND,
    inner_zeta,
    limit_input,
    singular_code,
    sliding_surface,
)
from .switching import switch

PARAMETERS = ("alpha", "c1", "c2", "k", "eta", "D2", "c_outer", "k_outer", "eta_outer", "D1")


def law(t, x1, x2, x3, x4, x5, x6, f1, f2, g1, g2, gains):
    """Theorem 2 at one instant; returns ``(u, zeta, s, S, code)`` as Theorem 1's law.

    ``s = c_outer (x1 - x5) + (x2 - x6)`` (24),
    ``u = (-k_outer s - (eta_outer + D1) sw(s) - c_outer x2 - f1 + c_outer x6 + zeta) / g1``
    (23), and zeta from (25) with reaching gain ``eta + alpha D2``; u within
    ``|u| <= u_max`` and zeta conditioned with the anti-windup
    (:func:`hsmc.control.hierarchical.limit_input`).
    """
    n = N_COMMON
    alpha, c1, c2, k, eta, D2 = (
        gains[n],
        gains[n + 1],
        gains[n + 2],
        gains[n + 3],
        gains[n + 4],
        gains[n + 5],
    )
    c_outer, k_outer, eta_outer, D1 = gains[n + 6], gains[n + 7], gains[n + 8], gains[n + 9]
    s = c_outer * (x1 - x5) + (x2 - x6)
    S = sliding_surface(x3, x4, x5, x6, alpha, c1, c2)
    code = singular_code(g1, g2, alpha, gains)
    if code != OK:
        return 0.0, 0.0, s, S, code
    zeta = inner_zeta(x4, x6, S, f1, f2, g1, g2, alpha, c1, c2, k, eta + alpha * D2, gains)
    sw = switch(s, int(gains[SWITCH_KIND]), gains[SWITCH_EPS])
    u = (-k_outer * s - (eta_outer + D1) * sw - c_outer * x2 - f1 + c_outer * x6 + zeta) * (
        1.0 / g1
    )
    u, zeta = limit_input(u, zeta, g1, gains)
    return u, zeta, s, S, OK
