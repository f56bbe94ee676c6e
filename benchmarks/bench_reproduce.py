"""``hsmc reproduce``: where its time goes, cold (fresh process) against warm.

Baselines, measured in this one run and process:

- cold: the first ``reproduce`` of the process (sympy derivation of the three systems,
  numba compilation of every (system, law, disturbance) kernel, the simulations, figures);
- warm: the same call again (kernels cached: simulations, figures and report only);
- simulate only: the warm simulations alone, without figures or report.

Printed: the wall times and the ratios cold / warm and warm / simulate-only. The issue's
budget is cold < 120 s on a 2-core machine. Run::

    python benchmarks/bench_reproduce.py
    python benchmarks/bench_reproduce.py --empty-cache

``--empty-cache`` instead runs ``hsmc reproduce`` twice as separate processes, first on an
empty kernel cache (a fresh ``HSMC_CACHE_DIR``), then on the cache that run filled, prints
both wall times and checks that both wrote the same verdicts (``claims.json`` byte for
byte; exit 1 if not).
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def empty_vs_warm() -> int:
    """Two ``hsmc reproduce`` processes, empty cache then warm: times and verdicts."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ, HSMC_CACHE_DIR=str(Path(tmp) / "cache"))
        times, claims = [], []
        for name in ("empty", "warm"):
            out = Path(tmp) / name
            t0 = time.perf_counter()
            subprocess.run(
                ["hsmc", "reproduce", "--out", str(out), "--no-progress"],
                env=env,
                check=True,
                stdout=subprocess.DEVNULL,
            )
            times.append(time.perf_counter() - t0)
            claims.append((out / "claims.json").read_bytes())
    same = claims[0] == claims[1]
    print(f"hsmc reproduce from an empty cache {times[0]:8.1f} s")
    print(f"hsmc reproduce, warm cache         {times[1]:8.1f} s")
    print(f"same verdicts (claims.json byte for byte): {same}")
    return 0 if same else 1


def main():
    t0 = time.perf_counter()
    from hsmc import paper
    from hsmc.paper.runner import run_experiment

    import_s = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as out:
        t0 = time.perf_counter()
        cold = paper.reproduce(out, progress=False)
        cold_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        paper.reproduce(out, progress=False)
        warm_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    n_runs = 0
    for e in paper.EXPERIMENTS:
        n_runs += len(run_experiment(e).results)
    sim_s = time.perf_counter() - t0
    print(f"hsmc reproduce: {len(cold.figures)} figures, {n_runs} runs, claims hold: {cold.ok}")
    print(f"  import hsmc.paper                {import_s:8.2f} s")
    print(f"  cold (derive + compile + run)    {cold_s:8.2f} s   (budget 120 s)")
    print(f"  warm (kernels cached)            {warm_s:8.2f} s")
    print(f"  warm simulations only            {sim_s:8.2f} s")
    print(f"  ratio cold / warm                {cold_s / warm_s:8.2f}")
    print(f"  ratio warm / simulations only    {warm_s / sim_s:8.2f}")


if __name__ == "__main__":
    if "--empty-cache" in sys.argv[1:]:
        sys.exit(empty_vs_warm())
    main()
