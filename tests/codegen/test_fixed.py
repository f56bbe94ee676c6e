"""``--fixed``: the law in 32-bit fixed point (codegen/fixed.py), against the Python law in
float64, within the error bound the generator derives (not a tolerance picked here), the
sgn dead band included; and no overflow anywhere in the accepted box (the C compiled with
the undefined-behaviour sanitizer, which aborts on a signed overflow or a bad shift)."""

import re
import subprocess

import numpy as np
import pytest

from hsmc import codegen, control, systems
from hsmc.codegen import fixed
from hsmc.codegen.c99 import CODES
from hsmc.control.hierarchical import advance_desired

PEND = systems.get("pendubot")
QUAD = systems.get("quadrotor-stand")
FUR = systems.get("furuta")
U = 2.0**-24  # the float rounding of each output of the Q value
#: The tuned pendubot design (docs/hardware.md): Theorem 1's gains with sat:0.02.
TUNED = {"k": 6.0, "eta": 0.2, "k1": 45.0, "k2": 20.0}


def _build(tmp_path, ctrl, **kw):
    gen = codegen.generate(ctrl, rate_hz=1000.0, precision="fixed", **kw)
    codegen.write(gen, tmp_path, sketch_name="")
    return gen, codegen.CController(codegen.compile_shared(tmp_path), "fixed")


def _den(plant, ctrl, z):
    """zeta's divisor alpha g2/g1 + 1 of the law at state z (the singular guard's value)."""
    _, _, g1, g2 = plant.affine(z[:4])
    return ctrl.gains["alpha"] * g2 / g1 + 1.0


def _states(rng, n, scale):
    """Random (x1..x6) within angles +-scale rad and rates +-5 scale rad/s, as float32."""
    z = rng.uniform(-1, 1, size=(n, 6)) * scale * np.array([1, 5, 1, 5, 1, 5])
    return z.astype(np.float32).astype(float)


@pytest.mark.parametrize(
    "plant,name",
    [
        (PEND, "pfl-smc"),
        (PEND, "smc-smc"),
        (QUAD, "pfl-smc"),
        (QUAD, "smc-smc"),
        (FUR, "pfl-smc"),
        (FUR, "smc-smc"),
    ],
)
def test_fixed_within_its_derived_bound_of_the_python_law(tmp_path, plant, name):
    ctrl = control.get(name, plant)
    gen, c = _build(tmp_path, ctrl)
    b = gen.fixed_bounds
    rng = np.random.default_rng(3)
    ratio, n_ok = 0.0, 0
    for z in np.vstack([_states(rng, 300, s) for s in (0.02, 0.3, 1.5)]):
        py = ctrl(0.0, z)
        u, zeta, s, S, code = c.eval(z[:4], z[4], z[5])
        if code == CODES["HSMC_FIXED_RANGE"]:  # only beyond the fixed range of zeta
            assert py[4] == 0 and abs(py[1]) > fixed.ZETA_MAX * (1 - 1e-3)
            continue
        if code == CODES["HSMC_OUT_OF_RANGE"]:  # only beyond the accepted range (Furuta x1)
            assert max(abs(z[0]), abs(z[4])) > gen.y_max[0]
            continue
        assert code == py[4]
        if code != 0:
            continue
        n_ok += 1
        den = _den(plant, ctrl, z) if b.zeta_num else 1.0
        in_band = abs(S) <= max(b.dead_band)
        assert abs(s - py[2]) <= b.s + U * abs(py[2])
        assert abs(S - py[3]) <= b.S + U * abs(py[3])
        assert abs(zeta - py[1]) <= b.zeta_at(py[1], den) + U * abs(py[1])
        bound = b.u_at(py[1], den, in_band) + U * abs(py[0])
        assert abs(u - py[0]) <= bound, (z, u, py[0], bound)
        ratio = max(ratio, abs(u - py[0]) / bound)
    assert n_ok > 600
    # the bound is a bound, and not a loose one: the worst sample uses a good part of it
    assert 0.01 < ratio <= 1.0
    assert b.u0 <= b.u  # the whole-box bound includes the worst zeta error


