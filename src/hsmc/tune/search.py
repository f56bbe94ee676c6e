"""Gains that maximize the region of attraction (or the benchmark's robustness score).

CMA-ES (the ``cma`` package) searches the law's gains in log scale, within bounds, from the
controller's current gains (the paper's design by default). The paper's stability
conditions are constraints: ``A_nominal`` Hurwitz ((10), equivalently Routh-Hurwitz (26)),
and Corollary 1's (45) for a given ``mu2`` (``max_mu2 >= mu2``), all from
:func:`hsmc.design.check`. A candidate that violates them is not simulated; CMA-ES sees a
loss above every feasible one that grows with the violation, so the search is pushed back.

Objectives (maximized, each a fraction in [0, 1]):

- ``roa``: the converged fraction over a fixed, seeded sample of initial states drawn
  uniformly from a 4-D box (:func:`hsmc.analysis.roa.roa_sample`'s draw); a whole CMA-ES
  generation runs as one call of the batch engine (candidates x states);
- ``robustness``: the mean category score of :func:`hsmc.analysis.benchmark.run_benchmark`;
- ``weighted``: ``w roa + (1 - w) robustness``.

The best design is re-measured on a fresh sample (another seed, more states), so the number
reported is not the one the search overfitted. Everything is deterministic given ``seed``.

Under a board (``board=``: a :class:`hsmc.sim.board.BoardRecord`, a preset name or a file)
every candidate runs the board's whole pipeline at its rate (sensors, estimator, delay,
limit, PWM steps, lag: ``run_batch(..., imperfections=...)``), the law told the board's
``u_max`` with its anti-windup (``analysis.benchmark.told``; ``tell_limit=False``: not),
and the estimator's parameter is searched with the gains (:data:`ESTIMATOR_SEARCH`: the
filter's cutoff, Levant's ``L``, the Kalman filter's ``q_torque``, as ``est.NAME``). With
an encoder the state never
settles below the kernel's ``converge_tol``, so a run counts when it ends balanced by the
benchmark's test (:func:`hsmc.analysis.benchmark.success`: not diverged, final angles
within 0.05 rad of an upright, velocities within 0.5 rad/s); the robustness objective is
the benchmark's quick protocol with this board (the candidate's estimator) as its
``board`` category.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np

from .. import control, systems
from ..analysis.benchmark import QUICK, batch, run_benchmark, success, told, untold
from ..analysis.distributed import ADDRESS_SCHEMES, connect
from ..analysis.roa import ROA_DEFAULTS, STATE, roa_sample
from ..control import Controller
from ..design import check, place
from ..inputs import seed_value
from ..sim.batch import run_batch
from ..sim.board import load
from ..sim.kernel import CONVERGED
from ..systems import as_system

#: The ROA box of issue 10: |x1|, |x3| <= 0.6 rad, |x2|, |x4| <= 0.5 rad/s.
DEFAULT_BOX = {"x1": (-0.6, 0.6), "x2": (-0.5, 0.5), "x3": (-0.6, 0.6), "x4": (-0.5, 0.5)}

#: Search bounds of each gain (log scale between them); ``eps`` is the boundary layer of the
#: sat/tanh switching function.
BOUNDS = {
    "alpha": (0.05, 20.0),
    "c1": (0.1, 100.0),
    "c2": (0.1, 100.0),
    "k": (0.01, 100.0),
    "eta": (1e-3, 20.0),
    "k1": (1.0, 5000.0),
    "k2": (0.1, 300.0),
    "c_outer": (0.1, 100.0),
    "k_outer": (0.1, 100.0),
    "eta_outer": (1e-3, 20.0),
    "eps": (1e-3, 1.0),
    # LQR weights Q = diag(q1..q4), R = r (the baseline, tuned with the same effort)
    "q1": (1e-3, 1e4),
    "q2": (1e-3, 1e4),
    "q3": (1e-3, 1e4),
    "q4": (1e-3, 1e4),
    "r": (1e-4, 1e3),
    # speeds of the inner loop's eigenvalues -p1, -p2, -p3 (``inner="poles"``)
    "p1": (0.5, 100.0),
    "p2": (0.5, 100.0),
    "p3": (0.5, 100.0),
}
#: The estimator's parameter searched with a board, per estimator kind (``est.NAME``).
ESTIMATOR_SEARCH = {"filtered": "cutoff_hz", "levant": "L", "kalman": "q_torque"}
#: Search bounds of the estimator's parameters (the cutoff also below 0.45 x the rate).
ESTIMATOR_BOUNDS = {"cutoff_hz": (2.0, 450.0), "L": (1.0, 1e5), "q_torque": (1e-4, 10.0)}
#: The prefix of an estimator's parameter among the searched names.
EST = "est."

#: How the inner loop (alpha, c1, c2) is searched: through the eigenvalues of A_nominal
#: (:func:`hsmc.design.place`: (10) holds by construction) or directly (most candidates
#: near the paper's design then violate (10) and are rejected unsimulated).
INNER = ("poles", "direct")
POLES = ("p1", "p2", "p3")
#: Gains searched by default per controller (D1, D2 are disturbance bounds: kept).
SEARCH = {
    "pfl-smc": ("alpha", "c1", "c2", "k", "eta", "k1", "k2"),
    "smc-smc": ("alpha", "c1", "c2", "k", "eta", "c_outer", "k_outer", "eta_outer"),
    "lqr": ("q1", "q2", "q3", "q4", "r"),
}
#: Laws whose inner loop the paper's conditions (10)/(26)/(45) constrain.
HIERARCHICAL = ("pfl-smc", "smc-smc")
OBJECTIVES = ("roa", "robustness", "weighted")
#: ``scheduler`` value that evaluates in this process (the batch engine's threads).
SERIAL = "serial"
#: ``scheduler`` value for a ``dask.distributed.LocalCluster`` on this machine.
LOCAL = "local"


@dataclass
class TuneResult:
    """What :func:`tune` found.

    Attributes
    ----------
    before, after : Controller
        The starting design and the best feasible design found.
    objective : str
    objective_before, objective_after : float
        On the tuning sample (``after >= before``: the start is a candidate).
    fresh : dict
        The re-measurement on a fresh sample: ``seed``, ``n``, ``before``, ``after`` and,
        for the ROA, their 95% Wilson intervals ``wilson_before``, ``wilson_after``.
    names : tuple of str
        The searched gains (``eps``: the boundary layer).
    history : dict of ndarray
        Per evaluation, in order: ``generation``, ``objective`` (NaN: infeasible, not
        simulated), ``loss`` (what CMA-ES minimized), ``feasible``, and each searched
        gain's value.
    seconds : float
        Wall-clock time of the search and the re-measurement.
    settings : dict
    """

    before: object
    after: object
    objective: str
    objective_before: float
    objective_after: float
    fresh: dict
    names: tuple
    history: dict
    seconds: float
    settings: dict = field(default_factory=dict)
    #: the board the search ran under, with the best estimator (None: no board)
    board: object = None

    @property
    def gains(self) -> dict:
        """The best design's gains: name -> value, the names ``--param`` takes (and the
        boundary layer as ``eps`` when searched)."""
        out = dict(self.after.gains)
        if "eps" in self.names:
            out["eps"] = self.after.switch.eps
        return out

    def to_json(self) -> dict:
        return {
            "system": self.after.model.name,
            "controller": self.after.name,
            "objective": self.objective,
            "gains": self.gains,
            "switch": str(self.after.switch),
            "options": self.after.options,
            "gains_before": {
                **self.before.gains,
                **({"eps": self.before.switch.eps} if "eps" in self.names else {}),
            },
            "objective_before": self.objective_before,
            "objective_after": self.objective_after,
            "fresh_sample": self.fresh,
            "evaluations": int(self.history["objective"].size),
            "feasible_evaluations": int(np.sum(self.history["feasible"])),
            "searched": list(self.names),
            "seconds": self.seconds,
            "settings": self.settings,
            **({"board": self.board.describe()} if self.board is not None else {}),
        }

    def history_dataset(self):
        """The search history as an ``xarray.Dataset`` (dim ``evaluation``)."""
        import json

        import xarray as xr

        h = self.history
        data = {
            "generation": ("evaluation", h["generation"]),
            "objective": (
                "evaluation",
                h["objective"],
                {"meaning": f"{self.objective} objective; NaN: infeasible, not simulated"},
            ),
            "loss": ("evaluation", h["loss"], {"meaning": "minimized by CMA-ES"}),
            "feasible": ("evaluation", h["feasible"].astype(np.int8)),
        }
        for n in h:
            if n not in data:
                data[n] = ("evaluation", h[n])
        attrs = {
            "system": self.after.model.name,
            "controller": self.after.name,
            "objective": self.objective,
            "settings": json.dumps(self.settings),
            "gains_before": json.dumps(self.before.gains),
            "gains_after": json.dumps(self.gains),
        }
        return xr.Dataset(data, coords={"evaluation": np.arange(h["objective"].size)}, attrs=attrs)


def _box_check(box):

    bad = [k for k in box if k not in STATE]
    if bad:
        raise ValueError(f"box coordinates {bad} are not x1..x4")
    for k, (lo, hi) in box.items():
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"box {k}: need finite lo < hi, got {(lo, hi)}")


def constraint_violation(controller, mu2: float | None) -> float:
    """0 for a design satisfying (10)/(26) (and (45) for ``mu2``), else a positive measure
    of how far it is: the largest eigenvalue real part of ``A_nominal`` (+1) and the missing
    margin ``mu2 - max_mu2``."""

    if controller.name not in HIERARCHICAL:
        return 0.0  # e.g. LQR: its closed loop is stable by construction (prepare checks)
    g = controller.gains
    try:
        c = check(controller.model, g["alpha"], g["c1"], g["c2"], mu2=mu2 or 0.0)
    except ValueError:  # the origin on the singular set
        return 10.0
    if not c.hurwitz:
        return 1.0 + max(0.0, float(np.max(c.eigenvalues.real)))
    if mu2 and not c.robust_ok:
        return max(1e-6, (mu2 - (c.max_mu2 or 0.0)) / mu2)
    return 0.0


def converged_fractions(system, controllers, x0, batch_kw) -> np.ndarray:
    """Converged fraction of each controller (one law) over the initial states ``x0``.

    One call of :func:`hsmc.sim.batch.run_batch` for all of them: the cases are
    ``controllers x x0``, each with its own gains vector (switch kind shared).

    Parameters
    ----------
    controllers : list of Controller
        Same law and model.
    x0 : ndarray, shape (n, 4)
    batch_kw : dict
        ``t_final``, ``dt``, ... of ``run_batch``.

    Returns
    -------
    ndarray, shape (len(controllers),)
    """

    if not controllers:
        return np.zeros(0)
    n, m = len(x0), len(controllers)
    X = np.tile(x0, (m, 1))
    G = np.repeat(np.stack([c.gains_vector for c in controllers]), n, axis=0)
    res = run_batch(system, controllers[0], X, gains=G, **batch_kw)
    return (res.status == CONVERGED).reshape(m, n).mean(axis=1)


def _fractions_task(system_name, system_params, law, candidates, x0, batch_kw):
    """A Dask task: rebuild the system and controllers by name, run their states.

    ``candidates`` are ``(options, gains)`` pairs, one per controller: each keeps its own
    options (its switch's boundary layer is searched too)."""

    system = systems.get(system_name, **system_params)
    ctrls = [control.get(law, system, **options, **g) for options, g in candidates]
    return converged_fractions(system, ctrls, x0, batch_kw)


def board_fractions(system, candidates, x0, batch_kw) -> np.ndarray:
    """Balanced fraction of each ``(controller, board)`` candidate over ``x0`` under its
    board's pipeline (module docstring): one ``run_batch`` call per distinct board, its
    candidates' cases together."""

    out = np.zeros(len(candidates))
    groups: dict = {}
    for i, (_, rec) in enumerate(candidates):
        groups.setdefault(rec, []).append(i)
    n = len(x0)
    for rec, idx in groups.items():
        ctrls = [candidates[i][0] for i in idx]
        kw = dict(batch_kw, imperfections=rec.imperfections(), control_period=rec.period)
        X = np.tile(x0, (len(ctrls), 1))
        G = np.repeat(np.stack([c.gains_vector for c in ctrls]), n, axis=0)
        res = batch(system, ctrls[0], X, gains=G, **kw)
        out[idx] = success(system, res).reshape(len(ctrls), n).mean(axis=1)
    return out


def _robustness(system, controllers, seed):
    from dataclasses import replace

    if controllers and isinstance(controllers[0], tuple):  # under a board: one each
        out = []
        for c, rec in controllers:
            # the categories tell the law the limits they know (the board's among them)
            protocol = replace(QUICK, boards=(rec,))
            res = run_benchmark(system, [untold(c)], seed=seed, protocol=protocol)
            out.append(float(res.robustness[res.controllers[0]]))
        return np.array(out)
    res = run_benchmark(system, list(controllers), quick=True, seed=seed)
    rob = res.robustness
    names = list(rob) if isinstance(rob, dict) else None
    if names is None or len(names) != len(controllers):
        raise RuntimeError("run_benchmark returned no robustness score per controller")
    return np.array([float(rob[k]) for k in names])


class _Evaluator:
    """Objective values of a list of candidate controllers (serial or on Dask)."""

    def __init__(self, system, objective, x0, seed, weight, batch_kw, scheduler, n_workers):
        self.system, self.objective, self.x0 = system, objective, x0
        self.seed, self.weight, self.batch_kw = seed, weight, batch_kw
        self.client = self.cluster = None
        if scheduler not in (None, SERIAL):
            self._connect(scheduler, n_workers)

    def _connect(self, scheduler, n_workers):
        import os

        if self.objective != "roa":
            raise ValueError("--scheduler runs the roa objective only (the benchmark is serial)")
        if self.system.name not in systems.names():
            raise ValueError(
                f"a Dask scheduler rebuilds the system by name; {self.system.name!r} is not "
                "a built-in system"
            )
        from dask.distributed import Client, LocalCluster

        if scheduler == LOCAL:
            self.cluster = LocalCluster(
                n_workers=n_workers or os.cpu_count() or 1,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
            )
            self.client = Client(self.cluster)
        elif str(scheduler).startswith(ADDRESS_SCHEMES):
            self.client = connect(scheduler)
        else:
            raise ValueError(f"scheduler {scheduler!r}: give 'serial', 'local' or tcp://HOST:PORT")

    def close(self):
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()

    def roa(self, ctrls) -> np.ndarray:
        if ctrls and isinstance(ctrls[0], tuple):
            return board_fractions(self.system, ctrls, self.x0, self.batch_kw)
        if self.client is None or len(ctrls) < 2:
            return converged_fractions(self.system, ctrls, self.x0, self.batch_kw)
        c0 = ctrls[0]
        workers = max(1, len(self.client.scheduler_info().get("workers", {})))
        parts = np.array_split(np.arange(len(ctrls)), min(workers, len(ctrls)))
        futures = [
            self.client.submit(
                _fractions_task,
                self.system.name,
                dict(self.system.params),
                c0.name,
                [(dict(ctrls[i].options), ctrls[i].gains) for i in idx],
                self.x0,
                self.batch_kw,
                pure=False,
            )
            for idx in parts
            if idx.size
        ]
        return np.concatenate([f.result() for f in futures])

    def __call__(self, ctrls) -> np.ndarray:
        if not ctrls:
            return np.zeros(0)
        if self.objective == "roa":
            return self.roa(ctrls)
        rob = _robustness(self.system, ctrls, self.seed)
        if self.objective == "robustness":
            return rob
        return self.weight * self.roa(ctrls) + (1.0 - self.weight) * rob


def _candidate(base, names, values):
    """A controller with the searched gains set (``eps``: the switch's boundary layer;
    ``p1..p3``: the inner loop placed at ``-p1, -p2, -p3``). ValueError if there is no such
    controller (no positive placement, a singular band too wide for the design)."""

    gains = {n: v for n, v in zip(names, values, strict=True) if n not in ("eps", *POLES)}
    if "p1" in names:
        # 4 digits: exact placement over the rationals stays small (and sympy in its domain)
        poles = [-float(f"{values[names.index(p)]:.4g}") for p in POLES]
        try:
            designs = [d for d in place(base.model, poles) if d.positive]
        except NotImplementedError as e:  # sympy's real roots outside their domain
            raise ValueError(f"placement at {poles} failed: {e}") from None
        if not designs:
            raise ValueError(f"no positive placement at {poles}")
        gains.update(alpha=designs[0].alpha, c1=designs[0].c1, c2=designs[0].c2)
    opts = base.options
    if "eps" in names:  # 6 digits: what the switch's text (and a gains file) keeps
        opts["switch"] = f"{base.switch.kind}:{values[names.index('eps')]:.6g}"
    return Controller(base.spec, base.model, **opts, **{**base.gains, **gains})


def tune(
    system,
    controller,
    *,
    objective: str = "roa",
    budget: int = 200,
    seed: int = 0,
    box: dict | None = None,
    n_samples: int = 300,
    fresh_samples: int = 3000,
    search: tuple | None = None,
    inner: str = "poles",
    mu2: float | None = None,
    weight: float = 0.5,
    sigma0: float = 0.4,
    popsize: int | None = None,
    scheduler: str | None = SERIAL,
    n_workers: int | None = None,
    progress=None,
    board=None,
    tell_limit: bool = True,
    **batch_kw,
) -> TuneResult:
    """Search ``controller``'s gains for the best objective (see the module docstring).

    Parameters
    ----------
    system : MechanicalSystem or str
        Or a built-in system's name (:func:`hsmc.systems.as_system`).
        The plant (nominal: the controller's model is the same system).
    controller : Controller
        The starting design (its law, switch and options are kept; ``u_max``,
        ``anti_windup``, ``singular_policy`` carry into every candidate).
    objective : {"roa", "robustness", "weighted"}
    budget : int
        Evaluations of candidates (the starting design is one more).
    seed : int
        Seed of the tuning sample and of CMA-ES; the fresh sample uses ``seed + 1``.
    box : dict, optional
        ``name -> (lo, hi)`` of the initial states (default :data:`DEFAULT_BOX`).
    n_samples, fresh_samples : int
        States of the tuning sample and of the fresh re-measurement.
    search : tuple of str, optional
        Gains to search (default :data:`SEARCH`, plus ``eps`` for a sat/tanh switch; with
        ``inner="poles"`` alpha, c1, c2 are replaced by the pole speeds p1, p2, p3).
    inner : {"poles", "direct"}
        Search the inner loop through its eigenvalues ``-p1, -p2, -p3`` (placed with
        :func:`hsmc.design.place`, real poles) or alpha, c1, c2 directly.
    mu2 : float, optional
        Require Corollary 1's (45) with this ``mu2`` (default: (10)/(26) only).
    weight : float
        ``w`` of the weighted objective, in [0, 1].
    sigma0 : float
        Initial step of CMA-ES in log10 units of every gain.
    popsize : int, optional
        CMA-ES population (default ``4 + 3 ln(n)``).
    scheduler : str, optional
        ``"serial"`` (default: one batch per generation in this process), ``"local"`` (a
        Dask ``LocalCluster``) or ``"tcp://HOST:PORT"``: a generation's candidates are
        split over the workers.
    progress : callable, optional
        ``progress(n_evaluations_done)``.
    board : BoardRecord or str, optional
        Tune under this board's pipeline (module docstring): the law told its ``u_max``,
        the estimator's parameter (:data:`ESTIMATOR_SEARCH`) searched too (``search``
        may name it as ``est.NAME``); ``control_period`` comes from the board.
    tell_limit : bool
        Under a board: tell the law the board's ``u_max`` with its anti-windup (default,
        as ``simulate --board`` does); False: the board's actuator alone saturates the law
        as given (``hsmc tune --board ... --no-anti-windup``). Without a board: unused.
    **batch_kw
        ``t_final`` (default 5 s), ``dt`` (1e-3 s), ``control_period``, ``disturbance``:
        as :func:`hsmc.analysis.roa.roa_sample`.

    Returns
    -------
    TuneResult
    """
    system = as_system(system)
    import cma

    t_start = time.perf_counter()
    if inner not in INNER:
        raise ValueError(f"unknown inner search {inner!r}; accepted: {list(INNER)}")
    if objective not in OBJECTIVES:
        raise ValueError(f"unknown objective {objective!r}; accepted: {list(OBJECTIVES)}")
    if not (isinstance(budget, int) and budget >= 2):
        raise ValueError(f"budget must be an integer >= 2 evaluations, got {budget!r}")
    seed = seed_value(seed)
    for name, v in (("n_samples", n_samples), ("fresh_samples", fresh_samples)):
        if not (isinstance(v, int) and v >= 1):
            raise ValueError(f"{name} must be a positive integer, got {v!r}")
    if not (0.0 <= weight <= 1.0):
        raise ValueError(f"weight must be in [0, 1], got {weight!r}")
    if mu2 is not None and not (math.isfinite(mu2) and mu2 >= 0):
        raise ValueError(f"mu2 must be a finite number >= 0, got {mu2!r}")
    if not (math.isfinite(sigma0) and sigma0 > 0):
        raise ValueError(f"sigma0 must be > 0, got {sigma0!r}")
    if controller.name not in SEARCH and not search:
        raise ValueError(
            f"no default search for {controller.name}; tuned by default: {list(SEARCH)} "
            "(or name the gains to search)"
        )
    box = dict(DEFAULT_BOX if box is None else box)
    _box_check(box)
    kw = {**ROA_DEFAULTS, **batch_kw}
    rec, est_name, bounds = None, None, dict(BOUNDS)
    if board is not None:
        rec = load(board)
        clash = sorted({"control_period", "imperfections"} & set(batch_kw))
        if clash:
            raise ValueError(
                f"board {rec.name!r} sets the pipeline and the controller rate: give neither "
                f"{' nor '.join(clash)} with it (edit the board instead)"
            )
        if scheduler not in (None, SERIAL):
            raise ValueError("a board's search runs serially (scheduler 'serial')")
        if tell_limit:
            controller = told(controller, rec.u_max)
        field_ = ESTIMATOR_SEARCH.get(rec.estimator.kind)
        if field_ is not None:
            est_name = EST + field_
            lo, hi = ESTIMATOR_BOUNDS[field_]
            if field_ == "cutoff_hz":
                hi = min(hi, 0.45 * rec.rate_hz)
            bounds[est_name] = (lo, hi)
    smooth = controller.switch.kind != "sgn"
    default = SEARCH.get(controller.name, ())
    names = tuple(search) if search else default + (("eps",) if smooth else ())
    if est_name is not None and not search:
        names += (est_name,)
    bad_est = [n for n in names if n.startswith(EST) and n != est_name]
    if bad_est:
        raise ValueError(
            f"cannot search {bad_est}: "
            + (
                f"the board's estimator ({rec.estimator.kind}) has {est_name}"
                if est_name
                else "no board, or its estimator has no parameter to search"
            )
        )
    if inner == "poles" and {"alpha", "c1", "c2"} & set(names):
        names = POLES + tuple(n for n in names if n not in ("alpha", "c1", "c2"))
    unknown = [
        n for n in names if n not in controller.gains and n not in ("eps", *POLES) and n != est_name
    ]
    if unknown:
        raise ValueError(
            f"cannot search {unknown} of {controller.name}; accepted: "
            f"{[k for k in controller.gains if k in BOUNDS] + (['eps'] if smooth else [])}"
        )
    if "eps" in names and not smooth:
        raise ValueError("eps is the boundary layer of sat/tanh; the switch is sgn")
    missing = [n for n in names if n not in bounds]
    if missing:
        raise ValueError(f"no search bounds for {missing}; searchable: {sorted(bounds)}")

    if inner == "poles" and "p1" in names:
        g = controller.gains
        eig = check(controller.model, g["alpha"], g["c1"], g["c2"]).eigenvalues
        if np.any(np.abs(eig.imag) > 1e-9) or np.any(eig.real >= 0):
            raise ValueError(
                f"the starting design's eigenvalues {np.round(eig, 4).tolist()} are not "
                "negative reals: search it with inner='direct'"
            )
        speeds = dict(zip(POLES, sorted(-eig.real), strict=True))

    def current(n):
        if n in POLES:
            return speeds[n]
        if n == est_name:
            return getattr(rec.estimator, n[len(EST) :])
        return controller.switch.eps if n == "eps" else controller.gains[n]

    start_values = []
    for n in names:
        lo, hi = bounds[n]
        v = current(n)
        if not lo <= v <= hi:
            raise ValueError(f"starting {n} = {v:g} is outside the search bounds [{lo}, {hi}]")
        start_values.append(v)
    lo_b = [math.log10(bounds[n][0]) for n in names]
    hi_b = [math.log10(bounds[n][1]) for n in names]
    law_names = tuple(n for n in names if n != est_name)

    def make(values):
        """The candidate: a controller, or under a board (controller, board)."""
        vals = dict(zip(names, values, strict=True))
        ctrl = _candidate(controller, law_names, [vals[n] for n in law_names])
        if rec is None:
            return ctrl
        if est_name not in vals:  # no parameter to search, or not asked for
            return ctrl, rec
        from dataclasses import replace

        # 6 digits, as eps: what the board's file keeps
        est = replace(rec.estimator, **{est_name[len(EST) :]: float(f"{vals[est_name]:.6g}")})
        return ctrl, replace(rec, estimator=est)

    def law_of(cand):
        return cand[0] if isinstance(cand, tuple) else cand

    if constraint_violation(controller, mu2) > 0:
        raise ValueError(
            f"the starting design of {controller.name} violates the conditions "
            f"((10)/(26){', (45) for mu2 = ' + format(mu2, 'g') if mu2 else ''}); "
            "start from a design that satisfies them"
        )
    if rec is None:
        # the tuning sample: roa_sample's seeded draw, which also scores the starting design
        before_sample = roa_sample(system, controller, box, n_samples, seed, **kw)
        x0 = before_sample["x0"]
    else:
        x0 = _draw(box, n_samples, seed)
    start = controller if rec is None else (controller, rec)
    evaluator = _Evaluator(system, objective, x0, seed, weight, kw, scheduler, n_workers)
    derived = tuple(n for n in ("alpha", "c1", "c2") if n not in names and n in controller.gains)
    hist = {k: [] for k in ("generation", "objective", "loss", "feasible", *names, *derived)}

    def record(gen, values, obj, loss, ctrl):
        hist["generation"].append(gen)
        hist["objective"].append(obj)
        hist["loss"].append(loss)
        hist["feasible"].append(not math.isnan(obj))
        for n, v in zip(names, values, strict=True):
            hist[n].append(v)
        for n in derived:
            hist[n].append(math.nan if ctrl is None else law_of(ctrl).gains[n])

    try:
        obj_before = (
            before_sample["converged_fraction"]
            if objective == "roa" and rec is None
            else float(evaluator([start])[0])
        )
        record(0, start_values, obj_before, -obj_before, start)
        best_ctrl, best_obj = start, obj_before
        opts = {
            "bounds": [lo_b, hi_b],
            "seed": int(seed) + 1,  # cma's seed 0 would mean "from the clock"
            "maxfevals": budget,
            "verbose": -9,
            "verb_log": 0,
            "verb_disp": 0,
            "tolx": 1e-4,
            "tolfun": 0.0,
            "tolflatfitness": 10**6,
        }
        if popsize:
            opts["popsize"] = int(popsize)
        es = cma.CMAEvolutionStrategy([math.log10(v) for v in start_values], sigma0, opts)
        done, gen = 0, 0
        while done < budget and not es.stop():
            gen += 1
            zs = es.ask()
            zs = zs[: budget - done]
            values = [[10.0 ** float(z) for z in zz] for zz in zs]
            losses = [0.0] * len(zs)
            objs = [math.nan] * len(zs)
            cands = [None] * len(zs)
            feasible = []
            for i, vals in enumerate(values):
                try:
                    cand = make(vals)
                    viol = constraint_violation(law_of(cand), mu2)
                except ValueError:  # e.g. a singular band wider than |d(0)|
                    cand, viol = None, 10.0
                cands[i] = cand
                if viol > 0:
                    losses[i] = 1.0 + viol
                else:
                    feasible.append((i, cand))
            scores = evaluator([c for _, c in feasible])
            for (i, cand), sc in zip(feasible, scores, strict=True):
                objs[i], losses[i] = float(sc), -float(sc)
                if sc > best_obj:
                    best_ctrl, best_obj = cand, float(sc)
            for vals, obj, loss, cand in zip(values, objs, losses, cands, strict=True):
                record(gen, vals, obj, loss, cand)
            if len(zs) == es.popsize:  # a generation cut short by the budget is not told
                es.tell(zs, losses)
            done += len(zs)
            if progress is not None:
                progress(done)
    finally:
        evaluator.close()

    fresh_seed = int(seed) + 1
    if objective == "roa" and rec is not None:
        from ..analysis.stats import wilson_interval

        fx0 = _draw(box, fresh_samples, fresh_seed)
        fb, fa = board_fractions(system, [start, best_ctrl], fx0, kw)
        k_b, k_a = round(fb * fresh_samples), round(fa * fresh_samples)
        fresh = {
            "seed": fresh_seed,
            "n": fresh_samples,
            "before": float(fb),
            "after": float(fa),
            "wilson_before": list(wilson_interval(k_b, fresh_samples)),
            "wilson_after": list(wilson_interval(k_a, fresh_samples)),
        }
    elif objective == "roa":
        fb = roa_sample(system, controller, box, fresh_samples, fresh_seed, **kw)
        fa = roa_sample(system, best_ctrl, box, fresh_samples, fresh_seed, **kw)
        fresh = {
            "seed": fresh_seed,
            "n": fresh_samples,
            "before": fb["converged_fraction"],
            "after": fa["converged_fraction"],
            "wilson_before": list(fb["wilson"]),
            "wilson_after": list(fa["wilson"]),
        }
    else:
        fresh_eval = _Evaluator(system, objective, None, fresh_seed, weight, kw, None, None)
        if objective == "weighted":
            fx0 = roa_sample(system, controller, box, fresh_samples, fresh_seed, **kw)["x0"]
            fresh_eval.x0 = fx0
        fb, fa = fresh_eval([start, best_ctrl])
        fresh = {"seed": fresh_seed, "n": fresh_samples, "before": float(fb), "after": float(fa)}
    history = {k: np.asarray(v, dtype=bool if k == "feasible" else float) for k, v in hist.items()}
    history["generation"] = history["generation"].astype(np.int64)
    settings = {
        "objective": objective,
        "budget": budget,
        "seed": int(seed),
        "box": {k: list(v) for k, v in box.items()},
        "n_samples": n_samples,
        "fresh_samples": fresh_samples,
        "mu2": mu2,
        "inner": inner,
        "weight": weight if objective == "weighted" else None,
        "sigma0": sigma0,
        "popsize": es.popsize,
        "bounds": {n: list(bounds[n]) for n in names},
        "board": None if rec is None else rec.name,
        **{k: v for k, v in kw.items() if isinstance(v, int | float | str)},
    }
    best_board = best_ctrl[1] if isinstance(best_ctrl, tuple) else None
    return TuneResult(
        before=controller,
        after=law_of(best_ctrl),
        objective=objective,
        objective_before=float(obj_before),
        objective_after=float(best_obj),
        fresh=fresh,
        names=names,
        history=history,
        seconds=time.perf_counter() - t_start,
        settings=settings,
        board=best_board,
    )


def _draw(box: dict, n: int, seed: int) -> np.ndarray:
    """The initial states of :func:`hsmc.analysis.roa.roa_sample` for ``box``, ``n`` and
    ``seed`` (the same draws, coordinate by coordinate), without running them."""

    rng = np.random.default_rng(seed)
    x0 = np.zeros((n, 4))
    for i, name in enumerate(STATE):
        if name in box:
            x0[:, i] = rng.uniform(*box[name], n)
    return x0
