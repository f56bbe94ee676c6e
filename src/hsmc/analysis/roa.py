"""Regions of attraction: from where does a design converge?

Two views, both on the batch engine (:func:`hsmc.sim.batch.run_batch`, each case equal to
``simulate(..., stop_on_converge=True)``):

- :func:`roa_grid`: a labelled map over any two of the four initial-state coordinates, the
  other two fixed, as an ``xarray.Dataset`` (``status``, ``settling_time``, ``t_end``);
  :func:`plot_roa` draws it as a heat map with the design's singular sets overlaid.
- :func:`roa_sample`: uniform random initial states in a 4-D box; the converged fraction and
  its 95% Wilson interval.

The internal state starts with no tracking error (``x5 = x1``, ``x6 = x2``, docs/method.md).
Sizes are checked before anything is allocated (:mod:`.sizes`).

With ``board=`` (a :class:`hsmc.sim.board.BoardRecord`, a preset name or a file) every case
runs the board's loop at its rate and is judged as ``simulate(..., board=...)`` judges a run:
to its end, ``converged`` when both angles stayed within the board's resolution band over
the last ``band_time`` seconds (:func:`board_status`); each case equals that single run.
"""

from __future__ import annotations

import json
import math

import numpy as np

from ..inputs import seed_value
from ..sim.batch import run_batch
from ..sim.board import load as load_board
from ..sim.kernel import CONVERGED, FINISHED, M_LAST_ABOVE, STATUS_NAMES
from ..systems import as_system
from .sizes import check_memory, count_cases
from .stats import wilson_interval

STATE = ("x1", "x2", "x3", "x4")
STATE_UNITS = {"x1": "rad", "x2": "rad/s", "x3": "rad", "x4": "rad/s"}

#: Defaults of the ROA tools (sat switching makes dt = 1e-3 honest; see docs/roa.md).
ROA_DEFAULTS = dict(t_final=5.0, dt=1e-3)


def parse_range(text: str, with_count: bool = True):
    """``"NAME=LO:HI:N"`` (or ``"NAME=LO:HI"`` with ``with_count=False``) to
    ``(name, lo, hi[, n])``, or a ValueError naming what is wrong."""
    name, sep, rest = text.partition("=")
    form = "NAME=LO:HI:N" if with_count else "NAME=LO:HI"
    if not sep or not name.strip():
        raise ValueError(f"{text!r} is not {form}")
    parts = rest.split(":")
    if len(parts) != (3 if with_count else 2):
        raise ValueError(f"{text!r} is not {form}")
    try:
        lo, hi = float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError(f"{text!r}: bounds must be numbers") from None
    if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
        raise ValueError(f"{text!r}: need finite LO < HI, got {lo}, {hi}")
    if not with_count:
        return name.strip(), lo, hi
    try:
        n = int(parts[2])
    except ValueError:
        raise ValueError(f"{text!r}: N must be an integer") from None
    if n < 2:
        raise ValueError(f"{text!r}: N must be at least 2, got {n}")
    return name.strip(), lo, hi, n


def _check_state_names(names, what):
    bad = [n for n in names if n not in STATE]
    if bad:
        raise ValueError(f"{what} {bad} are not initial-state coordinates; accepted: {list(STATE)}")


def _state_keys(system, mapping: dict) -> dict:
    """``mapping`` with its keys as ``x1..x4``: a coordinate's name (``"theta"``, its rate
    ``"theta'"``) is accepted where the system names its coordinates."""
    index = getattr(system, "state_index", None)
    if index is None:
        return dict(mapping)
    out = {}
    for k, v in mapping.items():
        try:
            out[STATE[index(k)]] = v
        except ValueError:
            out[k] = v  # not a state: _check_state_names says so
    return out


def _unit(system, name) -> str:
    """Unit of state ``name`` (``x1..x4``) of ``system``: m, m/s for translations."""
    units = getattr(system, "state_units", None)
    return units[STATE.index(name)] if units else STATE_UNITS[name]


