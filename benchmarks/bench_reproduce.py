"""``hsmc reproduce``: where its time goes, cold (fresh process) against warm.

Baselines, measured in this one run and process:

- cold: the first ``reproduce`` of the process (sympy derivation of the three systems,
  numba compilation of every (system, law, disturbance) kernel, the simulations, figures);
- warm: the same call again (kernels cached: simulations, figures and report only);
- simulate only: the warm simulations alone, without figures or report.

Printed: the wall times and the ratios cold / warm and warm / simulate-only. The issue's
budget is cold < 120 s on a 2-core machine. Run::

    python benchmarks/bench_reproduce.py
"""

from __future__ import annotations

import tempfile
import time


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
    main()
