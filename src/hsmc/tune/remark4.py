"""Remark 4 measured: for each design of :func:`hsmc.design.remark4` (placement and the
distance to the singular set), the converged fraction of a box of initial states on the
batch engine (the region itself) and the transient each design buys (settling time from the
paper's initial state and the median over the converged sample); :func:`plot_remark4` draws
them against the pole speed.
"""

from __future__ import annotations

import numpy as np

from .. import control
from ..analysis.roa import ROA_DEFAULTS, roa_sample
from ..sim import simulate
from ..systems import as_system
from .search import DEFAULT_BOX


def measure(
    system,
    rows,
    controller: str = "pfl-smc",
    *,
    box: dict | None = None,
    n: int = 1000,
    seed: int = 0,
    switch: str = "sat:0.05",
    x0=None,
    progress=None,
    **batch_kw,
) -> list[dict]:
    """Add the measured region and transient to :func:`remark4`'s rows.

    Each placed design runs as ``controller`` (its other gains the system's defaults).

    Parameters
    ----------
    rows : list of dict
        From :func:`remark4`; rows without a design are passed through.
    controller : str
        ``"pfl-smc"`` or ``"smc-smc"``.
    box : dict, optional
        Initial-state box ``name -> (lo, hi)`` (default: |x1|, |x3| <= 0.6 rad,
        |x2|, |x4| <= 0.5 rad/s).
    n, seed : int
        Size and seed of the sample (the same states for every design).
    switch : str
        Switching function.
    x0 : sequence of 4 floats, optional
        Initial state of the transient (default: the paper's for the controller).
    progress : callable, optional
        ``progress(n_designs_done)``.
    **batch_kw
        ``t_final`` (default 5 s), ``dt`` (1e-3 s): as :func:`hsmc.analysis.roa.roa_sample`;
        the transient uses the same step over 10 s.

    Returns
    -------
    list of dict
        The rows with ``speed`` (mean ``|pole|`` [1/s]), ``converged_fraction``,
        ``wilson`` (95%), ``median_settling`` [s] (of the converged sample; None if none),
        ``settling_time`` [s] from ``x0`` (None if it does not settle), ``status`` of that
        run and its ``reason``.
    """

    system = as_system(system)
    box = dict(DEFAULT_BOX if box is None else box)
    kw = {**ROA_DEFAULTS, **batch_kw}
    x0 = list(control.paper_x0(system.name, controller) if x0 is None else x0)
    out = []
    for i, row in enumerate(rows):
        row = dict(row)
        row["speed"] = float(np.mean([abs(complex(*p)) for p in row["poles"]]))
        if row.get("alpha") is not None:
            ctrl = control.get(
                controller, system, switch=switch, alpha=row["alpha"], c1=row["c1"], c2=row["c2"]
            )
            res = roa_sample(system, ctrl, box, n, seed, **kw)
            st = res["settling_time"][res["status"] == 1]
            traj = simulate(system, ctrl, x0, t_final=10.0, dt=kw["dt"], stop_on_converge=False)
            m = traj.metrics()
            row.update(
                converged_fraction=res["converged_fraction"],
                wilson=list(res["wilson"]),
                median_settling=float(np.nanmedian(st)) if np.any(np.isfinite(st)) else None,
                settling_time=m["settling_time"],
                status=traj.status,
                reason=traj.reason,
            )
        out.append(row)
        if progress is not None:
            progress(i + 1)
    return out


def plot_remark4(rows, system_name: str, controller: str, path=None):
    """Converged fraction (with its Wilson interval), settling times and the distance to the
    singular set against pole speed, three panels sharing the x axis; written to ``path``
    (Agg backend) when given. Returns the figure."""
    import matplotlib

    if path is not None:
        matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [r for r in rows if r.get("converged_fraction") is not None]
    if not rows:
        raise ValueError("no measured design to draw (run measure() on placed designs)")
    v = np.array([r["speed"] for r in rows])
    frac = np.array([r["converged_fraction"] for r in rows])
    lo = np.array([r["wilson"][0] for r in rows])
    hi = np.array([r["wilson"][1] for r in rows])

    def val(key):
        return np.array([np.nan if r.get(key) is None else r[key] for r in rows], float)

    fig, axes = plt.subplots(1, 3, figsize=(14, 4), constrained_layout=True)
    ax = axes[0]
    ax.fill_between(v, 100 * lo, 100 * hi, alpha=0.25, label="95% Wilson interval")
    ax.plot(v, 100 * frac, "o-", label="converged fraction of the box")
    ax.set_ylabel("converged [%]")
    ax.set_title("region of attraction (measured)", fontsize=10)
    axes[1].plot(v, val("settling_time"), "s-", label="from the paper's x(0)")
    axes[1].plot(v, val("median_settling"), "o--", label="median of the converged sample")
    axes[1].set_ylabel("settling time [s]")
    axes[1].set_title("transient it buys", fontsize=10)
    dist = val("distance")
    axes[2].plot(v, np.where(np.isfinite(dist), dist, np.nan), "d-")
    axes[2].set_ylabel("distance to the singular set [rad]")
    axes[2].set_title("the proxy: distance in (x1, x3)", fontsize=10)
    from matplotlib.ticker import NullFormatter

    for a in axes:
        a.set_xscale("log")
        a.set_xticks(v, [f"{x:.3g}" for x in v])
        a.xaxis.set_minor_formatter(NullFormatter())
        a.set_xlabel("pole speed: mean |eigenvalue| of A_nominal [1/s]")
        a.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[1].legend(fontsize=8)
    fig.suptitle(f"Remark 4 on {system_name}, {controller}", fontsize=11)
    if path is not None:
        fig.savefig(path, dpi=120)
    return fig
