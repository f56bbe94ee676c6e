"""The paper's stability conditions on ``A_nominal``: Hurwitz (10), Routh-Hurwitz (26), the
robust conditions of Corollary 1 (45) and the largest tolerated ``mu2``.

With ``p2, p1, p0`` the coefficients of (37), the four inequalities (26) are ``p2 > 0``,
``p1 > 0``, ``p0 > 0``, ``p2 p1 - p0 > 0``: together they are equivalent to ``A_nominal``
Hurwitz. (45) is (26) for ``A_nominal`` with ``a1`` replaced by ``a1 + delta`` for every
``|delta| <= mu2`` (a disturbance ``d2(x3)`` with ``|d d2/d x3| <= mu2``): each coefficient
is affine in ``delta``, so the worst case is an endpoint, and the largest ``mu2`` follows in
closed form. All values are computed in exact rational arithmetic and reported as floats.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from fractions import Fraction

import numpy as np

from ..systems import as_system
from . import reduced
from .derived import entries


@dataclass(frozen=True)
class Condition:
    """One inequality ``value > bound`` (or ``value < bound`` for ``relation == "<"``).

    Attributes
    ----------
    name : str
        Short label, e.g. ``"RH1"``.
    expression : str
        The inequality in the paper's terms (a1..a6, mu2).
    value : float
        The left-hand side.
    passed : bool
        Whether the strict inequality holds (decided in exact arithmetic).
    bound : float
        The right-hand side (0 for (26); depends on mu2 for (45)).
    relation : {">", "<"}
    """

    name: str
    expression: str
    value: float
    passed: bool
    bound: float = 0.0
    relation: str = ">"

    def to_dict(self) -> dict:
        return {
            "name": self.name,
            "expression": self.expression,
            "value": self.value,
            "relation": self.relation,
            "bound": self.bound,
            "pass": self.passed,
        }


def _condition(name, expression, lhs, rhs, relation=">") -> Condition:
    # exact numbers only (Fraction, int or sympy Rational): decided without round-off
    lhs, rhs = reduced._fraction(lhs), reduced._fraction(rhs)
    ok = bool(lhs > rhs) if relation == ">" else bool(lhs < rhs)
    return Condition(name, expression, float(lhs), ok, float(rhs), relation)


def routh_hurwitz(a) -> list[Condition]:
    """The four inequalities (26) on ``a = (a1, ..., a6)`` (exact rationals)."""
    a1, a2, a3, a4, a5, a6 = a
    return [
        _condition("RH1", "a2 + a6 < 0", a2 + a6, 0, "<"),
        _condition("RH2", "a2 a6 - a3 a5 - a1 > 0", a2 * a6 - a3 * a5 - a1, 0),
        _condition("RH3", "a1 a6 - a3 a4 > 0", a1 * a6 - a3 * a4, 0),
        _condition(
            "RH4",
            "(a2 + a6)(-a2 a6 + a3 a5 + a1) - a1 a6 + a3 a4 > 0",
            (a2 + a6) * (-a2 * a6 + a3 * a5 + a1) - a1 * a6 + a3 * a4,
            0,
        ),
    ]


def robust(a, mu2) -> list[Condition]:
    """The four robust inequalities (45) of Corollary 1 for a bound ``mu2 >= 0``.

    The third uses ``|a6| mu2``: the worst ``delta`` of ``(a1 + delta) a6``; the paper writes
    ``-a6 mu2``, the same for ``c2 > 0``.
    """
    a1, a2, a3, a4, a5, a6 = a
    m = reduced.exact(mu2)
    return [
        _condition("R1", "a2 + a6 < 0", a2 + a6, 0, "<"),
        _condition("R2", "a2 a6 - a3 a5 - a1 > mu2", a2 * a6 - a3 * a5 - a1, m),
        _condition("R3", "a1 a6 - a3 a4 > -a6 mu2", a1 * a6 - a3 * a4, abs(a6) * m),
        _condition(
            "R4",
            "(a2 + a6)(-a2 a6 + a3 a5 + a1) - a1 a6 + a3 a4 > |a2| mu2",
            (a2 + a6) * (-a2 * a6 + a3 * a5 + a1) - a1 * a6 + a3 * a4,
            abs(a2) * m,
        ),
    ]


def max_mu2(a) -> float | None:
    """The largest ``mu2`` for which (45) holds for every smaller bound (a supremum: (45)
    is strict, it fails at this value). ``None`` when (26) itself fails.

    Each of (45)'s inequalities reads ``H_i > k_i mu2`` with ``k_i = 1, |a6|, |a2|``
    (the first does not depend on mu2), hence ``min_i H_i / k_i`` over ``k_i > 0``.
    """
    rh = routh_hurwitz(a)
    if not all(c.passed for c in rh):
        return None
    a1, a2, a3, a4, a5, a6 = a
    H = [
        a2 * a6 - a3 * a5 - a1,
        a1 * a6 - a3 * a4,
        (a2 + a6) * (-a2 * a6 + a3 * a5 + a1) - a1 * a6 + a3 * a4,
    ]
    k = [Fraction(1), abs(a6), abs(a2)]
    return float(min(h / ki for h, ki in zip(H, k, strict=True) if ki > 0))


@dataclass
class DesignCheck:
    """The conditions of (10), (26) and (45) for one design ``(alpha, c1, c2)``.

    Attributes
    ----------
    system : str
    alpha, c1, c2 : float
        The design (Theorem 1 names).
    a : tuple of 6 float
        ``a1..a6`` of (10).
    eigenvalues : ndarray of complex, shape (3,)
        Of ``A_nominal``, sorted by real part.
    hurwitz : bool
        All eigenvalues in the open left half-plane (decided exactly, by (26)).
    routh_hurwitz : list of 4 Condition
    mu2 : float
    robust : list of 4 Condition
        (45) for ``mu2``.
    max_mu2 : float or None
        See :func:`max_mu2`.
    """

    system: str
    alpha: float
    c1: float
    c2: float
    a: tuple
    eigenvalues: np.ndarray
    hurwitz: bool
    routh_hurwitz: list = field(default_factory=list)
    mu2: float = 0.0
    robust: list = field(default_factory=list)
    max_mu2: float | None = None

    @property
    def robust_ok(self) -> bool:
        return all(c.passed for c in self.robust)

    @property
    def failures(self) -> list[str]:
        """One sentence per violated condition (empty for a good design)."""
        out = []
        if not self.hurwitz:
            eig = ", ".join(_fmt_complex(z) for z in self.eigenvalues)
            out.append(f"A_nominal is not Hurwitz (condition (10)): eigenvalues {eig}")
        out += [
            f"(26) {c.name} fails: {c.expression} with value {c.value:.6g}"
            for c in self.routh_hurwitz
            if not c.passed
        ]
        if self.hurwitz:
            out += [
                f"(45) {c.name} fails for mu2 = {self.mu2:g}: {c.expression} with value "
                f"{c.value:.6g} against {c.bound:.6g}"
                for c in self.robust
                if not c.passed
            ]
        return out

    def to_dict(self) -> dict:
        """The JSON form: floats, lists, ``eigenvalues`` as ``[re, im]`` pairs."""
        return {
            "system": self.system,
            "alpha": self.alpha,
            "c1": self.c1,
            "c2": self.c2,
            "a": list(self.a),
            "eigenvalues": [[float(z.real), float(z.imag)] for z in self.eigenvalues],
            "hurwitz": self.hurwitz,
            "routh_hurwitz": [c.to_dict() for c in self.routh_hurwitz],
            "mu2": self.mu2,
            "robust": [c.to_dict() for c in self.robust],
            "robust_pass": self.robust_ok,
            "max_mu2": self.max_mu2,
        }


def _fmt_complex(z) -> str:
    if z.imag == 0:
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{z.imag:+.6g}j"


def check(system, alpha: float, c1: float, c2: float, mu2: float = 0.0) -> DesignCheck:
    """Check a design against (10), (26) and (45).

    Parameters
    ----------
    system : MechanicalSystem or str
        Or a built-in system's name (:func:`hsmc.systems.as_system`).
        On its nominal parameters.
    alpha, c1, c2 : float
        The inner-loop design (Theorem 1 names).
    mu2 : float
        Bound on ``|d d2 / d x3|`` for Corollary 1, >= 0.

    Raises
    ------
    ValueError
        For a negative or non-finite ``mu2``, or a design with the origin on the singular
        set.
    """
    system = as_system(system)
    if not (np.isfinite(mu2) and mu2 >= 0):
        raise ValueError(f"mu2 must be a finite number >= 0, got {mu2!r}")
    a = entries(system, alpha, c1, c2)
    rh = routh_hurwitz(a)
    return DesignCheck(
        system=system.name,
        alpha=float(alpha),
        c1=float(c1),
        c2=float(c2),
        a=tuple(float(v) for v in a),
        eigenvalues=reduced.eigenvalues(a),
        hurwitz=all(c.passed for c in rh),
        routh_hurwitz=rh,
        mu2=float(mu2),
        robust=robust(a, mu2),
        max_mu2=max_mu2(a),
    )
