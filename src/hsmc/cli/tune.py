"""``hsmc tune``: gains that maximize the region of attraction or the robustness score.

``--u-max`` means what it means in every command (docs/hardware.md, "One meaning of
--u-max"): the actuator saturates at it and the law is told it, its anti-windup acting;
``--no-anti-windup`` keeps it from the law. A ``--board``'s ``u_max`` means the same.
"""

from __future__ import annotations

from typing import Annotated

import typer

from .options import (
    ControllerOpt,
    DtOpt,
    GainsOpt,
    JsonOpt,
    LimitAntiWindupOpt,
    ParamOpt,
    ProgressOpt,
    SeedOpt,
    SingularPolicyOpt,
    SwitchOpt,
    SystemArg,
    TFinalOpt,
    UMaxOpt,
)
from .setup import (
    board_record,
    build_loops_ahead,
    build_setup,
    check_workers,
    given_on_command_line,
    law_limit,
)

#: Files ``hsmc tune --out DIR`` writes.
OUT_FILES = ("gains.json", "history.nc", "objective.png", "roa_before.png", "roa_after.png")


def _write_out(path, res, system, map_points: int, batch_kw: dict) -> dict:
    """The gains file, the history (NetCDF), the objective plot and the ROA maps."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    from ..analysis.roa import plot_roa, roa_grid
    from ..control.gains_file import save_gains

    files = {}
    files["gains"] = str(
        save_gains(
            path / "gains.json",
            res.after,
            note={
                "objective": res.objective,
                "objective_before": res.objective_before,
                "objective_after": res.objective_after,
                "fresh_sample": res.fresh,
            },
        )
    )
    res.history_dataset().to_netcdf(path / "history.nc", engine="scipy")
    files["history"] = str(path / "history.nc")
    h = res.history
    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    ev = np.arange(h["objective"].size)
    ok = h["feasible"]
    ax.plot(ev[ok], h["objective"][ok], ".", ms=4, label="candidate")
    ax.plot(
        ev[~ok],
        np.zeros(int(np.sum(~ok))),
        "x",
        color="0.6",
        ms=4,
        label="infeasible: breaks (10)/(45), not simulated (drawn at 0)",
    )
    best = np.fmax.accumulate(np.where(ok, h["objective"], -np.inf))
    ax.step(ev, best, where="post", color="k", label="best so far")
    ax.set_xlabel("evaluation")
    ax.set_ylabel(f"{res.objective} objective")
    ax.set_title(
        f"{system.name}, {res.after.name}: {res.objective_before:.3f} -> "
        f"{res.objective_after:.3f} (fresh sample {res.fresh['before']:.3f} -> "
        f"{res.fresh['after']:.3f})",
        fontsize=9,
    )
    ax.legend(fontsize=8)
    fig.savefig(path / "objective.png", dpi=120)
    plt.close(fig)
    files["objective_plot"] = str(path / "objective.png")
    box = res.settings["box"]
    grid = {n: (box[n][0], box[n][1], map_points) for n in ("x1", "x3")}
    for label, ctrl in (("before", res.before), ("after", res.after)):
        ds = roa_grid(system, ctrl, grid, {"x2": 0.0, "x4": 0.0}, **batch_kw)
        fig = plot_roa(ds, system, ctrl, path / f"roa_{label}.png")
        plt.close(fig)
        files[f"roa_{label}"] = str(path / f"roa_{label}.png")
    return files


def _register():
    from ._app import EXIT_FAILED, app, console, err_console, fail, parse_params, print_json

    @app.command("tune")
    def tune_cmd(
        ctx: typer.Context,
        system: SystemArg,
        controller: ControllerOpt = None,
        objective: Annotated[str, typer.Option(help="roa | robustness | weighted")] = "roa",
        budget: Annotated[int, typer.Option(help="evaluations of candidate gains")] = 200,
        seed: SeedOpt = 0,
        samples: Annotated[int, typer.Option(help="initial states of the tuning sample")] = 300,
        fresh_samples: Annotated[
            int, typer.Option(help="states of the fresh re-measurement (seed + 1)")
        ] = 3000,
        box: Annotated[
            list[str] | None,
            typer.Option(
                help="NAME=LO:HI of the sampled box (default |x1|,|x3| <= 0.6, |x2|,|x4| <= 0.5)"
            ),
        ] = None,
        search: Annotated[
            str | None,
            typer.Option(help="comma-separated gains to search (default: the law's, and eps)"),
        ] = None,
        inner: Annotated[
            str, typer.Option(help="poles (alpha, c1, c2 placed from -p1, -p2, -p3) | direct")
        ] = "poles",
        mu2: Annotated[
            float | None, typer.Option(help="require Corollary 1's (45) with this mu2")
        ] = None,
        weight: Annotated[float, typer.Option(help="weight of the roa in 'weighted'")] = 0.5,
        sigma0: Annotated[float, typer.Option(help="CMA-ES initial step [log10]")] = 0.4,
        popsize: Annotated[int | None, typer.Option(help="CMA-ES population")] = None,
        scheduler: Annotated[
            str,
            typer.Option(
                help="serial (this process, default) | local (a Dask LocalCluster) | "
                "tcp://HOST:PORT"
            ),
        ] = "serial",
        workers: Annotated[int | None, typer.Option(help="local cluster workers")] = None,
        switch: SwitchOpt = None,
        param: ParamOpt = None,
        gains: GainsOpt = None,
        u_max: UMaxOpt = None,
        anti_windup: LimitAntiWindupOpt = True,
        singular_policy: SingularPolicyOpt = None,
        t_final: TFinalOpt = 5.0,
        dt: DtOpt = 1e-3,
        out: Annotated[
            str | None,
            typer.Option(help="DIR: gains.json, history.nc, objective.png, ROA maps"),
        ] = None,
        overwrite: Annotated[bool, typer.Option(help="replace hsmc's files in --out")] = False,
        map_points: Annotated[int, typer.Option(help="points per axis of the ROA maps")] = 61,
        board: Annotated[
            str | None,
            typer.Option(
                help="tune under a board: a preset (ideal, pendubot-2048, stand-imu) or a TOML "
                "/ JSON board file (docs/hardware.md): its pipeline at its rate, the law told "
                "its u_max (anti-windup on; --no-anti-windup: the actuator alone), the "
                "estimator's parameter searched with the gains (docs/tuning.md)"
            ),
        ] = None,
        progress: ProgressOpt = True,
        json_out: JsonOpt = False,
    ):
        """Search the law's gains (CMA-ES) for the largest region of attraction or the best
        robustness score, under the paper's conditions (10)/(26) (and (45) with --mu2);
        the best is re-measured on a fresh sample. docs/tuning.md."""
        from ..analysis.progress import progress_bar
        from ..analysis.roa import parse_range
        from ..analysis.sizes import check_memory, count_cases
        from ..tune import tune
        from .paths import results_dir

        build_loops_ahead()
        from .roa import _split

        check_workers(workers)
        if map_points < 2:
            fail(f"--map-points must be at least 2, got {map_points}")
        if out is not None:  # the maps are drawn after the search: sized before it
            try:
                check_memory(count_cases([map_points, map_points], "tune maps"), "tune maps")
            except ValueError as e:
                fail(f"--map-points {map_points}: {e}")
        if popsize is not None and not 2 <= popsize <= max(budget, 2):
            fail(
                f"--popsize must be in [2, --budget {budget}] (a population larger than the "
                f"budget never completes a generation), got {popsize}"
            )
        if scheduler != "serial":
            from ._app import require_extra

            require_extra("dask", f"hsmc tune --scheduler {scheduler}", ("dask", "distributed"))
        # as simulate --board refuses what the board sets
        board = board_record(board, ["--u-max"] if u_max is not None else [])
        if board is not None and out is not None:
            fail("--out draws the nominal ROA maps; it is not available with --board")
        path = None if out is None else results_dir(out, OUT_FILES, overwrite)
        # the actuator's limit (--u-max or the board's) is told to the law, its anti-windup on
        limit = board.u_max if board is not None else u_max
        told = law_limit(limit, anti_windup, asked=given_on_command_line(ctx, "anti_windup"))
        sysm, ctrl = build_setup(
            system,
            controller,
            parse_params(param),
            switch,
            gains_file=gains,
            default_switch="sat:0.05",
            **told,
            singular_policy=singular_policy,
        )
        kw = dict(t_final=t_final, dt=dt)
        if board is None and u_max is not None:  # the actuator saturates there
            from ..sim.imperfections import Imperfections

            kw["imperfections"] = Imperfections(u_max=u_max)
        try:
            spans = [parse_range(b, with_count=False) for b in _split(box)]
            box_d = {n: (lo, hi) for n, lo, hi in spans} or None
            names = tuple(n.strip() for n in search.split(",") if n.strip()) if search else None
            with progress_bar(budget, "tune", unit="evaluations", enabled=progress) as bar:
                res = tune(
                    sysm,
                    ctrl,
                    objective=objective,
                    budget=budget,
                    seed=seed,
                    box=box_d,
                    n_samples=samples,
                    fresh_samples=fresh_samples,
                    search=names,
                    inner=inner,
                    mu2=mu2,
                    weight=weight,
                    sigma0=sigma0,
                    popsize=popsize,
                    scheduler=scheduler,
                    n_workers=workers,
                    progress=bar,
                    board=board,
                    tell_limit=told["anti_windup"],  # under the board: its u_max, or not
                    **kw,
                )
        except ValueError as e:
            fail(str(e))
        except (RuntimeError, ImportError) as e:
            fail(str(e), EXIT_FAILED)
        summary = res.to_json()
        summary["limit"] = {"actuator_u_max": limit, "law_u_max": res.after.u_max,
                            "anti_windup": res.after.anti_windup}  # fmt: skip
        if path is not None:
            summary["out"] = _write_out(path, res, sysm, map_points, kw)
        if json_out:
            print_json(summary)
            return
        _report(summary, console)
        if res.objective_after <= res.objective_before:
            err_console.print(
                "no candidate beat the starting design on the tuning sample", highlight=False
            )

    return tune_cmd


def _report(s: dict, console) -> None:
    from rich.table import Table

    from .format import num

    fresh = s["fresh_sample"]
    console.print(
        f"[bold]{s['system']}[/] {s['controller']} ({s['switch']}), objective "
        f"{s['objective']}: {num(s['objective_before'], '.4f')} -> "
        f"{num(s['objective_after'], '.4f')} on the tuning sample; fresh sample (seed "
        f"{fresh['seed']}, n = {fresh['n']}): {num(fresh['before'], '.4f')} -> "
        f"{num(fresh['after'], '.4f')}",
        highlight=False,
    )
    table = Table(title=f"{s['evaluations']} evaluations, {s['seconds']:.1f} s")
    table.add_column("gain")
    table.add_column("before", justify="right")
    table.add_column("after", justify="right")
    for k, v in s["gains"].items():
        b = s["gains_before"].get(k)
        table.add_row(k, num(b, ".5g"), num(v, ".5g"))
    console.print(table)
    if s.get("board"):
        b = s["board"]
        est = ", ".join(f"{k}={v}" for k, v in b["estimator"].items())
        console.print(f"  board {b['name']}: estimator {est}", highlight=False)
    for k, v in (s.get("out") or {}).items():
        console.print(f"  {k}: {v}", highlight=False)


tune_cmd = _register()
