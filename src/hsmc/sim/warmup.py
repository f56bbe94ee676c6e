"""Compiling the closed-loop kernels ahead (``hsmc warmup``, CI, the page): a short run of
each kernel, into the kernel cache (:mod:`.kernel_cache`)."""

from __future__ import annotations

import time

import numpy as np

from .. import control, systems
from . import disturbance as disturbances
from . import kernel_cache
from .batch import run_batch
from .simulate import simulate


def compile_one(name: str, law: str, dist: str, batch: bool) -> tuple[float, float | None]:
    """Compile the kernel of built-in system ``name``, law ``law`` and disturbance ``dist``
    as ``hsmc warmup`` does (also in a worker process of
    :func:`.kernel_cache.compile_ahead`): a few steps of the loop (and its ahead-of-time
    build) and, with ``batch``, of the batch kernels (:func:`compile_batch`). Returns their
    seconds (``batch``'s None without it)."""
    kernel_cache.BUILD_AOT = True  # as a command does: the ahead-of-time loop too
    plant = systems.get(name)
    ctrl = control.get(law, plant)
    x0 = list(control.paper_x0(name, law))
    t0 = time.perf_counter()
    simulate(plant, ctrl, x0, t_final=0.01, dt=1e-3, disturbance=dist)
    loop_s = time.perf_counter() - t0
    return loop_s, compile_batch(name, law, dist) if batch else None


def compile_batch(name: str, law: str, dist: str) -> float:
    """The batch part of :func:`compile_one` (its lanes kernel, a module of the law alone:
    :func:`hsmc.sim.compose.build_lanes`); returns its seconds."""
    plant = systems.get(name)
    x0 = list(control.paper_x0(name, law))
    t0 = time.perf_counter()
    run_batch(plant, control.get(law, plant), np.array([x0, x0]), t_final=0.01, dt=1e-3,
              disturbance=dist)  # fmt: skip
    return time.perf_counter() - t0


def jobs(combos, batch: bool) -> list:
    """The jobs of :func:`.kernel_cache.compile_ahead` for ``combos`` (``(system, law,
    disturbance)`` names): the loop of each (one module a system and disturbance holds
    every built-in law) and, with ``batch``, each law's lanes kernel."""
    out = []
    for name, law, dist in combos:
        spec, plant = control.REGISTRY[law], systems.get(name)
        pieces = (plant.affine_kernel, spec.law, spec.advance, disturbances.parse(dist).piece)
        out.append((pieces, compile_one, (name, law, dist, False)))
        if batch:
            out.append(((*pieces, True), compile_batch, (name, law, dist)))
    return out
