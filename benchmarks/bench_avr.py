"""Cycles of one generated ``hsmc_step`` on the paper's board, the ATmega2560 at 16 MHz,
simulated cycle by cycle in simavr (``hsmc.codegen.avr``; docs/hardware.md section 3).

For each system and law: the C of ``hsmc codegen`` in ``--float`` (soft float, "before")
and in ``--fixed`` (the 32-bit fixed-point law, "after"), each built with avr-gcc -Os and
timed at the same 40 states of the host's 1 kHz sampled run from the paper's x(0) (2 s).
Printed: a Markdown table of the cycles (min, median, max) of both, the microseconds of the
max and its fraction of the period at 100, 500 and 1000 Hz. A law ``--fixed`` cannot bound
(the Furuta model divides by cos x1) says so in its row. Cycle counts are the simulator's,
so they do not depend on the machine running it. Run::

    python benchmarks/bench_avr.py
"""

from __future__ import annotations

import sys
import tempfile

import numpy as np

from hsmc import codegen, control, systems
from hsmc.codegen import avr
from hsmc.sim.simulate import simulate

CASES = [
    ("pendubot", "pfl-smc"),
    ("pendubot", "smc-smc"),
    ("quadrotor-stand", "pfl-smc"),
    ("quadrotor-stand", "smc-smc"),
    ("furuta", "smc-smc"),
]
RATES = (100, 500, 1000)


def _cells(ctrl, precision, states):
    """(min, median, max cycles, us of the max, fractions) or the reason it is not made."""
    try:
        gen = codegen.generate(ctrl, rate_hz=1000.0, precision=precision)
    except ValueError as e:
        return str(e)
    with tempfile.TemporaryDirectory() as work:
        c = avr.measure_cycles(gen, states, work)
    frac = " / ".join(f"{c.max() / avr.F_CPU * r:.2f}" for r in RATES)
    return f"{c.min()}, {int(np.median(c))}, {c.max()}", f"{c.max() / avr.F_CPU * 1e6:.0f}", frac


def main() -> int:
    why = avr.available()
    if why:
        print(f"skipped: {why}")
        return 0
    print(
        "| system | law | --float cycles (min, median, max) | us | at 100 / 500 / 1000 Hz "
        "| --fixed cycles (min, median, max) | us | at 100 / 500 / 1000 Hz |"
    )
    print("|---|---|---:|---:|---|---:|---:|---|")
    for name, law in CASES:
        plant = systems.get(name)
        ctrl = control.get(law, plant)
        x0 = control.paper_x0(name, law)
        run = simulate(plant, ctrl, x0, t_final=2.0, control_period=1e-3)
        states = run.x[np.linspace(0, len(run.x) - 1, 40).astype(int), :4]
        row = [name, law]
        for precision in ("float", "fixed"):
            cells = _cells(ctrl, precision, states)
            row += [f"not generated: {cells}", "-", "-"] if isinstance(cells, str) else cells
        print("| " + " | ".join(row) + " |", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
