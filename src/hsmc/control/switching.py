"""Switching functions of the reaching laws: ``sgn``, ``sat(S / eps)`` (Remark 3), ``tanh``."""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..jit import register_jitable

#: Codes of the switching functions inside the gains vector of a law.
SGN, SAT, TANH = 0, 1, 2
KINDS = {"sgn": SGN, "sat": SAT, "tanh": TANH}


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
        return math.tanh(S / eps)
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
