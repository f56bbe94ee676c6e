"""One Gymnasium environment per hsmc system: the compiled plant, a disturbance, the board.

The plant is stepped by the simulation kernel's own RK4 step (``rk4`` of
:func:`hsmc.sim.compose.build`, compiled by numba), the input held over each step, so an
hsmc controller driven through this environment reproduces ``hsmc simulate`` exactly
(:class:`hsmc.envs.ControllerPolicy`).

Spaces
    observation: the measured state ``[x1, x2, x3, x4]`` [rad, rad/s, rad, rad/s] (system
    units), ``Box(-inf, inf, (4,), float64)``; exact unless ``imperfections`` say otherwise.
    action: the input ``u`` [input unit, e.g. N m], ``Box(-u_max, u_max, (1,), float64)``
    (unbounded when ``u_max`` is None). A finite action beyond ``u_max`` is limited to it
    by the actuator (``info["saturated"]`` says so); a non-finite action is an error.

Reward, per step of ``control_period`` seconds
    ``r = -(w . x^2 + w_u u^2) * control_period`` with ``x`` the true state after the step,
    ``u`` the applied input, ``w = state_weights``, ``w_u = input_weight``; on termination
    ``r = -divergence_penalty`` instead.

Termination and truncation
    ``terminated`` when a state leaves ``[-state_bound, state_bound]`` or is not finite
    (``info["status"] = "diverged"``, the observation is the last finite one);
    ``truncated`` at ``t_final``.

Board imperfections (:class:`hsmc.sim.hardware.Imperfections`), in the kernel's order
    measurement noise (the kernel's counter-based stream of ``reset(seed=...)``, case 0),
    encoder quantization of ``x1, x3``, velocities by backward difference, a delay of whole
    samples; the actuator limit, torque noise and first-order lag. With
    ``reset(seed=imperfections.seed, options={"x0": ...})`` the noise equals
    ``simulate(..., imperfections=...)``'s.
"""

from __future__ import annotations

import math
from collections import deque

import gymnasium as gym
import numpy as np

from .. import systems as _systems
from ..interop import plant_kernels
from ..sim.kernel import CH_TORQUE, normal
from ..sim.simulate import check_x0, steps


def _four(value, what, positive=False) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, dtype=float), (4,)).copy()
    ok = np.all(np.isfinite(arr)) and (np.all(arr > 0) if positive else np.all(arr >= 0))
    if not ok:
        rel = "> 0" if positive else ">= 0"
        raise ValueError(f"{what} must be one or 4 finite numbers {rel}, got {value!r}")
    return arr


