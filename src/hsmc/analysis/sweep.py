"""Sweeps: the batch engine over grids and Monte-Carlo draws of a closed loop's inputs.

A :class:`SweepSpec` names a nominal setup (system, controller, gains, switching function,
disturbance, initial state, step sizes) and the axes that vary:

========================  ==========================================================
axis name                 what varies
========================  ==========================================================
``x1`` .. ``x4``          the initial state
``plant.NAME``            a parameter of the true plant (the controller keeps the
                          nominal value: model mismatch)
``gain.NAME``             a gain of the law (``D2``, ``k``, ``eta``, ...)
``dist.NAME``             a parameter of the disturbance (``amplitude``, ...)
``poles``                 the eigenvalues of A_nominal (Remark 4): each value a triple,
                          placed by ``hsmc.design.place`` into ``alpha, c1, c2``
``switch``                the switching function (``sgn``, ``sat:EPS``, ``tanh:EPS``)
========================  ==========================================================

A grid takes every combination of the axes' values (the last axis fastest); Monte-Carlo
draws ``samples`` cases with each numeric axis uniform in ``[lo, hi]``, from
``numpy.random.default_rng`` seeded by ``(seed, chunk)`` so that any chunk can be made again
alone (a resumed sweep draws the same cases). The cases are cut into chunks of ``chunk``
cases; :func:`chunk_cases` makes one chunk's inputs, :func:`run_chunk` runs it.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from functools import lru_cache

import numpy as np

from ..inputs import seed_value
from ..sim.batch import run_batch
from ..sim.kernel import N_METRICS

STATE = ("x1", "x2", "x3", "x4")
GAINS_OFFSET = 4  # law parameters start after [switch kind, eps, singular_tol, g1_ref]
#: Most values of one grid axis (the spec stores them all, as JSON, with the results).
MAX_AXIS_VALUES = 100_000


#: A sweep without ``--chunk`` has at least this many chunks (so its progress moves as they
#: finish), of at most :data:`MAX_DEFAULT_CHUNK` cases.
MIN_CHUNKS, MAX_DEFAULT_CHUNK = 16, 1000


def default_chunk(n_cases: int) -> int:
    """Cases per chunk of a sweep of ``n_cases`` when none is given: ``n_cases / 16`` rounded
    up, at most 1000 (a function of the sweep alone, so ``--resume`` finds the same chunks)."""
    return max(1, min(MAX_DEFAULT_CHUNK, -(-int(n_cases) // MIN_CHUNKS)))


@dataclass
class SweepSpec:
    """Everything that defines a sweep (JSON-ready; stored with the results).

    Attributes
    ----------
    system, controller : str
        Names for ``hsmc.systems.get`` and ``hsmc.control.get``.
    axes : list of [name, values]
        Grid: ``values`` a list of numbers (or of triples for ``poles``, of strings for
        ``switch``). Monte-Carlo (``samples > 0``): ``[lo, hi]`` of a uniform draw (numeric
        axes only).
    samples : int
        0 for a grid, else the number of Monte-Carlo cases.
    seed : int
        Seed of the draws (unused by a grid, kept in the output all the same).
    params : dict
        Nominal gains and system parameters (as ``hsmc simulate --param``).
    switch : str
        Nominal switching function.
    disturbance : str
        ``NAME`` or ``NAME:k=v,...`` (``hsmc.sim.disturbance.parse``).
    x0 : list of 4 floats, optional
        Nominal initial state (default the paper's for this system and controller).
    t_final, dt, control_period, converge_tol, settle_tol, diverge_bound
        As :func:`hsmc.sim.simulate`; cases stop once converged.
    chunk : int
        Cases per chunk.
    """

    system: str
    controller: str
    axes: list = field(default_factory=list)
    samples: int = 0
    seed: int = 0
    params: dict = field(default_factory=dict)
    switch: str = "sat:0.05"
    disturbance: str = "none"
    x0: list | None = None
    t_final: float = 5.0
    dt: float = 1e-3
    control_period: float | None = None
    converge_tol: float = 1e-3
    settle_tol: float = 1e-2
    diverge_bound: float = 1e2
    chunk: int = 1000

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> SweepSpec:
        return cls(**json.loads(text))

    @property
    def grid_shape(self) -> tuple:
        return tuple(len(v) for _, v in self.axes)

    @property
    def n_cases(self) -> int:
        """Cases of the sweep (exact: a grid too large to index is a ValueError)."""
        from .sizes import count_cases

        return int(self.samples) if self.samples else count_cases(self.grid_shape, "sweep grid")

    @property
    def n_chunks(self) -> int:
        return -(-self.n_cases // self.chunk)

    def chunk_range(self, c: int) -> tuple[int, int]:
        """Case indices ``[start, stop)`` of chunk ``c``."""
        if not 0 <= c < self.n_chunks:
            raise ValueError(f"chunk {c} out of range [0, {self.n_chunks})")
        return c * self.chunk, min(self.n_cases, (c + 1) * self.chunk)


def _fields(rest: str, n: int, what: str) -> list[str]:
    parts = rest.split(":")
    if len(parts) != n:
        raise ValueError(f"{what} has {n} fields separated by ':', got {len(parts)}")
    return parts


def parse_axis(text: str, monte_carlo: bool = False) -> list:
    """CLI axis to ``[name, values]``.

    Grid: ``NAME=LO:HI:N`` (linspace) or ``NAME=V1,V2,...``; ``poles=-7,-8,-9/-4,-5,-6``
    (triples separated by ``/``); ``switch=sgn,sat:0.05``. Monte-Carlo: ``NAME=LO:HI``.
    """
    name, sep, rest = text.partition("=")
    name = name.strip()
    if not sep or not name or not rest:
        raise ValueError(f"axis {text!r} is not NAME=VALUES")
    try:
        if name == "switch":
            if monte_carlo:
                raise ValueError("switch can only be a grid axis")
            return [name, [v.strip() for v in rest.split(",")]]
        if name == "poles":
            if monte_carlo:
                raise ValueError("poles can only be a grid axis")
            return [name, [[float(p) for p in t.split(",")] for t in rest.split("/")]]
        if monte_carlo:
            lo, hi = _fields(rest, 2, "a Monte-Carlo axis's LO:HI")
            return [name, [float(lo), float(hi)]]
        if ":" in rest:
            lo, hi, n = _fields(rest, 3, "a grid range LO:HI:N")
            if not 1 <= int(n) <= MAX_AXIS_VALUES:
                raise ValueError(f"N = {int(n)} must be in [1, {MAX_AXIS_VALUES}]")
            return [name, np.linspace(float(lo), float(hi), int(n)).tolist()]
        return [name, [float(v) for v in rest.split(",")]]
    except ValueError as e:
        form = "NAME=LO:HI" if monte_carlo else "NAME=LO:HI:N or NAME=V1,V2,..."
        raise ValueError(f"axis {text!r}: {e} (expected {form})") from None


@lru_cache(maxsize=16)
def _setup_cached(text: str):
    from ..sim import disturbance as disturbances

    spec = SweepSpec.from_json(text)
    from .. import control, systems

    if spec.controller not in control.names():
        raise ValueError(f"unknown controller {spec.controller!r}; accepted: {control.names()}")
    law = control.REGISTRY[spec.controller]
    accepted = systems.parameter_names(spec.system)  # lumped, then physical ones
    sys_params = {k: v for k, v in spec.params.items() if k in accepted}
    gains = {k: v for k, v in spec.params.items() if k in law.parameters}
    unknown = sorted(set(spec.params) - set(sys_params) - set(gains))
    if unknown:
        raise ValueError(
            f"unknown params {unknown}; accepted: gains {list(law.parameters)}, "
            f"system parameters {accepted}"
        )
    system = systems.get(spec.system, **sys_params)
    ctrl = control.get(spec.controller, system, switch=spec.switch, **gains)
    dist = disturbances.parse(spec.disturbance)
    x0 = control.paper_x0(spec.system, spec.controller) if spec.x0 is None else spec.x0
    _validate(spec, system, ctrl, dist)
    return system, ctrl, dist, np.asarray(x0, dtype=float)


def setup(spec: SweepSpec):
    """``(system, controller, disturbance, x0)`` of a spec, checked (cached per process)."""
    return _setup_cached(spec.to_json())


def _validate(spec, system, ctrl, dist):
    from ..control.switching import Switch
    from ..sim.disturbance import NAMED
    from ..sim.simulate import steps
    from .sizes import MAX_CASES

    if isinstance(spec.chunk, bool) or not (isinstance(spec.chunk, int) and spec.chunk >= 1):
        raise ValueError(f"chunk must be a positive integer, got {spec.chunk!r}")
    if isinstance(spec.samples, bool) or not (
        isinstance(spec.samples, int) and 0 <= spec.samples <= MAX_CASES
    ):
        raise ValueError(
            f"samples must be an integer in [0, {MAX_CASES:.3e}], got {spec.samples!r}"
        )
    seed_value(spec.seed)
    steps(spec.t_final, spec.dt, spec.control_period)  # the step sizes, as simulate checks them
    _ = spec.n_cases  # a grid too large to index is refused here
    if spec.x0 is not None and len(spec.x0) != 4:
        raise ValueError(f"x0 must have 4 entries, got {spec.x0!r}")
    names = [a[0] for a in spec.axes]
    if len(set(names)) != len(names):
        raise ValueError(f"axes repeat a name: {names}")
    if not names:
        raise ValueError("a sweep needs at least one axis")
    for name, values in spec.axes:
        if spec.samples and (len(values) != 2 or not values[0] < values[1]):
            raise ValueError(f"Monte-Carlo axis {name} needs [lo, hi] with lo < hi, got {values}")
        if not spec.samples and len(values) < 1:
            raise ValueError(f"grid axis {name} has no values")
        kind, _, key = name.partition(".")
        if name in STATE and not np.all(np.isfinite(np.asarray(values, dtype=float))):
            raise ValueError(f"axis {name} has non-finite values {values}")
        if name in STATE or name in ("poles", "switch"):
            if name == "switch":
                [Switch.parse(v) for v in values]
            if name == "poles":
                _placements(system, _as_tuples(values))
            continue
        numeric = np.asarray(values, dtype=float)
        if not np.all(np.isfinite(numeric)):
            raise ValueError(f"axis {name} has non-finite values {values}")
        if kind == "plant" and key in system.params:
            continue
        if kind == "gain" and key in ctrl.spec.parameters:
            if ctrl.spec.prepare is not None:
                raise ValueError(
                    f"controller {ctrl.name} derives extra gains from its "
                    "parameters; gain axes are not supported for it"
                )
            low = float(np.min(numeric))
            if key in ctrl.spec.positive and low <= 0:
                raise ValueError(f"axis {name}: gain {key} must be > 0, got {low}")
            if key not in ctrl.spec.positive and key not in ctrl.spec.signed and low < 0:
                raise ValueError(f"axis {name}: gain {key} must be >= 0, got {low}")
            continue
        if (
            kind == "dist"
            and dist.compilable
            and dist.name in NAMED
            and key in NAMED[dist.name].parameters
        ):
            continue
        dist_params = list(NAMED[dist.name].parameters) if dist.name in NAMED else []
        raise ValueError(
            f"unknown axis {name!r}; accepted: {list(STATE)}, poles, switch, "
            f"plant.{{{','.join(system.params)}}}, gain.{{{','.join(ctrl.spec.parameters)}}}, "
            f"dist.{{{','.join(dist_params)}}}"
        )


def _as_tuples(values) -> tuple:
    return tuple(tuple(float(p) for p in poles) for poles in values)


@lru_cache(maxsize=32)
def _placements(system, values: tuple):
    """``(alpha, c1, c2)`` for each pole triple (``hsmc.design.place``, first placement
    with positive gains); cached: every chunk of a sweep asks again."""
    from .. import design

    place = getattr(design, "place", None)
    if place is None:
        raise ValueError("the poles axis needs hsmc.design.place, which is not available")
    out = []
    for poles in values:
        if len(poles) != 3:
            raise ValueError(f"poles must be triples, got {poles}")
        options = [p for p in place(system, list(poles)) if getattr(p, "positive", True)]
        if not options:
            raise ValueError(f"no placement with positive alpha, c1, c2 for poles {poles}")
        out.append((options[0].alpha, options[0].c1, options[0].c2))
    return out


def chunk_values(spec: SweepSpec, c: int) -> dict:
    """Each axis's values for the cases of chunk ``c``: ``name -> array`` of shape (m,)
    ((m, 3) for ``poles``; for ``switch`` the index into the axis's list)."""
    start, stop = spec.chunk_range(c)
    out = {}
    if spec.samples:
        rng = np.random.default_rng([spec.seed, c])
        for name, (lo, hi) in spec.axes:
            out[name] = rng.uniform(lo, hi, stop - start)
        return out
    idx = np.unravel_index(np.arange(start, stop), spec.grid_shape)
    for (name, values), i in zip(spec.axes, idx, strict=True):
        if name == "switch":
            out[name] = i.astype(np.int64)
        else:
            out[name] = np.asarray(values, dtype=float)[i]
    return out


def chunk_cases(spec: SweepSpec, c: int) -> dict:
    """The batch inputs of chunk ``c``: ``x0`` (m, 4), ``plant_params`` (m, n_p), ``gains``
    (m, n_g), ``dp`` (m, n_d), and ``values`` (:func:`chunk_values`)."""
    from ..control.switching import Switch

    system, ctrl, dist, x0 = setup(spec)
    values = chunk_values(spec, c)
    m = len(next(iter(values.values())))
    X0 = np.tile(x0, (m, 1))
    P = np.tile(system.p, (m, 1))
    G = np.tile(ctrl.gains_vector, (m, 1))
    DP = np.tile(dist.dp, (m, 1))
    params = list(ctrl.spec.parameters)
    for name, v in values.items():
        kind, _, key = name.partition(".")
        if name in STATE:
            X0[:, STATE.index(name)] = v
        elif name == "switch":
            sw = [Switch.parse(s) for s in dict(spec.axes)["switch"]]
            G[:, 0] = np.array([s.code for s in sw], dtype=float)[v]
            G[:, 1] = np.array([s.eps for s in sw])[v]
        elif name == "poles":
            abc = np.array(_placements(system, _as_tuples(dict(spec.axes)["poles"])))
            rows = [dict(spec.axes)["poles"].index(list(r)) for r in v.tolist()]
            for j, gname in enumerate(("alpha", "c1", "c2")):
                G[:, GAINS_OFFSET + params.index(gname)] = abc[rows, j]
        elif kind == "plant":
            P[:, list(system.params).index(key)] = v
        elif kind == "gain":
            G[:, GAINS_OFFSET + params.index(key)] = v
        elif kind == "dist":
            from ..sim.disturbance import NAMED

            DP[:, NAMED[dist.name].parameters.index(key)] = v
    return {"x0": X0, "plant_params": P, "gains": G, "dp": DP, "values": values}


#: Per-case outputs of a sweep: name -> (trailing shape, dtype).
OUTPUTS = {
    "status": ((), np.int8),
    "code": ((), np.int8),
    "t_end": ((), np.float64),
    "settling_time": ((), np.float64),
    "final": ((6,), np.float64),
    "metrics": ((N_METRICS,), np.float64),
}


def run_chunk(spec: SweepSpec, c: int, parallel: bool = True) -> dict:
    """Run chunk ``c``; returns the :data:`OUTPUTS` arrays and the axis values."""
    system, ctrl, dist, _ = setup(spec)
    cases = chunk_cases(spec, c)
    res = run_batch(
        system,
        ctrl,
        cases["x0"],
        t_final=spec.t_final,
        dt=spec.dt,
        control_period=spec.control_period,
        disturbance=dist,
        plant_params=cases["plant_params"],
        gains=cases["gains"],
        dp=cases["dp"],
        converge_tol=spec.converge_tol,
        settle_tol=spec.settle_tol,
        diverge_bound=spec.diverge_bound,
        stop_on_converge=True,
        parallel=parallel,
    )
    out = {
        "status": res.status.astype(np.int8),
        "code": res.code.astype(np.int8),
        "t_end": res.t_end,
        "settling_time": res.settling_time,
        "final": res.final,
        "metrics": res.metrics_vector,
    }
    out["values"] = cases["values"]
    return out


def axis_shape(spec: SweepSpec, name: str) -> tuple:
    """Trailing shape of an axis's per-case values."""
    return (3,) if name == "poles" else ()
