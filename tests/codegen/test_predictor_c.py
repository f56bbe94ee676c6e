"""The predictor in C (hsmc.codegen.predictor_c), traced from the simulator's own step
(hsmc.sim.closed_loop.model_step): on the host against the Python step, on the simulated
ATmega2560 with its cost, and the board sketch's refusal that names that cost where it does
not fit."""

from __future__ import annotations

import ctypes
import dataclasses
import shutil
import subprocess

import numpy as np
import pytest

from hsmc import control, systems
from hsmc.codegen import avr, board_sketch, predictor_c
from hsmc.sim import compose, disturbance
from hsmc.sim.board import load

PEND = systems.get("pendubot")
H = 1e-3


def _python_step():
    """The simulator's model_step, bound to the pendubot's affine form (plain Python)."""
    k = compose.build(PEND.affine_kernel, *_law_pieces(), disturbance.make(None).kernel, False)
    return lambda x, u: k.module.model_step(*x, u, H, PEND.p)


def _law_pieces():
    spec = control.get("pfl-smc", PEND).spec
    return spec.law, spec.advance


def _states(n, seed):
    rng = np.random.default_rng(seed)
    return rng.uniform(-1, 1, (n, 4)) * [0.5, 2.0, 0.5, 2.0], rng.uniform(-3, 3, n)


def test_the_trace_is_one_rk4_step_of_the_model():
    """Four calls of the affine form (RK4's stages), the first at the state itself."""
    tr = predictor_c.trace(H)
    assert len(tr.calls) == 4 and tr.calls[0] == predictor_c.XP
    for bad in (0.0, -1e-3, float("nan"), "1ms"):
        with pytest.raises(ValueError, match="the step h must be a positive number"):
            predictor_c.trace(bad)


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_host_predictor_is_the_python_step(tmp_path):
    """The C step (float) at 300 seeded states against the Python step (double): within
    float rounding of the state (2e-6 absolute on angles within 0.5 rad, rates within 2
    rad/s), and far from the state held still (the model moves it)."""
    src = "#include <math.h>\n" + predictor_c.predictor_source(PEND, H)
    src += "void pred(float *x, float u) { hsmc_predict_step(x, u); }\n"
    (tmp_path / "p.c").write_text(src)
    lib = tmp_path / "libp.so"
    cmd = ["cc", "-O2", "-fPIC", "-shared", "-std=c99", "-Wall", "-Wextra", "-Werror"]
    subprocess.run([*cmd, "-o", str(lib), str(tmp_path / "p.c"), "-lm"], check=True)
    c = ctypes.CDLL(str(lib))
    c.pred.argtypes = [ctypes.POINTER(ctypes.c_float), ctypes.c_float]
    step = _python_step()
    X, U = _states(300, 0)
    got, want = [], []
    for x, u in zip(X, U, strict=True):
        buf = (ctypes.c_float * 4)(*x)
        c.pred(buf, u)
        got.append(list(buf))
        want.append(step(x, u))
    got, want = np.array(got), np.array(want)
    assert np.max(np.abs(got - want)) < 2e-6
    assert np.max(np.abs(want - X)) > 1e-3  # the step moved the state


missing = avr.available()


@pytest.mark.skipif(missing is not None, reason=str(missing))
def test_chip_predictor_is_the_python_step_and_does_not_fit_the_period(tmp_path):
    """On the simulated ATmega2560, 40 seeded states: the step within float rounding of
    Python's; it takes more than 4 periods of 1 ms (about 67,000 cycles: 16 float sines
    and cosines and 4 divisions): the board sketch refuses predictor = true at 1 kHz naming
    that cost, and carries it at 200 Hz, where it fits."""
    X, U = _states(40, 1)
    cycles, got = predictor_c.run_predictor(predictor_c.predictor_source(PEND, H), X, U,
                                            tmp_path)  # fmt: skip
    step = _python_step()
    want = np.array([step(x, u) for x, u in zip(X, U, strict=True)])
    assert np.max(np.abs(got - want)) < 2e-6
    print(f"predictor step on the ATmega2560: {cycles.min()}-{cycles.max()} cycles")
    assert 4 * avr.F_CPU // 1000 < cycles.min() and cycles.max() < 5 * avr.F_CPU // 1000
    rec = dataclasses.replace(load("pendubot-2048"), predictor=True)
    with pytest.raises(
        ValueError, match=r"takes [0-9,]+ cycles = 4\.\d\d ms .* 4\.\d\d times .* overrun"
    ) as e:
        board_sketch.settings(rec, PEND, control.get("pfl-smc", PEND))
    n = int(str(e.value).split(" takes ")[1].split(" cycles")[0].replace(",", ""))
    assert abs(n - cycles.max()) < 0.02 * cycles.max()
    # at 200 Hz the step fits the 5 ms period: the sketch carries it, with its measured cost
    slow = dataclasses.replace(rec, rate_hz=200.0, delay_s=0.005)
    bs = board_sketch.settings(slow, PEND, control.get("pfl-smc", PEND))
    assert "static void hsmc_predict_step(float x[4], float u)" in bs.predictor_c
    assert abs(bs.predictor_cycles - cycles.max()) < 0.02 * cycles.max()
