"""A control law bound to a system model and its gains: what simulation and codegen consume."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from ..design.defaults import plant_defaults
from .hierarchical import BOUND, N_TAIL, SINGULAR_POLICIES, STOP, advance_desired
from .switching import Switch


def parse_singular_policy(spec: str) -> tuple[str, float]:
    """``"stop"`` or ``"bound:DELTA"`` to ``(policy, delta)``, or a ValueError.

    ``stop``: the paper's law, the run stops at the singular set. ``bound:DELTA``: zeta's
    divisor ``d = alpha g2/g1 + 1`` is replaced by ``s0 max(s0 d, DELTA)``, ``s0`` the sign
    of ``d`` at the equilibrium, DELTA > 0 (``hierarchical.denominator``).
    """
    kind, _, value = str(spec).partition(":")
    if kind == "stop":
        if value:
            raise ValueError(f"singular policy stop takes no band, got {spec!r}")
        return "stop", 0.0
    if kind == "bound":
        try:
            delta = float(value)
        except ValueError:
            raise ValueError(
                f"singular policy {spec!r}: the band must be a number, e.g. bound:0.05"
            ) from None
        if not (math.isfinite(delta) and delta > 0):
            raise ValueError(f"singular policy {spec!r}: the band must be > 0 and finite")
        return "bound", delta
    raise ValueError(f"unknown singular policy {spec!r}; accepted: stop, bound:DELTA")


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
    limits : bool
        The law reads the gains vector's tail (``hierarchical.U_MAX`` ...): it clips its
        input at ``u_max``, conditions its desired trajectory (anti-windup) and follows the
        singular policy. Controllers of other laws refuse these options.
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
    limits: bool = False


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
    u_max : float, optional
        Actuator limit [input unit]: the law never commands ``|u| > u_max`` (default: none).
    anti_windup : bool
        Condition the desired trajectory on the saturated input (needs ``u_max``; laws that
        generate a desired trajectory, Theorems 1 and 2: docs/design.md).
    singular_policy : str
        ``"stop"`` (default, the paper's law) or ``"bound:DELTA"`` (zeta's divisor kept at
        least DELTA from zero on the equilibrium's side: the law stays defined across the
        singular set; DELTA must be below ``|alpha g2/g1 + 1|`` at the equilibrium;
        docs/design.md).
    **gains
        Values of ``spec.parameters``; missing ones take the defaults for this system.
    """

    def __init__(
        self,
        spec: LawSpec,
        model,
        switch="sgn",
        singular_tol=1e-3,
        *,
        u_max: float | None = None,
        anti_windup: bool = False,
        singular_policy: str = "stop",
        **gains,
    ):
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
        if u_max is not None and not (math.isfinite(u_max) and u_max > 0):
            raise ValueError(f"u_max must be a positive finite number, got {u_max!r}")
        if anti_windup and u_max is None:
            raise ValueError("anti_windup needs an actuator limit u_max")
        self.u_max = None if u_max is None else float(u_max)
        self.anti_windup = bool(anti_windup)
        self.singular_policy, self.singular_band = parse_singular_policy(singular_policy)
        if not spec.limits and (u_max is not None or anti_windup or singular_policy != "stop"):
            raise ValueError(
                f"controller {spec.name} has no u_max, anti-windup or singular policy of its "
                "own (the board's actuator limit still applies: Imperfections.u_max)"
            )
        unknown = [k for k in gains if k not in spec.parameters]
        if unknown:
            raise ValueError(
                f"unknown parameter(s) {unknown} for controller {spec.name}; "
                f"accepted: {list(spec.parameters)}"
            )
        missing_any = any(k not in gains for k in spec.parameters)
        # defaults that belong to this plant (design/defaults.py), and where they come from
        defaults, self.design_source = (
            plant_defaults(spec, model, gains) if missing_any else ({}, "given")
        )
        given = [k for k in spec.parameters if k in gains]
        if missing_any and given:
            # the user's values are not the defaults': say which ones are theirs
            if self.design_source == "given":  # some given, the others defaults all the same
                self.design_source = f"defaults of {spec.name} for {model.name}"
            self.design_source += f"; given: {', '.join(given)}"
        values = dict(defaults)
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
        _, _, g1_ref, g2_ref = model.affine(np.zeros(4))
        band = self.singular_band
        if self.singular_policy == "bound":
            d0 = self.gains["alpha"] * g2_ref / g1_ref + 1.0
            if not abs(d0) > band:
                raise ValueError(
                    f"singular policy bound:{band:g}: the band must be below "
                    f"|alpha g2/g1 + 1| = {abs(d0):.4g} at the equilibrium (else the law there "
                    "is not the paper's)"
                )
            band = math.copysign(band, d0)
        head = np.array([self.switch.code, self.switch.eps, self.singular_tol, g1_ref])
        extra = spec.prepare(model, self.gains) if spec.prepare else np.zeros(0)
        tail = np.array(
            [
                0.0 if self.u_max is None else self.u_max,
                1.0 if self.anti_windup else 0.0,
                float(BOUND if self.singular_policy == "bound" else STOP),
                band,
            ]
        )
        assert tail.size == N_TAIL and SINGULAR_POLICIES[self.singular_policy] == tail[2]
        self.gains_vector = np.concatenate(
            [head, [self.gains[k] for k in spec.parameters], np.asarray(extra, float), tail]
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

    @property
    def options(self) -> dict:
        """The settings beside the gains, as keyword arguments of the constructor."""
        policy = self.singular_policy
        if policy == "bound":
            policy = f"bound:{self.singular_band:g}"
        return {
            "switch": str(self.switch),
            "singular_tol": self.singular_tol,
            "u_max": self.u_max,
            "anti_windup": self.anti_windup,
            "singular_policy": policy,
        }

    def with_gains(self, **gains) -> Controller:
        """The same law, model and options with some gains replaced."""
        new = Controller(self.spec, self.model, **self.options, **{**self.gains, **gains})
        new.design_source = (
            self.design_source
            if set(gains).isdisjoint(("alpha", "c1", "c2"))
            else f"{self.design_source}; changed: {', '.join(sorted(gains))}"
        )
        return new

    def describe(self) -> dict:
        """The law, its options and gains, and where they come from: ``design`` (the gains:
        the paper's, defaults, placed for this plant or given, and which were given) and
        ``plant`` (the model's parameters: the paper's table, changed or computed from
        physical ones)."""
        return {
            "controller": self.spec.name,
            "title": self.spec.title,
            **self.options,
            "design": self.design_source,
            "plant": getattr(self.model, "source", ""),
            **self.gains,
        }
