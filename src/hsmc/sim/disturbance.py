"""Additive disturbances ``d1(x, t), d2(x, t)`` of (4), as named, compilable kernels.

Every kernel is ``kernel(t, x1, x2, x3, x4, dp) -> (d1, d2)`` with its parameters in the
vector ``dp``; numba compiles the same function the plain path runs. The simulation paths
compile one function for them all, :func:`builtin`, which selects the disturbance by an
integer kind carried in its vector (:meth:`Disturbance.kernel_dp`): a system and a law need
one compiled module whatever the built-in disturbance. Any Python callable
``d(x, t) -> (d1, d2)`` is accepted too; it runs on the plain path only.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

import numpy as np

from ..jit import register_jitable


@register_jitable
def _none(t, x1, x2, x3, x4, dp):
    return 0.0, 0.0


@register_jitable
def _paper_sin(t, x1, x2, x3, x4, dp):
    d = dp[0] * np.sin(x3)
    return d, d


@register_jitable
def _paper_varying(t, x1, x2, x3, x4, dp):
    d = dp[0] * np.sin(2.0 * np.pi * dp[1] * t) * np.sin(x3)
    return d, d


@register_jitable
def _constant(t, x1, x2, x3, x4, dp):
    return dp[0], dp[1]


@register_jitable
def _pulses(t, x1, x2, x3, x4, dp):
    # dp = [width, t_1, a1_1, a2_1, t_2, a1_2, a2_2, ...]: Gaussian bumps in time
    d1, d2 = 0.0, 0.0
    w = dp[0]
    for j in range((len(dp) - 1) // 3):  # len: dp may be a tuple (the lanes of run_batch)
        z = (t - dp[1 + 3 * j]) / w
        e = np.exp(-0.5 * z * z)
        d1 += dp[2 + 3 * j] * e
        d2 += dp[3 + 3 * j] * e
    return d1, d2


#: The built-in kinds in the order of their integer code in :func:`builtin`.
KINDS = ("none", "paper-sin", "paper-varying", "constant", "pulses")
#: Length of the vector :func:`builtin` reads for every kind but ``none`` at least (the kind
#: and three parameters): shorter ones are padded with zeros, so every kind's constant
#: indices are in range when the vector is a tuple, and the kinds with fewer parameters
#: share one tuple type.
KERNEL_DP_MIN = 4
#: Length of ``none``'s vector (``[0, 0, 0]``), no other kind's: :func:`builtin` tells it
#: by its length alone.
NONE_WIDTH = 3


def builtin(t, x1, x2, x3, x4, dp):
    """Every built-in disturbance as one kernel: ``dp = [kind, *parameters]`` with ``kind``
    the index in :data:`KINDS` (as a float; :meth:`Disturbance.kernel_dp` builds it), the
    parameters those of that kind's own kernel, which runs on ``dp[1:]`` (the same
    operations, so the same bits)."""
    if len(dp) == NONE_WIDTH:
        # ``none``, the only kind with this width: the lanes of run_batch pass the vector as
        # a tuple, whose length is a constant, so their loops keep no trace of the others
        return 0.0, 0.0
    kind = dp[0]
    q = dp[1:]
    # every other kind evaluated, then one selected: a branch on the kind inside the lane
    # loops of run_batch kept them from vectorizing (3.6x slower); what depends on t alone
    # is hoisted out of them, and the pulses' loop is empty for the other kinds
    a1, _ = _paper_sin(t, x1, x2, x3, x4, q)
    b1, _ = _paper_varying(t, x1, x2, x3, x4, q)
    c1, c2 = _constant(t, x1, x2, x3, x4, q)
    e1, e2 = _pulses(t, x1, x2, x3, x4, q)
    d = a1 if kind == 1.0 else b1  # d1 = d2 for these two
    d1 = d if kind <= 2.0 else (c1 if kind == 3.0 else (e1 if kind == 4.0 else 0.0))
    d2 = d if kind <= 2.0 else (c2 if kind == 3.0 else (e2 if kind == 4.0 else 0.0))
    return d1, d2


def _pulses_bound(dp):
    n = (len(dp) - 1) // 3
    return (
        float(sum(abs(dp[2 + 3 * j]) for j in range(n))),
        float(sum(abs(dp[3 + 3 * j]) for j in range(n))),
    )


#: Parameters of one pulse of the ``pulses`` disturbance, after the shared ``width``.
PULSE_FIELDS = ("time", "a1", "a2")


def _check_width(width) -> None:
    """The pulses' width [s]: a finite number > 0 (each pulse divides by it)."""
    if not (math.isfinite(width) and width > 0):
        raise ValueError(f"pulse width must be a finite number > 0 [s], got {width}")


