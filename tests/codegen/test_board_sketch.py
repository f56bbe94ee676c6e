"""The sketch from a board record (hsmc.codegen.board_sketch, ``hsmc codegen --board``) and the
board in the loop on the simulated chip (issue 22's first "must show").

The must-show runs the generated pendubot sketch in simavr with its encoder pins driven from
hsmc's plant at pendubot-2048's resolution, and hsmc's own simulation of the same board,
from a 0.3 rad/s kick at the upright and from 10 seeded states within 0.1 rad (those of
benchmarks/board_pendubot.py): 10-s runs, both angles within 3 counts over the last 2 s,
the two amplitudes within a count of each other. The sketch writes each command at the
tick after its read (the board's one period of delay), which the pins are checked for."""

from __future__ import annotations

import dataclasses
import json
import math
import shutil
import subprocess

import numpy as np
import pytest
from typer.testing import CliRunner

from hsmc import codegen, control, systems
from hsmc.cli import app
from hsmc.codegen import arduino, avr, board_sketch
from hsmc.sim import simulate
from hsmc.sim.board import load
from hsmc.sim.imperfections import Imperfections

PEND = systems.get("pendubot")
BOARD = load("pendubot-2048")
COUNT = 2 * math.pi / 2048
#: Theorem 1 with the gains docs/hardware.md section 1b recommends for pendubot-2048 (sgn,
#: the switch ``--fixed`` generates; benchmarks/board_pendubot.py's ``RECOMMENDED``).
TUNED = {"k": 6.6, "eta": 0.1, "k1": 35.0, "k2": 16.0}
runner = CliRunner()


def _within(n, radius, seed):
    """benchmarks/board_pendubot.py's seeded states within ``radius`` of the upright."""
    rng = np.random.default_rng(seed)
    r, th = radius * np.sqrt(rng.uniform(0, 1, n)), rng.uniform(0, 2 * np.pi, n)
    return [[a, 0.0, c, 0.0] for a, c in zip(r * np.cos(th), r * np.sin(th), strict=True)]


STARTS = [[0.0, 0.3, 0.0, 0.0], *_within(10, 0.1, 0)]


def test_settings_come_from_the_board():
    """Counts (x2 decoding: 1024 lines), full scale, rate and the traced estimator; what the
    sketch cannot carry is refused with the value and what is accepted."""
    ctrl = control.get("pfl-smc", PEND, **TUNED)
    bs = board_sketch.settings("pendubot-2048", PEND, ctrl)
    assert (bs.pins.counts_per_rev, bs.pins.u_full, bs.rate_hz) == (1024, 3.0, 1000.0)
    assert bs.delay_periods == 1  # delay_s = 0.001 at 1 kHz
    gen = codegen.generate(ctrl, rate_hz=bs.rate_hz, precision="fixed", u_max=bs.u_max)
    text = arduino.sketch(gen, "p", bs.pins, estimator=bs.estimator_c, delay_periods=1)
    assert "hsmc_estimate(q, last_u, y);" in text and "(int)(d + 0.5F)" in text
    assert "2048.0F" in text and "U_FULL = 3.0F" in text
    # the tick: the queued command out, then the read; the new command queued
    tick = text.index("sendQueued(queue_head);")
    assert text.index("last_u = sent_u;") < tick < text.index("readSensors(y, dt);", tick)
    assert "#define HSMC_DELAY_PERIODS 1" in text and "queueCommand(queue_head, u);" in text
    plain = arduino.sketch(gen, "p")
    assert "hsmc_estimate" not in plain and "(int)d;" in plain and "sendQueued" not in plain
    for n in (-1, 1.5, 256):
        with pytest.raises(ValueError, match="delay_periods must be an integer in 0..255"):
            arduino.sketch(gen, "p", delay_periods=n)
    bad = {
        "sensor": (
            dict(
                sensor="imu",
                attitude_noise_density=1e-4,
                gyro_noise_density=1e-3,
                bandwidth_hz=100.0,
            ),
            "accepted: 'encoder'",
        ),  # fmt: skip
        "odd": (dict(counts_per_rev=(2047, 2047)), "one even number"),
        "pwm": (dict(pwm_steps=100), "accepted: 255"),
        "no delay": (dict(delay_s=0.0), r"delay_s is 0 s \(accepted: 1 to 255 periods"),
        "u_max": (dict(u_max=None, pwm_steps=None), "actuator.u_max"),
    }
    for kw, msg in bad.values():
        rec = dataclasses.replace(BOARD, **kw)
        with pytest.raises(ValueError, match=msg):
            board_sketch.settings(rec, PEND, ctrl)


