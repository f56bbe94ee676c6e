"""``hsmc roa`` (regions of attraction) and ``hsmc sweep`` (grids and Monte-Carlo on Dask)."""

from __future__ import annotations

from typing import Annotated

import typer

from ._app import EXIT_FAILED, app, console, fail, parse_params, print_json, warn, wrote
from .options import (
    ControllerOpt,
    ControlPeriodOpt,
    DisturbanceOpt,
    DtOpt,
    GainsOpt,
    JsonOpt,
    LimitAntiWindupOpt,
    OverwriteOpt,
    ParamOpt,
    PlotOpt,
    ProgressOpt,
    SeedOpt,
    SingularPolicyOpt,
    SwitchOpt,
    SystemArg,
    TFinalOpt,
    UMaxOpt,
    X0Opt,
)
from .paths import FIGURE_SUFFIXES, distinct, output_dir, output_file
from .setup import (
    board_record,
    build_loops_ahead,
    build_setup,
    check_workers,
    given_on_command_line,
    law_limit,
    switch_or_default,
)

#: Default switching function of the map and sweep tools (sat keeps dt = 1e-3 honest).
ROA_SWITCH = "sat:0.05"


def _split(items):
    """Repeatable options that may also hold several space-separated entries."""
    return [part for item in items or [] for part in item.split()]


def _fixed(items) -> dict:
    return parse_params(_split(items), "--fixed")


def _unique(entries, option: str) -> None:
    """Refuse a coordinate named twice (the last one would silently win)."""
    names = [e[0] for e in entries]
    twice = sorted({n for n in names if names.count(n) > 1})
    if twice:
        fail(f"{option} names {twice} more than once; give each coordinate once")


def _paper_markers(system_name: str, grid_names) -> dict:
    """The paper's initial states of this system projected on the map's two coordinates."""
    from ..control import DEFAULTS

    idx = [int(n[1]) - 1 for n in grid_names]
    out = {}
    for (_ctrl, sysname), (_, x0, source) in DEFAULTS.items():
        if sysname == system_name and source.startswith("paper"):
            out[source.split(",")[-1].strip()] = (x0[idx[0]], x0[idx[1]])
    return out


#: The options of ``roa`` a board sets (``--board``): given with it they are refused.
ROA_BOARD_SETS = {"control_period": "--control-period", "u_max": "--u-max"}


def _roa_board(board, given: dict):
    """The ``--board`` record of ``roa`` (None without one), or exit 2: a bad board, or
    options the board sets given beside it (as ``simulate`` refuses them)."""
    clash = [flag for name, flag in ROA_BOARD_SETS.items() if given.get(name) is not None]
    return board_record(board, clash)


