"""Software in the loop: the generated C, compiled with the system's compiler, closes the loop
around the Python plant (the kernel's RK4) and agrees with the Python law at every sample."""

import math
import shutil
import subprocess

import numpy as np
import pytest
import scipy.optimize
import sympy as sp

from hsmc import codegen, control, systems
from hsmc.control.hierarchical import advance_desired
from hsmc.sim import compose
from hsmc.sim import disturbance as disturbances
from hsmc.sim.simulate import simulate

PEND = systems.get("pendubot")
QUAD = systems.get("quadrotor-stand")
FUR = systems.get("furuta")

#: Measured bound on |u_C,float - u_Python| / max(1, |u|) over the full runs below. float has
#: a unit roundoff of 6e-8; the law divides by g1 and by alpha g2/g1 + 1 and multiplies by
#: gains up to 190, which costs about two orders of magnitude.
FLOAT_BOUND = 1e-5


def _compiled(tmp_path, ctrl, precision="double"):
    gen = codegen.generate(ctrl, rate_hz=1000.0, precision=precision)
    codegen.write(gen, tmp_path)
    return codegen.CController(codegen.compile_shared(tmp_path), precision)


def _sil(c_ctrl, py_ctrl, plant, x0, t_final, period, dt=1e-4, dist=None, internal=False):
    """The closed loop with the C controller; returns the trajectory, C's u, Python's u at
    the same states and the gap between the C and the Python internal state."""
    dist = disturbances.make(dist)
    k = compose.build(
        plant.affine_kernel, py_ctrl.spec.law, py_ctrl.spec.advance, dist.kernel, True
    )
    n_sub, n = int(round(period / dt)), int(round(t_final / period))
    x = np.array(x0, float)
    c_ctrl.init(x)
    z5, z6 = x[0], x[1]  # the Python controller's internal state, kept beside C's
    X, Uc, Up, gap = np.empty((n + 1, 4)), np.empty(n + 1), np.empty(n + 1), 0.0
    x56 = np.empty((n + 1, 2))
    for i in range(n + 1):
        x5, x6 = c_ctrl.internal
        x56[i] = x5, x6
        gap = max(gap, abs(x5 - z5), abs(x6 - z6))
        up, zeta, _, _, code_py = py_ctrl(0.0, [*x, x5, x6])
        uc, code = c_ctrl.step(x, period)
        assert code == code_py == 0, f"law code C {code}, Python {code_py} at {x}"
        X[i], Uc[i], Up[i] = x, uc, up
        z5, z6 = advance_desired(x5, x6, zeta, period)
        for j in range(n_sub):
            x = np.array(k.rk4(i * period + j * dt, *x, uc, uc, uc, dt, plant.p, dist.dp))
    return (X, Uc, Up, gap, x56) if internal else (X, Uc, Up, gap)


@pytest.mark.parametrize(
    "plant,name",
    [(PEND, "pfl-smc"), (PEND, "smc-smc"), (FUR, "smc-smc"), (QUAD, "pfl-smc"), (QUAD, "smc-smc")],
)
@pytest.mark.parametrize("precision", ["double", "float"])
def test_generated_c_compiles_warning_free(tmp_path, plant, name, precision):
    """-O2 -Wall -Wextra -std=c99 -pedantic -Werror: compile_shared fails on any message."""
    gen = codegen.generate(control.get(name, plant), precision=precision)
    codegen.write(gen, tmp_path)
    lib = codegen.compile_shared(tmp_path)
    assert lib.stat().st_size > 0
    src = gen.files["hsmc_controller.c"]
    assert "malloc" not in src and "#include <math.h>" in src
    std = ["#include <math.h>", "#include <float.h>"]
    std += ["#include <stdint.h>"] if precision == "float" else []
    includes = [ln for ln in src.splitlines() if ln.startswith("#include")]
    # avr/pgmspace.h only under #ifdef __AVR__ (the float sin table in flash)
    avr = ["#include <avr/pgmspace.h>"] if "hsmc_sin_table" in src else []
    assert includes == [*std, '#include "hsmc_controller.h"', *avr]
    if avr:
        assert "#ifdef __AVR__\n#include <avr/pgmspace.h>" in src
    # float code calls the float functions only
    if precision == "float":
        assert "sin(" not in src.replace("sinf(", "") and "double" not in src
    # one sin/cos per angle at most: no trigonometric call outside hsmc_sincos
    law = src[src.index("static int hsmc_law") :]
    law = law.replace("hsmc_sincos", "").replace("cos_x", "")
    assert "sin(" not in law and "sinf(" not in law and "cos" not in law


