"""The closed-loop kernels: one source, run plain or compiled by numba.

:func:`hsmc.sim.compose.build` composes a system's affine form, a control law and a disturbance into

- ``control``: the law evaluated on the controller's model parameters,
- ``plant_rhs``: the plant's ``x'`` with input and disturbance,
- ``rk4``: one fixed RK4 step of the plant (input held, or given at the stage times),
- ``accumulate``: the online metrics of one sample,
- ``classify``: diverged / converged / still running; ``verdict``: that, or the law's
  singular set at a finite state,
- ``loop``: a whole run, with the board's measurement and actuator pipeline (neutral for
  the ideal loop), recorded (every sample, or every ``every``-th) or not at all (batches).

``loop`` takes its inputs as a few named records (``collections.namedtuple``, which numba
compiles as typed tuples): :class:`Settings` (step sizes, horizon, tolerances, which
coordinates are revolute), :class:`Params` (plant, model, gains and disturbance vectors),
:class:`Board` (the sampled-data pipeline and its noise), :class:`Outcome` (what a run
leaves: final state, last measurement, metrics, actuator counts) and :class:`Record` (the
time series, when kept).

With ``jit=True`` every piece is compiled with numba (once per combination, cached for the
process); with ``jit=False`` the very same functions run as plain Python, which is how
a Python-callable disturbance is supported. ``simulate``, ``sim.hardware`` and the batch
engine all run ``loop``.

Noise is drawn inside the loop from a counter-based generator (:func:`normal`): the draw
for (seed, case, sample, channel) is a pure function of those four integers, so the plain
and compiled paths, any thread order and any block size give the same numbers, and
``simulate`` (case 0) equals case 0 of a batch with the same seed.
"""

from __future__ import annotations

import math
import re
from collections import namedtuple
from functools import lru_cache

import numpy as np

from ..jit import JITABLE_OPTIONS, register_jitable

#: Run status codes.
FINISHED, CONVERGED, DIVERGED, SINGULAR = 0, 1, 2, 3
#: The law code of a module of every built-in law called with gains that carry no law's
#: mark (``hsmc.sim.kernel_cache.kernel_gains``): no law runs, the run stops and says so.
NO_LAW_MARK = 99
STATUS_NAMES = {
    FINISHED: "finished",
    CONVERGED: "converged",
    DIVERGED: "diverged",
    SINGULAR: "singular",
}

#: Layout of the metrics vector filled by ``accumulate``. ``M_LAST_ABOVE``: last sample time
#: with a coordinate (x1 or x3) outside the settling band (-1: never); ``M_CHATTER``: peak
#: ``|x2|, |x4|`` since then; ``M_U_LO, M_U_HI``: range of the applied u since then.
M_LAST_ABOVE, M_PEAK_U, M_IAE, M_ISE, M_ENERGY, M_TV_U, M_U_PREV = 0, 1, 2, 6, 10, 11, 12
M_CHATTER, M_U_LO, M_U_HI = 13, 14, 15
N_METRICS = 16
#: Layout of the actuator counts ``hw``: saturated samples, applied samples, peak |u_command|.
H_SATURATED, H_APPLIED, H_PEAK_COMMAND = 0, 1, 2
N_HW = 3
#: Noise channels of :func:`normal`: measurements of x1..x4, then the applied input.
CH_TORQUE = 4

TWO_PI = 2.0 * math.pi
#: Length of the estimator's parameter vector (``Board.est_par``; sim.estimators.N_EST_PAR).
N_EST_PAR = 28
_M32 = 0xFFFFFFFF

Settings = namedtuple(
    "Settings",
    [
        "dt",  # plant step [s]
        "n_sub",  # plant steps per controller period
        "n_samples",  # controller periods in the horizon
        "conv_tol",  # converged: max |x - x*| below this (x* the nearest equivalent equilibrium)
        "div_bound",  # diverged: a state beyond this or not finite
        "settle_tol",  # band of the coordinates x1, x3 for the settling time
        "stop_on_converge",  # stop as soon as converged
        "wrap1",  # 2 pi if x1 is a revolute coordinate, else 0
        "wrap3",  # same for x3
    ],
)
Params = namedtuple("Params", ["plant", "model", "gains", "dp"])
Board = namedtuple(
    "Board",
    [
        "quantum",  # encoder step of x1 [rad]; 0: exact
        "quantum3",  # encoder step of x3 [rad]; 0: exact
        "estimator",  # the estimator's kind (sim.estimators.EST_*; 0: rates measured)
        "est_par",  # ndarray (N_EST_PAR,): its parameters (sim.estimators documents them)
        "delay",  # measurement delay [samples]
        "u_max",  # actuator limit (inf: none)
        "u_step",  # command resolution [input unit] (0: exact), e.g. u_max / PWM steps
        "tau",  # actuator time constant [s] (0: no lag)
        "noise_std",  # ndarray (4,): measurement noise of x1..x4
        "bias",  # ndarray (4,): constant measurement offsets of x1..x4 (a gyro's bias)
        "torque_std",  # noise added to the applied input each sample
        "seed_lo",  # the noise seed as two 32-bit words
        "seed_hi",
        "predict",  # carry the delayed estimate over the delay on the model (the predictor)
    ],
)
Outcome = namedtuple("Outcome", ["final", "seen", "m", "hw"])
Record = namedtuple("Record", ["on", "every", "T", "X", "Y", "U", "Uc", "s", "S"])


