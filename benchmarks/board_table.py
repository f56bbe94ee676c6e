"""The pendubot under ``pendubot-2048``: the paper's design, both theorems and LQR tuned for
the board, with and without the predictor (issue 21, "must show", second bullet).

Designs: the paper's Theorem 1 (``pfl-smc``, the benchmark's ``sat:0.05``), Theorem 1 and
Theorem 2 (``smc-smc``) tuned for the board, LQR's default weights, LQR tuned for the board
with the same budget (``hsmc.tune.tune(..., board="pendubot-2048")``: CMA-ES over
the law's gains, the boundary layer and the filter's cutoff, the region objective on
``--samples`` seeded states of the benchmark's box, 5-s runs, seed 0). For each design,
with and without the predictor:

- the balanced fraction over a fresh sample of ``--n`` states uniform in the benchmark's
  ROA box (|x1|, |x3| <= 0.6 rad, |x2|, |x4| <= 0.5 rad/s; seed ``--seed``), under the
  board (the design's own estimator), 10-s runs, the benchmark's test of success (final
  angles within 0.05 rad, velocities within 0.5 rad/s), with its 95% Wilson interval;
- the benchmark's categories and ``board`` (``run_benchmark``, full protocol, seed 0,
  ``Protocol.predictor``; the ``board`` category's pendubot-2048 with the design's
  estimator) and their mean.

Run::

    python benchmarks/board_table.py [--n 3000] [--budget 100] [--samples 300]

docs/benchmark.md ("Under the board") quotes its output.
"""

from __future__ import annotations

import argparse
import time
from dataclasses import replace

import numpy as np

from hsmc import systems
from hsmc.analysis import benchmark as bm
from hsmc.analysis.stats import wilson_interval
from hsmc.sim.board import load
from hsmc.tune.search import _draw, board_fractions, tune

PEND = systems.get("pendubot")
BOARD = "pendubot-2048"


def designs(args) -> list:
    """(label, controller, board record) of every design."""
    rec = load(BOARD)
    out = [("paper Theorem 1", bm.resolve(PEND, ["pfl-smc"])[0], rec)]
    for label, name in (("Theorem 1 tuned", "pfl-smc"), ("Theorem 2 tuned", "smc-smc")):
        start = bm.resolve(PEND, [name])[0]
        t = time.perf_counter()
        res = tune(PEND, start, board=BOARD, budget=args.budget, n_samples=args.samples,
                   fresh_samples=args.samples, seed=0)  # fmt: skip
        print(f"# {label}: {res.gains}, {res.board.estimator.describe()}, tuning sample "
              f"{res.objective_before:.3f} -> {res.objective_after:.3f}, "
              f"{time.perf_counter() - t:.0f} s")  # fmt: skip
        out.append((label, bm.untold(res.after), res.board))
    lqr = bm.resolve(PEND, ["lqr"])[0]
    out.append(("LQR default", lqr, rec))
    t = time.perf_counter()
    res = tune(PEND, lqr, board=BOARD, budget=args.budget, n_samples=args.samples,
               fresh_samples=args.samples, seed=0)  # fmt: skip
    print(f"# LQR tuned: {res.gains}, {res.board.estimator.describe()}, tuning sample "
          f"{res.objective_before:.3f} -> {res.objective_after:.3f}, "
          f"{time.perf_counter() - t:.0f} s")  # fmt: skip
    out.append(("LQR tuned", res.after, res.board))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n", type=int, default=3000, help="fresh states of the fraction")
    ap.add_argument("--seed", type=int, default=2026, help="seed of the fresh states")
    ap.add_argument("--budget", type=int, default=100, help="tuning evaluations per design")
    ap.add_argument("--samples", type=int, default=300, help="states of the tuning sample")
    args = ap.parse_args()
    box = {f"x{i + 1}": (-b, b) for i, b in enumerate(bm.ROA_BOX["pendubot"])}
    x0 = _draw(box, args.n, args.seed)
    rows = []
    for label, ctrl, rec in designs(args):
        for pred in (False, True):
            board = replace(rec, predictor=pred)
            told = bm.told(ctrl, board.u_max)
            frac = board_fractions(PEND, [(told, board)], x0, dict(t_final=10.0, dt=1e-3))[0]
            k = int(round(frac * args.n))
            boards = tuple(board if b == BOARD else b for b in ("ideal", BOARD, "stand-imu"))
            protocol = replace(bm.FULL, predictor=pred, boards=boards)
            res = bm.run_benchmark(PEND, [ctrl], seed=0, protocol=protocol)
            name = res.controllers[0]
            rows.append((label, pred, k / args.n, wilson_interval(k, args.n), res, name))
    cats = list(bm.CATEGORIES)
    print(f"\nbalanced fraction over {args.n} fresh states (seed {args.seed}) under {BOARD}, "
          "10-s runs; benchmark (full protocol, seed 0)\n")  # fmt: skip
    print("| design | predictor | fraction [95% CI] | " + " | ".join(cats) + " | mean |")
    print("|---|---|---:|" + "---:|" * (len(cats) + 1))
    for label, pred, frac, (lo, hi), res, name in rows:
        sc = res.scores[name]
        print(f"| {label} | {'yes' if pred else 'no'} | {frac:.3f} [{lo:.3f}, {hi:.3f}] | "
              + " | ".join(f"{sc[c]:.2f}" for c in cats)
              + f" | {res.robustness[name]:.3f} |")  # fmt: skip
    splits = ("scaled", "rotor_inertia", "viscous", "coulomb", "ideal", BOARD, "stand-imu")
    print("\nthe model and board categories by what varied (success fraction; no predictor)\n")
    print("| design | " + " | ".join(splits) + " |")
    print("|---|" + "---:|" * len(splits))
    for label, pred, _, _, res, name in rows:
        if pred:
            continue
        o = res.outcomes
        cells = []
        for sp in splits:
            sel = [
                ok
                for c, k, d, ok in zip(
                    o["controller"], o["category"], o["detail"], o["success"], strict=True
                )  # fmt: skip
                if c == name
                and (
                    (k == "model" and d == sp)
                    or (k == "model" and sp == "scaled" and d not in splits)
                    or (k == "board" and d == sp)
                )
            ]
            cells.append(f"{np.mean(sel):.2f}")
        print(f"| {label} | " + " | ".join(cells) + " |")


if __name__ == "__main__":
    main()