def test_sgn_dead_band_is_the_error_bound_of_S(tmp_path):
    """Outside the dead band the fixed sgn is the exact sign (u within the bound); inside it
    the switching term is 0 and u within the in-band bound. States put S at +-1e-8 .. 1e-3
    by choosing x6."""
    ctrl = control.get("pfl-smc", PEND)
    gen, c = _build(tmp_path, ctrl)
    b = gen.fixed_bounds
    (band,) = b.dead_band
    assert 1e-8 < band < 1e-5  # a few units of S's format (Q23 for the accepted box)
    g = ctrl.gains
    rng = np.random.default_rng(5)
    seen = {True: 0, False: 0}
    for delta in [1e-8, -1e-8, 5e-7, -5e-7, 3e-6, -3e-6, 1e-5, -1e-5, 1e-3, -1e-3]:
        for x in rng.uniform(-0.3, 0.3, size=(20, 5)):
            x3, x4, x5 = x[2], x[3], x[4]
            x6 = -(g["alpha"] * (g["c1"] * x3 + x4) + g["c2"] * x5) + delta
            z = np.array([x[0], x[1], x3, x4, x5, x6], np.float32).astype(float)
            py = ctrl(0.0, z)
            u, zeta, s, S, code = c.eval(z[:4], z[4], z[5])
            assert code == py[4] == 0
            outside = abs(py[3]) > band + b.S  # the exact S is beyond the band plus S's error
            if outside:
                assert abs(S) > band
            in_band = abs(S) <= band
            seen[in_band] += 1
            bound = b.u_at(py[1], _den(PEND, ctrl, z), in_band) + U * abs(py[0])
            assert abs(u - py[0]) <= bound
            if in_band:  # the switching term is really off: u differs by the jump
                assert abs(u - py[0]) > b.u_at(py[1], _den(PEND, ctrl, z)) + U * abs(py[0])
    assert seen[True] > 10 and seen[False] > 10


def test_fixed_step_update_within_its_bound(tmp_path):
    """hsmc_step's (x5, x6) update against the exact double integrator with the same zeta."""
    ctrl = control.get("pfl-smc", PEND)
    gen, c = _build(tmp_path, ctrl)
    b = gen.fixed_bounds
    rng = np.random.default_rng(11)
    for z in _states(rng, 100, 0.3):
        c.init(z[:4])
        c.state.x5, c.state.x6 = z[4], z[5]
        x5, x6 = c.internal
        u, code = c.step(z[:4], 1e-3)
        assert code == 0
        zeta = float(c.state.zeta)
        e5, e6 = advance_desired(x5, x6, zeta, 1e-3)
        n5, n6 = c.internal
        # the bound of the update from the computed zeta, then one float rounding
        assert abs(n5 - e5) <= b.x5 + U * abs(e5) + 1e-6 * U * abs(zeta)
        assert abs(n6 - e6) <= b.x6 + U * abs(e6) + 1e-3 * U * abs(zeta)


HARNESS = r"""
#include <stdio.h>
#include <stdlib.h>
#include "hsmc_controller.h"
/* argv: 6 numbers (x1..x6); prints the code and out[0..3] */
int main(int argc, char **argv)
{
    hsmc_real y[4], out[4];
    int i, code;
    if (argc != 7) return 2;
    for (i = 0; i < 4; i++) y[i] = (hsmc_real)atof(argv[i + 1]);
    code = hsmc_eval(y, (hsmc_real)atof(argv[5]), (hsmc_real)atof(argv[6]), out);
    printf("%d %.9g %.9g %.9g %.9g\n", code, out[0], out[1], out[2], out[3]);
    return 0;
}
"""


