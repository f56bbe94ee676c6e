"""Additive disturbances ``d1(x, t), d2(x, t)`` of (4), as named, compilable kernels.

Every kernel is ``kernel(t, x1, x2, x3, x4, dp) -> (d1, d2)`` with its parameters in the
vector ``dp``; numba compiles the same function the plain path runs. Any Python callable
``d(x, t) -> (d1, d2)`` is accepted too; it runs on the plain path only.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np


def _none(t, x1, x2, x3, x4, dp):
    return 0.0, 0.0


def _paper_sin(t, x1, x2, x3, x4, dp):
    d = dp[0] * np.sin(x3)
    return d, d


def _paper_varying(t, x1, x2, x3, x4, dp):
    d = dp[0] * np.sin(2.0 * np.pi * dp[1] * t) * np.sin(x3)
    return d, d


def _constant(t, x1, x2, x3, x4, dp):
    return dp[0], dp[1]


def _callable_kernel(fn):
    """A kernel (plain path only) around a user's ``d(x, t) -> (d1, d2)``."""

    def kernel(t, x1, x2, x3, x4, dp):
        d1, d2 = fn(np.array([x1, x2, x3, x4]), t)
        return float(d1), float(d2)

    return kernel


@dataclass(frozen=True)
class NamedDisturbance:
    name: str
    kernel: Callable
    parameters: tuple
    defaults: tuple
    doc: str
    #: bound on |d1| and |d2| given the parameters (for checking D1, D2)
    bound: Callable = field(default=lambda dp: (0.0, 0.0))


NAMED = {
    "none": NamedDisturbance("none", _none, (), (), "d1 = d2 = 0"),
    "paper-sin": NamedDisturbance(
        "paper-sin",
        _paper_sin,
        ("amplitude",),
        (0.5,),
        "d1 = d2 = amplitude sin(x3) (paper Figs. 5-6, 9, 11-12; amplitude 0.5)",
        bound=lambda dp: (abs(dp[0]), abs(dp[0])),
    ),
    "paper-varying": NamedDisturbance(
        "paper-varying",
        _paper_varying,
        ("amplitude", "frequency"),
        (5.0, 0.5),
        "d1 = d2 = amplitude sin(2 pi frequency t) sin(x3): a sinusoid in x3 whose amplitude "
        "varies between -amplitude and +amplitude (paper Figs. 7-8 give no formula; "
        "amplitude 5, frequency 0.5 Hz chosen here)",
        bound=lambda dp: (abs(dp[0]), abs(dp[0])),
    ),
    "constant": NamedDisturbance(
        "constant",
        _constant,
        ("d1", "d2"),
        (0.1, 0.1),
        "d1, d2 constant",
        bound=lambda dp: (abs(dp[0]), abs(dp[1])),
    ),
}


@dataclass(frozen=True)
class Disturbance:
    """A disturbance ready for simulation: a kernel and its parameter vector.

    Use :func:`make` to build one.
    """

    name: str
    kernel: Callable  # for a user's callable: a plain-path wrapper around it
    dp: np.ndarray
    callable: Callable | None = None  # a user's d(x, t) (plain path only)

    @property
    def compilable(self) -> bool:
        return self.callable is None

    def __call__(self, t: float, x) -> tuple[float, float]:
        """``(d1, d2)`` at time ``t`` [s] and plant state ``x`` of shape (4,)."""
        if self.callable is not None:
            d1, d2 = self.callable(np.asarray(x, dtype=float), t)
            return float(d1), float(d2)
        return self.kernel(t, *map(float, x[:4]), self.dp)

    def describe(self) -> dict:
        if self.callable is not None:
            return {"name": self.name}
        spec = NAMED[self.name]
        return {
            "name": self.name,
            "formula": spec.doc,
            **dict(zip(spec.parameters, map(float, self.dp), strict=True)),
        }


def make(spec: str | Callable | Disturbance | None = None, **params: float) -> Disturbance:
    """A disturbance by name (``none``, ``paper-sin``, ``paper-varying``, ``constant``) with
    optional parameters, or from a callable ``d(x, t) -> (d1, d2)``.

    Raises
    ------
    ValueError
        For an unknown name or parameter, or a non-finite parameter.
    """
    if isinstance(spec, Disturbance):
        return spec
    if spec is None:
        spec = "none"
    if callable(spec):
        return Disturbance(
            getattr(spec, "__name__", "custom"), _callable_kernel(spec), np.zeros(0), spec
        )
    if spec not in NAMED:
        raise ValueError(f"unknown disturbance {spec!r}; accepted: {list(NAMED)} or a callable")
    named = NAMED[spec]
    values = dict(zip(named.parameters, named.defaults, strict=True))
    for k, v in params.items():
        if k not in values:
            raise ValueError(
                f"unknown parameter {k!r} for disturbance {spec}; accepted: {list(values)}"
            )
        if not math.isfinite(float(v)):
            raise ValueError(f"disturbance parameter {k}={v} is not finite")
        values[k] = float(v)
    return Disturbance(spec, named.kernel, np.array(list(values.values()), dtype=float))


def parse(text: str, extra: Mapping[str, float] | None = None) -> Disturbance:
    """``"NAME"`` or ``"NAME:k=v,k=v"`` (CLI form) to a :class:`Disturbance`."""
    name, _, rest = text.partition(":")
    params = dict(extra or {})
    for item in filter(None, rest.split(",")):
        key, sep, value = item.partition("=")
        if not sep:
            raise ValueError(f"disturbance parameter {item!r} is not KEY=VALUE")
        try:
            params[key.strip()] = float(value)
        except ValueError:
            raise ValueError(f"disturbance parameter {item!r}: {value!r} is not a number") from None
    return make(name, **params)
