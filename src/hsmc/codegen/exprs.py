"""The law's expressions made cheap before printing: the affine form over one determinant,
sin and cos of each angle as symbols (sums of angles by the sum-angle identity), constants
folded into numbers, and the magnitude of a sliding variable (the float sgn's dead band).
"""

from __future__ import annotations

import sympy as sp

from . import trace as tr


def magnitude(expr):
    """Sum of the absolute values of the terms of a sliding variable (its roundoff scale)."""
    return sp.Add(*[sp.Abs(t) for t in sp.Add.make_args(sp.expand(expr))])


def magnitude_bound(mag, y_max) -> float:
    """The largest ``mag`` (a sum of ``c |x_i|``) over the accepted range: ``|y_i| <= y_max_i``,
    ``|x5| <= y_max_1``, ``|x6| <= y_max_2`` (what ``hsmc_check`` lets through)."""
    bounds = dict(zip(tr.XS, [*y_max, y_max[0], y_max[1]], strict=True))
    return float(mag.xreplace({sp.Abs(x): bounds[x] for x in tr.XS}))


def over_det(affine, state):
    """Write the affine form as ``N_i * idet`` with one common ``idet = 1/det``.

    Returns ``(numerators, det)``, or ``(affine, None)`` when the entries do not share a
    denominator (each then keeps its own division).
    """
    parts = [sp.fraction(sp.together(e)) for e in affine]
    dets = [den for _, den in parts if den.free_symbols & set(state)]
    if not dets:
        return list(affine), None
    det = dets[0]
    nums = []
    for num, den in parts:
        ratio = sp.cancel(den / det)
        if ratio.free_symbols & set(state):
            return list(affine), None
        nums.append(num / ratio)
    return nums, det


def trig_symbols(exprs, angles):
    """Each sin(x), cos(x) of an angle replaced by a symbol, and each sin/cos of a sum of
    angles by a symbol defined by the sum-angle identity (no further calls).

    Returns ``(exprs, pairs, sums)``: ``pairs`` maps an angle to its ``(sin, cos)`` symbols
    (one ``hsmc_sincos`` each), ``sums`` a sum's symbol to its expansion in those.
    """
    pairs, sums = {}, {}

    def pair(x):
        return pairs.setdefault(
            x, (sp.Symbol(f"sin_{x}", real=True), sp.Symbol(f"cos_{x}", real=True))
        )

    def plain(e):
        repl = {}
        # in a fixed order: the sincos calls print in it, whatever the hash seed
        for a in sorted(e.atoms(sp.sin, sp.cos), key=sp.default_sort_key):
            if a.args[0] in angles:
                s_c = pair(a.args[0])
                repl[a] = s_c[0] if isinstance(a, sp.sin) else s_c[1]
        return e.xreplace(repl)

    repl = {}
    atoms = set().union(*(e.atoms(sp.sin, sp.cos) for e in exprs))
    for a in sorted(atoms, key=sp.default_sort_key):
        x = a.args[0]
        if x.is_Add and x.free_symbols <= set(angles):
            name = ("sin_" if isinstance(a, sp.sin) else "cos_") + "_".join(
                str(t).replace("*", "").replace("-", "m") for t in x.as_ordered_terms()
            )
            sym = sp.Symbol(name, real=True)
            sums[sym] = plain(sp.expand_trig(a))
            repl[a] = sym
    exprs = [plain(e.xreplace(repl)) for e in exprs]
    return exprs, pairs, sums


def exact(expr):
    """The law's float constants that are small integers or halves (``1.0``, ``0.5``) as exact
    rationals, so that ``cancel`` can cancel exactly."""
    return expr.xreplace(
        {
            f: sp.Rational(f)
            for f in expr.atoms(sp.Float)
            if float(2 * f).is_integer() and abs(f) < 2**20
        }
    )


def fold(expr, precision):
    """Rational and irrational constants (pi, sqrt 2) as floating-point numbers."""
    return expr.xreplace(
        {
            n: sp.Float(float(n), 17)
            for n in expr.atoms(sp.Number, sp.NumberSymbol)
            if not n.is_Integer
        }
    )
