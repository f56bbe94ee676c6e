"""A robustness benchmark of stabilization at the upright: one factor at a time.

In the spirit of double_pendulum's robustness benchmark (a success fraction per category, the
mean of the categories as the score), adapted to stabilization. Every controller starts from
the same seeded initial states near the upright (:attr:`Protocol.n_states` states uniform in
:attr:`Protocol.box`, ``numpy.random.default_rng(seed)``), runs for :attr:`Protocol.t_final`
seconds, and succeeds when its run neither diverged nor met a singular set and its final
state lies within :attr:`Protocol.angle_band` [rad] of the upright in each angle (or of an
equivalent upright ``2 pi k`` away in a revolute coordinate) and within
:attr:`Protocol.velocity_band` [rad/s] in each velocity (:func:`success`).

Each category changes one factor from the nominal loop (plant RK4 step ``dt``, controller
period ``control_period``, exact measurements, ideal actuator) over its values, and its
score is the fraction of successes over all its runs:

``model``
    each physical parameter of the plant (not ``g``) scaled by each of ``model_factors``,
    the controller keeping the nominal values; and what a real joint has and the model
    lacks (:mod:`hsmc.systems.losses`, in the plant only): the motor's rotor inertia
    reflected to the actuated joint, each of ``rotor_inertia`` times that joint's inertia
    ``D[j, j]`` at the equilibrium [kg m^2], viscous friction of each of ``viscous`` times
    the torque scale [N m s/rad] and Coulomb friction of each of ``coulomb`` times the
    torque scale [N m] on both joints;
``measurement_noise``
    Gaussian noise of each std in ``angle_noise`` [rad] on the measured angles, and of each
    std in ``velocity_noise`` [rad/s] on the measured velocities, ``repetitions`` seeded
    draws per value;
``torque_noise``
    Gaussian noise of each std in ``torque_noise`` (times the system's torque scale
    :data:`TORQUE_SCALE` [N m]) added to the applied input each sample, ``repetitions``
    draws;
``responsiveness``
    a first-order actuator lag of each time constant in ``tau`` [s];
``delay``
    a measurement delay of each value in ``delay`` [s] (whole controller periods);
``perturbation``
    ``n_pulses`` Gaussian pulses (std ``pulse_width`` [s] in time) on both coordinates of
    (4), at times uniform in ``pulse_window`` [s], amplitudes ``N(0, a^2)`` with ``a`` each
    of ``pulse_amplitude`` times ``|g1(0)|`` times the torque scale [rad/s^2] (the
    acceleration the scale's torque gives ``x1``), ``repetitions`` draws;
``torque_limit``
    the actuator saturated at each fraction in ``torque_limit`` of the controller's own
    nominal peak ``|u|`` (over the nominal runs), the law told the limit (a law with limits
    of its own, ``spec.limits``: ``u_max`` and its anti-windup; the others are limited by
    the actuator alone);
``sample_rate``
    the controller period set to each value in ``control_periods`` [s] (zero-order hold);
``board``
    each board of ``boards`` (default every preset shipped, :func:`hsmc.sim.board.presets`)
    with its whole pipeline (sensors, estimator, rate, delay, limit, PWM steps, lag) and
    the law told its ``u_max`` as in ``torque_limit``; ``repetitions`` noise draws on a
    board with noise.

With ``Protocol.predictor`` the ``delay`` and ``board`` runs carry the delayed estimate
over the delay on the law's model (``Imperfections.predictor``: any law, the same way); a
board whose record asks for the predictor has it either way.

Beside the categories: the converged fraction over ``roa_samples`` seeded states uniform in
the system's 4-D box (:data:`ROA_BOX`, nominal loop) with its 95% Wilson interval, and the
nominal metrics (median settling time, peak ``|u|``, mean control energy, mean total
variation of ``u``) over the nominal runs. Every run goes through the batch engine
(:func:`hsmc.sim.batch.run_batch`).
"""

from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace

import numpy as np

from .. import control, systems
from ..control import Controller
from ..design.defaults import OUTER
from ..design.linear import controllability, stabilizable
from ..inputs import seed_value
from ..sim import disturbance as disturbances
from ..sim import kernel_cache
from ..sim.batch import run_batch
from ..sim.board import load as load_board
from ..sim.board import presets
from ..sim.imperfections import Imperfections
from ..sim.kernel import DIVERGED, M_TV_U, SINGULAR, STATUS_NAMES
from ..systems.losses import rotor_joint, with_joint_losses
from .stats import wilson_interval

CATEGORIES = (
    "model",
    "measurement_noise",
    "torque_noise",
    "responsiveness",
    "delay",
    "perturbation",
    "torque_limit",
    "sample_rate",
    "board",
)

#: Torque scale per system [N m] for torque noise and pulses: about the nominal peak |u| of
#: the controllers from the benchmark's initial states (0.4-7 N m on both systems).
TORQUE_SCALE = {"pendubot": 1.0, "furuta": 1.0}