@pytest.mark.parametrize("plant,name", [(PEND, "pfl-smc"), (FUR, "smc-smc"), (PEND, "tuned")])
def test_box_corners_never_overflow(tmp_path, plant, name):
    """Every corner of the accepted box (each input at +-HSMC_Y_MAX), its faces' centres and
    just beyond it, through the C built with -fsanitize=undefined (a signed overflow or an
    out-of-range shift aborts): finite outputs and a code, never a wrapped value. The Furuta
    box ends where cos x1 = 0.25: its divisor's guard there too. "tuned": the board's
    design, sat:0.02 with the anti-windup at u_max 3 (its correction at every corner)."""
    if name == "tuned":
        ctrl = control.get(
            "pfl-smc", plant, switch="sat:0.02", u_max=3.0, anti_windup=True, **TUNED
        )
    else:
        ctrl = control.get(name, plant)
    gen = codegen.generate(ctrl, rate_hz=1000.0, precision="fixed")
    codegen.write(gen, tmp_path, sketch_name="")
    (tmp_path / "h.c").write_text(HARNESS)
    exe = tmp_path / "h"
    san = ["-fsanitize=undefined", "-fno-sanitize-recover=all"]
    cmd = [codegen.build.compiler(), "-std=c99", "-O1", *san, "-I", str(tmp_path)]
    cmd += [str(tmp_path / "h.c"), str(tmp_path / "hsmc_controller.c"), "-o", str(exe), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True)
    if res.returncode != 0:
        pytest.skip(f"no undefined-behaviour sanitizer here: {res.stderr[-300:]}")
    ym = np.array([*gen.y_max, gen.y_max[0], gen.y_max[1]])
    corners = np.array(np.meshgrid(*[[-1.0, 1.0]] * 6)).reshape(6, -1).T * ym
    faces = np.vstack([np.eye(6) * ym, -np.eye(6) * ym])
    near = corners * np.float32(1 - 2**-23)
    beyond = faces * 1.001
    codes = {}
    for z in np.vstack([corners, near, faces]):
        args = [repr(float(np.float32(v))) for v in z]
        run = subprocess.run([str(exe), *args], capture_output=True, text=True)
        assert run.returncode == 0, run.stderr  # the sanitizer found nothing
        code, *vals = run.stdout.split()
        assert all(np.isfinite(float(v)) for v in vals)
        codes[int(code)] = codes.get(int(code), 0) + 1
        if int(code) == 0:  # within the bound of the law there too
            py = ctrl(0.0, z.astype(np.float32).astype(float))
            assert py[4] == 0
    for z in beyond:
        run = subprocess.run(
            [str(exe), *[repr(float(v)) for v in z]], capture_output=True, text=True
        )
        assert run.returncode == 0 and int(run.stdout.split()[0]) == CODES["HSMC_OUT_OF_RANGE"]
    # the corners are far from the paper's states: most are singular or beyond zeta's range
    assert set(codes) <= {0, 1, 2, CODES["HSMC_FIXED_RANGE"]} and sum(codes.values()) == 140


def test_fixed_clamps_at_u_max(tmp_path):
    """--u-max with --fixed: at the paper's x(0) the law asks for about 3 N m; the C gives
    exactly +-u_max with the law's sign, and the unclamped value elsewhere."""
    ctrl = control.get("pfl-smc", PEND)
    gen, c = _build(tmp_path, ctrl, u_max=1.0)
    x0 = np.array(control.paper_x0("pendubot"), np.float32).astype(float)
    z = np.array([*x0, x0[0], x0[1]])
    py = ctrl(0.0, z)
    u, zeta, _, _, code = c.eval(x0, x0[0], x0[1])
    assert code == 0 and abs(py[0]) > 1.0 and u == np.float32(np.sign(py[0]) * 1.0)
    b = gen.fixed_bounds
    assert abs(zeta - py[1]) <= b.zeta_at(py[1], _den(PEND, ctrl, z)) + U * abs(py[1])
    small = np.array([0.01, 0.0, -0.01, 0.0, 0.01, 0.0], np.float32).astype(float)
    py = ctrl(0.0, small)
    u, *_ = c.eval(small[:4], small[4], small[5])
    in_band = abs(py[3]) <= max(b.dead_band) + b.S
    bound = b.u_at(py[1], _den(PEND, ctrl, small), in_band) + U * abs(py[0])
    assert abs(py[0]) < 1.0 and abs(u - py[0]) <= bound


def test_fixed_refuses_what_it_cannot_bound():
    with pytest.raises(ValueError, match="sgn and sat.*--float"):
        codegen.generate(control.get("pfl-smc", PEND, switch="tanh:0.05"), precision="fixed")
    with pytest.raises(ValueError, match="divides by cos x1"):  # beyond where cos x1 >= 0.25
        codegen.generate(control.get("smc-smc", FUR), precision="fixed", y_max=(1.5, 50, 6, 50))
    with pytest.raises(ValueError, match="sine tables"):
        codegen.generate(control.get("pfl-smc", PEND), precision="fixed", y_max=(20, 50, 20, 50))
    with pytest.raises(ValueError, match="zeta_max"):
        codegen.generate(control.get("pfl-smc", PEND), precision="float", zeta_max=10.0)


