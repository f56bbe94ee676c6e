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
    at the equilibrium); ``velocity="difference"``: ``x2, x4`` estimated as the backward
    difference of the measured angles over one sample (0 at the first sample) instead of
    measured; ``delay``: the law sees the measurement of ``delay`` samples ago.
actuator (law -> plant)
    ``u_max``: the actuator delivers at most ``|u| <= u_max`` (a physical limit: the
    fraction of samples saturated is reported); ``torque_noise_std``: Gaussian noise added
    to the delivered input each sample (after the limit: the motor's own error), from the
    same generator (channel 4); ``tau``: first-order lag ``tau ua' = u_sat - ua`` integrated
    with the plant (``ua(0) = 0``; RK4 with the lag's exact values at the stage times).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from .kernel import Board, normal

VELOCITY = ("measured", "difference")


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
    counts_per_rev : int, optional
        Encoder resolution of the angle measurements ``x1, x3`` [counts/rev]; None: exact.
    velocity : {"measured", "difference"}
        How ``x2, x4`` are obtained.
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
    """

    noise_std: float | tuple = 0.0
    counts_per_rev: int | None = None
    velocity: str = "measured"
    delay: int = 0
    u_max: float | None = None
    tau: float = 0.0
    seed: int = 0
    torque_noise_std: float = 0.0
    _std: tuple = field(init=False, repr=False, compare=False, default=())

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
        cpr = self.counts_per_rev
        if cpr is not None and not (float(cpr) == int(cpr) and int(cpr) >= 1):
            raise ValueError(f"counts_per_rev must be a whole number >= 1, got {cpr!r}")
        if self.velocity not in VELOCITY:
            raise ValueError(f"velocity must be one of {VELOCITY}, got {self.velocity!r}")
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
        if not (
            isinstance(self.seed, int | np.integer) and not isinstance(self.seed, bool)
        ) or not (0 <= int(self.seed) < 2**64):
            raise ValueError(f"seed must be an integer in [0, 2^64), got {self.seed!r}")

    @property
    def std(self) -> np.ndarray:
        """Noise standard deviations, shape (4,)."""
        return np.array(self._std)

    @property
    def quantum(self) -> float:
        """Angle step of one encoder count [rad] (0: not quantized)."""
        return 0.0 if self.counts_per_rev is None else 2.0 * math.pi / int(self.counts_per_rev)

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

    def board(self) -> Board:
        """The pipeline record of ``kernel.loop``."""
        lo, hi = self._seed_words()
        return Board(
            float(self.quantum),
            self.velocity == "difference",
            int(self.delay),
            math.inf if self.u_max is None else float(self.u_max),
            float(self.tau),
            np.array(self._std),
            float(self.torque_noise_std),
            lo,
            hi,
        )

    def describe(self) -> dict:
        d = asdict(self)
        d.pop("_std")
        d["noise_std"] = list(self._std)
        return d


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
