"""``hsmc rate-sweep``: the sampled loop over controller rates, with the board's
imperfections."""

from __future__ import annotations

import math
from typing import Annotated

import typer

from ._app import app, console, fail, parse_params, print_json, wrote
from .format import num
from .options import (
    ControllerOpt,
    CountsOpt,
    DelayOpt,
    JsonOpt,
    LimitAntiWindupOpt,
    NoiseOpt,
    NoiseSeedOpt,
    OverwriteOpt,
    ParamOpt,
    PlantParamOpt,
    PlotOpt,
    SwitchOpt,
    SystemArg,
    TauOpt,
    TFinalOpt,
    UMaxOpt,
    VelocityOpt,
)
from .paths import FIGURE_SUFFIXES, output_file
from .setup import (
    build_loops_ahead,
    build_setup,
    check_plant_params,
    given_on_command_line,
    imperfections,
    law_limit,
)


@app.command("rate-sweep")
def rate_sweep_cmd(
    ctx: typer.Context,
    system: SystemArg,
    controller: ControllerOpt = "pfl-smc",
    rates: Annotated[
        str, typer.Option(help="controller rates [Hz], comma-separated")
    ] = "20,50,100,200,500,1000,2000",
    t_final: TFinalOpt = 5.0,
    dt_max: Annotated[float, typer.Option(help="largest plant RK4 step [s], > 0")] = 1e-4,
    tail: Annotated[
        float, typer.Option(help="final window for offset and ripple [s], in (0, t_final]")
    ] = 1.0,
    switch: SwitchOpt = None,
    param: ParamOpt = None,
    plant_param: PlantParamOpt = None,
    noise: NoiseOpt = None,
    counts_per_rev: CountsOpt = None,
    velocity: VelocityOpt = "measured",
    delay: DelayOpt = 0,
    u_max: UMaxOpt = None,
    anti_windup: LimitAntiWindupOpt = True,
    tau: TauOpt = 0.0,
    seed: NoiseSeedOpt = 0,
    plot: PlotOpt = None,
    overwrite: OverwriteOpt = False,
    json_out: JsonOpt = False,
    markdown: Annotated[bool, typer.Option(help="print the table as Markdown")] = False,
):
    """The closed loop at each controller rate (zero-order hold, optional imperfections):
    status, settling, chattering, offsets and ripple per rate."""
    from .. import control
    from ..sim import hardware

    build_loops_ahead()

    plot = output_file(plot, "--plot", FIGURE_SUFFIXES, overwrite=overwrite)
    try:
        rate_list = [float(r) for r in rates.split(",") if r.strip()]
    except ValueError:
        fail(f"--rates {rates!r} is not a comma-separated list of numbers")
    if not rate_list:
        fail("--rates is empty")
    bad = [r for r in rate_list if not (math.isfinite(r) and r > 0)]
    if bad:
        fail(f"--rates {rates!r}: every rate must be a positive number of Hz, got {bad}")
    for option, value in (("--dt-max", dt_max), ("--t-final", t_final), ("--tail", tail)):
        if not (math.isfinite(value) and value > 0):
            fail(f"{option} must be a positive number of seconds, got {value}")
    if tail > t_final:
        fail(f"--tail {tail:g} s is longer than --t-final {t_final:g} s")
    steps = sum(math.ceil(t_final * r) * math.ceil(1.0 / (r * dt_max)) for r in rate_list)
    if steps > 1e9:
        fail(
            f"--dt-max {dt_max:g} s with --rates {rates} and --t-final {t_final:g} s means about "
            f"{steps:.3g} plant steps; give a larger --dt-max or a shorter horizon"
        )
    plant = parse_params(plant_param, "--plant-param")
    imp = imperfections(noise, counts_per_rev, velocity, delay, u_max, tau, seed)
    asked = given_on_command_line(ctx, "anti_windup")
    sysm, ctrl = build_setup(
        system,
        controller,
        parse_params(param),
        switch,
        **law_limit(u_max, anti_windup, asked=asked),
    )
    lumped_plant = check_plant_params(sysm, plant)
    try:
        rows = hardware.rate_sweep(
            sysm,
            ctrl,
            control.paper_x0(system, controller),
            rate_list,
            t_final=t_final,
            dt_max=dt_max,
            imperfections=imp,
            tail=tail,
            plant_params=lumped_plant or None,
        )
    except ValueError as e:
        fail(str(e))
    # the lowest rate from which every faster one converged, the fastest that broke down
    ordered = sorted(rows, key=lambda r: r["rate_hz"])
    conv_from = None
    for r in reversed(ordered):
        if r["status"] != "converged":
            break
        conv_from = r["rate_hz"]
    broke = [r["rate_hz"] for r in rows if r["status"] in ("diverged", "singular")]
    verdict = {
        "converged_from_hz": conv_from,
        "breaks_down_at_or_below_hz": max(broke) if broke else None,
    }
    if plot is not None:
        _plot(rows, plot, f"{system} {controller} ({'imperfect' if imp else 'ideal'} sensors)")
        wrote(plot, "plot", json_out=json_out)
    if json_out:
        print_json(
            {
                "system": system,
                "controller": controller,
                "switch": str(ctrl.switch),
                "imperfections": imp.describe() if imp else None,
                "limit": {
                    "actuator_u_max": u_max,
                    "law_u_max": ctrl.u_max,
                    "anti_windup": ctrl.anti_windup,
                },
                **verdict,
                "rows": rows,
            }
        )
        return
    cols = (
        "rate [Hz]",
        "status",
        "settling [s]",
        "TV(u) per s",
        "max abs u",
        "final max abs x",
        "offset x1, x3 [deg]",
        "ripple x1, x3 [deg]",
        "ripple x2, x4 [deg/s]",
    )
    cells = [_cells(r) for r in rows]
    if markdown:
        print("| " + " | ".join(cols) + " |")
        print("|" + "---:|" * len(cols))
        for c in cells:
            print("| " + " | ".join(c) + " |")
    else:
        from rich.table import Table

        table = Table(
            title=f"{system}, {ctrl.spec.title}, switch {ctrl.switch}"
            + (", with imperfections" if imp else "")
        )
        for col in cols:
            table.add_column(col, justify="right")
        for c in cells:
            table.add_row(*c)
        console.print(table)
    conv, broke_at = verdict["converged_from_hz"], verdict["breaks_down_at_or_below_hz"]
    console.print(
        ("no rate converged" if conv is None else f"converged at every rate from {conv:g} Hz")
        + " (max |x1..x4| < 1e-3 at the end); "
        + (
            "none diverged or went singular"
            if broke_at is None
            else f"diverged or singular at {broke_at:g} Hz (and slower rates where tried)"
        )
        + "; 'finished': bounded, with the sampled sliding-mode ripple above 1e-3",
        highlight=False,
    )


