"""Switching functions of the reaching laws: ``sgn``, ``sat(S / eps)`` (Remark 3), ``tanh``."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..jit import register_jitable

#: Codes of the switching functions inside the gains vector of a law.
SGN, SAT, TANH = 0, 1, 2
KINDS = {"sgn": SGN, "sat": SAT, "tanh": TANH}


#: ln 2 in two parts (the first with 21 trailing zero bits: n ln2_hi is exact) and 1/ln 2.
_LN2_HI, _LN2_LO = 6.93147180369123816490e-01, 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00
#: 1/k! for k = 2..13: expm1's Taylor polynomial on |r| <= ln2 / 2 (the rest is below 1e-17 r).
_E2, _E3, _E4, _E5, _E6, _E7, _E8, _E9, _E10, _E11, _E12, _E13 = (
    0.5,
    0.16666666666666666,
    0.041666666666666664,
    0.008333333333333333,
    0.001388888888888889,
    0.0001984126984126984,
    2.48015873015873e-05,
    2.7557319223985893e-06,
    2.755731922398589e-07,
    2.505210838544172e-08,
    2.08767569878681e-09,
    1.6059043836821613e-10,
)


@register_jitable
def tanh(x):
    """``tanh(x)`` as arithmetic a compiler vectorizes across cases (libm's is a call, which
    a loop over cases would make for every case whichever switch the law uses), within
    1e-15 of libm: ``tanh|x| = m / (m + 2)`` with ``m = expm1(2|x|)``, no cancellation;
    ``expm1(y) = 2^n (expm1(r) + 1) - 1`` with ``y = n ln 2 + r``, ``|r| <= ln2 / 2``, its
    Taylor polynomial, and ``2^n`` as a product of exact powers of two. NaN stays NaN."""
    a = abs(x)
    y = 40.0 if a > 20.0 else 2.0 * a  # tanh(20) is 1 in double precision
    n = np.floor(y * _INV_LN2 + 0.5)
    n = n if n == n else 0.0  # NaN: r and the result are NaN
    r = (y - n * _LN2_HI) - n * _LN2_LO
    q = _E11 + r * (_E12 + r * _E13)
    q = _E7 + r * (_E8 + r * (_E9 + r * (_E10 + r * q)))
    q = _E2 + r * (_E3 + r * (_E4 + r * (_E5 + r * (_E6 + r * q))))
    em1 = r + r * r * q
    k = int(n)  # 0..58
    p2 = (2.0 if k & 1 else 1.0) * (4.0 if k & 2 else 1.0) * (16.0 if k & 4 else 1.0)
    p2 = p2 * (256.0 if k & 8 else 1.0) * (65536.0 if k & 16 else 1.0)
    p2 = p2 * (4294967296.0 if k & 32 else 1.0)
    m = p2 * em1 + (p2 - 1.0)
    return math.copysign(m / (m + 2.0), x)


@register_jitable
def switch(S, kind, eps):
    """The switching function applied to a sliding variable ``S``.

    ``kind`` is ``SGN`` (``sgn(S)``), ``SAT`` (``sat(S / eps)``) or ``TANH``
    (``tanh(S / eps)``); ``eps`` [units of S] is the boundary-layer width.
    """
    if kind == SAT:
        v = S / eps
        return min(max(v, -1.0), 1.0)
    if kind == TANH:
        return tanh(S / eps)
    if S > 0.0:
        return 1.0
    if S < 0.0:
        return -1.0
    return 0.0


@dataclass(frozen=True)
class Switch:
    """A switching function: ``Switch("sgn")``, ``Switch("sat", 0.05)``, ``Switch("tanh", 0.05)``.

    Parameters
    ----------
    kind : {"sgn", "sat", "tanh"}
    eps : float
        Boundary-layer width, > 0 (ignored for ``sgn``).
    """

    kind: str = "sgn"
    eps: float = 1.0

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"unknown switching function {self.kind!r}; accepted: sgn, sat, tanh")
        if not (math.isfinite(self.eps) and self.eps > 0):
            raise ValueError(f"switching boundary layer eps must be > 0, got {self.eps}")

    @property
    def code(self) -> int:
        return KINDS[self.kind]

    @property
    def smooth(self) -> bool:
        """True for ``sat`` and ``tanh`` (an adaptive ODE solver can integrate them)."""
        return self.kind != "sgn"

    @classmethod
    def parse(cls, spec: str | Switch) -> Switch:
        """``"sgn"``, ``"sat:EPS"`` or ``"tanh:EPS"`` to a :class:`Switch`."""
        if isinstance(spec, Switch):
            return spec
        kind, _, eps = str(spec).partition(":")
        if kind == "sgn":
            if eps:
                raise ValueError(f"sgn takes no boundary layer, got {spec!r}")
            return cls("sgn")
        if kind in ("sat", "tanh"):
            if not eps:
                raise ValueError(f"{kind} needs a boundary layer: '{kind}:EPS', got {spec!r}")
            try:
                value = float(eps)
            except ValueError:
                raise ValueError(f"boundary layer of {spec!r} is not a number") from None
            return cls(kind, value)
        raise ValueError(f"unknown switching function {spec!r}; accepted: sgn, sat:EPS, tanh:EPS")

    def __str__(self) -> str:
        return "sgn" if self.kind == "sgn" else f"{self.kind}:{self.eps:g}"
