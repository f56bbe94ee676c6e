"""The batch engine: many closed-loop runs in one compiled, parallel call.

Each case runs the very closed loop of :func:`hsmc.sim.compose.build` (``loop``, with
recording off) that :func:`hsmc.sim.simulate` runs: the same floating-point operations, so a
case's final state, status and metrics equal ``simulate(..., stop_on_converge=True)`` from the
same inputs (tests check 1e-12; in practice they agree bit for bit). Only the time series are
not recorded.

Every case may differ in its initial state (6), true plant parameters, the controller's model
parameters, gains vector (so switching function, D2, alpha, c1, c2...) and disturbance
parameters: each is given as one row (shared) or ``n_cases`` rows.

Cases are spread over numba's threads with ``prange`` in an interleaved order, so that blocks
of cases that stop early (singular, diverged) do not leave one thread idle; a block of fewer
than :data:`PRANGE_MIN` cases runs in Python threads instead, a call of the compiled
``loop`` a case (:func:`one_at_a_time`: nothing to compile beyond ``simulate``'s own loop;
the cases' numbers are the same).
"""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from functools import lru_cache

import numpy as np

from ..systems import as_system
from . import disturbance as disturbances
from . import kernel_cache
from .closed_loop import LANES
from .compose import build, build_lanes, over_loop
from .imperfections import Imperfections
from .kernel import (
    CONVERGED,
    DIVERGED,
    FINISHED,
    N_HW,
    N_METRICS,
    SINGULAR,
    STATUS_NAMES,
    TWO_PI,
    Params,
    neutral_board,
    new_metrics,
    settings,
)
from .simulate import _flag, _positive, check_pieces, revolute_of, steps
from .trajectory import metric_values

#: Cases per compiled call: progress is reported between calls, memory stays bounded.
DEFAULT_BLOCK = 8192
#: Lanes run when the cases form groups of at least this many on average.
MIN_GROUP = 16
#: Cases of a block from which the one-case-at-a-time path takes numba's threads
#: (``closed_loop.run_batch``, ``prange``); fewer run in Python threads, one ``loop`` call a
#: case (:func:`one_at_a_time`): numba's parallel kernel of a module of every built-in law
#: costs 18-24 s of CPU to compile (measured), more than such a block takes, and ``loop``
#: is the one ``simulate`` compiles anyway.
PRANGE_MIN = 512
#: ``Board`` fields (quantum, quantum3, estimator, delay, u_step, tau, torque_std) of the
#: ideal pipeline (and no noise, no bias).
NEUTRAL_PIPELINE = (0.0, 0.0, 0, 0, 0.0, 0.0, 0.0)
#: Bytes a batch holds per case: inputs (x0, its block copy) and outputs (status, code,
#: samples, final state, metrics, actuator counts), parameter rows excluded.
CASE_BYTES = 8 * (6 + 6 + 3 + 6 + N_METRICS + N_HW)
#: Default limit of a batch's memory [bytes] (``max_bytes`` of :func:`run_batch`).
MAX_BATCH_BYTES = 4 * 2**30


def batch_bytes(n_cases: int, row_widths=()) -> int:
    """Bytes :func:`run_batch` allocates for ``n_cases`` cases (plus per-case parameter rows
    of the given widths): what :func:`check_batch_size` compares with the limit."""
    return int(n_cases) * (CASE_BYTES + 8 * 2 * int(sum(row_widths)))


def check_batch_size(n_cases, max_bytes=MAX_BATCH_BYTES, row_widths=()) -> int:
    """``n_cases`` as an int, or a ValueError naming the bytes it would take when over
    ``max_bytes`` (call before building the inputs: a ROA grid, a sweep's samples)."""
    if isinstance(n_cases, bool) or not isinstance(n_cases, int | np.integer | float):
        raise ValueError(f"the number of cases must be a whole number, got {n_cases!r}")
    if not (np.isfinite(n_cases) and n_cases == int(n_cases) and n_cases >= 1):
        raise ValueError(f"the number of cases must be a whole number >= 1, got {n_cases!r}")
    n = int(n_cases)
    need = batch_bytes(n, row_widths)
    if need > max_bytes:
        raise ValueError(
            f"a batch of {n:,} cases needs {need:,} bytes ({need / 2**30:.3g} GiB), over the "
            f"limit of {int(max_bytes):,} bytes; run fewer cases at a time (a sweep streams "
            "them in chunks) or raise max_bytes"
        )
    return n


