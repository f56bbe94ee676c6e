"""The reduced inner-loop dynamics on ``S = 0, e = 0`` and its Jacobian ``A_nominal`` of (10).

On the sliding manifold of the inner loop (``S = 0``) with no tracking error (``e = x1 - x5
= 0``, ``e' = 0``), docs/method.md section 2:

    x1 = x5,   x2 = x6 = -alpha c1 x3 - alpha x4 - c2 x5,
    x3' = x4,   x4' = F = f2 - (g2/g1) f1 + (g2/g1) zeta*,   x5' = x6,

with ``zeta*`` the equivalent control that keeps ``S' = 0`` (``zeta`` of (6) with
``k = eta = 0``). Its Jacobian at the origin is

    A_nominal = [[0, 1, 0], [a1, a2, a3], [a4, a5, a6]],
    a1..a3 = dF/d(x3, x4, x5),  a4 = -alpha c1,  a5 = -alpha,  a6 = -c2.

``a1..a3`` are derived by sympy from the system's affine form, once per system and
parameter values (kept in the design cache, :mod:`.derived`), and evaluated in exact rational
arithmetic (:class:`fractions.Fraction`, no sympy): the parameter values and gains enter as
the rationals of their decimal representations (``0.619 -> 619/1000``), so ``a1..a6`` carry
no finite-difference or round-off error. Theorem 2 uses the same matrix (its ``c2, c3`` are
``c1, c2`` here).
"""

from __future__ import annotations

import math
from fractions import Fraction
from functools import cache, lru_cache

import numpy as np

#: Names of the design parameters of the inner loop (Theorem 1 names) in the design cache.
DESIGN_NAMES = ("alpha", "c1", "c2")


@cache
def _symbols() -> dict:
    import sympy as sp

    alpha, c1, c2 = sp.symbols("alpha c1 c2", real=True)
    return {
        "ALPHA": alpha,
        "C1": c1,
        "C2": c2,
        "X5": sp.Symbol("x5", real=True),
        "LAMBDA": sp.Symbol("lambda"),
    }


def __getattr__(name):
    # the sympy symbols ALPHA, C1, C2 (design parameters), X5 (the desired trajectory, the
    # third coordinate of the reduced system) and LAMBDA (variable of (37)): made on first
    # use, so that evaluating a cached design loads no sympy
    if name in ("ALPHA", "C1", "C2", "X5", "LAMBDA"):
        return _symbols()[name]
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def exact(value) -> Fraction:
    """The rational number a float's shortest decimal representation denotes.

    Raises
    ------
    ValueError
        For a non-finite value.
    """
    v = float(value)
    if not math.isfinite(v):
        raise ValueError(f"design values must be finite, got {value!r}")
    return Fraction(repr(v))


def manifold_state(x3, x4, x5, alpha, c1, c2) -> tuple:
    """``(x1, x2, x3, x4)`` on ``S = 0`` with no tracking error: ``x1 = x5`` and
    ``x2 = x6 = -alpha c1 x3 - alpha x4 - c2 x5`` (S = 0 solved for x6). Sympy or floats."""
    return x5, -alpha * c1 * x3 - alpha * x4 - c2 * x5, x3, x4


def reduced_rate(f1, f2, g1, g2, x4, x6, alpha, c1, c2):
    """``x4' = F = w + (g2/g1) zeta*`` on the manifold, ``w = f2 - (g2/g1) f1``, with
    ``zeta*`` of (6) for ``S' = 0`` (no reaching term). ``f, g`` at the manifold state;
    sympy expressions (the derivation) or floats (its check) alike."""
    r = g2 / g1
    w = f2 - r * f1
    zeta = (-alpha * c1 * x4 - alpha * w - c2 * x6) / (alpha * r + 1)
    return w + r * zeta


@lru_cache(maxsize=64)
def _symbolic_entries(affine_exprs: tuple, values: tuple) -> tuple:
    """``(a1, a2, a3, den0)``: ``a_i`` in alpha, c1, c2 for the parameter values given.

    ``den0 = alpha g2(0)/g1(0) + 1`` is the divisor of ``zeta`` at the origin; the a's are
    undefined where it vanishes. ``values`` are ``(symbol, exact rational)`` pairs,
    substituted before differentiating: with symbolic parameters the cancellation of a
    system such as the acrobot takes minutes, with rationals a fraction of a second.
    """
    import sympy as sp

    from ..systems.mechanical import state_symbols

    S = _symbols()
    ALPHA, C1, C2, X5 = S["ALPHA"], S["C1"], S["C2"], S["X5"]
    x1, x2, x3, x4 = state_symbols()
    # the parameters, and any float literal of the model, as exact rationals
    f1, f2, g1, g2 = (
        e.subs(dict(values)).xreplace({v: sp.Rational(v) for v in e.atoms(sp.Float)})
        for e in affine_exprs
    )
    _, x6, _, _ = manifold_state(x3, x4, X5, ALPHA, C1, C2)
    F = reduced_rate(f1, f2, g1, g2, x4, x6, ALPHA, C1, C2)
    F = F.subs({x1: X5, x2: x6}, simultaneous=True)
    at0 = {x3: 0, x4: 0, X5: 0}
    a = tuple(sp.cancel(sp.diff(F, v).subs(at0)) for v in (x3, x4, X5))
    den0 = sp.cancel((ALPHA * g2 / g1 + 1).subs({x1: 0, x2: 0, x3: 0, x4: 0}))
    return a + (den0,)