class HsmcEnv(gym.Env):
    """A 2-DOF underactuated system to stabilize at its equilibrium (module docstring).

    Parameters
    ----------
    system : str or MechanicalSystem
        A name of :func:`hsmc.systems.names` or a system object.
    dt : float
        Plant integration step [s] (RK4, input held).
    control_period : float, optional
        Duration of one ``step`` [s], a whole multiple of ``dt``; default ``dt``.
    t_final : float
        Episode length [s]: ``truncated`` after ``t_final / control_period`` steps.
    u_max : float, optional
        Actuator limit and action bound [input unit]; default ``imperfections.u_max``, else
        unbounded.
    disturbance : str, callable or Disturbance, optional
        ``d1, d2`` added to the plant (:func:`hsmc.sim.disturbance.make`): e.g. the paper's
        ``"paper-sin"`` (Figs. 5-6, 11-12) or ``"paper-varying"`` (Figs. 7-8). Default none.
    plant_params : mapping, optional
        Plant parameters that differ from the system's nominal values.
    imperfections : Imperfections, optional
        The board's measurement and actuator pipeline.
    x0_range : float or 4 floats
        ``reset`` draws ``x0`` uniformly in ``[-x0_range, x0_range]`` (per state) unless
        ``options={"x0": [...]}`` gives it.
    state_weights : float or 4 floats
        ``w`` of the reward (>= 0).
    input_weight : float
        ``w_u`` of the reward (>= 0).
    state_bound : float or 4 floats
        Termination bound on ``|x_i|`` (default 100, ``simulate``'s ``diverge_bound``).
    divergence_penalty : float
        Reward of the terminating step, negated (>= 0).
    """

    metadata = {"render_modes": []}

    def __init__(
        self,
        system="pendubot",
        *,
        dt: float = 1e-3,
        control_period: float | None = None,
        t_final: float = 10.0,
        u_max: float | None = None,
        disturbance=None,
        plant_params=None,
        imperfections=None,
        x0_range=0.1,
        state_weights=(1.0, 0.1, 1.0, 0.1),
        input_weight: float = 1e-3,
        state_bound=100.0,
        divergence_penalty: float = 100.0,
        render_mode=None,
    ):
        if render_mode is not None:
            raise ValueError(f"render_mode must be None (no rendering), got {render_mode!r}")
        self.system = _systems.get(system) if isinstance(system, str) else system
        self.n_sub, self.n_samples, self.control_period = steps(t_final, dt, control_period)
        self.dt, self.t_final = float(dt), float(t_final)
        self.imperfections = imperfections
        if imperfections is not None:
            from ..sim.hardware import Imperfections

            if not isinstance(imperfections, Imperfections):
                raise ValueError(
                    f"imperfections must be an Imperfections, got {type(imperfections).__name__}"
                )
            board_max = imperfections.u_max
            if u_max is not None and board_max is not None and float(u_max) != board_max:
                raise ValueError(
                    f"u_max = {u_max} differs from imperfections.u_max = {board_max}: give one"
                )
            u_max = board_max if u_max is None else u_max
        if u_max is not None and not (math.isfinite(u_max) and u_max > 0):
            raise ValueError(f"u_max must be a positive finite number or None, got {u_max!r}")
        self.u_max = math.inf if u_max is None else float(u_max)
        self.x0_range = _four(x0_range, "x0_range")
        self.state_weights = _four(state_weights, "state_weights")
        self.state_bound = _four(state_bound, "state_bound", positive=True)
        for name, v in (("input_weight", input_weight), ("divergence_penalty", divergence_penalty)):
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {v!r}")
        self.input_weight, self.divergence_penalty = float(input_weight), float(divergence_penalty)

        self._k, self.disturbance = plant_kernels(self.system, disturbance)
        self._p = self.system.param_vector(plant_params)
        imp = imperfections
        self._std = np.zeros(4) if imp is None else imp.std
        self._quantum = 0.0 if imp is None else imp.quantum
        self._difference = imp is not None and imp.velocity == "difference"
        self._delay = 0 if imp is None else int(imp.delay)
        self._tau = 0.0 if imp is None else float(imp.tau)
        self._torque_std = float(getattr(imp, "torque_noise_std", 0.0) or 0.0)
        self.observation_space = gym.spaces.Box(
            -self.state_bound, self.state_bound, (4,), np.float64
        )
        self.action_space = gym.spaces.Box(-self.u_max, self.u_max, (1,), np.float64)
        self._x = None

    # -- the board's measurement pipeline, as kernel.loop runs it ---------------------
    def _observe(self) -> np.ndarray:
        """Measure the state at the current sample; what the law sees (after the delay)."""
        k, x, tc = self._step_count, self._x, self.control_period
        # the kernel's counter-based draws of case 0 (sim.kernel.normal): simulate's numbers
        lo, hi, std = *self._seed_words, self._std
        noise = [std[c] * normal(lo, hi, 0, k, c) if std[c] > 0 else 0.0 for c in range(4)]
        quantize = self._k.quantize
        y1 = quantize(x[0] + noise[0], self._quantum)
        y3 = quantize(x[2] + noise[2], self._quantum)
        if self._difference:
            prev = self._ring[-1] if k > 0 else None
            y2 = (y1 - prev[0]) / tc if k > 0 else 0.0
            y4 = (y3 - prev[2]) / tc if k > 0 else 0.0
        else:
            y2, y4 = x[1] + noise[1], x[3] + noise[3]
        y = np.array([y1, y2, y3, y4], dtype=np.float64)
        self._ring.append(y)
        if k == 0:
            self._first = y
        # the measurement of `delay` samples ago; the first one until there is one
        return (self._ring[0] if k >= self._delay else self._first).copy()

    def _inside(self, v) -> bool:
        return bool(np.all(np.isfinite(v)) and np.all(np.abs(v) <= self.state_bound))

    def _observe_if_inside(self, x):
        """``(observation, None)``, or ``(None, why)`` when the state or its measurement is
        outside ``+-state_bound`` (the episode ends there)."""
        if not self._inside(x):
            big = np.max(np.abs(x)) if np.all(np.isfinite(x)) else math.inf
            return None, f"the state left state_bound (max |x| = {big:.3g}, or not finite)"
        self._x = x
        y = self._observe()
        if not self._inside(y):
            big = np.max(np.abs(y)) if np.all(np.isfinite(y)) else math.inf
            return None, f"its measurement left state_bound (max |y| = {big:.3g})"
        return y, None

    def reset(self, *, seed=None, options=None):
        """Start an episode: ``x0`` from ``options["x0"]`` or drawn in ``+-x0_range``.

        Returns ``(observation, info)``; ``info`` has ``t``, ``x`` (true state).
        """
        super().reset(seed=seed)
        options = dict(options or {})
        unknown = sorted(set(options) - {"x0"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; accepted: ['x0']")
        if "x0" in options:
            self._x = check_x0(options["x0"])
        else:
            self._x = self.np_random.uniform(-self.x0_range, self.x0_range)
        self._step_count, self._ua, self._first = 0, 0.0, None
        # the noise stream's seed: reset's, else one drawn from the environment's generator
        s = int(seed) if seed is not None else int(self.np_random.integers(2**63))
        self._seed_words = (s & 0xFFFFFFFF, (s >> 32) & 0xFFFFFFFF)
        self._ring = deque(maxlen=self._delay + 1)
        x0, self._x = self._x, None
        self._obs, why = self._observe_if_inside(x0)
        if self._obs is None:
            self._x = None
            raise ValueError(
                f"x0 = {x0.tolist()}: {why}, state_bound = {self.state_bound.tolist()}"
            )
        return self._obs.copy(), {"t": 0.0, "x": x0.copy()}

    def step(self, action):
        """Hold ``action`` (the input) for ``control_period`` seconds.

        Returns ``(observation, reward, terminated, truncated, info)``; ``info`` has ``t``,
        ``x`` (true state), ``u`` (applied), ``u_command``, ``saturated``, ``status``
        (``"running"``, ``"diverged"`` or ``"finished"``) and ``reason``.
        """
        if self._x is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=float)
        if a.size != 1 or not np.isfinite(a).all():
            raise ValueError(f"action must be one finite number (the input u), got {action!r}")
        uc = float(a.reshape(-1)[0])
        saturated = abs(uc) > self.u_max
        u = math.copysign(self.u_max, uc) if saturated else uc
        k, tc, h = self._step_count, self.control_period, self.dt
        if self._torque_std > 0.0:
            u += self._torque_std * normal(*self._seed_words, 0, k, CH_TORQUE)
        t = k * tc
        x1, x2, x3, x4 = map(float, self._x)
        p, dp, rk4 = self._p, self.disturbance.dp, self._k.rk4
        if self._tau > 0.0:
            # the lag with the command held, exact at the RK4 stage times (as kernel.loop)
            ah = math.exp(-0.5 * h / self._tau)
            a2 = ah * ah
        for q in range(self.n_sub):
            if self._tau > 0.0:
                ua, u1 = self._ua, u + (self._ua - u) * a2
                x1, x2, x3, x4 = rk4(t + q * h, x1, x2, x3, x4, ua, u + (ua - u) * ah, u1, h, p, dp)
                self._ua = u1
            else:
                x1, x2, x3, x4 = rk4(t + q * h, x1, x2, x3, x4, u, u, u, h, p, dp)
        x = np.array([x1, x2, x3, x4])
        self._step_count += 1
        t = self._step_count * tc
        info = {"t": t, "u": u, "u_command": uc, "saturated": saturated, "x": x.copy()}
        y, why = self._observe_if_inside(x)
        if y is None:
            info |= {
                "status": "diverged",
                "reason": f"t = {t:.6g} s: {why}, state_bound = {self.state_bound.tolist()}; "
                "the observation is the last one inside",
            }
            self._x = None  # the episode is over: reset() before stepping again
            return self._obs.copy(), -self.divergence_penalty, True, False, info
        self._obs = y
        reward = -(float(self.state_weights @ (x * x)) + self.input_weight * u * u) * tc
        truncated = self._step_count >= self.n_samples
        info |= {
            "status": "finished" if truncated else "running",
            "reason": f"t = {t:.6g} s: reached t_final" if truncated else "",
        }
        return self._obs.copy(), reward, False, truncated, info