@lru_cache(maxsize=64)
def build_batch(affine, law, advance, disturbance, jit: bool = True, parallel: bool = True):
    """A batch runner over the pieces of ``compose.build(affine, law, advance, disturbance,
    jit)`` (compiled once per combination, cached for the process).

    Parameters
    ----------
    affine, law, advance, disturbance, jit
        As :func:`hsmc.sim.compose.build`.
    parallel : bool
        Spread cases over numba's threads (compiled only).

    Returns
    -------
    callable
        ``run_batch(X0, first, run, P_plant, P_model, G, DP, board, status, code, n_rec,
        final, seen, M, H)``: ``X0`` (n, 6), ``first`` the case index of row 0 (the noise
        streams), ``run`` a ``kernel.Settings``, parameter rows (n, n_p), (n, n_p),
        (n, n_g), (n, n_d), ``board`` a ``kernel.Board`` (shared); outputs status, code,
        n_rec (n,) int64, final (n, 6), seen (n, 4), M (n, N_METRICS) (initialized with
        ``kernel.new_metrics``), H (n, N_HW) actuator counts (zeros).
    """
    kernels = build(affine, law, advance, disturbance, jit)
    return kernels.run_batch if parallel else one_at_a_time(kernels)


def one_at_a_time(kernels):
    """``run_batch``'s cases one after another in this thread, as the template's own
    ``_cases`` run as Python over the compiled ``loop`` of ``kernels`` (a
    :func:`hsmc.sim.compose.build` namespace): no batch kernel to compile, the ``loop`` that
    ``simulate`` runs (one compilation for both), and microseconds of Python a case
    (numba's dispatch), beside the milliseconds of a case's run. Returns a callable with
    ``run_batch``'s arguments (:func:`build_batch`); without the GIL while a case runs."""
    cases = getattr(kernels._cases, "py_func", kernels._cases)
    skipped = getattr(kernels.no_record, "py_func", kernels.no_record)()

    def run_one_at_a_time(X0, first, run, P_plant, P_model, G, DP, board, status, code, n_rec,
                          final, seen, M, H):  # fmt: skip
        cases(0, 1, X0, first, run, P_plant, P_model, G, DP, board, status, code, n_rec, final,
              seen, M, H, skipped)  # fmt: skip

    return run_one_at_a_time


@dataclass
class BatchResult:
    """Outcome of every case of a batch (time series are not kept).

    Attributes
    ----------
    status : ndarray of int64, shape (n,)
        ``kernel.FINISHED``, ``CONVERGED``, ``DIVERGED`` or ``SINGULAR`` per case.
    code : ndarray of int64, shape (n,)
        The law's singular code (0, or 1: ``|g1|`` small, 2: ``|alpha g2/g1 + 1|`` small).
    n_samples : ndarray of int64, shape (n,)
        Samples the run visited (``t_end = (n_samples - 1) control_period``).
    final : ndarray, shape (n, 6)
        State ``[x1..x6]`` at the last sample.
    metrics_vector : ndarray, shape (n, N_METRICS)
        Online metrics, layout ``kernel.M_*`` (as ``Trajectory.metrics_vector``; the
        named values: :meth:`metrics`).
    control_period : float
        Sample period [s].
    info : dict
    actuator : ndarray, shape (n, N_HW)
        Saturated samples, applied samples, peak ``|u_command|`` per case.
    """

    status: np.ndarray
    code: np.ndarray
    n_samples: np.ndarray
    final: np.ndarray
    metrics_vector: np.ndarray
    control_period: float
    info: dict = field(default_factory=dict)
    actuator: np.ndarray | None = None

    def __len__(self) -> int:
        return self.status.shape[0]

    @property
    def t_end(self) -> np.ndarray:
        """Time of the last sample [s], shape (n,) (as ``Trajectory.t_event``)."""
        return (self.n_samples - 1) * self.control_period

    def metrics(self) -> dict:
        """The metrics of every case, as :meth:`Trajectory.metrics` (the same function:
        :func:`hsmc.sim.trajectory.metric_values`), each an array of shape (n,) (``iae``,
        ``ise``: (n, 4)); NaN where a single run says None."""
        return metric_values(self.metrics_vector, self.t_end, self.control_period, self.t_end)

    @property
    def settling_time(self) -> np.ndarray:
        """Settling time per case [s], shape (n,), as ``Trajectory.settling_time`` (on the
        coordinates x1, x3 and their band); NaN where the single path says None."""
        return self.metrics()["settling_time"]

    @property
    def chattering_amplitude(self) -> np.ndarray:
        """The largest ``|x2|, |x4|`` after the settling time per case; NaN if not settled."""
        return self.metrics()["chattering_amplitude"]

    @property
    def equilibrium(self) -> np.ndarray:
        """``(k1, k3)`` per case, shape (n, 2) int: the final state is nearest the
        equilibrium ``x1 = 2 pi k1, x3 = 2 pi k3`` (0 for a coordinate not revolute)."""
        rev = self.info.get("revolute", (True, True))
        k = np.rint(self.final[:, [0, 2]] / TWO_PI)
        k = np.where(np.isfinite(k), k, 0).astype(np.int64)
        return k * np.array([bool(rev[0]), bool(rev[1])], dtype=np.int64)

    def status_names(self) -> np.ndarray:
        return np.array([STATUS_NAMES[int(s)] for s in self.status])

    def counts(self) -> dict:
        """Number of cases per status name."""
        return {name: int(np.sum(self.status == code)) for code, name in STATUS_NAMES.items()}