#: The 4-D box of the ROA fraction per system, half-widths of (x1, x2, x3, x4) [rad, rad/s]:
#: the pendubot's of the issue that asked for the benchmark; the Furuta pendulum's wider (every
#: controller balances all of the pendubot's box on it, which would not discriminate).
ROA_BOX = {"pendubot": (0.6, 0.5, 0.6, 0.5), "furuta": (1.0, 1.0, 1.5, 1.0)}
DEFAULT_ROA_BOX = (0.6, 0.5, 0.6, 0.5)

#: Switching function given to laws that have one when the benchmark builds them by name: at a
#: 1 ms controller period sgn chatters (the paper's Remark 3 allows sat).
DEFAULT_SWITCH = "sat:0.05"


@dataclass(frozen=True)
class Protocol:
    """Everything the benchmark varies and holds (see the module docstring); units s, rad,
    rad/s, N m (torque scale), fractions."""

    n_states: int = 8
    box: tuple = (0.1, 0.1, 0.1, 0.1)
    t_final: float = 10.0
    dt: float = 1e-3
    control_period: float = 1e-3
    angle_band: float = 0.05
    velocity_band: float = 0.5
    repetitions: int = 3
    model_factors: tuple = (0.75, 0.875, 1.125, 1.25)
    angle_noise: tuple = (0.001, 0.002, 0.005, 0.01, 0.02)
    velocity_noise: tuple = (0.01, 0.02, 0.05, 0.1, 0.2)
    torque_noise: tuple = (0.05, 0.1, 0.2, 0.5, 1.0)
    tau: tuple = (0.005, 0.01, 0.02, 0.05, 0.1)
    delay: tuple = (0.0, 0.005, 0.01, 0.02, 0.03, 0.04)
    pulse_amplitude: tuple = (0.25, 0.5, 1.0, 2.0)
    pulse_width: float = 0.02
    pulse_window: tuple = (0.5, 3.0)
    n_pulses: int = 2
    torque_limit: tuple = (0.25, 0.5, 0.75, 1.0)
    control_periods: tuple = (0.001, 0.002, 0.005, 0.01, 0.02)
    #: the rotor's reflected inertia, fractions of the actuated joint's D[j, j](0)
    rotor_inertia: tuple = (0.05, 0.1, 0.25)
    #: viscous friction on both joints [N m s/rad per torque-scale N m]
    viscous: tuple = (0.01, 0.05, 0.1)
    #: Coulomb friction on both joints [fractions of the torque scale]
    coulomb: tuple = (0.01, 0.05, 0.1)
    #: board presets or files of the ``board`` category; None: every preset shipped
    boards: tuple | None = None
    #: compensate the delay with the model-based predictor (delay and board categories)
    predictor: bool = False
    roa_samples: int = 1000
    #: None: the system's box in :data:`ROA_BOX`
    roa_box: tuple | None = None

    def describe(self) -> dict:
        return {k: list(v) if isinstance(v, tuple) else v for k, v in asdict(self).items()}


FULL = Protocol()
#: ``--quick``: fewer states, values and samples, a shorter horizon (CI, a first look).
QUICK = replace(
    FULL,
    n_states=4,
    t_final=5.0,
    repetitions=1,
    model_factors=(0.75, 1.25),
    angle_noise=(0.005,),
    velocity_noise=(0.05,),
    torque_noise=(0.2,),
    tau=(0.02,),
    delay=(0.01,),
    pulse_amplitude=(1.0,),
    torque_limit=(0.5,),
    control_periods=(0.01,),
    rotor_inertia=(0.25,),
    viscous=(0.1,),
    coulomb=(0.1,),
    roa_samples=100,
)


