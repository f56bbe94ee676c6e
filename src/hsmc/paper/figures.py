"""The paper's figures from experiment results: the same panels as the paper's.

- states figure (Figs. 3, 5, 7, 11, 14): panels x1..x4, the runs overlaid;
- control figure (Figs. 4, 6, 8, 12, 15): u, the runs overlaid, the switching time marked;
- Fig. 9: x1..x4 (rows) under each disturbance (columns), one line per D2.

A run that diverged is drawn up to where it stopped; the axes are scaled to the runs that did
not (and to the switching baseline up to just after its switch), a triangle on the axis edge
marks where it leaves the drawn range, and its legend entry says that it diverged and when, so
nothing is hidden by the scaling. A chattering run (the larger total variation of u) is drawn
first and lighter, so a smooth run stays visible over its band; the runs' lines differ in
style and width too, so runs that overlap exactly all stay visible. A control figure whose
initial spike dwarfs the rest gets a second panel on the same time axis, scaled to what
follows the spike. The time axis spans the runs' time exactly. Legends sit just below the
axes inside the figure, never on the data. Every axis has its unit (u in N m: a torque on
each system of the paper). A switching baseline that starts in its final phase says so
instead of "switch at 0 s".
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .runner import ExperimentResult, RunResult

FORMATS = ("png", "svg", "pdf")
_LABELS = ("x1 [rad]", "x2 [rad/s]", "x3 [rad]", "x4 [rad/s]")
_LABELS_DEG = ("x1 = phi [deg]", "x2 = phi' [deg/s]", "x3 = theta [deg]", "x4 = theta' [deg/s]")
U_LABEL = "u [N m]"


def _colors(result: ExperimentResult) -> list[str]:
    """One colour per run, in run order (kept when the drawing order changes)."""
    return [f"C{i % 10}" for i in range(len(result.results))]


def _order(result: ExperimentResult) -> list[int]:
    """Drawing order: the most chattering run (largest total variation of u per second)
    first, so smoother runs are drawn over its band."""
    tv = []
    for r in result.results:
        u = r.traj.u[np.isfinite(r.traj.u)]
        span = max(float(r.traj.t[-1] - r.traj.t[0]), 1e-9)
        tv.append(float(np.sum(np.abs(np.diff(u)))) / span if u.size > 1 else 0.0)
    return sorted(range(len(tv)), key=lambda i: -tv[i])


def _mark_off_scale(ax, r: RunResult, y: np.ndarray, color: str) -> None:
    """For a run drawn beyond the axis range: a triangle on the edge where it leaves it."""
    lo, hi = ax.get_ylim()
    out = np.flatnonzero(~((y >= lo) & (y <= hi)))
    if not out.size:
        return
    k = int(out[0])
    up = not (y[k] < lo)
    ax.plot(
        r.traj.t[k],
        hi if up else lo,
        "^" if up else "v",
        color=color,
        ms=8,
        clip_on=False,
        zorder=5,
    )
    ax.annotate(
        f"off scale from {r.traj.t[k]:.2f} s",
        (r.traj.t[k], hi if up else lo),
        xytext=(4, -10 if up else 4),
        textcoords="offset points",
        fontsize=6,
        color=color,
    )


#: Line style and width of the runs, by drawing rank: runs that overlap stay visible.
_LINES = (("-", 2.4), ("--", 1.4), ("-.", 1.3), (":", 1.6), ("-", 0.9))
LEGEND_FONTSIZE = 8.5


def _line(rank: int) -> dict:
    ls, lw = _LINES[rank % len(_LINES)]
    return dict(ls=ls, lw=lw)


def _legend_below(fig, ax, ncol: int = 2) -> None:
    """The figure's legend just under the axes, inside the figure (never over the data):
    constrained layout's ``outside lower center``."""
    handles, labels = ax.get_legend_handles_labels()
    fig.legend(
        handles, labels, loc="outside lower center", ncol=ncol, fontsize=LEGEND_FONTSIZE,
        frameon=False,
    )  # fmt: skip


def _starts_switched(r: RunResult) -> bool:
    """The switching baseline already in its final phase at the first sample (no switch)."""
    return r.switch_time is not None and r.switch_time <= r.traj.t[0]


def _span(ax, results) -> None:
    """The time axis: exactly the runs' time span."""
    ax.set_xlim(min(r.traj.t[0] for r in results), max(r.traj.t[-1] for r in results))


