"""Mechanical models: ``(D, C, G, B)`` to the affine form ``f1, f2, g1, g2`` of (2).

>>> from hsmc import systems
>>> pendubot = systems.get("pendubot")
>>> f1, f2, g1, g2 = pendubot.affine([0.1, 0.0, -0.2, 0.0])

The pendubot and the Furuta pendulum also take physical parameters, mapped onto the
paper's lumped ones (``systems.get("pendubot", m1=..., m2=..., l1=..., lc1=..., lc2=...,
I1=..., I2=...)``, inertias about the centres of mass; :data:`PHYSICAL`). A new system:
build a :class:`MechanicalSystem` from sympy matrices, or from its Lagrangian with
:mod:`hsmc.systems.lagrangian` (see ``docs/systems.md``).

A built-in system is read from its model card (:mod:`.card`), shipped in the package:
importing this package and ``get(name)`` load no sympy (it is imported when a symbolic field
such as ``D`` or ``affine_exprs`` is first asked for).
"""

from __future__ import annotations

from functools import cache

from .builtin import (
    PHYSICAL,
    Parametrization,
    acrobot,
    cart_pole,
    crane,
    furuta,
    inertia_wheel,
    pendubot,
    quadrotor_stand,
    tora,
)
from .mechanical import MechanicalSystem

BUILTIN = {
    "pendubot": pendubot,
    "furuta": furuta,
    "quadrotor-stand": quadrotor_stand,
    "acrobot": acrobot,
    "cart-pole": cart_pole,
    "inertia-wheel": inertia_wheel,
    "tora": tora,
    "crane": crane,
}


@cache
def _nominal(name: str) -> MechanicalSystem:
    """The built-in system from its shipped model card, or (a card that is stale or fails
    its checks, said on stderr) built with sympy."""
    from .card import card_key, read_card
    from .mechanical import say_once

    build = BUILTIN[name]
    system, why = read_card(name, build)
    if system is None:
        say_once(f"the shipped model card of {name} is not used: {why}; deriving it with sympy")
        system = build()
        system.__dict__["_model_key"] = card_key(name)
    return system


def __getattr__(name):
    # X (the state symbols, sympy): made when first asked for
    if name == "X":
        from .mechanical import state_symbols

        return state_symbols()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def names() -> list[str]:
    """Names of the built-in systems."""
    return list(BUILTIN)


def get(name: str, **params: float) -> MechanicalSystem:
    """A built-in system by name, optionally with other parameter values.

    For the pendubot and the Furuta pendulum, ``params`` may instead be the physical
    parameters of :data:`PHYSICAL` (all of them; ``g`` defaults to 9.81 m/s^2): they are
    mapped onto the lumped ones, and kept in the system's ``physical``.

    Raises
    ------
    ValueError
        For an unknown name or parameter, a mix of lumped and physical parameters, or an
        incomplete physical set, naming what is accepted.
    """
    if name not in BUILTIN:
        raise ValueError(f"unknown system {name!r}; accepted: {names()}")
    system = _nominal(name)
    if not params:
        return system
    phys = PHYSICAL.get(name)
    if phys is not None and set(params) & (set(phys.units) - set(system.params)):
        lumped_given = sorted(set(params) & set(system.params) - set(phys.units))
        if lumped_given:
            raise ValueError(
                f"give {name}'s lumped parameters {list(system.params)} or its physical ones "
                f"{list(phys.units)}, not both (got {lumped_given} with physical ones)"
            )
        new = system.with_params(**phys.lumped(**params))
        new.physical = {k: float({**phys.defaults, **params}[k]) for k in phys.units}
        new.source = "lumped parameters computed from the physical ones given: " + ", ".join(
            f"{k}={v:g}" for k, v in new.physical.items()
        )
        return new
    new = system.with_params(**params)
    changed = ", ".join(f"{k}={float(v):g}" for k, v in params.items())
    new.source = f"{system.source}, with {changed} given"
    return new


def as_system(system: MechanicalSystem | str) -> MechanicalSystem:
    """``system`` itself, or the built-in system of that name at its nominal parameters
    (:func:`get`): the one check of a system argument, made by every function that takes
    one (``design.place("pendubot", ...)`` and ``design.place(systems.get("pendubot"),
    ...)`` are the same call).

    Raises
    ------
    ValueError
        For an unknown name or anything that is neither, naming what is accepted.
    """
    if isinstance(system, MechanicalSystem):
        return system
    if isinstance(system, str):
        return get(system)
    raise ValueError(
        "system must be a MechanicalSystem (hsmc.systems.get(NAME) or one's own) or the name "
        f"of a built-in one {names()}, got {system!r}"
    )


def parameter_names(name: str) -> list[str]:
    """The parameters ``get(name, ...)`` accepts: the lumped ones, then the physical ones of
    :data:`PHYSICAL` (pendubot, Furuta) not among them."""
    if name not in BUILTIN:
        raise ValueError(f"unknown system {name!r}; accepted: {names()}")
    lumped = list(_nominal(name).params)
    phys = PHYSICAL.get(name)
    return lumped + ([k for k in phys.units if k not in lumped] if phys else [])


__all__ = [
    "BUILTIN",
    "MechanicalSystem",
    "PHYSICAL",
    "Parametrization",
    "X",
    "acrobot",
    "as_system",
    "cart_pole",
    "crane",
    "furuta",
    "get",
    "inertia_wheel",
    "names",
    "parameter_names",
    "pendubot",
    "quadrotor_stand",
    "tora",
]