def test_furuta_fixed_accepts_x1_where_its_cos_divisor_is_at_least_a_quarter(tmp_path):
    """The Furuta model's g1 and zeta divide by cos x1: --fixed accepts |x1| <= acos(0.25)
    (75.5 deg) and says HSMC_OUT_OF_RANGE beyond, where --float computes."""
    ctrl = control.get("smc-smc", FUR)
    gen, c = _build(tmp_path, ctrl)
    lim = np.arccos(0.25)
    assert gen.y_max[0] == pytest.approx(lim) and gen.y_max[2] == pytest.approx(2 * np.pi)
    inside = np.float32(lim * 0.999)
    assert c.eval([inside, 0, 0, 0], inside, 0)[4] == CODES["HSMC_OK"]
    assert c.eval([lim * 1.001, 0, 0, 0], 0, 0)[4] == CODES["HSMC_OUT_OF_RANGE"]
    ok = codegen.generate(ctrl, precision="fixed", y_max=(1.0, 50, 6, 50))
    assert ok.y_max[0] == 1.0  # a smaller range is the user's choice


def test_sil_fixed_converges_from_the_paper_x0(tmp_path):
    """The closed loop with the fixed-point C around the Python plant (1 kHz, 2 s): every
    sample within the bound of the Python law at the same state, converging."""
    from test_sil import _sil

    ctrl = control.get("pfl-smc", PEND)
    gen, c = _build(tmp_path, ctrl)
    b = gen.fixed_bounds
    X, uc, up, gap, x56 = _sil(
        c, ctrl, PEND, control.paper_x0("pendubot"), t_final=2.0, period=1e-3, internal=True
    )
    assert np.max(np.abs(uc - up)) > 0  # fixed, not the Python law
    for x, (x5, x6), u_c in zip(X, x56, uc, strict=True):
        z = np.array([*x, x5, x6], np.float32).astype(float)  # what the C was given
        py = ctrl(0.0, z)
        in_band = abs(py[3]) <= max(b.dead_band) + b.S
        assert abs(u_c - py[0]) <= b.u_at(py[1], _den(PEND, ctrl, z), in_band) + U * abs(py[0])
    assert np.max(np.abs(X[-1, [0, 2]])) < 1e-3


@pytest.mark.parametrize("name", ["pfl-smc", "smc-smc"])
def test_fixed_sat_within_its_derived_bound(tmp_path, name):
    """sat:0.02 (the tuned designs' boundary layer) in fixed point: S times 1/eps, clamped
    to +-1; no dead band (sat is 1-Lipschitz: its error is its argument's over eps), u and
    zeta within the derived bound of the Python law at 900 states, the bound not loose."""
    ctrl = control.get(name, PEND, switch="sat:0.02", **(TUNED if name == "pfl-smc" else {}))
    gen, c = _build(tmp_path, ctrl)
    b = gen.fixed_bounds
    assert b.dead_band == [] and b.windup is None
    assert "sat, boundary layer 0.02" in gen.files["hsmc_controller.c"]
    rng = np.random.default_rng(11)
    ratio, n_ok, inside = 0.0, 0, 0
    for z in np.vstack([_states(rng, 300, s) for s in (0.002, 0.02, 0.3)]):
        py = ctrl(0.0, z)
        u, zeta, s, S, code = c.eval(z[:4], z[4], z[5])
        assert code == py[4]
        if code != 0:
            continue
        n_ok += 1
        inside += abs(py[3]) < 0.02  # within the boundary layer: sat is linear there
        den = _den(PEND, ctrl, z)
        assert abs(zeta - py[1]) <= b.zeta_at(py[1], den) + U * abs(py[1])
        bound = b.u_at(py[1], den) + U * abs(py[0])
        assert abs(u - py[0]) <= bound, (z, u, py[0], bound)
        ratio = max(ratio, abs(u - py[0]) / bound)
    assert n_ok > 800 and inside > 100
    assert 0.01 < ratio <= 1.0


