"""The paper's experiments as data: one :class:`Experiment` per pair of figures
(docs/method.md section 4).

Each experiment names the system, the initial state, the horizon, the integration step, the
controller period and the runs (controller, gains, switching function, disturbance) that its
figures overlay. ``hsmc experiments`` lists them; ``hsmc reproduce`` runs them.

Choices the paper leaves open, made here and stated:

- the augmented state starts with no tracking error, ``x5(0) = x1(0)``, ``x6(0) = x2(0)``
  (docs/method.md section 5);
- ref. [28] in Figs. 5-8 is :mod:`hsmc.control.baselines.switched` with its collocated
  first phase (Spong's PFL of x1 alone, not a stabilizer of the upright), then LQR, with
  the gains of the baselines' tuning procedure (grid ``switching-collocated`` of
  :mod:`hsmc.tune.baselines`); the ``baselines`` figure has the holding first
  phase (the controller's defaults, itself a stabilizer); its Lyapunov-redesign bound
  ``eta_lyap`` is the disturbance bound in input units, ``D / |g1(0)|``;
- Figs. 7-8's disturbance is ``paper-varying``: ``5 sin(2 pi 0.5 t) sin(x3)``;
- the quadrotor stand runs as a sampled-data loop at :data:`QUADROTOR_RATE_HZ` (zero-order
  hold), the plant integrated at 1e-4 s in between.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

from ..control.baselines.switched import collocated_gains
from ..design.defaults import DEFAULTS

#: Rate of the quadrotor stand's sampled-data loop [Hz] (the Arduino Mega's fixed rate is not
#: given in the paper; 200 Hz is a usual rate for such a board).
QUADROTOR_RATE_HZ = 200.0

#: Paper disturbance bounds: Figs. 5-6 and 11-12 (``0.5 sin x3``), Figs. 7-8 (amplitude 5).
D_SIN, D_VARYING = 0.5, 5.0

#: The switching baseline's state-based switch in the ``baselines`` experiment: the level of
#: its LQR stage's V estimated by :func:`hsmc.tune.baselines.roa_level` (pendubot,
#: defaults, 400 states, seed 0: 3.01), rounded down.
V_SWITCH = 3.0
#: ref. [28]'s first-phase speed and LQR weights in Figs. 5-8: the best candidate of the
#: tuning grid ``switching-collocated`` (``python -m hsmc.tune.baselines pendubot
#: switching-collocated``: no candidate converges from every paper state; this one from 50%
#: of the box states, the most).
REF28_LAM = 6.0
REF28_WEIGHTS = dict(q1=100.0, q2=10.0, q3=100.0, q4=10.0, r=1.0)


def ref28_gains(lam: float = REF28_LAM) -> dict:
    """ref. [28]'s gains in Figs. 5-8: the collocated first phase at ``lam``, its weights."""
    return {**collocated_gains(lam), **REF28_WEIGHTS}


#: Classic HSMC's switching function, the one its defaults were tuned with.
CLASSIC_SWITCH = "sat:0.05"

#: The D2 values of Fig. 9.
FIG9_D2 = (0.0, 0.5, 1.0, 2.0)


@dataclass(frozen=True)
class Run:
    """One closed-loop run of an experiment.

    Attributes
    ----------
    label : str
        Legend entry.
    controller : str
        Registered controller name (``hsmc.control.names()``).
    gains : dict
        Gains that differ from the controller's defaults for the system.
    switch : str
        ``"sgn"``, ``"sat:EPS"`` or ``"tanh:EPS"``.
    disturbance : str
        CLI form, e.g. ``"paper-sin:amplitude=0.5"``.
    """

    label: str
    controller: str
    gains: dict = field(default_factory=dict)
    switch: str = "sgn"
    disturbance: str = "none"

    def describe(self) -> dict:
        return {
            "label": self.label,
            "controller": self.controller,
            "gains": dict(self.gains),
            "switch": self.switch,
            "disturbance": self.disturbance,
        }