def test_sil_pendubot_theorem1_double_agrees_to_1e9_and_converges(tmp_path):
    ctrl = control.get("pfl-smc", PEND)
    X, uc, up, gap = _sil(
        _compiled(tmp_path, ctrl), ctrl, PEND, [0.4, 0.2, -0.55, 0.2], t_final=4.0, period=1e-3
    )
    assert np.max(np.abs(uc - up)) < 1e-9
    assert gap < 1e-9  # the C integrates (x5, x6) as advance_desired does
    assert np.max(np.abs(X[-1])) < 1e-3  # converged
    # and the C-in-the-loop run is the Python sampled-data run
    ref = simulate(PEND, ctrl, [0.4, 0.2, -0.55, 0.2], t_final=4.0, control_period=1e-3)
    assert np.max(np.abs(ref.x[:, :4] - X)) < 1e-7


def test_sil_pendubot_theorem2_under_disturbance_double(tmp_path):
    ctrl = control.get("smc-smc", PEND, switch="sat:0.05")
    X, uc, up, gap = _sil(
        _compiled(tmp_path, ctrl),
        ctrl,
        PEND,
        [0.4, 0.3, -0.65, 0.31],
        t_final=4.0,
        period=1e-3,
        dist="paper-sin",
    )
    assert np.max(np.abs(uc - up)) < 1e-9 and gap < 1e-9
    assert np.max(np.abs(X[-1])) < 1e-2


def test_sil_quadrotor_stand_double_matches_the_offsets(tmp_path):
    """docs/method.md section 5: the stand settles at -0.39 and +0.39 deg (Ixx phi - Iyy theta
    conserved)."""
    ctrl = control.get("pfl-smc", QUAD)
    x0 = [math.radians(10), 0.0, math.radians(10), 0.0]
    X, uc, up, gap = _sil(_compiled(tmp_path, ctrl), ctrl, QUAD, x0, t_final=4.0, period=2e-3)
    assert np.max(np.abs(uc - up)) < 1e-9 and gap < 1e-9
    conserved = QUAD.params["Ixx"] * x0[0] - QUAD.params["Iyy"] * x0[2]
    assert QUAD.params["Ixx"] * X[-1, 0] - QUAD.params["Iyy"] * X[-1, 2] == pytest.approx(
        conserved, abs=1e-9
    )
    assert math.degrees(X[-1, 0]) == pytest.approx(-0.39, abs=0.01)
    assert math.degrees(X[-1, 2]) == pytest.approx(0.39, abs=0.01)


def _sign_unreliable(ctrl, X, x56):
    """Samples where float cannot tell the sign of S: |S| within (SIGN_ULPS + 4) roundoffs of
    M = sum of |terms of S| (the dead band plus S's own float error)."""
    g = ctrl.gains
    a, c1, c2 = g["alpha"], g["c1"], g["c2"]
    x3, x4, x5, x6 = X[:, 2], X[:, 3], x56[:, 0], x56[:, 1]
    S = a * (c1 * x3 + x4) + c2 * x5 + x6
    M = abs(a * c1 * x3) + abs(a * x4) + abs(c2 * x5) + abs(x6)
    return np.abs(S) <= (codegen.c99.SIGN_ULPS + 4) * 2.0**-23 * M


@pytest.mark.parametrize(
    "name,switch,x0",
    [("pfl-smc", "sgn", [0.4, 0.2, -0.55, 0.2]), ("smc-smc", "sat:0.05", [0.4, 0.3, -0.65, 0.31])],
)
def test_sil_float_within_the_stated_bound_and_converges(tmp_path, name, switch, x0):
    """The float bound holds at every sample but those where the sign of S is below float
    resolution: there the C's sgn dead band gives 0 where double gives +-1, and u differs by
    the switching jump (about 0.025 N m for the pendubot, measured). Theorem 2 with sgn on its
    outer s is left out: s sits at zero and its sign is below resolution at many samples."""
    ctrl = control.get(name, PEND, switch=switch)
    X, uc, up, gap, x56 = _sil(
        _compiled(tmp_path, ctrl, "float"), ctrl, PEND, x0, t_final=4.0, period=1e-3, internal=True
    )
    err = np.abs(uc - up) / np.maximum(1.0, np.abs(up))
    outside = err >= FLOAT_BOUND
    if switch == "sgn":
        assert np.all(_sign_unreliable(ctrl, X, x56)[outside])
        assert np.max(np.abs(uc - up)[outside], initial=0.0) < 0.05
        assert outside.sum() < 20  # a handful of samples in 4000
    else:
        assert not outside.any()
    assert np.max(err[~outside]) > 1e-9  # really single precision: double agrees to 1e-12
    assert np.max(np.abs(X[-1])) < 1e-2


