"""The pendubot on its encoders (board ``pendubot-2048``): which estimator and gains hold it.

Theorem 1 (the paper's design alpha, c1, c2) under the board's whole pipeline (2048
counts/rev on both angles, 1 kHz, 3 N m limit told to the law, 255 PWM steps), 10-s runs:
for each estimator and gain set, the largest ``|x1|, |x3|`` over the last 2 s [counts]
from the paper's x(0), a 0.3 rad/s kick at the upright and 10 states within 0.1 rad (seed
0, tests/sim/test_board.py's), then over ``--fresh`` other states within 0.1 rad (seed 1):
the fraction held within 3 counts and the amplitude's median and maximum. Run::

    python benchmarks/board_pendubot.py [--fresh 100]

docs/hardware.md ("The board in the loop") quotes its output.
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

from hsmc import control, systems
from hsmc.sim import simulate
from hsmc.sim.board import load
from hsmc.sim.estimators import Estimator

PEND = systems.get("pendubot")
COUNT = 2 * math.pi / 2048
TUNED = ("sat:0.02", {"k": 6.0, "eta": 0.2, "k1": 45.0, "k2": 20.0})
PAPER = ("sgn", {})
F60 = Estimator("filtered", order=2, cutoff_hz=60.0)
CASES = [
    ("paper gains", PAPER, Estimator("difference")),
    ("paper gains", PAPER, F60),
    ("paper gains", PAPER, Estimator("kalman", q_torque=0.05)),
    ("tuned", TUNED, Estimator("difference")),
    ("tuned", TUNED, Estimator("filtered", order=1, cutoff_hz=20.0)),
    ("tuned", TUNED, F60),
    ("tuned", TUNED, Estimator("levant", order=1, L=50.0)),
    ("tuned", TUNED, Estimator("levant", order=2, L=300.0)),
    ("tuned", TUNED, Estimator("kalman", q_torque=0.05)),
]


def within(n, radius, seed):
    rng = np.random.default_rng(seed)
    r, th = radius * np.sqrt(rng.uniform(0, 1, n)), rng.uniform(0, 2 * np.pi, n)
    return [[a, 0.0, c, 0.0] for a, c in zip(r * np.cos(th), r * np.sin(th), strict=True)]


def amplitudes(gains, est, starts):
    """Largest |x1|, |x3| over the last 2 s [counts] per start (inf: fell or singular)."""
    switch, g = gains
    board = dataclasses.replace(load("pendubot-2048"), estimator=est)
    ctrl = control.get("pfl-smc", PEND, switch=switch, u_max=board.u_max, anti_windup=True, **g)
    out = []
    for x0 in starts:
        tr = simulate(PEND, ctrl, x0, t_final=10.0, board=board)
        ok = tr.status in ("converged", "finished")
        out.append(max(tr.info["band"]["amplitude"]) / COUNT if ok else math.inf)
    return np.array(out)


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fresh", type=int, default=100, help="other states within 0.1 rad")
    args = ap.parse_args()
    starts = [[0.4, 0.2, -0.55, 0.2], [0.0, 0.3, 0.0, 0.0], *within(10, 0.1, 0)]
    print("largest |x1|, |x3| over the last 2 s of 10 s [counts of 2048/rev]; inf: fell")
    print(f"{'gains':12s} {'estimator':34s} paper-x0  kick  10 seeded (max)  held<=3")
    for label, gains, est in CASES:
        a = amplitudes(gains, est, starts)
        d = est.describe()
        name = ", ".join(f"{k}={v}" for k, v in d.items() if k != "kind")
        name = d["kind"] + (f" ({name})" if name else "")
        print(f"{label:12s} {name:34s} {a[0]:8.2f} {a[1]:5.2f} {np.max(a[2:]):16.2f} "
              f"{np.sum(a <= 3):5d}/12")  # fmt: skip
    fresh = amplitudes(TUNED, F60, within(args.fresh, 0.1, 1))
    print(
        f"tuned + filtered 60 Hz over {args.fresh} other states within 0.1 rad (seed 1): "
        f"held within 3 counts {np.mean(fresh <= 3):.0%}, amplitude median "
        f"{np.median(fresh):.2f}, max {np.max(fresh):.2f} counts "
        f"({np.max(fresh) * COUNT:.2e} rad)"
    )


if __name__ == "__main__":
    main()