def test_codegen_board_cli(tmp_path):
    """``hsmc codegen --board pendubot-2048`` writes the sketch with the board's settings and
    says so; a bad board, or --rate beside it, exits 2 naming it."""
    args = ["codegen", "pendubot", "--board", "pendubot-2048", "--json"]
    args += ["--param", "k=6.6", "--param", "eta=0.1", "--param", "k1=35", "--param", "k2=16"]
    res = runner.invoke(app, [*args, "--out", str(tmp_path / "pendubot")])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout[res.stdout.index("{") :])
    assert out["board"]["counts_per_rev"] == 2048 and out["u_max"] == 3.0
    assert out["board"]["estimator"] == {"kind": "filtered", "order": 2, "cutoff_hz": 75.0}
    ino = (tmp_path / "pendubot" / "pendubot.ino").read_text()
    assert "the filtered estimator (order=2, cutoff_hz=75.0)" in ino
    res = runner.invoke(app, [*args, "--out", str(tmp_path / "b"), "--rate", "500"])
    assert res.exit_code == 2 and "--rate" in res.output
    res = runner.invoke(app, ["codegen", "pendubot", "--out", str(tmp_path / "c"), "--board", "x"])
    assert res.exit_code == 2 and "neither a preset" in res.output


_STUB_ARDUINO = (
    "#include <math.h>\n"  # as the real Arduino.h: NAN, sinf
    "struct SerialStub { void begin(long) {} void print(const char *) {}\n"
    "  void print(int) {} void println(unsigned) {} };\n"
    "static SerialStub Serial; inline unsigned long micros() { return 0; }\n"
    "inline unsigned long millis() { return 0; }\n"
    "enum { LOW, HIGH, INPUT_PULLUP, OUTPUT, CHANGE };\n"
    "inline void pinMode(int, int) {} inline int digitalRead(int) { return 0; }\n"
    "inline void digitalWrite(int, int) {} inline void analogWrite(int, int) {}\n"
    "inline int digitalPinToInterrupt(int p) { return p; }\n"
    "inline void attachInterrupt(int, void (*)(), int) {}\n"
    "inline void noInterrupts() {} inline void interrupts() {}\n"
    "static volatile unsigned char GPIOR0;\n"
)


@pytest.mark.skipif(shutil.which("g++") is None, reason="needs a C++ compiler for the sketch")
@pytest.mark.parametrize("delay_s", [0.001, 0.003])
@pytest.mark.parametrize("pil", [False, True])
def test_the_board_sketch_compiles_with_its_queue(tmp_path, delay_s, pil):
    """The board sketch with a queue of 1 and 3 commands, for the pins and for the simavr
    driver's events (-DHSMC_PIL), compiles as C++ against a stub Arduino.h with -Wall
    -Wextra -Werror (the chip builds of the slow tests use 1)."""
    ctrl = control.get("pfl-smc", PEND, **TUNED)
    bs = board_sketch.settings(dataclasses.replace(BOARD, delay_s=delay_s), PEND, ctrl)
    assert bs.delay_periods == round(delay_s * 1000)
    gen = codegen.generate(ctrl, rate_hz=bs.rate_hz, precision="fixed", u_max=bs.u_max)
    board_sketch.write(gen, tmp_path / "p", bs)
    text = (tmp_path / "p" / "p.ino").read_text()
    assert f"#define HSMC_DELAY_PERIODS {bs.delay_periods}" in text
    (tmp_path / "Arduino.h").write_text(_STUB_ARDUINO)
    (tmp_path / "main.cpp").write_text(
        '#include "Arduino.h"\n#include "p/p.ino"\nint main() { setup(); loop(); return 0; }\n'
    )
    cc = codegen.build.compiler()
    obj = tmp_path / "c.o"
    src = str(tmp_path / "p" / "hsmc_controller.c")
    subprocess.run([cc, "-c", "-std=c99", "-Wall", "-Wextra", "-Werror", src, "-o", str(obj)],
                   check=True)  # fmt: skip
    cmd = ["g++", "-Wall", "-Wextra", "-Werror", *(["-DHSMC_PIL"] if pil else [])]
    cmd += ["-I", str(tmp_path), str(tmp_path / "main.cpp"), str(obj), "-o", str(tmp_path / "a")]
    res = subprocess.run([*cmd, "-lm"], capture_output=True, text=True, check=False)
    assert res.returncode == 0, res.stderr