def _batch_kw(kw):
    out = dict(ROA_DEFAULTS)
    out.update(kw)
    return out


#: The final window of a board's band test [s] (``simulate``'s ``band_time`` default).
BAND_TIME = 2.0
#: What a board sets in the batch: given with ``board=`` these are refused.
BOARD_SETS = ("imperfections", "control_period", "settle_tol", "stop_on_converge")


def board_batch_kw(board, batch_kw: dict, band_time: float = BAND_TIME):
    """``(record, batch keywords)`` that run the board's loop in :func:`run_batch` as
    ``simulate(..., board=...)`` runs it: its pipeline at its rate, every case to the end
    (the band is judged on the last ``band_time`` seconds), the settling band the board's
    resolution band (so that the batch's last time outside it is the band test's).

    Raises ValueError for keywords the board sets, a horizon shorter than ``band_time``, or
    a board whose bands on x1 and x3 differ (the batch keeps one band for both angles)."""
    rec = load_board(board)
    clash = [k for k in BOARD_SETS if batch_kw.get(k) is not None]
    if clash:
        raise ValueError(
            f"board {rec.name!r} sets the pipeline, the controller rate and the band test: "
            f"give none of {clash} with it (edit the board instead)"
        )
    if not (isinstance(band_time, int | float) and math.isfinite(band_time) and band_time > 0):
        raise ValueError(f"band_time must be a positive number of seconds, got {band_time!r}")
    kw = _batch_kw(batch_kw)
    if kw["t_final"] < band_time:
        raise ValueError(
            f"t_final = {kw['t_final']:g} s is shorter than the board's band window "
            f"({band_time:g} s): give t_final >= {band_time:g} s"
        )
    b1, b3 = rec.band
    if not math.isclose(b1, b3, rel_tol=1e-12):
        raise ValueError(
            f"board {rec.name!r} has different resolution bands on x1 ({b1:.4g} rad) and x3 "
            f"({b3:.4g} rad): the batch judges one band for both; give both angles the same "
            "encoder counts (or run the cases one at a time with simulate(board=...))"
        )
    kw.update(
        imperfections=rec.imperfections(),
        control_period=rec.period,
        settle_tol=b1,
        stop_on_converge=False,
    )
    return rec, kw


def board_status(res, rec, band_time: float = BAND_TIME) -> np.ndarray:
    """The status of each case of a batch run with :func:`board_batch_kw`, as
    ``simulate(..., board=rec)`` gives it: a case that reached its end finished or converged
    is ``converged`` when no sample of its last ``band_time`` seconds left the band (the
    batch's last time outside the band, ``M_LAST_ABOVE``, is before that window), else it
    keeps its status; diverged and singular cases keep theirs."""
    last_out = res.metrics_vector[:, M_LAST_ABOVE]
    ended = (res.status == FINISHED) | (res.status == CONVERGED)
    held = ended & (last_out < res.t_end - band_time - 1e-12)
    return np.where(held, CONVERGED, res.status)


def _run(system, controller, x0, progress, board, band_time, batch_kw):
    """The batch of the ROA tools, with the board's loop and its judgement when given."""
    if board is None:
        return run_batch(system, controller, x0, progress=progress, **_batch_kw(batch_kw))
    rec, kw = board_batch_kw(board, batch_kw, band_time)
    res = run_batch(system, controller, x0, progress=progress, **kw)
    res.status = board_status(res, rec, band_time)
    b1, b3 = rec.band
    res.info.update(
        board=rec.name, band_x1=b1, band_x3=b3, band_over_s=float(band_time),
        band_rule=rec.band_rule, board_u_max=0.0 if rec.u_max is None else rec.u_max,
        law_u_max=0.0 if controller.u_max is None else controller.u_max,
        law_anti_windup=int(controller.anti_windup),
    )  # fmt: skip
    return res


