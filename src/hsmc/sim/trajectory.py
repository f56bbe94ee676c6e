"""The result of a simulation: time series, status with its reason, metrics, plots, xarray."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .kernel import M_ENERGY, M_IAE, M_ISE, M_LAST_ABOVE, M_PEAK_U, M_TV_U

STATE_NAMES = ("x1", "x2", "x3", "x4", "x5", "x6")
STATE_LABELS = (
    "x1 [rad]",
    "x2 [rad/s]",
    "x3 [rad]",
    "x4 [rad/s]",
    "x5 = x1d [rad]",
    "x6 = x1d' [rad/s]",
)


@dataclass
class Trajectory:
    """A closed-loop run.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Sample times [s] (the controller's rate).
    x : ndarray, shape (n, 6)
        Augmented state, order ``[x1, x2, x3, x4, x5, x6]`` (x5 = x1d, x6 = x1d').
    u : ndarray, shape (n,)
        Input applied (held) from ``t[k]`` to ``t[k+1]``; the last entry is the law at the
        final state.
    s, S : ndarray, shape (n,)
        Outer-loop variable (Theorem 2's ``s``; Theorem 1's tracking error ``x1 - x5``) and
        the inner sliding variable ``S`` of (9).
    status : {"converged", "diverged", "singular", "finished"}
    reason : str
        Why the run ended as it did.
    t_event : float
        Time of the last sample [s] (when it stopped, for singular and diverged).
    metrics_vector : ndarray
        Raw online metrics from the kernel (see :meth:`metrics`).
    settle_tol : float
        Tolerance on ``max |x1..x4|`` used for the settling time.
    info : dict
        System, controller, gains, disturbance, step sizes.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    s: np.ndarray
    S: np.ndarray
    status: str
    reason: str
    t_event: float
    metrics_vector: np.ndarray
    settle_tol: float
    info: dict = field(default_factory=dict)

    @property
    def ok(self) -> bool:
        """True for ``converged`` and ``finished``."""
        return self.status in ("converged", "finished")

    @property
    def final_state(self) -> np.ndarray:
        return self.x[-1].copy()

    @property
    def settling_time(self) -> float | None:
        """First time after which ``max |x1..x4| <= settle_tol`` holds to the end [s];
        ``None`` if the final state is outside the tolerance."""
        last = self.metrics_vector[M_LAST_ABOVE]
        if last < 0:
            return 0.0
        if last >= self.t[-1]:
            return None
        k = int(np.searchsorted(self.t, last, side="right"))
        return float(self.t[k])

    def metrics(self) -> dict:
        """Scalar metrics of the run.

        Returns
        -------
        dict
            ``settling_time`` [s] or None, ``max_abs_u``, ``iae`` and ``ise`` (lists of 4, per
            plant state, integrals of |x_i| and x_i^2 [unit s]), ``control_energy`` (integral
            of u^2 [input^2 s]), ``chattering`` (total variation of u per second).
        """
        m = self.metrics_vector
        duration = float(self.t[-1] - self.t[0])
        return {
            "settling_time": self.settling_time,
            "max_abs_u": float(m[M_PEAK_U]),
            "iae": [float(v) for v in m[M_IAE : M_IAE + 4]],
            "ise": [float(v) for v in m[M_ISE : M_ISE + 4]],
            "control_energy": float(m[M_ENERGY]),
            "chattering": float(m[M_TV_U] / duration) if duration > 0 else 0.0,
        }

    def summary(self) -> dict:
        """JSON-ready status, reason, final state and metrics (non-finite values as None)."""

        def clean(v):
            return float(v) if math.isfinite(v) else None

        return {
            "status": self.status,
            "reason": self.reason,
            "t_end": float(self.t_event),
            "final_state": [clean(v) for v in self.final_state],
            **self.metrics(),
            **{k: v for k, v in self.info.items() if k in ("system", "controller")},
        }

    def to_xarray(self):
        """The run as an ``xarray.Dataset`` (dims ``time``, ``state``), metrics as attrs."""
        import xarray as xr

        attrs = {"status": self.status, "reason": self.reason, "t_event": self.t_event}
        for k, v in self.info.items():
            attrs[k] = v if isinstance(v, int | float | str) else str(v)
        return xr.Dataset(
            {
                "x": (("time", "state"), self.x),
                "u": ("time", self.u),
                "s": ("time", self.s),
                "S": ("time", self.S),
            },
            coords={"time": self.t, "state": list(STATE_NAMES)},
            attrs=attrs,
        )

    def plot(self, axes=None, label: str | None = None, states=(0, 1, 2, 3)):
        """Plot the chosen states and u against time; returns the figure."""
        import matplotlib.pyplot as plt

        n = len(states) + 1
        if axes is None:
            fig, axes = plt.subplots(n, 1, sharex=True, figsize=(7, 1.6 * n + 1))
        else:
            fig = np.ravel(axes)[0].figure
        axes = np.ravel(axes)
        for ax, i in zip(axes, states, strict=False):
            ax.plot(self.t, self.x[:, i], label=label)
            ax.set_ylabel(STATE_LABELS[i])
        axes[len(states)].step(self.t, self.u, where="post", label=label)
        axes[len(states)].set_ylabel("u")
        axes[-1].set_xlabel("t [s]")
        title = f"{self.info.get('system', '')} {self.info.get('controller', '')}: {self.status}"
        axes[0].set_title(title.strip())
        if label:
            axes[0].legend()
        fig.tight_layout()
        return fig
