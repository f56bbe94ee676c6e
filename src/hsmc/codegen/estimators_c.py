"""The estimators in C, traced from the simulator's own functions (:mod:`hsmc.sim.estimators`).

The rate estimators are plain Python on scalars, so :func:`hsmc.sim.estimators.estimate`
called with sympy symbols for the angles, the input already sent and the estimator's state
``E`` returns its equations symbolically, for the first sample (``k = 0``) and for every
later one; the C printer writes those very expressions (one source of the equations, as
:mod:`hsmc.codegen.trace` does for the laws). The parameters (``par``: the filter's
coefficients, the differentiator's ``L``, the observer's ``Ad, Bd, M``) are numbers baked in
as literals, designed by the same :meth:`Estimator.parameters` the simulator calls, for the
nominal sample time ``h`` (the simulator's; the C uses ``h``, not the measured period, so the
two run the same recursion).

Two parts branch and cannot be traced; for the trace only, the module globals through which
the estimator reaches them are replaced by opaque functions the C defines with the same
comparisons:

- ``signed_power(e, a)`` (Levant's differentiator) becomes ``hsmc_sgn(e)`` (``a = 0``),
  ``hsmc_spow_1_2(e)`` (``a = 1/2``) or ``hsmc_spow_2_3(e)`` (``a = 2/3``);
- ``offset(x, w)`` (the observer's nearest equivalent upright) becomes ``hsmc_offset1(x)`` /
  ``hsmc_offset3(x)`` for a revolute angle (``x - w floor(x / w + 1/2)``), ``x`` otherwise.

The C is single precision (``float``, as ``--float`` and the float interface of ``--fixed``);
``--fixed`` estimators are not generated (the report of issue 22 says so).
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass

import sympy as sp

from ..sim import estimators as est_mod
from ..sim.estimators import EST_LEVANT, EST_MEASURED, N_EST_STATE, Estimator
from .cprint import literal, printer

#: The symbols the trace runs on: the two measured angles, the input sent over the last
#: period, the estimator's state.
Y1, Y3, U_PREV = sp.symbols("q1 q3 u_prev", real=True)
E_SYMS = tuple(sp.Symbol(f"hsmc_est_E[{i}]", real=True) for i in range(N_EST_STATE))


class _SignedPower(sp.Function):
    """``signed_power(e, p)`` for one ``p``, printed as the C function of the class's name."""

    nargs = 1

    @classmethod
    def eval(cls, e):
        if e.is_zero:  # 0 at 0, as signed_power: the first sample's state prints as numbers
            return sp.S.Zero
        return None


class hsmc_sgn(_SignedPower):  # noqa: N801  (printed as the C function of that name)
    """``signed_power(e, 0)``: the sign of ``e`` (0 at 0)."""


class hsmc_spow_1_2(_SignedPower):  # noqa: N801
    """``signed_power(e, 1/2)``."""


class hsmc_spow_2_3(_SignedPower):  # noqa: N801
    """``signed_power(e, 2/3)``."""


class hsmc_offset1(sp.Function):  # noqa: N801
    """``offset(x, w1)`` of a revolute x1."""

    nargs = 1


class hsmc_offset3(sp.Function):  # noqa: N801
    """``offset(x, w3)`` of a revolute x3."""

    nargs = 1


_POWERS = {0.0: hsmc_sgn, 0.5: hsmc_spow_1_2, 2.0 / 3.0: hsmc_spow_2_3}
_C_HELPERS = {
    "hsmc_sgn": (
        "static float hsmc_sgn(float e) {{ return e > 0.0F ? 1.0F : (e < 0.0F ? -1.0F : 0.0F); }}"
    ),
    "hsmc_spow_1_2": (
        "static float hsmc_spow_1_2(float e)\n{{\n    const float m = sqrtf(fabsf(e));\n"
        "    return e > 0.0F ? m : (e < 0.0F ? -m : 0.0F);\n}}"
    ),
    "hsmc_spow_2_3": (
        "static float hsmc_spow_2_3(float e)\n{{\n"
        "    const float m = powf(fabsf(e), 2.0F / 3.0F);\n"
        "    return e > 0.0F ? m : (e < 0.0F ? -m : 0.0F);\n}}"
    ),
    "hsmc_offset1": (
        "static float hsmc_offset1(float x) {{ return x - {w} * floorf(x / {w} + 0.5F); }}"
    ),
    "hsmc_offset3": (
        "static float hsmc_offset3(float x) {{ return x - {w} * floorf(x / {w} + 0.5F); }}"
    ),
}


@dataclass(frozen=True)
class TracedEstimator:
    """An estimator's two samples as sympy: ``first`` (``k = 0``) and ``later``, each
    ``(outputs (x1, x2, x3, x4), state (N_EST_STATE new values of E))``, in ``Y1, Y3,
    U_PREV`` and ``E_SYMS``."""

    estimator: Estimator
    h: float
    first: tuple
    later: tuple
    wraps: tuple


def _lit(v: float) -> sp.Symbol:
    """A positive constant as a symbol printed as its float literal."""
    return sp.Symbol(literal(float(v), "float"), positive=True)


@contextmanager
def _stand_ins(w1: float, w3: float):
    def signed_power(e, a):
        for key, fn in _POWERS.items():
            if abs(a - key) < 1e-15:
                return fn(e)
        raise ValueError(f"signed_power with the exponent {a!r} has no C stand-in")

    def offset(x, wrap):
        if wrap == 0.0:
            return x
        # kalman() takes the offsets of E[0] (x1, wrap w1) and E[2] (x3, wrap w3)
        if x == E_SYMS[0]:
            return hsmc_offset1(x)
        if x == E_SYMS[2]:
            return hsmc_offset3(x)
        raise ValueError(f"offset of {x} has no C stand-in")

    saved = est_mod.signed_power, est_mod.offset
    est_mod.signed_power, est_mod.offset = signed_power, offset
    try:
        yield
    finally:
        est_mod.signed_power, est_mod.offset = saved


