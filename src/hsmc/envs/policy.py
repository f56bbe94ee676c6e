"""Any hsmc controller as a policy of an :class:`~hsmc.envs.HsmcEnv` (or any loop that
observes the state ``[x1, x2, x3, x4]``), so RL agents can be compared with the paper's
method in the same loop."""

from __future__ import annotations

import math

import numpy as np

from ..runtime import RuntimeController


class ControllerPolicy:
    """``action = policy(observation)``, the law run by a :class:`RuntimeController`.

    Parameters
    ----------
    controller : hsmc.control.Controller
    env : gymnasium.Env, optional
        The environment it acts in: gives the hold (``control_period``), the actuator
        limit (``u_max``) unless they are given, and the action's scale (an environment
        with ``normalize_action=True`` gets ``u / u_max``).
    control_period : float, optional
        The hold of each action [s] (required without ``env``).
    u_max : float, optional
        Input limit; default the environment's (none without one).
    on_singular, wrap :
        As :class:`hsmc.runtime.RuntimeController`.

    Attributes
    ----------
    status : Status
        The last step's status (``status.ok`` False on the singular set: the policy never
        answers a singular law with a silent zero).
    """

    def __init__(
        self, controller, env=None, *, control_period=None, u_max=None, on_singular="hold",
        wrap=False,
    ):  # fmt: skip
        base = getattr(env, "unwrapped", None)
        if control_period is None:
            if base is None or not hasattr(base, "control_period"):
                raise ValueError("give control_period [s] or an hsmc environment (env=...)")
            control_period = base.control_period
        if not (math.isfinite(control_period) and control_period > 0):
            raise ValueError(f"control_period must be > 0 seconds, got {control_period!r}")
        if u_max is None and base is not None and math.isfinite(getattr(base, "u_max", math.inf)):
            u_max = base.u_max
        self.control_period = float(control_period)
        self.action_scale = float(getattr(base, "action_scale", 1.0))
        self.runtime = RuntimeController(
            controller, u_max=u_max, on_singular=on_singular, wrap=wrap
        )
        self.status = None

    def reset(self, observation, x1d0=None, dx1d0=None) -> None:
        """Start an episode at the first observation (``x1d(0) = y1``, ``x1d'(0) = y2``)."""
        self.runtime.reset(np.asarray(observation, dtype=float)[:4], x1d0, dx1d0)
        self.status = None

    def __call__(self, observation) -> np.ndarray:
        """The action for ``observation``, shape (1,), float64 (the input, divided by the
        environment's ``action_scale``)."""
        u, self.status = self.runtime.step(observation, self.control_period)
        return np.array([u / self.action_scale], dtype=np.float64)