@dataclass
class BenchmarkResult:
    """Scores of every controller (see the module docstring).

    Attributes
    ----------
    system : str
    controllers : list of str
        Names, in the order given (a repeated name gets ``#2``, ``#3``...).
    scores : dict
        controller -> category -> success fraction in [0, 1].
    robustness : dict
        controller -> mean of its category scores.
    roa_fraction : dict
        controller -> converged fraction over the ROA box.
    roa_wilson : dict
        controller -> (low, high), 95% Wilson interval of ``roa_fraction``.
    nominal : dict
        controller -> ``settling_time`` [s] (median; None if fewer than half settle),
        ``settled_fraction``, ``max_abs_u`` [N m], ``control_energy`` [N^2 m^2 s] (mean),
        ``total_variation_u`` [N m] (mean), ``success_fraction``.
    protocol : Protocol
    seed : int
    outcomes : dict
        Per run: ``controller``, ``category``, ``value``, ``detail``, ``status``,
        ``success``, ``t_end``, ``final`` (n, 4): the NetCDF's variables.
    wall_s : float
    left_out : dict
        What cannot run on this system, and why: ``"controllers"`` (registered name -> why,
        :func:`left_out_controllers`, whichever controllers were chosen) and ``"runs"`` (a
        category's part -> why, :func:`left_out_runs`).
    notes : list of str
        What caps every controller's scores on this system (:func:`system_notes`).
    """

    system: str
    controllers: list
    scores: dict
    robustness: dict
    roa_fraction: dict
    roa_wilson: dict
    nominal: dict
    protocol: Protocol
    seed: int
    outcomes: dict = field(repr=False, default_factory=dict)
    wall_s: float = 0.0
    left_out: dict = field(default_factory=lambda: {"controllers": {}, "runs": {}})
    notes: list = field(default_factory=list)

    @property
    def categories(self) -> tuple:
        return CATEGORIES

    def to_json(self) -> dict:
        """One JSON-ready object: ``categories`` and per controller its ``scores``,
        ``robustness``, ``roa_fraction``, ``roa_wilson``, ``nominal``."""
        return {
            "system": self.system,
            "categories": list(CATEGORIES),
            "controllers": {
                c: {
                    "scores": dict(self.scores[c]),
                    "robustness": self.robustness[c],
                    "roa_fraction": self.roa_fraction[c],
                    "roa_wilson": list(self.roa_wilson[c]),
                    "nominal": dict(self.nominal[c]),
                }
                for c in self.controllers
            },
            "protocol": self.protocol_used(),
            "seed": self.seed,
            "wall_s": round(self.wall_s, 2),
            "left_out": {k: dict(v) for k, v in self.left_out.items()},
            "notes": list(self.notes),
        }

    def protocol_used(self) -> dict:
        """The protocol as run (the system's ROA box filled in)."""
        out = self.protocol.describe()
        out["roa_box"] = list(roa_box(self.protocol, self.system))
        return out

    def to_xarray(self):
        """Every run's outcome as an ``xarray.Dataset`` over the dimension ``run``."""
        import xarray as xr

        o = self.outcomes
        return xr.Dataset(
            {
                "controller": ("run", np.asarray(o["controller"], dtype=str)),
                "category": ("run", np.asarray(o["category"], dtype=str)),
                "value": ("run", np.asarray(o["value"], dtype=float)),
                "detail": ("run", np.asarray(o["detail"], dtype=str)),
                "status": ("run", np.asarray(o["status"], dtype=str)),
                "success": ("run", np.asarray(o["success"], dtype=np.int8)),
                "t_end": ("run", np.asarray(o["t_end"], dtype=float), {"units": "s"}),
                "final": (("run", "state"), np.asarray(o["final"], dtype=float).reshape(-1, 4)),
            },
            coords={"state": ["x1", "x2", "x3", "x4"]},
            attrs={
                "system": self.system,
                "seed": self.seed,
                "controllers": ",".join(self.controllers),
                "protocol": repr(self.protocol_used()),
            },
        )

    def table(self) -> str:
        """A markdown table: a row per controller, a column per category and the summaries."""
        head = ["controller", *CATEGORIES, "robustness", "ROA fraction [95% CI]"]
        lines = ["| " + " | ".join(head) + " |", "|---" + "|---:" * (len(head) - 1) + "|"]
        for c in self.controllers:
            lo, hi = self.roa_wilson[c]
            cells = [f"{self.scores[c][k]:.2f}" for k in CATEGORIES]
            lines.append(
                f"| {c} | "
                + " | ".join(cells)
                + f" | **{self.robustness[c]:.3f}** | {self.roa_fraction[c]:.3f} "
                f"[{lo:.3f}, {hi:.3f}] |"
            )
        return "\n".join(lines)

    def nominal_table(self) -> str:
        """A markdown table of the nominal metrics."""
        lines = [
            "| controller | nominal success | settling time [s] | peak \\|u\\| [N m] | "
            "control energy [N^2 m^2 s] | total variation of u [N m] |",
            "|---|---:|---:|---:|---:|---:|",
        ]
        for c in self.controllers:
            m = self.nominal[c]
            ts = "-" if m["settling_time"] is None else f"{m['settling_time']:.3g}"
            lines.append(
                f"| {c} | {m['success_fraction']:.2f} | {ts} | {m['max_abs_u']:.3g} | "
                f"{m['control_energy']:.3g} | {m['total_variation_u']:.3g} |"
            )
        return "\n".join(lines)


def initial_states(protocol: Protocol, seed: int = 0) -> np.ndarray:
    """The benchmark's initial states, shape (n_states, 4): uniform in ``protocol.box``."""
    rng = np.random.default_rng(seed)
    return rng.uniform(-1.0, 1.0, (protocol.n_states, 4)) * np.asarray(protocol.box, float)


def roa_box(protocol: Protocol, system_name: str) -> tuple:
    """The ROA box of a run: ``protocol.roa_box``, else the system's (:data:`ROA_BOX`)."""
    if protocol.roa_box is not None:
        return tuple(protocol.roa_box)
    return ROA_BOX.get(system_name, DEFAULT_ROA_BOX)