def roa_grid(
    system,
    controller,
    grid: dict,
    fixed: dict | None = None,
    *,
    progress=None,
    board=None,
    band_time: float = BAND_TIME,
    **batch_kw,
):
    """Labelled map of the outcome over a grid of two initial-state coordinates.

    Parameters
    ----------
    system : MechanicalSystem or str
        Or a built-in system's name (:func:`hsmc.systems.as_system`).
    controller : Controller
    grid : dict
        Exactly two of ``x1..x4``, each ``name -> (lo, hi, n)``: ``n`` evenly spaced values
        (``numpy.linspace``).
    fixed : dict, optional
        Values of the other two coordinates (default 0).
    progress : callable, optional
        ``progress(n_done)``.
    board : BoardRecord or str, optional
        Run the board's loop (module docstring, :func:`board_batch_kw`); the controller is
        used as given: build it with the board's ``u_max`` (and ``anti_windup=True``) to tell
        the law its limit. Its noise, if any, is case ``i``'s stream (``run_batch``).
        ``settling_time`` is then the time the angles entered the board's band for good.
    band_time : float
        The board's band window [s] (default 2, as ``simulate``).
    **batch_kw
        ``t_final`` (default 5 s), ``dt`` (default 1e-3 s), ``control_period``,
        ``disturbance``, ``plant_params``, tolerances: as :func:`hsmc.sim.batch.run_batch`.

    Returns
    -------
    xarray.Dataset
        Dims ``(a, b)``: the two grid names in the given order. Variables ``status`` (int8:
        0 finished - still outside the tolerance at ``t_final``, 1 converged, 2 diverged,
        3 singular), ``code`` (the law's singular code), ``settling_time`` [s] (NaN where
        not settled), ``t_end`` [s]. Attributes record the setup.
    """
    system = as_system(system)
    import xarray as xr

    grid = _state_keys(system, grid)
    fixed = _state_keys(system, fixed or {})
    names = list(grid)
    if len(names) != 2:
        raise ValueError(f"grid must name exactly two coordinates, got {names}")
    _check_state_names(names, "grid coordinates")
    fixed = dict(fixed)
    _check_state_names(list(fixed), "fixed coordinates")
    both = sorted(set(names) & set(fixed))
    if both:
        raise ValueError(f"{both} are both on the grid and fixed")
    for name in names:
        lo, hi, n = grid[name]
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi and int(n) >= 2):
            raise ValueError(f"grid {name}: need finite lo < hi and n >= 2, got {(lo, hi, n)}")
    check_memory(count_cases([grid[n][2] for n in names], "roa grid"), "roa grid")
    axes = {n: np.linspace(float(grid[n][0]), float(grid[n][1]), int(grid[n][2])) for n in names}
    A, B = np.meshgrid(axes[names[0]], axes[names[1]], indexing="ij")
    x0 = np.zeros((A.size, 4))
    for name, value in fixed.items():
        x0[:, STATE.index(name)] = float(value)
    x0[:, STATE.index(names[0])] = A.ravel()
    x0[:, STATE.index(names[1])] = B.ravel()
    res = _run(system, controller, x0, progress, board, band_time, batch_kw)
    shape = A.shape
    dims = tuple(names)
    coords = {n: (n, axes[n], {"units": _unit(system, n)}) for n in names}
    ds = xr.Dataset(
        {
            "status": (
                dims,
                res.status.reshape(shape).astype(np.int8),
                {
                    "flag_values": np.arange(4, dtype=np.int8),
                    "flag_meanings": " ".join(STATUS_NAMES[i] for i in range(4)),
                },
            ),
            "code": (
                dims,
                res.code.reshape(shape).astype(np.int8),
                {"meaning": "law code: 0 ok, 1 |g1| small, 2 |alpha g2/g1 + 1| small"},
            ),
            "settling_time": (
                dims,
                res.settling_time.reshape(shape),
                {"units": "s", "meaning": "NaN: not settled at the end"},
            ),
            "t_end": (dims, res.t_end.reshape(shape), {"units": "s"}),
        },
        coords=coords,
        attrs=_attrs(system, controller, res.info, fixed=fixed),
    )
    return ds


