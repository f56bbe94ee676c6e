"""The estimators in C (hsmc.codegen.estimators_c), traced from the simulator's own
hsmc.sim.estimators.estimate, against that Python function: on the simulated ATmega2560
(simavr) at 3,000 samples of encoder-like angles each, and as text (what is traced)."""

from __future__ import annotations

import math
import re

import numpy as np
import pytest

from hsmc import systems
from hsmc.codegen import avr
from hsmc.codegen.estimators_avr import CHECKED, encoder_signal, python_estimates, run_estimator
from hsmc.codegen.estimators_c import estimator_source, trace
from hsmc.sim.estimators import Estimator

PEND = systems.get("pendubot")
H = 1e-3
COUNT = 2 * math.pi / 2048
WRAPS = (2 * math.pi, 2 * math.pi)
ESTIMATORS = list(CHECKED)
N = 3000


def _signal(n=N, seed=0):
    return encoder_signal(n, seed, H)


def _reference(est, q, u, model, wraps=WRAPS):
    return python_estimates(est, q, u, H, model, (COUNT, COUNT), wraps)


def _model():
    from hsmc import control

    return control.get("pfl-smc", PEND).model


def test_the_c_is_the_traced_python_function():
    """The filter's C carries the simulator's coefficients (scipy.signal.butter's), the
    measured estimator is refused with what is accepted, the stand-ins appear only where
    the Python branches."""
    from scipy.signal import butter

    b, a = butter(2, 60.0, fs=1 / H)
    src = estimator_source(Estimator("filtered", order=2, cutoff_hz=60.0), H)
    lits = [float(v) for v in re.findall(r"(\d+\.\d+(?:e-?\d+)?)F", src)]
    for v in (b[0], 2 * b[0], -a[1], a[2]):
        assert min(abs(abs(v) - w) for w in lits) <= 1e-15 * abs(v), v
    assert "hsmc_sgn" not in src and "hsmc_estimate" in src
    lev = estimator_source(Estimator("levant", order=2, L=300.0), H)
    assert all(f in lev for f in ("hsmc_sgn(", "hsmc_spow_1_2(", "hsmc_spow_2_3("))
    with pytest.raises(ValueError, match="measured.*choose difference"):
        trace(Estimator("measured"), H)
    with pytest.raises(ValueError, match="sample time h"):
        trace(Estimator("difference"), -1.0)


missing = avr.available()


@pytest.mark.skipif(missing is not None, reason=str(missing))
@pytest.mark.parametrize("est", ESTIMATORS, ids=lambda e: f"{e.kind}-{e.order}")
def test_estimator_on_the_chip_equals_the_python_one(est, tmp_path):
    """3,000 samples on the simulated ATmega2560 against hsmc.sim.estimators.estimate (double)
    on the same float32 inputs: the angles exactly where the estimator passes them on, every
    output within float rounding of its scale (2e-5 of the output's largest value: float's
    1.2e-7 over the recursion's few hundred roundings; at least 2e-6 absolute)."""
    model = _model()
    q, u = _signal()
    src = estimator_source(est, H, model, (COUNT, COUNT), WRAPS)
    cycles, y = run_estimator(src, q, u, tmp_path)
    ref = _reference(est, q, u, model)
    assert y.shape == (N, 4) and np.all(np.isfinite(y))
    if est.code != 4:  # the observers filter the angles too
        assert np.array_equal(y[:, [0, 2]], np.float32(ref[:, [0, 2]]))
    scale = np.abs(ref).max(axis=0)
    err = np.abs(y - ref).max(axis=0)
    assert np.all(err <= np.maximum(2e-5 * scale, 2e-6)), (err, scale)
    # a real estimate: the rates move (not all zero), as the Python's do
    assert np.abs(y[:, 1]).max() > 0.1
    print(f"{est.describe()}: max |C - Python| {err}, cycles {cycles.min()}-{cycles.max()}")