@app.command("roa")
def roa_cmd(
    ctx: typer.Context,
    system: SystemArg,
    controller: ControllerOpt = None,
    grid: Annotated[
        list[str] | None,
        typer.Option(
            help="NAME=LO:HI:N for two of x1..x4 or the coordinates' names (hsmc systems), "
            "in the state's units (repeat, or both in one quoted value; default "
            "x1=-1:1:201 x3=-1:1:201)"
        ),
    ] = None,
    fixed: Annotated[
        list[str] | None, typer.Option(help="NAME=VALUE for the other coordinates (default 0)")
    ] = None,
    samples: Annotated[
        int, typer.Option(help="instead of a map: N random initial states in the --box")
    ] = 0,
    box: Annotated[
        list[str] | None,
        typer.Option(help="NAME=LO:HI of the sampled box (x1..x4; a missing one is 0)"),
    ] = None,
    seed: SeedOpt = 0,
    t_final: TFinalOpt = 5.0,
    dt: DtOpt = 1e-3,
    control_period: ControlPeriodOpt = None,
    switch: SwitchOpt = None,
    disturbance: DisturbanceOpt = "none",
    param: ParamOpt = None,
    out: Annotated[
        str | None, typer.Option(help="write the map (or the samples) to FILE.nc (NetCDF)")
    ] = None,
    plot: PlotOpt = None,
    overwrite: OverwriteOpt = False,
    progress: ProgressOpt = True,
    json_out: JsonOpt = False,
    u_max: UMaxOpt = None,
    anti_windup: LimitAntiWindupOpt = True,
    singular_policy: SingularPolicyOpt = None,
    gains: GainsOpt = None,
    board: Annotated[
        str | None,
        typer.Option(
            metavar="NAME|FILE",
            help="run every case through the board's loop: a preset (ideal, pendubot-2048, "
            "stand-imu) or a TOML / JSON board file (docs/hardware.md): its sensors, "
            "estimator, rate, delay and actuator; the law is told its u_max (anti-windup on). "
            "Each case runs to --t-final (>= 2 s) and is converged when both angles stayed "
            "within the board's resolution band over the last 2 s, as simulate --board says",
        ),
    ] = None,
):
    """Region of attraction: a labelled map over two initial-state coordinates (converged /
    diverged / singular / finished, settling time), or the converged fraction of random
    initial states with its 95% Wilson interval."""
    import numpy as np

    from ..analysis.progress import progress_bar
    from ..analysis.roa import parse_range, plot_roa, roa_grid, roa_sample
    from ..analysis.sizes import check_memory, count_cases
    from ..sim import disturbance as disturbances

    build_loops_ahead()

    out = output_file(out, "--out", (".nc",), overwrite=overwrite)
    plot = output_file(plot, "--plot", FIGURE_SUFFIXES, overwrite=overwrite)
    distinct(("--out", out), ("--plot", plot))
    if samples < 0:
        fail(f"--samples must be >= 0, got {samples}")
    params = parse_params(param)
    rec = _roa_board(board, {"control_period": control_period, "u_max": u_max})
    limit = rec.u_max if rec is not None else u_max  # the actuator's: the law is told it
    sysm, ctrl = build_setup(
        system,
        controller,
        params,
        switch,
        gains_file=gains,
        default_switch=ROA_SWITCH,
        **law_limit(limit, anti_windup, asked=given_on_command_line(ctx, "anti_windup")),
        singular_policy=singular_policy,
    )
    controller = ctrl.name
    try:
        dist = disturbances.parse(disturbance)
        kw = dict(t_final=t_final, dt=dt, control_period=control_period, disturbance=dist)
        if rec is not None:
            kw.pop("control_period")
            kw["board"] = rec
        elif u_max is not None:  # the actuator saturates at it
            from ..sim.imperfections import Imperfections

            kw["imperfections"] = Imperfections(u_max=u_max)
        if samples:
            if grid:
                raise ValueError("give either --grid (a map) or --samples with --box")
            if plot:
                raise ValueError("--plot draws maps (--grid); with --samples use --out FILE.nc")
            spans = [parse_range(b, with_count=False) for b in _split(box)]
            _unique(spans, "--box")
            if not spans:
                raise ValueError("--samples needs at least one --box NAME=LO:HI")
            if fixed:
                raise ValueError(
                    "--fixed holds the coordinates a map (--grid) does not span; with "
                    "--samples a coordinate the --box does not name is 0"
                )
            check_memory(samples, "roa samples")
            with progress_bar(samples, "roa samples", enabled=progress) as bar:
                res = roa_sample(
                    sysm,
                    ctrl,
                    {n: (lo, hi) for n, lo, hi in spans},
                    samples,
                    seed,
                    progress=bar,
                    **kw,
                )
            summary = {
                k: res[k]
                for k in ("n", "seed", "box", "counts", "converged_fraction", "wilson", "level")
            }
            summary.update(
                system=system,
                controller=controller,
                **ctrl.options,
                t_final=t_final,
                dt=dt,
                control_period=rec.period if rec is not None else control_period,
                disturbance=disturbance,
                param=params,
                **_limits(rec, limit),
            )
            if out:
                res["dataset"]().to_netcdf(out, engine="scipy")
                summary["out"] = str(out)
            _report(summary, json_out, _units(sysm))
            if out:
                wrote(out, "samples", json_out=json_out)
            return
        if box:
            raise ValueError(
                f"--box {' '.join(box)!r} is the box of --samples N random initial states; "
                "a map spans --grid NAME=LO:HI:N"
            )
        ranges = [parse_range(g) for g in _split(grid)] or [
            ("x1", -1.0, 1.0, 201),
            ("x3", -1.0, 1.0, 201),
        ]
        _unique(ranges, "--grid")
        # a coordinate's name ("theta", "theta'") or x1..x4
        grid_d = {f"x{sysm.state_index(n) + 1}": (lo, hi, k) for n, lo, hi, k in ranges}
        fix = {f"x{sysm.state_index(n) + 1}": v for n, v in _fixed(fixed).items()}
        for n in ("x1", "x2", "x3", "x4"):
            if n not in grid_d and n not in fix:
                fix[n] = 0.0
        total = count_cases([k for *_, k in ranges], "roa grid")
        check_memory(total, "roa grid")  # before the progress bar: nothing is started
        with progress_bar(total, "roa map", enabled=progress) as bar:
            ds = roa_grid(sysm, ctrl, grid_d, fix, progress=bar, **kw)
    except ValueError as e:
        fail(str(e))
    names = list(grid_d)
    status = ds["status"].values
    counts = {
        name: int(np.sum(status == i))
        for i, name in enumerate(("finished", "converged", "diverged", "singular"))
    }
    markers = _paper_markers(system, names)
    at = {}
    # only the paper's states that lie inside the map (nearest cell of one outside is no answer)
    markers = {
        label: (a, b)
        for label, (a, b) in markers.items()
        if grid_d[names[0]][0] <= a <= grid_d[names[0]][1]
        and grid_d[names[1]][0] <= b <= grid_d[names[1]][1]
    }
    for label, (a, b) in markers.items():
        cell = ds.sel({names[0]: a, names[1]: b}, method="nearest")
        at[label] = {
            names[0]: float(a),
            names[1]: float(b),
            "status": ("finished", "converged", "diverged", "singular")[int(cell["status"])],
        }
    summary = {
        "system": system,
        "controller": controller,
        **ctrl.options,
        "grid": {n: list(v) for n, v in grid_d.items()},
        "fixed": fix,
        "t_final": t_final,
        "dt": dt,
        "control_period": rec.period if rec is not None else control_period,
        "disturbance": disturbance,
        "param": params,
        **_limits(rec, limit),
        "counts": counts,
        "converged_fraction": counts["converged"] / status.size,
        "paper_x0_cells": at,
    }
    # the figure first: a map is written only once everything it reports is drawn
    if plot:
        plot_roa(ds, sysm, ctrl, plot, markers=markers)
        summary["plot"] = str(plot)
    if out:
        ds.to_netcdf(out, engine="scipy")
        summary["out"] = str(out)
    _report(summary, json_out, _units(sysm))
    for path, what in ((plot, "plot"), (out, "map")):
        if path:
            wrote(path, what, json_out=json_out)