@dataclass(frozen=True)
class Experiment:
    """The settings behind one or two of the paper's figures.

    Attributes
    ----------
    key : str
        Identifier, e.g. ``"fig5-6"``.
    figures : tuple of str
        The figures it produces, e.g. ``("fig5", "fig6")`` (states, then control).
    title : str
    system : str
    x0 : tuple of 4 floats
        Initial plant state [rad, rad/s, rad, rad/s].
    runs : tuple of Run
    t_final : float
        Horizon [s].
    dt : float
        Plant RK4 step [s].
    control_period : float or None
        Sampled-data period [s] (None: the controller runs every ``dt``).
    layout : {"compare", "sweep"}
        ``compare``: a states figure (x1..x4) and a control figure, the runs overlaid;
        ``sweep``: one figure, a column per disturbance (Fig. 9).
    degrees : bool
        Plot angles in degrees (the quadrotor figures).
    dx1d0 : float or None
        ``x1d'(0) = x6(0)`` (None: ``x2(0)``, no initial tracking error).
    note : str
        Source of the numbers and choices made.
    """

    key: str
    figures: tuple
    title: str
    system: str
    x0: tuple
    runs: tuple
    t_final: float
    dt: float = 1e-4
    control_period: float | None = None
    layout: str = "compare"
    degrees: bool = False
    note: str = ""
    dx1d0: float | None = None

    def shortened(self, t_final: float) -> Experiment:
        """The same experiment over a shorter horizon (tests, ``--quick``)."""
        return replace(self, t_final=min(self.t_final, t_final))

    def describe(self) -> dict:
        return {
            "key": self.key,
            "figures": list(self.figures),
            "title": self.title,
            "system": self.system,
            "x0": list(self.x0),
            "t_final": self.t_final,
            "dt": self.dt,
            "control_period": self.control_period,
            "layout": self.layout,
            "dx1d0": self.dx1d0,
            "runs": [r.describe() for r in self.runs],
            "note": self.note,
        }


def lyapunov_eta(system_name: str, bound: float) -> float:
    """Redesign gain of ref. [28]: the disturbance bound in input units, ``D / |g1(0)|``."""
    from .. import systems

    g1_0 = systems.get(system_name).affine([0.0, 0.0, 0.0, 0.0])[2]
    return bound / abs(g1_0)


def _x0(controller: str, system: str) -> tuple:
    return tuple(DEFAULTS[(controller, system)][1])


T1 = "Theorem 1 (PFL-SMC)"
T2 = "Theorem 2 (SMC-SMC)"
REF28 = "ref. [28] (switching)"


