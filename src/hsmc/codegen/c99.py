"""Portable C99 for a controller: one header, one source, nothing beyond ``math.h``/``float.h``.

The expressions are printed from the same symbolic objects the Python path evaluates: the
system's affine form (``MechanicalSystem.affine_exprs``), the law traced by
:mod:`hsmc.codegen.trace`, and the internal-state update traced from the law's ``advance``.
Before printing they are made cheap for a chip without a floating-point unit
(:func:`_fast_form`): the model's parameters and the gains are folded into numbers, the
affine form is written over one reciprocal of the mass-matrix determinant (``g2/g1`` then
needs no division at all), sin and cos of each angle come from one ``hsmc_sincos`` call
(sum-angle identities for ``sin(x1 + x3)`` and the like), and one ``sympy.cse`` shares the
subexpressions of the law, its guards and the affine form.

Generated interface (``hsmc_controller.h``)::

    typedef double hsmc_real;              /* float with --float */
    typedef struct { hsmc_real x5, x6, zeta, s, S, u; } hsmc_state;
    void hsmc_init(hsmc_state *st, const hsmc_real y[4]);
    int  hsmc_eval(const hsmc_real y[4], hsmc_real x5, hsmc_real x6, hsmc_real out[4]);
    int  hsmc_step(hsmc_state *st, const hsmc_real y[4], hsmc_real h, hsmc_real *u);

``y`` is the measured plant state ``(x1, x2, x3, x4)`` [rad, rad/s, rad, rad/s] as offsets
from the equilibrium, ``h`` the time [s] until the next call. Return codes: ``HSMC_OK`` 0,
``HSMC_SINGULAR_G1`` 1, ``HSMC_SINGULAR_DEN`` 2, ``HSMC_BAD_STEP`` 3 (h not within
``[HSMC_H_MIN, HSMC_H_MAX]``), ``HSMC_BAD_INPUT`` 4 (a non-finite entry of y, x5, x6),
``HSMC_OUT_OF_RANGE`` 5 (``|y[i]| > HSMC_Y_MAX[i]``), ``HSMC_NONFINITE`` 6 (the law's u or
zeta, or the advanced internal state, is not finite). On any non-OK code u = 0 and the
internal state is left as it was.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass, field

import sympy as sp
from sympy.codegen.ast import float32, float64, real
from sympy.printing.c import C99CodePrinter

from ..control.switching import SAT, SGN, TANH
from . import trace as tr

PRECISIONS = ("double", "float", "fixed")
HEADER, SOURCE = "hsmc_controller.h", "hsmc_controller.c"

#: Return codes of the generated C (0-2 are the law's own codes).
CODES = {
    "HSMC_OK": 0,
    "HSMC_SINGULAR_G1": 1,
    "HSMC_SINGULAR_DEN": 2,
    "HSMC_BAD_STEP": 3,
    "HSMC_BAD_INPUT": 4,
    "HSMC_OUT_OF_RANGE": 5,
    "HSMC_NONFINITE": 6,
    "HSMC_FIXED_RANGE": 7,
}
#: Accepted step ``h`` as multiples of the generated period: a late sample (an overrun)
#: still integrates x1d over real time; a step beyond this means the loop is broken.
H_RANGE = (0.25, 4.0)
#: Entries of the float sin table (a power of two; 4 bytes each, in flash on AVR).
SINCOS_TABLE = 1024
#: Offset (a multiple of SINCOS_TABLE) added before the float-to-integer conversion of
#: ``hsmc_sincos``: angles down to ``-SINCOS_OFFSET 2 pi / SINCOS_TABLE`` round to nearest.
SINCOS_OFFSET = 65536
#: Default input range ``|y[i]|``: one turn of each angle, 50 rad/s of each rate.
Y_MAX_DEFAULT = (2 * math.pi, 50.0, 2 * math.pi, 50.0)
#: Float dead band of ``sgn``: ``|S|`` within this many units of roundoff of the magnitude
#: of its terms has no reliable sign in single precision (S is a sum of terms that cancel
#: at the sliding surface); the switching term is 0 there. Measured need: see tests.
SIGN_ULPS = 8


@dataclass
class GeneratedC:
    """The generated files (name -> text) and what they were made from.

    ``counts``: floating-point operations of one ``hsmc_step`` on its longest path
    (``add``, ``mul``, ``div``, ``sincos``, other ``calls``), from the printed expressions.
    """

    files: dict
    precision: str
    rate_hz: float
    system: str
    controller: str
    gains: dict
    params: dict
    switch: str
    counts: dict = field(default_factory=dict)
    u_max: float = math.inf
    y_max: tuple = Y_MAX_DEFAULT
    #: with ``--fixed``: the derived error bounds (:class:`hsmc.codegen.fixed.FixedBounds`)
    fixed_bounds: object = None


def _fewer_products(expr):
    """The same value with fewer multiplications, for printing (after cse: sympy would
    distribute the numbers back): terms sharing a coefficient share one product
    (``c a - c b`` as ``c (a - b)``), and a number times a sum whose terms all carry
    coefficients goes into the sum (``80 (0.01 c + 0.0125)`` as ``0.8 c + 1.0``)."""
    if expr.is_Atom:
        return expr
    args = [_fewer_products(a) for a in expr.args]
    if expr.is_Add:
        groups: dict = {}
        for t in args:
            c, m = t.as_coeff_Mul()
            if c.is_Number and abs(c) != 1 and not m.is_Number:
                groups.setdefault(abs(c), []).append(sp.sign(c) * m)
            else:
                groups.setdefault(None, []).append(t)
        terms = list(groups.pop(None, []))
        for c, ms in groups.items():
            if len(ms) == 1:
                terms.append(sp.Mul(c, ms[0]))
            else:
                terms.append(sp.Mul(c, sp.Add(*ms), evaluate=False))
        return _factor_common(terms)
    if expr.is_Mul:
        num = [a for a in args if a.is_Number]
        rest = [a for a in args if not a.is_Number]
        if num and len(rest) >= 2:
            for i, a in enumerate(rest):
                if a.is_Add and all(
                    t.is_Number or (t.as_coeff_Mul()[0].is_Number and abs(t.as_coeff_Mul()[0]) != 1)
                    for t in a.args
                ):
                    merged = sp.expand(sp.Mul(*num) * a)
                    return sp.Mul(*rest[:i], merged, *rest[i + 1 :], evaluate=False)
        return expr.func(*args, evaluate=False)
    return expr.func(*args)


def _factor_common(terms):
    """A sum of ``terms`` with a symbol common to several of them factored out
    (``t a + t b`` as ``t (a + b)``), greedily, most frequent symbol first."""
    if len(terms) == 1:
        return terms[0]
    count: dict = {}
    for t in terms:
        for f in set(t.args if t.is_Mul else [t]):
            if f.is_Symbol:
                count[f] = count.get(f, 0) + 1
    best = max(count, key=lambda f: (count[f], str(f)), default=None)
    if best is None or count[best] < 2:
        return sp.Add(*terms, evaluate=False)
    inner, outer = [], []
    for t in terms:
        args = list(t.args) if t.is_Mul else [t]
        if best in args:
            args.remove(best)
            inner.append(
                sp.Mul(*args, evaluate=False)
                if len(args) > 1
                else (args[0] if args else sp.Integer(1))
            )
        else:
            outer.append(t)
    factored = sp.Mul(best, _factor_common(inner), evaluate=False)
    return _factor_common([factored, *outer]) if outer else factored


def _float_bits(value: float) -> int:
    """The IEEE single-precision bits of ``value`` (rounded to float)."""
    return struct.unpack("<I", struct.pack("<f", value))[0]


def _literal(value: float, precision: str) -> str:
    if not math.isfinite(value):
        raise ValueError(f"cannot write the non-finite constant {value} into C")
    text = repr(float(value))
    if "e" not in text and "." not in text:
        text += ".0"
    return text + ("F" if precision == "float" else "")


class _Printer(C99CodePrinter):
    """C99 with small integer powers as products and reciprocals as one division."""

    def _print_Pow(self, expr):
        b, e = expr.base, expr.exp
        if e.is_Integer and 2 <= int(e) <= 3:
            f = self.parenthesize(b, 1000)
            return "*".join([f] * int(e))
        if e.is_Integer and -3 <= int(e) <= -1:
            one = self._print(sp.Float(1.0))
            return f"{one}/({self._print(b ** (-e))})"
        return super()._print_Pow(expr)


def _printer(precision: str) -> C99CodePrinter:
    alias = float32 if precision == "float" else float64
    return _Printer(
        {
            "type_aliases": {real: alias},
            "user_functions": {"hsmc_den": "hsmc_den"},
        }
    )


def count_ops(exprs) -> dict:
    """Floating-point operations of evaluating ``exprs`` as printed (no sharing between them).

    Returns ``{"add", "mul", "div", "calls"}``: an n-term sum is n - 1 additions, an n-factor
    product n - 1 multiplications (a factor -1 is free), ``x**2`` one multiplication,
    ``1/x`` one division; ``calls`` counts function calls other than ``hsmc_sincos``.
    """
    c = {"add": 0, "mul": 0, "div": 0, "calls": 0}

    def walk(e):
        if e.is_Atom:
            return
        if e.is_Add:
            c["add"] += len(e.args) - 1
        elif e.is_Mul:
            factors = [a for a in e.args if a != -1]
            recip = [a for a in factors if a.is_Pow and a.exp.is_negative]
            c["mul"] += max(len(factors) - 1 - len(recip), 0)
            # a/b is one division; a product of reciprocals only is printed as 1/(...)
            c["div"] += len(recip)
            for a in factors:
                if a in recip:
                    walk(a.base ** (-a.exp))
                else:
                    walk(a)
            return
        elif e.is_Pow:
            if e.exp.is_Integer and int(e.exp) in (2, 3):
                c["mul"] += int(e.exp) - 1
            elif e.exp.is_Integer and int(e.exp) < 0:
                c["div"] += 1
                walk(e.base ** (-e.exp))
                return
            else:
                c["calls"] += 1
        elif isinstance(e, sp.Function) or isinstance(e, sp.Abs):
            c["calls"] += 1
        for a in e.args:
            walk(a)

    for e in exprs:
        walk(sp.sympify(e))
    return c


def _sincos(precision: str) -> list[str]:
    """``hsmc_sincos(x, &s, &c)``: both from one argument reduction.

    double: the C library's ``sin`` and ``cos`` (the values Python computes). float: a
    table of ``SINCOS_TABLE`` sines and the angle-addition identity with the remainder
    ``|b| <= pi / SINCOS_TABLE`` (``sin b = b``, ``cos b = 1 - b^2/2``, both exact to float
    resolution): 7 multiplications and 4 additions for both, where avr-libc's ``sin`` and
    ``cos`` cost about 1,750 cycles each (measured in simavr). Error against double
    ``sin``/``cos``: 1.5e-7 for ``|x| <= 1``, one float ulp of x (4.8e-7) up to ``2 pi``
    (tests/codegen/test_sil.py).
    """
    if precision == "double":
        return [
            "static void hsmc_sincos(hsmc_real x, hsmc_real *s, hsmc_real *c)",
            "{",
            "    *s = sin(x);",
            "    *c = cos(x);",
            "}",
            "",
        ]
    n, off = SINCOS_TABLE, SINCOS_OFFSET
    step = 2 * math.pi / n
    table = [f"{math.sin(step * k):.9e}F" for k in range(n)]
    rows = [", ".join(table[i : i + 6]) for i in range(0, n, 6)]
    return [
        f"/* the sine of 2 pi k / {n}, k = 0..{n - 1}: in flash on AVR */",
        "#ifdef __AVR__",
        "#include <avr/pgmspace.h>",
        "#define HSMC_TABLE(i) pgm_read_float(&hsmc_sin_table[i])",
        "#define HSMC_FLASH PROGMEM",
        "#else",
        "#define HSMC_TABLE(i) hsmc_sin_table[i]",
        "#define HSMC_FLASH",
        "#endif",
        f"static const float hsmc_sin_table[{n}] HSMC_FLASH = {{",
        *[f"    {r}," for r in rows],
        "};",
        "",
        "static void hsmc_sincos(hsmc_real x, hsmc_real *s, hsmc_real *c)",
        "{",
        f"    /* x = k 2 pi/{n} + b, |b| <= pi/{n}: sin b = b, cos b = 1 - b^2/2 to within",
        f"     * {(math.pi / n) ** 3 / 6:.1e} (below float resolution); the offset makes the",
        "     * truncating conversion round to nearest for every accepted x */",
        f"    const long k = (long)(x * {n / (2 * math.pi)!r}F + {off}.5F) - {off}L;",
        f"    const hsmc_real b = x - (hsmc_real)k * {step!r}F;",
        "    const hsmc_real cb = 1.0F - 0.5F * b * b;",
        f"    const unsigned i = (unsigned)k & {n - 1}U, j = (i + {n // 4}U) & {n - 1}U;",
        "    const hsmc_real S = HSMC_TABLE(i), C = HSMC_TABLE(j);",
        "    *s = S * cb + C * b;",
        "    *c = C * cb - S * b;",
        "}",
        "",
    ]


def _switch_body(kind: int, precision: str) -> list[str]:
    """``hsmc_switch(S)`` for the chosen kind, as :func:`hsmc.control.switching.switch`.

    For ``sgn`` in single precision also ``HSMC_SWITCH(S, M, SURE)``: 0 where
    ``|S| <= SIGN_ULPS FLT_EPSILON M`` (M: the magnitude of S's terms, evaluated only when
    ``|S| <= SURE``, the dead band at the largest M the accepted range allows).
    """
    f = "f" if precision == "float" else ""
    one, zero = _literal(1.0, precision), _literal(0.0, precision)
    head = ["static hsmc_real hsmc_switch(hsmc_real S)", "{"]
    if kind == SAT:
        return [
            *head,
            "    const hsmc_real v = S / HSMC_SWITCH_EPS;",
            f"    return fmin{f}(fmax{f}(v, -{one}), {one});",
            "}",
        ]
    if kind == TANH:
        return [*head, f"    return tanh{f}(S / HSMC_SWITCH_EPS);", "}"]
    assert kind == SGN
    body = [
        *head,
        f"    if (S > {zero}) return {one};",
        f"    if (S < {zero}) return -{one};",
        f"    return {zero};",
        "}",
    ]
    if precision == "float":
        body += [
            f"/* sgn dead band: {SIGN_ULPS} float roundoffs of M, the magnitude of S's terms */",
            f"#define HSMC_SIGN_DEADBAND ({SIGN_ULPS}.0F * FLT_EPSILON)",
            "#define HSMC_SWITCH(S, M, SURE) (fabsf(S) > (SURE) ? hsmc_switch(S) : \\",
            f"    (fabsf(S) <= HSMC_SIGN_DEADBAND * (M) ? {zero} : hsmc_switch(S)))",
        ]
    return body


def _magnitude(expr):
    """Sum of the absolute values of the terms of a sliding variable (its roundoff scale)."""
    return sp.Add(*[sp.Abs(t) for t in sp.Add.make_args(sp.expand(expr))])


def _magnitude_bound(mag, y_max) -> float:
    """The largest ``mag`` (a sum of ``c |x_i|``) over the accepted range: ``|y_i| <= y_max_i``,
    ``|x5| <= y_max_1``, ``|x6| <= y_max_2`` (what ``hsmc_check`` lets through)."""
    bounds = dict(zip(tr.XS, [*y_max, y_max[0], y_max[1]], strict=True))
    return float(mag.xreplace({sp.Abs(x): bounds[x] for x in tr.XS}))


def _over_det(affine, state):
    """Write the affine form as ``N_i * idet`` with one common ``idet = 1/det``.

    Returns ``(numerators, det)``, or ``(affine, None)`` when the entries do not share a
    denominator (each then keeps its own division).
    """
    parts = [sp.fraction(sp.together(e)) for e in affine]
    dets = [den for _, den in parts if den.free_symbols & set(state)]
    if not dets:
        return list(affine), None
    det = dets[0]
    nums = []
    for num, den in parts:
        ratio = sp.cancel(den / det)
        if ratio.free_symbols & set(state):
            return list(affine), None
        nums.append(num / ratio)
    return nums, det


def _trig_symbols(exprs, angles):
    """Each sin(x), cos(x) of an angle replaced by a symbol, and each sin/cos of a sum of
    angles by a symbol defined by the sum-angle identity (no further calls).

    Returns ``(exprs, pairs, sums)``: ``pairs`` maps an angle to its ``(sin, cos)`` symbols
    (one ``hsmc_sincos`` each), ``sums`` a sum's symbol to its expansion in those.
    """
    pairs, sums = {}, {}

    def pair(x):
        return pairs.setdefault(
            x, (sp.Symbol(f"sin_{x}", real=True), sp.Symbol(f"cos_{x}", real=True))
        )

    def plain(e):
        repl = {}
        for a in e.atoms(sp.sin, sp.cos):
            if a.args[0] in angles:
                s_c = pair(a.args[0])
                repl[a] = s_c[0] if isinstance(a, sp.sin) else s_c[1]
        return e.xreplace(repl)

    repl = {}
    for a in set().union(*(e.atoms(sp.sin, sp.cos) for e in exprs)):
        x = a.args[0]
        if x.is_Add and x.free_symbols <= set(angles):
            name = ("sin_" if isinstance(a, sp.sin) else "cos_") + "_".join(
                str(t).replace("*", "").replace("-", "m") for t in x.as_ordered_terms()
            )
            sym = sp.Symbol(name, real=True)
            sums[sym] = plain(sp.expand_trig(a))
            repl[a] = sym
    exprs = [plain(e.xreplace(repl)) for e in exprs]
    return exprs, pairs, sums


def _exact(expr):
    """The law's float constants that are small integers or halves (``1.0``, ``0.5``) as exact
    rationals, so that ``cancel`` can cancel exactly."""
    return expr.xreplace(
        {
            f: sp.Rational(f)
            for f in expr.atoms(sp.Float)
            if float(2 * f).is_integer() and abs(f) < 2**20
        }
    )


def _fold(expr, precision):
    """Rational and irrational constants (pi, sqrt 2) as floating-point numbers."""
    return expr.xreplace(
        {
            n: sp.Float(float(n), 17)
            for n in expr.atoms(sp.Number, sp.NumberSymbol)
            if not n.is_Integer
        }
    )


def generate(
    controller,
    rate_hz: float = 1000.0,
    precision: str = "double",
    *,
    u_max: float | None = None,
    y_max=None,
    zeta_max: float | None = None,
) -> GeneratedC:
    """C99 header and source of ``controller`` (its model's nominal parameters, its gains).

    Parameters
    ----------
    controller : hsmc.control.Controller
    rate_hz : float
        The controller rate [Hz]; ``hsmc_step`` accepts steps ``h`` within
        ``H_RANGE`` times ``1 / rate_hz``.
    precision : {"double", "float"}
        ``hsmc_real``; with ``double`` the header refuses to compile (``#error``) where
        ``double`` has fewer than 53 bits of mantissa (avr-gcc: 24).
    u_max : float, optional
        Actuator limit [input unit]: the C clamps ``|u| <= u_max`` (the law's own limit,
        where it has one, applies too: the smaller wins).
    y_max : sequence of 4 floats, optional
        Accepted ``|y[i]|`` (default ``Y_MAX_DEFAULT``); beyond it ``HSMC_OUT_OF_RANGE``.
    zeta_max : float, optional
        ``"fixed"`` only: the range of zeta [x1's unit/s^2] (default
        ``hsmc.codegen.fixed.ZETA_MAX``); a larger ``|zeta|`` returns ``HSMC_FIXED_RANGE``.
    """
    if precision not in PRECISIONS:
        raise ValueError(f"unknown precision {precision!r}; accepted: {PRECISIONS}")
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate must be a positive finite number of Hz, got {rate_hz}")
    if u_max is not None and not (math.isfinite(u_max) and u_max > 0):
        raise ValueError(f"u_max must be a positive finite number, got {u_max}")
    if zeta_max is not None and precision != "fixed":
        raise ValueError(f"zeta_max is a --fixed option; precision is {precision!r}")
    if precision == "fixed":
        from .fixed import ZETA_MAX

        zeta_max = ZETA_MAX if zeta_max is None else float(zeta_max)
        if not (math.isfinite(zeta_max) and zeta_max > 0):
            raise ValueError(f"zeta_max must be a positive finite number, got {zeta_max}")
    y_max = Y_MAX_DEFAULT if y_max is None else tuple(float(v) for v in y_max)
    if len(y_max) != 4 or not all(math.isfinite(v) and v > 0 for v in y_max):
        raise ValueError(f"y_max must be 4 positive finite numbers, got {y_max}")
    model, spec = controller.model, controller.spec
    # --fixed: float interface (hsmc_real), the law in 32-bit fixed point (codegen/fixed.py)
    fixed = precision == "fixed"
    precision = "float" if fixed else precision
    angle_limit = SINCOS_OFFSET * 2 * math.pi / SINCOS_TABLE
    if max(y_max[0], y_max[2]) > angle_limit:
        raise ValueError(f"y_max of x1, x3 must be at most {angle_limit:.0f}, got {y_max}")
    law = tr.trace_law(controller)
    p = _printer(precision)
    lit = lambda v: _literal(v, precision)  # noqa: E731
    fabs = "fabsf" if precision == "float" else "fabs"
    gv = controller.gains_vector
    kind = int(gv[tr.SWITCH_KIND])
    limit = min(law.u_max, math.inf if u_max is None else float(u_max))

    # --- the expressions: f and g over one determinant, f eliminated exactly ---------------
    X = tr.XS[:4]
    values = {s: float(v) for s, v in zip(model.param_symbols, model.p, strict=True)}
    consts = {law.gain_symbols[k]: float(v) for k, v in controller.gains.items()}
    consts |= {
        tr.EPS: float(gv[tr.SWITCH_EPS]),
        tr.TOL: float(gv[tr.SINGULAR_TOL]),
        tr.G1_REF_SYM: float(gv[tr.G1_REF]),
    }
    nums, det = _over_det([sp.sympify(e) for e in model.affine_exprs], X)
    trig, pairs, sums = _trig_symbols([*nums, *([det] if det is not None else [])], X)
    nums = trig[:4]
    det = trig[4] if det is not None else None
    D = sp.Symbol("det", real=True)
    dead_band = kind == SGN and precision == "float" and not fixed
    if fixed and (kind != SGN or not law.den_check or law.anti_windup):
        raise ValueError(
            "--fixed supports the sgn switch with the stop singular policy and no "
            f"anti-windup (got switch {controller.switch}); use --float"
        )
    g1, g2, alpha = law.guards[0]
    lim = law.limits[0] if law.limits else (law.u, law.zeta, tr.G1)
    Z = sp.Symbol("zeta_law", real=True)  # u uses zeta by name: one division, not two
    traced = [
        _exact(sp.sympify(e)) for e in (law.s, law.S, law.zeta, law.u.xreplace({law.zeta: Z}))
    ]
    traced += [_exact(sp.sympify(e)) for e in (sp.sympify(alpha) * g2 / g1 + 1, g1, lim[2])]
    # each switching call becomes a symbol sw_i, computed from its argument (below)
    sw_args = []
    for e in traced:
        for a in sorted(e.atoms(tr.hsmc_switch), key=sp.srepr):
            if a.args[0] not in sw_args:
                sw_args.append(a.args[0])
    sw_syms = [sp.Symbol(f"sw{i}", real=True) for i in range(len(sw_args))]
    sw_repl = {tr.hsmc_switch(a): sym for a, sym in zip(sw_args, sw_syms, strict=True)}
    traced = [e.xreplace(sw_repl) for e in traced]
    s_, S_, zeta_, u_, den_, g1_, g1_lim = traced
    if det is not None:
        gs = {tr.G1: nums[2] / D, tr.G2: nums[3] / D}

        def eliminate(E, merge):
            """E (linear in f1, f2) with f = N / det: the det of f cancelled exactly."""
            E0 = E.xreplace({tr.F1: 0, tr.F2: 0}).xreplace(gs)
            b = [sp.diff(E, F).xreplace(gs) for F in (tr.F1, tr.F2)]
            k = [sp.cancel(bi / D) for bi in b]
            if all(D not in ki.free_symbols for ki in k):
                C = sum(ki * Ni for ki, Ni in zip(k, nums[:2], strict=True))
            else:
                C = sp.cancel(
                    sp.together(
                        sum(bi * Ni for bi, Ni in zip(b, nums[:2], strict=True)) / D
                    ).xreplace({D: det})
                )
            # one fraction: zeta's two parts share the divisor alpha g2/g1 + 1
            return sp.cancel(sp.together(E0 + C)) if merge else E0 + C

        zeta_e = eliminate(zeta_, True)
        den_e = den_.xreplace(gs)
        # zeta over the very divisor the guard tests, so both share it
        P, Q = sp.fraction(zeta_e)
        ratio = sp.cancel(den_e / Q)
        varying = set(tr.XS) | {D} | set(sw_syms) | set(sums)
        varying |= {v for pr in pairs.values() for v in pr}
        if not ratio.free_symbols & varying:
            zeta_e = sp.Mul(sp.expand(P * ratio), sp.Pow(den_e, -1))
        u_e = eliminate(u_, False)
        # |g1| >= tol |g1(0)| with g1 = N_g1 / det, as |N_g1| >= tol |g1(0)| |det|: no division
        guard_e = sp.Abs(nums[2]) - consts[tr.TOL] * abs(consts[tr.G1_REF_SYM]) * sp.Abs(D)
        ng1 = sp.sympify(nums[2].xreplace(values))
        if ng1.is_Number:  # |g1| >= tol |g1(0)| is |det| <= |N_g1| / (tol |g1(0)|)
            det_max = abs(float(ng1)) / (consts[tr.TOL] * abs(consts[tr.G1_REF_SYM]))
            guard_e = None
        g1_lim_e = g1_lim.xreplace(gs)
    else:
        fg = dict(zip((tr.F1, tr.F2, tr.G1, tr.G2), nums, strict=True))
        zeta_e = zeta_.xreplace(fg)
        u_e = u_.xreplace(fg)
        den_e = den_.xreplace(fg)
        guard_e = sp.Abs(g1_.xreplace(fg)) - consts[tr.TOL] * abs(consts[tr.G1_REF_SYM])
        det_max = None
        g1_lim_e = g1_lim.xreplace(fg)
    exprs = [s_, S_, sp.Integer(0) if guard_e is None else guard_e, den_e, u_e, zeta_e]
    sw_trig, sw_pairs, sw_sums = _trig_symbols([sp.sympify(a) for a in sw_args], X)
    if sw_pairs or sw_sums:
        raise RuntimeError(f"law {spec.name} switches on a trigonometric expression")
    exprs += [sp.expand(a) for a in sw_trig]
    exprs = [_fold(e.xreplace(values).xreplace(consts), precision) for e in exprs]
    if det is not None:
        exprs.append(_fold(det.xreplace(values), precision))
    g1_lim_e = _fold(g1_lim_e.xreplace(values).xreplace(consts), precision)
    det_value = exprs.pop() if det is not None else None
    sw_exprs = exprs[6:]
    exprs = exprs[:6]
    # float sgn: the products c_j x_j of each switching argument as named terms, so its
    # magnitude sum |c_j x_j| reuses them (additions only)
    terms, sw_plain = {}, list(sw_exprs)
    if dead_band:
        for i, arg in enumerate(sw_exprs):
            parts = []
            for j, t in enumerate(sp.Add.make_args(arg)):
                c, m = t.as_coeff_Mul()
                if c.is_Number and abs(c) != 1:
                    q = sp.Symbol(f"q{i}_{j}", real=True)
                    terms[q] = t
                    parts.append(q)
                else:
                    parts.append(t)
            new = sp.Add(*parts)
            exprs = [e.xreplace({arg: new}) for e in exprs]
            sw_exprs[i] = new
    x5, x6, zeta_sym, h = sp.symbols("x5 x6 zeta h", real=True)
    advanced = list(spec.advance(x5, x6, zeta_sym, h))
    keys = ["s", "S", "guard_g1", "den", "u", "zeta"]
    if dead_band:  # S expanded: its terms give its magnitude, shared with the switch
        exprs[1] = sp.expand(exprs[1])

    # --- cse over all of it: the affine form's, the law's and the guards' shared terms -----
    lines = []
    if pairs:
        lines.append("    hsmc_real " + ", ".join(f"{a}, {b}" for a, b in pairs.values()) + ";")
    for angle, (s_sym, c_sym) in pairs.items():
        lines.append(f"    hsmc_sincos({angle}, &{s_sym}, &{c_sym});")
    for sym, value in sums.items():
        lines.append(f"    const hsmc_real {sym} = {p.doprint(value)}; /* sum-angle identity */")
    printed = []
    uses_det = det is not None and (
        guard_e is None or any(D in e.free_symbols for e in exprs + sw_exprs)
    )
    if uses_det:
        dsubs, (dred,) = sp.cse(
            [det_value], symbols=sp.numbered_symbols("d"), optimizations="basic"
        )
        printed += [*dsubs, (D, dred)]
    subs, red = sp.cse(sw_exprs + exprs, symbols=sp.numbered_symbols("t"), optimizations="basic")
    sw_red, red = red[: len(sw_args)], red[len(sw_args) :]
    out = dict(zip(keys, red, strict=True))
    # each sw_i right after the terms its argument needs, before the terms that use it
    sure = []
    subs = [(lhs, _fewer_products(rhs)) for lhs, rhs in subs]
    stmts = [(lhs, p.doprint(rhs), rhs.free_symbols) for lhs, rhs in subs]
    for sym, arg, arg_raw, plain in zip(sw_syms, sw_red, sw_exprs, sw_plain, strict=True):
        if dead_band:
            mag = _magnitude(arg_raw)
            bound = _magnitude_bound(_magnitude(plain), y_max)
            sure.append(bound)
            sure_text = lit(SIGN_ULPS * 2.0**-23 * bound)
            text = f"HSMC_SWITCH({p.doprint(arg)}, {p.doprint(mag)}, {sure_text})"
        else:
            text = f"hsmc_switch({p.doprint(arg)})"
        stmts.append((sym, text, arg.free_symbols))
    stmts.append((Z, p.doprint(out["zeta"]), out["zeta"].free_symbols))
    printed_stmts = []
    done = set(tr.XS) | {D} | {v for pr in pairs.values() for v in pr} | set(sums) | set(terms)
    pending = list(stmts)
    while pending:
        for j, (lhs, text, deps) in enumerate(pending):
            if deps <= done | set():
                printed_stmts.append((lhs, text))
                done.add(lhs)
                pending.pop(j)
                break
        else:
            raise RuntimeError(f"cannot order the generated statements: {pending}")
    printed = [(lhs, _fewer_products(rhs)) for lhs, rhs in printed] + list(terms.items())
    out = {k: _fewer_products(v) for k, v in out.items()}
    lines += [f"    const hsmc_real {lhs} = {p.doprint(rhs)};" for lhs, rhs in printed]
    lines += [f"    const hsmc_real {lhs} = {text};" for lhs, text in printed_stmts]
    counts = count_ops(
        [rhs for _, rhs in printed] + [rhs for _, rhs in subs] + list(sw_red) + list(out.values())
    )
    extra = count_ops(list(sums.values()) + list(terms.values()))
    counts = {k: v + extra[k] for k, v in counts.items()}
    counts["sincos"] = len(pairs)
    counts["switch"] = len(sw_args)
    body_text = "\n".join(lines)
    fx_prog = fx_bounds = None
    if fixed:
        from . import fixed as fxp

        defs = dict(printed) | dict(subs) | {Z: out["zeta"]}
        args = dict(
            box=dict(zip(tr.XS, [*y_max, y_max[0], y_max[1]], strict=True)),
            pairs=pairs,
            sums=sums,
            defs=defs,
            switches=list(zip(sw_syms, sw_red, strict=True)),
            out=out,
            zeta_sym=Z,
            g1_guard=(D, det_max) if guard_e is None else (out["guard_g1"], None),
            den_guard=consts[tr.TOL],
            advance=[_fold(e, precision) for e in advanced],
            h_box=(H_RANGE[0] / rate_hz, H_RANGE[1] / rate_hz),
            q_max=zeta_max,
        )
        if pairs:
            fxp.table_size(max(y_max[0], y_max[2]))  # refused before any work if too large
        fx_prog = fxp.program(**args)
        fx_bounds = fxp.bounds(fx_prog, [fxp.program(**args, **k) for k in fxp.BOUND_RUNS])
        counts = fx_prog["counts"]

    ctype = "float" if precision == "float" else "double"
    title = f"{spec.title} for {model.name}"
    stamp = (
        f"/* Generated by hsmc codegen: {title}, switch {controller.switch}, "
        + ("fixed-point law (32-bit), float interface" if fixed else f"{precision} precision")
        + ".\n * Do not edit: regenerate with `hsmc codegen`. */"
    )
    period = 1.0 / rate_hz
    mant = "DBL_MANT_DIG" if precision == "double" else "FLT_MANT_DIG"
    need = 53 if precision == "double" else 24
    # what the user asked for: --fixed is a fixed-point law behind a float interface
    flag = "fixed" if fixed else precision
    asked = (
        f"precision asked at generation: --fixed (32-bit fixed-point law; its interface "
        f"hsmc_real is float, {need}-bit mantissa)"
        if fixed
        else f"precision asked at generation: --{precision} ({need}-bit mantissa)"
    )
    codes = "\n".join(
        f"#define {n} {v}{' ' * (18 - len(n))}/* {what} */"
        for (n, v), what in zip(
            CODES.items(),
            [
                "u computed",
                "|g1| < tol |g1(0)|: u divides by g1",
                "|alpha g2/g1 + 1| < tol: zeta divides by it",
                "h outside [HSMC_H_MIN, HSMC_H_MAX] (or not a number)",
                "an entry of y, x5 or x6 is not finite",
                "|y[i]| > HSMC_Y_MAX_i",
                "u, zeta or the advanced internal state is not finite",
                "--fixed: |zeta| > HSMC_ZETA_MAX, beyond its fixed-point range",
            ],
            strict=True,
        )
    )
    u_max_text = (
        lit(limit) if math.isfinite(limit) else ("FLT_MAX" if precision == "float" else "DBL_MAX")
    )
    fixed_text = ""
    if fixed:
        b = fx_bounds
        zeta_text = (
            f"({b.zeta_num:.3g} + {b.zeta_den:.3g} |zeta|) / |alpha g2/g1 + 1|"
            f" + 1.8e-7 |zeta| + 2^-{b.zeta_f}"
            if b.zeta_num
            else f"{b.zeta:.3g}"
        )
        fixed_text = f"""
/* --fixed: zeta [x1's unit/s^2] beyond +-HSMC_ZETA_MAX returns HSMC_FIXED_RANGE; error
 * bounds against exact arithmetic on the same inputs (docs/hardware.md, "Fixed point"):
 * |u - exact| <= {b.u0:.3g} + {b.u_per_zeta:.3g} |zeta error| ({b.u:.3g} over the whole box),
 * |zeta error| <= {zeta_text},
 * sgn is 0 for |argument| <= {", ".join(f"{v:.3g}" for v in b.dead_band)} (its error bound);
 * each output then rounded to float once */
#define HSMC_ZETA_MAX {lit(zeta_max)}
"""
    header = f"""{stamp}
#ifndef HSMC_CONTROLLER_H
#define HSMC_CONTROLLER_H

#include <float.h>

/* {asked} */
#if {mant} < {need}
#error "hsmc: generated with --{flag}, but this compiler's {ctype} has fewer than \
{need} mantissa bits (avr-gcc: double is 32-bit); regenerate with --float"
#endif

#ifdef __cplusplus
extern "C" {{
#endif

typedef {ctype} hsmc_real;

#define HSMC_SYSTEM "{model.name}"
#define HSMC_CONTROLLER "{spec.name}"
#define HSMC_RATE_HZ {lit(rate_hz)}
#define HSMC_PERIOD_S {lit(period)}
/* accepted step h [s] of hsmc_step */
#define HSMC_H_MIN {lit(H_RANGE[0] * period)}
#define HSMC_H_MAX {lit(H_RANGE[1] * period)}
/* accepted |y[i]| (rad, rad/s for revolute coordinates) */
#define HSMC_Y_MAX_1 {lit(y_max[0])}
#define HSMC_Y_MAX_2 {lit(y_max[1])}
#define HSMC_Y_MAX_3 {lit(y_max[2])}
#define HSMC_Y_MAX_4 {lit(y_max[3])}
/* actuator limit |u| <= HSMC_U_MAX [input unit] ({"none" if math.isinf(limit) else "clamped"}) */
#define HSMC_U_MAX {u_max_text}
{fixed_text}
/* return codes: on any code but HSMC_OK, u = 0 and the internal state is unchanged */
{codes}

/* internal state x5 = x1d [rad], x6 = x1d' [rad/s]; the rest: last outputs */
typedef struct {{
    hsmc_real x5, x6, zeta, s, S, u;
}} hsmc_state;

/* x5 = y[0], x6 = y[1]: no initial tracking error */
void hsmc_init(hsmc_state *st, const hsmc_real y[4]);
/* the law at measured state y = (x1, x2, x3, x4) and internal state (x5, x6):
   out = (u, zeta, s, S); out[0] = out[1] = 0 when the code is not HSMC_OK */
int hsmc_eval(const hsmc_real y[4], hsmc_real x5, hsmc_real x6, hsmc_real out[4]);
/* one controller period: u from y, then (x5, x6) advanced over h [s] with zeta held;
   on a code other than HSMC_OK *u = 0 and *st is left as it was */
int hsmc_step(hsmc_state *st, const hsmc_real y[4], hsmc_real h, hsmc_real *u);

#ifdef __cplusplus
}}
#endif

#endif /* HSMC_CONTROLLER_H */
"""
    # constants kept as a record of what was folded in
    folded = [f" *   {s.name} = {lit(v)} (model parameter)" for s, v in values.items()]
    folded += [f" *   gain_{k} = {lit(float(v))}" for k, v in controller.gains.items()]
    folded += [
        f" *   switch eps = {lit(float(gv[tr.SWITCH_EPS]))}, singular tol = "
        f"{lit(float(gv[tr.SINGULAR_TOL]))}, g1(0) = {lit(float(gv[tr.G1_REF]))}"
    ]
    zero = lit(0.0)
    if fixed:
        sincos = fxp.helpers(max(y_max[0], y_max[2]) if pairs else None)
    else:
        sincos = _sincos(precision) if pairs else []
    den_fn = []
    if not law.den_check:
        band = lit(law.singular_band)
        den_fn = [
            "/* the singular policy bound:DELTA: zeta's divisor d kept on the equilibrium's side,",
            " * at least DELTA from zero (band = sign(d(0)) DELTA), as hierarchical.denominator */",
            "static hsmc_real hsmc_den(hsmc_real d)",
            "{",
            f"    if (!(d * {band} >= {band} * {band})) d = {band};",
            "    return d;",
            "}",
            "",
        ]
    if precision == "float":
        # |x| <= bound on the bits of an IEEE float: one integer comparison (no soft-float)
        ymax = [f"0x{_float_bits(v):08X}UL" for v in y_max]
        fin = "0x7F7FFFFFUL"  # FLT_MAX
        le = [
            "/* |x| <= bound (false for NaN) as an integer comparison of IEEE float bits:",
            " * on a chip without an FPU, a few cycles instead of a soft-float comparison */",
            "static int hsmc_le(hsmc_real x, uint32_t bound_bits)",
            "{",
            "    union { float f; uint32_t u; } v;",
            "    v.f = x;",
            "    return (v.u & 0x7FFFFFFFUL) <= bound_bits;",
            "}",
            "/* |x| < bound, true for NaN (as !(|x| >= bound)) */",
            "static int hsmc_lt(hsmc_real x, uint32_t bound_bits)",
            "{",
            "    union { float f; uint32_t u; } v;",
            "    v.f = x;",
            "    v.u &= 0x7FFFFFFFUL;",
            "    return v.u < bound_bits || v.u > 0x7F800000UL;",
            "}",
            "/* lo <= h <= hi for positive bounds (false for NaN and any negative h) */",
            "static int hsmc_in(hsmc_real h, uint32_t lo_bits, uint32_t hi_bits)",
            "{",
            "    union { float f; uint32_t u; } v;",
            "    v.f = h;",
            "    return v.u >= lo_bits && v.u <= hi_bits;",
            "}",
            "",
        ]
        bits = lambda v: f"0x{_float_bits(v):08X}UL"  # noqa: E731
    else:
        ymax = [f"HSMC_Y_MAX_{i + 1}" for i in range(4)]
        fin = "DBL_MAX"
        le = [
            "/* |x| <= bound, false for NaN */",
            "static int hsmc_le(hsmc_real x, hsmc_real bound)",
            "{",
            "    return fabs(x) <= bound;",
            "}",
            "/* |x| < bound, true for NaN */",
            "static int hsmc_lt(hsmc_real x, hsmc_real bound)",
            "{",
            "    return !(fabs(x) >= bound);",
            "}",
            "/* lo <= h <= hi, false for NaN */",
            "static int hsmc_in(hsmc_real h, hsmc_real lo, hsmc_real hi)",
            "{",
            "    return h >= lo && h <= hi;",
            "}",
            "",
        ]
        bits = lit
    if not law.den_check or fixed:  # no float divisor test, no hsmc_lt (unused-function)
        i = next(k for k, ln in enumerate(le) if ln.startswith("/* |x| < bound"))
        j = next(k for k in range(i, len(le)) if le[k] == "}")
        le = le[:i] + le[j + 1 :]
    # the switch calls, each with its argument's magnitude
    if guard_e is None:
        guard = [f"    if (!hsmc_le(det, {bits(det_max)})) return HSMC_SINGULAR_G1;"]
    else:
        guard = [f"    if (!({p.doprint(out['guard_g1'])} >= {zero})) return HSMC_SINGULAR_G1;"]
    if law.den_check:
        guard.append(
            f"    if (hsmc_lt({p.doprint(out['den'])}, {bits(consts[tr.TOL])})) "
            "return HSMC_SINGULAR_DEN;"
        )
    u_lines = [
        f"    hsmc_real u = {p.doprint(out['u'])};",
        "    hsmc_real zeta = zeta_law;",
    ]
    if math.isfinite(limit):
        aw = law.anti_windup and law.limits
        u_lines += [
            f"    if ({fabs}(u) > HSMC_U_MAX) {{",
            f"        const hsmc_real us = u > {zero} ? HSMC_U_MAX : -HSMC_U_MAX;",
            (
                f"        zeta = zeta + ({p.doprint(g1_lim_e)}) * (us - u); /* anti-windup */"
                if aw
                else "        /* no anti-windup: zeta as the law gave it */"
            ),
            "        u = us;",
            "    }",
        ]
    law_float = [
        "static int hsmc_law(const hsmc_real y[4], hsmc_real x5, hsmc_real x6, hsmc_real out[4])",
        "{",
        *[f"    const hsmc_real x{i + 1} = y[{i}];" for i in range(4)],
        body_text,
        f"    out[2] = {p.doprint(out['s'])};",
        f"    out[3] = {p.doprint(out['S'])};",
        *guard,
        "    {",
        *["    " + ln for ln in u_lines],
        "        out[0] = u;",
        "        out[1] = zeta;",
        "    }",
        "    (void)x1; (void)x2; (void)x3; (void)x4; (void)x5; (void)x6;",
    ]
    law_fixed, update = [], []
    if fixed:
        clamp = []
        if math.isfinite(limit):
            clamp = [
                "    if (fabsf(out[0]) > HSMC_U_MAX)",
                "        out[0] = out[0] > 0.0F ? HSMC_U_MAX : -HSMC_U_MAX;",
            ]
        law_fixed = [
            "/* fx: zeta, x5, x6 in fixed point, for the update */",
            "static int hsmc_law(const hsmc_real y[4], hsmc_real x5, hsmc_real x6,",
            "                    hsmc_real out[4], int32_t fx[3])",
            "{",
            *["    " + ln for ln in fx_prog["law"]],
            *clamp,
        ]
        update = [
            "    {",
            *["        " + ln for ln in fx_prog["update"]],
            "    }",
        ]
    else:
        n5, n6 = (p.doprint(_fold(sp.horner(a, h), precision)) for a in advanced)
        update = [
            "    {",
            "        const hsmc_real x5 = st->x5, x6 = st->x6, zeta = out[1];",
            f"        const hsmc_real n5 = {n5};",
            f"        const hsmc_real n6 = {n6};",
            f"        if (!(hsmc_le(n5, {fin}) && hsmc_le(n6, {fin}))) return HSMC_NONFINITE;",
            "        st->x5 = n5; st->x6 = n6;",
            "    }",
        ]
    fx_arg = ", fx" if fixed else ""
    source_lines = [
        stamp,
        "#include <math.h>",
        "#include <float.h>",
        *(["#include <stdint.h>"] if precision == "float" else []),
        f'#include "{HEADER}"',
        "",
        "/* folded into the expressions below (nominal model, gains):",
        *folded,
        " */",
        "",
        *(
            [f"static const hsmc_real HSMC_SWITCH_EPS = {lit(float(gv[tr.SWITCH_EPS]))};"]
            if kind != SGN
            else []
        ),
        *([] if fixed else [*_switch_body(kind, precision), ""]),
        *den_fn,
        *le,
        *sincos,
        "/* the law at (y, x5, x6): out = (u, zeta, s, S); the caller has checked the inputs */",
        *(law_fixed if fixed else law_float),
        f"    if (!(hsmc_le(out[0], {fin}) && hsmc_le(out[1], {fin}))) return HSMC_NONFINITE;",
        "    return HSMC_OK;",
        "}",
        "",
        "/* HSMC_OK if y, x5, x6 are finite and within range, else the code that says why */",
        "static int hsmc_check(const hsmc_real y[4], hsmc_real x5, hsmc_real x6)",
        "{",
        # one comparison each: NaN and inf fail it too; only then find which it was
        f"    if (hsmc_le(y[0], {ymax[0]}) && hsmc_le(y[1], {ymax[1]}) &&",
        f"        hsmc_le(y[2], {ymax[2]}) && hsmc_le(y[3], {ymax[3]}) &&",
        f"        hsmc_le(x5, {ymax[0]}) && hsmc_le(x6, {ymax[1]}))",
        "        return HSMC_OK;",
        f"    if (!(hsmc_le(y[0], {fin}) && hsmc_le(y[1], {fin}) && hsmc_le(y[2], {fin}) &&",
        f"          hsmc_le(y[3], {fin}) && hsmc_le(x5, {fin}) && hsmc_le(x6, {fin})))",
        "        return HSMC_BAD_INPUT;",
        "    return HSMC_OUT_OF_RANGE;",
        "}",
        "",
        "int hsmc_eval(const hsmc_real y[4], hsmc_real x5, hsmc_real x6, hsmc_real out[4])",
        "{",
        *(["    int32_t fx[3];"] if fixed else []),
        "    int code = hsmc_check(y, x5, x6);",
        f"    if (code == HSMC_OK) code = hsmc_law(y, x5, x6, out{fx_arg});",
        f"    if (code != HSMC_OK) {{ out[0] = {zero}; out[1] = {zero}; }}",
        "    if (code == HSMC_BAD_INPUT || code == HSMC_OUT_OF_RANGE) {",
        f"        out[2] = {zero}; out[3] = {zero};",
        "    }",
        "    return code;",
        "}",
        "",
        "void hsmc_init(hsmc_state *st, const hsmc_real y[4])",
        "{",
        "    st->x5 = y[0];",
        "    st->x6 = y[1];",
        *[f"    st->{n} = {zero};" for n in ("zeta", "s", "S", "u")],
        "}",
        "",
        "int hsmc_step(hsmc_state *st, const hsmc_real y[4], hsmc_real h, hsmc_real *u)",
        "{",
        "    hsmc_real out[4];",
        *(["    int32_t fx[3];"] if fixed else []),
        "    int code;",
        f"    *u = {zero};",
        f"    if (!hsmc_in(h, {bits(H_RANGE[0] * period)}, {bits(H_RANGE[1] * period)})) "
        "return HSMC_BAD_STEP;",
        "    code = hsmc_check(y, st->x5, st->x6);",
        f"    if (code == HSMC_OK) code = hsmc_law(y, st->x5, st->x6, out{fx_arg});",
        "    if (code != HSMC_OK) return code;",
        *update,
        "    st->u = out[0]; st->zeta = out[1]; st->s = out[2]; st->S = out[3];",
        "    *u = out[0];",
        "    return HSMC_OK;",
        "}",
        "",
    ]
    source = "\n".join(source_lines)
    return GeneratedC(
        {HEADER: header, SOURCE: source},
        "fixed" if fixed else precision,
        float(rate_hz),
        model.name,
        spec.name,
        dict(controller.gains),
        dict(model.params),
        str(controller.switch),
        counts=counts,
        u_max=limit,
        y_max=y_max,
        fixed_bounds=fx_bounds,
    )