def settings(
    dt, n_sub, n_samples, conv_tol, div_bound, settle_tol, stop_on_converge, revolute
) -> Settings:
    """A :class:`Settings` record with the types the compiled loop expects."""
    r1, r3 = (bool(v) for v in revolute)
    return Settings(
        float(dt),
        int(n_sub),
        int(n_samples),
        float(conv_tol),
        float(div_bound),
        float(settle_tol),
        bool(stop_on_converge),
        TWO_PI if r1 else 0.0,
        TWO_PI if r3 else 0.0,
    )


def neutral_board() -> Board:
    """The ideal sampled-data pipeline: exact measurements, no delay, no actuator limits."""
    return Board(
        0.0, 0.0, 0, np.zeros(N_EST_PAR), 0, math.inf, 0.0, 0.0, np.zeros(4), np.zeros(4), 0.0,
        0, 0, False,
    )  # fmt: skip


def new_metrics(n: int | None = None) -> np.ndarray:
    """An empty metrics vector for ``accumulate``, shape (N_METRICS,) or (n, N_METRICS)."""
    m = np.zeros(N_METRICS if n is None else (n, N_METRICS))
    m[..., M_LAST_ABOVE] = -1.0
    m[..., M_U_LO] = math.inf
    m[..., M_U_HI] = -math.inf
    return m


# -- the counter-based noise generator ------------------------------------------------------
@register_jitable
def fmix32(h):
    """MurmurHash3's 32-bit finalizer on an integer in [0, 2^32) (exact in int64 arithmetic:
    only the low 32 bits of each product are kept)."""
    h = h ^ (h >> 16)
    h = (h * 0x85EBCA6B) & _M32
    h = h ^ (h >> 13)
    h = (h * 0xC2B2AE35) & _M32
    return h ^ (h >> 16)


@register_jitable
def hash_words(seed_lo, seed_hi, case, k, word):
    """A 32-bit hash of five counters (each folded in through :func:`fmix32`)."""
    h = fmix32((seed_lo + 0x9E3779B9) & _M32)
    h = fmix32((h ^ seed_hi) & _M32)
    h = fmix32((h ^ (case & _M32)) & _M32)
    h = fmix32((h ^ ((case >> 32) & _M32)) & _M32)
    h = fmix32((h ^ (k & _M32)) & _M32)
    h = fmix32((h ^ ((k >> 32) & _M32)) & _M32)
    return fmix32((h ^ word) & _M32)


@register_jitable
def uniform(seed_lo, seed_hi, case, k, word):
    """A uniform number in (0, 1) with 53 random bits, a pure function of its counters."""
    a = hash_words(seed_lo, seed_hi, case, k, 2 * word) >> 5
    b = hash_words(seed_lo, seed_hi, case, k, 2 * word + 1) >> 6
    return (a * 67108864.0 + b + 0.5) / 9007199254740992.0


@register_jitable
def normal(seed_lo, seed_hi, case, k, channel):
    """A standard normal draw for (seed, case, sample ``k``, ``channel``) by Box-Muller on
    two :func:`uniform` numbers: the same on every path and in any order."""
    u1 = uniform(seed_lo, seed_hi, case, k, 2 * channel)
    u2 = uniform(seed_lo, seed_hi, case, k, 2 * channel + 1)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(TWO_PI * u2)


@register_jitable
def offset(x, wrap):
    """``x`` minus the nearest multiple of ``wrap`` (a revolute coordinate's distance to the
    nearest equivalent equilibrium); ``x`` itself when ``wrap`` is 0."""
    # in floats and selected: no branch, no float-int round trip, so a loop over lanes
    # that stores the result vectorizes (the same bits as the integer form for |x| < 2^53)
    w = wrap if wrap > 0.0 else 1.0
    r = x - w * np.floor(x / w + 0.5)
    return r if wrap > 0.0 else x


