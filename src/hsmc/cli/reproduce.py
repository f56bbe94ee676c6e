"""``hsmc reproduce``, ``hsmc experiments`` and ``hsmc animate``."""

from __future__ import annotations

from typing import Annotated

import typer
from rich.table import Table

from .. import control
from ._app import EXIT_FAILED, app, console, err_console, fail, parse_params, print_json


@app.command("reproduce")
def reproduce_cmd(
    out: Annotated[
        str, typer.Option(help="output folder for the figures and report.md")
    ] = "results",
    fmt: Annotated[str, typer.Option("--format", help="png | svg | pdf")] = "png",
    only: Annotated[
        list[str] | None,
        typer.Option(
            help="an experiment (fig5-6) or figure (fig5) to run (repeatable; default all)"
        ),
    ] = None,
    t_final: Annotated[
        float | None,
        typer.Option(
            help="shorten every horizon to this many seconds (a quick look; claims may fail)"
        ),
    ] = None,
    progress: Annotated[bool, typer.Option(help="progress bar on stderr")] = True,
):
    """Run every experiment of the paper; write its figures and report.md.

    Exits 1 if one of the paper's claims checked in the report does not hold.
    """
    from ..paper import reproduce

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
        mark = "[green]holds[/]" if c.holds else "[bold red]does not hold[/]"
        console.print(f"  {c.figure}: {c.statement}: {mark} ({c.evidence})", highlight=False)
    if not rep.ok:
        err_console.print("some of the paper's claims do not hold: see the report", highlight=False)
        raise typer.Exit(EXIT_FAILED)


@app.command("experiments")
def experiments_cmd(
    json_out: Annotated[bool, typer.Option("--json", help="JSON output")] = False,
):
    """List the paper's experiments: system, x(0), horizon, step, runs."""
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
            highlight=False,
        )


@app.command("animate")
def animate_cmd(
    system: Annotated[str, typer.Argument(help="pendubot | furuta")],
    out: Annotated[str, typer.Option(help="the GIF to write")] = "animation.gif",
    controller: Annotated[str, typer.Option(help="a controller name")] = "smc-smc",
    x0: Annotated[
        tuple[float, float, float, float] | None,
        typer.Option(help="initial plant state (default: the paper's)"),
    ] = None,
    t_final: Annotated[float, typer.Option(help="horizon [s]")] = 4.0,
    dt: Annotated[float, typer.Option(help="fixed RK4 step [s]")] = 1e-4,
    switch: Annotated[str, typer.Option(help="sgn | sat:EPS | tanh:EPS")] = "sgn",
    disturbance: Annotated[str, typer.Option(help="none | paper-sin | ...")] = "none",
    param: Annotated[list[str] | None, typer.Option(help="NAME=VALUE gain (repeatable)")] = None,
    fps: Annotated[int, typer.Option(help="frames per second")] = 25,
):
    """Simulate a run and draw the moving links as a GIF."""
    from ..paper.animation import SYSTEMS, animate
    from ..sim import disturbance as disturbances
    from ..sim import simulate
    from .simulate import build_setup

    if system not in SYSTEMS:
        fail(f"cannot animate system {system!r}; accepted: {', '.join(SYSTEMS)}")
    sysm, ctrl = build_setup(system, controller, parse_params(param), switch)
    start = list(x0) if x0 is not None else list(control.paper_x0(system, controller))
    try:
        traj = simulate(
            sysm, ctrl, start, t_final=t_final, dt=dt, disturbance=disturbances.parse(disturbance)
        )
        path = animate(traj, out, fps=fps)
    except ValueError as e:
        fail(str(e))
    except OSError as e:
        fail(f"cannot write the animation to --out {out!r}: {e}")
    console.print(f"wrote {path} ({traj.status}: {traj.reason})", highlight=False)
    if not traj.ok:
        raise typer.Exit(EXIT_FAILED)
