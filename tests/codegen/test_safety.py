"""Issue 11.2: the generated C never hands a motor NaN, inf or an unbounded value.

A C harness (compiled with the host compiler, -Werror) calls the generated ``hsmc_eval`` and
``hsmc_step`` with NaN, inf, huge values, the singular band and a NaN sample followed by clean
ones, and prints what it got; the test checks every code, every u and the internal state.
"""

import math
import subprocess

import numpy as np
import pytest
import scipy.optimize

from hsmc import codegen, control, systems
from hsmc.codegen.c99 import CODES

PEND = systems.get("pendubot")

HARNESS = r"""
#include <float.h>
#include <math.h>
#include <stdio.h>
#include <string.h>
#include "hsmc_controller.h"

static void show(const char *what, int code, hsmc_real u, const hsmc_state *st)
{
    printf("%s %d %.17g %.17g %.17g\n", what, code, (double)u, (double)st->x5, (double)st->x6);
}

int main(int argc, char **argv)
{
    hsmc_state st;
    hsmc_real y[4], u;
    double v[5];
    int i, code;
    (void)argc;
    /* argv: x3 of the singular band */
    const hsmc_real x3s = (hsmc_real)atof_(argv[1]);
    const hsmc_real clean[4] = {0.4, 0.2, -0.55, 0.2};
    const hsmc_real big = sizeof(hsmc_real) == sizeof(double) ? (hsmc_real)DBL_MAX : FLT_MAX;
    const hsmc_real bad[] = {NAN, INFINITY, -INFINITY, big, 1e30};
    hsmc_init(&st, clean);
    for (i = 0; i < 4; i++) {
        int j;
        for (j = 0; j < 5; j++) {
            hsmc_state before;
            memcpy(y, clean, sizeof y);
            y[i] = bad[j];
            memcpy(&before, &st, sizeof st);
            code = hsmc_step(&st, y, HSMC_PERIOD_S, &u);
            printf("bad %d %d %d %.17g %d\n", i, j, code, (double)u,
                   memcmp(&before, &st, sizeof st) == 0);
        }
    }
    /* a NaN sample, then clean ones: the state was not touched, the clean ones are OK */
    memcpy(y, clean, sizeof y);
    y[1] = NAN;
    code = hsmc_step(&st, y, HSMC_PERIOD_S, &u);
    show("nan", code, u, &st);
    for (i = 0; i < 3; i++) {
        code = hsmc_step(&st, clean, HSMC_PERIOD_S, &u);
        show("clean", code, u, &st);
    }
    /* steps h: none of these is a period */
    v[0] = 0.0; v[1] = -HSMC_PERIOD_S; v[2] = NAN; v[3] = 1e300 > FLT_MAX ? INFINITY : 1e300;
    v[4] = 10 * HSMC_PERIOD_S;
    for (i = 0; i < 5; i++) {
        code = hsmc_step(&st, clean, (hsmc_real)v[i], &u);
        show("h", code, u, &st);
    }
    /* the singular band */
    y[0] = 0.1; y[1] = 0.0; y[2] = x3s; y[3] = 0.0;
    hsmc_init(&st, y);
    code = hsmc_step(&st, y, HSMC_PERIOD_S, &u);
    show("singular", code, u, &st);
    /* an internal state pushed out of range from outside (x5 = NaN) */
    st.x5 = NAN;
    code = hsmc_step(&st, clean, HSMC_PERIOD_S, &u);
    show("x5nan", code, u, &st);
    /* near the singular band, where |u| is large: clamped to HSMC_U_MAX */
    y[2] = x3s + (hsmc_real)atof_(argv[2]);
    hsmc_init(&st, y);
    code = hsmc_step(&st, y, HSMC_PERIOD_S, &u);
    show("near", code, u, &st);
    return 0;
}
"""


def _run(tmp_path, precision, u_max=None):
    ctrl = control.get("pfl-smc", PEND)
    gen = codegen.generate(ctrl, rate_hz=1000.0, precision=precision, u_max=u_max)
    codegen.write(gen, tmp_path, sketch_name="")
    src = tmp_path / "harness.c"
    src.write_text("#include <stdlib.h>\n#define atof_ atof\n" + HARNESS)
    exe = tmp_path / "harness"
    cmd = [
        codegen.build.compiler(),
        "-std=c99",
        "-Wall",
        "-Wextra",
        "-Werror",
        "-I",
        str(tmp_path),
        str(src),
        str(tmp_path / "hsmc_controller.c"),
        "-o",
        str(exe),
        "-lm",
    ]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    # the singular band of the pendubot design: alpha g2/g1 + 1 = 0
    alpha = ctrl.gains["alpha"]

    def den(x3):
        _, _, g1, g2 = PEND.affine([0.0, 0.0, x3, 0.0])
        return alpha * g2 / g1 + 1.0

    x3s = scipy.optimize.brentq(den, 0.5, 1.0, xtol=1e-15)
    slope = (den(x3s + 1e-6) - den(x3s - 1e-6)) / 2e-6
    near = 1.5e-3 / abs(slope)  # just outside the tolerance 1e-3
    out = subprocess.run(
        [str(exe), repr(x3s), repr(near)], check=True, capture_output=True, text=True
    ).stdout
    return ctrl, [ln.split() for ln in out.splitlines()], near, x3s, gen