def _units(sysm) -> dict:
    """``x1..x4`` and the coordinates' names -> their units, for the human tables."""
    names = [f"x{i + 1}" for i in range(4)]
    return dict(zip(names, sysm.state_units, strict=True)) | dict(
        zip(sysm.state_names, sysm.state_units, strict=True)
    )


def _limits(rec, limit) -> dict:
    """The actuator's limit of a run and its board (with the band it is judged by)."""
    from ..analysis.roa import BAND_TIME

    out = {"actuator_u_max": limit}
    if rec is not None:
        b1, b3 = rec.band
        out["board"] = rec.describe()
        out["band"] = {"x1": b1, "x3": b3, "over_s": BAND_TIME, "rule": rec.band_rule}
    return out


def _report(summary: dict, json_out: bool, units=None):
    if json_out:
        print_json(summary)
        return
    from rich.markup import escape
    from rich.table import Table

    from .format import num, summary_rows

    table = Table(
        title=escape(
            f"{summary.get('system')} {summary.get('controller')} ({summary.get('switch', '')})"
        ),
    )
    table.add_column(escape("quantity [unit]"))
    table.add_column("value")
    rows = dict(summary)
    if isinstance(rows.get("board"), dict):  # the whole record is in --json; here what it is
        v = rows["board"]
        rows["board"] = f"{v['name']} ({v['rate_hz']:g} Hz, estimator {v['estimator']['kind']})"
    if isinstance(rows.get("band"), dict):
        v = rows["band"]
        rows["band"] = (
            f"|x1| <= {v['x1']:.3g}, |x3| <= {v['x3']:.3g} rad over the last "
            f"{v['over_s']:g} s ({v['rule']})"
        )
    for label, text in summary_rows(rows, units):
        table.add_row(escape(label), escape(text))
    console.print(table)
    for name, rows in summary.get("by_axis", {}).items():
        axis = Table(title=f"converged fraction by {name}")
        for col in (f"{name}{f' [{units[name]}]' if units and name in units else ''}",
                    "converged [fraction]", "cases [count]"):  # fmt: skip
            axis.add_column(escape(col), justify="right")
        for value, frac, n in rows:
            axis.add_row(num(value), "-" if frac is None else f"{frac:.3f}", str(n))
        console.print(axis)


