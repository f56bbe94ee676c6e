"""Sampled-data realism: the closed loop as it runs on a board.

Around the kernel pieces of :func:`hsmc.sim.kernel.build` (``control``, ``rk4``,
``accumulate``, ``classify``) this loop adds the two pipelines a real controller sits
between, each a named, documented option of :class:`Imperfections`:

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
from functools import lru_cache

import numpy as np

from .kernel import CONVERGED, DIVERGED, FINISHED, SINGULAR, STATUS_NAMES, build, new_metrics
from .trajectory import Trajectory

VELOCITY = ("measured", "difference")
#: Layout of the actuator metrics vector.
H_SATURATED, H_APPLIED, H_PEAK_COMMAND = 0, 1, 2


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
        std = np.broadcast_to(np.asarray(self.noise_std, dtype=float), (4,)) \
            if np.ndim(self.noise_std) == 0 else np.asarray(self.noise_std, dtype=float)
        if std.shape != (4,) or not np.all(np.isfinite(std)) or np.any(std < 0):
            raise ValueError("noise_std must be one or 4 finite numbers >= 0 "
                             f"(x1..x4), got {self.noise_std!r}")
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


@lru_cache(maxsize=32)
def build_loop(affine, law, advance, disturbance, jit: bool = True):
    """The sampled-data loop over ``kernel.build``'s pieces; ``jit`` as for ``build``."""
    import numba

    k = build(affine, law, advance, disturbance, jit)
    wrap = (lambda f: numba.njit(f, error_model="numpy", nogil=True)) if jit else (lambda f: f)
    control, rk4, accumulate, classify = k.control, k.rk4, k.accumulate, k.classify
    plant_rhs = k.plant_rhs
    advance = wrap(advance)

    @wrap
    def rk4_lagged(t, x1, x2, x3, x4, u0, uh, u1, h, p, dp):
        """kernel.rk4 with a time-varying input: the lag's exact values ``u0, uh, u1`` at
        ``t, t + h/2, t + h`` (the lag with the command held has a closed form), so the
        step stays fourth order."""
        a1, a2, a3, a4 = plant_rhs(t, x1, x2, x3, x4, u0, p, dp)
        hh = 0.5 * h
        b1, b2, b3, b4 = plant_rhs(t + hh, x1 + hh * a1, x2 + hh * a2, x3 + hh * a3,
                                   x4 + hh * a4, uh, p, dp)
        c1, c2, c3, c4 = plant_rhs(t + hh, x1 + hh * b1, x2 + hh * b2, x3 + hh * b3,
                                   x4 + hh * b4, uh, p, dp)
        e1, e2, e3, e4 = plant_rhs(t + h, x1 + h * c1, x2 + h * c2, x3 + h * c3,
                                   x4 + h * c4, u1, p, dp)
        w = h / 6.0
        return (x1 + w * (a1 + 2.0 * b1 + 2.0 * c1 + e1), x2 + w * (a2 + 2.0 * b2 + 2.0 * c2 + e2),
                x3 + w * (a3 + 2.0 * b3 + 2.0 * c3 + e3), x4 + w * (a4 + 2.0 * b4 + 2.0 * c4 + e4))

    @wrap
    def quantize(v, q):
        # nearest count, half up (an encoder's reading of the angle)
        return np.floor(v / q + 0.5) * q if q > 0.0 else v

    @wrap
    def run(x0, dt, n_sub, n_samples, p_plant, p_model, gains, dp, conv_tol, div_bound,
            settle_tol, stop_on_converge, noise, quantum, differenced, delay, u_max, tau,
            T, X, Y, U, Uc, s_out, S_out, m, hw):
        x1, x2, x3, x4, x5, x6 = x0[0], x0[1], x0[2], x0[3], x0[4], x0[5]
        tc = n_sub * dt
        ua = 0.0
        # the lag over half and a whole plant step with the command held:
        # ua(t + s) = u + (ua(t) - u) exp(-s / tau)
        ah = math.exp(-0.5 * dt / tau) if tau > 0.0 else 0.0
        a = ah * ah
        u_prev = 0.0
        for k in range(n_samples + 1):
            t = k * tc
            y1 = quantize(x1 + noise[k, 0], quantum)
            y3 = quantize(x3 + noise[k, 2], quantum)
            if differenced:
                y2 = (y1 - Y[k - 1, 0]) / tc if k > 0 else 0.0
                y4 = (y3 - Y[k - 1, 2]) / tc if k > 0 else 0.0
            else:
                y2, y4 = x2 + noise[k, 1], x4 + noise[k, 3]
            Y[k, 0], Y[k, 1], Y[k, 2], Y[k, 3] = y1, y2, y3, y4
            j = k - delay if k >= delay else 0
            uc, zeta, s, S, code = control(t, Y[j, 0], Y[j, 1], Y[j, 2], Y[j, 3], x5, x6,
                                           p_model, gains)
            T[k] = t
            X[k, 0], X[k, 1], X[k, 2], X[k, 3], X[k, 4], X[k, 5] = x1, x2, x3, x4, x5, x6
            s_out[k], S_out[k] = s, S
            if code != 0:
                U[k], Uc[k] = u_prev, uc
                accumulate(m, k, t, x1, x2, x3, x4, u_prev, False, tc, settle_tol)
                return SINGULAR, code, k + 1
            # the actuator's limit (NaN passes through, to be caught as diverged)
            saturated = not abs(uc) <= u_max
            u = (u_max if uc > 0.0 else -u_max) if saturated and uc == uc else uc
            U[k], Uc[k] = u, uc
            status = classify(x1, x2, x3, x4, x5, x6, conv_tol, div_bound)
            last = k == n_samples or status == DIVERGED or (
                stop_on_converge and status == CONVERGED)
            accumulate(m, k, t, x1, x2, x3, x4, u, not last, tc, settle_tol)
            if last:
                return status, 0, k + 1
            hw[H_APPLIED] += 1.0
            if saturated:
                hw[H_SATURATED] += 1.0
            if abs(uc) > hw[H_PEAK_COMMAND]:
                hw[H_PEAK_COMMAND] = abs(uc)
            for i in range(n_sub):
                if tau > 0.0:
                    u1 = u + (ua - u) * a
                    x1, x2, x3, x4 = rk4_lagged(t + i * dt, x1, x2, x3, x4, ua,
                                                u + (ua - u) * ah, u1, dt, p_plant, dp)
                    ua = u1
                else:
                    x1, x2, x3, x4 = rk4(t + i * dt, x1, x2, x3, x4, u, dt, p_plant, dp)
            x5, x6 = advance(x5, x6, zeta, tc)
            u_prev = u
        return FINISHED, 0, n_samples + 1

    return run


