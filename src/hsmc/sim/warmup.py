"""Compiling the closed-loop kernels ahead (``hsmc warmup``, CI, the page): a short run of
each kernel, into the kernel cache (:mod:`.kernel_cache`); and for the package, the built-in
loops' IR that ships in it (:mod:`.shipped_loops`): ``python -m hsmc.sim.warmup --ship``
makes them, ``--check`` checks they are current."""

from __future__ import annotations

import concurrent.futures
import hashlib
import json
import lzma
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from .. import control, files, systems
from ..systems.losses import with_joint_losses
from . import disturbance as disturbances
from . import kernel_cache, native_loop, shipped_loops
from .batch import run_batch
from .kernel import kernel_affine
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


# -- the loops shipped in the package (:mod:`.shipped_loops`) ----------------------------------
def shipped_plants() -> list:
    """The plants whose loop the package ships: every built-in system, nominal and with
    joint losses (:func:`hsmc.systems.losses.with_joint_losses`, the benchmark's plant)."""
    return [p for name in systems.names() for p in (systems.get(name),
            with_joint_losses(systems.get(name)))]  # fmt: skip


def _ship_pieces(plant) -> tuple:
    spec = control.REGISTRY["pfl-smc"]  # any built-in law: one module holds them all
    return kernel_affine(plant.affine_kernel), spec.law, spec.advance, disturbances.builtin


def _make_one(name: str, losses: str, out: str) -> None:
    """Write ``out`` (JSON: library key, entry, normalized IR) for one shipped loop, in this
    process (a fresh one, ``NUMBA_CPU_NAME=generic``: :func:`ship` starts it); ``losses``
    not empty: the plant with joint losses."""
    plant = systems.get(name)
    pieces = _ship_pieces(with_joint_losses(plant) if losses else plant)
    text, modules = kernel_cache.generated_text(*pieces)
    cf = kernel_cache.loop_cfunc(*pieces, f"hsmc_ship_{name}")
    ir, entry = native_loop.cfunc_ir(cf)
    doc = {"key": kernel_cache.library_key(text, modules), "entry": entry,
           "ir": shipped_loops.normalized(ir, roots=sys.path)}  # fmt: skip
    Path(out).write_text(json.dumps(doc))


def _make(job) -> dict:
    """:func:`_make_one` in a fresh interpreter (numba numbers its functions in the order it
    compiles them: a process of its own gives every module the same text), on a cache of its
    own; the document it wrote."""
    name, losses = job
    with tempfile.TemporaryDirectory(prefix="hsmc-ship-") as tmp:
        out = Path(tmp) / "loop.json"
        env = {**os.environ, "NUMBA_CPU_NAME": "generic", "HSMC_CACHE_DIR": tmp,
               "HSMC_AOT": "0"}  # fmt: skip
        env.pop("NUMBA_CPU_FEATURES", None)
        code = "from hsmc.sim.warmup import _make_one; _make_one(*__import__('sys').argv[1:])"
        args = [sys.executable, "-c", code, name, "1" if losses else "", str(out)]
        res = subprocess.run(args, env=env, capture_output=True, text=True)
        if res.returncode != 0:
            raise RuntimeError(f"making the {name} loop failed: {res.stderr.strip()[-2000:]}")
        return files.read_json(out, "the loop made", files.CACHE_BYTES)


def ship(check: bool = False, workers: int = 2) -> int:
    """Make the shipped loops (:mod:`.shipped_loops`) and write them with their index, or
    with ``check`` compare them with the shipped ones; returns the exit status (1: they
    differ, or the installed versions are not the recorded ones)."""
    index = shipped_loops.read_index()
    if check and shipped_loops.mismatch(index["made_with"]):
        print("the shipped loops were made with other versions than these: "
              + "; ".join(shipped_loops.mismatch(index["made_with"]))
              + " (install constraints.txt, or make them again: python -m hsmc.sim.warmup "
              "--ship)")  # fmt: skip
        return 1
    plants = shipped_plants()
    jobs = [(p.name.removesuffix("+losses"), p.name.endswith("+losses")) for p in plants]
    with concurrent.futures.ThreadPoolExecutor(workers) as pool:  # threads that wait on processes
        docs = list(pool.map(_make, jobs))
    entries = [{"system": plant.name, "label": f"{plant.name} built-in laws",
                "key": doc["key"], "entry": doc["entry"],
                "file": plant.name.replace("+", "-") + ".ll.xz",
                "ir_sha256": hashlib.sha256(doc["ir"].encode()).hexdigest()}
               for plant, doc in zip(plants, docs, strict=True)]  # fmt: skip
    if check:
        shipped = {e.get("system"): e for e in index["loops"]}
        bad = [e["system"] for e in entries
               if (shipped.get(e["system"]) or {}).get("ir_sha256") != e["ir_sha256"]
               or shipped[e["system"]].get("key") != e["key"]]  # fmt: skip
        bad += sorted(set(shipped) - {e["system"] for e in entries})
        for name, e in shipped.items():  # each file the IR its index entry records
            ir = shipped_loops.read_ir(e)
            if ir is None or hashlib.sha256(ir.encode()).hexdigest() != e.get("ir_sha256"):
                bad.append(f"{name} (its file)")
        if bad:
            print(f"the shipped loops of {', '.join(bad)} are not the ones the current sources "
                  "give: make them again (python -m hsmc.sim.warmup --ship)")  # fmt: skip
            return 1
        print(f"the {len(entries)} shipped loops are current")
        return 0
    blobs = {}
    for e, doc in zip(entries, docs, strict=True):
        blobs[e["file"]] = lzma.compress(doc["ir"].encode(), preset=9 | lzma.PRESET_EXTREME)
        e["sha256"] = hashlib.sha256(blobs[e["file"]]).hexdigest()
    shipped_loops.FOLDER.mkdir(exist_ok=True)
    for old in shipped_loops.FOLDER.glob("*.ll.xz"):  # hsmc's own files only: *.ll.xz of its folder
        if old.name not in blobs:
            old.unlink()
    for file, blob in blobs.items():
        (shipped_loops.FOLDER / file).write_bytes(blob)
    doc = {"made_with": shipped_loops.environment(), "loops": entries}
    shipped_loops.INDEX.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"wrote {len(entries)} loops ({sum(map(len, blobs.values())):,} bytes) to "
          f"{shipped_loops.FOLDER}")  # fmt: skip
    return 0


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(prog="python -m hsmc.sim.warmup", description=ship.__doc__)
    group = parser.add_mutually_exclusive_group(required=True)
    group.add_argument("--ship", action="store_true", help="make and write the shipped loops")
    group.add_argument("--check", action="store_true", help="check the shipped loops are current")
    args = parser.parse_args()
    try:
        raise SystemExit(ship(check=args.check))
    except RuntimeError as e:  # a module that did not compile: said, exit 1
        print(e, file=sys.stderr)
        raise SystemExit(1) from None