def _host_run(src, q, u, tmp_path):
    """The estimator C on the host (the portable hsmc_mulhi: the chip's integers) under the
    strict flags; its float32 outputs at each sample."""
    import subprocess

    from hsmc.codegen.build import STRICT_FLAGS, compiler

    main = tmp_path / "host.c"
    main.write_text(
        "#include <math.h>\n#include <stdint.h>\n#include <stdio.h>\ntypedef float hsmc_real;\n"
        + src
        + "int main(void)\n{\n    float q[2], u;\n    hsmc_real y[4];\n"
        '    while (scanf("%f %f %f", &q[0], &u, &q[1]) == 3) {\n'
        "        hsmc_estimate(q, u, y);\n"
        '        printf("%.9g %.9g %.9g %.9g\\n", y[0], y[1], y[2], y[3]);\n    }\n'
        "    return 0;\n}\n"
    )
    exe = tmp_path / "host"
    flags = [f for f in STRICT_FLAGS if f not in ("-fPIC", "-shared")]
    flags += ["-fsanitize=undefined", "-fno-sanitize-recover=all"]  # no signed overflow
    res = subprocess.run([compiler(), *flags, "-o", str(exe), str(main), "-lm"],
                         capture_output=True, text=True, check=False)  # fmt: skip
    assert res.returncode == 0 and not res.stderr.strip(), res.stderr
    feed = "\n".join(
        f"{a:.9g} {b:.9g} {c:.9g}" for a, b, c in zip(q[:, 0], u, q[:, 1], strict=True)
    )
    out = subprocess.run([str(exe)], input=feed + "\n", capture_output=True, text=True, check=True)
    return np.array([[float(v) for v in ln.split()] for ln in out.stdout.splitlines()], np.float32)


@pytest.mark.parametrize("est", ESTIMATORS, ids=lambda e: f"{e.kind}-{e.order}")
def test_estimator_c_compiles_warning_free_and_runs_on_the_host(est, tmp_path):
    """Each estimator's C under the library's strict flags (-Werror), as C99, run on the host
    (float) over 500 samples: the Python function's outputs within float rounding."""
    model = _model()
    q, u = _signal(500)
    src = estimator_source(est, H, model, (COUNT, COUNT), WRAPS)
    y = _host_run(src, q, u, tmp_path)
    ref = _reference(est, q, u, model)
    scale = np.abs(ref).max(axis=0)
    assert y.shape == (500, 4)
    assert np.all(np.abs(y - ref).max(axis=0) <= np.maximum(2e-5 * scale, 2e-6))


# -- --fixed: the linear estimators in 32-bit fixed point, within their derived bound ------
FIXED = [e for e in ESTIMATORS if e.kind != "levant"]
NO_WRAP = (0.0, 0.0)  # the fixed observers run about the upright at 0 (no 2 pi offset)
U_MAX = 3.0


def _python(est, q, u, model, wraps=NO_WRAP):
    return _reference(est, q, u, model, wraps)


