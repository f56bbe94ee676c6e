"""One Gymnasium environment per hsmc system: the compiled plant, a disturbance, the board.

The plant is stepped by the simulation kernel's own RK4 step (``rk4`` of
:func:`hsmc.sim.compose.build`, compiled by numba), the input held over each step, so an
hsmc controller driven through this environment reproduces ``hsmc simulate`` exactly
(:class:`hsmc.envs.ControllerPolicy`).

Spaces
    observation: the measured state ``[x1, x2, x3, x4]`` [rad, rad/s, rad, rad/s] (system
    units), ``Box(-state_bound, state_bound, (4,), float64)``; exact unless a ``board`` or
    ``imperfections`` say otherwise (what the law sees: the estimate after the delay).
    action: the input ``u`` [input unit, e.g. N m], ``Box(-u_max, u_max, (1,), float64)``,
    ``u_max`` the actuator's limit: the board's (``board.u_max``, ``imperfections.u_max``),
    else the one given, else the system's stated default :data:`TORQUE_LIMIT` (also for a
    board without a limit: a bounded action space); ``u_max=math.inf`` for none.
    With ``normalize_action=True`` the action is ``u / u_max`` in ``Box(-1, 1)``. A finite
    action beyond the bound is limited to it by the actuator (``info["saturated"]`` says
    so); a complex, non-numeric or non-finite action is refused (ValueError, no state
    changed).

Reward, per step of ``control_period`` seconds
    ``r = -(w . x^2 + w_u u^2) * control_period`` with ``x`` the true state after the step,
    ``u`` the applied input, ``w = state_weights``, ``w_u = input_weight``; on termination
    ``r = -divergence_penalty`` instead.

Termination and truncation
    ``terminated`` when a state leaves ``[-state_bound, state_bound]`` or is not finite
    (``info["status"] = "diverged"``, the observation is the last finite one);
    ``truncated`` at ``t_final``, and the registered ids carry it as
    ``spec.max_episode_steps`` (``t_final / control_period`` of the defaults: 10,000), so
    ``gym.make`` wraps them in Gymnasium's ``TimeLimit``. With another ``t_final``, ``dt`` or
    ``control_period`` give ``max_episode_steps=`` to ``gym.make`` as well: the environment
    still ends the episode at its own ``t_final`` (``info["status"] = "finished"``).

Rendering (``render_mode``)
    ``"rgb_array"``: ``render()`` returns the linkage at the current state as an RGB image
    (``uint8``, 320 x 320 x 3), drawn by :mod:`hsmc.systems.drawing` (the animation's
    drawing) with matplotlib's Agg canvas; ``"human"``: the same drawing in a pyplot window,
    updated at ``metadata["render_fps"]`` frames per simulated second (needs an interactive
    matplotlib backend to show one).

The board (``board=``: a preset name, a file or a :class:`hsmc.sim.board.BoardRecord`)
    The environment runs the board's loop as ``simulate(..., board=...)`` runs it: the
    control period is the board's rate (``1 / rate_hz``), the action bound its actuator's
    limit, and each step runs the kernel's pipeline (:mod:`hsmc.sim.closed_loop`) in its
    order: the sensors' noise (the kernel's counter-based stream of ``reset(seed=...)``,
    case 0) and bias, the encoder's count of ``x1, x3``, the board's estimator of the rates
    (:func:`hsmc.sim.estimators.estimate`, designed for the system's nominal model), the
    delay of whole samples and, when the board says so, the predictor over it (the model's
    RK4 step with the inputs sent since); the actuator's limit, its command resolution
    (PWM steps), torque noise and first-order lag. The observation is what the law would
    see. With ``reset(seed=board.seed, options={"x0": ...})`` a policy that runs the law
    (:class:`hsmc.envs.ControllerPolicy`) gives ``simulate``'s numbers sample for sample.
    ``info["band"]`` (``reset`` and every ``step``) is the board's resolution band and
    whether the true state is inside it now: ``x1``, ``x3`` [rad], ``rule``, ``amplitude``
    (abs(x1), abs(x3) off the upright, a revolute angle modulo 2 pi) and ``inside``, by
    :func:`hsmc.sim.simulate.band_test`, the test behind ``simulate(board=...)``'s
    ``info["band"]`` (which asks it of the run's last 2 s).
    ``imperfections=`` (:class:`hsmc.sim.hardware.Imperfections`) runs the same pipeline
    at the given ``control_period``.
"""

