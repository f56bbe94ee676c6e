"""The generated estimators on the paper's board (ATmega2560, simavr), sample by sample.

:func:`run_estimator` builds ``avr/est_main.c`` around the C of
:mod:`hsmc.codegen.estimators_c` and runs it in simavr through the same driver as the law's
benchmark (:func:`hsmc.codegen.avr.run`): each sample's angles and input go in, the four
outputs come back exactly (9 digits of a float) with the cycles of the estimator's call.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..sim.estimators import N_EST_STATE, Estimator, estimate
from .avr import as_fed, compile_firmware, compile_with_main, processor_in_the_loop, run

#: Every estimator kind, with the parameters the chip checks it with
#: (tests/codegen/test_estimators_c.py) and times it with (benchmarks/estimators_avr.py).
CHECKED = (
    Estimator("difference"),
    Estimator("filtered", order=1, cutoff_hz=20.0),
    Estimator("filtered", order=2, cutoff_hz=60.0),
    Estimator("levant", order=1, L=50.0),
    Estimator("levant", order=2, L=300.0),
    Estimator("kalman", q_torque=0.05),
    Estimator("luenberger", poles=(0.8, 0.81, 0.82, 0.83)),
)


def encoder_signal(n: int = 3000, seed: int = 0, h: float = 1e-3, counts_per_rev: int = 2048):
    """Angles on the encoder's grid (two sines, a count of seeded jitter on x1) and an input,
    ``n`` samples ``h`` [s] apart, as the float32 values the chip receives: ``(q (n, 2), u
    (n,))``."""
    count = 2.0 * np.pi / counts_per_rev
    rng = np.random.default_rng(seed)
    t = np.arange(n) * h
    a1 = 0.2 * np.sin(2 * np.pi * 1.3 * t) + count * rng.standard_normal(n)
    a3 = 0.15 * np.cos(2 * np.pi * 0.7 * t) - 0.05
    q = np.floor(np.column_stack([a1, a3]) / count + 0.5) * count
    u = 0.5 * np.sin(2 * np.pi * 2.0 * t)
    fed = as_fed(np.column_stack([q[:, 0], u, q[:, 1], 0 * u])).astype(float)
    return fed[:, [0, 2]], fed[:, 1]


def python_estimates(est: Estimator, q, u, h: float, model, quantum, wraps) -> np.ndarray:
    """The simulator's estimator (:func:`hsmc.sim.estimators.estimate`, double) at each
    sample of ``q`` (n, 2) and ``u`` (n,): the (n, 4) outputs the C is checked against."""
    par = est.parameters(h, model, quantum)
    E = np.zeros(N_EST_STATE)
    return np.array(
        [
            estimate(est.code, par, E, k, q[k, 0], 0.0, q[k, 1], 0.0, u[k], h, *wraps)
            for k in range(len(q))
        ]
    )


def compile_estimator(c_source: str, work_dir, n_steps: int) -> Path:
    """Build the estimator firmware for ``n_steps`` samples in ``work_dir``; its ELF."""
    return compile_with_main(c_source, "hsmc_estimator.h", "est_main.c", work_dir, n_steps)


def run_estimator(c_source: str, q, u_prev, work_dir):
    """The estimator of ``c_source`` on the simulated chip at each sample.

    Parameters
    ----------
    q : array (n, 2)
        The measured angles x1, x3 at each sample [rad] (sent as 9-digit floats).
    u_prev : array (n,)
        The input sent over the period before each sample.

    Returns
    -------
    cycles : ndarray (n,)
        Cycles of each ``hsmc_estimate`` call (between its two GPIOR0 marks, one cycle of
        the mark included).
    y : ndarray (n, 4), float32
        The estimator's outputs x1..x4 at each sample, as the chip computed them.
    """
    q = np.asarray(q, float).reshape(-1, 2)
    u_prev = np.asarray(u_prev, float).reshape(-1)
    if len(u_prev) != len(q):
        raise ValueError(f"u_prev has {len(u_prev)} samples, q has {len(q)}")
    work = Path(work_dir)
    elf = compile_estimator(c_source, work, len(q))
    feed = iter(np.column_stack([q[:, 0], u_prev, q[:, 1], np.zeros(len(q))]))
    events = run(elf, work, lambda kind, c, v: next(feed) if kind == "R" else None)
    begin = np.array([e[1] for e in events if e[0] == "B"])
    end = np.array([e[1] for e in events if e[0] == "E"])
    y = np.array([e[2] for e in events if e[0] == "W"], np.float32).reshape(-1, 4)
    return end - begin, y


def estimator_cycles(c_source: str, work_dir, n: int = 200, counts_per_rev: int = 2048):
    """The estimator's cycles at its ``n`` samples on the chip (the first, its set-up, left
    out): a slow sine of 0.1 rad on the encoder grid with a count of seeded jitter, a small
    input (what a balancing pendubot sees)."""
    rng = np.random.default_rng(0)
    q = 2.0 * np.pi / counts_per_rev
    t = np.arange(n + 1) * 1e-3
    a = np.column_stack([0.1 * np.sin(2 * np.pi * t), -0.1 * np.cos(2 * np.pi * t)])
    a = np.floor((a + q * rng.standard_normal(a.shape)) / q + 0.5) * q
    cycles, _ = run_estimator(c_source, a, 0.2 * np.sin(6 * t), work_dir)
    return cycles[1:]


def pil_with_estimator(system, controller, x0, *, gen, estimator_c: str, t_final, work_dir):
    """:func:`hsmc.codegen.avr.processor_in_the_loop` with the estimator in the loop: the
    firmware's 1 kHz loop (``bench_main.c``, ``HSMC_ESTIMATOR``) reads the plant's state,
    estimates the rates from its two angles and the u it wrote last period, and steps; the
    result's ``step_cycles`` are the estimator's and the step's together."""
    from .build import write

    work = Path(work_dir)
    work.mkdir(parents=True, exist_ok=True)
    write(gen, work / "src", sketch_name="")
    (work / "src" / "hsmc_estimator.h").write_text(estimator_c)
    n = int(round(t_final * gen.rate_hz))
    elf = compile_firmware(work / "src", work / "pil_est.elf", mode=1, n_steps=n,
                           rate_hz=gen.rate_hz, defines=("-DHSMC_ESTIMATOR",))  # fmt: skip
    return processor_in_the_loop(
        system, controller, x0, gen=gen, t_final=t_final, work_dir=work, elf=elf
    )
