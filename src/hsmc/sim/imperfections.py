"""The board's imperfections: what separates the sampled-data loop from the continuous design.

One frozen record, :class:`Imperfections`, turned into the kernel's :class:`~hsmc.sim.kernel.Board`
(``Imperfections.board``). ``simulate(..., imperfections=...)`` and
``run_batch(..., imperfections=...)`` both run it (the batch shares one pipeline over its
cases, each case with its own noise stream). Below both, so neither imports the other.

measurement (plant -> law), in this order
    ``noise_std``: additive Gaussian noise per measured state, drawn inside the loop from a
    counter-based generator (:func:`hsmc.sim.kernel.normal`) keyed by
    ``(seed, case index, sample, channel)``: runs are reproducible, equal on the plain and
    compiled paths and in any thread order; ``simulate`` draws case 0's stream, so it equals
    case 0 of a batch with the same seed. ``counts_per_rev``: the angles ``x1, x3`` read by
    an encoder of that many counts per revolution (rounded to the nearest count, zero count
    at the equilibrium; one number for both angles or one per angle); ``bias``: constant
    offsets added to the measured ``x1..x4`` (a gyro's bias); ``velocity``: how ``x2, x4``
    are obtained, ``"measured"`` or an estimator of :mod:`hsmc.sim.estimators` run on the
    measured angles at the controller rate (``"difference"``: the backward difference
    over one sample, 0 at the first; ``"filtered"``, ``"levant"``, ``"kalman"``,
    ``"luenberger"``, or an :class:`~hsmc.sim.estimators.Estimator` with its parameters;
    the observers estimate the angles too); ``delay``: the law sees the estimate of
    ``delay`` samples ago; ``predictor``: the law sees that estimate carried over the delay
    on the controller's model (RK4, one step a period, no disturbance) with the inputs sent
    since (what any law can be given: it only changes what the law sees).
actuator (law -> plant)
    ``u_max``: the actuator delivers at most ``|u| <= u_max`` (a physical limit: the
    fraction of samples saturated is reported); ``pwm_steps``: the command's resolution,
    ``u_max / pwm_steps`` (the driver's PWM duty steps; needs ``u_max``);
    ``torque_noise_std``: Gaussian noise added to the delivered input each sample (after
    the limit: the motor's own error), from the same generator (channel 4); ``tau``:
    first-order lag ``tau ua' = u_sat - ua`` integrated with the plant (``ua(0) = 0``;
    RK4 with the lag's exact values at the stage times).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from ..inputs import seed_value
from .estimators import KINDS, Estimator
from .kernel import Board, normal

#: The names ``velocity`` accepts (an :class:`Estimator` is accepted too).
VELOCITY = tuple(KINDS)


#: Longest measurement delay [controller samples]: its delay line (delay + 2 measurements
#: of 4 doubles) is allocated before the run, so the number is bounded first.
MAX_DELAY = 1_000_000


@dataclass(frozen=True)
class Imperfections:
    """What separates the board from the continuous-time design (see the module docstring).

    Parameters
    ----------
    noise_std : float or 4 floats
        Standard deviation of the measurement noise on ``(x1, x2, x3, x4)``
        [rad, rad/s, rad, rad/s]; one number applies to all four. Default 0.
    counts_per_rev : int or (int or None, int or None), optional
        Encoder resolution of the angle measurements ``x1, x3`` [counts/rev], one for both
        or one per angle; None: exact.
    velocity : str or Estimator
        How ``x2, x4`` are obtained: ``"measured"`` or an estimator (``VELOCITY``; a name
        takes the estimator's default parameters).
    delay : int
        Measurement delay [controller samples], >= 0.
    u_max : float, optional
        Actuator limit [input unit]; None: unlimited.
    tau : float
        Actuator time constant [s], >= 0 (0: no lag).
    seed : int
        Seed of the noise streams, 0 <= seed < 2^64.
    torque_noise_std : float
        Standard deviation of the noise added to the delivered input each sample
        [input unit], >= 0.
    bias : float or 4 floats
        Constant offsets of the measured ``x1..x4`` [rad, rad/s, rad, rad/s]. Default 0.
    pwm_steps : int, optional
        Command resolution: the delivered input is a multiple of ``u_max / pwm_steps``
        (needs ``u_max``); None: exact.
    predictor : bool
        Compensate the delay with the model-based predictor (module docstring).
    """

    noise_std: float | tuple = 0.0
    counts_per_rev: int | tuple | None = None
    velocity: str | Estimator = "measured"
    delay: int = 0
    u_max: float | None = None
    tau: float = 0.0
    seed: int = 0
    torque_noise_std: float = 0.0
    bias: float | tuple = 0.0
    pwm_steps: int | None = None
    predictor: bool = False
    _std: tuple = field(init=False, repr=False, compare=False, default=())
    _bias: tuple = field(init=False, repr=False, compare=False, default=())

    def __post_init__(self):
        std = (
            np.broadcast_to(np.asarray(self.noise_std, dtype=float), (4,))
            if np.ndim(self.noise_std) == 0
            else np.asarray(self.noise_std, dtype=float)
        )
        if std.shape != (4,) or not np.all(np.isfinite(std)) or np.any(std < 0):
            raise ValueError(
                f"noise_std must be one or 4 finite numbers >= 0 (x1..x4), got {self.noise_std!r}"
            )
        object.__setattr__(self, "_std", tuple(float(v) for v in std))
        bias = np.asarray(self.bias, dtype=float)
        bias = np.broadcast_to(bias, (4,)) if bias.ndim == 0 else bias
        if bias.shape != (4,) or not np.all(np.isfinite(bias)):
            raise ValueError(f"bias must be one or 4 finite numbers (x1..x4), got {self.bias!r}")
        object.__setattr__(self, "_bias", tuple(float(v) for v in bias))
        cpr = self.counts_per_rev
        pair = cpr if isinstance(cpr, tuple | list) else (cpr, cpr)
        if len(pair) != 2 or not all(_counts(c) for c in pair):
            raise ValueError(
                f"counts_per_rev must be a whole number >= 1, None, or one of these per "
                f"angle (x1, x3), got {cpr!r}"
            )
        if isinstance(cpr, list):
            object.__setattr__(self, "counts_per_rev", tuple(cpr))
        if not isinstance(self.velocity, Estimator) and self.velocity not in VELOCITY:
            raise ValueError(
                f"velocity must be one of {VELOCITY} or an Estimator, got {self.velocity!r}"
            )
        d = self.delay
        if isinstance(d, bool) or not (
            isinstance(d, int | np.integer)
            or (isinstance(d, float | np.floating) and math.isfinite(d) and d == int(d))
        ):
            raise ValueError(f"delay must be a whole number of samples >= 0, got {d!r}")
        if not 0 <= d <= MAX_DELAY:  # the loop's delay line holds delay + 2 measurements
            raise ValueError(
                f"delay must be a whole number of samples in [0, {MAX_DELAY:,}], got "
                + (f"{d:,}" if abs(d) < 1e15 else f"{float(d):.3g}")
                + " (the delay line is allocated before the run, 32 bytes a sample)"
            )
        if self.u_max is not None and not (math.isfinite(self.u_max) and self.u_max > 0):
            raise ValueError(f"u_max must be a positive finite number, got {self.u_max!r}")
        if not (math.isfinite(self.tau) and self.tau >= 0):
            raise ValueError(f"tau must be a finite number of seconds >= 0, got {self.tau!r}")
        tn = self.torque_noise_std
        if not (isinstance(tn, int | float) and math.isfinite(tn) and tn >= 0):
            raise ValueError(f"torque_noise_std must be a finite number >= 0, got {tn!r}")
        seed_value(self.seed)
        if not isinstance(self.predictor, bool | np.bool_):
            raise ValueError(f"predictor must be True or False, got {self.predictor!r}")
        ps = self.pwm_steps
        if ps is not None:
            if not _counts(ps):
                raise ValueError(f"pwm_steps must be a whole number >= 1, got {ps!r}")
            if self.u_max is None:
                raise ValueError(
                    f"pwm_steps = {ps} needs u_max: the command's step is u_max / pwm_steps"
                )

    @property
    def estimator(self) -> Estimator:
        """The estimator of the rates (``velocity``, with its default parameters for a name)."""
        v = self.velocity
        return v if isinstance(v, Estimator) else Estimator(v)

    @property
    def std(self) -> np.ndarray:
        """Noise standard deviations, shape (4,)."""
        return np.array(self._std)

    @property
    def quanta(self) -> tuple[float, float]:
        """Angle steps of one encoder count of x1, x3 [rad] (0: not quantized)."""
        cpr = self.counts_per_rev
        pair = cpr if isinstance(cpr, tuple) else (cpr, cpr)
        return tuple(0.0 if c is None else 2.0 * math.pi / int(c) for c in pair)

    @property
    def quantum(self) -> float:
        """The coarser of the two angle steps [rad] (0: neither quantized)."""
        return max(self.quanta)

    def noise(self, n: int, case: int = 0) -> np.ndarray:
        """The measurement noise of samples ``0..n-1`` of case ``case``, shape (n, 4): what
        the loop adds (the same counter-based draws, evaluated here in plain Python)."""
        lo, hi = self._seed_words()
        std = self._std
        return np.array(
            [
                [std[c] * normal(lo, hi, int(case), k, c) if std[c] > 0 else 0.0 for c in range(4)]
                for k in range(int(n))
            ]
        ).reshape(int(n), 4)

    def _seed_words(self) -> tuple[int, int]:
        s = int(self.seed)
        return s & 0xFFFFFFFF, (s >> 32) & 0xFFFFFFFF

    def board(self, period: float | None = None, model=None) -> Board:
        """The pipeline record of ``kernel.loop`` for the controller's sample time
        ``period`` [s] and its ``model`` (the filter and the observers are designed for
        them; the other estimators need neither)."""
        lo, hi = self._seed_words()
        est = self.estimator
        if est.kind in ("measured", "difference"):
            par = est.parameters(1.0)
        elif period is None:
            raise ValueError(f"the {est.kind} estimator needs the controller's sample time")
        else:
            par = est.parameters(float(period), model, self.quanta)
        q1, q3 = self.quanta
        u_max = math.inf if self.u_max is None else float(self.u_max)
        return Board(
            float(q1),
            float(q3),
            est.code,
            par,
            int(self.delay),
            u_max,
            0.0 if self.pwm_steps is None else u_max / int(self.pwm_steps),
            float(self.tau),
            np.array(self._std),
            np.array(self._bias),
            float(self.torque_noise_std),
            lo,
            hi,
            bool(self.predictor),
        )

    def describe(self) -> dict:
        d = asdict(self)
        d.pop("_std"), d.pop("_bias")
        d["noise_std"], d["bias"] = list(self._std), list(self._bias)
        if isinstance(self.velocity, Estimator):
            d["velocity"] = self.velocity.describe()
        return d


def _counts(c) -> bool:
    """A whole number of counts (steps) >= 1, or None."""
    if c is None:
        return True
    if isinstance(c, bool) or not isinstance(c, int | float | np.integer):
        return False
    return math.isfinite(c) and float(c) == int(c) and int(c) >= 1


def from_options(
    noise: str | None = None,
    counts_per_rev: int | None = None,
    velocity: str = "measured",
    delay: int = 0,
    u_max: float | None = None,
    tau: float = 0.0,
    seed: int = 0,
    torque_noise: float = 0.0,
) -> Imperfections | None:
    """:class:`Imperfections` from command-line values, or None when none is asked for.

    ``noise`` is one standard deviation for all four measured states or four
    comma-separated ones (``"1e-3,1e-2,1e-3,1e-2"``) [rad, rad/s, rad, rad/s].
    """
    std: float | tuple = 0.0
    if noise is not None:
        try:
            vals = tuple(float(v) for v in str(noise).split(","))
        except ValueError:
            raise ValueError(f"noise {noise!r} is not one or 4 comma-separated numbers") from None
        if len(vals) not in (1, 4):
            raise ValueError(f"noise {noise!r} must be one or 4 numbers, got {len(vals)}")
        std = vals[0] if len(vals) == 1 else vals
    imp = Imperfections(std, counts_per_rev, velocity, delay, u_max, tau, seed, torque_noise)
    if imp == Imperfections(seed=seed):
        return None
    return imp
