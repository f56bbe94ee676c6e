"""Portable C99 for a controller: one header, one source, nothing beyond ``math.h``.

The expressions are printed from the same symbolic objects the Python path evaluates: the
system's affine form (``MechanicalSystem.affine_exprs``), the law traced by
:mod:`hsmc.codegen.trace`, and the internal-state update traced from the law's ``advance``.
Gains and the model's parameters are baked in as ``static const`` values.

Generated interface (``hsmc_controller.h``)::

    typedef double hsmc_real;              /* float with --float */
    typedef struct { hsmc_real x5, x6, zeta, s, S, u; } hsmc_state;
    void hsmc_init(hsmc_state *st, const hsmc_real y[4]);
    int  hsmc_eval(const hsmc_real y[4], hsmc_real x5, hsmc_real x6, hsmc_real out[4]);
    int  hsmc_step(hsmc_state *st, const hsmc_real y[4], hsmc_real h, hsmc_real *u);

``y`` is the measured plant state ``(x1, x2, x3, x4)`` [rad, rad/s, rad, rad/s] as offsets
from the equilibrium, ``h`` the time [s] until the next call. The return value is
``HSMC_OK`` (0), ``HSMC_SINGULAR_G1`` (1), ``HSMC_SINGULAR_DEN`` (2), the law's codes, or
``HSMC_BAD_STEP`` (3) for a step ``h`` that is not a positive finite number.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import sympy as sp
from sympy.codegen.ast import float32, float64, real
from sympy.printing.c import C99CodePrinter

from ..control.switching import SAT, SGN, TANH
from . import trace as tr

PRECISIONS = ("double", "float")
HEADER, SOURCE = "hsmc_controller.h", "hsmc_controller.c"


@dataclass
class GeneratedC:
    """The generated files (name -> text) and what they were made from."""

    files: dict
    precision: str
    rate_hz: float
    system: str
    controller: str
    gains: dict
    params: dict
    switch: str


def _literal(value: float, precision: str) -> str:
    if not math.isfinite(value):
        raise ValueError(f"cannot write the non-finite constant {value} into C")
    text = repr(float(value))
    if "e" not in text and "." not in text:
        text += ".0"
    return text + ("F" if precision == "float" else "")


def _printer(precision: str) -> C99CodePrinter:
    alias = float32 if precision == "float" else float64
    return C99CodePrinter(
        {"type_aliases": {real: alias}, "user_functions": {"hsmc_switch": "hsmc_switch"}}
    )


def _assignments(printer, exprs, targets, prefix, indent="    ") -> list[str]:
    """``cse`` of ``exprs``, printed as C statements assigning ``targets``."""
    subs, reduced = sp.cse(list(exprs), symbols=sp.numbered_symbols(prefix), optimizations="basic")
    lines = [f"{indent}const hsmc_real {lhs} = {printer.doprint(rhs)};" for lhs, rhs in subs]
    lines += [f"{indent}{t} = {printer.doprint(e)};" for t, e in zip(targets, reduced, strict=True)]
    return lines


def _switch_body(kind: int, precision: str) -> list[str]:
    """``hsmc_switch`` for the chosen kind, as :func:`hsmc.control.switching.switch`."""
    f = "f" if precision == "float" else ""
    one, zero = _literal(1.0, precision), _literal(0.0, precision)
    if kind == SAT:
        return [
            "    const hsmc_real v = S / HSMC_SWITCH_EPS;",
            f"    return fmin{f}(fmax{f}(v, -{one}), {one});",
        ]
    if kind == TANH:
        return [f"    return tanh{f}(S / HSMC_SWITCH_EPS);"]
    assert kind == SGN
    return [
        f"    if (S > {zero}) return {one};",
        f"    if (S < {zero}) return -{one};",
        f"    return {zero};",
    ]


def generate(controller, rate_hz: float = 1000.0, precision: str = "double") -> GeneratedC:
    """C99 header and source of ``controller`` (its model's nominal parameters, its gains).

    Parameters
    ----------
    controller : hsmc.control.Controller
    rate_hz : float
        The controller rate the code is meant to run at [Hz]; written as ``HSMC_RATE_HZ`` and
        ``HSMC_PERIOD_S`` (``hsmc_step`` still takes the actual step).
    precision : {"double", "float"}
        ``hsmc_real`` and the math functions (``sin`` or ``sinf``).
    """
    if precision not in PRECISIONS:
        raise ValueError(f"unknown precision {precision!r}; accepted: {PRECISIONS}")
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate must be a positive finite number of Hz, got {rate_hz}")
    model, spec = controller.model, controller.spec
    law = tr.trace_law(controller)
    p = _printer(precision)
    lit = lambda v: _literal(v, precision)  # noqa: E731

    # the model's parameters as C constants named param_<name>
    psub = {s: sp.Symbol(f"param_{s.name}", real=True) for s in model.param_symbols}
    affine = [sp.sympify(e).subs(psub) for e in model.affine_exprs]
    x5, x6, zeta, h = sp.symbols("x5 x6 zeta h", real=True)
    advanced = spec.advance(x5, x6, zeta, h)

    gv = controller.gains_vector
    kind = int(gv[tr.SWITCH_KIND])
    used = set().union(*(e.free_symbols for e in affine + [law.u, law.zeta, law.s, law.S]))
    used |= {tr.TOL, tr.G1_REF_SYM} | ({tr.EPS} if kind != SGN else set())
    named = [
        (psub[s], v, f"model parameter {s.name}")
        for s, v in zip(model.param_symbols, model.p, strict=True)
    ]
    named += [(law.gain_symbols[k], v, f"gain {k}") for k, v in controller.gains.items()]
    named += [
        (tr.EPS, gv[tr.SWITCH_EPS], "boundary layer of sat/tanh"),
        (tr.TOL, gv[tr.SINGULAR_TOL], "singular-set tolerance"),
        (tr.G1_REF_SYM, gv[tr.G1_REF], "g1 at the equilibrium"),
    ]
    # constants the expressions do not use are kept as comments (no unused-variable warnings)
    consts = [
        f"static const hsmc_real {sym} = {lit(v)}; /* {what} */"
        if sym in used
        else f"/* {sym} = {lit(v)} ({what}) does not enter the law */"
        for sym, v, what in named
    ]

    guard = []
    for g1, g2, alpha in law.guards:
        # the comparisons of control.hierarchical.singular_code, on the traced divisors
        den = p.doprint(sp.sympify(alpha) * sp.sympify(g2) / sp.sympify(g1) + 1)
        fabs = "fabsf" if precision == "float" else "fabs"
        guard += [
            f"    if (!({fabs}({p.doprint(g1)}) >= {tr.TOL} * {fabs}({tr.G1_REF_SYM}))) {{",
            f"        out[0] = {lit(0.0)}; out[1] = {lit(0.0)}; return HSMC_SINGULAR_G1;",
            "    }",
            f"    if (!({fabs}({den}) >= {tr.TOL})) {{",
            f"        out[0] = {lit(0.0)}; out[1] = {lit(0.0)}; return HSMC_SINGULAR_DEN;",
            "    }",
        ]
    ctype = "float" if precision == "float" else "double"
    title = f"{spec.title} for {model.name}"
    stamp = (
        f"/* Generated by hsmc codegen: {title}, switch {controller.switch}, "
        f"{precision} precision.\n * Do not edit: regenerate with `hsmc codegen`. */"
    )
    header = f"""{stamp}
#ifndef HSMC_CONTROLLER_H
#define HSMC_CONTROLLER_H

#ifdef __cplusplus
extern "C" {{
#endif

typedef {ctype} hsmc_real;

#define HSMC_SYSTEM "{model.name}"
#define HSMC_CONTROLLER "{spec.name}"
#define HSMC_RATE_HZ {lit(rate_hz)}
#define HSMC_PERIOD_S {lit(1.0 / rate_hz)}

/* return codes */
#define HSMC_OK 0
#define HSMC_SINGULAR_G1 1  /* |g1| < tol |g1(0)|: u divides by g1 */
#define HSMC_SINGULAR_DEN 2 /* |alpha g2/g1 + 1| < tol: zeta divides by it */
#define HSMC_BAD_STEP 3     /* h is not a positive finite number */

/* internal state x5 = x1d [rad], x6 = x1d' [rad/s]; the rest: last outputs */
typedef struct {{
    hsmc_real x5, x6, zeta, s, S, u;
}} hsmc_state;

/* x5 = y[0], x6 = y[1]: no initial tracking error */
void hsmc_init(hsmc_state *st, const hsmc_real y[4]);
/* the law at measured state y = (x1, x2, x3, x4) and internal state (x5, x6):
   out = (u, zeta, s, S); u = zeta = 0 when the code is not HSMC_OK */
int hsmc_eval(const hsmc_real y[4], hsmc_real x5, hsmc_real x6, hsmc_real out[4]);
/* one controller period: u from y, then (x5, x6) advanced over h [s] with zeta held;
   on an error code *u = 0 and the internal state is left as it was */
int hsmc_step(hsmc_state *st, const hsmc_real y[4], hsmc_real h, hsmc_real *u);

#ifdef __cplusplus
}}
#endif

#endif /* HSMC_CONTROLLER_H */
"""
    law_io = [f"    const hsmc_real x{i + 1} = y[{i}];" for i in range(4)]
    fin = "isfinite"
    body = [
        stamp,
        "#include <math.h>",
        f'#include "{HEADER}"',
        "",
        "/* model parameters (nominal) and gains */",
        *consts,
        "",
        "static hsmc_real hsmc_switch(hsmc_real S)",
        "{",
        *_switch_body(kind, precision),
        "}",
        "",
        "/* affine form (2): x2' = f1 + g1 u, x4' = f2 + g2 u */",
        "static void hsmc_affine(const hsmc_real y[4], hsmc_real *f1, hsmc_real *f2,",
        "                        hsmc_real *g1, hsmc_real *g2)",
        "{",
        *law_io,
        *_assignments(p, affine, ["*f1", "*f2", "*g1", "*g2"], "a_"),
        "    (void)x1; (void)x2; (void)x3; (void)x4;",
        "}",
        "",
        "int hsmc_eval(const hsmc_real y[4], hsmc_real x5, hsmc_real x6, hsmc_real out[4])",
        "{",
        *law_io,
        "    hsmc_real f1, f2, g1, g2;",
        "    hsmc_affine(y, &f1, &f2, &g1, &g2);",
        *_assignments(p, [law.s, law.S], ["out[2]", "out[3]"], "s_"),
        *guard,
        *_assignments(p, [law.u, law.zeta], ["out[0]", "out[1]"], "l_"),
        "    (void)x1; (void)x2; (void)x3; (void)x4; (void)x5; (void)x6;",
        "    (void)f1; (void)f2; (void)g1; (void)g2;",
        "    return HSMC_OK;",
        "}",
        "",
        "void hsmc_init(hsmc_state *st, const hsmc_real y[4])",
        "{",
        "    st->x5 = y[0];",
        "    st->x6 = y[1];",
        *[f"    st->{n} = {lit(0.0)};" for n in ("zeta", "s", "S", "u")],
        "}",
        "",
        "int hsmc_step(hsmc_state *st, const hsmc_real y[4], hsmc_real h, hsmc_real *u)",
        "{",
        "    hsmc_real out[4];",
        "    int code;",
        f"    if (!({fin}(h) && h > {lit(0.0)})) {{",
        f"        *u = {lit(0.0)};",
        "        return HSMC_BAD_STEP;",
        "    }",
        "    code = hsmc_eval(y, st->x5, st->x6, out);",
        "    st->u = out[0]; st->zeta = out[1]; st->s = out[2]; st->S = out[3];",
        "    if (code != HSMC_OK) {",
        "        *u = " + lit(0.0) + ";",
        "        return code;",
        "    }",
        "    {",
        "        const hsmc_real x5 = st->x5, x6 = st->x6, zeta = out[1];",
        *_assignments(p, advanced, ["st->x5", "st->x6"], "h_", indent="        "),
        "    }",
        "    *u = out[0];",
        "    return HSMC_OK;",
        "}",
        "",
    ]
    source = "\n".join(body)
    return GeneratedC(
        {HEADER: header, SOURCE: source},
        precision,
        float(rate_hz),
        model.name,
        spec.name,
        dict(controller.gains),
        dict(model.params),
        str(controller.switch),
    )
