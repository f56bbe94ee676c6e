"""The estimators' cost on the ATmega2560 (simavr, 16 MHz) and the pendubot's step with them.

Each estimator of the board record, its C traced from hsmc.sim.estimators
(hsmc.codegen.estimators_c), runs 3,000 samples of encoder-like angles (2048 counts/rev,
tests/codegen/test_estimators_c.py's signal) on the simulated chip: the cycles of each
``hsmc_estimate`` call (median, max) and the largest difference from the Python estimator.
Then Theorem 1 with the tuned gains (k=6, eta=0.2, k1=45, k2=20) in ``--fixed`` (sgn) and
``--float`` (sat:0.02 with the anti-windup, u_max 3): ``hsmc_step``'s cycles over 40
states within 0.01 of the upright (seed 0), and the sum with each estimator's max. Run::

    python benchmarks/estimators_avr.py

docs/hardware.md (section 3c) quotes its output.
"""

from __future__ import annotations

import math
import sys
import tempfile
from pathlib import Path

import numpy as np

from hsmc import codegen, control, systems
from hsmc.codegen import avr
from hsmc.codegen.estimators_avr import run_estimator
from hsmc.codegen.estimators_c import estimator_source
from hsmc.sim.estimators import N_EST_STATE, Estimator, estimate

PEND = systems.get("pendubot")
H, COUNT = 1e-3, 2 * math.pi / 2048
WRAPS = (2 * math.pi, 2 * math.pi)
TUNED = {"k": 6.0, "eta": 0.2, "k1": 45.0, "k2": 20.0}
ESTIMATORS = [
    Estimator("difference"),
    Estimator("filtered", order=1, cutoff_hz=20.0),
    Estimator("filtered", order=2, cutoff_hz=60.0),
    Estimator("levant", order=1, L=50.0),
    Estimator("levant", order=2, L=300.0),
    Estimator("kalman", q_torque=0.05),
    Estimator("luenberger", poles=(0.8, 0.81, 0.82, 0.83)),
]


def _signal(n=3000, seed=0):
    """tests/codegen/test_estimators_c.py's angles (on the 2048-count grid) and input, as
    the float32 values the chip receives."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) * H
    a1 = 0.2 * np.sin(2 * np.pi * 1.3 * t) + COUNT * rng.standard_normal(n)
    a3 = 0.15 * np.cos(2 * np.pi * 0.7 * t) - 0.05
    qq = np.floor(np.column_stack([a1, a3]) / COUNT + 0.5) * COUNT
    u = 0.5 * np.sin(2 * np.pi * 2.0 * t)
    fed = avr.as_fed(np.column_stack([qq[:, 0], u, qq[:, 1], 0 * u])).astype(float)
    return fed[:, [0, 2]], fed[:, 1]


def main():
    if avr.available():
        sys.exit(avr.available())
    q, u = _signal()
    fixed = control.get("pfl-smc", PEND, **TUNED)
    flt = control.get("pfl-smc", PEND, switch="sat:0.02", u_max=3.0, anti_windup=True, **TUNED)
    model = fixed.model
    states = np.random.default_rng(0).uniform(-0.01, 0.01, (40, 4))
    laws = {}
    with tempfile.TemporaryDirectory() as work:
        for name, ctrl, prec in (("fixed, sgn", fixed, "fixed"), ("float, sat:0.02", flt, "float")):
            gen = codegen.generate(ctrl, rate_hz=1000.0, precision=prec, u_max=3.0)
            c = avr.measure_cycles(gen, states, Path(work) / prec)
            laws[name] = int(c.max())
        print("estimator                          cycles median   max   (us)  max |C - Python|")
        rows = []
        for est in ESTIMATORS:
            src = estimator_source(est, H, model, (COUNT, COUNT), WRAPS)
            cyc, y = run_estimator(src, q, u, Path(work) / est.kind)
            par = est.parameters(H, model, (COUNT, COUNT))
            E = np.zeros(N_EST_STATE)
            ref = np.array(
                [
                    estimate(est.code, par, E, k, q[k, 0], 0.0, q[k, 1], 0.0, u[k], H, *WRAPS)
                    for k in range(len(q))
                ]
            )
            d = est.describe()
            label = d["kind"] + "".join(f" {k}={v}" for k, v in d.items() if k not in ("kind",))
            rows.append((label, int(cyc.max())))
            print(f"{label[:34]:34s} {int(np.median(cyc[1:])):13d} {int(cyc.max()):5d} "
                  f"{cyc.max() / 16:6.0f}  {np.abs(y - ref).max():.1e}")  # fmt: skip
    for name, c in laws.items():
        print(f"\nTheorem 1 tuned, {name}: hsmc_step max {c} cycles ({c / 16:.0f} us); with:")
        for label, e in rows:
            print(f"  {label[:34]:34s} {c + e:6d} cycles = {(c + e) / 16e3:.3f} ms")


if __name__ == "__main__":
    main()
