"""The C helper functions the float and double law calls: ``hsmc_sincos`` (the C library's,
or a sine table in flash for single precision), ``hsmc_switch`` for the chosen switching
function (with the float sgn's dead band) and ``hsmc_den`` (the ``bound:DELTA`` policy).
"""

from __future__ import annotations

import math

from ..control.switching import SAT, SGN, TANH
from .cprint import literal

#: Entries of the float sin table (a power of two; 4 bytes each, in flash on AVR).
SINCOS_TABLE = 1024
#: Offset (a multiple of SINCOS_TABLE) added before the float-to-integer conversion of
#: ``hsmc_sincos``: angles down to ``-SINCOS_OFFSET 2 pi / SINCOS_TABLE`` round to nearest.
SINCOS_OFFSET = 65536
#: Float dead band of ``sgn``: ``|S|`` within this many units of roundoff of the magnitude
#: of its terms has no reliable sign in single precision (S is a sum of terms that cancel
#: at the sliding surface); the switching term is 0 there. Measured need: see tests.
SIGN_ULPS = 8


def sincos(precision: str) -> list[str]:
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


def switch_body(kind: int, precision: str) -> list[str]:
    """``hsmc_switch(S)`` for the chosen kind, as :func:`hsmc.control.switching.switch`.

    For ``sgn`` in single precision also ``HSMC_SWITCH(S, M, SURE)``: 0 where
    ``|S| <= SIGN_ULPS FLT_EPSILON M`` (M: the magnitude of S's terms, evaluated only when
    ``|S| <= SURE``, the dead band at the largest M the accepted range allows).
    """
    f = "f" if precision == "float" else ""
    one, zero = literal(1.0, precision), literal(0.0, precision)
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


def den_helper(band: str) -> list[str]:
    """``hsmc_den(d)``: the singular policy ``bound:DELTA`` (``band``: the C literal of
    ``sign(d(0)) DELTA``), as :func:`hsmc.control.hierarchical.denominator`."""
    return [
        "/* the singular policy bound:DELTA: zeta's divisor d kept on the equilibrium's side,",
        " * at least DELTA from zero (band = sign(d(0)) DELTA), as hierarchical.denominator */",
        "static hsmc_real hsmc_den(hsmc_real d)",
        "{",
        f"    if (!(d * {band} >= {band} * {band})) d = {band};",
        "    return d;",
        "}",
        "",
    ]