def _label(r: RunResult) -> str:
    text = r.run.label
    if _starts_switched(r):
        text += ", in its final phase from t = 0 (no switch)"
    elif r.switch_time is not None:
        text += f", switch at {r.switch_time:.3g} s"
    if not r.traj.ok:
        text += f" ({r.traj.status} at {r.traj.t_event:.3g} s)"
    return text


def _visible(r: RunResult) -> np.ndarray:
    """Sample mask used for the axis limits (see the module docstring)."""
    if r.traj.ok:
        return np.ones(r.traj.t.size, bool)
    ts = r.switch_time
    cut = (ts + 0.1) if ts is not None else 0.0
    return r.traj.t <= cut


def _limits(ax, values):
    vals = np.concatenate([v[np.isfinite(v)] for v in values]) if values else np.zeros(1)
    lo, hi = (float(vals.min()), float(vals.max())) if vals.size else (-1.0, 1.0)
    pad = 0.08 * (hi - lo) if hi > lo else max(abs(hi), 1e-3)
    ax.set_ylim(lo - pad, hi + pad)


def _state(r: RunResult, i: int, degrees: bool) -> np.ndarray:
    x = r.traj.x[:, i]
    return np.degrees(x) if degrees else x


def states_figure(result: ExperimentResult, title: str):
    """Panels x1..x4 against time, every run of the experiment overlaid."""
    import matplotlib.pyplot as plt

    e = result.experiment
    fig, axes = plt.subplots(2, 2, sharex=True, figsize=(9, 6.2), layout="constrained")
    labels = _LABELS_DEG if e.degrees else _LABELS
    colors, order = _colors(result), _order(result)
    for i, ax in enumerate(axes.ravel()):
        shown = []
        for rank, j in enumerate(order):
            r = result.results[j]
            y = _state(r, i, e.degrees)
            ax.plot(r.traj.t, y, label=_label(r), color=colors[j], **_line(rank))
            shown.append(y[_visible(r)])
        _limits(ax, shown)
        for j in order:
            r = result.results[j]
            if not r.traj.ok:
                _mark_off_scale(ax, r, _state(r, i, e.degrees), colors[j])
        ax.set_ylabel(labels[i])
        ax.grid(alpha=0.3)
        _span(ax, result.results)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    _legend_below(fig, axes[0, 0])
    fig.suptitle(title, fontsize=10)
    return fig


#: A control figure gets its zoom panel when the peak |u| exceeds this many times the
#: largest |u| after the initial spike.
ZOOM_RATIO = 4.0


def _after_spike(result: ExperimentResult) -> float | None:
    """The time after which every run's ``|u|`` stays below a tenth of the largest peak
    (None when that is past half the horizon, or when the spike does not dwarf the rest)."""
    us = [np.abs(np.nan_to_num(r.traj.u, nan=0.0)) for r in result.results]
    peak = max(float(u.max()) for u in us)
    if not peak > 0:
        return None
    t0 = 0.0
    for r, u in zip(result.results, us, strict=True):
        big = np.flatnonzero(u > peak / 10)
        if big.size:
            t0 = max(t0, float(r.traj.t[min(big[-1] + 1, r.traj.t.size - 1)]))
    t_end = max(r.traj.t[-1] for r in result.results)
    if t0 >= 0.5 * t_end:
        return None
    rest = max(
        float(np.max(u[r.traj.t >= t0], initial=0.0))
        for r, u in zip(result.results, us, strict=True)
    )
    return t0 if peak > ZOOM_RATIO * rest else None


def _control_lines(ax, result: ExperimentResult, colors, order, label: bool) -> list:
    shown = []
    for rank, j in enumerate(order):
        r = result.results[j]
        # the chattering run first and lighter: the smooth ones stay visible over its band
        light = rank == 0 and len(order) > 1
        ax.step(
            r.traj.t,
            r.traj.u,
            where="post",
            label=_label(r) if label else None,
            alpha=0.55 if light else 1.0,
            color=colors[j],
            zorder=1 if light else 2 + rank,
            **(dict(ls="-", lw=0.7 if light else 1.1) if light or len(order) == 1 else _line(rank)),
        )
        shown.append(r.traj.u[_visible(r)])
        if r.switch_time is not None and not _starts_switched(r):
            ax.axvline(r.switch_time, ls=":", color=colors[j])
    return shown