def roa_states(protocol: Protocol, seed: int = 0, system_name: str = "pendubot") -> np.ndarray:
    """States of the ROA fraction, shape (roa_samples, 4): uniform in the system's ROA box
    (:func:`roa_box`; a generator of its own, ``default_rng([seed, 1])``, so the count
    leaves the other draws as they are)."""
    rng = np.random.default_rng([seed, 1])
    box = np.asarray(roa_box(protocol, system_name), dtype=float)
    return rng.uniform(-1.0, 1.0, (protocol.roa_samples, 4)) * box


def success(system, res, angle_band: float = FULL.angle_band, velocity_band=FULL.velocity_band):
    """Which runs of a batch ended balanced, shape (n,) bool.

    A run succeeds when it did not diverge or meet a singular set and its final state is
    within ``angle_band`` [rad] of the upright in each angle, ``2 pi k`` away counting as
    the upright in a revolute coordinate (``system.revolute``, default both), and within
    ``velocity_band`` [rad/s] in each velocity.
    """

    revolute = getattr(system, "revolute", (True, True))
    x = np.array(res.final[:, :4], dtype=float)
    for i, rev in zip((0, 2), revolute, strict=True):
        if rev:
            x[:, i] = (x[:, i] + np.pi) % (2.0 * np.pi) - np.pi
    ok = (res.status != DIVERGED) & (res.status != SINGULAR) & np.all(np.isfinite(x), axis=1)
    with np.errstate(invalid="ignore"):
        ok &= (np.abs(x[:, 0]) <= angle_band) & (np.abs(x[:, 2]) <= angle_band)
        ok &= (np.abs(x[:, 1]) <= velocity_band) & (np.abs(x[:, 3]) <= velocity_band)
    return ok


def resolve(system, controllers) -> list:
    """Controller objects from names or Controller objects (a name takes the system's
    defaults, laws with a switching function :data:`DEFAULT_SWITCH`)."""

    if isinstance(controllers, str):
        controllers = [controllers]
    out = []
    for c in controllers:
        if isinstance(c, str):
            if c not in control.REGISTRY:
                raise ValueError(f"unknown controller {c!r}; accepted: {control.names()}")
            spec = control.REGISTRY[c]
            out.append(control.get(c, system, switch=DEFAULT_SWITCH if spec.uses_switch else "sgn"))
        elif hasattr(c, "spec") and hasattr(c, "gains_vector"):
            out.append(c)
        else:
            raise ValueError(f"a controller must be a name or a Controller, got {c!r}")
    if not out:
        raise ValueError("no controllers to benchmark")
    return out


def default_controllers(system) -> list[str]:
    """Every registered controller that has defaults for ``system``: its own, or the defaults
    that belong to any plant (``hsmc.design.defaults``: both theorems placed for the plant,
    LQR's weights), where they can be built for it (:func:`left_out_controllers` says why
    the others are not)."""

    return _default_controllers(system)[0]


def left_out_controllers(system) -> dict[str, str]:
    """The registered controllers :func:`default_controllers` leaves out for ``system``,
    each with why (no gains for it; a design that does not exist for it, e.g. an LQR gain
    of a linearization that is not stabilizable)."""

    return _default_controllers(system)[1]


def _default_controllers(system) -> tuple[list[str], dict[str, str]]:
    names, left = [], {}
    for n, spec in control.REGISTRY.items():
        if system.name not in spec.defaults and "*" not in spec.defaults and n not in OUTER:
            left[n] = f"no default gains for {system.name}"
            continue
        try:
            control.get(n, system)
        except ValueError as e:
            left[n] = str(e)
            continue
        names.append(n)
    return names, left


def system_notes(system) -> list[str]:
    """What caps every controller's scores on ``system``: a linearization that is not
    stabilizable (no controller brings every state near the upright to it)."""

    if stabilizable(system):
        return []
    return [
        f"the linearization of {system.name} is not stabilizable (controllability rank "
        f"{controllability(system).rank} of 4): no controller brings every state near the "
        "upright to it; a run whose uncontrollable part starts away from 0 ends off the "
        "upright and counts as a failure in every category"
    ]


def left_out_runs(system, protocol: Protocol) -> dict[str, str]:
    """The runs of ``protocol`` that do not apply to ``system``, each with why: the
    ``model`` category's rotor inertia on a system whose input drives no single joint
    (:func:`hsmc.systems.losses.rotor_joint`)."""

    j, why = rotor_joint(system)
    return {"model: rotor_inertia": why} if protocol.rotor_inertia and j is None else {}


def physical_parameters(system) -> list[str]:
    """The plant parameters the ``model`` category scales (all but gravity ``g``)."""
    return [str(s) for s in system.param_symbols if str(s) != "g"]


