"""Mechanical models: ``(D, C, G, B)`` to the affine form ``f1, f2, g1, g2`` of (2).

>>> from hsmc import systems
>>> pendubot = systems.get("pendubot")
>>> f1, f2, g1, g2 = pendubot.affine([0.1, 0.0, -0.2, 0.0])

A new system: build a :class:`MechanicalSystem` from sympy matrices (see its docstring and
``docs/systems.md``).
"""

from __future__ import annotations

from functools import cache

from .builtin import furuta, pendubot, quadrotor_stand
from .mechanical import MechanicalSystem, X

BUILTIN = {"pendubot": pendubot, "furuta": furuta, "quadrotor-stand": quadrotor_stand}


@cache
def _nominal(name: str) -> MechanicalSystem:
    return BUILTIN[name]()


def names() -> list[str]:
    """Names of the built-in systems."""
    return list(BUILTIN)


def get(name: str, **params: float) -> MechanicalSystem:
    """A built-in system by name, optionally with other parameter values.

    Raises
    ------
    ValueError
        For an unknown name or parameter, naming what is accepted.
    """
    if name not in BUILTIN:
        raise ValueError(f"unknown system {name!r}; accepted: {names()}")
    system = _nominal(name)
    return system.with_params(**params) if params else system


__all__ = ["MechanicalSystem", "X", "get", "names", "pendubot", "furuta", "quadrotor_stand"]