missing = avr.available() or avr.arduino_available()


@pytest.fixture(scope="module")
def board_elf(tmp_path_factory):
    """The sketch of ``hsmc codegen pendubot --board pendubot-2048`` with the tuned gains
    (--fixed: the law the 1 kHz period fits), built with the real core and -DHSMC_TRACE."""
    work = tmp_path_factory.mktemp("board")
    # the law as docs/hardware.md recommends flashing it: `hsmc codegen --board pendubot-2048
    # --no-anti-windup` (the C clamps at the board's 3 N m after a law not told the limit;
    # told, one start of 11 settles in the design's larger limit cycle on the chip: section 3c)
    ctrl = control.get("pfl-smc", PEND, **TUNED)
    bs = board_sketch.settings(BOARD, PEND, ctrl)
    gen = codegen.generate(ctrl, rate_hz=bs.rate_hz, precision="fixed", u_max=bs.u_max)
    board_sketch.write(gen, work / "pendubot", bs)
    elf = avr.build_sketch(work / "pendubot" / "pendubot.ino", work / "build", trace=True)
    return ctrl, bs, elf, work


def _tail(t, x, window=2.0):
    tail = t > t[-1] - window
    return np.abs(x[tail][:, [0, 2]]).max(axis=0) / COUNT


@pytest.mark.slow
@pytest.mark.skipif(missing is not None, reason=str(missing))
def test_encoders_zeroed_at_the_upright_read_the_start_state(board_elf):
    """``zeroed_at_equilibrium``: from (0.052, 0, -0.061, 0) the sketch's counts are the x2
    decoding of the start's quadrature positions (17 and -20 counts) from the first
    pauses on, and follow the edges fed after; without it they start at 0."""
    ctrl, bs, elf, work = board_elf
    x0 = [0.052, 0.0, -0.061, 0.0]
    res = avr.pins_in_the_loop(
        PEND, ctrl, x0, elf=elf, pins=bs.pins, t_final=0.05, work_dir=work,
        zeroed_at_equilibrium=True,
    )  # fmt: skip
    n0 = avr.quadrature_position(np.array([x0[0], x0[2]]), bs.pins.counts_per_rev)
    want = np.floor((n0 + 1) / 2).astype(int)
    assert list(want) == [17, -20] and np.array_equal(res.counts[0], want)
    fed = np.floor((res.position + 1) / 2).astype(int)
    assert np.mean(np.all(res.counts[1:] == fed[:-1], axis=1)) >= 0.99
    plain = avr.pins_in_the_loop(PEND, ctrl, x0, elf=elf, pins=bs.pins, t_final=0.01,
                                 work_dir=work)  # fmt: skip
    assert np.all(np.abs(plain.counts[-1]) <= 1)


def _held(amplitude) -> bool:
    return bool(np.all(np.asarray(amplitude) <= 3.0))


