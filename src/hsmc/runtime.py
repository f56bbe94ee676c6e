"""An hsmc law as a stateful controller for loops hsmc does not run.

A hardware loop, a Gymnasium policy or another project's simulator calls

    rc = RuntimeController(controller, u_max=2.0, wrap=True)
    rc.reset(x0)                       # x1d(0) = x1(0), x1d'(0) = x2(0) by default
    u, status = rc.step(y, dt)         # every sample: the measured state, the hold [s]

and never needs to know how the law's internal state ``(x5, x6) = (x1d, x1d')`` moves: the
object evaluates the law (the same compiled ``control`` piece as the simulation kernel,
:func:`hsmc.sim.compose.build`), holds the input, and advances ``(x5, x6)`` over the hold with
the law's own ``controller.spec.advance``. Run in a held-input RK4 loop it reproduces
``hsmc.sim.simulate`` sample for sample.

With ``estimator=`` the rates the law sees are estimated from the measured angles by the
simulator's own estimator (:func:`hsmc.sim.estimators.estimate`, designed for ``period``
and the law's model: the filtered difference, Levant's differentiator, the Kalman filter or
the Luenberger observer), fed the input sent over the last period, as ``simulate`` runs it
with ``Imperfections(velocity=...)``: one implementation of each estimator.

What ``step`` returns is always a finite number. When the law is undefined (the singular
set) or its output is not finite, ``status.ok`` is False and ``status.reason`` says why; the
``on_singular`` policy says what the input is then (hold the last input, command zero, or
raise), never silently.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .control.controller import Controller
from .control.hierarchical import advance_desired
from .sim import disturbance as disturbances
from .sim import kernel_cache
from .sim.compose import build
from .sim.estimators import N_EST_STATE, Estimator, estimate
from .sim.kernel import TWO_PI
from .sim.simulate import SingularLaw, augmented_x0, check_x0, revolute_of, singular_reason

#: What ``step`` does where the law is undefined.
ON_SINGULAR = ("hold", "zero", "raise")
#: Status code of an output that is not finite (the law's own codes are >= 1).
NOT_FINITE = -1
#: The longest hold ``step`` accepts [s]: a sampled loop's period, not an age (a hold of
#: 1e300 s drove the internal state to -inf).
MAX_DT = 10.0


@dataclass(frozen=True)
class Status:
    """What happened in one :meth:`RuntimeController.step`.

    Attributes
    ----------
    code : int
        0: the law is defined and its output finite; 1, 2, ...: the law's singular-set code
        (``hsmc.control.hierarchical``); -1: the law's output was not finite.
    reason : str
        Empty when ``code == 0``; else the sentence naming the divisor and the state, and
        the input applied instead (``on_singular``).
    saturated : bool
        The command exceeded ``u_max`` and was limited to it.
    u_command : float
        The law's output before the limit (``nan`` when the law was undefined).
    t : float
        The controller's time at this sample [s].
    """

    code: int
    reason: str
    saturated: bool
    u_command: float
    t: float

    @property
    def ok(self) -> bool:
        return self.code == 0


def wrap_angle(q: float) -> float:
    """``q`` [rad] wrapped into ``[-pi, pi)``."""
    return (q + math.pi) % (2.0 * math.pi) - math.pi


class RuntimeController:
    """A law with its internal state, input limit and singular-set policy.

    Parameters
    ----------
    controller : hsmc.control.Controller
        The law, its gains and the model it evaluates ``f1, f2, g1, g2`` on.
    u_max : float, optional
        Input limit [input unit]: commands beyond ``+-u_max`` are limited to it and
        ``status.saturated`` says so. The law is told the limit, so it never winds up
        silently: a law with limits of its own (``spec.limits``: both theorems) runs with
        ``u_max`` (the lower of it and the controller's) and its anti-windup conditioning
        on (``self.controller`` is that copy; the one given is not changed); a law without
        them whose internal state integrates the desired trajectory is refused (the message
        says how to give it a limit); a law whose internal state does not integrate (LQR's
        hold, the switching controller's latch) is limited outside. Default: no limit beyond
        the controller's own (``Controller(u_max=...)``; ``status.saturated`` then says
        when the law's output is at that limit).
    on_singular : {"hold", "zero", "raise"}
        Input where the law is undefined: the last applied input (and the last ``zeta``, so
        ``(x5, x6)`` keep moving as they did), zero, or raise
        :class:`hsmc.sim.SingularLaw`. In every case ``status.ok`` is False.
    wrap : bool or (bool, bool)
        Wrap the measured angles ``(x1, x3)`` into ``[-pi, pi)`` before the law. ``True``
        wraps the revolute coordinates of the model (``model.revolute``, both when the model
        does not say). ``x1`` is wrapped relative to ``x5 = x1d`` (the law sees
        ``x5 + wrap(y1 - x5)``), so the tracking error never jumps by ``2 pi``; ``reset``
        wraps ``x1(0)`` and shifts ``x5(0)`` with it.
    jit : bool
        Evaluate the numba-compiled law (default, the simulation kernel's) or the plain one.
    estimator : str or hsmc.sim.estimators.Estimator, optional
        Estimate the state the law sees from the measured angles ``y[0], y[2]`` (module
        docstring): a kind of ``hsmc.sim.estimators.KINDS`` with its default parameters or
        an ``Estimator`` with its own; ``y[1], y[3]`` (finite) are then not used. Default (or
        ``"measured"``): the law sees ``y`` as given. :attr:`seen` is what it saw.
    period : float, optional
        The sample time the estimator is designed for [s]; needed with an estimator, and
        every ``step``'s ``dt`` must be it.
    quantum : float or (float, float)
        The encoder's step of ``x1, x3`` [rad] (``2 pi / counts_per_rev``; 0: exact): the
        Kalman filter's default measurement noise (``Estimator.parameters``).
    """

    def __init__(
        self,
        controller,
        *,
        u_max=None,
        on_singular="hold",
        wrap=False,
        jit=True,
        estimator=None,
        period=None,
        quantum=0.0,
    ):
        if on_singular not in ON_SINGULAR:
            raise ValueError(f"on_singular must be one of {ON_SINGULAR}, got {on_singular!r}")
        if u_max is not None and not (
            isinstance(u_max, int | float | np.floating) and math.isfinite(u_max) and u_max > 0
        ):
            raise ValueError(f"u_max must be a positive finite number or None, got {u_max!r}")
        if u_max is not None:
            controller = self._told(controller, float(u_max))
        self.controller = controller
        self.u_max = math.inf if u_max is None else float(u_max)
        law_limit = getattr(controller, "u_max", None)
        self._law_limit = math.inf if law_limit is None else float(law_limit)
        self.on_singular = on_singular
        self.wrap = self._wrap_flags(wrap, controller.model)
        spec = controller.spec
        kernels = build(
            controller.model.affine_kernel,
            spec.law,
            spec.advance,
            disturbances.make(None).kernel,
            bool(jit),
        )
        self._control = kernels.control
        self._advance = spec.advance
        self._p_model = controller.model.p
        self._gains = kernel_cache.kernel_gains(spec.law, spec.advance, controller.gains_vector)
        self._estimator(estimator, period, quantum)
        self.x5 = self.x6 = math.nan
        self._reset_clock()

    def _estimator(self, estimator, period, quantum) -> None:
        """Design the estimator (``__init__``'s parameters) or none; ValueError naming a bad
        value."""
        est = estimator if isinstance(estimator, Estimator | None) else Estimator(estimator)
        self.estimator = None if est is None or est.kind == "measured" else est
        self.period = None
        self.seen = None
        if self.estimator is None:
            return
        if isinstance(period, bool) or not (
            isinstance(period, int | float | np.floating)
            and math.isfinite(period)
            and 0 < period <= MAX_DT
        ):
            raise ValueError(
                f"the {est.kind} estimator is designed for one sample time: give period in "
                f"(0, {MAX_DT:g}] s (every step's dt), got {period!r}"
            )
        q = np.broadcast_to(np.asarray(quantum, dtype=float), (2,))
        if not np.all(np.isfinite(q)) or np.any(q < 0):
            raise ValueError(f"quantum must be one or 2 numbers >= 0 [rad], got {quantum!r}")
        self.period = float(period)
        model = self.controller.model
        self._est_par = est.parameters(self.period, model, tuple(float(v) for v in q))
        self._est_wraps = tuple(TWO_PI if r else 0.0 for r in revolute_of(model))

    @staticmethod
    def _told(controller, u_max: float):
        """``controller`` told the limit ``u_max`` (module docstring of ``u_max``)."""
        spec = controller.spec
        if spec.limits:
            own = getattr(controller, "u_max", None)
            if own is not None and own <= u_max and controller.anti_windup:
                return controller
            options = {**controller.options, "anti_windup": True}
            options["u_max"] = u_max if own is None else min(own, u_max)
            told = Controller(spec, controller.model, **options, **controller.gains)
            told.design_source = controller.design_source
            return told
        if spec.advance is advance_desired:
            raise ValueError(
                f"controller {spec.name} integrates its desired trajectory and has no "
                f"anti-windup: limiting its input to u_max = {u_max:g} would wind it up "
                "silently; give the limit to a law with limits (pfl-smc, smc-smc: "
                "control.get(..., u_max=U, anti_windup=True)) or limit the actuator outside "
                "this object (u_max=None) and watch status.u_command"
            )
        return controller

    @staticmethod
    def _wrap_flags(wrap, model) -> tuple[bool, bool]:
        if wrap is True:
            return tuple(bool(r) for r in getattr(model, "revolute", (True, True)))
        if wrap is False or wrap is None:
            return (False, False)
        flags = tuple(wrap)
        if len(flags) != 2 or not all(isinstance(f, bool | np.bool_) for f in flags):
            raise ValueError(f"wrap must be a bool or 2 bools for (x1, x3), got {wrap!r}")
        return tuple(bool(f) for f in flags)

    def _reset_clock(self, t0=0.0):
        # time as t_base + k dt while dt stays the same: the kernel's t = k dt exactly
        self._t_base, self._k, self._dt = float(t0), 0, None
        self.u, self.zeta = 0.0, 0.0
        self._E, self._est_k = np.zeros(N_EST_STATE), 0  # the estimator's state and sample

    @property
    def t(self) -> float:
        """The controller's time [s] at the next sample."""
        return self._t_base + (self._k * self._dt if self._k else 0.0)

    @property
    def state(self) -> np.ndarray:
        """The internal state ``(x5, x6) = (x1d, x1d')``, shape (2,)."""
        return np.array([self.x5, self.x6])

    def reset(self, x0, x1d0=None, dx1d0=None, t0=0.0) -> None:
        """Start from plant state ``x0`` (shape (4,); or (6,) with ``x5, x6``).

        ``x5(0) = x1d0``, ``x6(0) = dx1d0``; default ``x1(0)``, ``x2(0)``: no initial tracking
        error (docs/method.md, section 5). ``t0`` [s] is the time of the first sample.
        """
        # everything checked before anything changes: a refused call changes no state
        z = augmented_x0(x0, x1d0, dx1d0)
        if isinstance(t0, bool) or not (
            isinstance(t0, int | float | np.integer | np.floating) and math.isfinite(t0)
        ):
            raise ValueError(f"t0 must be a finite number of seconds, got {t0!r}")
        x5, x6 = float(z[4]), float(z[5])
        if self.wrap[0]:
            x5 += wrap_angle(float(z[0])) - float(z[0])
        self.x5, self.x6 = x5, x6
        self._reset_clock(t0)

    def step(self, y, dt) -> tuple[float, Status]:
        """The input to hold for the next ``dt`` seconds, given the measured state ``y``.

        Parameters
        ----------
        y : array_like, shape (4,)
            Measured ``[x1, x2, x3, x4]`` [rad, rad/s, rad, rad/s] (system units); with an
            ``estimator`` only ``x1, x3`` are used (the law sees its estimate,
            :attr:`seen`).
        dt : float
            How long the returned input is held [s] (until the next ``step``), in
            ``(0, MAX_DT]``; ``(x5, x6)`` are advanced over it.

        Returns
        -------
        u : float
            The input, finite, within ``+-u_max``.
        status : Status
        """
        if math.isnan(self.x5):
            raise RuntimeError("call reset(x0) before step()")
        y = check_x0(y, what="y")
        if isinstance(dt, bool) or not (
            isinstance(dt, int | float | np.integer | np.floating)
            and math.isfinite(dt)
            and 0 < dt <= MAX_DT
        ):
            raise ValueError(f"dt must be a number of seconds in (0, {MAX_DT:g}], got {dt!r}")
        E = None
        if self.estimator is not None:
            if not math.isclose(dt, self.period, rel_tol=1e-9, abs_tol=0.0):
                raise ValueError(
                    f"dt = {dt!r} s differs from the {self.estimator.kind} estimator's period "
                    f"{self.period:g} s (it is designed for that sample time)"
                )
            E = self._E.copy()  # written back once nothing can refuse
            y = np.array(
                estimate(
                    self.estimator.code,
                    self._est_par,
                    E,
                    self._est_k,
                    float(y[0]),
                    float(y[1]),
                    float(y[2]),
                    float(y[3]),
                    self.u,
                    self.period,
                    *self._est_wraps,
                ),  # fmt: skip
                dtype=float,
            )
        seen = y.copy()
        y1, y3 = float(y[0]), float(y[2])
        if self.wrap[0]:
            # x1 relative to x1d: the tracking error x1 - x5 never jumps by 2 pi
            y1 = self.x5 + wrap_angle(y1 - self.x5)
        if self.wrap[1]:
            y3 = wrap_angle(y3)
        # the clock as it will be after this sample: written only once nothing can refuse
        t_base, k, dtc = (
            (self.t, 0, float(dt)) if dt != self._dt else (self._t_base, self._k, self._dt)
        )
        t = t_base + (k * dtc if k else 0.0)
        uc, zeta, _, _, code = self._control(
            t, y1, float(y[1]), y3, float(y[3]), self.x5, self.x6, self._p_model, self._gains
        )
        code = int(code)
        if code == 0 and not (math.isfinite(uc) and math.isfinite(zeta)):
            code = NOT_FINITE
        reason = ""
        if code != 0:
            x = np.array([y1, y[1], y3, y[3], self.x5, self.x6])
            why = (
                "the law's output is not finite"
                if code == NOT_FINITE
                else singular_reason(self.controller, x, code)
            )
            if self.on_singular == "raise":
                raise SingularLaw(t, x, code)
            if self.on_singular == "zero":
                u, zeta = 0.0, 0.0
                reason = f"t = {t:.6g} s: {why}; input set to 0 (on_singular='zero')"
            else:
                u, zeta = self.u, self.zeta
                reason = f"t = {t:.6g} s: {why}; last input {u:.6g} held (on_singular='hold')"
            uc, saturated = math.nan, False
        else:
            limited = abs(uc) > self.u_max
            u = math.copysign(self.u_max, uc) if limited else float(uc)
            saturated = limited or abs(uc) >= self._law_limit
        x5, x6 = self._advance(self.x5, self.x6, float(zeta), float(dt))
        self.u, self.zeta, self.x5, self.x6 = u, float(zeta), x5, x6
        self._t_base, self._k, self._dt = t_base, k + 1, dtc
        self.seen = seen
        if E is not None:
            self._E, self._est_k = E, self._est_k + 1
        return u, Status(code, reason, saturated, float(uc), t)
