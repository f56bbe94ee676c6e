"""The full gain searches of issue 10 on the pendubot, against the paper's design and LQR.

For Theorem 1 (``pfl-smc``) and Theorem 2 (``smc-smc``), both with ``sat:0.05`` switching,
and for the LQR baseline (the same effort: its weights q1..q4, r): ``hsmc.tune`` with
the roa objective (CMA-ES, ``--budget`` evaluations, each over ``--samples`` initial states
of the box |x1|, |x3| <= 0.6 rad, |x2|, |x4| <= 0.5 rad/s, seed 0; the inner loop searched
through its poles under (10)). Then every design is measured on the same fresh sample
(seed 1, ``--fresh`` states, 5 s, dt = 1e-3): the paper's two designs, LQR with the
project's defaults (python-control on the linearization: ``hsmc roa pendubot --controller
lqr``) and the three tuned ones. With ``hsmc.analysis.benchmark.run_benchmark`` present,
the benchmark's scores of all of them too.

Run::

    python benchmarks/tune_pendubot.py [--budget 300] [--samples 300] [--fresh 3000]
        [--objective roa|robustness|weighted] [--out benchmarks/results/tune_pendubot]
        [--gains-dir DIR]   # measure the designs of an earlier run, no searches

Writes ``summary.json``, the tuned gains files (``pfl-smc.json``, ``smc-smc.json``,
``lqr.json``, for ``--gains``) and prints a table. Times are wall-clock on this machine (shared).
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from hsmc import control, systems
from hsmc.analysis.roa import roa_sample
from hsmc.control.gains_file import load_gains, save_gains
from hsmc.tune.search import DEFAULT_BOX, tune


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--budget", type=int, default=300)
    ap.add_argument("--samples", type=int, default=300)
    ap.add_argument("--fresh", type=int, default=3000)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument(
        "--objective", default="roa", choices=("roa", "robustness", "weighted"), help="of tune"
    )
    ap.add_argument("--out", default="benchmarks/results/tune_pendubot")
    ap.add_argument("--no-benchmark", action="store_true", help="skip run_benchmark")
    ap.add_argument(
        "--gains-dir",
        help="take the tuned designs from the gains files of an earlier run (no searches)",
    )
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    plant = systems.get("pendubot")
    designs = {
        "pfl-smc (paper)": control.get("pfl-smc", plant, switch="sat:0.05"),
        "smc-smc (paper)": control.get("smc-smc", plant, switch="sat:0.05"),
        "lqr (default)": control.get("lqr", plant),
    }
    start = {"pfl-smc": "pfl-smc (paper)", "smc-smc": "smc-smc (paper)", "lqr": "lqr (default)"}
    searches = {}
    for name in ("pfl-smc", "smc-smc", "lqr"):
        if args.gains_dir:
            _, law, switch, gains = load_gains(Path(args.gains_dir) / f"{name}.json")
            designs[f"{name} (tuned)"] = control.get(law, plant, switch=switch, **gains)
            continue
        t0 = time.perf_counter()
        res = tune(
            plant,
            designs[start[name]],
            objective=args.objective,
            budget=args.budget,
            n_samples=args.samples,
            fresh_samples=args.fresh,
            seed=args.seed,
        )
        seconds = time.perf_counter() - t0
        save_gains(out / f"{name}.json", res.after, note={"fresh_sample": res.fresh})
        designs[f"{name} (tuned)"] = res.after
        searches[name] = {**res.to_json(), "wall_s": seconds}
        print(
            f"{name}: {res.objective_before:.3f} -> {res.objective_after:.3f} on the tuning "
            f"sample, {args.budget} evaluations in {seconds:.0f} s",
            flush=True,
        )
    fresh = {}
    for label, ctrl in designs.items():
        r = roa_sample(plant, ctrl, DEFAULT_BOX, args.fresh, args.seed + 1)
        fresh[label] = {
            "converged_fraction": r["converged_fraction"],
            "wilson": list(r["wilson"]),
            "counts": r["counts"],
        }
    scores = None
    if not args.no_benchmark:
        try:
            from hsmc.analysis.benchmark import run_benchmark
        except ImportError:
            run_benchmark = None
        if run_benchmark is not None:
            t0 = time.perf_counter()
            bench = run_benchmark(plant, list(designs.values()), seed=args.seed)
            scores = {
                "wall_s": time.perf_counter() - t0,
                "labels": list(designs),
                "result": bench.to_json(),
            }
            print("\nbenchmark (full protocol): robustness, category scores, ROA fraction")
            for label, key in zip(designs, bench.controllers, strict=True):
                cats = " ".join(f"{c}={v:.2f}" for c, v in bench.scores[key].items())
                print(
                    f"  {label:18s} {bench.robustness[key]:.3f}  roa {bench.roa_fraction[key]:.3f}"
                    f"  {cats}"
                )
    summary = {
        "objective": args.objective,
        "box": DEFAULT_BOX,
        "fresh_seed": args.seed + 1,
        "fresh_n": args.fresh,
        "fresh": fresh,
        "searches": searches,
        "benchmark": scores,
    }
    (out / "summary.json").write_text(json.dumps(summary, indent=1, default=float) + "\n")
    print(f"\nconverged fraction on the fresh sample (seed {args.seed + 1}, n = {args.fresh}):")
    for label, f in fresh.items():
        lo, hi = f["wilson"]
        print(
            f"  {label:18s} {100 * f['converged_fraction']:5.1f}%  ({100 * lo:.1f}-{100 * hi:.1f})"
        )
    for name, s in searches.items():
        print(f"  search {name}: {s['wall_s']:.0f} s, gains {s['gains']}")
    print(f"wrote {out}/summary.json")


if __name__ == "__main__":
    main()
