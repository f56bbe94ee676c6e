"""The C helpers of the fixed-point law: ``hsmc_mulhi`` (AVR assembly, and the same integer
in portable C), the float <-> Q conversions, the right shifts, the float division of zeta
and the Q30 sine and cosine tables in flash.
"""

from __future__ import annotations

import math

#: The sine and cosine tables' step is 2^-STEP_BITS rad (a binary step: the table index and
#: the remainder are a shift and a mask of the angle); 4 bytes an entry each, in flash on AVR.
#: 2^-9: the first-order remainder (``b^2/2`` at ``|b| <= 2^-10``, 4.8e-7) with two products
#: an angle instead of five for the second order at 2^-8 (25.7 kB of tables for 2 pi).
STEP_BITS = 9


def helpers(angle_max: float | None, recip: bool = False) -> list[str]:
    """The C helpers: ``hsmc_mulhi`` (AVR assembly or portable C), float <-> Q conversions,
    the float division (``recip``: and the reciprocal), and (``angle_max``: the largest
    angle [rad]) the Q30 sin and cos tables up to it."""
    asm = _mulhi_asm()
    lines = [
        *MULHI_DOC,
        "#ifdef __AVR__",
        "int32_t hsmc_mulhi(int32_t a, int32_t b);",
        '__asm__(".section .text\\n.weak hsmc_mulhi\\n.type hsmc_mulhi, @function\\n"',
        '        "hsmc_mulhi:\\n"',
        *[f'        "{ln}\\n"' for ln in asm],
        '        ".size hsmc_mulhi, .-hsmc_mulhi\\n");',
        "#else",
        *MULHI_C,
        "#endif",
        "",
        "/* hsmc_fx inlined at each call (its format a constant there): 40 cycles less each */",
        "#ifdef __GNUC__",
        "#define HSMC_INLINE __attribute__((always_inline)) static inline",
        "#else",
        "#define HSMC_INLINE static inline",
        "#endif",
        "",
        "/* x >> k (arithmetic, k < 32 a constant): whole bytes, then single bits. avr-gcc -Os",
        " * makes any other constant shift of a 32-bit value a loop (7 cycles a bit, 140 for",
        " * x >> 20); the empty asm keeps it from merging the steps back into one shift */",
        "#ifdef __AVR__",
        '#define HSMC_KEEP(x) __asm__("" : "+r"(x))',
        "#else",
        "#define HSMC_KEEP(x) (void)0",
        "#endif",
        "HSMC_INLINE int32_t hsmc_sr(int32_t x, const int k)",
        "{",
        "    if (k & 16) { x >>= 16; HSMC_KEEP(x); }",
        "    if (k & 8) { x >>= 8; HSMC_KEEP(x); }",
        "    if (k & 4) {",
        "        x >>= 1; HSMC_KEEP(x); x >>= 1; HSMC_KEEP(x);",
        "        x >>= 1; HSMC_KEEP(x); x >>= 1; HSMC_KEEP(x);",
        "    }",
        "    if (k & 2) { x >>= 1; HSMC_KEEP(x); x >>= 1; HSMC_KEEP(x); }",
        "    if (k & 1) { x >>= 1; HSMC_KEEP(x); }",
        "    return x;",
        "}",
        "",
        "/* x 2^k (k < 8 a constant, no overflow by the formats): single doublings */",
        "HSMC_INLINE int32_t hsmc_sl(int32_t x, const int k)",
        "{",
        "    if (k & 4) {",
        "        x += x; HSMC_KEEP(x); x += x; HSMC_KEEP(x);",
        "        x += x; HSMC_KEEP(x); x += x; HSMC_KEEP(x);",
        "    }",
        "    if (k & 2) { x += x; HSMC_KEEP(x); x += x; HSMC_KEEP(x); }",
        "    if (k & 1) { x += x; HSMC_KEEP(x); }",
        "    return x;",
        "}",
        "",
        "static inline int32_t hsmc_abs(int32_t a)",
        "{",
        "    return a < 0 ? -a : a;",
        "}",
        "",
        "/* x 2^f truncated toward zero, saturated at +-(2^31 - 1) (inf, NaN included): from the",
        " * IEEE bits, the same integer on any compiler */",
        "HSMC_INLINE int32_t hsmc_fx(float x, int f)",
        "{",
        "    union { float f; uint32_t u; } v;",
        "    uint32_t m;",
        "    int e;",
        "    v.f = x;",
        "    /* the exponent from the top two bytes (a 32-bit shift by 23 is a loop on AVR) */",
        "    e = (((uint8_t)(v.u >> 24) & 0x7F) << 1) | ((uint8_t)(v.u >> 16) >> 7);",
        "    if (e == 0) return 0; /* zero (avr-libc has no subnormals; the host flushes them) */",
        "    m = (v.u & 0x7FFFFFUL) | 0x800000UL;",
        "    e = e - 150 + f; /* |x| 2^f = m 2^e */",
        "    if (e >= 8) m = 0x7FFFFFFFUL;",
        "    else if (e >= 0) m <<= e;",
        "    else if (e <= -24) m = 0;",
        "    else { /* whole bytes first: byte moves on AVR, then at most 7 single shifts */",
        "        if (e <= -16) { m >>= 16; e += 16; }",
        "        if (e <= -8) { m >>= 8; e += 8; }",
        "        m >>= -e;",
        "    }",
        "    return (v.u & 0x80000000UL) ? -(int32_t)m : (int32_t)m;",
        "}",
        "",
        "/* a 2^-f as a float: the conversion's one rounding, then the exponent moved */",
        "static inline float hsmc_flt(int32_t a, int f)",
        "{",
        "    union { float f; uint32_t u; } v;",
        "    v.f = (float)a;",
        "    if (a != 0) v.u -= (uint32_t)(int32_t)f << 23;",
        "    return v.f;",
        "}",
        "",
        "/* (n / d) 2^shift as Q: one float division (the caller has bounded |d| away from 0) */",
        "static inline int32_t hsmc_fx_div(int32_t n, int32_t d, int shift)",
        "{",
        "    return hsmc_fx((float)n / (float)d, shift);",
        "}",
        "",
    ]
    if recip:
        lines += [
            "/* (1 / d) 2^shift as Q: the same float division, with the numerator 1.0F */",
            "static inline int32_t hsmc_fx_recip(int32_t d, int shift)",
            "{",
            "    return hsmc_fx(1.0F / (float)d, shift);",
            "}",
            "",
        ]
    if angle_max is not None:
        n = table_size(angle_max)
        step = 2.0**-STEP_BITS
        lines += [
            f"/* sin and cos of k 2^-{STEP_BITS} rad in Q30, k = 0..{n - 1}: in flash on AVR */",
            "#ifdef __AVR__",
            "#include <avr/pgmspace.h>",
            "#define HSMC_TABLE_SIN(i) ((int32_t)pgm_read_dword(&hsmc_sin_q30[i]))",
            "#define HSMC_TABLE_COS(i) ((int32_t)pgm_read_dword(&hsmc_cos_q30[i]))",
            "#define HSMC_FLASH PROGMEM",
            "#else",
            "#define HSMC_TABLE_SIN(i) hsmc_sin_q30[i]",
            "#define HSMC_TABLE_COS(i) hsmc_cos_q30[i]",
            "#define HSMC_FLASH",
            "#endif",
        ]
        for fn, nm in ((math.sin, "sin"), (math.cos, "cos")):
            vals = [f"{round(fn(step * k) * 2**30)}L" for k in range(n)]
            rows = [", ".join(vals[i : i + 8]) for i in range(0, n, 8)]
            lines += [
                f"static const int32_t hsmc_{nm}_q30[{n}] HSMC_FLASH = {{",
                *[f"    {r}," for r in rows],
                "};",
            ]
        lines.append("")
    return lines