def test_fixed_anti_windup_within_its_derived_bound(tmp_path):
    """The tuned design as the board runs it: sat:0.02, u_max 3 told to the law (the
    anti-windup zeta + g1 (us - u)) in fixed point. Where the law saturates u is exactly
    +-3 (the float law's too) and zeta within the stated windup bound; elsewhere u and zeta
    within the law's bounds at the state; the no-limit law gives the zeta before the
    correction the bound is stated at."""
    ctrl = control.get("pfl-smc", PEND, switch="sat:0.02", u_max=3.0, anti_windup=True, **TUNED)
    free = control.get("pfl-smc", PEND, switch="sat:0.02", **TUNED)
    gen, c = _build(tmp_path, ctrl, u_max=3.0)
    b = gen.fixed_bounds
    assert b.windup is not None and b.windup >= b.zeta
    assert "anti-windup" in gen.files["hsmc_controller.c"]
    rng = np.random.default_rng(12)
    seen = {True: 0, False: 0}
    for z in np.vstack([_states(rng, 300, s) for s in (0.005, 0.05, 0.3)]):
        py, pf = ctrl(0.0, z), free(0.0, z)
        u, zeta, s, S, code = c.eval(z[:4], z[4], z[5])
        assert code == py[4]
        if code != 0:
            continue
        den = _den(PEND, ctrl, z)
        bound_u = b.u_at(pf[1], den) + U * abs(pf[0])
        assert abs(u - py[0]) <= bound_u, (z, u, py[0])
        sat = abs(pf[0]) > 3.0
        if abs(abs(pf[0]) - 3.0) > bound_u:  # the branch is certain
            seen[sat] += 1
            if sat:
                assert u == py[0] == np.sign(pf[0]) * 3.0
                assert abs(zeta - py[1]) <= b.windup + U * abs(py[1])
            else:
                assert abs(zeta - py[1]) <= b.zeta_at(pf[1], den) + U * abs(py[1])
    assert seen[True] > 100 and seen[False] > 100


def test_the_nominal_periods_constants_are_the_products_integers(tmp_path):
    """The update's constants for the nominal period (its Q value, h^2's product) are what
    the C computes: fixed.mulhi_int against the portable hsmc_mulhi on 3,000 pairs of every
    magnitude and sign, and the generated constant for 1 kHz."""
    import random

    from hsmc.codegen.fxhelpers import MULHI_C

    src = (
        "#include <stdint.h>\n#include <stdio.h>\n"
        + "\n".join(MULHI_C)
        + (
            '\nint main(void) { long a, b; while (scanf("%ld %ld", &a, &b) == 2) '
            'printf("%ld\\n", (long)hsmc_mulhi((int32_t)a, (int32_t)b)); return 0; }\n'
        )
    )
    (tmp_path / "m.c").write_text(src)
    exe = tmp_path / "m"
    subprocess.run([codegen.build.compiler(), "-O2", "-o", str(exe), str(tmp_path / "m.c")],
                   check=True)  # fmt: skip
    rng = random.Random(0)
    pairs = [(274877920, 274877920)]
    for bits in (8, 16, 24, 31):
        pairs += [(rng.randint(-(2**bits), 2**bits - 1), rng.randint(-(2**31), 2**31 - 1))
                  for _ in range(750)]  # fmt: skip
    feed = "\n".join(f"{a} {b}" for a, b in pairs)
    out = subprocess.run([str(exe)], input=feed, capture_output=True, text=True, check=True)
    assert [int(v) for v in out.stdout.split()] == [fixed.mulhi_int(a, b) for a, b in pairs]
    gen = codegen.generate(control.get("pfl-smc", PEND), rate_hz=1000.0, precision="fixed")
    text = gen.files["hsmc_controller.c"]
    assert "0x3A83126FUL ? ((int32_t)274877920L)" in text  # 0.001F 2^38, truncated
    assert f"((int32_t){fixed.mulhi_int(274877920, 274877920)}L) : hsmc_mulhi(v_h, v_h)" in text


def _c_table(source, name):
    """A Q table of the generated C: its integers and format."""
    m = re.search(
        rf"/\* Q(\d+), steps of 2\^-{fixed.RECIP_BITS} from the first entry \*/\n"
        rf"static const int32_t {name}\[(\d+)\] HSMC_FLASH = {{(.*?)}};",
        source,
        re.S,
    )
    vals = [int(t) for t in re.findall(r"-?\d+", m.group(3))]
    assert len(vals) == int(m.group(2))
    return vals, int(m.group(1))


def _pendubot_den_coefficients(ctrl):
    """alpha g2/g1 + 1 = c0 + c1 cos x3, from the plant model at x3 = 0 and pi (checked
    affine in cos x3 at other angles): independent of the generator's sympy."""

    def den(x3):
        _, _, g1, g2 = PEND.affine(np.array([0.0, 0.0, x3, 0.0]))
        return ctrl.gains["alpha"] * g2 / g1 + 1.0

    c0, c1 = (den(0.0) + den(np.pi)) / 2, (den(0.0) - den(np.pi)) / 2
    for x3 in (0.3, 1.0, 2.5):
        assert den(x3) == pytest.approx(c0 + c1 * np.cos(x3), abs=1e-12)
    return c0, c1


