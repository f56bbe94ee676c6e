"""``hsmc warmup``: compile ahead the kernels later commands need (CI, the page, a user who
wants the first run to be quick)."""

from __future__ import annotations

from typing import Annotated

import typer

from ._app import app, console, fail, print_json
from .options import CONTROLLERS, DISTURBANCES, SYSTEMS, JsonOpt

#: What ``hsmc warmup`` compiles without arguments: the paper's systems and laws.
DEFAULT_SYSTEMS = ("pendubot", "furuta", "quadrotor-stand")
DEFAULT_CONTROLLERS = ("pfl-smc", "smc-smc")


def _compile_one(name: str, law: str, dist: str, batch: bool) -> tuple[float, float | None]:
    """Compile one kernel as ``hsmc warmup`` does (also in a worker process of
    :func:`hsmc.sim.kernel_cache.compile_ahead`): a few steps of the loop (and its
    ahead-of-time build) and, with ``batch``, of the batch kernels; their seconds."""
    import time

    import numpy as np

    from .. import control
    from .. import systems as registry
    from ..sim import kernel_cache, simulate
    from ..sim.batch import run_batch

    kernel_cache.BUILD_AOT = True  # as a command does: the ahead-of-time loop too
    plant = registry.get(name)
    ctrl = control.get(law, plant)
    x0 = list(control.paper_x0(name, law))
    t0 = time.perf_counter()
    simulate(plant, ctrl, x0, t_final=0.01, dt=1e-3, disturbance=dist)
    loop_s, batch_s = time.perf_counter() - t0, None
    if batch:
        t0 = time.perf_counter()
        run_batch(plant, ctrl, np.array([x0, x0]), t_final=0.01, dt=1e-3, disturbance=dist)
        batch_s = time.perf_counter() - t0
    return loop_s, batch_s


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
    import time

    from .. import control
    from .. import systems as registry
    from ..sim import disturbance as disturbances
    from ..sim import kernel_cache

    combos = [(n, law, d) for n in names for law in laws for d in dists]
    jobs = []
    for name, law, dist in combos:
        spec, plant = control.REGISTRY[law], registry.get(name)
        pieces = (plant.affine_kernel, spec.law, spec.advance, disturbances.parse(dist).piece)
        jobs.append((pieces, f"{name} {law}", _compile_one, (name, law, dist, batch)))
    t0 = time.perf_counter()
    ahead = kernel_cache.compile_ahead(jobs)  # two or more missing: in parallel, first
    ahead_s = round(time.perf_counter() - t0, 2)
    if ahead and not json_out:
        console.print(f"{ahead} kernels compiled in parallel in {ahead_s:.1f} s", highlight=False)
    rows = []
    for name, law, dist in combos:
        row = {"system": name, "controller": law, "disturbance": dist}
        loop_s, batch_s = _compile_one(name, law, dist, batch)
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
