"""The estimators' cost on the ATmega2560 (simavr, 16 MHz) and the pendubot's step with them.

Each estimator of the board record, its C traced from hsmc.sim.estimators
(hsmc.codegen.estimators_c) in ``--float`` and in ``--fixed`` (``fixed_estimator``; Levant
refused; the observers without the revolute wrap), runs 3,000 samples of encoder-like
angles (2048 counts/rev, tests/codegen/test_estimators_c.py's signal) on the simulated chip:
the cycles of each ``hsmc_estimate`` call (median, max), the largest difference from the
Python estimator and, for ``--fixed``, the stated bound on the rates' error. Then Theorem 1
with the tuned gains (k=6, eta=0.2, k1=45, k2=20) in ``--fixed`` (sgn; sat:0.02 with the
anti-windup, u_max 3) and ``--float`` (sat:0.02 with the anti-windup): ``hsmc_step``'s max
over 40 states within 0.01 of the upright (seed 0) and in the firmware's 1 kHz loop closed
around the plant (2 s from a 1 and a 1.5 rad/s kick of x4, the second saturating the tuned
design), the sum with each estimator's max of the same precision, and for ``--fixed`` the
step and the ``--fixed`` 60 Hz filter timed together in that loop (the rates estimated from
the angles, ``estimators_avr.pil_with_estimator``). Run::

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
from hsmc.codegen import avr, board_sketch
from hsmc.codegen.estimators_avr import (
    CHECKED,
    encoder_signal,
    pil_with_estimator,
    python_estimates,
    run_estimator,
)
from hsmc.codegen.estimators_c import estimator_source, fixed_estimator

PEND = systems.get("pendubot")
H, COUNT = 1e-3, 2 * math.pi / 2048
WRAPS = (2 * math.pi, 2 * math.pi)
TUNED = {"k": 6.0, "eta": 0.2, "k1": 45.0, "k2": 20.0}
ESTIMATORS = CHECKED


def main():
    if avr.available():
        sys.exit(avr.available())
    q, u = encoder_signal(3000, 0, H)
    sgn = control.get("pfl-smc", PEND, **TUNED)
    sat = control.get("pfl-smc", PEND, switch="sat:0.02", u_max=3.0, anti_windup=True, **TUNED)
    model = sgn.model
    states = np.random.default_rng(0).uniform(-0.01, 0.01, (40, 4))
    laws, in_loop = {}, {}
    cases = (
        ("fixed, sgn", sgn, "fixed"),
        ("fixed, sat:0.02 + anti-windup", sat, "fixed"),
        ("float, sat:0.02 + anti-windup", sat, "float"),
    )
    with tempfile.TemporaryDirectory() as work:
        for i, (name, ctrl, prec) in enumerate(cases):
            gen = codegen.generate(ctrl, rate_hz=1000.0, precision=prec, u_max=3.0)
            c = avr.measure_cycles(gen, states, Path(work) / f"law{i}")
            laws[name] = int(c.max())
            # the same law in the firmware's 1 kHz loop closed around the plant, 2 s from a
            # 1 rad/s kick of x4 (and 1.5 rad/s, which saturates the tuned design)
            for kick in (1.0, 1.5):
                res = avr.processor_in_the_loop(
                    PEND, ctrl, [0, 0, 0, kick], gen=gen, t_final=2.0,
                    work_dir=Path(work) / f"pil{i}-{kick}",
                )  # fmt: skip
                n_sat = int(np.sum(np.abs(res.u) >= 3.0))
                held = "held" if np.all(res.codes == 0) else "fell"
                laws[f"{name}, closed loop, kick {kick} ({n_sat} saturated steps, {held})"] = int(
                    res.step_cycles.max()
                )
            if prec == "fixed":  # with the board's --fixed filter in the loop, timed together
                bs = board_sketch.settings("pendubot-2048", PEND, ctrl)
                worst = 0
                for kick in ([0, 0.05, 0, 0], [0, 0.3, 0, 0], [0, 0, 0, 1.0]):
                    res = pil_with_estimator(
                        PEND, ctrl, kick, gen=gen, estimator_c=bs.estimator_fixed.source,
                        t_final=2.0, work_dir=Path(work) / f"est{i}-{kick}",
                    )  # fmt: skip
                    worst = max(worst, int(res.step_cycles.max()))
                in_loop[name] = worst
        print(
            "estimator                          precision  cycles median   max   (us)"
            "  max |C - Python|  stated bound (rates)"
        )
        rows = {}
        for est in ESTIMATORS:
            d = est.describe()
            label = d["kind"] + "".join(f" {k}={v}" for k, v in d.items() if k not in ("kind",))
            for prec in ("float", "fixed"):
                bound = "float rounding"
                wraps = WRAPS
                if prec == "float":
                    src = estimator_source(est, H, model, (COUNT, COUNT), WRAPS)
                else:
                    wraps = (0.0, 0.0)  # the fixed observers: about the upright at 0
                    try:
                        fx = fixed_estimator(est, H, model, (COUNT, COUNT), wraps, u_max=3.0)
                    except ValueError as e:
                        print(f"{label[:34]:34s} fixed      refused: {str(e).split(':')[0]}")
                        continue
                    src = fx.source
                    bound = f"{fx.err[1]:.1e}, {fx.err[3]:.1e}"
                cyc, y = run_estimator(src, q, u, Path(work) / f"{est.kind}-{prec}")
                ref = python_estimates(est, q, u, H, model, (COUNT, COUNT), wraps)
                rows[(label, prec)] = int(cyc.max())
                print(f"{label[:34]:34s} {prec:9s} {int(np.median(cyc[1:])):13d} "
                      f"{int(cyc.max()):5d} {cyc.max() / 16:6.0f}  "
                      f"{np.abs(y - ref).max():16.1e}  {bound}")  # fmt: skip
    for name, c in in_loop.items():
        print(
            f"\nTheorem 1 tuned, {name}, with the --fixed 60 Hz filter in the 1 kHz loop (2 s "
            f"from 3 kicks), the two timed together: at most {c} cycles = {c / 16e3:.3f} ms"
        )
    for name, c in laws.items():
        prec = "fixed" if name.startswith("fixed") else "float"
        print(f"\nTheorem 1 tuned, {name}: hsmc_step max {c} cycles ({c / 16:.0f} us); with:")
        for (label, p), e in rows.items():
            if p == prec:
                print(f"  {label[:34]:34s} ({p}) {c + e:6d} cycles = {(c + e) / 16e3:.3f} ms")


if __name__ == "__main__":
    main()