@pytest.fixture(scope="module")
def runs(board_elf):
    """Each start on the chip (encoders zeroed at the upright, through the pins) and in
    hsmc's simulation of the same board: a dict per start, amplitudes over the last 2 s
    [counts] (inf: fell), the chip's work, overruns, and the first run's pin writes and
    period starts."""
    ctrl, bs, elf, work = board_elf
    out = []
    for x0 in STARTS:
        res = avr.pins_in_the_loop(
            PEND, ctrl, x0, elf=elf, pins=bs.pins, t_final=10.0, work_dir=work,
            zeroed_at_equilibrium=True,
        )  # fmt: skip
        row = {"stop": res.stop_code, "overruns": res.overruns, "res": res if not out else None}
        row["work"] = int(res.work_cycles.max())
        row["chip"] = _tail(res.t, res.x) if res.stop_code is None else np.full(2, np.inf)
        tr = simulate(PEND, ctrl, x0, t_final=10.0, board=BOARD)
        ok = tr.status in ("converged", "finished") and "band" in tr.info
        row["sim"] = np.asarray(tr.info["band"]["amplitude"]) / COUNT if ok else np.full(2, np.inf)
        print(
            f"x0 {np.round(x0, 3)}: chip {np.round(row['chip'], 2)} (stop {row['stop']}, work "
            f"max {row['work']} cycles, overruns {row['overruns']}); hsmc "
            f"{np.round(row['sim'], 2)}"
        )
        out.append(row)
    return out


@pytest.mark.slow
@pytest.mark.skipif(missing is not None, reason=str(missing))
def test_the_torque_changes_at_the_ticks(runs):
    """What the pins see is the board's one period of delay: every change of the driver's
    pins comes within 62.5 us of a period's start (the queued command's two pin writes,
    before the read: 31-37 us, up to 59 us in a few periods), never later in the period
    when the new command is computed; the work ends within the period. On the kick's
    run."""
    res = runs[0]["res"]
    starts, period = res.period_start, avr.F_CPU // 1000
    w = res.writes[res.writes[:, 0] < starts[-1] + period]
    assert len(w) > 100  # the torque changes
    tick = starts[np.searchsorted(starts, w[:, 0], side="right") - 1]
    lag = w[:, 0] - tick
    assert np.all(lag >= 0) and np.all(lag <= 1000) and np.median(lag) <= 40e-6 * avr.F_CPU
    # after the writes, the work (estimator, step, queue) takes most of the period
    assert np.median(res.work_cycles) > 10 * np.max(lag)
    assert np.all(res.work_cycles < period) and runs[0]["overruns"] == 0


@pytest.mark.slow
@pytest.mark.skipif(missing is not None, reason=str(missing))
def test_must_show_every_start_held_and_within_a_count_of_hsmc(runs):
    """Issue 22's must-show: every start held within 3 counts on the chip and in hsmc's
    simulation of pendubot-2048 (its one period of delay is the sketch's timing), never
    stopped, no overrun, the amplitudes within a count of each other."""
    for r in runs:
        assert r["stop"] is None and r["overruns"] == 0 and r["work"] < avr.F_CPU // 1000, r
        assert _held(r["chip"]) and _held(r["sim"]), r
        assert np.all(np.abs(r["chip"] - r["sim"]) <= 1.0), r


