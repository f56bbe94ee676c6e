"""The generated header ``hsmc_controller.h``: the precision check, the rate and accepted
ranges, the actuator limit, the return codes, the state struct and the three functions
(``hsmc_init``, ``hsmc_eval``, ``hsmc_step``); with ``--fixed`` also the stated error bounds.
"""

from __future__ import annotations

import math

from .cprint import literal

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


def header(
    stamp: str,
    precision: str,
    *,
    system: str,
    controller: str,
    rate_hz: float,
    y_max,
    limit: float,
    fixed_bounds=None,
    zeta_max: float | None = None,
) -> str:
    """Text of ``hsmc_controller.h``.

    ``precision``: ``hsmc_real``'s type (``"float"`` for ``--fixed``, whose
    ``fixed_bounds``, :class:`hsmc.codegen.qformat.FixedBounds`, the header states);
    ``limit``: the clamp ``|u| <= limit`` (inf: none).
    """
    fixed = fixed_bounds is not None
    lit = lambda v: literal(v, precision)  # noqa: E731
    period = 1.0 / rate_hz
    ctype = "float" if precision == "float" else "double"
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
        b = fixed_bounds
        zeta_text = (
            f"({b.zeta_num:.3g} + {b.zeta_den:.3g} |zeta|) / |alpha g2/g1 + 1|"
            + (
                f" + 1.8e-7 |zeta| + 2^-{b.zeta_f}"
                if b.zeta_units == 1.0  # the float division's
                else f" + {b.zeta_rel:.2g} |zeta| + {b.zeta_units:g} x 2^-{b.zeta_f}"
                " (the reciprocal table's where |den| is at least its threshold)"
            )
            if b.zeta_num
            else f"{b.zeta:.3g}"
        )
        bands = ", ".join(
            f"{v:.3g} = {n} x 2^-{f}"
            for v, (n, f) in zip(b.dead_band, b.dead_band_units, strict=True)
        )
        switch_text = (
            f"sgn is 0 for |argument| <= {bands} (its error bound rounded up to a unit)"
            if bands
            else "sat: no dead band (1-Lipschitz: its error is its argument's over eps)"
        )
        if b.windup is not None:
            switch_text += (
                f";\n * the anti-windup's corrected zeta within {b.windup:.3g} over the box"
            )
        fixed_text = f"""
/* --fixed: zeta [x1's unit/s^2] beyond +-HSMC_ZETA_MAX returns HSMC_FIXED_RANGE; error
 * bounds against exact arithmetic on the same inputs (docs/hardware.md, "Fixed point"):
 * |u - exact| <= {b.u0:.3g} + {b.u_per_zeta:.3g} |zeta error| ({b.u:.3g} over the whole box),
 * |zeta error| <= {zeta_text},
 * {switch_text};
 * each output then rounded to float once */
#define HSMC_ZETA_MAX {lit(zeta_max)}
"""
    return f"""{stamp}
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

#define HSMC_SYSTEM "{system}"
#define HSMC_CONTROLLER "{controller}"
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