def _attrs(system, controller, info, **extra) -> dict:
    """NetCDF-safe attributes (numbers and strings) describing a run."""
    attrs = {k: v for k, v in info.items() if isinstance(v, int | float | str)}
    attrs["stop_on_converge"] = int(info.get("stop_on_converge", True))
    attrs["gains"] = json.dumps(controller.gains)
    attrs["plant_params"] = json.dumps(system.params)
    attrs["initial_internal_state"] = "x5(0) = x1(0), x6(0) = x2(0)"
    for k, v in extra.items():
        attrs[k] = json.dumps(v)
    return attrs


def roa_sample(
    system,
    controller,
    box: dict,
    n: int,
    seed: int = 0,
    *,
    progress=None,
    level: float = 0.95,
    board=None,
    band_time: float = BAND_TIME,
    **batch_kw,
) -> dict:
    """Converged fraction over ``n`` initial states drawn uniformly from a 4-D box.

    Parameters
    ----------
    box : dict
        ``name -> (lo, hi)`` for each of ``x1..x4`` (a missing one is fixed at 0).
    n : int
        Number of draws.
    seed : int
        Seed of ``numpy.random.default_rng``; in the result.
    level : float
        Confidence level of the Wilson interval.
    board, band_time
        As :func:`roa_grid`: case ``i`` equals ``simulate(system, controller, x0[i],
        board=board, t_final=..., dt=...)`` (for a board with noise: its stream ``i``).
    **batch_kw
        As :func:`roa_grid`.

    Returns
    -------
    dict
        ``n``, ``seed``, ``box``, ``counts`` (per status), ``converged_fraction``,
        ``wilson`` (low, high), ``level``, and the arrays ``x0`` (n, 4), ``status`` (n,).
    """
    system = as_system(system)
    box = _state_keys(system, box)
    _check_state_names(list(box), "box coordinates")
    if isinstance(n, bool) or not (isinstance(n, int | np.integer) and n > 0):
        raise ValueError(f"n must be a positive integer, got {n!r}")
    n, seed = int(n), seed_value(seed)
    check_memory(n, "roa samples")
    rng = np.random.default_rng(seed)
    x0 = np.zeros((n, 4))
    # draw the coordinates in the order x1..x4 so that a seed fixes the states
    for i, name in enumerate(STATE):
        if name in box:
            lo, hi = box[name]
            if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
                raise ValueError(f"box {name}: need finite lo < hi, got {(lo, hi)}")
            x0[:, i] = rng.uniform(lo, hi, n)
    res = _run(system, controller, x0, progress, board, band_time, batch_kw)
    k = int(np.sum(res.status == CONVERGED))
    return {
        "n": n,
        "seed": seed,
        "box": {k_: list(v) for k_, v in box.items()},
        "counts": res.counts(),
        "converged_fraction": k / n,
        "wilson": wilson_interval(k, n, level),
        "level": level,
        "x0": x0,
        "status": res.status,
        "settling_time": res.settling_time,
        "t_end": res.t_end,
        "info": res.info,
        "dataset": lambda: _sample_dataset(system, controller, res, x0, box, seed),
    }


def _sample_dataset(system, controller, res, x0, box, seed):
    """The sampled cases as an ``xarray.Dataset`` (dims ``case``, ``state``)."""
    import xarray as xr

    return xr.Dataset(
        {
            "x0": (("case", "state"), x0, {"units": ", ".join(_unit(system, n) for n in STATE)}),
            "status": (
                "case",
                res.status.astype(np.int8),
                {
                    "flag_values": np.arange(4, dtype=np.int8),
                    "flag_meanings": " ".join(STATUS_NAMES[i] for i in range(4)),
                },
            ),
            "settling_time": (
                "case",
                res.settling_time,
                {"units": "s", "meaning": "NaN: not settled at the end"},
            ),
            "t_end": ("case", res.t_end, {"units": "s"}),
        },
        coords={"state": list(STATE)},
        attrs=_attrs(
            system, controller, res.info, box={k: list(v) for k, v in box.items()}, seed=seed
        ),
    )


