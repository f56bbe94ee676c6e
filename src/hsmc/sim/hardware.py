"""Sampled-data realism: the closed loop as it runs on a board.

The closed loop of :func:`hsmc.sim.kernel.build` (``loop``) carries the two pipelines a
real controller sits between; this module names them, each a documented option of
:class:`Imperfections` (turned into ``loop``'s ``board`` vector and noise array):

measurement (plant -> law), in this order
    ``noise_std``: additive Gaussian noise per measured state, drawn from a seeded NumPy
    Generator before the loop (runs are reproducible and equal on the plain and compiled
    paths); ``counts_per_rev``: the angles ``x1, x3`` read by an encoder of that many counts
    per revolution (rounded to the nearest count, zero count at the equilibrium);
    ``velocity="difference"``: ``x2, x4`` estimated as the backward difference of the
    measured angles over one sample (0 at the first sample) instead of measured;
    ``delay``: the law sees the measurement of ``delay`` samples ago.
actuator (law -> plant)
    ``u_max``: the actuator delivers at most ``|u| <= u_max`` (a physical limit: the
    fraction of samples saturated is reported); ``tau``: first-order lag
    ``tau ua' = u_sat - ua`` integrated with the plant (``ua(0) = 0``; RK4 with the lag's
    exact values at the stage times).

The controller rate with zero-order hold and the plant-parameter mismatch (the controller
keeps its model's nominal values) are ``simulate``'s ``control_period`` and
``plant_params``; ``simulate(..., imperfections=Imperfections(...))`` runs this loop.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np

from .kernel import (
    B_DELAY,
    B_DIFFERENCE,
    B_QUANTUM,
    B_TAU,
    B_U_MAX,
    H_APPLIED,
    H_PEAK_COMMAND,
    H_SATURATED,
    neutral_board,
)
from .trajectory import Trajectory

VELOCITY = ("measured", "difference")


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
        Seed of the noise Generator.
    """

    noise_std: float | tuple = 0.0
    counts_per_rev: int | None = None
    velocity: str = "measured"
    delay: int = 0
    u_max: float | None = None
    tau: float = 0.0
    seed: int = 0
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
        if not (float(self.delay) == int(self.delay) and int(self.delay) >= 0):
            raise ValueError(f"delay must be a whole number of samples >= 0, got {self.delay!r}")
        if self.u_max is not None and not (math.isfinite(self.u_max) and self.u_max > 0):
            raise ValueError(f"u_max must be a positive finite number, got {self.u_max!r}")
        if not (math.isfinite(self.tau) and self.tau >= 0):
            raise ValueError(f"tau must be a finite number of seconds >= 0, got {self.tau!r}")
        if int(self.seed) != self.seed:
            raise ValueError(f"seed must be an integer, got {self.seed!r}")

    @property
    def std(self) -> np.ndarray:
        """Noise standard deviations, shape (4,)."""
        return np.array(self._std)

    @property
    def quantum(self) -> float:
        """Angle step of one encoder count [rad] (0: not quantized)."""
        return 0.0 if self.counts_per_rev is None else 2.0 * math.pi / int(self.counts_per_rev)

    def noise(self, n: int) -> np.ndarray:
        """The measurement noise of ``n`` samples, shape (n, 4), drawn before the loop from
        ``default_rng(seed)`` (reproducible, equal on the plain and compiled paths)."""
        return np.random.default_rng(int(self.seed)).standard_normal((n, 4)) * self.std

    def board(self) -> np.ndarray:
        """The pipeline vector of ``kernel.loop`` (``kernel.B_*`` layout)."""
        board = neutral_board()
        board[B_QUANTUM] = self.quantum
        board[B_DIFFERENCE] = float(self.velocity == "difference")
        board[B_DELAY] = int(self.delay)
        board[B_U_MAX] = math.inf if self.u_max is None else float(self.u_max)
        board[B_TAU] = float(self.tau)
        return board

    def describe(self) -> dict:
        d = asdict(self)
        d.pop("_std")
        d["noise_std"] = list(self._std)
        return d