def pulses_dp(rng, n_cases: int, n_pulses: int, amplitude: float, t_range, width: float):
    """Per-case parameter vectors of the ``pulses`` disturbance, drawn from ``rng``.

    Each case gets ``n_pulses`` pulses at times uniform in ``t_range`` [s], with amplitudes
    ``a1, a2`` on both coordinates drawn from ``N(0, amplitude^2)`` independently.

    Parameters
    ----------
    rng : numpy.random.Generator
    n_cases, n_pulses : int
    amplitude : float
        Standard deviation of a pulse's peak [rad/s^2] (the units of (4)), >= 0.
    t_range : (float, float)
        Window of the pulse times [s].
    width : float
        Standard deviation of each pulse in time [s], > 0.

    Returns
    -------
    ndarray, shape (n_cases, 1 + 3 n_pulses)
        Rows ``[width, t_1, a1_1, a2_1, ...]`` for ``run_batch(..., dp=...)``.
    """
    _check_width(width)
    if not (math.isfinite(amplitude) and amplitude >= 0):
        raise ValueError(f"pulse amplitude must be >= 0, got {amplitude}")
    lo, hi = map(float, t_range)
    if not (math.isfinite(lo) and math.isfinite(hi) and lo <= hi):
        raise ValueError(f"pulse time window must be (lo, hi) with lo <= hi, got {t_range}")
    out = np.empty((n_cases, 1 + 3 * n_pulses))
    out[:, 0] = width
    out[:, 1::3] = rng.uniform(lo, hi, (n_cases, n_pulses))
    out[:, 2::3] = rng.normal(0.0, amplitude, (n_cases, n_pulses))
    out[:, 3::3] = rng.normal(0.0, amplitude, (n_cases, n_pulses))
    return out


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
    "pulses": NamedDisturbance(
        "pulses",
        _pulses,
        ("width", "time", "a1", "a2"),
        (0.05, 1.0, 1.0, 1.0),
        "d_i = sum_j a_ij exp(-(t - time_j)^2 / (2 width^2)): Gaussian pulses in time on both "
        "coordinates (the benchmark's perturbation; one pulse by name, any number of "
        "(time, a1, a2) triples as a dp vector, see pulses_dp)",
        bound=_pulses_bound,
    ),
}


_KIND_OF = {NAMED[k].kernel: i for i, k in enumerate(KINDS)}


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

    @property
    def kind(self) -> int | None:
        """Index of this disturbance's kernel in :data:`KINDS`, or None (a user's callable or
        kernel): then :attr:`piece` is its own kernel."""
        return _KIND_OF.get(self.kernel)

    @property
    def piece(self) -> Callable:
        """The disturbance piece the simulation kernels are built with: :func:`builtin` for
        every built-in kind (one compiled module per system for every built-in kind and law),
        else :attr:`kernel`.
        Its parameters: :meth:`kernel_dp`."""
        return self.kernel if self.kind is None else builtin

    def kernel_dp(self, dp=None) -> np.ndarray:
        """The parameter vector(s) :attr:`piece` reads: ``dp`` (default :attr:`dp`; shape
        (n_d,) or (n, n_d)) behind a column of the kind and padded with zeros to
        :data:`KERNEL_DP_MIN` entries for a built-in kind (``none``: :data:`NONE_WIDTH`),
        else ``dp`` itself."""
        dp = self.dp if dp is None else np.asarray(dp, dtype=float)
        kind = self.kind
        if kind is None:
            return dp
        lead = dp.shape[:-1]
        width = NONE_WIDTH if kind == 0 else max(KERNEL_DP_MIN, dp.shape[-1] + 1)
        out = np.zeros((*lead, width))
        out[..., 0] = kind
        out[..., 1 : 1 + dp.shape[-1]] = dp
        return out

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
        if self.dp.size != len(spec.parameters):  # several pulses: the vector as it is
            return {"name": self.name, "formula": spec.doc, "dp": self.dp.tolist()}
        return {
            "name": self.name,
            "formula": spec.doc,
            **dict(zip(spec.parameters, map(float, self.dp), strict=True)),
        }


def make(spec: str | Callable | Disturbance | None = None, **params: float) -> Disturbance:
    """A disturbance by name (``none``, ``paper-sin``, ``paper-varying``, ``constant``,
    ``pulses``) with
    optional parameters, or from a callable ``d(x, t) -> (d1, d2)``.

    Raises
    ------
    ValueError
        For an unknown name or parameter, a non-finite parameter, or a pulse width that is
        not > 0 s.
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
    if spec == "pulses":  # its width, checked as for any number of pulses
        return pulses(list(values.values()))
    return Disturbance(spec, named.kernel, np.array(list(values.values()), dtype=float))


def pulses(dp) -> Disturbance:
    """The ``pulses`` disturbance with any number of pulses: ``dp = [width, t_1, a1_1, a2_1,
    ...]`` (one row of :func:`pulses_dp`; width [s], times [s], amplitudes [rad/s^2])."""
    dp = np.asarray(dp, dtype=float)
    if dp.ndim != 1 or dp.size < 1 or (dp.size - 1) % 3 or not np.all(np.isfinite(dp)):
        raise ValueError(
            "pulses parameters must be finite [width, time, a1, a2, time, a1, a2, ...], "
            f"got {dp.tolist()}"
        )
    _check_width(dp[0])
    return Disturbance("pulses", _pulses, dp)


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