def parameter_values(system) -> dict:
    """Parameter symbol -> exact rational value (sympy), for substitution."""
    import sympy as sp

    return {
        s: sp.Rational(exact(v).numerator, exact(v).denominator)
        for s, v in zip(system.param_symbols, system.p, strict=True)
    }


def _entries_for(system) -> tuple:
    return _symbolic_entries(system.affine_exprs, tuple(parameter_values(system).items()))


def entries_symbolic(system) -> tuple:
    """``(a1, ..., a6)`` as sympy rational functions of alpha, c1, c2 (parameters
    substituted), derived by sympy (what the design cache keeps).

    Returns
    -------
    tuple of 6 sympy.Expr
        In the order of (10): ``a1..a3`` the second row, ``a4..a6`` the third.
    """
    S = _symbols()
    return _entries_for(system)[:3] + (-S["ALPHA"] * S["C1"], -S["ALPHA"], -S["C2"])


def zeta_divisor_at_origin(system):
    """``alpha g2(0)/g1(0) + 1`` as a sympy expression in alpha (parameters substituted)."""
    return _entries_for(system)[3]


def matrix(a):
    """``A_nominal`` of (10) from ``(a1, ..., a6)`` (sympy or float entries), a sympy Matrix."""
    import sympy as sp

    a1, a2, a3, a4, a5, a6 = a
    return sp.Matrix([[0, 1, 0], [a1, a2, a3], [a4, a5, a6]])


def characteristic_coefficients(a) -> tuple:
    """``(p2, p1, p0)`` of ``det(l I - A_nominal) = l^3 + p2 l^2 + p1 l + p0``, (37).

    ``p2 = -(a2 + a6)``, ``p1 = a2 a6 - a3 a5 - a1``, ``p0 = a1 a6 - a3 a4``.
    """
    a1, a2, a3, a4, a5, a6 = a
    return -(a2 + a6), a2 * a6 - a3 * a5 - a1, a1 * a6 - a3 * a4


def eigenvalues(a) -> np.ndarray:
    """Eigenvalues of ``A_nominal``: roots of the exact polynomial (37), sorted by real part.

    Repeated roots (such as the quadrotor stand's double 0, which defeats an iterative root
    finder) are found exactly: the cubic's discriminant vanishes, and its double or triple
    root is a rational function of the coefficients. Simple roots come from ``numpy.roots``
    polished by Newton's method on the exact coefficients, or, when two of them nearly
    coincide (ill-conditioned in double precision), from ``mpmath.polyroots`` to 30 digits.

    Parameters
    ----------
    a : 6 exact rationals (``Fraction``, int or sympy Rational)

    Returns
    -------
    ndarray of complex, shape (3,)
    """
    b, c, d = (_fraction(v) for v in characteristic_coefficients(a))
    disc = 18 * b * c * d - 4 * b**3 * d + b**2 * c**2 - 4 * c**3 - 27 * d**2
    if disc != 0:
        roots = _simple_roots(b, c, d)
    elif b * b == 3 * c:  # a triple root
        roots = np.full(3, complex(-b / 3))
    else:  # a double root and a simple one, both real
        double = (9 * d - b * c) / (2 * (b * b - 3 * c))
        simple = (4 * b * c - 9 * d - b**3) / (b * b - 3 * c)
        roots = np.array([complex(double), complex(double), complex(simple)])
    return roots[np.lexsort((roots.imag, roots.real))]


def _simple_roots(b: Fraction, c: Fraction, d: Fraction) -> np.ndarray:
    """The three distinct roots of ``l^3 + b l^2 + c l + d`` (exact coefficients)."""
    coeffs = [1.0, float(b), float(c), float(d)]
    roots = np.roots(coeffs).astype(complex)
    gaps = np.abs(roots[:, None] - roots[None, :])
    np.fill_diagonal(gaps, np.inf)
    if gaps.min() <= 1e-6 * (1 + np.abs(roots).max()):
        # mpmath (sympy's own root finder, installed with it): only for this rare case
        import mpmath

        with mpmath.workdps(30):
            exact = [mpmath.mpf(1)] + [mpmath.mpf(v.numerator) / v.denominator for v in (b, c, d)]
            found = mpmath.polyroots(exact, maxsteps=200, extraprec=60)
            return np.array([complex(r) for r in found])
    dp = np.polyder(coeffs)
    for _ in range(2):  # Newton: numpy.roots' companion eigenvalues to full precision
        step = np.polyval(coeffs, roots) / np.polyval(dp, roots)
        better = np.abs(np.polyval(coeffs, roots - step)) < np.abs(np.polyval(coeffs, roots))
        roots = np.where(better & np.isfinite(step), roots - step, roots)
    real = np.abs(roots.imag) <= 4 * np.finfo(float).eps * np.abs(roots)
    return np.where(real, roots.real + 0j, roots)


def _fraction(v) -> Fraction:
    """An exact rational (Fraction, int or sympy Rational) as a Fraction.

    Raises
    ------
    TypeError
        For anything else (a float, a string: nothing is parsed).
    """
    if isinstance(v, Fraction | int) and not isinstance(v, bool):
        return Fraction(v)
    if getattr(v, "is_Rational", False):
        return Fraction(int(v.p), int(v.q))
    raise TypeError(f"an exact rational is needed, got {type(v).__name__} {v!r}")
