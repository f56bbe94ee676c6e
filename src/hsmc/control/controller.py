"""A control law bound to a system model and its gains: what simulation and codegen consume."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from .hierarchical import advance_desired
from .switching import Switch


@dataclass(frozen=True)
class LawSpec:
    """Everything that defines a kind of controller.

    Attributes
    ----------
    name : str
        CLI name, e.g. ``"pfl-smc"``.
    title : str
        Human name with the paper reference.
    law : callable
        ``law(t, x1..x6, f1, f2, g1, g2, gains) -> (u, zeta, s, S, code)``, plain Python
        that numba can compile.
    parameters : tuple of str
        Names of the law-specific gains, in the order of the gains vector.
    positive : tuple of str
        Gains that must be > 0; the others must be >= 0 unless listed in ``signed``.
    signed : tuple of str
        Gains of either sign.
    advance : callable
        ``advance(x5, x6, zeta, h) -> (x5, x6)``: the internal state after one hold.
    prepare : callable, optional
        ``prepare(system, gains) -> extra`` entries appended to the gains vector (e.g. an
        LQR gain computed from the linearization).
    defaults : mapping
        System name -> default gains.
    uses_switch : bool
        Whether the law has a switching function (``sgn``/``sat``/``tanh``) to choose.
    singular_codes : mapping of int to str
        What the law's own status codes (beyond 1: ``|g1|``, 2: ``|alpha g2/g1 + 1|``) mean,
        for the reason of a run that stops there.
    """

    name: str
    title: str
    law: Callable
    parameters: tuple
    positive: tuple = ()
    signed: tuple = ()
    advance: Callable = advance_desired
    prepare: Callable | None = None
    defaults: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    uses_switch: bool = True
    singular_codes: Mapping[int, str] = field(default_factory=dict)


class Controller:
    """A law with its gains, bound to the system model it uses (the nominal model).

    Parameters
    ----------
    spec : LawSpec
    model : MechanicalSystem
        The model the law evaluates ``f1, f2, g1, g2`` on (keeps nominal values when the
        simulated plant differs).
    switch : str or Switch
        Switching function: ``"sgn"``, ``"sat:EPS"`` or ``"tanh:EPS"``.
    singular_tol : float
        The law reports the singular set when ``|alpha g2/g1 + 1| < singular_tol`` or
        ``|g1| < singular_tol |g1(0)|``.
    **gains
        Values of ``spec.parameters``; missing ones take the defaults for this system.
    """

    def __init__(self, spec: LawSpec, model, switch="sgn", singular_tol=1e-3, **gains):
        self.spec = spec
        self.model = model
        self.switch = Switch.parse(switch)
        if not spec.uses_switch and self.switch != Switch("sgn"):
            raise ValueError(
                f"controller {spec.name} has no switching function to choose, "
                f"got switch={str(self.switch)!r}"
            )
        if not (math.isfinite(singular_tol) and singular_tol > 0):
            raise ValueError(f"singular_tol must be > 0, got {singular_tol}")
        self.singular_tol = float(singular_tol)
        unknown = [k for k in gains if k not in spec.parameters]
        if unknown:
            raise ValueError(
                f"unknown parameter(s) {unknown} for controller {spec.name}; "
                f"accepted: {list(spec.parameters)}"
            )
        values = dict(spec.defaults.get(model.name, {}))
        values.update({k: float(v) for k, v in gains.items()})
        missing = [k for k in spec.parameters if k not in values]
        if missing:
            raise ValueError(
                f"controller {spec.name} has no default for {missing} on system {model.name}; "
                "give them explicitly"
            )
        for k in spec.parameters:
            v = values[k]
            if not math.isfinite(v):
                raise ValueError(f"gain {k}={v} is not finite")
            if k in spec.positive and v <= 0:
                raise ValueError(f"gain {k} must be > 0, got {v}")
            if k not in spec.positive and k not in spec.signed and v < 0:
                raise ValueError(f"gain {k} must be >= 0, got {v}")
        self.gains = {k: values[k] for k in spec.parameters}
        g1_ref = model.affine(np.zeros(4))[2]
        head = np.array([self.switch.code, self.switch.eps, self.singular_tol, g1_ref])
        extra = spec.prepare(model, self.gains) if spec.prepare else np.zeros(0)
        self.gains_vector = np.concatenate(
            [head, [self.gains[k] for k in spec.parameters], np.asarray(extra, float)]
        )

    @property
    def name(self) -> str:
        return self.spec.name

    def __call__(self, t, x, f=None):
        """The law at time ``t`` [s] and augmented state ``x`` of shape (6,).

        Returns ``(u, zeta, s, S, code)`` evaluated on the controller's model.
        """
        x = np.asarray(x, dtype=float)
        f1, f2, g1, g2 = self.model.affine(x[:4]) if f is None else f
        return self.spec.law(t, *map(float, x), f1, f2, g1, g2, self.gains_vector)

    def describe(self) -> dict:
        return {
            "controller": self.spec.name,
            "title": self.spec.title,
            "switch": str(self.switch),
            "singular_tol": self.singular_tol,
            **self.gains,
        }