@dataclass
class HardwareTrajectory(Trajectory):
    """A :class:`Trajectory` of the sampled-data loop, with what the board saw and did.

    Attributes
    ----------
    y : ndarray, shape (n, 4)
        Measurement taken at ``t[k]`` (before the delay).
    u_command : ndarray, shape (n,)
        The law's output before saturation (``u`` is what the actuator was told: saturated).
    actuator : ndarray, shape (3,)
        Saturated samples, applied samples, peak ``|u_command|``.
    """

    y: np.ndarray = None
    u_command: np.ndarray = None
    actuator: np.ndarray = None

    def metrics(self) -> dict:
        """:meth:`Trajectory.metrics` plus ``saturated_fraction`` (of the samples applied)
        and ``max_abs_u_command`` (the law's peak before saturation)."""
        out = super().metrics()
        n = self.actuator[H_APPLIED]
        out["saturated_fraction"] = float(self.actuator[H_SATURATED] / n) if n else 0.0
        out["max_abs_u_command"] = float(self.actuator[H_PEAK_COMMAND])
        return out


def rate_sweep(
    system,
    controller,
    x0,
    rates,
    *,
    t_final: float = 5.0,
    dt_max: float = 1e-4,
    imperfections: Imperfections | None = None,
    tail: float = 1.0,
    **simulate_kw,
) -> list[dict]:
    """The closed loop at each controller rate: where the sampled loop stops converging.

    Parameters
    ----------
    system, controller, x0
        As for :func:`hsmc.sim.simulate`.
    rates : sequence of float
        Controller rates [Hz], > 0.
    t_final : float
        Horizon [s], rounded up to a whole number of periods at each rate.
    dt_max : float
        Largest plant step [s]; each period is split into ``ceil(period / dt_max)`` steps.
    imperfections : Imperfections, optional
        Run the sampled-data loop with these (the same seed at every rate).
    tail : float
        Length [s] of the final window over which ``offset`` (mean of each of x1..x4) and
        ``ripple`` (peak-to-peak of each) are measured at the samples.

    Returns
    -------
    list of dict
        One row per rate: ``rate_hz``, ``period``, ``status``, ``reason``, ``settling_time``,
        ``chattering`` (total variation of u per second), ``max_abs_u``, ``final_max_abs_x``,
        ``offset`` and ``ripple`` (4 values each, [rad, rad/s]; None when the run broke down),
        and with imperfections ``saturated_fraction``.
    """
    from .simulate import simulate

    rows = []
    for rate in rates:
        if not (isinstance(rate, int | float) and math.isfinite(rate) and rate > 0):
            raise ValueError(f"rates must be positive finite numbers of Hz, got {rate!r}")
        period = 1.0 / float(rate)
        n_sub = max(1, math.ceil(period / dt_max - 1e-9))
        n = max(1, math.ceil(t_final / period - 1e-9))
        traj = simulate(
            system,
            controller,
            x0,
            t_final=n * period,
            dt=period / n_sub,
            control_period=period,
            imperfections=imperfections,
            **simulate_kw,
        )
        m = traj.metrics()
        window = traj.t >= n * period - tail - 1e-12
        whole = traj.ok and window.sum() >= 2
        xw = traj.x[window] if whole else None
        row = {
            "rate_hz": float(rate),
            "period": period,
            "status": traj.status,
            "reason": traj.reason,
            "settling_time": m["settling_time"],
            "chattering": m["chattering"],
            "max_abs_u": m["max_abs_u"],
            "final_max_abs_x": float(np.max(np.abs(traj.x[-1, :4]))),
            "offset": [float(v) for v in xw[:, :4].mean(axis=0)] if whole else None,
            "ripple": [float(v) for v in np.ptp(xw[:, :4], axis=0)] if whole else None,
        }
        if imperfections is not None:
            row["saturated_fraction"] = m["saturated_fraction"]
        rows.append(row)
    return rows


def from_options(
    noise: str | None = None,
    counts_per_rev: int | None = None,
    velocity: str = "measured",
    delay: int = 0,
    u_max: float | None = None,
    tau: float = 0.0,
    seed: int = 0,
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
    imp = Imperfections(std, counts_per_rev, velocity, delay, u_max, tau, seed)
    if imp == Imperfections(seed=seed):
        return None
    return imp
