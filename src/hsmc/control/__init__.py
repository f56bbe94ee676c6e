"""Control laws: Theorem 1 (PFL-SMC), Theorem 2 (SMC-SMC), switching functions, baselines.

>>> from hsmc import control, systems
>>> ctrl = control.get("pfl-smc", systems.get("pendubot"), switch="sat:0.05")

Every law is one plain-Python function ``law(t, x1..x6, f1, f2, g1, g2, gains)``; the
simulation kernels compile that same function with numba.
"""

from __future__ import annotations

from ..design.defaults import DEFAULTS, paper_x0
from . import baselines
from .controller import Controller, LawSpec
from .registry import REGISTRY, get, names, register
from .switching import Switch

__all__ = [
    "DEFAULTS",
    "REGISTRY",
    "Controller",
    "LawSpec",
    "Switch",
    "baselines",
    "get",
    "names",
    "paper_x0",
    "register",
]
