"""``hsmc reproduce``, ``hsmc experiments`` and ``hsmc animate``."""

from __future__ import annotations

import math
from typing import Annotated

import typer
from rich.markup import escape

from ._app import EXIT_FAILED, app, console, err_console, fail, parse_params, print_json
from .options import (
    CONTROLLERS,
    DisturbanceOpt,
    DtOpt,
    OverwriteOpt,
    ParamOpt,
    ProgressOpt,
    SwitchOpt,
    TFinalOpt,
    X0Opt,
)
from .paths import output_file, results_dir
from .setup import build_loops_ahead, build_setup

#: Frames per second ``animate`` accepts (a GIF frame lasts at least 10 ms).
FPS_RANGE = (1, 100)
#: Most frames ``animate`` draws in one GIF.
MAX_FRAMES = 5000


@app.command("reproduce")
def reproduce_cmd(
    out: Annotated[
        str, typer.Option(help="output folder for the figures and report.md")
    ] = "results",
    fmt: Annotated[str, typer.Option("--format", help="png | svg | pdf")] = "png",
    only: Annotated[
        list[str] | None,
        typer.Option(
            help="an experiment (fig5-6), a figure (fig5) or remark4 (the Remark 4 check) to "
            "run, nothing else (repeatable; default all)"
        ),
    ] = None,
    t_final: Annotated[
        float | None,
        typer.Option(
            help="shorten every horizon to this many seconds (a quick look; claims may fail)"
        ),
    ] = None,
    overwrite: OverwriteOpt = False,
    progress: ProgressOpt = True,
    check_claims: Annotated[
        bool,
        typer.Option(
            "--check-claims",
            help="exit 1 when one of the paper's claims checked in the report does not hold",
        ),
    ] = False,
):
    """Run every experiment of the paper; write its figures and report.md.

    A claim of the paper that the run does not confirm is a finding, not a failed run: it is
    listed (and in claims.json) and the command exits 0, unless ``--check-claims`` asks for
    exit 1 then. A run that breaks down (bad input, unwritable output) exits 2.
    """
    from ..paper import reproduce
    from ..paper.figures import names
    from ..paper.reproduce import select

    build_loops_ahead()

    if fmt not in ("png", "svg", "pdf"):
        fail(f"--format {fmt!r}: accepted: png, svg, pdf")
    if t_final is not None and not (math.isfinite(t_final) and t_final > 0):
        fail(f"--t-final must be a positive number of seconds, got {t_final}")
    try:
        files = [f"{n}.{fmt}" for e in select(only) for n in names(e)]
    except ValueError as e:
        fail(str(e))
    results_dir(out, [*files, "report.md", "claims.json"], overwrite)

    try:
        rep = reproduce(out, fmt=fmt, only=only, t_final=t_final, progress=progress)
    except ValueError as e:
        fail(str(e))
    except OSError as e:
        fail(f"cannot write the results to --out {out!r}: {e}")
    console.print(
        f"wrote {len(rep.figures)} figures and {rep.report} in {rep.wall_s:.1f} s", highlight=False
    )
    for c in rep.claims:
        mark = "[green]holds[/]" if c.holds else f"[bold red]{escape(c.verdict)}[/]"
        console.print(
            f"  {escape(c.figure)}: {escape(c.statement)}: {mark}, margin {c.margin:+.3g} "
            f"({escape(c.evidence)})"
        )
    if not rep.ok:
        failed = sum(not c.holds for c in rep.claims)
        err_console.print(
            f"{failed} of the paper's {len(rep.claims)} checked claims do not hold "
            "(does not hold, undecided, or decided by construction): see the report"
        )
        if check_claims:
            raise typer.Exit(EXIT_FAILED)


@app.command("experiments")
def experiments_cmd(
    json_out: Annotated[bool, typer.Option("--json", help="JSON output")] = False,
):
    """List the paper's experiments: system, x(0), horizon, step, runs."""
    from rich.table import Table

    from ..paper import EXPERIMENTS

    rows = [e.describe() for e in EXPERIMENTS]
    if json_out:
        print_json(rows)
        return
    for r in rows:
        table = Table(title=f"{r['key']} ({', '.join(r['figures'])}): {r['title']}")
        for col in ("run", "controller", "disturbance", "gains changed"):
            table.add_column(col)
        for run in r["runs"]:
            table.add_row(
                run["label"],
                run["controller"],
                run["disturbance"],
                ", ".join(f"{k}={v:g}" for k, v in run["gains"].items()) or "-",
            )
        console.print(table)
        period = r["control_period"]
        console.print(
            f"  {r['system']}, x(0) = {[round(v, 4) for v in r['x0']]}, "
            f"{r['t_final']:g} s, dt = {r['dt']:g} s"
            + (f", controller every {period:g} s" if period else "")
            + f"; {r['note']}",
            markup=False,
        )


@app.command("animate")
def animate_cmd(
    system: Annotated[str, typer.Argument(help="a built-in system (hsmc systems)")],
    out: Annotated[str, typer.Option(help="the GIF to write")] = "animation.gif",
    controller: Annotated[
        str,
        typer.Option(
            metavar="NAME",
            help=f"the controller: {' | '.join(CONTROLLERS)} (default smc-smc here: the "
            "README's GIF; every other command defaults to pfl-smc)",
        ),
    ] = "smc-smc",
    x0: X0Opt = None,
    t_final: TFinalOpt = 4.0,
    dt: DtOpt = 1e-4,
    switch: SwitchOpt = None,
    disturbance: DisturbanceOpt = "none",
    param: ParamOpt = None,
    fps: Annotated[
        int, typer.Option(help=f"frames per second, {FPS_RANGE[0]} to {FPS_RANGE[1]}")
    ] = 25,
    overwrite: OverwriteOpt = False,
):
    """Simulate a run and draw the moving links as a GIF."""
    from .. import control
    from ..paper.animation import SYSTEMS, animate
    from ..sim import disturbance as disturbances
    from ..sim import simulate

    build_loops_ahead()

    out = output_file(out, "--out", (".gif",), overwrite=overwrite)
    if system not in SYSTEMS:
        fail(f"cannot animate system {system!r}; accepted: {', '.join(SYSTEMS)}")
    if not FPS_RANGE[0] <= fps <= FPS_RANGE[1]:
        fail(f"--fps must be in [{FPS_RANGE[0]}, {FPS_RANGE[1]}], got {fps}")
    if math.isfinite(t_final) and t_final * fps > MAX_FRAMES:
        fail(
            f"--t-final {t_final:g} s at --fps {fps} is {t_final * fps:.0f} frames, more than "
            f"{MAX_FRAMES}; lower --fps or --t-final"
        )
    sysm, ctrl = build_setup(system, controller, parse_params(param), switch)
    start = list(x0) if x0 is not None else list(control.paper_x0(system, controller))
    try:
        traj = simulate(
            sysm, ctrl, start, t_final=t_final, dt=dt, disturbance=disturbances.parse(disturbance)
        )
        path = animate(traj, out, fps=fps, params=sysm.params)
    except ValueError as e:
        fail(str(e))
    except OSError as e:
        fail(f"cannot write the animation to --out {str(out)!r}: {e}")
    console.print(f"wrote {path} ({traj.status}: {traj.reason})", markup=False)
    if not traj.ok:
        raise typer.Exit(EXIT_FAILED)