from __future__ import annotations

import math
from collections import deque

import gymnasium as gym
import numpy as np

from .. import systems as _systems
from ..inputs import seed_value
from ..interop import plant_kernels
from ..sim import board as boards
from ..sim.estimators import N_EST_STATE, estimate
from ..sim.imperfections import Imperfections
from ..sim.kernel import CH_TORQUE, TWO_PI, normal
from ..sim.simulate import band_test, check_x0, revolute_of, steps
from ..systems import drawing
from ..systems.checks import check_physical

#: Default episode: plant step and length [s] (``max_episode_steps`` of the registered ids).
DEFAULT_DT, DEFAULT_T_FINAL = 1e-3, 10.0

#: Stated actuator limit of each built-in system [its input unit: N m, or N for the
#: cart-pole and the crane], the action bound when neither ``u_max`` nor a board's limit is
#: given. Not a hardware datum: twice the largest ``|u|`` of the paper's laws (pfl-smc and
#: smc-smc, ``switch="sat:0.05"``) from ``control.paper_x0`` over 5 s, rounded up to 1, 2 or 5
#: times a power of ten (docs/ecosystem.md shows the command), so that the paper's runs are
#: never limited by it.
TORQUE_LIMIT = {
    "pendubot": 50.0,
    "furuta": 500.0,
    "quadrotor-stand": 0.2,
    "acrobot": 2000.0,
    "cart-pole": 50.0,
    "inertia-wheel": 2.0,
    "tora": 5.0,
    "crane": 20.0,
}

RENDER_MODES = ("human", "rgb_array")


def _real(value, what):
    """``value`` as a float array; a ValueError for complex or non-numeric input (numpy
    would drop an imaginary part with a warning)."""
    arr = np.asarray(value)
    if arr.dtype.kind not in "biuf":
        kind = "complex" if arr.dtype.kind == "c" else f"of type {arr.dtype}"
        raise ValueError(f"{what} must be real numbers, got {kind} {value!r}")
    return arr.astype(float)


def _four(value, what, positive=False) -> np.ndarray:
    rel = "> 0" if positive else ">= 0"
    try:
        arr = np.broadcast_to(_real(value, what), (4,)).copy()
    except ValueError as err:
        raise ValueError(f"{what} must be one or 4 finite numbers {rel}, got {value!r}") from err
    ok = np.all(np.isfinite(arr)) and (np.all(arr > 0) if positive else np.all(arr >= 0))
    if not ok:
        raise ValueError(f"{what} must be one or 4 finite numbers {rel}, got {value!r}")
    return arr