MULHI_DOC = [
    "/* a b / 2^32 from the byte products a_i b_j with i + j >= 3 (the 6 below only carry",
    " * into bit 32: at most 4 units low, 5 with the floor): 10 MUL instructions in AVR",
    " * assembly, the same integer in portable C elsewhere */",
]
#: The portable definition of ``hsmc_mulhi`` (what the assembly computes, bit for bit).
MULHI_C = [
    "static int32_t hsmc_mulhi(int32_t a, int32_t b)",
    "{",
    "    const uint32_t ua = (uint32_t)a, ub = (uint32_t)b;",
    "    uint64_t sum = 0;",
    "    uint32_t r;",
    "    int i, j;",
    "    for (i = 0; i < 4; i++)",
    "        for (j = 3 - i; j < 4; j++)",
    "            sum += (uint64_t)(((ua >> (8 * i)) & 0xFFU) * ((ub >> (8 * j)) & 0xFFU))",
    "                   << (8 * (i + j));",
    "    r = (uint32_t)(sum >> 32);",
    "    if (a < 0) r -= ub;",
    "    if (b < 0) r -= ua;",
    "    return (int32_t)r;",
    "}",
]


#: Largest table (entries each): two of them, 32 kB of the 64 kB that ``pgm_read_dword``
#: reaches on AVR; angles up to 8 rad.
TABLE_MAX = 4096


