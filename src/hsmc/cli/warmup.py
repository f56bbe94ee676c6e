"""``hsmc warmup``: compile ahead the kernels later commands need (CI, the page, a user who
wants the first run to be quick)."""

from __future__ import annotations

import time
from typing import Annotated

import typer

from ._app import app, console, fail, print_json
from .options import CONTROLLERS, DISTURBANCES, SYSTEMS, JsonOpt
from .setup import build_loops_ahead

#: What ``hsmc warmup`` compiles without arguments: the paper's systems and laws.
DEFAULT_SYSTEMS = ("pendubot", "furuta", "quadrotor-stand")
DEFAULT_CONTROLLERS = ("pfl-smc", "smc-smc")


@app.command("warmup")
def warmup_cmd(
    systems: Annotated[
        list[str] | None,
        typer.Argument(help=f"systems (default: {', '.join(DEFAULT_SYSTEMS)})", show_default=False),
    ] = None,
    controller: Annotated[
        list[str] | None,
        typer.Option(
            help=f"controller (repeatable; default: {', '.join(DEFAULT_CONTROLLERS)}); "
            f"one of {', '.join(CONTROLLERS)}",
            show_default=False,
        ),
    ] = None,
    disturbance: Annotated[
        list[str] | None,
        typer.Option(
            help="disturbance (repeatable; default: none; the built-in ones share one "
            f"kernel, compiled once for all); one of {', '.join(DISTURBANCES)}",
            show_default=False,
        ),
    ] = None,
    batch: Annotated[
        bool, typer.Option(help="also the batch kernels (roa, sweep, benchmark, tune)")
    ] = True,
    json_out: JsonOpt = False,
):
    """Compile the closed-loop kernels of SYSTEMS x controllers x disturbances now, into the
    cache (HSMC_CACHE_DIR): the single-run loop (and its ahead-of-time build, where a C
    compiler is installed) and, with --batch, the batch kernels. One line per kernel with
    the seconds it took (about 0 when it was cached already).

    Exit 2: an unknown system, controller or disturbance."""
    names = list(systems or DEFAULT_SYSTEMS)
    laws = list(controller or DEFAULT_CONTROLLERS)
    dists = list(disturbance or ["none"])
    for given, accepted, what in (
        (names, SYSTEMS, "system"),
        (laws, CONTROLLERS, "controller"),
        (dists, tuple(DISTURBANCES), "disturbance"),
    ):
        bad = [v for v in given if v not in accepted]
        if bad:
            fail(f"unknown {what} {bad[0]!r}; accepted: {', '.join(accepted)}")
    # here, not at the top: importing hsmc.sim loads the engine (NumPy and the kernels'
    # modules), which `hsmc --help` does not need
    from ..sim import kernel_cache, warmup

    build_loops_ahead()  # a loop that ships is built from its IR: nothing for numba there
    combos = [(n, law, d) for n in names for law in laws for d in dists]
    t0 = time.perf_counter()
    # two or more missing: in parallel, first
    ahead = kernel_cache.compile_ahead(warmup.jobs(combos, batch))
    ahead_s = round(time.perf_counter() - t0, 2)
    if ahead and not json_out:
        console.print(f"{ahead} kernels compiled in parallel in {ahead_s:.1f} s", highlight=False)
    rows = []
    for name, law, dist in combos:
        row = {"system": name, "controller": law, "disturbance": dist}
        loop_s, batch_s = warmup.compile_one(name, law, dist, batch)
        row["loop_s"] = round(loop_s, 2)
        if batch:
            row["batch_s"] = round(batch_s, 2)
        rows.append(row)
        if not json_out:
            extra = f", batch {row['batch_s']:.1f} s" if batch else ""
            console.print(
                f"{name} {law} ({dist}): loop {row['loop_s']:.1f} s{extra}",
                highlight=False,
                markup=False,
            )
    if json_out:
        print_json({"kernels": rows, "in_parallel": {"kernels": ahead, "s": ahead_s},
                    "cache": str(kernel_cache.cache_dir())})  # fmt: skip
