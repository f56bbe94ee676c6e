"""The predictor in C, traced from the simulator's own step (:mod:`hsmc.sim.closed_loop`).

A board with ``predictor = true`` hands the law the delayed estimate carried over the delay
on the controller's model, one ``model_step`` (an RK4 step with the input sent over that
period held) per period of delay. ``model_step`` is plain Python on scalars that reaches
the model through the template's global ``affine``; for the trace only, that global is a
recorder that takes the arguments of each of its four calls (sympy expressions of the state,
the input and the earlier calls' results) and answers four fresh symbols. The C then
evaluates the recorded calls in order through ``hsmc_affine`` (the model's affine form,
:attr:`MechanicalSystem.affine_exprs` with the model's parameters as literals) and the
step's outputs from them: the simulator's equations, in its order, single precision.
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import sympy as sp

from ..sim import closed_loop
from ..systems.mechanical import state_symbols
from .avr import compile_with_main, run
from .cprint import literal, printer

#: The symbols the trace runs on: the state carried over and the input held over the step.
XP = tuple(sp.Symbol(f"x[{i}]", real=True) for i in range(4))
U = sp.Symbol("u", real=True)


@dataclass(frozen=True)
class TracedPredictor:
    """One predictor step as sympy: ``calls`` (the arguments of each ``affine`` call, in
    order; the i-th answers the symbols ``a{i}_0..3``), ``outputs`` (the new x1..x4)."""

    h: float
    calls: tuple
    outputs: tuple


@contextmanager
def _recorder(calls: list):
    def affine(x1, x2, x3, x4, p):
        i = len(calls)
        calls.append((x1, x2, x3, x4))
        return sp.symbols(f"a{i}_0:4", real=True)

    saved = closed_loop.affine
    closed_loop.affine = affine
    try:
        yield
    finally:
        closed_loop.affine = saved


def trace(h: float) -> TracedPredictor:
    """``closed_loop.model_step`` over ``h`` [s] on the symbols ``XP``, ``U``."""
    if not (isinstance(h, int | float) and math.isfinite(h) and h > 0):
        raise ValueError(f"the step h must be a positive number [s], got {h!r}")
    calls: list = []
    hs = sp.Symbol(literal(float(h), "float"), positive=True)
    with _recorder(calls):
        out = closed_loop.model_step(*XP, U, hs, None)
    return TracedPredictor(float(h), tuple(calls), tuple(sp.sympify(v) for v in out))


def affine_source(model) -> str:
    """C of ``static void hsmc_affine(float x1, float x2, float x3, float x4, float a[4])``:
    ``(f1, f2, g1, g2)`` of ``model`` (a :class:`MechanicalSystem`), its parameters as
    literals, shared subexpressions once."""
    values = {s: float(v) for s, v in zip(model.param_symbols, model.p, strict=True)}
    exprs = [sp.sympify(e).xreplace(values) for e in model.affine_exprs]
    x = state_symbols()[:4]
    names = sp.symbols("x1:5", real=True)
    exprs = [e.xreplace(dict(zip(x, names, strict=True))) for e in exprs]
    subs, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t"))
    pr = printer("float")
    lines = [
        "static void hsmc_affine(float x1, float x2, float x3, float x4, float a[4])",
        "{",
        "    (void)x1, (void)x2, (void)x3, (void)x4;",
        *(f"    const float {s} = {pr.doprint(e)};" for s, e in subs),
        *(f"    a[{i}] = {pr.doprint(e)};" for i, e in enumerate(reduced)),
        "}",
    ]
    return "\n".join(lines)


def source(traced: TracedPredictor, model) -> str:
    """C (C99 and C++) of the predictor: ``hsmc_affine`` and ``static void
    hsmc_predict_step(float x[4], float u)``: ``x`` carried over one period ``h`` on the
    model with ``u`` held. Needs ``<math.h>``."""
    pr = printer("float")
    lines = [
        f"/* the predictor's step over h = {traced.h!r} s on the controller's model, traced",
        " * from hsmc.sim.closed_loop.model_step (hsmc.codegen.predictor_c): RK4 with the",
        " * input held, the model's affine form with its parameters as literals */",
        affine_source(model),
        "static void hsmc_predict_step(float x[4], float u)",
        "{",
        "    (void)u;",
    ]
    for i, args in enumerate(traced.calls):
        lines.append(f"    float a{i}[4];")
        lines.append(f"    hsmc_affine({', '.join(pr.doprint(a) for a in args)}, a{i});")
        for j in range(4):
            lines.append(f"    const float a{i}_{j} = a{i}[{j}];")
    for i, e in enumerate(traced.outputs):
        lines.append(f"    const float o{i} = {pr.doprint(e)};")
    lines += [f"    x[{i}] = o{i};" for i in range(4)]
    lines.append("}")
    return "\n".join(lines) + "\n"


def predictor_source(model, h: float) -> str:
    """:func:`source` of :func:`trace` for ``model`` at the period ``h`` [s]."""
    return source(trace(h), model)


def run_predictor(c_source: str, x, u, work_dir):
    """The predictor step of ``c_source`` on the simulated ATmega2560 (simavr), one call a
    sample: ``x`` (n, 4) the states, ``u`` (n,) the inputs held. Returns ``(cycles (n,),
    new states (n, 4) as float32)``: each call's cycles between its two GPIOR0 marks and the
    state it returned."""
    x = np.asarray(x, float).reshape(-1, 4)
    u = np.asarray(u, float).reshape(-1)
    if len(u) != len(x):
        raise ValueError(f"u has {len(u)} samples, x has {len(x)}")
    work = Path(work_dir)
    elf = compile_with_main(c_source, "hsmc_predictor.h", "pred_main.c", work, len(x))
    rows = []
    for xi, ui in zip(x, u, strict=True):
        rows += [xi, np.array([ui, 0.0, 0.0, 0.0])]
    feed = iter(rows)
    events = run(elf, work, lambda kind, c, v: next(feed) if kind == "R" else None)
    begin = np.array([e[1] for e in events if e[0] == "B"])
    end = np.array([e[1] for e in events if e[0] == "E"])
    out = np.array([e[2] for e in events if e[0] == "W"], np.float32).reshape(-1, 4)
    return end - begin, out


def predictor_cycles(model, h: float, work_dir, n: int = 50):
    """Cycles of ``n`` predictor steps of ``model`` at the period ``h`` on the simulated
    chip (an ndarray), at seeded states within 0.1 rad and 1 rad/s of the upright, inputs
    within 3."""
    rng = np.random.default_rng(0)
    x = rng.uniform(-1, 1, (n, 4)) * [0.1, 1.0, 0.1, 1.0]
    cycles, _ = run_predictor(predictor_source(model, h), x, rng.uniform(-3, 3, n), work_dir)
    return cycles