def test_pendubot_reciprocal_table_within_its_relative_bound():
    """zeta's divisor of the pendubot (alpha g2/g1 + 1, affine in cos x3) from the table:
    the generated C's integer arithmetic (index, remainder, T + hsmc_mulhi(b, D), emulated
    with :func:`fixed.mulhi_int`) at 400,001 values of cos x3 in Q30, against 1/den from
    the plant model, wherever |den| >= RECIP_DEN_MIN: the relative error within the stated
    ``zeta_rel`` (which adds the cosine's own error, not exercised here), and the bound not
    loose (the remainder term is the worst case near the threshold)."""
    ctrl = control.get("pfl-smc", PEND)
    gen = codegen.generate(ctrl, rate_hz=1000.0, precision="fixed")
    src = gen.files["hsmc_controller.c"]
    assert "hsmc_fx_div(q1_n, v_t1" in src  # the float division below the threshold
    t, fr = _c_table(src, "hsmc_rt_q1")
    d, _ = _c_table(src, "hsmc_rd_q1")
    k_lo = int(re.search(r"rk_q1 - \((-?\d+)\)", src).group(1))
    c0, c1 = _pendubot_den_coefficients(ctrl)
    sh = 30 - fixed.RECIP_BITS
    half = 2 ** (sh - 1)
    worst, signs = 0.0, set()
    for v in np.linspace(-(2**30), 2**30, 400_001).astype(np.int64):
        den = c0 + c1 * v * 2.0**-30
        if abs(den) < fixed.RECIP_DEN_MIN * (1 + 1e-6):
            continue
        a = int(v) + half
        k = a >> sh
        b = ((a & (2**sh - 1)) - half) * 256
        r = (t[k - k_lo] + fixed.mulhi_int(b, d[k - k_lo])) * 2.0**-fr
        signs.add(bool(r * den > 0))  # 1/den or -1/den (zeta over -den) throughout
        worst = max(worst, abs(abs(r * den) - 1.0))
    b = gen.fixed_bounds
    assert len(signs) == 1
    assert worst <= b.zeta_rel
    assert worst > 0.5 * b.zeta_rel
    assert b.zeta_units > 1  # the product's floor, in zeta's units


def test_only_a_divisor_affine_in_one_sine_or_cosine_gets_the_table():
    """The pendubot's laws divide by a table's reciprocal where |den| >= RECIP_DEN_MIN; the
    Furuta (divided by cos x1 too) and stand laws keep the float division and its bound."""
    for plant, name in [(PEND, "pfl-smc"), (PEND, "smc-smc"), (FUR, "pfl-smc"), (QUAD, "pfl-smc")]:
        gen = codegen.generate(control.get(name, plant), rate_hz=1000.0, precision="fixed")
        src, b = gen.files["hsmc_controller.c"], gen.fixed_bounds
        table = "hsmc_rt_q1" in src
        assert table == (plant is PEND), (plant.name, name)
        assert "hsmc_fx_div(" in src
        if table:
            assert 1e-6 < b.zeta_rel < 1e-4
        else:
            assert b.zeta_rel == 3.0001 * 2.0**-24 and b.zeta_units == 1.0


def test_fixed_zeta_within_its_bound_on_both_sides_of_the_table_threshold(tmp_path):
    """States whose x3 puts |den| within [0.04, 0.07] (both branches: the float division
    below 0.05, the table above), the rest random: zeta and u within the stated bounds."""
    ctrl = control.get("pfl-smc", PEND)
    gen, c = _build(tmp_path, ctrl)
    b = gen.fixed_bounds
    c0, c1 = _pendubot_den_coefficients(ctrl)
    rng = np.random.default_rng(17)
    n = {True: 0, False: 0}
    for target in np.concatenate([rng.uniform(0.04, 0.07, 150), -rng.uniform(0.04, 0.07, 150)]):
        x3 = np.arccos((target - c0) / c1) * rng.choice([-1, 1])
        z = _states(rng, 1, 0.3)[0]
        z[2] = float(np.float32(x3))
        py = ctrl(0.0, z)
        u, zeta, s, S, code = c.eval(z[:4], z[4], z[5])
        assert code == py[4] == 0
        den = _den(PEND, ctrl, z)
        n[abs(den) >= fixed.RECIP_DEN_MIN] += 1
        assert abs(zeta - py[1]) <= b.zeta_at(py[1], den) + U * abs(py[1])
        in_band = abs(S) <= max(b.dead_band)
        assert abs(u - py[0]) <= b.u_at(py[1], den, in_band) + U * abs(py[0])
    assert n[True] > 150 and n[False] > 80  # a third of the targets below 0.05
