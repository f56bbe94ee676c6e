"""The C printer of the generated law: literals, sympy's C99 printer with cheap powers, the
rewriting that saves products before printing, and the operation count of what is printed.

Shared by every precision (:mod:`hsmc.codegen.c99` prints the float and double law with it;
:mod:`hsmc.codegen.fixed` takes the same reduced expressions).
"""

from __future__ import annotations

import math
import struct

import sympy as sp
from sympy.codegen.ast import float32, float64, real
from sympy.printing.c import C99CodePrinter


def fewer_products(expr):
    """The same value with fewer multiplications, for printing (after cse: sympy would
    distribute the numbers back): terms sharing a coefficient share one product
    (``c a - c b`` as ``c (a - b)``), and a number times a sum whose terms all carry
    coefficients goes into the sum (``80 (0.01 c + 0.0125)`` as ``0.8 c + 1.0``)."""
    if expr.is_Atom:
        return expr
    args = [fewer_products(a) for a in expr.args]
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


def float_bits(value: float) -> int:
    """The IEEE single-precision bits of ``value`` (rounded to float)."""
    return struct.unpack("<I", struct.pack("<f", value))[0]


def literal(value: float, precision: str) -> str:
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


def printer(precision: str) -> C99CodePrinter:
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