def _c_rows(rows):
    """``rows`` as a writable C-contiguous array (itself when it is one, else a copy): a
    shared row (copied from its broadcast) and per-case rows (a view of the caller's array)
    are then one type to numba, and the type ``simulate`` gives ``loop``: one compilation of
    each entry point (``hsmc benchmark`` compiled every law twice), and the small blocks run
    ``simulate``'s own ``loop`` (:func:`one_at_a_time`). The kernels never write them."""
    return np.require(rows, requirements=["C", "W"])


def _rows(value, n, width, what):
    """``value`` as an (n, width) float array (one row is shared by all cases)."""
    arr = np.asarray(value, dtype=float)
    if arr.ndim == 1:
        arr = arr[None, :]
    if arr.ndim != 2 or arr.shape[1] != width or arr.shape[0] not in (1, n):
        raise ValueError(
            f"{what} must have shape ({width},) or ({n}, {width}), got {np.shape(value)}"
        )
    if not np.all(np.isfinite(arr)):
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise ValueError(
            f"{what} must be finite, row {bad[0]} column {bad[1]} is {arr[tuple(bad)]}"
        )
    return np.broadcast_to(arr, (n, width))


def _mapped_rows(rows, fn):
    """``fn`` of (n, k) rows as (n, k') rows: a shared row (a broadcast) mapped once and
    still one shared row."""
    out = fn(rows[:1] if rows.strides[0] == 0 else rows)
    return np.broadcast_to(out, (rows.shape[0], out.shape[1]))


def augmented(x0) -> np.ndarray:
    """Initial states (n, 4) or (n, 6) as (n, 6): ``x5(0) = x1(0)``, ``x6(0) = x2(0)`` by
    default (no initial tracking error, as :func:`hsmc.sim.simulate.augmented_x0`)."""
    x0 = np.atleast_2d(np.asarray(x0, dtype=float))
    if x0.ndim != 2 or x0.shape[1] not in (4, 6):
        raise ValueError(f"x0 must have shape (n, 4) or (n, 6), got {x0.shape}")
    if x0.shape[1] == 4:
        x0 = np.concatenate([x0, x0[:, :2]], axis=1)
    return x0