def table_size(angle_max: float) -> int:
    """Entries of each table: every nearest step of an angle up to ``angle_max`` [rad]."""
    n = int(math.floor(angle_max * 2**STEP_BITS + 0.5)) + 2
    if n > TABLE_MAX:
        raise ValueError(
            f"--fixed: angles up to {angle_max:g} rad need sine tables of {n} entries; "
            f"at most {TABLE_MAX} (y_max of x1, x3 up to {(TABLE_MAX - 2) / 2**STEP_BITS:g})"
        )
    return n


def _mulhi_asm() -> list[str]:
    """:data:`MULHI_C` in AVR assembly, a function of the avr-gcc ABI (a in r22..r25, b in
    r18..r21, result in r22..r25; r0, r18-r27, r30, r31 free, r1 zero on return; an inline
    version measured slower: the register pressure spills the caller). a is copied to r26,
    r27, r30, r31; byte p of the product accumulates in r22 + p % 4 (a three-byte window:
    column p adds the low bytes of its products to byte p, their high bytes to p + 1, the
    carries to p + 2, which never carries further), columns 3 to 6 only, so bytes 4..7 end
    where the result goes. The carries' zero is the window's fourth register while it is
    still clear (byte 6 in column 3, byte 7 in column 4: byte 3's low bits are dropped), and
    in column 5, where all four hold bytes, a skip over an increment: no register saved and
    restored. Then the signed correction: minus b when a < 0, minus a when b < 0 (mod 2^32).
    10 MUL instructions."""
    a = ["r26", "r27", "r30", "r31"]
    b = ["r18", "r19", "r20", "r21"]

    def w(p):
        return f"r{22 + p % 4}"

    lines = ["movw r26, r22", "movw r30, r24"]
    lines += ["clr r25", "clr r22", "clr r23", "clr r24"]  # bytes 3, 4, 5; byte 6: the zero
    for p in range(3, 7):
        if p == 4:
            lines.append(f"clr {w(7)}")  # byte 3 done with: byte 7, the zero of column 4
        for i in range(4):
            j = p - i
            if 0 <= j <= 3:
                lines += [f"mul {a[i]}, {b[j]}", f"add {w(p)}, r0", f"adc {w(p + 1)}, r1"]
                if p in (3, 4):
                    lines.append(f"adc {w(p + 2)}, {w(p + 3)}")
                elif p == 5:
                    lines += ["brcc 3f", f"inc {w(p + 2)}", "3:"]
    lines += ["sbrs r31, 7", "rjmp 1f", "sub r22, r18", "sbc r23, r19", "sbc r24, r20"]
    lines += ["sbc r25, r21", "1:", "sbrs r21, 7", "rjmp 2f", "sub r22, r26", "sbc r23, r27"]
    lines += ["sbc r24, r30", "sbc r25, r31", "2:", "clr r1", "ret"]
    return lines