@pytest.mark.parametrize("switch", ["sat:0.05", "tanh:0.05", "sgn"])
@pytest.mark.parametrize("name", ["pfl-smc", "smc-smc"])
def test_c_eval_equals_the_law_at_random_states(tmp_path, switch, name):
    ctrl = control.get(name, PEND, switch=switch)
    c = _compiled(tmp_path, ctrl)
    rng = np.random.default_rng(7)
    for z in rng.uniform(-0.5, 0.5, size=(200, 6)):
        py = ctrl(0.0, z)
        cc = c.eval(z[:4], z[4], z[5])
        assert cc[4] == py[4]
        assert np.allclose(cc[:4], py[:4], rtol=1e-12, atol=1e-12)


def test_singular_guard_and_bad_step_match_python(tmp_path):
    """At |x3| = 0.693 the pendubot design's alpha g2/g1 + 1 vanishes (docs/method.md section 5):
    the C returns the Python law's code 2 there and 0 just outside the tolerance."""
    ctrl = control.get("pfl-smc", PEND)
    c = _compiled(tmp_path, ctrl)
    alpha = ctrl.gains["alpha"]

    def den(x3):
        _, _, g1, g2 = PEND.affine([0.0, 0.0, x3, 0.0])
        return alpha * g2 / g1 + 1.0

    x3s = scipy.optimize.brentq(den, 0.5, 1.0, xtol=1e-15)
    assert x3s == pytest.approx(0.693, abs=1e-3)
    slope = (den(x3s + 1e-6) - den(x3s - 1e-6)) / 2e-6
    for x3, expect in [(x3s, 2), (x3s + 0.5e-3 / abs(slope), 2), (x3s + 2e-3 / abs(slope), 0)]:
        y = [0.0, 0.0, x3, 0.0]
        assert c.eval(y, 0.0, 0.0)[4] == ctrl(0.0, [*y, 0.0, 0.0])[4] == expect
    c.init([0.1, 0.0, x3s, 0.0])
    before = c.internal
    assert c.step([0.1, 0.0, x3s, 0.0], 1e-3) == (0.0, 2)
    assert c.internal == before  # not advanced on an error
    for h in (0.0, -1e-3, float("nan"), float("inf")):
        assert c.step([0.1, 0.0, 0.0, 0.0], h) == (0.0, 3)


def test_traced_expressions_are_the_law():
    """The sympy trace, evaluated independently of any C, reproduces the Python law."""
    from hsmc.codegen import trace

    for name in ("pfl-smc", "smc-smc"):
        ctrl = control.get(name, PEND, switch="tanh:0.1")
        law = trace.trace_law(ctrl)
        subs = {law.gain_symbols[k]: v for k, v in ctrl.gains.items()}
        subs[trace.EPS] = 0.1
        expr = law.u.subs(subs).replace(trace.hsmc_switch, lambda a: sp.tanh(a / 0.1))
        f = sp.lambdify([*trace.XS, trace.F1, trace.F2, trace.G1, trace.G2], expr, "math")
        for z in np.random.default_rng(3).uniform(-0.4, 0.4, size=(20, 6)):
            fg = PEND.affine(z[:4])
            assert f(*z, *fg) == pytest.approx(ctrl(0.0, z)[0], rel=1e-12)