def run_batch(
    system,
    controller,
    x0,
    *,
    t_final: float = 10.0,
    dt: float = 1e-4,
    control_period: float | None = None,
    disturbance=None,
    plant_params=None,
    model_params=None,
    gains=None,
    dp=None,
    converge_tol: float = 1e-3,
    settle_tol: float = 1e-2,
    diverge_bound: float = 1e2,
    stop_on_converge: bool = True,
    parallel: bool = True,
    jit: bool | None = None,
    block: int = DEFAULT_BLOCK,
    progress=None,
    imperfections: Imperfections | None = None,
    max_bytes: int = MAX_BATCH_BYTES,
    vector: bool | None = None,
) -> BatchResult:
    """Run many closed loops of ``system`` under ``controller`` at once.

    Parameters
    ----------
    system : MechanicalSystem or str
        Or a built-in system's name (:func:`hsmc.systems.as_system`).
        The plant (its parameter vector unless ``plant_params`` is given).
    controller : Controller
        Law and defaults for the model parameters and the gains vector.
    x0 : array_like, shape (n, 4) or (n, 6)
        Initial states ``[x1..x4]`` (then ``x5 = x1, x6 = x2``) or ``[x1..x6]``.
    t_final, dt, control_period, converge_tol, settle_tol, diverge_bound
        As :func:`hsmc.sim.simulate`.
    disturbance : str, Disturbance, optional
        As :func:`hsmc.sim.simulate`; its parameter vector unless ``dp`` is given.
    plant_params, model_params : array_like, shape (n_p,) or (n, n_p), optional
        True plant parameter vectors (mismatch) and the controller's model's (default
        ``system.p`` and ``controller.model.p``).
    gains : array_like, shape (n_g,) or (n, n_g), optional
        Gains vectors in the layout of ``controller.gains_vector`` (the default).
    dp : array_like, shape (n_d,) or (n, n_d), optional
        Disturbance parameter vectors.
    stop_on_converge : bool
        Stop a case as soon as it has converged (default True; diverged and singular cases
        always stop).
    parallel : bool
        Use numba's threads.
    jit : bool, optional
        Compiled (default, unless the disturbance is a Python callable) or plain Python.
    block : int
        Cases per compiled call.
    progress : callable, optional
        ``progress(n_done)`` called after each block.
    imperfections : Imperfections, optional
        The board's pipeline (:mod:`hsmc.sim.imperfections`), shared by all cases; case
        ``i`` draws its noise from the stream ``(imperfections.seed, i)`` inside the kernel,
        so a case does not depend on the block size, the threads or the other cases, and
        case 0 equals ``simulate(..., imperfections=imperfections)``.
    max_bytes : int
        Refuse (ValueError naming the bytes) a batch whose arrays would exceed this, before
        allocating them. Default 4 GiB.
    vector : bool, optional
        Run cases in lanes (``closed_loop.run_lanes``: cases innermost, vectorized), each
        group of cases sharing their parameter rows at once; the same numbers as the
        one-case-at-a-time loop. Default: when compiled, the board has no pipeline but an
        actuator limit, and the cases fall in few groups. False: one case at a time.

    Returns
    -------
    BatchResult
    """
    system = as_system(system)
    check_pieces(controller, jit)
    for name, value in (
        ("converge_tol", converge_tol),
        ("settle_tol", settle_tol),
        ("diverge_bound", diverge_bound),
    ):
        _positive(name, value)
    if not (isinstance(block, int) and block >= 1):
        raise ValueError(f"block must be a positive integer, got {block!r}")
    if imperfections is not None and not isinstance(imperfections, Imperfections):
        raise ValueError(
            f"imperfections must be an Imperfections, got {type(imperfections).__name__}"
        )
    n_sub, n_samples, period = steps(t_final, dt, control_period)
    stop_on_converge = _flag("stop_on_converge", stop_on_converge)
    X0 = augmented(x0)
    if not np.all(np.isfinite(X0)):
        raise ValueError(f"x0 must be finite, row {np.argwhere(~np.isfinite(X0))[0][0]} is not")
    n = X0.shape[0]
    dist = disturbances.make(disturbance)
    model_p, gv = controller.model.p, controller.gains_vector
    per_case = [
        np.shape(v)[-1] if np.ndim(v) == 2 and np.shape(v)[0] > 1 else 0
        for v in (plant_params, model_params, gains, dp)
    ]
    check_batch_size(n, max_bytes, per_case)
    P_plant = _rows(
        system.p if plant_params is None else plant_params, n, system.p.size, "plant_params"
    )
    P_model = _rows(
        model_p if model_params is None else model_params, n, model_p.size, "model_params"
    )
    pieces = (system.affine_kernel, controller.spec.law, controller.spec.advance, dist.piece)
    G = _rows(gv if gains is None else gains, n, gv.size, "gains")
    # with the law's mark among the built-in laws (kernel_cache.kernel_gains)
    G = _mapped_rows(G, lambda g: kernel_cache.kernel_gains(*pieces[1:3], g))
    DP = _rows(dist.dp if dp is None else dp, n, dist.dp.size, "dp")
    # the rows the one built-in piece reads (kind first)
    DP = _mapped_rows(DP, dist.kernel_dp)
    use_jit = dist.compilable if jit is None else jit
    if use_jit and not dist.compilable:
        raise ValueError("a Python-callable disturbance runs on the plain path only (jit=False)")
    revolute = revolute_of(system)
    run = settings(
        dt, n_sub, n_samples, converge_tol, diverge_bound, settle_tol, stop_on_converge, revolute
    )
    board = (
        neutral_board() if imperfections is None else imperfections.board(period, controller.model)
    )

    status = np.empty(n, dtype=np.int64)
    code = np.empty(n, dtype=np.int64)
    n_rec = np.empty(n, dtype=np.int64)
    final = np.empty((n, 6))
    seen = np.empty((n, 4))
    M = new_metrics(n)
    H = np.zeros((n, N_HW))
    groups = None
    # not chosen for the pulses: the lanes take the vector as a tuple, a type per pulse count
    # and so a compilation per count (hsmc benchmark: 25 entry points against 15); one case
    # at a time takes any width in one
    if vector or (vector is None and dist.kind != disturbances.KINDS.index("pulses")):
        groups = _lane_groups(
            (plant_params, model_params, gains, dp), (P_plant, P_model, G, DP), n, use_jit,
            board,
        )  # fmt: skip
        if vector and groups is None:
            raise ValueError(
                "vector=True needs the compiled path and a board with no pipeline but u_max "
                "(no noise, bias, quantization, estimator, delay, command steps, lag or "
                "torque noise)"
            )
    if groups is not None:
        kernels = build_lanes(*pieces)
        if kernels.run_batch_lanes in _NO_LANES:
            groups = None
    if groups is not None:
        threads = _threads() if parallel else 1
        done = 0
        for g, idx in enumerate(groups):
            j = idx[0]
            par = Params(*(tuple(float(v) for v in A[j]) for A in (P_plant, P_model, G, DP)))
            for a in range(0, idx.size, block):
                rows = idx[a : a + block]
                try:
                    fin, st, cd, nr, Hb = _run_lanes(
                        kernels.run_batch_lanes, X0[rows], run, par, board.u_max, M, rows,
                        threads,
                    )  # fmt: skip
                except _typing_error():
                    # a piece that needs its vectors as arrays (e.g. reads dp.shape): one
                    # case at a time, for this process
                    if g or a or vector:
                        raise
                    _NO_LANES.add(kernels.run_batch_lanes)
                    groups = None
                    break
                status[rows], code[rows], n_rec[rows] = st, cd, nr
                final[rows], H[rows] = fin, Hb
                seen[rows] = fin[:, :4]  # no measurement pipeline: the law saw the state
                done += rows.size
                if progress is not None:
                    progress(done)
            if groups is None:
                break
    if groups is None:
        threads = _threads() if parallel and use_jit else 1
        # the ahead-of-time library's loop where every block runs one case at a time and
        # it is there or shipped (the same numbers; nothing for numba to compile or load)
        wide = threads > 1 and any(min(n, a + block) - a >= PRANGE_MIN
                                   for a in range(0, n, block))  # fmt: skip
        library = kernel_cache.load_loop(*pieces, by_numba=False) if use_jit and not wide else None
        kernels = build(*pieces, use_jit) if library is None else over_loop(library)
    for a in range(0, n, block) if groups is None else ():
        b = min(n, a + block)
        # numba's threads for a large block; a small one in Python threads, a loop call a
        # case: no parallel kernel to compile (PRANGE_MIN)
        pool = threads > 1 and b - a < PRANGE_MIN
        runner = kernels.run_batch if threads > 1 and not pool else one_at_a_time(kernels)
        step = -(-(b - a) // threads) if pool else b - a
        calls = []
        for c in range(a, b, step):
            e = min(b, c + step)
            outs = (A[c:e] for A in (status, code, n_rec, final, seen, M, H))
            calls.append((runner, (*_block(c, e, X0, run, P_plant, P_model, G, DP, board), *outs)))
        _in_threads(calls, threads)
        if progress is not None:
            progress(b)
    if kernels.jit:  # the module that ran
        kernel_cache.seal(kernels.module)
    info = {
        "system": system.name,
        "controller": controller.name,
        "dt": dt,
        "control_period": period,
        "t_final": float(t_final),
        "switch": str(controller.switch),
        "disturbance": dist.name,
        "converge_tol": converge_tol,
        "settle_tol": settle_tol,
        "diverge_bound": diverge_bound,
        "stop_on_converge": bool(stop_on_converge),
        "revolute": revolute,
    }
    if imperfections is not None:
        info["imperfections"] = imperfections.describe()
    info["vector"] = groups is not None
    return BatchResult(status, code, n_rec, final, M, period, info, H)


#: Lanes kernels whose pieces did not compile with tuples (this process).
_NO_LANES: set = set()


def _typing_error():
    from numba.core.errors import TypingError

    return TypingError


def _block(a, b, X0, run, P_plant, P_model, G, DP, board) -> tuple:
    """The inputs of rows ``a:b`` for ``run_batch`` / :func:`one_at_a_time`: C-contiguous
    (n, k) arrays of one type whatever the caller gave (:func:`_c_rows`)."""
    rows = (_c_rows(A[a:b]) for A in (P_plant, P_model, G, DP))
    return (np.ascontiguousarray(X0[a:b]), a, run, *rows, board)


def _in_threads(calls, threads: int) -> None:
    """``fn(*args)`` for each of ``calls``, over ``threads`` Python threads when there are
    more calls than one (the kernels run without the GIL)."""
    if threads < 2 or len(calls) < 2:
        for fn, args in calls:
            fn(*args)
        return
    # here, not at the top: 20 ms of import, a tenth of a whole warm `hsmc simulate`, which
    # imports this module and never runs threads
    from concurrent.futures import ThreadPoolExecutor

    with ThreadPoolExecutor(min(threads, len(calls))) as pool:
        for f in [pool.submit(fn, *args) for fn, args in calls]:
            f.result()


def _threads() -> int:
    """numba's threads (``NUMBA_NUM_THREADS``, else every CPU), without importing numba
    where it is not loaded (the ahead-of-time library's cases run in Python threads)."""
    if "numba" in sys.modules:
        return int(sys.modules["numba"].get_num_threads())
    told = os.environ.get("NUMBA_NUM_THREADS", "").strip()
    return int(told) if told.isdigit() and int(told) > 0 else (os.cpu_count() or 1)


def lane_chunk(n_cases: int, threads: int) -> int:
    """Cases a call of the lanes kernel runs: a multiple of ``LANES``, about a quarter of a
    thread's share. A chunk's lanes take its next case as one finishes, so a larger chunk
    keeps them full longer; four a thread even out the threads' shares."""
    return LANES * max(1, n_cases // (LANES * 4 * max(threads, 1)))


def _run_lanes(runner, X0, run, par, u_max, M, rows, threads):
    """``runner`` (``closed_loop.run_batch_lanes``, compiled without the GIL) on the cases
    ``rows``, in chunks of :func:`lane_chunk` cases spread over ``threads`` Python threads;
    ``M[rows]`` is updated. Returns final states, status, code, samples and actuator
    counts."""
    m = X0.shape[0]
    chunk = lane_chunk(m, threads)
    X0 = np.ascontiguousarray(X0)
    fin, Mb, Hb = np.empty((m, 6)), np.ascontiguousarray(M[rows]), np.zeros((m, N_HW))
    st, cd, nr = (np.empty(m, dtype=np.int64) for _ in range(3))

    calls = []
    for a in range(0, m, chunk):
        outs = (A[a : a + chunk] for A in (st, cd, nr, fin, Mb, Hb))
        calls.append((runner, (X0[a : a + chunk], run, par, u_max, *outs)))
    _in_threads(calls, threads)
    M[rows] = Mb
    return fin, st, cd, nr, Hb


def _lane_groups(given, rows, n, jit, b):
    """The cases as groups sharing their parameter rows (arrays of case indices), or None
    when the lanes do not apply: plain path, a board pipeline beyond ``u_max``, or so many
    distinct rows that lanes would run mostly empty."""
    if not jit:
        return None
    pipeline = (b.quantum, b.quantum3, b.estimator, b.delay, b.u_step, b.tau, b.torque_std)
    # (the predictor acts only with a delay, which already keeps the lanes out)
    if pipeline != NEUTRAL_PIPELINE or np.any(b.noise_std > 0) or np.any(b.bias != 0):
        return None
    if all(v is None or np.ndim(v) == 1 or np.shape(v)[0] == 1 for v in given):
        return [np.arange(n)]
    table = np.concatenate([np.asarray(r) for r in rows], axis=1)
    _, inverse, counts = np.unique(table, axis=0, return_inverse=True, return_counts=True)
    if counts.size * MIN_GROUP > n:
        return None
    order = np.argsort(inverse.ravel(), kind="stable")
    return np.split(order, np.cumsum(counts)[:-1])


__all__ = [
    "BatchResult",
    "build_batch",
    "one_at_a_time",
    "run_batch",
    "augmented",
    "steps",
    "CONVERGED",
    "DIVERGED",
    "FINISHED",
    "SINGULAR",
    "DEFAULT_BLOCK",
    "batch_bytes",
    "check_batch_size",
]
