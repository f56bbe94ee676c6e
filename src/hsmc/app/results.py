"""What the tuning page shows for a :class:`~hsmc.app.fields.Setup`: the trajectory (compiled
engine), the design checks (10), (26), (45), the singular sets in the (x1, x3) plane, and on
request the region-of-attraction map (batch engine). No Panel here.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np

#: Points per plotted series sent to the browser (the run itself keeps every sample).
PLOT_POINTS = 4000


@dataclass
class Result:
    """One evaluation of the page.

    Attributes
    ----------
    trajectory : Trajectory
        ``hsmc.sim.simulate`` on the setup (compiled kernel).
    check : DesignCheck or None
        (10), (26), (45) for the inner loop (None for a controller without one).
    distance : float or None
        Euclidean distance in the (x1, x3) plane [rad] from x0 to the nearest singular set.
    min_den : float or None
        Smallest ``|alpha g2/g1 + 1|`` along the trajectory (the divisor of zeta (6)/(25)),
        over at most 10^4 of its samples.
    seconds : float
        Wall time of the evaluation [s].
    """

    trajectory: object
    check: object
    distance: float | None
    min_den: float | None
    seconds: float


def evaluate(setup) -> Result:
    """Simulate the setup (:func:`run`) and check its design (:func:`assess`)."""
    start = time.perf_counter()
    traj = run(setup)
    return Result(traj, *assess(setup, traj), time.perf_counter() - start)


def run(setup):
    """The setup's trajectory: ``hsmc.sim.simulate`` on the compiled kernel."""
    from ..sim import simulate

    return simulate(setup.system, setup.controller, setup.x0, **setup.options)


def assess(setup, traj) -> tuple:
    """``(check, distance, min_den)`` of :class:`Result` for the setup and its trajectory
    (all None for a controller without the paper's inner loop)."""
    from .. import design

    if setup.inner is None:
        return None, None, None
    alpha, c1, c2 = setup.inner
    check = design.check(setup.system, alpha, c1, c2, setup.mu2)
    distance = min(s.distance for s in design.nearest_singular(setup.system, alpha, setup.x0))
    # positions move smoothly: 10^4 samples of the run find its closest approach
    stride = max(1, len(traj.t) // 10_000)
    x = traj.x[::stride, :4]
    x = x[np.all(np.isfinite(x), axis=1)]  # a run that blew up: the states it reached
    den = design.singular_terms(setup.system, alpha, x)[0] if len(x) else np.empty(0)
    finite = np.abs(den[np.isfinite(den)])
    return check, distance, float(finite.min()) if finite.size else None


def envelope(t, y, n_max: int = PLOT_POINTS):
    """At most ``n_max`` points of ``y(t)`` that keep its envelope: the minimum and maximum of
    each of ``n_max // 2`` consecutive buckets, in time order (chattering stays visible,
    where taking every k-th sample would alias it).

    Parameters
    ----------
    t, y : ndarray, shape (n,)

    Returns
    -------
    (t, y) : ndarrays of the same length, at most ``n_max``
    """
    t, y = np.asarray(t), np.asarray(y)
    n = t.size
    if n <= n_max:
        return t, y
    k = math.ceil(n / (n_max // 2 - 1))  # bucket width; one more bucket takes the rest
    m = n // k
    yb = y[: m * k].reshape(m, k)
    lo, hi = np.argmin(yb, axis=1), np.argmax(yb, axis=1)
    idx = np.sort(np.stack([lo, hi], axis=1), axis=1) + (k * np.arange(m))[:, None]
    idx = idx.ravel()
    if m * k < n:
        rest = y[m * k :]
        idx = np.append(idx, m * k + np.sort([np.argmin(rest), np.argmax(rest)]))
    return t[idx], y[idx]


def singular_lines(system, alpha: float, window: float, n: int = 241) -> dict:
    """The two singular sets in the (x1, x3) plane within ``[-window, window]^2`` [rad].

    The sets are the zero level of ``alpha g2 + g1`` (= ``(alpha g2/g1 + 1) g1``, continuous
    across ``g1 = 0``) and of ``g1``, as :func:`hsmc.design.singular_terms` gives them,
    traced by contourpy on an ``n`` x ``n`` grid.

    Returns
    -------
    dict
        ``"den"`` and ``"g1"``: each ``(xs, ys)``, lists of the line pieces' x1 and x3.
    """
    import contourpy

    from .. import design

    u = np.linspace(-window, window, n)
    X1, X3 = np.meshgrid(u, u, indexing="xy")
    pts = np.stack([X1.ravel(), np.zeros(X1.size), X3.ravel(), np.zeros(X1.size)], -1)
    den, g1 = design.singular_terms(system, alpha, pts)
    with np.errstate(invalid="ignore"):
        fields = {"den": (den * g1).reshape(X1.shape), "g1": g1.reshape(X1.shape)}
    out = {}
    for key, F in fields.items():
        F = np.where(np.isfinite(F), F, 0.0)
        lines = contourpy.contour_generator(u, u, F).lines(0.0)
        out[key] = ([ln[:, 0] for ln in lines], [ln[:, 1] for ln in lines])
    return out


def roa_map(setup, window: float, n: int, progress=None):
    """The outcome over a grid of ``(x1, x3)`` in ``[-window, window]^2``, ``n`` per side,
    ``x2, x4`` fixed at the setup's initial state, with the setup's horizon, steps,
    disturbance and board (:func:`hsmc.analysis.roa.roa_grid` on the batch engine).

    ``progress(fraction)`` is called as blocks of cases finish. Returns the Dataset.
    """
    from ..analysis.roa import roa_grid

    if not (math.isfinite(window) and window > 0):
        raise ValueError(f"window must be a positive number of rad, got {window}")
    if not (isinstance(n, int) and 2 <= n <= 201):
        raise ValueError(f"points per side must be a whole number from 2 to 201, got {n!r}")
    total = n * n
    options = dict(setup.options)
    board = options.pop("board", None)
    if board is not None:
        # the batch engine runs the board's pipeline at its rate (no resolution band: a
        # case is converged within converge_tol, as every map's)
        options.update(imperfections=board.imperfections(), control_period=board.period)
    return roa_grid(
        setup.system,
        setup.controller,
        {"x1": (-window, window, n), "x3": (-window, window, n)},
        {"x2": float(setup.x0[1]), "x4": float(setup.x0[3])},
        progress=None if progress is None else (lambda done: progress(done / total)),
        block=max(64, total // 20),
        **options,
    )


def benchmark_controllers(system_name: str) -> list[str]:
    """The controllers the benchmark can run on a system with their defaults."""
    from .. import systems
    from ..analysis.benchmark import default_controllers

    return default_controllers(systems.get(system_name))


def benchmark(setup, others=(), *, quick: bool = True, seed: int = 0, progress=None):
    """The robustness benchmark (:func:`hsmc.analysis.benchmark.run_benchmark`) of the
    setup's controller beside ``others`` (names, with their defaults).

    ``progress(fraction)`` is called as runs finish. Returns the ``BenchmarkResult``.
    """
    from ..analysis.benchmark import run_benchmark

    return run_benchmark(
        setup.system,
        [setup.controller, *others],
        quick=quick,
        seed=seed,
        progress=None if progress is None else (lambda done, total: progress(done / total)),
    )