@pytest.mark.skipif(missing is not None, reason=str(missing))
@pytest.mark.parametrize("est", FIXED, ids=lambda e: f"{e.kind}-{e.order}")
def test_fixed_estimator_on_the_chip_within_its_bound(est, tmp_path):
    """--fixed: 3,000 samples on the simulated ATmega2560 against the Python estimator
    (double) on the same float32 inputs: every output within the bound the generator
    derives (FixedEstimator.at), the angles passed on exactly; the host's portable C gives
    the chip's outputs bit for bit (with the undefined-behaviour sanitizer: no overflow)."""
    from hsmc.codegen.estimators_c import fixed_estimator

    model = _model()
    q, u = _signal()
    fx = fixed_estimator(est, H, model, (COUNT, COUNT), NO_WRAP, u_max=U_MAX)
    cycles, y = run_estimator(fx.source, q, u, tmp_path)
    ref = _python(est, q, u, model)
    assert y.shape == (N, 4) and np.all(np.isfinite(y))
    if est.code != 4:
        assert np.array_equal(y[:, [0, 2]], np.float32(ref[:, [0, 2]]))
    err = np.abs(y - ref)
    bound = fx.at(y)
    assert np.all(err <= bound), (err.max(axis=0), fx.err)
    # a real fixed-point estimate (not float's rounding) and a bound that is not vacuous:
    # the worst sample uses a part of it, and it is far below a count over a period (3 rad/s)
    rates = [1, 3]
    assert np.all(err[:, rates].max(axis=0) > 1e-6)
    assert np.all(err[:, rates].max(axis=0) / np.asarray(fx.err)[rates] > 0.01)
    assert max(fx.err) < (0.5 if est.code == 4 else 5e-3)
    assert np.abs(y[:, 1]).max() > 0.1
    assert np.array_equal(_host_run(fx.source, q, u, tmp_path), y)
    print(f"{est.describe()}: max |C - Python| {err.max(axis=0)}, bound {fx.err}, "
          f"cycles {cycles[1:].min()}-{cycles.max()}")  # fmt: skip


def test_fixed_estimator_refuses_what_it_cannot_bound():
    """Levant's differentiator and an observer with a revolute wrap are refused under
    --fixed, naming --float; an observer needs the input's range."""
    from hsmc.codegen.estimators_c import fixed_estimator

    model = _model()
    with pytest.raises(ValueError, match="Levant.*Lipschitz.*--float"):
        fixed_estimator(Estimator("levant", order=1, L=50.0), H)
    with pytest.raises(ValueError, match="nearest-upright offset.*--float"):
        fixed_estimator(Estimator("kalman"), H, model, (COUNT, COUNT), WRAPS, u_max=U_MAX)
    with pytest.raises(ValueError, match="u_max.*got None"):
        fixed_estimator(Estimator("kalman"), H, model, (COUNT, COUNT), NO_WRAP)
    with pytest.raises(ValueError, match="q_max"):
        fixed_estimator(Estimator("difference"), H, q_max=(1.0, -1.0))


def test_fixed_estimator_outside_its_inputs_is_nan_and_restarts(tmp_path):
    """An angle beyond q_max (or NaN) gives NaN outputs (the law then returns
    HSMC_BAD_INPUT, not a clipped value) and the estimator starts again: the next sample is
    a first sample (rates 0), as the Python estimator's k = 0."""
    from hsmc.codegen.estimators_c import fixed_estimator

    est = Estimator("filtered", order=2, cutoff_hz=60.0)
    fx = fixed_estimator(est, H, q_max=(1.0, 1.0))
    q = np.array([[0.1, 0.2], [0.11, 0.19], [1.5, 0.0], [0.3, 0.4], [0.31, 0.41], [np.nan, 0]])
    y = _host_run(fx.source, q, np.zeros(len(q)), tmp_path)
    assert np.all(np.isnan(y[2])) and np.all(np.isnan(y[5]))
    ref = _python(est, q[3:5], np.zeros(2), None)
    assert np.array_equal(y[3], np.float32(ref[0]))  # restarted: rates 0
    assert np.all(np.abs(y[4] - ref[1]) <= fx.at(y[4:5])[0])


