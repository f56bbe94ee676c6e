"""The inner loop shared by Theorems 1 and 2: hierarchical surface (7)-(9) and zeta (6)/(25).

``s1 = c1 x3 + x4``, ``s2 = c2 x5 + x6``, ``S = alpha s1 + s2``, and the desired
acceleration ``zeta = x1d''`` that makes ``S' = -k S - eta sw(S)``. Every function here is
plain Python on scalars: the plain path calls it as it is, numba compiles the same function.
"""

from __future__ import annotations

from numba.extending import register_jitable

from .switching import switch

#: Leading entries of every law's gains vector.
SWITCH_KIND, SWITCH_EPS, SINGULAR_TOL, G1_REF = 0, 1, 2, 3
N_COMMON = 4

#: Law status codes.
OK, SINGULAR_G1, SINGULAR_DEN = 0, 1, 2


@register_jitable
def sliding_surface(x3, x4, x5, x6, alpha, c1, c2):
    """``S = alpha (c1 x3 + x4) + (c2 x5 + x6)`` of (7)-(9)."""
    return alpha * (c1 * x3 + x4) + (c2 * x5 + x6)


@register_jitable
def singular_code(g1, g2, alpha, gains):
    """0 if the law is defined, else which divisor is below tolerance.

    ``SINGULAR_G1``: ``|g1| < tol |g1(0)|`` (u divides by g1); ``SINGULAR_DEN``:
    ``|alpha g2/g1 + 1| < tol`` (zeta divides by it).
    """
    tol = gains[SINGULAR_TOL]
    if not abs(g1) >= tol * abs(gains[G1_REF]):
        return SINGULAR_G1
    if not abs(alpha * g2 / g1 + 1.0) >= tol:
        return SINGULAR_DEN
    return OK


@register_jitable
def inner_zeta(x4, x6, S, f1, f2, g1, g2, alpha, c1, c2, k, eta, gains):
    """``zeta`` of (6) (Theorem 1) and (25) (Theorem 2, with ``eta = eta2 + alpha D2``)."""
    sw = switch(S, int(gains[SWITCH_KIND]), gains[SWITCH_EPS])
    r = g2 / g1
    return (-k * S - eta * sw - alpha * c1 * x4 - alpha * f2 + alpha * r * f1 - c2 * x6) / (
        alpha * r + 1.0
    )


@register_jitable
def advance_desired(x5, x6, zeta, h):
    """Internal state ``(x1d, x1d')`` after a hold of ``h`` seconds with ``zeta`` held.

    Exact for ``x5' = x6, x6' = zeta`` (what RK4 on the augmented ODE gives too).
    """
    return x5 + h * x6 + 0.5 * h * h * zeta, x6 + h * zeta