@pytest.mark.skipif(shutil.which("g++") is None, reason="needs a C++ compiler for the sketch")
def test_arduino_sketch_compiles_against_a_stub_core(tmp_path):
    """The .ino is C++ for the Arduino core; compile it with a stub Arduino.h (no board)."""
    ctrl = control.get("pfl-smc", PEND)  # the encoder sketch (the stand's needs Wire)
    gen = codegen.generate(ctrl, rate_hz=250.0, precision="float")
    paths = codegen.write(gen, tmp_path / "stand")
    ino = [p for p in paths if p.suffix == ".ino"][0]
    assert ino.name == "stand.ino"
    text = ino.read_text()
    assert "PERIOD_US = 4000UL" in text and "hsmc_step(" in text
    # the safe stop writes duty 0 and nothing else; the loop never prints while running
    assert "writeDuty(0.0F, code); /* safe stop" in text
    running = text[text.index("    now = micros();") :]
    assert "Serial" not in running
    (tmp_path / "Arduino.h").write_text(
        "struct SerialStub { void begin(long) {} void print(const char *) {}\n"
        "  void print(int) {} void println(unsigned) {} };\n"
        "static SerialStub Serial; static unsigned long micros() { return 0; }\n"
        "static unsigned long millis() { return 0; }\n"
        "enum { LOW, HIGH, INPUT_PULLUP, OUTPUT, CHANGE };\n"
        "static void pinMode(int, int) {} static int digitalRead(int) { return 0; }\n"
        "static void digitalWrite(int, int) {} static void analogWrite(int, int) {}\n"
        "static int digitalPinToInterrupt(int p) { return p; }\n"
        "static void attachInterrupt(int, void (*)(), int) {}\n"
        "static void noInterrupts() {} static void interrupts() {}\n"
    )
    main = tmp_path / "main.cpp"
    main.write_text(
        '#include "Arduino.h"\n#include "stand/stand.ino"\n'
        "int main() { setup(); loop(); return 0; }\n"
    )
    obj_c = tmp_path / "c.o"
    subprocess.run(
        [
            codegen.build.compiler(),
            "-c",
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-pedantic",
            "-Werror",
            str(tmp_path / "stand" / "hsmc_controller.c"),
            "-o",
            str(obj_c),
        ],
        check=True,
    )
    res = subprocess.run(
        [
            "g++",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-I",
            str(tmp_path),
            str(main),
            str(obj_c),
            "-o",
            str(tmp_path / "a.out"),
            "-lm",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode == 0, res.stderr


def test_float_sincos_within_float_resolution_of_libm(tmp_path):
    """The float hsmc_sincos (table + angle addition) against double sin/cos: within 1.5e-7
    for |x| <= 1 and within one float ulp of x (4.8e-7 at 2 pi: the reduction's k 2 pi/1024
    is rounded like x itself) over the accepted range |x| <= 2 pi."""
    gen = codegen.generate(control.get("pfl-smc", PEND), precision="float")
    codegen.write(gen, tmp_path, sketch_name="")
    src = tmp_path / "hsmc_controller.c"
    text = src.read_text().replace("static void hsmc_sincos", "void hsmc_sincos")
    src.write_text(text)
    (tmp_path / "h.c").write_text(
        "#include <stdio.h>\n#include <math.h>\n"
        "void hsmc_sincos(float x, float *s, float *c);\n"
        "int main(void) { double e = 0, e1 = 0; int i;\n"
        "  for (i = -200000; i <= 200000; i++) {\n"
        "  float x = (float)(i * 6.283185307179586 / 200000.0), s, c; double d;\n"
        "  hsmc_sincos(x, &s, &c);\n"
        "  d = fabs(s - sin((double)x)); if (d > e) e = d;\n"
        "  d = fmax(d, fabs(c - cos((double)x))); if (d > e) e = d;\n"
        "  if (fabs(x) <= 1 && d > e1) e1 = d; }\n"
        '  printf("%.3e %.3e\\n", e1, e); return 0; }\n'
    )
    exe = tmp_path / "h"
    subprocess.run(
        [codegen.build.compiler(), "-O2", "-o", str(exe), str(tmp_path / "h.c"), str(src), "-lm"],
        check=True,
        capture_output=True,
    )
    e1, e = map(float, subprocess.run([str(exe)], capture_output=True, text=True).stdout.split())
    assert 1e-9 < e1 < 1.5e-7 and e < 4.8e-7


@pytest.mark.parametrize("name", ["pfl-smc", "smc-smc"])
def test_law_limit_anti_windup_and_bound_policy_flow_into_the_c(tmp_path, name):
    """The law's own u_max, anti-windup and bound:DELTA singular policy (the gains vector's
    tail) are traced into the C: equal to the Python law, also where u saturates and across
    the singular set (|x3| = 0.693), where the stop policy would return code 2."""
    ctrl = control.get(name, PEND, u_max=2.5, anti_windup=True, singular_policy="bound:0.05")
    c = _compiled(tmp_path, ctrl)
    rng = np.random.default_rng(11)
    z = rng.uniform(-0.5, 0.5, size=(200, 6))
    z[:50, 2] = rng.uniform(0.66, 0.73, size=50)  # the band of the pendubot's singular set
    saturated = 0
    for row in z:
        py = ctrl(0.0, row)
        cc = c.eval(row[:4], row[4], row[5])
        assert cc[4] == py[4] == 0
        assert np.allclose(cc[:4], py[:4], rtol=1e-9, atol=1e-9)
        saturated += abs(py[0]) == 2.5
    assert saturated > 20  # the limit and the anti-windup branch were exercised