def test_fixed_law_with_the_fixed_estimator_within_the_carried_bound(tmp_path):
    """The estimator's bound carried into the law's (generate(..., input_err=)): the fixed
    law at the fixed estimator's outputs (both C on the host, the chip's integers) against
    the Python law at the Python estimator's outputs, within the stated u bound, at 2,000
    samples with x5, x6 near x1, x2; and the bound is wider than the law's alone."""
    from hsmc import codegen, control
    from hsmc.codegen.c99 import CODES
    from hsmc.codegen.estimators_c import fixed_estimator

    ctrl = control.get("pfl-smc", PEND)
    est = Estimator("filtered", order=2, cutoff_hz=60.0)
    fx = fixed_estimator(est, H, ctrl.model, (COUNT, COUNT))
    q, u = _signal(2000, seed=4)
    y = _host_run(fx.source, q, u, tmp_path).astype(float)
    ref = _python(est, q, u, ctrl.model)
    alone = codegen.generate(ctrl, rate_hz=1000.0, precision="fixed")
    gen = codegen.generate(
        ctrl, rate_hz=1000.0, precision="fixed", input_err=fx.law_input_err(alone.y_max)
    )
    assert gen.fixed_bounds.u > alone.fixed_bounds.u
    codegen.write(gen, tmp_path / "law", sketch_name="")
    c = codegen.CController(codegen.compile_shared(tmp_path / "law"), "fixed")
    b = gen.fixed_bounds
    rng = np.random.default_rng(7)
    ratio, n_ok = 0.0, 0
    for k in range(1, len(q)):
        x56 = np.float32(ref[k, :2] + rng.uniform(-0.01, 0.01, 2)).astype(float)
        uc, _, _, S, code = c.eval(y[k], x56[0], x56[1])
        py = ctrl(0.0, np.r_[ref[k], x56])
        assert code == py[4] == CODES["HSMC_OK"]
        _, _, g1, g2 = PEND.affine(ref[k])
        den = ctrl.gains["alpha"] * g2 / g1 + 1.0
        bound = b.u_at(py[1], den, abs(S) <= max(b.dead_band)) + 2.0**-24 * abs(py[0])
        assert abs(uc - py[0]) <= bound, (k, uc, py[0], bound)
        ratio, n_ok = max(ratio, abs(uc - py[0]) / bound), n_ok + 1
    assert n_ok == len(q) - 1 and ratio > 1e-3


def test_a_fixed_law_sketch_gets_the_fixed_estimator(tmp_path):
    """board_sketch.write: a --fixed law's sketch carries the --fixed estimator (its own
    hsmc_est_mulhi, beside the law's hsmc_mulhi), a --float law's the float one; a board
    whose estimator --fixed cannot bound (Levant) is refused for a --fixed law, naming
    --float, and still written for a --float one. With the Arduino core installed the
    --fixed sketch is built (the two assembly multiplies meet under the link-time
    optimization)."""
    import dataclasses

    from hsmc import codegen, control
    from hsmc.codegen import board_sketch
    from hsmc.sim.board import load

    ctrl = control.get("pfl-smc", PEND)
    bs = board_sketch.settings("pendubot-2048", PEND, ctrl)
    assert bs.estimator_fixed.err[1] > 0 and "hsmc_est_mulhi" in bs.estimator_fixed.source
    fixed = codegen.generate(ctrl, rate_hz=1000.0, precision="fixed", u_max=3.0)
    flt = codegen.generate(ctrl, rate_hz=1000.0, precision="float", u_max=3.0)
    board_sketch.write(fixed, tmp_path / "fx", bs)
    board_sketch.write(flt, tmp_path / "fl", bs)
    ino_fx = (tmp_path / "fx" / "fx.ino").read_text()
    ino_fl = (tmp_path / "fl" / "fl.ino").read_text()
    assert "in\n * --fixed: traced" in ino_fx and "hsmc_est_mulhi" in ino_fx
    assert "hsmc_est_mulhi" not in ino_fl and "hsmc_estimate(q, last_u, y);" in ino_fl
    lev = dataclasses.replace(load("pendubot-2048"), estimator=Estimator("levant", order=1))
    bl = board_sketch.settings(lev, PEND, ctrl)
    with pytest.raises(ValueError, match="Levant.*--float"):
        board_sketch.write(fixed, tmp_path / "lv", bl)
    board_sketch.write(flt, tmp_path / "lf", bl)
    if avr.arduino_available() is None:
        elf = avr.build_sketch(tmp_path / "fx" / "fx.ino", tmp_path / "build")
        assert elf.exists()