@pytest.mark.parametrize("precision", ["double", "float", "fixed"])
def test_bad_inputs_give_a_code_u_zero_and_leave_the_state(tmp_path, precision):
    ctrl, rows, near, x3s, gen = _run(tmp_path, precision, u_max=5.0)
    bad = [r for r in rows if r[0] == "bad"]
    assert len(bad) == 20
    for _, i, j, code, u, unchanged in bad:
        # NaN, +-inf: not finite; 1e30 or FLT_MAX: out of range
        expect = CODES["HSMC_BAD_INPUT"] if int(j) < 3 else CODES["HSMC_OUT_OF_RANGE"]
        assert int(code) == expect, (i, j, code)
        assert float(u) == 0.0 and unchanged == "1"
    by = {}
    for r in rows:
        by.setdefault(r[0], []).append(r[1:])
    (nan,) = by["nan"]
    assert int(nan[0]) == CODES["HSMC_BAD_INPUT"] and float(nan[1]) == 0.0
    # the clean samples after it: OK, finite u equal to the Python law's, state advancing
    x5, x6 = 0.4, 0.2  # hsmc_init at the clean state; the NaN sample did not advance it
    e5 = e6 = 0.0  # fixed: the internal state's error bound, step by step
    for code, u, n5, n6 in by["clean"]:
        assert int(code) == 0
        ref = ctrl(0.0, [0.4, 0.2, -0.55, 0.2, x5, x6])
        tol = {"double": 1e-9, "float": 1e-5}.get(precision)
        if precision == "fixed":  # its derived bound at this state (docs/hardware.md)
            tol = gen.fixed_bounds.u_at(ref[1], 1.0 / _inv_den(ctrl, -0.55)) + 1e-6
        assert float(u) == pytest.approx(ref[0], rel=tol, abs=tol)
        x5, x6 = x5 + 1e-3 * x6 + 0.5e-6 * ref[1], x6 + 1e-3 * ref[1]
        if precision == "fixed":
            ez = gen.fixed_bounds.zeta_at(ref[1], 1.0 / _inv_den(ctrl, -0.55))
            d5, d6 = gen.fixed_bounds.update_at(ez, 1e-3)
            # the update's own bound, the earlier errors carried, one float rounding each
            e5, e6 = e5 + 1e-3 * e6 + d5 + 2**-24 * abs(x5), e6 + d6 + 2**-24 * abs(x6)
            assert abs(float(n5) - x5) <= e5 and abs(float(n6) - x6) <= e6
            continue
        assert float(n5) == pytest.approx(x5, rel=1e-6) and float(n6) == pytest.approx(x6, rel=1e-5)
    before = by["clean"][-1][2:]
    for code, u, n5, n6 in by["h"]:
        assert int(code) == CODES["HSMC_BAD_STEP"] and float(u) == 0.0
        assert [n5, n6] == before
    (sing,) = by["singular"]
    assert int(sing[0]) == CODES["HSMC_SINGULAR_DEN"] and float(sing[1]) == 0.0
    assert float(sing[2]) == pytest.approx(0.1) and float(sing[3]) == 0.0  # not advanced
    (x5nan,) = by["x5nan"]
    assert int(x5nan[0]) == CODES["HSMC_BAD_INPUT"] and float(x5nan[1]) == 0.0
    # just outside the band the law asks for a large torque; the C clamps it at u_max = 5
    (nr,) = by["near"]
    raw, zeta = ctrl(0.0, [0.1, 0.0, x3s + near, 0.0, 0.1, 0.0])[:2]
    if precision == "fixed":  # zeta = 2.4e4 rad/s^2 is beyond the fixed range: a safe stop
        assert abs(zeta) > codegen.fixed.ZETA_MAX
        assert int(nr[0]) == CODES["HSMC_FIXED_RANGE"] and float(nr[1]) == 0.0
        return
    assert int(nr[0]) == 0
    assert abs(raw) > 50  # what the law alone would send
    assert abs(float(nr[1])) == pytest.approx(5.0) and math.copysign(1, float(nr[1])) == np.sign(
        raw
    )


def _inv_den(ctrl, x3):
    """1 / (alpha g2/g1 + 1) of the pendubot design at (0, 0, x3, 0)."""
    _, _, g1, g2 = PEND.affine([0.0, 0.0, x3, 0.0])
    return 1.0 / (ctrl.gains["alpha"] * g2 / g1 + 1.0)


def test_without_u_max_the_large_torque_is_finite_and_unclamped(tmp_path):
    ctrl, rows, near, x3s, _ = _run(tmp_path, "double")
    (nr,) = [r[1:] for r in rows if r[0] == "near"]
    raw = ctrl(0.0, [0.1, 0.0, x3s + near, 0.0, 0.1, 0.0])[0]
    assert float(nr[1]) == pytest.approx(raw, rel=1e-9)


def test_generate_rejects_bad_limits():
    ctrl = control.get("pfl-smc", PEND)
    for kw, word in [({"u_max": 0.0}, "u_max"), ({"u_max": math.nan}, "u_max")]:
        with pytest.raises(ValueError, match=word):
            codegen.generate(ctrl, **kw)
    with pytest.raises(ValueError, match="y_max"):
        codegen.generate(ctrl, y_max=(1.0, 2.0, -1.0, 1.0))