#: Colours of the status labels on the map.
STATUS_COLORS = {0: "#f2c14e", 1: "#3b8f5c", 2: "#d5d5d5", 3: "#8e6bb0"}


def plot_roa(ds, system, controller, path=None, markers=None):
    """Heat map of a :func:`roa_grid` dataset: status (left) and settling time (right).

    The design's singular sets (``hsmc.design.plot_singular_sets``) are drawn on maps over
    ``(x1, x3)``; ``markers`` (``label -> (a, b)``) are marked on both panels. Writes ``path``
    (Agg backend) when given; returns the figure.
    """
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.colors import BoundaryNorm, ListedColormap
    from matplotlib.patches import Patch

    a, b = ds["status"].dims
    xa, xb = ds[a].values, ds[b].values
    fig, axes = plt.subplots(1, 2, figsize=(12, 5), constrained_layout=True)
    cmap = ListedColormap([STATUS_COLORS[i] for i in range(4)])
    norm = BoundaryNorm(np.arange(-0.5, 4.5), 4)
    axes[0].pcolormesh(xa, xb, ds["status"].values.T, cmap=cmap, norm=norm, shading="nearest")
    st = ds["settling_time"].where(ds["status"] == CONVERGED)
    mesh = axes[1].pcolormesh(xa, xb, st.values.T, cmap="viridis", shading="nearest")
    fig.colorbar(mesh, ax=axes[1], label="settling time [s]")
    overlay = (a, b) == ("x1", "x3")  # the singular sets are curves in (x1, x3)
    for ax in axes:
        if overlay and "alpha" in controller.gains:
            _overlay_singular(ax, system, controller, xa, xb)
        labels = getattr(system, "state_labels", None)
        ax.set_xlabel(labels[STATE.index(a)] if labels else f"{a} [{STATE_UNITS[a]}]")
        ax.set_ylabel(labels[STATE.index(b)] if labels else f"{b} [{STATE_UNITS[b]}]")
        ax.set_xlim(xa[0], xa[-1])
        ax.set_ylim(xb[0], xb[-1])
        for label, (pa, pb) in (markers or {}).items():
            ax.plot(pa, pb, "w*", ms=12, mec="k")
            ax.annotate(
                label,
                (pa, pb),
                textcoords="offset points",
                xytext=(6, 6),
                fontsize=8,
                color="k",
                backgroundcolor="w",
            )
    # titles and the status legend after the overlay (which sets its own); keep both legends
    fixed = json.loads(ds.attrs.get("fixed", "{}"))
    sub = ", ".join(f"{k} = {v:g}" for k, v in fixed.items())
    # the switching function the law really uses (LQR and the switching baseline have none)
    uses = getattr(getattr(controller, "spec", None), "uses_switch", True)
    switch = ds.attrs.get("switch", "") if uses else "no switching function"
    axes[0].set_title(
        f"{system.name}, {controller.name} ({switch}): outcome" + (f" at {sub}" if sub else ""),
        fontsize=10,
    )
    axes[1].set_title("settling time of the converged cases", fontsize=10)
    overlay_legend = axes[0].get_legend()
    axes[0].legend(
        handles=[Patch(color=STATUS_COLORS[i], label=STATUS_NAMES[i]) for i in range(4)],
        loc="lower left",
        fontsize=8,
    )
    if overlay_legend is not None:
        axes[0].add_artist(overlay_legend)
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig


def _overlay_singular(ax, system, controller, xa, xb):
    from .. import design

    draw = getattr(design, "plot_singular_sets", None)
    if draw is None:  # the design tools are not there: say so on the figure, draw nothing
        ax.text(
            0.01,
            0.01,
            "singular sets: hsmc.design.plot_singular_sets missing",
            transform=ax.transAxes,
            fontsize=7,
        )
        return
    draw(
        system, controller.gains["alpha"], ax=ax, x1_range=(xa[0], xa[-1]), x3_range=(xb[0], xb[-1])
    )
