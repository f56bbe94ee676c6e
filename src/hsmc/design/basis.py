"""The placement equations of (37) solved once for all poles: the lex Groebner basis with the
desired coefficients ``P2, P1, P0`` left as parameters (derived by sympy, kept in the design
cache of :mod:`.derived`), specialized at given poles and solved exactly without sympy.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction

import numpy as np

from . import reduced

#: Names of the desired coefficients of (37) in the placement basis.
DESIRED_NAMES = ("P2", "P1", "P0")
#: Decimal digits of the high-precision root checks.
_DIGITS = 50


def desired_coefficients(poles: Sequence[complex]) -> tuple:
    """Exact rational ``(p_{n-1}, ..., p0)`` of ``prod (l - p_i)`` (monic, leading 1 dropped),
    as Fractions: each pole is the rational of its decimals, multiplied out in exact complex
    rational arithmetic (the real parts kept: conjugate pairs make the rest vanish)."""
    coeffs = [(Fraction(1), Fraction(0))]  # highest power first, (re, im)
    for p in poles:
        p = complex(p)
        re, im = reduced.exact(p.real), reduced.exact(p.imag)
        # (c_k) * (l - p): shift, then subtract p * c_k from the next lower power
        new = [*coeffs, (Fraction(0), Fraction(0))]
        for k, (cr, ci) in enumerate(coeffs):
            nr, ni = new[k + 1]
            new[k + 1] = (nr - (cr * re - ci * im), ni - (cr * im + ci * re))
        coeffs = new
    return tuple(c[0] for c in coeffs[1:])


def _size(p, s):
    """Scale of the terms of ``p`` at ``s`` (for a relative residual)."""
    import sympy as sp

    return max(
        abs(sp.Float(c, _DIGITS))
        * abs(sp.prod([s[g] ** e for g, e in zip(p.gens, m, strict=True) if e]))
        for m, c in p.terms()
    )


def _equations(got, want) -> tuple[list, list]:
    """Numerators (expanded) and denominators of ``p_i(alpha, c1, c2) - want_i``."""
    import sympy as sp

    nums, dens = [], []
    for g, w in zip(got, want, strict=True):
        num, den = sp.fraction(sp.cancel(sp.together(g - w)))
        nums.append(sp.expand(num))
        dens.append(den)
    return nums, dens


def parametric_basis(system) -> dict:
    """The lex Groebner basis of the placement equations of ``system`` with the desired
    coefficients ``P2, P1, P0`` as parameters, JSON-ready for the design cache.

    Returns
    -------
    dict
        ``status``: ``"ok"`` (zero-dimensional for generic poles), ``"inconsistent"`` or
        ``"positive-dimensional"``; with ``"ok"``, ``polys``: each polynomial a list of
        terms ``[[e_t, e_alpha, e_c1, e_c2], numerator, denominator]``, the coefficient the
        quotient of the two trees in ``P2, P1, P0``.
    """
    import sympy as sp

    from ..systems.exprjson import to_tree
    from .reduced import ALPHA, C1, C2

    P = sp.symbols(" ".join(DESIRED_NAMES))
    got = reduced.characteristic_coefficients(reduced.entries_symbolic(system))
    nums, dens = _equations(got, P)
    t = sp.Dummy("t")
    denom = sp.lcm_list(dens, ALPHA, C1, C2)
    basis = sp.groebner(
        nums + [t * denom - 1], t, ALPHA, C1, C2, order="lex", domain=sp.QQ.frac_field(*P)
    )
    if list(basis.exprs) == [1]:
        return {"status": "inconsistent"}
    if not basis.is_zero_dimensional:
        return {"status": "positive-dimensional"}
    polys = []
    for g in basis.polys:
        terms = []
        for monom, coeff in g.terms():
            num, den = sp.fraction(sp.cancel(g.domain.to_sympy(coeff)))
            terms.append([list(monom), to_tree(sp.expand(num)), to_tree(sp.expand(den))])
        polys.append(terms)
    return {"status": "ok", "polys": polys}


def _specialize(basis: dict, want) -> list[dict] | None:
    """The basis polynomials free of ``t`` at the desired coefficients ``want``: each a dict
    ``(e_alpha, e_c1, e_c2) -> Fraction``; None where the specialization is not valid."""
    from ..systems.exprjson import evaluate_exact

    if basis["status"] != "ok":
        return None
    values = dict(zip(DESIRED_NAMES, want, strict=True))
    out = []
    for terms in basis["polys"]:
        poly = {}
        for exps, num, den in terms:
            d = evaluate_exact(den, values)
            if d == 0:
                return None
            poly[exps] = evaluate_exact(num, values) / d
        if poly[max(poly)] == 0:  # the leading coefficient (lex order) vanishes here
            return None
        if all(e[0] == 0 for e in poly):
            out.append({e[1:]: c for e, c in poly.items() if c != 0})
    return out


def _leading(poly: dict) -> int:
    """Index in ``(alpha, c1, c2)`` of the first variable the polynomial has."""
    return min(i for e in poly for i in range(3) if e[i] > 0)


def _solve_specialized(polys: list[dict]) -> list[tuple] | None:
    """Real ``(alpha, c1, c2)`` of a triangular lex basis, ``c2`` first: exact where the
    polynomial in a variable is linear, by ``numpy.roots`` otherwise. None when the
    triangular structure is missing or roots crowd together (then sympy decides)."""
    solutions: list[dict] = [{}]
    for i in (2, 1, 0):
        mine = [p for p in polys if p and _leading(p) == i]
        if not mine:
            return None
        new = []
        for sol in solutions:
            unis = []
            for p in mine:
                u: dict = {}
                for e, c in p.items():
                    v = c
                    for j, x in sol.items():
                        v = v * x ** e[j]
                    u[e[i]] = u.get(e[i], 0) + v
                if any(v != 0 for v in u.values()):
                    unis.append(u)
            if not unis:
                return None
            u = min(unis, key=lambda q: max(k for k, v in q.items() if v != 0))
            degree = max(k for k, v in u.items() if v != 0)
            if degree == 0:
                continue  # a nonzero constant: no solution on this branch
            if degree == 1:
                cands = [-u.get(0, 0) / u[1]]
            else:
                coeffs = [complex(u.get(k, 0)) for k in range(degree, -1, -1)]
                roots = np.roots(coeffs)
                if len(roots) > 1:
                    gaps = np.abs(roots[:, None] - roots[None, :])
                    np.fill_diagonal(gaps, np.inf)
                    if gaps.min() <= 1e-6 * (1 + np.abs(roots).max()):
                        return None
                cands = [float(r.real) for r in roots if abs(r.imag) <= 1e-9 * (1 + abs(r))]
            for c in cands:
                s = {**sol, i: c}
                if all(_vanishes(p, s) for p in polys if p and _leading(p) >= i):
                    new.append(s)
        solutions = new
    return [(s[0], s[1], s[2]) for s in solutions]


def _vanishes(p: dict, s: dict) -> bool:
    """Whether ``p`` vanishes at ``s`` (exactly for Fractions, relatively for floats)."""
    terms = []
    for e, c in p.items():
        v = c
        for j in range(3):
            if e[j]:
                v = v * s[j] ** e[j]
        terms.append(v)
    total = sum(terms)
    if all(isinstance(v, Fraction) for v in terms):
        return total == 0
    return abs(float(total)) <= 1e-9 * (1 + max(abs(float(v)) for v in terms))
