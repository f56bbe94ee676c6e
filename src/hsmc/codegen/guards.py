"""The comparisons of the generated C's guards: range, finiteness and step tests, and the
input check ``hsmc_check``. In single precision they compare the IEEE bits as integers (a few
cycles instead of a soft-float comparison on a chip without an FPU).
"""

from __future__ import annotations

from .cprint import float_bits, literal


def comparisons(precision: str, *, with_lt: bool):
    """The C of ``hsmc_le`` (|x| <= bound, false for NaN), ``hsmc_lt`` (|x| < bound, true
    for NaN; only ``with_lt``: the float divisor test) and ``hsmc_in`` (lo <= h <= hi).

    Returns ``(lines, bits, fin)``: ``bits(v)`` writes a bound as those functions take it
    (IEEE bits in single precision, the literal in double), ``fin`` the largest finite value
    in that form.
    """
    if precision == "float":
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
        bits = lambda v: f"0x{float_bits(v):08X}UL"  # noqa: E731
        fin = "0x7F7FFFFFUL"  # FLT_MAX
    else:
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
        bits = lambda v: literal(v, precision)  # noqa: E731
        fin = "DBL_MAX"
    if not with_lt:
        i = next(k for k, ln in enumerate(le) if ln.startswith("/* |x| < bound"))
        j = next(k for k in range(i, len(le)) if le[k] == "}")
        le = le[:i] + le[j + 1 :]
    return le, bits, fin


def check_function(ymax, fin) -> list[str]:
    """``hsmc_check(y, x5, x6)``: HSMC_OK within range, else the code that says why (``ymax``:
    the four bounds as :func:`comparisons`'s ``bits`` writes them)."""
    return [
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
    ]