@app.command("sweep")
def sweep_cmd(
    system: SystemArg,
    out: Annotated[
        str,
        typer.Option(
            help="Zarr store (a folder) of the results; never a folder hsmc did not create"
        ),
    ],
    controller: ControllerOpt = "pfl-smc",
    axis: Annotated[
        list[str] | None,
        typer.Option(
            help="grid axis: NAME=LO:HI:N or NAME=V1,V2 (x1..x4, plant.P, gain.G, dist.P), "
            "poles=-7,-8,-9/-4,-5,-6, switch=sgn,sat:0.05; with --samples: NAME=LO:HI"
        ),
    ] = None,
    samples: Annotated[
        int, typer.Option(help="Monte-Carlo: N cases, each --axis uniform in [LO, HI]")
    ] = 0,
    seed: SeedOpt = 0,
    x0: X0Opt = None,
    t_final: TFinalOpt = 5.0,
    dt: DtOpt = 1e-3,
    control_period: ControlPeriodOpt = None,
    switch: SwitchOpt = None,
    disturbance: DisturbanceOpt = "none",
    param: ParamOpt = None,
    chunk: Annotated[
        int | None,
        typer.Option(
            help="cases per chunk (one Dask task each; the progress moves as chunks finish) "
            "[default: cases / 16, at most 1000]"
        ),
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(
            help="tcp://HOST:PORT of a Dask scheduler, 'serial' (this process), default: a "
            "local cluster on this machine's cores"
        ),
    ] = None,
    workers: Annotated[int | None, typer.Option(help="local cluster workers")] = None,
    resume: Annotated[
        bool, typer.Option(help="continue the store: skip finished chunks, redo damaged ones")
    ] = False,
    overwrite: Annotated[
        bool, typer.Option(help="replace an existing hsmc store (never another folder)")
    ] = False,
    progress: ProgressOpt = True,
    json_out: JsonOpt = False,
):
    """Sweep a closed loop over a grid or Monte-Carlo draws of plant mismatch, gains, poles,
    switching function, disturbance and initial state; chunks run on Dask and stream into a
    resumable Zarr store."""
    from dataclasses import replace

    from ._app import require_extra

    require_extra("dask", "hsmc sweep", None if scheduler != "serial" else ("zarr",))
    from ..analysis.distributed import run_sweep
    from ..analysis.progress import progress_bar
    from ..analysis.sizes import count_cases
    from ..analysis.sweep import MAX_DEFAULT_CHUNK, SweepSpec, default_chunk, parse_axis

    output_dir(out)
    check_workers(workers)
    if resume and overwrite:
        fail("give --resume (continue the store) or --overwrite (start again), not both")
    params = parse_params(param)
    switch = switch_or_default(controller or "pfl-smc", switch, ROA_SWITCH)
    sysm, _ = build_setup(system, controller, params, switch)  # clear errors for names, gains
    try:
        axes = [parse_axis(a, monte_carlo=samples > 0) for a in _split(axis)]
        # a coordinate's name ("theta", "theta'") for x1..x4; the others as they are
        axes = [[f"x{sysm.state_index(n) + 1}" if n in sysm.state_names else n, v] for n, v in axes]
        if not samples:
            count_cases([len(v) for _, v in axes], "sweep grid")  # before the spec is built
        spec = SweepSpec(
            system,
            controller,
            axes=axes,
            samples=samples,
            seed=seed,
            params=params,
            switch=switch,
            disturbance=disturbance,
            x0=None if x0 is None else list(x0),
            t_final=t_final,
            dt=dt,
            control_period=control_period,
            chunk=MAX_DEFAULT_CHUNK if chunk is None else chunk,
        )
        if chunk is None:
            spec = replace(spec, chunk=default_chunk(spec.n_cases))
        from ..analysis.sweep import setup

        setup(spec)
        with progress_bar(spec.n_cases, "sweep", enabled=progress) as bar:
            summary = run_sweep(
                spec,
                out,
                scheduler=scheduler,
                n_workers=workers,
                resume=resume,
                overwrite=overwrite,
                progress=bar,
            )
    except ValueError as e:
        fail(str(e))
    except RuntimeError as e:
        fail(str(e), EXIT_FAILED)
    summary.update(system=system, controller=controller, switch=switch)
    _report(summary, json_out, _units(sysm))
    for name in summary.get("recreated_arrays", []):
        warn(f"the store had no {name} array: made again, its chunks recomputed")
    n = summary.get("partial_writes_removed", 0)
    if n:
        warn(f"removed {n} unfinished Zarr write{'s' * (n != 1)} (*.partial) a stopped run left")
    for entry in summary.get("damaged_recomputed", []):
        warn(f"damaged and recomputed: {entry}")
    for entry in summary.get("damaged", []):
        warn(f"damaged, not counted: {entry}")
    wrote(out, "sweep store", json_out=json_out)
