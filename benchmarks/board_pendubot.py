"""The pendubot on its encoders (board ``pendubot-2048``): which estimator and gains hold it.

Theorem 1 (the paper's design alpha, c1, c2) under the board's whole pipeline (2048
counts/rev on both angles, 1 kHz, one period of delay: the sketch writes each command at
the tick after its read, 3 N m limit told to the law, 255 PWM steps), 10-s runs: for each
estimator and gain set, the largest ``|x1|, |x3|`` over the last 2 s [counts] from the
paper's x(0), a 0.3 rad/s kick at the upright and 10 states within 0.1 rad (seed 0,
tests/sim/test_board.py's), then over ``--fresh`` other states within 0.1 rad (seed 1):
the fraction held within 3 counts and the amplitude's median and maximum, with the law
told the limit (its anti-windup on, as ``hsmc simulate --board``) and without (as the
``--fixed`` sketch runs it). Run::

    python benchmarks/board_pendubot.py [--fresh 100]
    python benchmarks/board_pendubot.py --search 110   # the search RECOMMENDED came from
    python benchmarks/board_pendubot.py --search 500 --start 6,0.2,45,20,90

``--search N``: a (1+1) evolution strategy (seed 7, N candidates) over the sgn law's k,
eta, k1, k2 (log scale) and the filter's cutoff, from ``--start`` (k, eta, k1, k2,
cutoff_hz; default START: where an earlier, shorter run of the same strategy ended, on
the largest amplitude over 24 starts, from the best of a random search over the sgn law
under the board: log-uniform k in 1-30, eta 0.01-2, k1 5-300, k2 2-80, cutoff 20-150 Hz,
order 1 or 2); the objective,
under the board with its delay: the mean of the three largest amplitudes over the kick and
40 states within 0.1 rad (seeds 0 and 2) without the anti-windup, plus 0.3 times what the
paper's x(0) with it exceeds 2.5 counts; a fall is infinite. RECOMMENDED rounds its best
after 103 candidates (objective 2.05 counts; 2.04 by the 270th). From LAST_TUNED's gains
at 90 Hz the search settles at k = 5.3, eta = 0.18, k1 = 36-45, k2 = 15, 82 Hz (1.99 by
the 429th): it holds every start too, but its limit cycle has two sizes (about 1 and 2
counts) and on the chip it took the other size than hsmc's simulation from four of the 11
starts of tests/codegen/test_board_sketch.py (1.17 counts apart at one); RECOMMENDED's
agrees with the chip within 0.4 counts at all 11 (docs/hardware.md, section 3c).

docs/hardware.md ("The board in the loop") quotes its output.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math

import numpy as np

from hsmc import control, systems
from hsmc.sim import simulate
from hsmc.sim.board import load
from hsmc.sim.estimators import Estimator

PEND = systems.get("pendubot")
COUNT = 2 * math.pi / 2048
BOARD = load("pendubot-2048")
#: hsmc's recommendation for pendubot-2048 (sgn: what ``--fixed`` generates); the board's
#: estimator is the filtered difference at 75 Hz it was searched with.
RECOMMENDED = ("sgn", {"k": 6.6, "eta": 0.1, "k1": 35.0, "k2": 16.0})
#: where ``--search`` starts by default (k, eta, k1, k2, cutoff_hz).
START = (6.311, 0.0975, 19.6102, 23.5724, 90.31)
#: the design tuned for the board without its delay (the session before the delay).
LAST_TUNED = ("sat:0.02", {"k": 6.0, "eta": 0.2, "k1": 45.0, "k2": 20.0})
PAPER = ("sgn", {})
F75 = BOARD.estimator
F60 = Estimator("filtered", order=2, cutoff_hz=60.0)
CASES = [
    ("paper gains", PAPER, Estimator("difference")),
    ("paper gains", PAPER, F75),
    ("paper gains", PAPER, Estimator("kalman", q_torque=0.05)),
    ("tuned, no delay", LAST_TUNED, F60),
    ("tuned, no delay", LAST_TUNED, F75),
    ("recommended", RECOMMENDED, Estimator("difference")),
    ("recommended", RECOMMENDED, F60),
    ("recommended", RECOMMENDED, F75),
    ("recommended", RECOMMENDED, Estimator("levant", order=1, L=50.0)),
    ("recommended", RECOMMENDED, Estimator("kalman", q_torque=0.05)),
]


def within(n, radius, seed):
    rng = np.random.default_rng(seed)
    r, th = radius * np.sqrt(rng.uniform(0, 1, n)), rng.uniform(0, 2 * np.pi, n)
    return [[a, 0.0, c, 0.0] for a, c in zip(r * np.cos(th), r * np.sin(th), strict=True)]


def amplitudes(gains, est, starts, anti_windup=True, stop_above=math.inf):
    """Largest |x1|, |x3| over the last 2 s [counts] per start (inf: fell or singular);
    ``anti_windup``: the law told the board's limit; ``stop_above``: return at the first
    start whose amplitude exceeds it (a search's early out)."""
    switch, g = gains
    board = dataclasses.replace(BOARD, estimator=est)
    kw = {"u_max": board.u_max, "anti_windup": True} if anti_windup else {}
    ctrl = control.get("pfl-smc", PEND, switch=switch, **kw, **g)
    out = []
    for x0 in starts:
        tr = simulate(PEND, ctrl, x0, t_final=10.0, board=board)
        ok = tr.status in ("converged", "finished")
        out.append(max(tr.info["band"]["amplitude"]) / COUNT if ok else math.inf)
        if out[-1] > stop_above:
            break
    return np.array(out)


def search(n, start=START, seed=7):
    """The (1+1)-ES of the module docstring from ``start`` (k, eta, k1, k2, cutoff_hz);
    prints each improvement, returns the best objective and point."""
    starts = [[0.0, 0.3, 0.0, 0.0], *within(10, 0.1, 0), *within(30, 0.1, 2)]
    paper_x0 = [[0.4, 0.2, -0.55, 0.2]]

    def objective(v):
        # math.exp, not np.exp: a last-bit difference in a gain can change a limit cycle
        g = dict(zip(("k", "eta", "k1", "k2"), [math.exp(x) for x in v[:4]], strict=True))
        est = Estimator("filtered", order=2, cutoff_hz=float(np.clip(v[4], 15.0, 200.0)))
        a = amplitudes(("sgn", g), est, starts, anti_windup=False, stop_above=6.0)
        if len(a) < len(starts) or not np.all(np.isfinite(a)):
            return math.inf, g, est
        p = amplitudes(("sgn", g), est, paper_x0)[0]
        if not math.isfinite(p):
            return math.inf, g, est
        return float(np.sort(a)[-3:].mean() + 0.3 * max(p - 2.5, 0.0)), g, est

    rng = np.random.default_rng(seed)
    v = np.array([*(math.log(x) for x in start[:4]), start[4]])
    best, g, est = objective(v)
    sigma = np.array([0.2, 0.3, 0.3, 0.2, 8.0])
    for i in range(n):
        c = v + sigma * rng.standard_normal(5)
        s, g, est = objective(c)
        if s < best:
            best, v, sigma = s, c, sigma * 1.1
            print(
                json.dumps({"i": i, "objective": round(best, 3), **g, "cutoff_hz": est.cutoff_hz})
            )
        else:
            sigma = sigma * 0.995
    return best, v


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fresh", type=int, default=100, help="other states within 0.1 rad")
    ap.add_argument("--search", type=int, default=0, help="run the search, N candidates")
    ap.add_argument("--start", default=",".join(map(str, START)), help="k,eta,k1,k2,cutoff_hz")
    args = ap.parse_args()
    if args.search:
        search(args.search, tuple(float(v) for v in args.start.split(",")))
        return
    starts = [[0.4, 0.2, -0.55, 0.2], [0.0, 0.3, 0.0, 0.0], *within(10, 0.1, 0)]
    print(f"board {BOARD.name}: delay {BOARD.delay_s:g} s, estimator {BOARD.estimator.describe()}")
    print("largest |x1|, |x3| over the last 2 s of 10 s [counts of 2048/rev]; inf: fell")
    print(f"{'gains':16s} {'estimator':34s} paper-x0  kick  10 seeded (max)  held<=3")
    for label, gains, est in CASES:
        a = amplitudes(gains, est, starts)
        d = est.describe()
        name = ", ".join(f"{k}={v}" for k, v in d.items() if k != "kind")
        name = d["kind"] + (f" ({name})" if name else "")
        print(f"{label:16s} {name:34s} {a[0]:8.2f} {a[1]:5.2f} {np.max(a[2:]):16.2f} "
              f"{np.sum(a <= 3):5d}/12")  # fmt: skip
    for aw, how in ((True, "told the limit"), (False, "not told (the --fixed sketch)")):
        fresh = amplitudes(RECOMMENDED, F75, within(args.fresh, 0.1, 1), anti_windup=aw)
        print(
            f"recommended + filtered 75 Hz, law {how}, over {args.fresh} other states within "
            f"0.1 rad (seed 1): held within 3 counts {np.mean(fresh <= 3):.0%}, amplitude "
            f"median {np.median(fresh):.2f}, max {np.max(fresh):.2f} counts"
        )


if __name__ == "__main__":
    main()