def simulate_hardware(system, controller, z0, dt, n_sub, n_samples, p_plant, dist, dkernel,
                      use_jit, converge_tol, settle_tol, diverge_bound, stop_on_converge,
                      imperfections: Imperfections, info: dict, reason):
    """Run the sampled-data loop; what :func:`hsmc.sim.simulate` calls with
    ``imperfections`` (its arguments already checked there).

    Returns
    -------
    HardwareTrajectory
    """
    imp = imperfections
    if not isinstance(imp, Imperfections):
        raise ValueError(f"imperfections must be an Imperfections, got {type(imp).__name__}")
    run = build_loop(system.affine_kernel, controller.spec.law, controller.spec.advance,
                     dkernel, use_jit)
    n = n_samples + 1
    rng = np.random.default_rng(int(imp.seed))
    noise = rng.standard_normal((n, 4)) * imp.std  # drawn before the loop: reproducible
    T, U, Uc, s, S = (np.empty(n) for _ in range(5))
    X, Y = np.empty((n, 6)), np.empty((n, 4))
    m, hw = new_metrics(), np.zeros(3)
    u_max = math.inf if imp.u_max is None else float(imp.u_max)
    status, code, n_rec = run(z0, dt, n_sub, n_samples, p_plant, controller.model.p,
                              controller.gains_vector, dist.dp, converge_tol, diverge_bound,
                              settle_tol, stop_on_converge, noise, imp.quantum,
                              imp.velocity == "difference", int(imp.delay), u_max,
                              float(imp.tau), T, X, Y, U, Uc, s, S, m, hw)
    X, T = X[:n_rec], T[:n_rec]
    info = dict(info, imperfections=imp.describe())
    if status == SINGULAR:
        # the law stopped on what it measured: name that state, not the true one
        seen = np.concatenate([Y[max(n_rec - 1 - int(imp.delay), 0)], X[-1, 4:]])
        why = reason(status, code, seen, T[-1]) + " (measured state)"
    else:
        why = reason(status, code, X[-1], T[-1])
    return HardwareTrajectory(T, X, U[:n_rec], s[:n_rec], S[:n_rec], STATUS_NAMES[status],
                              why, float(T[-1]), m, settle_tol, info, y=Y[:n_rec],
                              u_command=Uc[:n_rec], actuator=hw)


def rate_sweep(system, controller, x0, rates, *, t_final: float = 5.0, dt_max: float = 1e-4,
               imperfections: Imperfections | None = None, tail: float = 1.0,
               **simulate_kw) -> list[dict]:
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
        traj = simulate(system, controller, x0, t_final=n * period, dt=period / n_sub,
                        control_period=period, imperfections=imperfections, **simulate_kw)
        m = traj.metrics()
        window = traj.t >= n * period - tail - 1e-12
        whole = traj.ok and window.sum() >= 2
        xw = traj.x[window] if whole else None
        row = {"rate_hz": float(rate), "period": period, "status": traj.status,
               "reason": traj.reason, "settling_time": m["settling_time"],
               "chattering": m["chattering"], "max_abs_u": m["max_abs_u"],
               "final_max_abs_x": float(np.max(np.abs(traj.x[-1, :4]))),
               "offset": [float(v) for v in xw[:, :4].mean(axis=0)] if whole else None,
               "ripple": [float(v) for v in np.ptp(xw[:, :4], axis=0)] if whole else None}
        if imperfections is not None:
            row["saturated_fraction"] = m["saturated_fraction"]
        rows.append(row)
    return rows


def from_options(noise: str | None = None, counts_per_rev: int | None = None,
                 velocity: str = "measured", delay: int = 0, u_max: float | None = None,
                 tau: float = 0.0, seed: int = 0) -> Imperfections | None:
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