def _cells(r) -> list[str]:
    def pair(v, i, j, fmt):
        return "-" if v is None else f"{math.degrees(v[i]):{fmt}}, {math.degrees(v[j]):{fmt}}"

    return [
        f"{r['rate_hz']:g}",
        r["status"],
        num(r["settling_time"], ".3g"),
        num(r["chattering"], ".3g"),
        num(r["max_abs_u"], ".3g"),
        num(r["final_max_abs_x"], ".2g"),
        pair(r["offset"], 0, 2, ".3f"),
        pair(r["ripple"], 0, 2, ".2g"),
        pair(r["ripple"], 1, 3, ".3g"),
    ]


def _plot(rows, path, title):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rates = [r["rate_hz"] for r in rows]
    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(6, 5))
    colors = {
        "converged": "tab:green",
        "finished": "tab:orange",
        "diverged": "tab:red",
        "singular": "tab:purple",
    }
    axes[0].scatter(
        rates, [r["final_max_abs_x"] for r in rows], c=[colors[r["status"]] for r in rows]
    )
    axes[0].set_yscale("log")
    axes[0].set_ylabel("final max |x1..x4|")
    axes[0].set_title(title + "\ngreen converged, orange bounded, red diverged")
    axes[1].plot(rates, [r["chattering"] for r in rows], "o-")
    axes[1].set_yscale("log")
    axes[1].set_ylabel("chattering: TV(u) per s")
    axes[1].set_xscale("log")
    axes[1].set_xlabel("controller rate [Hz]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
