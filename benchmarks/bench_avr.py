"""Cycles of the generated ``hsmc_step`` on the paper's board, the ATmega2560 at 16 MHz, in a
closed loop on the simulated chip (simavr, ``hsmc.codegen.avr``; docs/hardware.md section 3).

For each shipped system and law, ``--float`` (soft float) and ``--fixed`` (the 32-bit
fixed-point law): the firmware's Timer1 loop at 1 kHz closes the loop around hsmc's plant
from the paper's x(0) for 2 s (``processor_in_the_loop``), and every period's step is timed
between two GPIOR0 writes (one ``out`` instruction each: the count includes one cycle of
it). Printed: a Markdown table of the step's cycles over the 2,000 periods (min, median,
99th percentile, max), the max in microseconds, the fraction of steps over 0.5 ms and over
1 ms, the firmware's overruns (periods whose work ended after the next tick) and the
longest sensor-to-actuator delay. ``--sketch`` adds the generated Arduino sketch itself
(pendubot, Theorem 1, ``--fixed``) through its encoder pins from a 0.05 rad/s kick: the
cycles of each period's whole work (read the encoders, estimate, step, write the PWM) as the
sketch's loop runs them, with its encoder interrupts: with the sketch's own backward
difference, and with the board ``pendubot-2048`` (its ``--fixed`` filter, the law told
u_max). Cycle counts are the simulator's, so they do not depend on the machine running it.
Run::

    python benchmarks/bench_avr.py [--sketch]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from hsmc import codegen, control, systems
from hsmc.codegen import arduino, avr, board_sketch

CASES = [
    (s, law) for s in ("pendubot", "quadrotor-stand", "furuta") for law in ("pfl-smc", "smc-smc")
]
RATE = 1000.0
MS = avr.F_CPU // 1000  # cycles in 1 ms


def _stats(c) -> list[str]:
    c = np.asarray(c)
    return [
        f"{c.min()}, {int(np.median(c))}, {int(np.percentile(c, 99))}, {c.max()}",
        f"{c.max() / avr.F_CPU * 1e6:.0f}",
        f"{np.mean(c > MS / 2):.3f}",
        f"{np.mean(c > MS):.3f}",
    ]


def _row(name, law, precision) -> list[str]:
    plant = systems.get(name)
    ctrl = control.get(law, plant)
    try:
        gen = codegen.generate(ctrl, rate_hz=RATE, precision=precision)
    except ValueError as e:
        return [f"not generated: {e}", "-", "-", "-", "-", "-"]
    x0 = control.paper_x0(name, law)
    with tempfile.TemporaryDirectory() as work:
        res = avr.processor_in_the_loop(plant, ctrl, x0, gen=gen, t_final=2.0, work_dir=work)
    if np.any(res.codes != 0):
        first = int(np.argmax(res.codes != 0))
        note = f" (code {res.codes[first]} at period {first})"
    else:
        note = ""
    return [*_stats(res.step_cycles), f"{res.overruns}{note}", f"{res.delay.max() * 1e3:.3f}"]


def _sketch() -> None:
    plant = systems.get("pendubot")
    ctrl = control.get("pfl-smc", plant)
    gen = codegen.generate(ctrl, rate_hz=RATE, precision="fixed")
    bs = board_sketch.settings("pendubot-2048", plant, ctrl)
    with_board = codegen.generate(ctrl, rate_hz=RATE, precision="fixed", u_max=bs.u_max)
    for label, g, board in (
        ("its own backward difference", gen, None),
        ("--board pendubot-2048: the --fixed 2nd-order 60 Hz filter, u_max 3", with_board, bs),
    ):
        with tempfile.TemporaryDirectory() as work:
            work = Path(work)
            if board is None:
                codegen.write(g, work / "pendubot")
            else:
                board_sketch.write(g, work / "pendubot", board)
            ino = work / "pendubot" / "pendubot.ino"
            elf = avr.build_sketch(ino, work / "build", trace=True)
            pins = arduino.Pins() if board is None else board.pins
            res = avr.pins_in_the_loop(
                plant, ctrl, [0, 0.05, 0, 0], elf=elf, pins=pins, t_final=2.0, work_dir=work
            )
        w = res.work_cycles
        print(
            f"\nThe sketch (pendubot, pfl-smc, --fixed, 1 kHz, encoder pins, kick 0.05 rad/s, 2 s;"
            f" {label}): {len(w)} periods; work per period (cycles) min, median, p99, max = "
            f"{_stats(w)[0]}; max {w.max() / avr.F_CPU * 1e3:.3f} ms; over 0.5 ms: "
            f"{np.mean(w > MS / 2):.3f}; overruns {res.overruns}; stop code {res.stop_code}"
        )


def main() -> int:
    why = avr.available()
    if why:
        print(f"skipped: {why}")
        return 0
    print(
        "| system | law | precision | step cycles (min, median, p99, max) | max us "
        "| > 0.5 ms | > 1 ms | overruns | max read-to-write [ms] |"
    )
    print("|---|---|---|---:|---:|---:|---:|---:|---:|")
    for name, law in CASES:
        for precision in ("float", "fixed"):
            row = [name, law, precision, *_row(name, law, precision)]
            print("| " + " | ".join(row) + " |", flush=True)
    if "--sketch" in sys.argv[1:]:
        why = avr.arduino_available()
        print(f"\nsketch skipped: {why}" if why else "", end="")
        if not why:
            _sketch()
    return 0


if __name__ == "__main__":
    sys.exit(main())