def control_figure(result: ExperimentResult, title: str):
    """``u`` against time for every run; the switching time as a dotted line; below, when
    the initial spike dwarfs the rest, the same runs scaled to what follows it."""
    import matplotlib.pyplot as plt

    t_zoom = _after_spike(result)
    colors, order = _colors(result), _order(result)
    if t_zoom is None:
        fig, ax = plt.subplots(figsize=(9, 4.2), layout="constrained")
        axes = [ax]
    else:
        fig, axes = plt.subplots(
            2, 1, sharex=True, figsize=(9, 6.4), layout="constrained", height_ratios=(1, 1)
        )
    ax = axes[0]
    shown = _control_lines(ax, result, colors, order, label=True)
    _limits(ax, shown)
    for j in order:
        r = result.results[j]
        if not r.traj.ok:
            _mark_off_scale(ax, r, r.traj.u, colors[j])
    ax.set_ylabel(U_LABEL)
    ax.set_title(title, fontsize=10)
    if t_zoom is not None:
        zoom = axes[1]
        _control_lines(zoom, result, colors, order, label=False)
        tail = [r.traj.u[(r.traj.t >= t_zoom) & _visible(r)] for r in result.results]
        _limits(zoom, tail)
        zoom.axvspan(0.0, t_zoom, color="0.92", zorder=0)
        zoom.set_ylabel(U_LABEL)
        zoom.set_title(f"after the initial spike (t >= {t_zoom:.3g} s), rescaled", fontsize=9)
    for a in axes:
        a.grid(alpha=0.3)
        _span(a, result.results)
    axes[-1].set_xlabel("t [s]")
    _legend_below(fig, ax)
    return fig


def sweep_figure(result: ExperimentResult, title: str):
    """Fig. 9: rows x1..x4, a column per disturbance, one line per D2."""
    import matplotlib.pyplot as plt

    groups: dict[str, list[RunResult]] = {}
    for r in result.results:
        groups.setdefault(r.run.disturbance, []).append(r)
    fig, axes = plt.subplots(
        4, len(groups), sharex=True, figsize=(10, 8), squeeze=False, layout="constrained"
    )
    for j, (dist, runs) in enumerate(groups.items()):
        for i in range(4):
            ax = axes[i, j]
            for r in runs:
                ax.plot(
                    r.traj.t,
                    r.traj.x[:, i],
                    lw=1.0,
                    label=_label(r).split(",")[0] + ("" if r.traj.ok else " (failed)"),
                )
            ax.set_ylabel(_LABELS[i])
            ax.grid(alpha=0.3)
            _span(ax, runs)
        axes[0, j].set_title(f"d = {dist}", fontsize=9)
        axes[-1, j].set_xlabel("t [s]")
    _legend_below(fig, axes[0, 0], ncol=4)
    fig.suptitle(title, fontsize=10)
    return fig


def _title(name: str, text: str) -> str:
    """``"Fig. 5: ..."`` for the paper's figures (``fig5``), the text alone otherwise."""
    return f"Fig. {name[3:]}: {text}" if name[3:].isdigit() else text


def names(experiment) -> list[str]:
    """The names of the figures :func:`figures` draws for ``experiment`` (files
    ``NAME.FMT`` of :func:`save`; a command checks them before it runs)."""
    e = experiment
    return list(e.figures[:1] if e.layout == "sweep" else e.figures[:2])


def figures(result: ExperimentResult) -> dict:
    """``{figure name: matplotlib Figure}`` for an experiment's results."""
    e = result.experiment
    drawn = names(e)
    if e.layout == "sweep":
        return {drawn[0]: sweep_figure(result, _title(drawn[0], e.title))}
    out = {drawn[0]: states_figure(result, _title(drawn[0], f"{e.title}: states"))}
    if len(drawn) > 1:
        out[drawn[1]] = control_figure(result, _title(drawn[1], f"{e.title}: control"))
    return out


def save(result: ExperimentResult, out_dir, fmt: str = "png", dpi: int = 110) -> list[Path]:
    """Write the experiment's figures as ``OUT/figN.FMT``; returns the paths.

    Raises
    ------
    ValueError
        For a format other than png, svg, pdf.
    """
    if fmt not in FORMATS:
        raise ValueError(f"unknown figure format {fmt!r}; accepted: {', '.join(FORMATS)}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, fig in figures(result).items():
        path = out_dir / f"{name}.{fmt}"
        fig.savefig(path, dpi=dpi)
        plt.close(fig)
        paths.append(path)
    return paths
