"""The inner loop shared by Theorems 1 and 2: hierarchical surface (7)-(9) and zeta (6)/(25).

``s1 = c1 x3 + x4``, ``s2 = c2 x5 + x6``, ``S = alpha s1 + s2``, and the desired
acceleration ``zeta = x1d''`` that makes ``S' = -k S - eta sw(S)``. Every function here is
plain Python on scalars: the plain path calls it as it is, numba compiles the same function.
"""

from __future__ import annotations

from ..jit import register_jitable
from .switching import switch

#: Leading entries of every law's gains vector.
SWITCH_KIND, SWITCH_EPS, SINGULAR_TOL, G1_REF = 0, 1, 2, 3
N_COMMON = 4
#: Trailing entries of every law's gains vector, indexed from its end (appended after the
#: law's parameters and ``LawSpec.prepare``'s entries, so no earlier index moves):
#: the actuator limit ``u_max`` (0: none; the batch engine takes finite vectors only), the
#: anti-windup flag (1: condition zeta), the singular policy (``STOP`` or ``BOUND``) and
#: its signed band ``sign(d(0)) delta``.
U_MAX, ANTI_WINDUP, SINGULAR_POLICY, SINGULAR_BAND = -4, -3, -2, -1
N_TAIL = 4

#: Singular policies: stop at the singular set (the paper's law), or bound the denominator
#: ``d = alpha g2/g1 + 1`` away from zero on the equilibrium's side (:func:`denominator`).
STOP, BOUND = 0, 1
SINGULAR_POLICIES = {"stop": STOP, "bound": BOUND}

#: Law status codes.
OK, SINGULAR_G1, SINGULAR_DEN = 0, 1, 2


@register_jitable
def sliding_surface(x3, x4, x5, x6, alpha, c1, c2):
    """``S = alpha (c1 x3 + x4) + (c2 x5 + x6)`` of (7)-(9)."""
    return alpha * (c1 * x3 + x4) + (c2 * x5 + x6)


@register_jitable
def ratio(g1, g2):
    """``g2 / g1``, as ``g2 (1 / g1)``: the laws divide by ``g1`` once, ``u = (...) (1 / g1)``
    shares the reciprocal (a division costs a dozen multiplications in the vector kernel)."""
    return g2 * (1.0 / g1)


@register_jitable
def singular_code(g1, g2, alpha, gains):
    """0 if the law is defined, else which divisor is below tolerance.

    ``SINGULAR_G1``: ``|g1| < tol |g1(0)|`` (u divides by g1); ``SINGULAR_DEN``:
    ``|alpha g2/g1 + 1| < tol`` (zeta divides by it).
    With the ``BOUND`` policy the second divisor is kept away from zero
    (:func:`denominator`), so only ``SINGULAR_G1`` is reported.
    """
    tol = gains[SINGULAR_TOL]
    if not abs(g1) >= tol * abs(gains[G1_REF]):
        return SINGULAR_G1
    if gains[SINGULAR_POLICY] == STOP and not abs(alpha * ratio(g1, g2) + 1.0) >= tol:
        return SINGULAR_DEN
    return OK


@register_jitable
def denominator(g1, g2, alpha, gains):
    """``d = alpha g2/g1 + 1``, zeta's divisor.

    With the ``BOUND`` policy, ``d`` is kept on the equilibrium's side of zero at least
    ``delta`` away: ``s0 max(s0 d, delta)`` with ``s0 = sign(d(0))``. The gains vector holds
    the signed band ``s0 delta`` (``Controller`` computes it; ``|d(0)| > delta`` is
    required, so the law near the equilibrium is the paper's). Across the singular set zeta
    then keeps the sign it has on the equilibrium's side instead of flipping through
    infinity (docs/design.md measures what this buys).
    """
    d = alpha * ratio(g1, g2) + 1.0
    if gains[SINGULAR_POLICY] == BOUND:
        band = gains[SINGULAR_BAND]
        if not d * band >= band * band:
            d = band
    return d


@register_jitable
def inner_zeta(x4, x6, S, f1, f2, g1, g2, alpha, c1, c2, k, eta, gains):
    """``zeta`` of (6) (Theorem 1) and (25) (Theorem 2, with ``eta = eta2 + alpha D2``)."""
    sw = switch(S, int(gains[SWITCH_KIND]), gains[SWITCH_EPS])
    r = ratio(g1, g2)
    return (-k * S - eta * sw - alpha * c1 * x4 - alpha * f2 + alpha * r * f1 - c2 * x6) / (
        denominator(g1, g2, alpha, gains)
    )


@register_jitable
def limit_input(u, zeta, g1, gains):
    """The input within the actuator limit, and the desired acceleration it achieves.

    ``u`` is clipped to ``|u| <= u_max`` (nothing happens with ``u_max = 0``, no limit). With the
    anti-windup flag set, ``zeta`` is conditioned (Hanus, Kinnaert & Henrotte 1987): both
    outer laws are ``u = (zeta + w) / g1``, so ``zeta_r = zeta + g1 (sat(u) - u)`` is the
    desired acceleration for which the law's own output is the saturated ``u``; the desired
    trajectory then follows what the actuator can do (``x1'' = zeta_r`` on ``e = 0``) instead
    of running away from the plant while the input is stuck at its limit.

    Returns ``(u, zeta)``.
    """
    u_max = gains[U_MAX]
    if not (u_max > 0.0 and abs(u) > u_max):  # no limit, within it, or NaN (diverged)
        return u, zeta
    us = u_max if u > 0.0 else -u_max
    if gains[ANTI_WINDUP] > 0.0:
        zeta = zeta + g1 * (us - u)
    return us, zeta


@register_jitable
def advance_desired(x5, x6, zeta, h):
    """Internal state ``(x1d, x1d')`` after a hold of ``h`` seconds with ``zeta`` held.

    Exact for ``x5' = x6, x6' = zeta`` (what RK4 on the augmented ODE gives too).
    """
    return x5 + h * x6 + 0.5 * h * h * zeta, x6 + h * zeta
