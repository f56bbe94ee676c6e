"""Pole placement: the inner-loop design ``(alpha, c1, c2)`` from three eigenvalues of
``A_nominal`` (10), and the outer-loop gains from two poles.

``a1..a3`` depend on ``alpha, c1, c2`` themselves (through the equivalent control), so
matching the characteristic polynomial (37) to ``prod (l - p_i)`` is a system of three
polynomial equations (after clearing the denominator ``alpha g2(0)/g1(0) + 1``, which must
not vanish). Every real solution is returned.

The lexicographic Groebner basis of these equations is computed once per system, with the
desired coefficients ``P2, P1, P0`` left as parameters (:func:`parametric_basis`, kept in the
design cache of :mod:`.derived`); a placement specializes it to the poles' exact
coefficients (the poles enter as the rationals of their decimals) and solves the triangular
system from its last variable: exactly (Fractions) where a polynomial is linear, with
``numpy.roots`` otherwise. Every solution is checked against the equations themselves. Where
the specialization is not valid (a leading coefficient or denominator of the basis vanishes
at these poles), roots crowd together, or no real solution is found, the placement is
computed directly by sympy (:func:`place_exact`: the basis for these poles, exact real roots
of its univariate polynomial, back-substitution in 50-digit arithmetic), which also gives the
reason when no design exists.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..systems import as_system
from . import reduced
from .basis import (
    _DIGITS,
    _equations,
    _size,
    _solve_specialized,
    _specialize,
    desired_coefficients,
)
from .derived import derived, entries


@dataclass(frozen=True)
class Placement:
    """One real solution of the placement problem.

    Attributes
    ----------
    alpha, c1, c2 : float
        The design (Theorem 1 names).
    positive : bool
        ``alpha, c1, c2 > 0``: what both theorems require.
    eigenvalues : ndarray of complex, shape (3,)
        Of ``A_nominal`` at the (float) design, evaluated exactly: the check of the solution.
    """

    alpha: float
    c1: float
    c2: float
    positive: bool
    eigenvalues: np.ndarray

    def to_dict(self) -> dict:
        return {
            "alpha": self.alpha,
            "c1": self.c1,
            "c2": self.c2,
            "positive": self.positive,
            "eigenvalues": [[float(z.real), float(z.imag)] for z in self.eigenvalues],
        }


def check_poles(poles, n: int, what: str = "poles", stable: bool = False) -> list[complex]:
    """``n`` finite poles, complex ones in conjugate pairs; a ValueError saying what is wrong.

    A pair is matched up to a relative 1e-9 and then made exactly conjugate. With
    ``stable``, each real part must be negative (condition (10): ``A_nominal`` Hurwitz).
    """
    try:
        values = [complex(p) for p in poles]
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be numbers (complex as -4+2j), got {poles!r}") from None
    if len(values) != n:
        raise ValueError(f"{what}: give exactly {n}, got {len(values)}: {list(poles)!r}")
    for p in values:
        if not (math.isfinite(p.real) and math.isfinite(p.imag)):
            raise ValueError(f"{what} must be finite, got {p}")
    unstable = [p for p in values if not p.real < 0]
    if stable and unstable:
        shown = ", ".join(f"{p.real:g}" if p.imag == 0 else f"{p:g}" for p in unstable)
        raise ValueError(
            f"{what} must have negative real parts ((10): A_nominal Hurwitz), got {shown}; "
            "e.g. -7 -8 -9"
        )
    out, rest = [], list(values)
    while rest:
        p = rest.pop(0)
        if p.imag == 0:
            out.append(complex(p.real, 0.0))
            continue
        match = [q for q in rest if abs(q - p.conjugate()) <= 1e-9 * max(1.0, abs(p))]
        if not match:
            raise ValueError(
                f"{what}: complex pole {p} has no conjugate {p.conjugate()} among {values}; "
                "a real system has conjugate pairs"
            )
        rest.remove(match[0])
        out += [p, p.conjugate()]
    return out


def _no_solution_reason(system, p_design) -> str:
    """Why the coefficients cannot match: those that do not depend on the design at all."""
    import sympy as sp

    from .reduced import ALPHA, C1, C2

    fixed = [(label, sp.cancel(c)) for label, c in zip(("p2", "p1", "p0"), p_design, strict=True)]
    fixed = [(label, c) for label, c in fixed if not c.free_symbols & {ALPHA, C1, C2}]
    if not fixed:
        return ""
    said = ", ".join(f"{label} = {c}" for label, c in fixed)
    zeros = [label for label, c in fixed if c == 0]
    extra = ""
    if "p0" in zeros:
        extra = (
            ": A_nominal has a double eigenvalue 0 for every design"
            if "p1" in zeros
            else ": A_nominal has an eigenvalue 0 for every design"
        )
    return (
        f"the coefficients of (37) {said} are the same for every alpha, c1, c2 on "
        f"{system.name}{extra}"
    )


def _solve_triangular(basis, gens) -> list[dict]:
    """Real points of a zero-dimensional lex Groebner basis, last generator first."""
    import sympy as sp

    polys = [sp.Poly(g, *gens) for g in basis]

    def leading_gen(p):
        return next(i for i, g in enumerate(gens) if p.degree(g) > 0)

    solutions = [{}]
    for i in reversed(range(len(gens))):
        var = gens[i]
        mine = [p for p in polys if p.is_ground is False and leading_gen(p) == i]
        if not mine:
            raise ValueError(f"the placement equations leave {var} free")
        new = []
        for sol in solutions:
            if not sol:  # univariate polynomial: exact real roots, with multiplicity
                roots = {r for p in mine[:1] for r in sp.Poly(p.as_expr(), var).real_roots()}
                cands = [sp.Float(r.evalf(_DIGITS), _DIGITS) for r in roots]
            else:
                subs = [sp.Poly(p.as_expr().subs(sol), var) for p in mine]
                subs = [q for q in subs if not all(abs(c) < 1e-30 for c in q.all_coeffs())]
                q = min(subs, key=lambda q: q.degree())
                cands = []
                for r in q.nroots(n=_DIGITS, maxsteps=200):
                    if abs(sp.im(r)) <= sp.Float(10) ** (-30) * (1 + abs(r)):
                        cands.append(sp.re(r))
            for c in cands:
                s = {**sol, var: c}
                # keep the points every basis polynomial in these variables vanishes on
                if all(
                    abs(p.as_expr().subs(s)) < sp.Float(10) ** (-20) * (1 + _size(p, s))
                    for p in polys
                    if leading_gen(p) >= i
                ):
                    new.append(s)
        solutions = new
    return solutions


def place(system, poles) -> list[Placement]:
    """All real ``(alpha, c1, c2)`` that put the eigenvalues of ``A_nominal`` at ``poles``.

    Parameters
    ----------
    system : MechanicalSystem or str
        Or a built-in system's name (:func:`hsmc.systems.as_system`).
        On its nominal parameters.
    poles : sequence of 3 numbers
        Three reals, or a real and a complex-conjugate pair.

    Returns
    -------
    list of Placement
        Solutions with positive parameters first, then by alpha.

    Raises
    ------
    ValueError
        When no real design exists (with the reason), or the poles are malformed.
    """

    system = as_system(system)
    poles = check_poles(poles, 3)
    want = desired_coefficients(poles)
    polys = _specialize(derived(system).basis, want)
    points = None if polys is None else _solve_specialized(polys)
    if points:
        try:
            out = [_placement(system, *(float(v) for v in s)) for s in points]
        except ValueError:  # a point on the singular alpha: sympy decides
            out = []
        if out and all(_matches(system, p, want) for p in out):
            return sorted(out, key=lambda p: (not p.positive, p.alpha, p.c1, p.c2))
    return place_exact(system, poles)


def _placement(system, alpha, c1, c2) -> Placement:
    a = entries(system, alpha, c1, c2)
    return Placement(alpha, c1, c2, alpha > 0 and c1 > 0 and c2 > 0, reduced.eigenvalues(a))


def _matches(system, p: Placement, want, rtol: float = 1e-8) -> bool:
    """The design's exact coefficients of (37) are the wanted ones, up to the rounding of
    ``alpha, c1, c2`` to floats."""
    got = reduced.characteristic_coefficients(entries(system, p.alpha, p.c1, p.c2))
    scale = 1 + max(abs(w) for w in want)
    return all(abs(g - w) <= rtol * scale for g, w in zip(got, want, strict=True))


def place_exact(system, poles) -> list[Placement]:
    """:func:`place` computed by sympy for these poles (no design cache): the lex Groebner
    basis with rational coefficients, exact real roots, 50-digit back-substitution."""
    system = as_system(system)
    import sympy as sp

    from .reduced import ALPHA, C1, C2

    poles = check_poles(poles, 3)
    want = [sp.Rational(w.numerator, w.denominator) for w in desired_coefficients(poles)]
    got = reduced.characteristic_coefficients(reduced.entries_symbolic(system))
    nums, dens = _equations(got, want)
    # Rabinowitsch: t * (common denominator) = 1 keeps the singular alpha out
    t = sp.Dummy("t")
    denom = sp.lcm_list(dens, ALPHA, C1, C2)
    gens = (t, ALPHA, C1, C2)
    basis = sp.groebner(nums + [t * denom - 1], *gens, order="lex")
    where = f"eigenvalues {[_fmt(p) for p in poles]} for A_nominal of {system.name}"
    if list(basis.exprs) == [1]:
        why = _no_solution_reason(system, got)
        raise ValueError(
            f"no (alpha, c1, c2) gives {where}: the equations are inconsistent"
            + (f"; {why}" if why else "")
        )
    if not basis.is_zero_dimensional:
        raise ValueError(
            f"infinitely many (alpha, c1, c2) give {where}; fix one of them and "
            "check the design with hsmc.design.check"
        )
    elim = [g for g in basis.exprs if t not in g.free_symbols]
    points = _solve_triangular(elim, gens[1:])
    if not points:
        raise ValueError(f"no real (alpha, c1, c2) gives {where}: all solutions are complex")
    out = [_placement(system, *(float(s[v]) for v in (ALPHA, C1, C2))) for s in points]
    return sorted(out, key=lambda p: (not p.positive, p.alpha, p.c1, p.c2))


def _fmt(p: complex) -> str:
    return f"{p.real:g}" if p.imag == 0 else f"{p.real:g}{p.imag:+g}j"


def outer_pfl_gains(poles) -> tuple[float, float]:
    """Theorem 1's ``(k1, k2)`` from the two poles of ``e'' + k2 e' + k1 e = 0`` (5).

    Raises
    ------
    ValueError
        Unless both poles are in the open left half-plane (k1, k2 > 0).
    """
    p, q = check_poles(poles, 2, "outer-loop poles")
    k2, k1 = -(p + q).real, (p * q).real
    if not (p.real < 0 and q.real < 0):
        raise ValueError(
            f"outer-loop poles {_fmt(p)}, {_fmt(q)} must have negative real parts "
            f"(k1 = {k1:g}, k2 = {k2:g} must be > 0)"
        )
    return k1, k2


def outer_smc_gains(poles) -> tuple[float, float]:
    """Theorem 2's ``(c_outer, k_outer)`` from two real poles ``(-c_outer, -k_outer)``.

    ``s = c_outer e + e'`` (24) gives the sliding pole ``-c_outer``; the reaching law
    ``s' = -k_outer s`` (23, no switching term) the pole ``-k_outer``: the nominal error
    dynamics are ``e'' + (c_outer + k_outer) e' + c_outer k_outer e = 0``.

    Raises
    ------
    ValueError
        Unless both poles are real and negative.
    """
    p, q = check_poles(poles, 2, "outer-loop poles")
    if p.imag or q.imag or p.real >= 0 or q.real >= 0:
        raise ValueError(
            f"Theorem 2's outer loop has real poles -c_outer, -k_outer < 0; "
            f"got {_fmt(p)}, {_fmt(q)}"
        )
    return -p.real, -q.real