def _number(value, what) -> float:
    """One finite real number, or a ValueError naming ``what``."""
    arr = _real(value, what)
    if arr.size != 1 or not np.isfinite(arr).all():
        raise ValueError(f"{what} must be one finite number, got {value!r}")
    return float(arr.reshape(-1)[0])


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
        Actuator limit and action bound [input unit]; default the board's limit
        (``board.u_max`` or ``imperfections.u_max``), else
        :data:`TORQUE_LIMIT` of the system (required for a system not listed there);
        ``math.inf`` for an unbounded input.
    normalize_action : bool
        The action is ``u / u_max``, in ``[-1, 1]`` (a finite ``u_max`` needed).
    disturbance : str, callable or Disturbance, optional
        ``d1, d2`` added to the plant (:func:`hsmc.sim.disturbance.make`): e.g. the paper's
        ``"paper-sin"`` (Figs. 5-6, 11-12) or ``"paper-varying"`` (Figs. 7-8). Default none.
    plant_params : mapping, optional
        Plant parameters that differ from the system's nominal values; checked physical
        (:func:`hsmc.systems.checks.check_physical`).
    imperfections : Imperfections, optional
        A measurement and actuator pipeline at ``control_period`` (module docstring).
    board : str, Path or BoardRecord, optional
        The board's loop (module docstring): a preset (:func:`hsmc.sim.board.presets`),
        a ``.toml``/``.json`` file or a record; it sets the pipeline, the control period
        and the actuator's limit, so neither ``imperfections`` nor ``control_period`` may
        be given with it, nor a ``u_max`` other than the board's.
    x0_range : float or 4 floats
        ``reset`` draws ``x0`` uniformly in ``[-x0_range, x0_range]`` (per state) unless
        ``options={"x0": [...]}`` gives it; at most ``state_bound``.
    state_weights : float or 4 floats
        ``w`` of the reward (>= 0).
    input_weight : float
        ``w_u`` of the reward (>= 0).
    state_bound : float or 4 floats
        Termination bound on ``|x_i|`` (default 100, ``simulate``'s ``diverge_bound``).
    divergence_penalty : float
        Reward of the terminating step, negated (>= 0).
    render_mode : {None, "human", "rgb_array"}
        See the module docstring.
    """

    metadata = {"render_modes": list(RENDER_MODES), "render_fps": 50}

    def __init__(
        self,
        system="pendubot",
        *,
        dt: float = DEFAULT_DT,
        control_period: float | None = None,
        t_final: float = DEFAULT_T_FINAL,
        u_max: float | None = None,
        normalize_action: bool = False,
        disturbance=None,
        plant_params=None,
        imperfections=None,
        board=None,
        x0_range=0.1,
        state_weights=(1.0, 0.1, 1.0, 0.1),
        input_weight: float = 1e-3,
        state_bound=100.0,
        divergence_penalty: float = 100.0,
        render_mode=None,
    ):
        if render_mode is not None and render_mode not in RENDER_MODES:
            raise ValueError(
                f"render_mode must be None or one of {list(RENDER_MODES)}, got {render_mode!r}"
            )
        self.render_mode = render_mode
        self.system = _systems.as_system(system)
        name = self.system.name
        if render_mode is not None and name not in drawing.SYSTEMS:
            raise ValueError(
                f"render_mode={render_mode!r}: no drawing of system {name!r}; drawn: "
                f"{list(drawing.SYSTEMS)} (use render_mode=None)"
            )
        self.board = None if board is None else boards.load(board)
        if self.board is not None:
            if imperfections is not None or control_period is not None:
                raise ValueError(
                    f"board {self.board.name!r} sets the pipeline and the control period: give "
                    "neither imperfections nor control_period with it (edit the board instead)"
                )
            imperfections, control_period = self.board.imperfections(), self.board.period
        self.n_sub, self.n_samples, self.control_period = steps(t_final, dt, control_period)
        self.dt, self.t_final = float(dt), float(t_final)
        if imperfections is not None and not isinstance(imperfections, Imperfections):
            raise ValueError(
                f"imperfections must be an Imperfections, got {type(imperfections).__name__}"
            )
        self.imperfections = imperfections
        if imperfections is not None:
            board_max = imperfections.u_max
            if u_max is not None and board_max is not None and float(u_max) != board_max:
                where = "the board's" if self.board is not None else "imperfections.u_max"
                raise ValueError(f"u_max = {u_max} differs from {where} {board_max}: give one")
            u_max = board_max if u_max is None else u_max
        if u_max is None:
            if name not in TORQUE_LIMIT:
                raise ValueError(
                    f"give u_max [{self.system.input_unit}] for system {name!r}: no stated "
                    f"limit (stated for {list(TORQUE_LIMIT)}); math.inf for none"
                )
            u_max = TORQUE_LIMIT[name]
        given = _real(u_max, "u_max").reshape(-1)
        # > 0 fails for NaN too; +inf is allowed (no limit)
        if given.size != 1 or not given[0] > 0:
            raise ValueError(
                f"u_max must be one number > 0 [{self.system.input_unit}] or math.inf, "
                f"got {u_max!r}"
            )
        u_max = float(given[0])
        if normalize_action not in (True, False):
            raise ValueError(f"normalize_action must be True or False, got {normalize_action!r}")
        if normalize_action and math.isinf(u_max):
            raise ValueError("normalize_action=True needs a finite u_max (the action's scale)")
        self.u_max, self.normalize_action = float(u_max), bool(normalize_action)
        #: input per unit of action: u = action_scale * action
        self.action_scale = self.u_max if self.normalize_action else 1.0
        self.state_bound = _four(state_bound, "state_bound", positive=True)
        self.x0_range = _four(x0_range, "x0_range")
        if np.any(self.x0_range > self.state_bound):
            raise ValueError(
                f"x0_range = {self.x0_range.tolist()} must not exceed state_bound = "
                f"{self.state_bound.tolist()} (every initial state inside the bounds)"
            )
        self.state_weights = _four(state_weights, "state_weights")
        checked = {}
        for what, v in (("input_weight", input_weight), ("divergence_penalty", divergence_penalty)):
            checked[what] = _number(v, what)
            if not checked[what] >= 0:
                raise ValueError(f"{what} must be a finite number >= 0, got {v!r}")
        self.input_weight, self.divergence_penalty = checked.values()

        self._k, self.disturbance = plant_kernels(self.system, disturbance)
        self._p = self.system.param_vector(plant_params)
        self._plant_values = dict(zip(self.system.params, self._p.tolist(), strict=True))
        if plant_params:
            # the plant as run: refused when not physical (a negative inertia, D singular)
            check_physical(self.system.with_params(**self._plant_values))
        # the kernel's pipeline record (sim.kernel.Board): the estimator designed for the
        # nominal model at the control period, as simulate designs it for the law's model
        imp = Imperfections() if imperfections is None else imperfections
        self._pipeline = imp.board(self.control_period, self.system)
        self._p_model = self.system.param_vector(None)
        rev = self._revolute = revolute_of(self.system)
        self._wraps = tuple(TWO_PI if r else 0.0 for r in rev)
        self.observation_space = gym.spaces.Box(
            -self.state_bound, self.state_bound, (4,), np.float64
        )
        bound = 1.0 if self.normalize_action else self.u_max
        self.action_space = gym.spaces.Box(-bound, bound, (1,), np.float64)
        self._x = None
        self._shown, self._t_shown = None, 0.0  # the state rendered and its time
        self._canvas = None  # matplotlib's figure, lines and label, made on first render
        # frames of "human": one each 1 / render_fps simulated seconds
        self._every = max(1, round(1.0 / (self.metadata["render_fps"] * self.control_period)))

    # -- the board's measurement pipeline, as kernel.loop runs it ---------------------
    def _observe(self) -> np.ndarray:
        """Measure the state at the current sample and estimate it; what the law sees
        (after the delay, carried over it by the predictor when the board has one)."""
        k, x, tc, b = self._step_count, self._x, self.control_period, self._pipeline
        # the kernel's counter-based draws of case 0 (sim.kernel.normal): simulate's numbers
        lo, hi, std, bias = *self._seed_words, b.noise_std, b.bias
        n = [std[c] * normal(lo, hi, 0, k, c) if std[c] > 0 else 0.0 for c in range(4)]
        quantize = self._k.quantize
        y = estimate(
            b.estimator, b.est_par, self._E, k,
            quantize(x[0] + n[0] + bias[0], b.quantum), x[1] + n[1] + bias[1],
            quantize(x[2] + n[2] + bias[2], b.quantum3), x[3] + n[3] + bias[3],
            self._u_sent, tc, *self._wraps,
        )  # fmt: skip
        self._ring.append(np.array(y, dtype=np.float64))
        if k == 0:
            self._first = self._ring[-1]
        # the estimate of `delay` samples ago; the first one until there is one
        v = self._ring[0] if k >= b.delay else self._first
        if b.predict and b.delay > 0:
            # carried over the delay on the model with the inputs sent since
            kd = max(k - b.delay, 0)
            v1, v2, v3, v4 = v
            for u in list(self._sent)[len(self._sent) - (k - kd) :]:
                v1, v2, v3, v4 = self._k.model_step(v1, v2, v3, v4, u, tc, self._p_model)
            v = np.array([v1, v2, v3, v4])
        return np.array(v, dtype=np.float64)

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

        Returns ``(observation, info)``; ``info`` has ``t``, ``x`` (true state) and, with a
        board, ``band`` (module docstring). A refused call (unknown option, a bad ``x0`` or
        ``seed``) raises ValueError and changes nothing.
        """
        options = dict(options or {})
        unknown = sorted(set(options) - {"x0"})
        if unknown:
            raise ValueError(f"unknown reset option(s) {unknown}; accepted: ['x0']")
        x0 = None
        if "x0" in options:
            _real(options["x0"], "x0")
            x0 = check_x0(options["x0"])
            if not self._inside(x0):
                raise ValueError(
                    f"x0 = {x0.tolist()} is outside state_bound = {self.state_bound.tolist()}"
                )
        if seed is not None:
            seed_value(seed, "seed (or None)")
        # everything below may still fail (a measurement outside the bounds): keep what to
        # restore, so that a refused reset changes no state
        saved = dict(self.__dict__)
        rng = getattr(self, "_np_random", None)
        rng_state = None if rng is None else rng.bit_generator.state
        try:
            return self._reset(seed, x0)
        except Exception:
            self.__dict__.clear()
            self.__dict__.update(saved)
            if rng is not None:
                rng.bit_generator.state = rng_state
            raise

    def _reset(self, seed, x0):
        super().reset(seed=None if seed is None else int(seed))
        if x0 is None:
            x0 = self.np_random.uniform(-self.x0_range, self.x0_range)
        self._step_count, self._ua, self._first, self._u_sent = 0, 0.0, None, 0.0
        self._E = np.zeros(N_EST_STATE)  # the estimator's state
        self._sent = deque(maxlen=max(self._pipeline.delay, 1))  # inputs sent (the predictor's)
        # the noise stream's seed: reset's, else one drawn from the environment's generator
        s = int(seed) if seed is not None else int(self.np_random.integers(2**63))
        self._seed_words = (s & 0xFFFFFFFF, (s >> 32) & 0xFFFFFFFF)
        self._ring = deque(maxlen=self._pipeline.delay + 1)
        self._x = None
        self._obs, why = self._observe_if_inside(x0)
        if self._obs is None:
            raise ValueError(
                f"x0 = {x0.tolist()}: {why}, state_bound = {self.state_bound.tolist()}"
            )
        self._shown, self._t_shown = x0.copy(), 0.0
        if self.render_mode == "human":
            self._draw_human()
        return self._obs.copy(), {"t": 0.0, "x": x0.copy(), **self._band(x0)}

    def _band(self, x) -> dict:
        """``{"band": ...}``: the board's resolution band and whether the true state ``x``
        is inside it (:func:`hsmc.sim.simulate.band_test`); ``{}`` without a board."""
        if self.board is None:
            return {}
        test = band_test(self.board, x, self._revolute)
        inside = test.pop("held")  # of one state: inside the band now
        return {"band": {**test, "inside": inside}}

    def _command(self, action) -> float:
        """The commanded input ``u`` of ``action``, or a ValueError (nothing changed)."""
        try:
            a = _real(action, "action")
        except ValueError as err:
            raise ValueError(f"{err} (the input u, one finite real number)") from None
        if a.size != 1 or not np.isfinite(a).all():
            unit = "u / u_max" if self.normalize_action else f"u [{self.system.input_unit}]"
            raise ValueError(f"action must be one finite number ({unit}), got {action!r}")
        return float(a.reshape(-1)[0]) * self.action_scale

    def step(self, action):
        """Hold ``action`` (the input, or ``u / u_max`` when normalized) for
        ``control_period`` seconds.

        Returns ``(observation, reward, terminated, truncated, info)``; ``info`` has ``t``,
        ``x`` (true state), ``u`` (applied) and ``u_command`` [input unit], ``saturated``,
        ``status`` (``"running"``, ``"diverged"`` or ``"finished"``), ``reason`` and, with a
        board, ``band`` (module docstring). A
        refused action (complex, non-numeric, not finite, not one number) raises ValueError
        and changes nothing.
        """
        if self._x is None:
            raise RuntimeError("call reset() before step()")
        uc = self._command(action)
        saturated = abs(uc) > self.u_max
        u = math.copysign(self.u_max, uc) if saturated else uc
        u = float(self._k.quantize(u, self._pipeline.u_step))  # the command's resolution (PWM)
        k, tc, h = self._step_count, self.control_period, self.dt
        sent = u  # what the estimator and the predictor know was sent (no torque noise)
        if self._pipeline.torque_std > 0.0:
            u += self._pipeline.torque_std * normal(*self._seed_words, 0, k, CH_TORQUE)
        tau = self._pipeline.tau
        t = k * tc
        x1, x2, x3, x4 = map(float, self._x)
        # the plant over the period through the actuator's lag: the closed loop's own piece
        x1, x2, x3, x4, self._ua = self._k.held_period(
            t, x1, x2, x3, x4, u, self._ua, self.n_sub, h, tau, self._p, self.disturbance.dp
        )
        x = np.array([x1, x2, x3, x4])
        self._step_count += 1
        self._u_sent = sent
        self._sent.append(sent)
        t = self._step_count * tc
        info = {"t": t, "u": u, "u_command": uc, "saturated": saturated, "x": x.copy()}
        info |= self._band(x)
        y, why = self._observe_if_inside(x)
        if y is None:
            info |= {
                "status": "diverged",
                "reason": f"t = {t:.6g} s: {why}, state_bound = {self.state_bound.tolist()}; "
                "the observation is the last one inside",
            }
            self._x = None  # the episode is over: reset() before stepping again
            if self.render_mode == "human":
                self._draw_human()  # the last state drawn inside the bounds
            return self._obs.copy(), -self.divergence_penalty, True, False, info
        self._obs = y
        self._shown, self._t_shown = x.copy(), t
        reward = -(float(self.state_weights @ (x * x)) + self.input_weight * u * u) * tc
        truncated = self._step_count >= self.n_samples
        info |= {
            "status": "finished" if truncated else "running",
            "reason": f"t = {t:.6g} s: reached t_final" if truncated else "",
        }
        if self.render_mode == "human" and (truncated or self._step_count % self._every == 0):
            self._draw_human()
        return self._obs.copy(), reward, False, truncated, info

    # -- rendering: the drawing of hsmc.systems.drawing (the animation's) -------------
    def _frame(self, figure_factory):
        """Draw the state last shown on the figure (made by ``figure_factory`` once)."""
        if self._canvas is None:
            fig = figure_factory()
            ax = fig.add_subplot()
            still = drawing.shapes(self.system.name, np.zeros((1, 4)), self._plant_values)
            lines, label = drawing.setup_axes(ax, still, self.system.name)
            self._canvas = (fig, ax, lines, label)
        fig, ax, lines, label = self._canvas
        x = np.zeros(4) if self._shown is None else self._shown
        polys = drawing.shapes(self.system.name, x[None], self._plant_values)
        # the view holds the equilibrium's drawing and the current one
        still = drawing.shapes(self.system.name, np.zeros((1, 4)), self._plant_values)
        xlim, ylim = drawing.view([*still, *polys])
        ax.set_xlim(*xlim)
        ax.set_ylim(*ylim)
        drawing.draw_frame(lines, label, polys, 0, self._t_shown)
        return fig

    def render(self):
        """The current frame: an RGB array (``"rgb_array"``), None after drawing it in the
        window (``"human"``), None without a render mode (Gymnasium's convention: a
        warning)."""
        if self.render_mode is None:
            gym.logger.warn(
                "render() without a render_mode: give render_mode='rgb_array' or 'human' to "
                "gym.make or HsmcEnv"
            )
            return None
        if self.render_mode == "human":
            self._draw_human()
            return None
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        def agg_figure():
            fig = Figure(figsize=(4, 4), dpi=80)
            FigureCanvasAgg(fig)
            return fig

        fig = self._frame(agg_figure)
        fig.canvas.draw()
        return np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()

    def _draw_human(self):
        import matplotlib.pyplot as plt

        fig = self._frame(lambda: plt.figure(figsize=(4, 4), dpi=80))
        fig.canvas.draw_idle()
        if _interactive_backend():
            plt.pause(1.0 / self.metadata["render_fps"])

    def close(self):
        """Close the render window or canvas (closing twice is allowed)."""
        if self._canvas is not None:
            fig = self._canvas[0]
            if self.render_mode == "human":
                import matplotlib.pyplot as plt

                plt.close(fig)
            self._canvas = None
        super().close()


def _interactive_backend() -> bool:
    """Whether matplotlib's backend shows windows (Agg, used headless, does not)."""
    import matplotlib
    from matplotlib.backends import BackendFilter, backend_registry

    interactive = backend_registry.list_builtin(BackendFilter.INTERACTIVE)
    return matplotlib.get_backend().lower() in interactive