def _plan(system, protocol: Protocol, x0: np.ndarray, seed: int) -> list[dict]:
    """The runs of every category: one ``run_batch`` call each (an entry), controller-free
    except ``torque_limit`` (its ``u_max`` is a fraction of the controller's own peak)."""

    n = x0.shape[0]
    reps = protocol.repetitions
    xr = np.tile(x0, (reps, 1))
    scale = TORQUE_SCALE.get(system.name, 1.0)
    plan = []
    params = physical_parameters(system)
    rows, details, values = [], [], []
    for name in params:
        for f in protocol.model_factors:
            p = system.param_vector({name: system.params[name] * f})
            rows += [p] * n
            details += [name] * n
            values += [f] * n
    plan.append(
        dict(
            category="model",
            x0=np.tile(x0, (len(params) * len(protocol.model_factors), 1)),
            plant_params=np.array(rows),
            value=np.array(values),
            detail=details,
        )
    )
    losses, details, values = [], [], []
    j, _ = rotor_joint(system)  # None: no rotor inertia (left_out_runs)
    inertia = protocol.rotor_inertia if j is not None else ()
    if inertia:
        d_jj = float(system.inertia(np.zeros(4))[j, j])
    for key, factors, unit in (
        ("rotor_inertia", inertia, None),
        ("viscous", protocol.viscous, scale),
        ("coulomb", protocol.coulomb, scale),
    ):
        for f in factors:
            v = f * (d_jj if unit is None else unit)
            names = ("rotor_inertia",) if key == "rotor_inertia" else _LOSS_PAIRS[key]
            losses += [dict.fromkeys(names, v)] * n
            details += [key] * n
            values += [v] * n
    if losses:
        plan.append(
            dict(
                category="model",
                x0=np.tile(x0, (len(losses) // n, 1)),
                losses=losses,
                value=np.array(values),
                detail=details,
            )
        )
    for kind, stds in (("angles", protocol.angle_noise), ("velocities", protocol.velocity_noise)):
        for k, s in enumerate(stds):
            std = (s, 0.0, s, 0.0) if kind == "angles" else (0.0, s, 0.0, s)
            plan.append(
                dict(
                    category="measurement_noise",
                    x0=xr,
                    imperfections=dict(noise_std=std, seed=_seed(seed, 1, kind == "angles", k)),
                    value=s,
                    detail=kind,
                )
            )
    for k, s in enumerate(protocol.torque_noise):
        plan.append(
            dict(
                category="torque_noise",
                x0=xr,
                imperfections=dict(torque_noise_std=s * scale, seed=_seed(seed, 2, 0, k)),
                value=s * scale,
                detail="N m",
            )
        )
    for tau in protocol.tau:
        plan.append(dict(category="responsiveness", x0=x0, imperfections=dict(tau=tau), value=tau))
    for d in protocol.delay:
        samples = int(round(d / protocol.control_period))
        imp = dict(delay=samples, predictor=bool(protocol.predictor))
        plan.append(dict(category="delay", x0=x0, imperfections=imp, value=d))
    g1_0 = abs(float(system.affine(np.zeros(4))[2]))
    for k, a in enumerate(protocol.pulse_amplitude):
        rng = np.random.default_rng(_seed(seed, 3, 0, k))
        amp = a * g1_0 * scale
        dp = disturbances.pulses_dp(
            rng, n * reps, protocol.n_pulses, amp, protocol.pulse_window, protocol.pulse_width
        )
        plan.append(
            dict(
                category="perturbation",
                x0=xr,
                disturbance=disturbances.pulses(dp[0]),
                dp=dp,
                value=amp,
                detail="rad/s^2",
            )
        )
    for frac in protocol.torque_limit:
        plan.append(dict(category="torque_limit", x0=x0, u_max_fraction=frac, value=frac))
    for period in protocol.control_periods:
        plan.append(dict(category="sample_rate", x0=x0, control_period=period, value=period))
    for k, rec in enumerate(boards(protocol)):
        imp = rec.imperfections()
        noisy = bool(np.any(imp.std > 0)) or imp.torque_noise_std > 0
        imp = replace(
            imp, seed=_seed(seed, 4, 0, k), predictor=bool(imp.predictor or protocol.predictor)
        )
        plan.append(
            dict(
                category="board",
                x0=xr if noisy else x0,
                imperfections=imp,
                control_period=rec.period,
                u_max_told=rec.u_max,
                value=float(k),
                detail=rec.name,
            )
        )
    return plan


#: The friction parameters of :mod:`hsmc.systems.losses` each ``model`` value sets.
_LOSS_PAIRS = {"viscous": ("b1", "b2"), "coulomb": ("fc1", "fc2")}


def boards(protocol: Protocol) -> list:
    """The board records of the ``board`` category: ``protocol.boards`` (preset names or
    files) or every preset shipped."""

    return [load_board(b) for b in (presets() if protocol.boards is None else protocol.boards)]


def told(controller, u_max):
    """``controller`` told the actuator's limit ``u_max`` (None: as it is): a law with
    limits of its own (``spec.limits``) gets ``u_max`` and its anti-windup, the others are
    returned as they are (the actuator alone limits them)."""
    if u_max is None or not controller.spec.limits:
        return controller

    opts = {**controller.options, "u_max": float(u_max), "anti_windup": True}
    return Controller(controller.spec, controller.model, **opts, **controller.gains)


def untold(controller):
    """``controller`` without a limit of its own (no ``u_max``, no anti-windup): how the
    benchmark takes a design tuned under a board, whose categories tell it the limits."""
    if controller.u_max is None and not controller.anti_windup:
        return controller

    opts = {**controller.options, "u_max": None, "anti_windup": False}
    return Controller(controller.spec, controller.model, **opts, **controller.gains)


_LOSSES: dict = {}


def losses_plant(system):
    """The system with the rotor's inertia and joint friction (:mod:`hsmc.systems.losses`),
    made once per model and parameter values in a process."""

    key = (system.model_key, tuple(system.p))
    if key not in _LOSSES:
        _LOSSES[key] = with_joint_losses(system)
    return _LOSSES[key]


def batch(system, controller, x0, **kw):
    """:func:`hsmc.sim.batch.run_batch` with every per-case input given as a full (n, k)
    array: the engine then sees one array layout in every call and compiles each entry
    point once (shared rows and per-case rows reach it with different read-only flags)."""

    x0 = np.asarray(x0, dtype=float)
    n = x0.shape[0]
    dist = disturbances.make(kw.get("disturbance"))
    full = {
        "plant_params": system.p,
        "model_params": controller.model.p,
        "gains": controller.gains_vector,
        "dp": dist.dp,
    }
    for key, default in full.items():
        value = np.asarray(kw[key] if kw.get(key) is not None else default, dtype=float)
        kw[key] = np.array(np.broadcast_to(value, (n, value.shape[-1])))
    return run_batch(system, controller, x0, **kw)


def _seed(seed: int, *key: int) -> int:
    """A child seed of ``seed`` for one category and value (independent streams)."""
    return int(np.random.SeedSequence([seed, *map(int, key)]).generate_state(1)[0])


def _cases(entry) -> int:
    return int(np.asarray(entry["x0"]).shape[0])


def count_runs(system, protocol: Protocol) -> int:
    """Runs per controller under ``protocol`` (nominal, every category, the ROA box)."""
    plan = _plan(system, protocol, initial_states(protocol), 0)
    return protocol.n_states + protocol.roa_samples + sum(_cases(e) for e in plan)


def _small(protocol: Protocol) -> Protocol:
    """The protocol on a short horizon with few ROA samples: the same runs, the same types
    (what numba compiles for), a fraction of a second once compiled."""
    return replace(protocol, t_final=min(protocol.t_final, 0.1), roa_samples=2)


#: The loss factors of a protocol (the ``model`` category's runs on the plant with losses).
_LOSS_FIELDS = ("rotor_inertia", "viscous", "coulomb")


def _warm(system_name: str, spec_name: str, options: dict, gains: dict, protocol: Protocol,
          part: str):  # fmt: skip
    """Compile one controller's kernel for the benchmark (in a worker process of
    :func:`hsmc.sim.kernel_cache.compile_ahead`): ``part`` ``"plant"``, its benchmark on
    :func:`_small` without the runs on the plant with losses; ``"losses"``, one of those
    runs (the other kernel, so that two workers compile a law's two kernels at once)."""
    system = systems.get(system_name)
    ctrl = Controller(control.REGISTRY[spec_name], system, **options, **gains)
    small = _small(protocol)
    if part == "plant":
        run_benchmark(system, [ctrl], protocol=replace(small, **dict.fromkeys(_LOSS_FIELDS, ())))
        return
    entry = next(e for e in _plan(system, small, initial_states(small), 0) if "losses" in e)
    plant, law, kw = _entry_run(system, ctrl, ctrl.name, entry, _base(small), 0.0)
    batch(plant, law, entry["x0"], **kw)


def _compile_ahead(system, ctrls, protocol: Protocol, calm) -> None:
    """Compile the controllers' kernels at once in worker processes when two or more are
    missing from the cache (a built-in system and registered laws, which a fresh process
    can build by name; else each compiles when it first runs): each law's kernel for the
    plant, and for the plant with losses when the protocol runs it (the built-in laws share
    one module a plant: :func:`hsmc.sim.kernel_cache.compile_ahead` runs one job each)."""
    try:
        if systems.get(system.name) is not system:
            return
    except ValueError:  # a user system: not buildable by name in a worker
        return
    lossy = losses_plant(system) if any(getattr(protocol, f) for f in _LOSS_FIELDS) else None
    jobs = []
    for c in ctrls:
        if control.REGISTRY.get(c.spec.name) is not c.spec or c.model is not system:
            continue
        args = (system.name, c.spec.name, c.options, c.gains, protocol)
        for plant, part in ((system, "plant"), (lossy, "losses")):
            if plant is not None:
                pieces = (plant.affine_kernel, c.spec.law, c.spec.advance, calm.piece)
                jobs.append((pieces, _warm, (*args, part)))
    kernel_cache.compile_ahead(jobs)


def _base(protocol: Protocol) -> dict:
    """The keywords every run of the benchmark shares: horizon, steps and the disturbance
    (every run uses the pulses kernel, none = no pulse: one module for every law, compiled
    once)."""
    return dict(
        t_final=protocol.t_final,
        dt=protocol.dt,
        control_period=protocol.control_period,
        disturbance=disturbances.pulses([protocol.pulse_width]),
    )


def _entry_run(system, ctrl, name: str, e: dict, base: dict, peak: float):
    """``(plant, law, keywords)`` of the batch of one entry of the plan for ``ctrl`` (its
    name ``name``; ``peak``: its nominal peak |u|, for the entries whose limit is a fraction
    of it)."""
    kw = dict(base)
    if "control_period" in e:
        kw["control_period"] = e["control_period"]
    imp = e.get("imperfections", {})
    law, plant = told(ctrl, e.get("u_max_told")), system
    if "u_max_fraction" in e:
        if not peak > 0:
            raise ValueError(f"{name}: nominal peak |u| is {peak}, no torque limit")
        imp = dict(imp, u_max=e["u_max_fraction"] * peak)
        law = told(ctrl, imp["u_max"])
    if imp:
        kw["imperfections"] = imp if isinstance(imp, Imperfections) else Imperfections(**imp)
    for key in ("plant_params", "disturbance", "dp"):
        if key in e:
            kw[key] = e[key]
    if "losses" in e:
        # the plant with the losses; the law on the same system with them at 0: the
        # nominal model
        plant = losses_plant(system)
        law = Controller(law.spec, plant, **law.options, **law.gains)
        kw["plant_params"] = np.array([plant.param_vector(d) for d in e["losses"]])
    return plant, law, kw


def run_benchmark(system, controllers=None, *, quick=False, seed=0, progress=None, protocol=None):
    """Score controllers on the robustness benchmark (see the module docstring).

    Parameters
    ----------
    system : MechanicalSystem or str
    controllers : list of (str or Controller), optional
        Names (the system's defaults) or Controller objects; default every controller with
        defaults for the system (:func:`default_controllers`).
    quick : bool
        The :data:`QUICK` protocol (CI, a first look) instead of :data:`FULL`.
    seed : int
        Seed of the initial states, noise, pulses and ROA samples.
    progress : callable, optional
        ``progress(n_done, n_total)``: runs finished so far.
    protocol : Protocol, optional
        Overrides ``quick``.

    Returns
    -------
    BenchmarkResult
    """

    start = time.perf_counter()
    system = systems.as_system(system)
    seed = seed_value(seed)
    protocol = protocol or (QUICK if quick else FULL)
    usable, left = _default_controllers(system)
    ctrls = resolve(system, usable if controllers is None else controllers)
    left_out = {"controllers": left, "runs": left_out_runs(system, protocol)}
    names, seen = [], {}
    for c in ctrls:
        seen[c.name] = seen.get(c.name, 0) + 1
        names.append(c.name if seen[c.name] == 1 else f"{c.name}#{seen[c.name]}")
    x0 = initial_states(protocol, seed)
    roa_x0 = roa_states(protocol, seed, system.name)
    plan = _plan(system, protocol, x0, seed)
    total = count_runs(system, protocol) * len(ctrls)
    done = 0

    def tick(k):
        nonlocal done
        done += k
        if progress is not None:
            progress(done, total)

    base = _base(protocol)
    _compile_ahead(system, ctrls, protocol, base["disturbance"])
    out = {k: [] for k in ("controller", "category", "value", "detail", "status", "success")}
    out.update(t_end=[], final=[])
    scores, robustness, roa_fraction, roa_wilson, nominal = {}, {}, {}, {}, {}

    def record(name, category, value, detail, res, ok):
        k = len(res)
        out["controller"] += [name] * k
        out["category"] += [category] * k
        out["value"] += list(np.broadcast_to(np.asarray(value, float), (k,)))
        out["detail"] += list(detail) if isinstance(detail, list) else [detail] * k
        out["status"] += [STATUS_NAMES[int(s)] for s in res.status]
        out["success"] += list(ok)
        out["t_end"] += list(res.t_end)
        out["final"] += list(res.final[:, :4])

    def band(res):
        return success(system, res, protocol.angle_band, protocol.velocity_band)

    for name, ctrl in zip(names, ctrls, strict=True):
        nom = batch(system, ctrl, x0, **base)
        ok_nom = band(nom)
        record(name, "nominal", 0.0, "", nom, ok_nom)
        tick(len(nom))
        m = nom.metrics()
        peak = float(np.max(m["max_abs_u"]))
        settle = nom.settling_time
        settled = np.isfinite(settle)
        nominal[name] = {
            "success_fraction": float(np.mean(ok_nom)),
            "settling_time": float(np.median(settle)) if np.mean(settled) >= 0.5 else None,
            "settled_fraction": float(np.mean(settled)),
            "max_abs_u": peak,
            "control_energy": float(np.mean(m["control_energy"])),
            "total_variation_u": float(np.mean(nom.metrics_vector[:, M_TV_U])),
        }
        hits = {c: [] for c in CATEGORIES}
        for e in plan:
            plant, law, kw = _entry_run(system, ctrl, name, e, base, peak)
            res = batch(plant, law, e["x0"], **kw)
            ok = band(res)
            hits[e["category"]].append(ok)
            record(name, e["category"], e["value"], e.get("detail", ""), res, ok)
            tick(len(res))
        scores[name] = {c: float(np.mean(np.concatenate(hits[c]))) for c in CATEGORIES}
        robustness[name] = float(np.mean(list(scores[name].values())))
        roa = batch(system, ctrl, roa_x0, **base)
        ok_roa = band(roa)
        record(name, "roa", 0.0, "", roa, ok_roa)
        tick(len(roa))
        k = int(np.sum(ok_roa))
        roa_fraction[name] = k / len(roa)
        roa_wilson[name] = wilson_interval(k, len(roa))
    return BenchmarkResult(
        system.name,
        names,
        scores,
        robustness,
        roa_fraction,
        roa_wilson,
        nominal,
        protocol,
        seed,
        out,
        time.perf_counter() - start,
        left_out,
        system_notes(system),
    )


def plot(result: BenchmarkResult, path=None):
    """Grouped bars: a group per category (and the ROA fraction), a bar per controller."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    labels = [*CATEGORIES, "ROA box"]
    n = len(result.controllers)
    width = 0.8 / max(n, 1)
    fig, ax = plt.subplots(figsize=(11, 4.2))
    xs = np.arange(len(labels))
    for i, c in enumerate(result.controllers):
        vals = [result.scores[c][k] for k in CATEGORIES] + [result.roa_fraction[c]]
        ax.bar(
            xs + (i - (n - 1) / 2) * width,
            vals,
            width,
            label=f"{c} (robustness {result.robustness[c]:.2f})",
        )
    ax.set_xticks(xs, [lab.replace("_", "\n") for lab in labels], fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success fraction [-]")
    ax.set_title(f"hsmc benchmark {result.system} (seed {result.seed})", fontsize=10)
    ax.grid(axis="y", alpha=0.3)
    # why: the legend goes beside the axes, never over the bars
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0), borderaxespad=0.0)
    fig.tight_layout()
    if path is not None:
        fig.savefig(path, dpi=110)
        plt.close(fig)
    return fig


def left_out_lines(left_out: dict) -> list[str]:
    """One line per controller or run left out (``BenchmarkResult.left_out``), with why."""
    return [
        f"{what} {name}: {why}"
        for what, key in (("controller", "controllers"), ("runs", "runs"))
        for name, why in left_out.get(key, {}).items()
    ]


def _section(title: str, lines: list[str]) -> list[str]:
    return [f"## {title}", "", *(f"- {line}" for line in lines), ""] if lines else []


def markdown(result: BenchmarkResult) -> str:
    """The report of ``--out DIR``: protocol, scores, nominal metrics."""
    p = result.protocol_used()
    lines = [
        f"# hsmc benchmark {result.system}",
        "",
        f"Seed {result.seed}; {p['n_states']} initial states in |x| <= {p['box']} "
        f"(rad, rad/s), horizon {p['t_final']:g} s, RK4 step {p['dt']:g} s, controller period "
        f"{p['control_period']:g} s; success: final angles within {p['angle_band']:g} rad of an "
        f"upright (2 pi k counted), velocities within {p['velocity_band']:g} rad/s. "
        f"Runtime {result.wall_s:.1f} s.",
        "",
        "## Scores (success fraction per category; robustness = their mean)",
        "",
        result.table(),
        "",
        "## Nominal metrics (the initial states above, nominal loop)",
        "",
        result.nominal_table(),
        "",
        *_section("Notes", result.notes),
        *_section("Left out", left_out_lines(result.left_out)),
        "## Protocol",
        "",
        "```",
        *(f"{k} = {v}" for k, v in p.items()),
        "```",
        "",
    ]
    return "\n".join(lines)


__all__ = [
    "BenchmarkResult",
    "CATEGORIES",
    "FULL",
    "Protocol",
    "QUICK",
    "count_runs",
    "initial_states",
    "markdown",
    "plot",
    "run_benchmark",
    "success",
    "boards",
    "told",
    "untold",
    "losses_plant",
    "default_controllers",
    "left_out_controllers",
    "left_out_runs",
    "left_out_lines",
    "system_notes",
]