@pytest.mark.skipif(avr.available() is not None, reason=str(avr.available()))
def test_a_predictor_that_does_not_fit_the_period_is_refused_with_its_cost():
    """pendubot-2048 with ``predictor = true``: one predictor step (measured on the chip) is
    over four of its 1 ms periods, so no sketch; at 100 Hz it fits and the sketch carries
    it, its measured cost in the settings."""
    ctrl = control.get("pfl-smc", PEND, **TUNED)
    with pytest.raises(ValueError, match=r"predictor = true: one predictor step .* cycles"):
        board_sketch.settings(dataclasses.replace(BOARD, predictor=True), PEND, ctrl)
    rec = _board_at_100hz(True)
    bs = board_sketch.settings(rec, PEND, ctrl)
    assert 0.3 < bs.predictor_cycles / (avr.F_CPU / 100) < 0.6  # 65-68k of 160k cycles
    assert "hsmc_predict_step(x, sent_u);" in bs.predictor_c or "predict" in bs.predictor_c
    gen = codegen.generate(ctrl, rate_hz=100.0, precision="fixed", u_max=bs.u_max)
    text = arduino.sketch(gen, "p", bs.pins, estimator=bs.estimator_c, delay_periods=1,
                          predictor=bs.predictor_c)  # fmt: skip
    read = text.index("readSensors(y, dt);\n    predict(y);")
    assert read < text.index("hsmc_step(&state, y, dt, &u);", read)
    with pytest.raises(ValueError, match="delay_periods >= 1"):
        arduino.sketch(gen, "p", predictor=bs.predictor_c)


def _board_at_100hz(predictor: bool):
    """pendubot-2048 at 100 Hz (the predictor's 4.2 ms fits the period) with one period of
    delay and its filter at 20 Hz (below that rate's Nyquist frequency)."""
    est = dataclasses.replace(BOARD.estimator, cutoff_hz=20.0)
    return dataclasses.replace(
        BOARD, rate_hz=100.0, delay_s=0.01, predictor=predictor, estimator=est
    )


@pytest.mark.slow
@pytest.mark.skipif(missing is not None, reason=str(missing))
def test_the_sketch_s_predictor_cancels_its_delay_on_the_chip(tmp_path):
    """The board sketch at 100 Hz with one period of delay, the state fed exactly
    (``-DHSMC_PIL``: the simavr driver's events, no encoders) from the 0.3 rad/s kick:
    with the predictor the chip holds the pendubot as the undelayed loop does (on the exact
    model the predictor cancels the delay: hsmc's undelayed sampled loop, a simulation
    without delay or predictor), its last second within 1e-3 rad of that loop's and of
    hsmc's simulation of that loop (exact state, one period of delay, the predictor);
    without the predictor the chip stops (safe stop)
    within 0.2 s and hsmc's simulation of that board diverges."""
    ctrl = control.get("pfl-smc", PEND, **TUNED)
    x0 = [0.0, 0.3, 0.0, 0.0]
    undelayed = simulate(PEND, ctrl, x0, t_final=3.0, control_period=0.01)
    assert undelayed.status in ("converged", "finished")
    for predictor in (True, False):
        rec = _board_at_100hz(predictor)
        work = tmp_path / str(predictor)
        bs = board_sketch.settings(rec, PEND, ctrl)
        gen = codegen.generate(ctrl, rate_hz=100.0, precision="fixed", u_max=bs.u_max)
        board_sketch.write(gen, work / "p", bs)
        elf = avr.build_sketch(work / "p" / "p.ino", work / "build", pil=True, trace=True)
        res = avr.processor_in_the_loop(PEND, ctrl, x0, gen=gen, t_final=3.0, work_dir=work,
                                        elf=elf)  # fmt: skip
        # hsmc's loop of what the chip runs here: the state exact, one period of delay,
        # the predictor or not, the C's clamp at the board's u_max
        imp = Imperfections(delay=1, predictor=predictor, u_max=rec.u_max)
        same = simulate(PEND, ctrl, x0, t_final=3.0, control_period=0.01, imperfections=imp)
        if not predictor:
            assert res.t_read[-1] < 0.2 and np.any(res.codes != 0)
            assert same.status == "diverged"
            continue
        assert res.overruns == 0 and len(res.t_read) >= 299 and np.all(res.codes == 0)
        assert res.step_cycles.max() < avr.F_CPU / 100
        late = res.t_read > 2.0
        for ref in (undelayed, same):
            at = np.array([np.interp(res.t_read, ref.t, ref.x[:, j]) for j in range(4)]).T
            gap = np.abs(at - res.y)[late][:, [0, 2]].max()
            print(f"predictor on the chip: last second within {gap:.2e} rad of hsmc")
            assert gap < 1e-3