def trace(est: Estimator, h: float, model=None, quantum=(0.0, 0.0), wraps=(0.0, 0.0)):
    """The equations of ``est`` at the sample time ``h`` [s] as :class:`TracedEstimator`:
    :func:`hsmc.sim.estimators.estimate` itself run on sympy symbols, with ``par`` from
    ``est.parameters(h, model, quantum)`` (what the simulator uses); ``wraps``: ``(w1,
    w3)``, 2 pi for a revolute angle, else 0 (the observer's nearest upright)."""
    if not isinstance(est, Estimator):
        raise ValueError(f"estimator must be an hsmc.sim.estimators.Estimator, got {est!r}")
    if est.code == EST_MEASURED:
        raise ValueError(
            "the 'measured' estimator reads the rates from sensors; an encoder sketch has only "
            "the angles: choose difference, filtered, levant, kalman or luenberger"
        )
    if not (isinstance(h, int | float) and math.isfinite(h) and h > 0):
        raise ValueError(f"the sample time h must be a positive number [s], got {h!r}")
    par = [float(v) for v in est.parameters(float(h), model, quantum)]
    if est.code != EST_LEVANT:
        # the coefficients as symbols named by their literal (sign apart): a number times a
        # sum would be distributed by sympy, a symbol is not, so the C keeps the Python's
        # order of operations (and its operation count)
        par = [math.copysign(1.0, v) * _lit(abs(v)) if v != 0.0 else 0.0 for v in par]
    w1, w3 = (float(w) for w in wraps)
    # h as a literal: Levant's differentiator multiplies by it; the differences divide by it,
    # printed as a product with the literal 1/h (a float division costs three products on
    # the ATmega2560; 1/h is exact at the usual rates, 1 kHz: 1000)
    h_arg = _lit(h) if est.code == EST_LEVANT else 1 / _lit(1.0 / h)
    samples = []
    with _stand_ins(w1, w3):
        for k in (0, 1):
            E = list(E_SYMS)
            out = est_mod.estimate(
                est.code, par, E, k, Y1, sp.S.Zero, Y3, sp.S.Zero, U_PREV, h_arg, w1, w3
            )
            samples.append((tuple(sp.sympify(v) for v in out), tuple(sp.sympify(v) for v in E)))
    return TracedEstimator(est, float(h), samples[0], samples[1], (w1, w3))


def _body(pr, outputs, state, indent="        ") -> list[str]:
    """C statements: temporaries, then the outputs and the new state, all from the old."""
    changed = [(i, v) for i, v in enumerate(state) if v != E_SYMS[i]]
    exprs = list(outputs) + [v for _, v in changed]
    subs, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t"))
    lines = [f"{indent}const float {s} = {pr.doprint(e)};" for s, e in subs]
    n = len(outputs)
    for i, e in enumerate(reduced[:n]):
        lines.append(f"{indent}const float o{i} = {pr.doprint(e)};")
    for j, e in enumerate(reduced[n:]):
        lines.append(f"{indent}const float e{j} = {pr.doprint(e)};")
    for j, (i, _) in enumerate(changed):
        lines.append(f"{indent}hsmc_est_E[{i}] = e{j};")
    lines += [f"{indent}y[{i}] = (hsmc_real)o{i};" for i in range(n)]
    return lines


def source(traced: TracedEstimator) -> str:
    """C (C99 and C++) of the estimator: ``static float hsmc_est_E[]``, the helpers it needs
    and ``static void hsmc_estimate(const float q[2], float u_prev, hsmc_real y[4])``: the
    state the law sees from the measured angles ``q`` and the input sent over the last
    period. Needs ``hsmc_real`` (the generated header) and ``<math.h>``."""
    pr = printer("float")
    pr.known_functions.update({n: n for n in _C_HELPERS})  # the stand-ins print as named
    exprs = [*traced.first[0], *traced.first[1], *traced.later[0], *traced.later[1]]
    used = sorted({type(f).__name__ for e in exprs for f in e.atoms(sp.Function)})
    wmap = {"hsmc_offset1": traced.wraps[0], "hsmc_offset3": traced.wraps[1]}
    helpers = [_C_HELPERS[n].format(w=literal(wmap.get(n, 1.0), "float")) for n in used]
    d = traced.estimator.describe()
    what = ", ".join(f"{k}={v}" for k, v in d.items() if k != "kind")
    lines = [
        f"/* the {d['kind']} estimator{f' ({what})' if what else ''} at h = {traced.h!r} s,",
        " * traced from hsmc.sim.estimators.estimate (hsmc.codegen.estimators_c): the",
        " * simulator's equations, its parameters as literals */",
        f"static float hsmc_est_E[{N_EST_STATE}];",
        "static unsigned char hsmc_est_started = 0;",
        *helpers,
        "static void hsmc_estimate(const float q[2], float u_prev, hsmc_real y[4])",
        "{",
        "    const float q1 = q[0], q3 = q[1];",
        "    (void)q1, (void)q3, (void)u_prev;",
        "    if (!hsmc_est_started) {",
        "        hsmc_est_started = 1;",
        *_body(pr, *traced.first),
        "        return;",
        "    }",
        "    {",
        *_body(pr, *traced.later),
        "    }",
        "}",
    ]
    return "\n".join(lines) + "\n"


def estimator_source(est, h, model=None, quantum=(0.0, 0.0), wraps=(0.0, 0.0)) -> str:
    """:func:`source` of :func:`trace`."""
    return source(trace(est, h, model, quantum, wraps))