#: The functions of the closed-loop template (:mod:`hsmc.sim.closed_loop`): one step's
#: pieces, then the entry points.
PIECES = (
    "plant_rhs", "forced", "rk4", "rk4_after", "held_period", "model_rhs", "model_step",
    "control",
    "accumulate", "classify", "verdict", "quantize",
    "no_record", "_cases", "run_lanes", "_retire", "_refill", "_sample_lanes",
)  # fmt: skip
ENTRIES = ("loop", "run_batch_lanes", "run_batch")
#: The entry points' options: IEEE division (as ``JITABLE_OPTIONS``), no GIL held (the
#: batch engine's threads), no C-callable wrapper (as ``JITABLE_OPTIONS``).
NJIT_OPTIONS = {"error_model": "numpy", "nogil": True, "no_cfunc_wrapper": True}
#: The pieces are compiled as the helpers are (``JITABLE_OPTIONS``): always inlined into
#: the entry points by LLVM, so the lane loops of
#: ``run_lanes`` hold no calls and vectorize (numba's own IR inlining, ``inline="always"``,
#: compiled the lanes kernel in 20 s against 8 s).
PIECE_OPTIONS = {**NJIT_OPTIONS, **JITABLE_OPTIONS}


@lru_cache(maxsize=64)
def kernel_affine(affine):
    """The kernels' flavour of a generated affine form: the same printed expressions with
    ``sin``/``cos`` as the vectorizable polynomials of :mod:`hsmc.sim.kmath` (within 1e-15
    of libm) and sums of two angles by the identities (:func:`_angle_sums`), so the scalar
    loop, the vector kernel and the plain path compute alike. A function without generated
    source is returned as it is."""
    source = getattr(affine, "__hsmc_source__", None)
    if source is None or "ksin" in source:
        return affine
    from ..systems.mechanical import compile_source

    kernel_source = "from hsmc.sim.kmath import kcos, ksin\n\n\n" + _angle_sums(_trig_calls(source))
    return compile_source(kernel_source, "affine")


#: ``ksin(a + b, p)``, ``kcos(a - b, p)`` ... of two names (``sin(x1 + x3)`` of a double
#: pendulum)
_ANGLE_SUM = re.compile(r"\b(ksin|kcos)\(([A-Za-z_]\w*) ([+-]) ([A-Za-z_]\w*), p\)")


def _angle_sums(source: str) -> str:
    """The sine and cosine of a sum or difference of two names by the angle-sum identities,
    from the sines and cosines of the two: the compiler computes ``ksin(a)`` and ``kcos(a)``
    from one reduction and the same two polynomials, so ``sin(x1 + x3)`` costs three
    operations instead of a reduction, two polynomials and a selection. Within 1e-15 of
    the exact value (at most 3.2e-16 in tests/sim/test_lanes.py, where ``sin`` of the
    rounded sum ``x1 + x3`` is 1.4e-14 off at angles near 100 rad)."""

    def expand(m):
        fn, a, op, b = m.groups()
        sa, ca, sb, cb = f"ksin({a}, p)", f"kcos({a}, p)", f"ksin({b}, p)", f"kcos({b}, p)"
        if fn == "ksin":
            return f"({sa} * {cb} {op} {ca} * {sb})"
        return f"({ca} * {cb} {'-' if op == '+' else '+'} {sa} * {sb})"

    return _ANGLE_SUM.sub(expand, source)


def _trig_calls(source: str) -> str:
    """``numpy.sin(a)`` as ``ksin(a, p)`` (``cos`` alike): ``p``, the parameters, tells
    :mod:`hsmc.sim.kmath` whether the one-case shortcut may be taken (see ``_shortcut``)."""
    out, i = [], 0
    while True:
        j = min((k for k in (source.find("numpy.sin(", i), source.find("numpy.cos(", i)) if k >= 0),
                default=-1)  # fmt: skip
        if j < 0:
            return "".join(out) + source[i:]
        start = j + len("numpy.sin(")
        depth, k = 1, start
        while depth:
            depth += {"(": 1, ")": -1}.get(source[k], 0)
            k += 1
        name = "ksin(" if source.startswith("numpy.sin(", j) else "kcos("
        out += [source[i:j], name, _trig_calls(source[start : k - 1]), ", p)"]
        i = k


def equilibrium_reached(x, revolute) -> tuple[int, int]:
    """``(k1, k3)``: the equivalent equilibrium nearest the plant state ``x`` (4 or 6 entries)
    is ``x1 = 2 pi k1``, ``x3 = 2 pi k3`` (0 for a coordinate that is not revolute)."""
    k1 = int(math.floor(x[0] / TWO_PI + 0.5)) if revolute[0] else 0
    k3 = int(math.floor(x[2] / TWO_PI + 0.5)) if revolute[1] else 0
    return k1, k3


def equilibrium_name(k1: int, k3: int) -> str:
    """``"x3 = -2 pi"``, ``"x1 = 2 pi, x3 = 4 pi"``; ``"the equilibrium"`` for (0, 0)."""

    parts = [f"{name} = {2 * k} pi" for name, k in (("x1", k1), ("x3", k3)) if k != 0]
    return ", ".join(parts) if parts else "the equilibrium"