def build() -> tuple[Experiment, ...]:
    """All the paper's experiments, in figure order."""
    sin, varying = f"paper-sin:amplitude={D_SIN:g}", f"paper-varying:amplitude={D_VARYING:g}"
    eta_sin, eta_var = lyapunov_eta("pendubot", D_SIN), lyapunov_eta("pendubot", D_VARYING)
    fig9 = tuple(
        Run(f"D2 = {d2:g}, {name}", "smc-smc", {"D2": d2}, disturbance=dist)
        for name, dist in (("d: 0.5 sin x3", sin), ("d: varying", varying))
        for d2 in FIG9_D2
    )
    quad_x0 = (math.radians(10), 0.0, math.radians(10), 0.0)
    return (
        Experiment(
            "fig3-4",
            ("fig3", "fig4"),
            "Pendubot, nominal: Theorem 1 against Theorem 2",
            "pendubot",
            _x0("pfl-smc", "pendubot"),
            (
                Run(T1, "pfl-smc"),
                # Theorem 2 as a nominal controller: its gains (51), the plant undisturbed
                Run(T2, "smc-smc"),
            ),
            t_final=5.0,
            note="gains (49)-(51), x(0) of Fig. 3; Theorem 2 with its gains (51) on the "
            "nominal plant",
        ),
        Experiment(
            "fig5-6",
            ("fig5", "fig6"),
            "Pendubot, d1 = d2 = 0.5 sin(x3): Theorem 2 against ref. [28] (switch at 3.2 s)",
            "pendubot",
            _x0("smc-smc", "pendubot"),
            (
                Run(T2, "smc-smc", disturbance=sin),
                Run(
                    REF28,
                    "switching",
                    {**ref28_gains(), "t_switch": 3.2, "eta_lyap": eta_sin},
                    disturbance=sin,
                ),
            ),
            t_final=8.0,
            note="gains (51), x(0) of Fig. 5; ref. [28] (collocated PFL of x1, lam = "
            f"{REF28_LAM:g}) switches to LQR at 3.2 s",
        ),
        Experiment(
            "fig7-8",
            ("fig7", "fig8"),
            "Pendubot, varying disturbance: Theorem 2 against ref. [28] (switch at 1.9 s)",
            "pendubot",
            _x0("smc-smc", "pendubot"),
            (
                Run(T2, "smc-smc", {"D1": D_VARYING, "D2": D_VARYING}, disturbance=varying),
                Run(
                    REF28,
                    "switching",
                    {**ref28_gains(), "t_switch": 1.9, "eta_lyap": eta_var},
                    disturbance=varying,
                ),
            ),
            t_final=8.0,
            note="gains (51) with D1 = D2 = 5 (the disturbance's bound); d1 = d2 = "
            "5 sin(2 pi 0.5 t) sin(x3); ref. [28] (collocated PFL of x1, lam = "
            f"{REF28_LAM:g}) switches to LQR at 1.9 s",
        ),
        Experiment(
            "fig9",
            ("fig9",),
            "Pendubot: the effect of D2 under both disturbances",
            "pendubot",
            _x0("smc-smc", "pendubot"),
            fig9,
            t_final=8.0,
            layout="sweep",
            note="gains (51), D2 varied; x(0) of Fig. 5",
        ),
        Experiment(
            "fig11-12",
            ("fig11", "fig12"),
            "Furuta pendulum, d1 = d2 = 0.5 sin(x3): Theorem 2",
            "furuta",
            _x0("smc-smc", "furuta"),
            (Run(T2, "smc-smc", disturbance=sin),),
            t_final=10.0,
            note="gains (54), x(0) (55)",
        ),
        Experiment(
            "fig14-15",
            ("fig14", "fig15"),
            f"Quadrotor stand: Theorem 1, sampled-data at {QUADROTOR_RATE_HZ:g} Hz",
            "quadrotor-stand",
            quad_x0,
            (Run(T1, "pfl-smc"),),
            t_final=10.0,
            control_period=1.0 / QUADROTOR_RATE_HZ,
            degrees=True,
            note="gains and x(0) of Section 5; u1 = u2 = u; r = 0",
        ),
        Experiment(
            "baselines",
            ("baselines-states", "baselines-control"),
            "Not in the paper: every controller of hsmc on Fig. 5's case",
            "pendubot",
            _x0("smc-smc", "pendubot"),
            (
                Run(T2, "smc-smc", disturbance=sin),
                Run(T1, "pfl-smc", disturbance=sin),
                Run("LQR + Lyapunov redesign", "lqr", {"eta_lyap": eta_sin}, disturbance=sin),
                Run(
                    f"ref. [28], switch when V(x) <= {V_SWITCH:g}",
                    "switching",
                    {"t_switch": 0.0, "v_switch": V_SWITCH, "eta_lyap": eta_sin},
                    disturbance=sin,
                ),
                Run(
                    "classic HSMC (Wang et al.)",
                    "classic-hsmc",
                    switch=CLASSIC_SWITCH,
                    disturbance=sin,
                ),
            ),
            t_final=8.0,
            note="d1 = d2 = 0.5 sin(x3), x(0) of Fig. 5; the switching baseline with the "
            "state-based switch at the LQR stage's estimated region of attraction and "
            "the holding first phase (the controller's defaults, a stabilizer itself) "
            "(tune.baselines.roa_level; V(x(0)) = 0.57 is inside it, so it starts in its LQR "
            "phase); classic HSMC with sat:0.05, as tuned; every baseline with the "
            "defaults of the one tuning procedure (docs/benchmark.md)",
        ),
    )


EXPERIMENTS: tuple[Experiment, ...] = build()


def get(key: str) -> Experiment:
    """An experiment by key (``fig3-4``) or by one of its figures (``fig3``)."""
    for e in EXPERIMENTS:
        if key == e.key or key in e.figures:
            return e
    accepted = [e.key for e in EXPERIMENTS] + [f for e in EXPERIMENTS for f in e.figures]
    raise ValueError(f"unknown experiment {key!r}; accepted: {accepted}")


def all_figures(paper_only: bool = False) -> list[str]:
    """Every figure the experiments produce, e.g. ``["fig3", "fig4", ...]`` (with
    ``paper_only``, only the paper's numbered figures)."""
    return [f for e in EXPERIMENTS for f in e.figures if not paper_only or f.startswith("fig")]
