"""Fixed-point C for a chip without a floating-point unit, printed from the same expressions.

``hsmc codegen --fixed`` prints the straight-line program :func:`hsmc.codegen.c99.generate`
builds (the folded affine form over one determinant, the traced law, one ``sympy.cse``) in
32-bit integer arithmetic instead of soft float. Every value ``v`` of that program is an
``int32_t`` ``V`` with ``v ~ V 2^-f`` (``f`` fractional bits, its Q format), chosen here from
an **interval analysis** over the input box ``hsmc_check`` accepts (``|y_i| <= HSMC_Y_MAX_i``,
``|x5| <= HSMC_Y_MAX_1``, ``|x6| <= HSMC_Y_MAX_2``) so that no value can overflow:

- a product is ``hsmc_mulhi(A, B)``, about ``A B / 2^32`` (format ``fa + fb - 32``; within
  5 units: the byte products that only carry into bit 32 are left out), 10 ``MUL``
  instructions in AVR assembly, the same integer as the portable C on any other compiler;
  each factor first doubled into its spare bits; a number times a value takes the
  number's format that lands the product in the format the sum it belongs to needs (no
  shift), a power of two only relabels the format;
- a sum aligns its terms to the finest format that holds every partial sum (arithmetic
  right shifts, ``hsmc_sr``: bytes, then single bits);
- the one division (zeta's divisor, bounded away from 0 by the singular guard, tested on
  the fixed-point value before dividing) is one float division, its quotient limited to
  ``ZETA_MAX`` (else ``HSMC_FIXED_RANGE``); where the divisor is affine in one sine or
  cosine (the pendubot's, in cos x3: :func:`affine_divisor`) and its computed value is at
  least ``RECIP_DEN_MIN``, a product by ``1/den`` from a Q table in flash instead
  (:meth:`Emitter.table_divide`: first order between the table's steps, its relative error
  in zeta's bound);
- sin and cos of an angle come from Q30 tables at steps of ``2^-STEP_BITS`` rad: the index
  and the remainder are a shift and a mask of the angle (exact);
- ``sgn`` has a dead band of the computed error bound of its argument: outside it the sign
  is the exact one.

Alongside each value the generator carries a bound on ``|computed - exact|`` (the exact
value of the expression at the same float inputs, in real arithmetic): input truncation,
each rounded constant, each floor of a product or shift, the division's three float
roundings (or the reciprocal table's relative error), the table's rounding and the sin/cos
remainder series' truncation. The bounds
of u, zeta, s, S (:attr:`FixedBounds`) are what the generated header states and
tests/codegen/test_fixed.py asserts against the Python law.
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import sympy as sp

from .fxhelpers import MULHI_C, STEP_BITS, TABLE_MAX, helpers, table_size
from .qformat import (
    BOUND_RUNS,
    FLT_U,
    LIMIT,
    MULHI_ERR,
    ZETA_MAX,
    FixedBounds,
    Fx,
    bounds,
    c_int,
    mul_iv,
    pow2,
    q_format,
)

#: --fixed divides by the cosine of an angle only where it is at least this (the Furuta
#: model's g1 and zeta divide by cos x1): that angle's accepted range defaults to
#: ``acos(COS_DIVISOR_MIN)`` (75.5 deg), so 1 / cos stays within 4 and its format fine.
COS_DIVISOR_MIN = 0.25


#: The reciprocal table's step in its variable (a sine or cosine in [-1, 1]): 2^-RECIP_BITS,
#: 2,049 entries each of 1/den and of its derivative over [-1, 1] (16.4 kB of flash beside
#: the sine tables).
RECIP_BITS = 10
#: The table gives 1/den where the computed ``|den|`` is at least this (the float division
#: below it, near the singular guard, where 1/den bends too fast for first-order steps).
RECIP_DEN_MIN = 0.05


def cos_divisor_angle() -> float:
    """The largest accepted angle [rad] whose cosine a --fixed law divides by."""
    return math.acos(COS_DIVISOR_MIN)


#: Names kept here for their users (tests, ``c99``): the format and bounds live in
#: :mod:`hsmc.codegen.qformat`, the C helpers in :mod:`hsmc.codegen.fxhelpers`.
__all__ = [
    "BOUND_RUNS",
    "COS_DIVISOR_MIN",
    "RECIP_BITS",
    "RECIP_DEN_MIN",
    "cos_divisor_angle",
    "FLT_U",
    "LIMIT",
    "MULHI_C",
    "MULHI_ERR",
    "STEP_BITS",
    "TABLE_MAX",
    "ZETA_MAX",
    "Emitter",
    "FixedBounds",
    "Fx",
    "bounds",
    "helpers",
    "program",
    "q_format",
    "sincos",
    "table_size",
]


class Emitter:
    """Prints sympy assignments as fixed-point C statements, carrying intervals and errors.

    Parameters
    ----------
    defs : dict
        Symbol -> expression (or ``("switch", arg)``, ``("clip", expr, lo, hi)``); printed
        on first use, in dependency order.
    env : dict
        Symbol -> :class:`Fx` of the values already in C variables (the inputs).
    guards : dict
        Divisor expression -> (minimum accepted ``|d|``, the C return on failure): the
        check is printed before the division.
    sign_err : float
        The error assumed for a switching value (0: outside the dead band; 1: inside it,
        where the exact sgn may be the other one).
    q_max : float
        The largest accepted ``|num / den|``: beyond it ``HSMC_FIXED_RANGE`` (the range the
        quotient's format is chosen for).
    div_err : float, optional
        Replaces a quotient's error bound (0 and 1: the parts of a bound that is linear in
        it, see :class:`FixedBounds`).
    zeta_den : sympy expression, optional
        zeta's divisor: ``div_err`` applies to that division only (None: to every one).
    share_products : bool
        Name each product and print it once: a second product of the same two integers
        (``b1 d`` with ``b1 = 2 b0`` beside ``b0 d``: the same integer, another format)
        reuses the first call.
    """

    def __init__(
        self,
        defs,
        env,
        guards=None,
        sign_err: float = 0.0,
        prefix: str = "v_",
        q_max: float = math.inf,
        div_err: float | None = None,
        zeta_den=None,
        share_products: bool = False,
    ):
        self.products = {} if share_products else None
        self.defs, self.env = dict(defs), dict(env)
        self.q_max, self.div_err, self.zeta_den = q_max, div_err, zeta_den
        self.div_parts: list = []
        self.guards = dict(guards or {})
        self.sign_err, self.prefix = sign_err, prefix
        self.lines: list[str] = []
        self.checked: set = set()
        self.normal: dict = {}
        self.muls = self.adds = self.shifts = self.divs = self.recips = 0
        #: divisor -> (variable symbol, c0, c1): den = c0 + c1 v, 1/den from a table
        self.tables: dict = {}
        self.table_lines: list[str] = []

    # --- symbols ----------------------------------------------------------------------
    def sym(self, s) -> Fx:
        if s in self.env:
            return self.env[s]
        if s not in self.defs:
            raise RuntimeError(f"fixed point: no definition of {s}")
        d = self.defs[s]
        name = f"{self.prefix}{s}"
        if isinstance(d, tuple) and d[0] == "switch":
            a = self.value(d[1])
            band = math.ceil(a.err * 2.0**a.f)
            pos, neg = f"{a.c} > {c_int(band)}", f"{a.c} < {c_int(-band)}"
            self.lines.append(
                f"const int8_t {name} = {pos} ? 1 : ({neg} ? -1 : 0);"
                f" /* sgn, dead band {band} units of 2^-{a.f} (its error bound) */"
            )
            fx = Fx(name, 0, -1.0, 1.0, self.sign_err, sign=True)
            self.env[sp.Symbol(f"band_{s}")] = replace(a, c=str(band))
        elif isinstance(d, tuple) and d[0] == "sat":
            fx = self.sat(name, self.value(d[1]), d[2])
        else:
            lo = hi = None
            if isinstance(d, tuple) and d[0] == "clip":
                d, lo, hi = d[1], d[2], d[3]
            v = self.value(d)
            if lo is not None:  # the exact value is known to lie in [lo, hi] (a sine)
                v = replace(v, lo=max(v.lo, lo), hi=min(v.hi, hi))
            if self.products is not None and v.c.startswith("((int32_t)"):
                fx = v  # a number: its literal (a shared product is keyed on the integers)
            else:
                self.lines.append(f"const int32_t {name} = {v.c};")
                fx = replace(v, c=name)
        self.env[s] = fx
        return fx

    def sat(self, name: str, a: Fx, eps: float) -> Fx:
        """``sat(a / eps)``: ``a`` times the number ``1 / eps``, clamped to +-1 in that
        format. sat is 1-Lipschitz, so its error is the scaled value's (at most 2); no dead
        band: there is no sign to get wrong."""
        c = 1.0 / eps
        v = self.scale(c, a, None)
        # c is 1/eps rounded to float64: |c - 1/eps| <= 2^-53 c, times |a|
        err = v.err + 2.0**-52 * c * (a.m + a.err)
        self.lines.append(f"const int32_t {name}_r = {v.c};")
        if v.m + err <= 1.0:  # within the layer over the whole box: nothing to clamp
            self.lines.append(f"const int32_t {name} = {name}_r;")
            return Fx(name, v.f, v.lo, v.hi, err)
        one = c_int(2**v.f)
        self.lines.append(
            f"const int32_t {name} = {name}_r > {one} ? {one} : ({name}_r < -{one} ? -{one}"
            f" : {name}_r); /* sat, boundary layer {eps!r} */"
        )
        return Fx(name, v.f, max(v.lo, -1.0), min(v.hi, 1.0), min(err, 2.0))

    # --- expressions ------------------------------------------------------------------
    def value(self, e, want: int | None = None) -> Fx:
        """``e`` as fixed point (``want``: the format a flexible product should land in)."""
        e = sp.sympify(e)
        if e.is_Symbol:
            return self.sym(e)
        if e.is_Number:
            return self.const(float(e), q_format(abs(float(e))) if want is None else want)
        if e.is_Add:
            return self.add(list(e.args))
        if e.is_Mul:
            return self.mul(list(e.args), want)
        if e.is_Pow and e.exp == 2:
            x = self.value(e.base)
            return self.square(x)
        if e.is_Pow and e.exp == -1:
            return self.divide(sp.Integer(1), e.base)
        if isinstance(e, sp.Abs):
            x = self.value(e.args[0])
            lo = 0.0 if x.lo <= 0 <= x.hi else min(abs(x.lo), abs(x.hi))
            return Fx(f"hsmc_abs({x.c})", x.f, lo, x.m, x.err)
        raise ValueError(f"fixed point cannot print {e} ({type(e).__name__})")

    def const(self, c: float, f: int) -> Fx:
        v = round(c * 2.0**f)
        if abs(v) > LIMIT:
            raise ValueError(f"fixed point: constant {c} does not fit Q{f}")
        return Fx(c_int(v), f, c, c, abs(v * 2.0**-f - c))

    def normalized(self, a: Fx) -> Fx:
        """``a`` doubled while it has a spare bit: a product's rounding is 5 units of its
        format, and each bit its factors use more halves that unit."""
        k = min(q_format(a.m + a.err) - a.f, 7)
        if k <= 0 or a.c.startswith("((int32_t)"):  # constants are already normalized
            return a
        if a.c in self.normal:  # a variable doubled once, for all its products
            return self.normal[a.c]
        self.shifts += k
        v = replace(a, c=f"hsmc_sl({a.c}, {k})", f=a.f + k)
        if a.c.isidentifier():
            self.lines.append(f"const int32_t {a.c}_n = {v.c};")
            v = self.normal[a.c] = replace(v, c=f"{a.c}_n")
        return v

    def mulhi(self, a: Fx, b: Fx) -> Fx:
        self.muls += 1
        a, b = self.normalized(a), self.normalized(b)
        f = a.f + b.f - 32
        lo, hi = mul_iv((a.lo, a.hi), (b.lo, b.hi))
        if a.c == b.c and a.lo <= 0 <= a.hi:
            lo = 0.0
        err = a.m * b.err + b.m * a.err + a.err * b.err + MULHI_ERR * 2.0**-f
        text = f"hsmc_mulhi({a.c}, {b.c})"
        if self.products is not None:  # one call per pair of integers (a call is opaque)
            if text not in self.products:
                self.products[text] = f"{self.prefix}m{len(self.products)}"
                self.lines.append(f"const int32_t {self.products[text]} = {text};")
            else:
                self.muls -= 1
            text = self.products[text]
        return Fx(text, f, lo, hi, err)

    def square(self, x: Fx) -> Fx:
        r = self.mulhi(x, x)
        lo = 0.0 if x.lo <= 0 <= x.hi else min(x.lo * x.lo, x.hi * x.hi)
        return replace(r, lo=lo, hi=x.m * x.m)

    def scale(self, c: float, x: Fx, want: int | None) -> Fx:
        """``c x`` for a number c: a relabelled format for a power of two, else one product
        with c in the format that lands it in ``want`` (or the finest)."""
        neg = c < 0
        lo, hi = (c * x.hi, c * x.lo) if neg else (c * x.lo, c * x.hi)
        k = pow2(c)
        if k is not None:
            text = f"(-{x.c})" if neg else x.c
            return Fx(text, x.f - k, lo, hi, abs(c) * x.err)
        if x.sign:  # c sgn: a selection, exact
            fc = q_format(abs(c)) if want is None else min(want, q_format(abs(c)))
            k_ = self.const(abs(c), fc)
            pos, neg_ = (f"-{k_.c}", k_.c) if neg else (k_.c, f"-{k_.c}")
            text = f"({x.c} > 0 ? {pos} : ({x.c} < 0 ? {neg_} : 0))"
            return Fx(text, fc, -abs(c), abs(c), k_.err + abs(c) * x.err)
        fc_max = q_format(abs(c))
        fc = fc_max if want is None else min(fc_max, want - x.f + 32)
        k_ = self.const(abs(c), fc)
        r = self.mulhi(replace(k_, lo=abs(c), hi=abs(c)), x)
        r = replace(r, err=abs(c) * x.err + k_.err * (x.m + x.err) + MULHI_ERR * 2.0**-r.f)
        if neg:
            r = replace(r, c=f"(-{r.c})")
        return replace(r, lo=lo, hi=hi)

    def mul(self, args, want=None) -> Fx:
        c = 1.0
        factors, recip = [], []
        for a in args:
            if a.is_Number:
                c *= float(a)
            elif a.is_Pow and a.exp == -1:
                recip.append(a.base)
            else:
                factors.append(a)
        if len(recip) > 1:
            raise ValueError("fixed point: one division per product")
        if recip:
            num = sp.Mul(*factors) if factors else sp.Integer(1)
            r = self.divide(num, recip[0])
        else:
            vals = [self.value(a) for a in factors]
            signs = [v for v in vals if v.sign]
            vals = [v for v in vals if not v.sign]
            if len(signs) > 1:
                raise ValueError("fixed point: a product of two switching values")
            if not vals:
                if not signs:
                    return self.const(c, q_format(abs(c)) if want is None else want)
                return self.scale(c, signs[0], want)
            r = vals[0]
            for v in vals[1:]:
                r = self.mulhi(r, v)
            if signs:
                s = signs[0]
                r = Fx(
                    f"({s.c} > 0 ? {r.c} : ({s.c} < 0 ? -{r.c} : 0))",
                    r.f,
                    -r.m,
                    r.m,
                    r.err + r.m * s.err,
                )
        return r if c == 1.0 else self.scale(c, r, want)

    def _flexible(self, e):
        """(c, rest) when e is a number (not +-2^k) times an expression, else None."""
        if not e.is_Mul:
            return None
        c, rest = e.as_coeff_Mul()
        if not c.is_Number or c == 0 or pow2(float(c)) is not None:
            return None
        if any(a.is_Pow and a.exp == -1 for a in sp.Mul.make_args(rest)):
            return None
        return float(c), rest

    def add(self, args) -> Fx:
        self.adds += len(args) - 1
        consts = sum(float(a) for a in args if a.is_Number)
        terms = []  # (kind, payload, Fx or interval)
        for a in args:
            if a.is_Number:
                continue
            flex = self._flexible(a)
            if flex is not None:
                c, rest = flex
                r = self.value(rest)
                lo, hi = (c * r.hi, c * r.lo) if c < 0 else (c * r.lo, c * r.hi)
                # c sgn is a selection of c in any format; c x a product landing in f_t
                f_nat = q_format(abs(c)) if r.sign else r.f + q_format(abs(c)) - 32
                terms.append(("flex", (c, r), (lo, hi, f_nat, abs(c) * r.err + 2.0**-f_nat)))
            else:
                terms.append(("val", self.value(a)))
        # the finest format holding every partial sum (with its error) and coarser than
        # each term's own
        lo = hi = consts
        bound, f_t = abs(consts), 62
        for kind, *p in terms:
            tl, th, tf, te = (
                (p[0].lo, p[0].hi, p[0].f, p[0].err) if kind == "val" else (*p[1][:3], p[1][3])
            )
            lo, hi = lo + tl, hi + th
            bound = max(bound, abs(lo), abs(hi), abs(tl), abs(th)) + te
            f_t = min(f_t, tf)
        f_t = min(f_t, q_format(bound * (1 + 1e-9)))
        parts, err = [], 0.0
        for kind, *p in terms:
            if kind == "flex":
                c, r = p[0]
                v = self.scale(c, r, f_t)
            else:
                v = p[0]
            if v.sign:
                raise ValueError("fixed point: a switching value added to a sum")
            k = v.f - f_t
            text = v.c
            if k > 0:
                self.shifts += k
                # floor(v / 2^k): for k >= 31 (a term far below its sum's unit) 0 or -1
                text = f"hsmc_sr({v.c}, {k})" if k < 31 else f"({v.c} < 0 ? -1L : 0L)"
                v = replace(v, err=v.err + 2.0**-f_t)
            elif k < 0:
                raise RuntimeError("fixed point: a term coarser than its sum")
            parts.append(text)
            err += v.err
        if consts != 0.0 or not parts:
            k_ = self.const(consts, f_t)
            parts.append(k_.c)
            err += k_.err
        text = "(" + " + ".join(parts) + ")" if len(parts) > 1 else parts[0]
        return Fx(text.replace("+ (-", "- ("), f_t, lo, hi, err)

    def divide(self, num, den) -> Fx:
        """``num / den``: the guard on ``|den|`` first, then one float division."""
        key = sp.sympify(den)
        if key not in self.guards and -key in self.guards:  # |-d| is |d|
            key = -key
        if key not in self.guards:
            raise ValueError(
                f"--fixed cannot bound this law: it divides by {den}, which no guard of the law "
                "bounds away from 0 before the division; use --float"
            )
        d_min, fail = self.guards[key]
        d = self.value(den)
        d_int = math.ceil(d_min * 2.0**d.f)
        if key not in self.checked:  # once, before the first division by it
            self.lines.append(f"if (hsmc_abs({d.c}) < {c_int(d_int)}) {fail}")
            self.checked.add(key)
        n = self.value(num)
        self.divs += 1
        dmin_c = d_int * 2.0**-d.f  # the computed divisor is at least this
        dmin_x = max(dmin_c - d.err, 0.0)  # and the exact one at least this
        if dmin_x <= 0:
            raise ValueError("fixed point: the divisor's error exceeds its guard")
        q_exact = min(n.m / dmin_x, self.q_max)
        q_comp = min((n.m + n.err) / dmin_c * (1 + 4 * FLT_U), self.q_max * (1 + 1e-6))
        fq = q_format(q_comp)
        # |n~/d~ - n/d| <= (e_n + |q| e_d) / |d~|, three float roundings, the final floor
        err = (n.err + q_exact * d.err) / dmin_c + q_comp * 3.0001 * FLT_U + 2.0**-fq
        is_zeta = self.zeta_den is None or key == self.zeta_den
        self.div_parts.append({"num_err": n.err, "den_err": d.err, "f": fq, "zeta": is_zeta})
        shift = fq - n.f + d.f
        name = f"q{self.divs}"
        table = self.tables.get(key)
        if table is not None and key != sp.sympify(den):  # divided by -key
            table = (table[0], -table[1], -table[2])
        if table is not None:
            cap_float = q_comp < (n.m + n.err) / dmin_c  # the float quotient's check
            tab = self.table_divide(name, n, d, fq, q_exact, table, cap_float)
            if tab is not None:
                part = self.div_parts[-1]
                rel, units, t_err = tab
                part["num_err"] = n.err * (1 + rel)
                part["rel"] = max(rel, 3.0001 * FLT_U)
                part["units"] = max(units, 1.0)
                err = max(err, t_err)
                if self.div_err is not None and is_zeta:
                    err = self.div_err
                return Fx(name, fq, -q_exact, q_exact, err)
        if sp.sympify(num) == 1 and n.err == 0:  # a reciprocal: 1.0F, no conversion of n
            self.recips += 1
            self.lines.append(f"const int32_t {name} = hsmc_fx_recip({d.c}, {fq + d.f});")
        else:
            self.lines.append(f"const int32_t {name} = hsmc_fx_div({n.c}, {d.c}, {shift});")
        if q_comp < (n.m + n.err) / dmin_c:  # the quotient may leave its format's range
            cap = math.floor(self.q_max * 2.0**fq)
            self.lines.append(f"if (hsmc_abs({name}) > {c_int(cap)}) return HSMC_FIXED_RANGE;")
        if self.div_err is not None and is_zeta:
            err = self.div_err
        return Fx(name, fq, -q_exact, q_exact, err)

    def table_divide(
        self, name: str, n: Fx, d: Fx, fq: int, q_exact: float, table, cap_float: bool
    ):
        """``n / d`` as ``n (1/d)`` with 1/d from a Q table where ``|d| >= RECIP_DEN_MIN``
        (the float division below it), for a divisor ``d = c0 + c1 v`` affine in one
        variable v (a sine or cosine): v's nearest table step k (a shift and a mask, exact)
        and the remainder b, ``1/d ~ T_k + D_k b`` (T, D: 1/d and its derivative at the
        step, Q, in flash), one product, then one product by n.

        The table's error relative to ``|1/d|`` where it is used (exact ``|d| >= dx``):
        the Taylor remainder ``|R''| b^2/2 = c1^2 b^2 / |d(xi)|^3`` and v's error
        ``|R'| e_v = |c1| e_v / |d(xi')|^2``, with ``|d(xi)| >= |d| - w``,
        ``w = |c1| (h/2 + e_v)``, both decreasing in ``|d|`` (so at most their values at
        dx), plus the entries' rounding and the products' floors over the largest ``|d|``.
        Returns (relative error, final roundings in units of ``2^-fq``, the box-wide error)
        or None where no table fits (the caller divides in float)."""
        v_sym, c0, c1 = table
        v = self.env.get(v_sym)
        h = 2.0**-RECIP_BITS
        if v is None or c1 == 0.0:
            return None
        sh = v.f - RECIP_BITS
        e_v = v.err
        v_lo, v_hi = v.lo - e_v, v.hi + e_v  # the computed v lies here
        if not 16 <= sh <= 22 or (max(abs(v_lo), abs(v_hi)) * 2.0**v.f + 2**sh) > LIMIT:
            return None
        d_int = math.ceil(RECIP_DEN_MIN * 2.0**d.f)
        dx = d_int * 2.0**-d.f - d.err  # the exact |den| on the table's path
        w = abs(c1) * (h / 2 + e_v)
        if dx <= 4 * w or d_int > LIMIT:
            return None
        k_lo = math.floor(v_lo / h + 0.5)
        k_hi = math.floor(v_hi / h + 0.5)
        ks = np.arange(k_lo, k_hi + 1)
        nodes = ks * h
        den_nodes = c0 + c1 * nodes
        # a cell no computed v with |den~| >= RECIP_DEN_MIN reaches: its entries are 0
        reach = (
            np.maximum(
                np.abs(c0 + c1 * (nodes - h / 2 - e_v)), np.abs(c0 + c1 * (nodes + h / 2 + e_v))
            )
            >= dx
        )
        with np.errstate(divide="ignore"):
            rt = np.where(reach, 1.0 / den_nodes, 0.0)
            rd = np.where(reach, -c1 / den_nodes**2, 0.0)
        t_m, d_m = float(np.abs(rt).max()), float(np.abs(rd).max())
        # b in Q(fb) (exact); 1/den ~ T + D b in Q(fr), D's format the one that lands its
        # product with b there (no shift)
        fb = v.f + 8
        b_max = 2.0 ** (-RECIP_BITS - 1)
        r_m = t_m + d_m * b_max
        fr = q_format(r_m * (1 + 1e-6))  # room for the roundings
        fd = fr + 32 - fb
        if d_m * 2.0**fd > LIMIT or fd < 8:
            return None
        ti = np.round(rt * 2.0**fr).astype(np.int64)
        di = np.round(rd * 2.0**fd).astype(np.int64)
        tag = name
        if not self.table_lines:
            self.table_lines += [
                "/* an entry of a Q table in flash (the sine tables' HSMC_FLASH) */",
                "#ifdef __AVR__",
                "#define HSMC_TABLE_Q(t, i) ((int32_t)pgm_read_dword(&(t)[i]))",
                "#else",
                "#define HSMC_TABLE_Q(t, i) ((t)[i])",
                "#endif",
            ]
        self.table_lines += _table_c(f"hsmc_rt_{tag}", ti, fr) + _table_c(f"hsmc_rd_{tag}", di, fd)
        # the entries' rounding (and float64's in their values), the product's floor
        r_err = 2.0 ** -(fr + 1) + 1e-15 * t_m + (2.0 ** -(fd + 1) + 1e-15 * d_m) * b_max
        r_err += MULHI_ERR * 2.0**-fr
        half, mask = 2 ** (sh - 1), 2**sh - 1
        outer, self.lines = self.lines, []
        normal = dict(self.normal)
        self.muls += 1
        self.lines += [
            f"const int32_t ra_{tag} = {v.c} + {c_int(half)};",
            f"const int16_t rk_{tag} = (int16_t)(ra_{tag} >> 16) >> {sh - 16};",
            f"const int32_t rb_{tag} = ((ra_{tag} & {c_int(mask)}) - {c_int(half)}) * 256L;"
            f" /* v - k step, Q{fb} */",
            f"const uint16_t ri_{tag} = (uint16_t)(rk_{tag} - ({k_lo}));",
            f"const int32_t rr_{tag} = HSMC_TABLE_Q(hsmc_rt_{tag}, ri_{tag}) + hsmc_mulhi("
            f"rb_{tag}, HSMC_TABLE_Q(hsmc_rd_{tag}, ri_{tag})); /* 1/den, Q{fr} */",
        ]
        r = Fx(f"rr_{tag}", fr, -r_m, r_m, r_err)
        nn = self.normalized(replace(n, c=f"{name}_n"))
        r = self.normalized(r)
        p = self.mulhi(nn, r)
        fp = p.f
        k = fp - fq
        small = None  # (threshold on |n| [its unit], its value): n shifted up first
        if -7 <= k < 0:
            lim_s = LIMIT >> -k
            n_thr = lim_s * 2.0**-nn.f
            if n_thr > 4 * n.err:
                small = (lim_s, n_thr)
        if k > 0:
            q_text, floors = f"hsmc_sr({name}_p, {k})", 1.0
        elif k == 0:
            q_text, floors = f"{name}_p", 0.0
        elif k >= -7:
            q_text, floors = f"hsmc_sl({name}_p, {-k})", 0.0
        else:
            q_text, floors = f"{name}_p * {c_int(2**-k)}", 0.0
        cap = math.floor(self.q_max * 2.0**fp)
        big = [
            f"const int32_t {name}_p = {p.c};",
            *(
                [f"if (hsmc_abs({name}_p) > {c_int(cap)}) return HSMC_FIXED_RANGE;"]
                if cap < LIMIT
                else []
            ),
            f"{name} = {q_text};",
        ]
        if small is None:
            self.lines += big
        else:
            # |n| small (every state near the upright): n doubled into zeta's format first,
            # the product lands there with 5 units' floor; else the coarse product above
            self.muls += 1
            cap_q = math.floor(self.q_max * 2.0**fq)
            small_max = small[1] * (r.m + r.err) + MULHI_ERR * 2.0**-fq
            self.lines += [
                f"if (hsmc_abs({nn.c}) <= {c_int(small[0])}) {{ /* |n| <= {small[1]:.4g} */",
                f"    {name} = hsmc_mulhi(hsmc_sl({nn.c}, {-k}), {r.c});",
                *(
                    [f"    if (hsmc_abs({name}) > {c_int(cap_q)}) return HSMC_FIXED_RANGE;"]
                    if small_max > self.q_max
                    else []
                ),
                "} else {",
                *[f"    {ln}" for ln in big],
                "}",
            ]
        inner, self.lines = self.lines, outer
        self.normal = normal  # the block's doubled variables are local to it
        # the error: arithmetic of T + D b (absolute), the series and v's error (relative)
        d_big = max(abs(c0 + c1 * v.lo), abs(c0 + c1 * v.hi))  # the exact |den| at most
        rho1 = c1 * c1 * h * h / 4 * dx / (dx - w) ** 3
        rho2 = abs(c1) * e_v * dx / (dx - w) ** 2
        rel = r.err * d_big + rho1 + rho2
        units = MULHI_ERR * 2.0 ** (fq - fp) + floors
        t_err = n.err * (1 + rel) / dx + rel * q_exact + units * 2.0**-fq
        if small is not None:
            # the coarse product's floor where |n~| > n_thr: there |zeta| >= (n_thr - e_n) /
            # max |den|, so that floor is at most this relative to |zeta|
            rel += units * 2.0**-fq * d_big / (small[1] - n.err)
            units = float(MULHI_ERR)
        d_c = c_int(d_int)
        self.lines += [
            f"const int32_t {name}_n = {n.c};",
            f"int32_t {name};",
            f"if (hsmc_abs({d.c}) >= {d_c}) {{ /* 1/den from the table, |den| >= "
            f"{RECIP_DEN_MIN!r} */",
            *[f"    {ln}" for ln in inner],
            "} else {",
            f"    {name} = hsmc_fx_div({name}_n, {d.c}, {fq - n.f + d.f});",
        ]
        if cap_float:  # as the float division alone prints it
            self.lines.append(
                f"    if (hsmc_abs({name}) > {c_int(math.floor(self.q_max * 2.0**fq))})"
                " return HSMC_FIXED_RANGE;"
            )
        self.lines.append("}")
        return rel, units, t_err


def _table_c(name: str, vals, f: int) -> list[str]:
    """A Q table in flash (``HSMC_FLASH``): ``vals`` the integers, ``f`` their format."""
    txt = [f"{int(v)}L" for v in vals]
    rows = [", ".join(txt[i : i + 8]) for i in range(0, len(txt), 8)]
    return [
        f"/* Q{f}, steps of 2^-{RECIP_BITS} from the first entry */",
        f"static const int32_t {name}[{len(txt)}] HSMC_FLASH = {{",
        *[f"    {r}," for r in rows],
        "};",
    ]


def affine_divisor(den, defs, pairs):
    """``(v, c0, c1)`` when ``den`` (through the definitions) is ``c0 + c1 v`` for one sine
    or cosine symbol v (the pendubot's alpha g2/g1 + 1 in cos x3), else None."""
    full = sp.sympify(den)
    for _ in range(64):
        sub = {
            s: defs[s] for s in full.free_symbols if s in defs and not isinstance(defs[s], tuple)
        }
        if not sub:
            break
        full = full.xreplace(sub)
    free = full.free_symbols
    trig = {v for pr in pairs.values() for v in pr}
    if len(free) != 1 or not free <= trig:
        return None
    (v,) = free
    full = sp.expand(full)
    if not full.is_polynomial(v):  # the Furuta model's: over cos x1
        return None
    poly = sp.Poly(full, v)
    if poly.degree() != 1:
        return None
    c1, c0 = (float(c) for c in poly.all_coeffs())
    return v, c0, c1


def sincos(em: Emitter, angle, x: Fx, order: int = 1):
    """Emit sin and cos of the angle ``x``: ``x = k 2^-STEP_BITS + b`` with the nearest k
    (a shift and a mask, exact), the tables' Q30 ``sin``, ``cos`` of ``|k| 2^-STEP_BITS``
    (sin odd, cos even) and, ``|b| <= 2^-(STEP_BITS+1)``, to ``order`` 1 ``sin b = b``,
    ``cos b = 1`` (the remainder at most ``b^2/2 + |b|^3/6``, 4.8e-7: two products an angle)
    or 2 ``cos b = 1 - b^2/2`` (remainder ``|b|^3/6 + b^4/24``, 1.6e-10: five products),
    the remainder bounded in the error.

    Returns the Fx of sin and cos.
    """
    sh = x.f - STEP_BITS  # x >> sh is x in table steps
    if not 16 <= sh < 32 or x.f + 8 > 31 + STEP_BITS:
        raise ValueError(f"fixed point: angle format Q{x.f} does not suit the sine table")
    name = f"{angle}"
    half, mask = 2 ** (sh - 1), 2**sh - 1
    fb = x.f + 8  # b shifted up a byte (byte moves on AVR): |b| <= 2^(fb - STEP_BITS - 1)
    em.lines += [
        f"const int32_t a_{name} = {x.c} + {c_int(half)};",
        # the top 16 bits, then the rest of the shift in 16 bits (cheap on an 8-bit core)
        f"const int16_t k_{name} = (int16_t)(a_{name} >> 16) >> {sh - 16};"
        " /* the nearest table step */",
        f"const int32_t b_{name} = ((a_{name} & {c_int(mask)}) - {c_int(half)}) * 256L;"
        f" /* x - k step, Q{fb} */",
        f"const uint16_t i_{name} = (uint16_t)(k_{name} < 0 ? -k_{name} : k_{name});",
        f"const int32_t s_{name} = HSMC_TABLE_SIN(i_{name});",
        f"const int32_t S_{name} = k_{name} < 0 ? -s_{name} : s_{name};",
        f"const int32_t C_{name} = HSMC_TABLE_COS(i_{name});",
    ]
    b_max = 2.0 ** -(STEP_BITS + 1)
    e_b = x.err  # b itself is exact: only x's own truncation
    Sk, Ck, B = sp.symbols(f"S_{name} C_{name} b_{name}", real=True)
    q30 = 2.0**-31  # table rounding
    em.env[Sk] = Fx(f"S_{name}", 30, -1.0, 1.0, q30)
    em.env[Ck] = Fx(f"C_{name}", 30, -1.0, 1.0, q30)
    em.env[B] = Fx(f"b_{name}", fb, -b_max, b_max, e_b)
    b_tot = b_max + e_b
    if order == 1:
        # sin(kD + b) - (S + C b) = S (cos b - 1) + C (sin b - b): at most b^2/2 + |b|^3/6
        series = b_tot**2 / 2 + b_tot**3 / 6
        s_fx = em.value(Sk + Ck * B)
        c_fx = em.value(Ck - Sk * B)
    elif order == 2:
        H = sp.Symbol(f"h_{name}", real=True)
        h = em.square(em.env[B])  # b^2 in Q(2 fb - 32) is b^2/2 with one more fractional bit
        em.lines.append(f"const int32_t h_{name} = {h.c}; /* b^2/2 */")
        em.env[H] = replace(h, c=f"h_{name}", f=h.f + 1, lo=0.0, hi=b_max**2 / 2, err=h.err / 2)
        series = b_tot**3 / 6 + b_tot**4 / 24  # sin b - b, cos b - (1 - b^2/2)
        s_fx = em.value(Sk - Sk * H + Ck * B)
        c_fx = em.value(Ck - Ck * H - Sk * B)
    else:
        raise ValueError(f"sincos order must be 1 or 2, got {order!r}")
    out = []
    for v, nm in ((s_fx, f"sin_{name}"), (c_fx, f"cos_{name}")):
        v = replace(v, err=v.err + series, lo=max(v.lo, -1.0), hi=min(v.hi, 1.0))
        em.lines.append(f"const int32_t {nm} = {v.c};")
        out.append(replace(v, c=nm))
    return out


def mulhi_int(a: int, b: int) -> int:
    """``hsmc_mulhi(a, b)`` as :data:`MULHI_C` computes it (the same integer)."""
    ua, ub = a & 0xFFFFFFFF, b & 0xFFFFFFFF
    total = 0
    for i in range(4):
        for j in range(3 - i, 4):
            total += ((ua >> (8 * i)) & 0xFF) * ((ub >> (8 * j)) & 0xFF) << (8 * (i + j))
    r = (total >> 32) & 0xFFFFFFFF
    if a < 0:
        r = (r - ub) & 0xFFFFFFFF
    if b < 0:
        r = (r - ua) & 0xFFFFFFFF
    return r - (1 << 32) if r >= 1 << 31 else r


def _windup(em: Emitter, u: Fx, z: Fx, g_expr, u_lim: float, det):
    """The clamp ``us = clamp(u, +-u_lim)`` and the anti-windup ``zeta + g1 (us - u)``
    (c99's float law) in fixed point: ``phi = clamp(u) - u`` is an exact integer
    difference and 1-Lipschitz in u (its error is u's, plus the limit's rounding), so the
    branch the computed u takes needs no guard. g1 (a division by the determinant, bounded
    away from 0 over the box) is computed only where ``phi != 0``. Returns the Fx of the
    clamped u and the corrected zeta."""
    em.lines.append(f"const int32_t v_u = {u.c};")
    u = replace(u, c="v_u")
    ui = math.floor(u_lim * 2.0**u.f) if u_lim * 2.0**u.f < LIMIT else None
    if ui is None or (u.m + u.err) <= ui * 2.0**-u.f:  # never beyond the limit in the box
        return u, z
    lim_err = u_lim - ui * 2.0**-u.f  # the clamp is at ui 2^-f <= u_lim
    em.lines.append(f"const int32_t v_zl = {z.c};")
    z = replace(z, c="v_zl")
    U = c_int(ui)
    em.lines.append(
        f"const int32_t v_phi = v_u > {U} ? {U} - v_u : (v_u < -{U} ? -{U} - v_u : 0L);"
        " /* clamp(u) - u */"
    )
    m_phi = max(u.m + u.err - ui * 2.0**-u.f, 0.0)
    phi = Fx("v_phi", u.f, -m_phi, m_phi, u.err + lim_err)
    if det is not None and det not in em.guards:  # |det| over the box, tested once
        d = em.value(det)
        if d.lo - 2 * d.err <= 0:
            raise ValueError("--fixed anti-windup: the determinant is not bounded away from 0")
        em.guards[det] = (d.lo - d.err, "return HSMC_SINGULAR_G1;")
    outer, em.lines = em.lines, []
    G, P, Z = sp.symbols("aw_g1 aw_phi aw_zeta", real=True)
    g = em.value(g_expr)
    em.env[G], em.env[P], em.env[Z] = g, phi, z
    za = em.value(Z + G * P)
    inner = em.lines
    k = z.f - za.f
    if k < 0:
        raise RuntimeError("fixed point: the corrected zeta is finer than zeta")
    plain = f"hsmc_sr(v_zl, {k})" if k else "v_zl"
    em.lines = outer + [
        f"int32_t v_za = {plain};",
        "if (v_phi != 0) { /* beyond the limit: the anti-windup */",
        *[f"    {ln}" for ln in inner],
        f"    v_za = {za.c};",
        "}",
    ]
    # unsaturated: zeta (floored to za's format) is within za's bound too
    za = replace(za, c="v_za", lo=min(za.lo, z.lo), hi=max(za.hi, z.hi))
    uc = Fx("(v_u + v_phi)", u.f, -u_lim, u_lim, u.err + lim_err)
    return uc, za


def program(
    *,
    box,
    pairs,
    sums,
    defs,
    switches,
    out,
    zeta_sym,
    g1_guard,
    den_guard,
    advance,
    h_box,
    q_max,
    sign_err=0.0,
    div_err=None,
    input_err=None,
    sat_eps=None,
    windup=None,
    sincos_order: int = 1,
    u_clamp: float | None = None,
    nominal_h: float | None = None,
    recip_table: bool = True,
):
    """The fixed-point law and internal-state update as C lines, with their error bounds.

    Parameters
    ----------
    box : dict
        x1..x6 symbol -> accepted ``|x|`` (what ``hsmc_check`` lets through).
    pairs, sums : dict
        Angle -> (sin, cos) symbols; a sum-angle symbol -> its identity (from ``c99``).
    defs : dict
        The cse'd statements: symbol -> expression (zeta's symbol included).
    switches : list of (symbol, argument)
    sat_eps : float, optional
        The switches are ``sat(argument / sat_eps)`` (the boundary layer), not ``sgn``.
    sincos_order : {1, 2}
        The order of sin and cos between the table's steps (:func:`sincos`).
    u_clamp : float, optional
        The C's ``|u| <= HSMC_U_MAX`` without the anti-windup: applied to the Q value where
        that gives the float clamp's result bit for bit (``res["clamped"]``), else left to
        the caller.
    nominal_h : float, optional
        The nominal step [s]: its Q value is a constant compared by its float bits.
    recip_table : bool
        zeta's divisor, where it is affine in one sine or cosine, from a reciprocal table
        where ``|den| >= RECIP_DEN_MIN`` (:meth:`Emitter.table_divide`); False: always the
        float division.
    windup : (expression, float), optional
        ``(g1, u_max)``: u clamped to ``|u| <= u_max`` in fixed point and zeta corrected by
        ``g1 (clamp(u) - u)`` (the anti-windup: the law is told the limit).
    out : dict
        ``s``, ``S``, ``u``, ``den`` expressions in those symbols.
    g1_guard : (det symbol, det_max) or (expression, None)
        ``|det| <= det_max``, or ``expression >= 0``, else ``HSMC_SINGULAR_G1``.
    den_guard : float
        The singular tolerance: ``|den| < tol`` is ``HSMC_SINGULAR_DEN``, checked before the
        division by den.
    advance : (expr, expr)
        The (x5, x6) update in symbols x5, x6, zeta, h.
    h_box : (float, float)
        Accepted step h [s].
    input_err : 4 floats, optional
        A bound on the error of y (x1..x4) the law is given, beyond its own truncation
        (a ``--fixed`` estimator's, :meth:`hsmc.codegen.estimators_c.FixedEstimator.
        law_input_err`): the bounds are then against the exact law at the exact
        estimator's outputs, which lie within the box widened by it.

    Returns
    -------
    dict with ``law`` (lines of ``hsmc_law``'s body), ``update`` (lines of the step's
    update), ``fx`` (Fx of the outputs), ``counts``.
    """
    xs = list(box)
    env = {}
    lines = []
    extra = [0.0] * 6 if input_err is None else [*map(float, input_err), 0.0, 0.0]
    for i, x in enumerate(xs):
        f = q_format(box[x])
        src = f"y[{i}]" if i < 4 else str(x)
        lines.append(f"const int32_t v_{x} = hsmc_fx({src}, {f});")
        e = extra[i]
        env[x] = Fx(f"v_{x}", f, -box[x] - e, box[x] + e, 2.0**-f + e)
    all_defs = dict(defs)
    all_defs.update({s: ("clip", e, -1.0, 1.0) for s, e in sums.items()})
    if sat_eps is None:
        all_defs.update({s: ("switch", a) for s, a in switches})
    else:
        all_defs.update({s: ("sat", a, float(sat_eps)) for s, a in switches})
    fail = "return HSMC_SINGULAR_DEN;"
    den = sp.sympify(out["den"])
    guards = {den: (den_guard, fail)}
    em = Emitter(all_defs, env, guards, sign_err, q_max=q_max, div_err=div_err, zeta_den=den)
    em.lines = lines
    for angle, (s_sym, c_sym) in pairs.items():
        sv, cv = sincos(em, angle, em.env[angle], sincos_order)
        m = em.env[angle].m + em.env[angle].err
        if m < math.pi / 2:
            # the accepted range keeps the cosine at least cos(m): a divisor the checks
            # bound (the Furuta model's g1 and zeta divide by cos x1); the check printed
            # before the division cannot fail within the range
            cv = replace(cv, lo=max(cv.lo, math.cos(m)))
            guards_min = (math.cos(m) - cv.err) * (1 - 1e-6)
            em.guards[c_sym] = (guards_min, "return HSMC_SINGULAR_G1;")
        em.env[s_sym], em.env[c_sym] = sv, cv
    if recip_table:
        aff = affine_divisor(den, all_defs, pairs)
        if aff is not None:
            em.tables[den] = aff
    res = {}
    for key, slot in (("s", 2), ("S", 3)):
        v = em.value(out[key])
        em.lines.append(f"out[{slot}] = hsmc_flt({v.c}, {v.f});")
        res[key] = v
    g_expr, det_max = g1_guard
    g = em.value(g_expr)
    if det_max is not None:
        lim = math.floor(det_max * 2.0**g.f)
        if g.m + g.err > lim * 2.0**-g.f:  # else it cannot fail over the box
            em.lines.append(f"if (hsmc_abs({g.c}) > {c_int(lim)}) return HSMC_SINGULAR_G1;")
    elif g.lo - g.err < 0:  # else it cannot fail over the box
        em.lines.append(f"if ({g.c} < 0) return HSMC_SINGULAR_G1;")
    u = em.value(out["u"])
    z = em.value(zeta_sym)
    res["zeta_law"] = z
    if windup is not None:
        u, z = _windup(em, u, z, *windup, g1_guard[0])
    out0 = f"out[0] = hsmc_flt({u.c}, {u.f});"
    res["clamped"] = windup is not None
    if windup is None and u_clamp is not None:
        # the C's clamp |u| <= HSMC_U_MAX on the integer, where that is the float clamp's
        # result bit for bit: HSMC_U_MAX a float and a whole number of u's units (then
        # u > U exactly where the Q value is above it, and a float rounding to U is U)
        ui = u_clamp * 2.0**u.f
        if float(np.float32(u_clamp)) == u_clamp and ui.is_integer() and ui < LIMIT:
            em.lines.append(f"const int32_t v_u = {u.c};")
            U = c_int(int(ui))
            out0 = (
                f"out[0] = v_u > {U} ? HSMC_U_MAX : (v_u < -{U} ? -HSMC_U_MAX : "
                f"hsmc_flt(v_u, {u.f})); /* |u| <= HSMC_U_MAX */"
            )
            res["clamped"] = True
    em.lines += [
        out0,
        f"out[1] = hsmc_flt({z.c}, {z.f});",
        f"fx[0] = {z.c};",
        f"fx[1] = v_{xs[4]};",
        f"fx[2] = v_{xs[5]};",
    ]
    res["u"], res["zeta"] = u, z
    # the update, from the law's zeta and the inputs' x5, x6
    x5, x6 = xs[4], xs[5]
    zs, hs = sp.symbols("zeta h", real=True)
    fh = q_format(h_box[1])
    up_env = {
        x5: replace(env[x5], c="fx[1]"),
        x6: replace(env[x6], c="fx[2]"),
        zs: replace(z, c="fx[0]"),
        hs: Fx("v_h", fh, h_box[0], h_box[1], 2.0**-fh),
    }
    up = Emitter({}, up_env, prefix="n_")
    # the nominal period's Q value is a constant (hsmc_fx's truncation of that float): a
    # comparison of its bits instead of a conversion, the same integer
    h_nom = float(np.float32(nominal_h)) if nominal_h is not None else None
    if h_nom is not None and h_box[0] <= h_nom <= h_box[1]:
        h_int = math.trunc(h_nom * 2.0**fh)
        up.lines = [
            "union { float f; uint32_t u; } hb;",
            "hb.f = h;",
            f"const int32_t v_h = hb.u == 0x{np.float32(h_nom).view(np.uint32):08X}UL ? "
            f"{c_int(h_int)} : hsmc_fx(h, {fh}); /* the nominal period without a conversion */",
        ]
    else:
        up.lines = [f"const int32_t v_h = hsmc_fx(h, {fh});"]
    n5 = up.value(advance[0].subs({sp.Symbol("x5", real=True): x5, sp.Symbol("x6", real=True): x6}))
    n6 = up.value(advance[1].subs({sp.Symbol("x5", real=True): x5, sp.Symbol("x6", real=True): x6}))
    up.lines += [
        f"st->x5 = hsmc_flt({n5.c}, {n5.f});",
        f"st->x6 = hsmc_flt({n6.c}, {n6.f});",
    ]
    if h_nom is not None and len(up.lines) == 5 and "hsmc_mulhi(v_h, v_h)" in up.lines[3]:
        # h^2 of the nominal period is a constant too: the product's very integer
        hh = mulhi_int(h_int, h_int)
        bits = f"0x{np.float32(h_nom).view(np.uint32):08X}UL"
        up.lines[2] = (
            f"const int32_t v_h = hb.u == {bits} ? {c_int(h_int)} : hsmc_fx(h, {fh});"
            " /* the nominal period without a conversion */"
        )
        up.lines.insert(
            3, f"const int32_t v_hh = hb.u == {bits} ? {c_int(hh)} : hsmc_mulhi(v_h, v_h);"
        )
        up.lines[4] = up.lines[4].replace("hsmc_mulhi(v_h, v_h)", "v_hh")
    res["x5"], res["x6"] = n5, n6
    bands = [em.env[sp.Symbol(f"band_{s}")] for s, _ in switches] if sat_eps is None else []
    counts = {
        "mul": em.muls + up.muls,
        "add": em.adds + up.adds,
        "div": em.divs,
        "shift": em.shifts + up.shifts,
        "sincos": len(pairs),
        "switch": len(switches),
        "calls": 0,
    }
    return {
        "law": em.lines,
        "update": up.lines,
        "fx": res,
        "bands": bands,
        "counts": counts,
        "div": em.div_parts,
        "recip": em.recips > 0,
        "tables": em.table_lines,
        "clamped": res.pop("clamped"),
    }
