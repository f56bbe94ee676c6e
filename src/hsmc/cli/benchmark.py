"""``hsmc benchmark``: the robustness benchmark of :mod:`hsmc.analysis.benchmark`."""

from __future__ import annotations

from typing import Annotated

import typer
from rich.table import Table

from ._app import app, console, err_console, fail, print_json
from .format import num
from .options import checked_seed
from .paths import results_dir
from .setup import board_record, build_loops_ahead, build_setup

#: What ``--out DIR`` writes.
OUT_FILES = ("benchmark.nc", "benchmark.md", "benchmark.png", "benchmark.json")


@app.command("benchmark")
def benchmark_cmd(
    system: Annotated[str, typer.Argument(help="a built-in system (hsmc systems)")],
    controllers: Annotated[
        str | None,
        typer.Option(
            help="comma-separated names, e.g. pfl-smc,smc-smc,lqr,switching,classic-hsmc "
            "(default: every controller with defaults for the system)"
        ),
    ] = None,
    quick: Annotated[
        bool, typer.Option(help="fewer states, values and samples, 5 s horizon (CI, a first look)")
    ] = False,
    seed: Annotated[
        int,
        typer.Option(help="seed of the states, noise, pulses, ROA samples", callback=checked_seed),
    ] = 0,
    out: Annotated[
        str | None,
        typer.Option(
            help="folder for benchmark.nc (every run), benchmark.md, benchmark.png, benchmark.json"
        ),
    ] = None,
    overwrite: Annotated[bool, typer.Option(help="replace earlier results in --out")] = False,
    gains: Annotated[
        list[str] | None,
        typer.Option(
            "--gains",
            help="add the design of a gains FILE (as `hsmc tune --out` writes; repeatable)",
        ),
    ] = None,
    predictor: Annotated[
        bool,
        typer.Option(
            help="carry the delayed estimate over the delay on the law's model in the delay "
            "and board categories (every law the same way)"
        ),
    ] = False,
    board: Annotated[
        list[str] | None,
        typer.Option(
            metavar="NAME|FILE",
            help="the board category's boards: a preset (ideal, pendubot-2048, stand-imu) or "
            "a TOML / JSON board file (docs/hardware.md), repeatable (default: every preset "
            "shipped); each runs its whole pipeline, the law told its u_max",
        ),
    ] = None,
    progress: Annotated[bool, typer.Option(help="progress bar on stderr")] = True,
    json_out: Annotated[bool, typer.Option("--json", help="print one JSON object")] = False,
):
    """Robustness benchmark of stabilization at the upright, one factor at a time.

    Per controller: the success fraction in each category (model, measurement_noise,
    torque_noise, responsiveness, delay, perturbation, torque_limit, sample_rate, board: each
    shipped board preset's whole pipeline), their mean
    (robustness), the converged fraction over a 4-D box of initial states with its 95% Wilson
    interval, and the nominal metrics. The protocol is in docs/benchmark.md.
    """
    from .. import systems
    from ..analysis import benchmark as bm
    from ..analysis.progress import progress_bar

    build_loops_ahead()

    try:
        plant = systems.get(system)
    except ValueError as e:
        fail(str(e))
    names = None
    if controllers is not None:
        names = [c.strip() for c in controllers.split(",") if c.strip()]
        if not names:
            fail(f"--controllers {controllers!r} names no controller")
    out_dir = results_dir(out, OUT_FILES, overwrite) if out else None
    try:
        ctrls = bm.resolve(plant, bm.default_controllers(plant) if names is None else names)
        if gains:
            ctrls += [build_setup(system, None, {}, None, gains_file=f)[1] for f in gains]
        protocol = bm.QUICK if quick else bm.FULL
        if predictor or board:
            from dataclasses import replace

            recs = _boards(board) if board else protocol.boards
            protocol = replace(protocol, predictor=predictor or protocol.predictor, boards=recs)
        total = bm.count_runs(plant, protocol) * len(ctrls)
        with progress_bar(total, f"benchmark {system}", unit="runs", enabled=progress) as bar:
            res = bm.run_benchmark(
                plant, ctrls, seed=seed, protocol=protocol, progress=lambda done, _n: bar(done)
            )
    except ValueError as e:
        fail(str(e))
    summary = res.to_json()
    if out_dir is not None:
        import json

        try:
            res.to_xarray().to_netcdf(out_dir / "benchmark.nc")
            (out_dir / "benchmark.md").write_text(bm.markdown(res))
            bm.plot(res, out_dir / "benchmark.png")
            (out_dir / "benchmark.json").write_text(json.dumps(summary, indent=1))
        except OSError as e:
            fail(f"cannot write the results to --out {out!r}: {e}")
        summary["out"] = [str(out_dir / name) for name in OUT_FILES]
    if json_out:
        print_json(summary)
        return
    table = Table(title=f"hsmc benchmark {system} (seed {seed}, {res.wall_s:.1f} s)")
    table.add_column("controller")
    for c in bm.CATEGORIES:
        table.add_column(c.replace("_", " "), justify="right")
    table.add_column("robustness", justify="right")
    table.add_column("ROA box [95% CI]", justify="right")
    for c in res.controllers:
        lo, hi = res.roa_wilson[c]
        table.add_row(
            c,
            *(num(res.scores[c][k], ".2f") for k in bm.CATEGORIES),
            num(res.robustness[c], ".3f"),
            f"{num(res.roa_fraction[c], '.3f')} [{num(lo, '.3f')}, {num(hi, '.3f')}]",
        )
    console.print(table)
    for c in res.controllers:
        m = res.nominal[c]
        ts = "-" if m["settling_time"] is None else f"{m['settling_time']:.3g} s"
        console.print(
            f"  {c} nominal: success {num(m['success_fraction'], '.2f')}, settling {ts}, "
            f"peak |u| {num(m['max_abs_u'], '.3g')} N m, energy "
            f"{num(m['control_energy'], '.3g')}, TV(u) {num(m['total_variation_u'], '.3g')} N m",
            highlight=False,
        )
    for note in res.notes:
        console.print(f"  note: {note}", highlight=False)
    for line in bm.left_out_lines(res.left_out):
        console.print(f"  left out: {line}", highlight=False)
    if out_dir is not None:
        err_console.print(f"wrote {', '.join(summary['out'])}", highlight=False)


def _boards(names) -> tuple:
    """The ``--board`` records (exit 2 naming a bad one, as ``simulate --board``)."""
    return tuple(board_record(name) for name in names)
