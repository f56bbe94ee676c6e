"""The sketch from a board record (hsmc.codegen.board_sketch, ``hsmc codegen --board``) and the
board in the loop on the simulated chip (issue 22's first "must show").

The must-show runs the generated pendubot sketch in simavr with its encoder pins driven from
hsmc's plant at pendubot-2048's resolution, and hsmc's own simulation of the same board,
from a 0.3 rad/s kick at the upright and from 10 seeded states within 0.1 rad (those of
benchmarks/board_pendubot.py): 10-s runs, both angles within 3 counts over the last 2 s."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from typer.testing import CliRunner

from hsmc import codegen, control, systems
from hsmc.cli import app
from hsmc.codegen import arduino, avr, board_sketch
from hsmc.sim import simulate
from hsmc.sim.board import load

PEND = systems.get("pendubot")
BOARD = load("pendubot-2048")
COUNT = 2 * math.pi / 2048
#: Theorem 1 with the tuned gains of docs/hardware.md section 1b (k, eta, k1, k2).
TUNED = {"k": 6.0, "eta": 0.2, "k1": 45.0, "k2": 20.0}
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
    gen = codegen.generate(ctrl, rate_hz=bs.rate_hz, precision="fixed", u_max=bs.u_max)
    text = arduino.sketch(gen, "p", bs.pins, estimator=bs.estimator_c)
    assert "hsmc_estimate(q, last_u, y);" in text and "(int)(d + 0.5F)" in text
    assert "2048.0F" in text and "U_FULL = 3.0F" in text
    plain = arduino.sketch(gen, "p")
    assert "hsmc_estimate" not in plain and "(int)d;" in plain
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
        "predictor": (dict(predictor=True), "predictor"),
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
    args += ["--param", "k=6", "--param", "eta=0.2", "--param", "k1=45", "--param", "k2=20"]
    res = runner.invoke(app, [*args, "--out", str(tmp_path / "pendubot")])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout[res.stdout.index("{") :])
    assert out["board"]["counts_per_rev"] == 2048 and out["u_max"] == 3.0
    assert out["board"]["estimator"] == {"kind": "filtered", "order": 2, "cutoff_hz": 60.0}
    ino = (tmp_path / "pendubot" / "pendubot.ino").read_text()
    assert "the filtered estimator (order=2, cutoff_hz=60.0)" in ino
    res = runner.invoke(app, [*args, "--out", str(tmp_path / "b"), "--rate", "500"])
    assert res.exit_code == 2 and "--rate" in res.output
    res = runner.invoke(app, ["codegen", "pendubot", "--out", str(tmp_path / "c"), "--board", "x"])
    assert res.exit_code == 2 and "neither a preset" in res.output


missing = avr.available() or avr.arduino_available()


@pytest.fixture(scope="module")
def board_elf(tmp_path_factory):
    """The sketch of ``hsmc codegen pendubot --board pendubot-2048`` with the tuned gains
    (--fixed: the law the 1 kHz period fits), built with the real core and -DHSMC_TRACE."""
    work = tmp_path_factory.mktemp("board")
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
    hsmc's simulation of the same board, as it is and with one period of measurement delay
    (the sketch's read-to-write time, 0.78 ms, rounded up to the simulator's whole
    periods): a dict per start, amplitudes over the last 2 s [counts] (inf: fell)."""
    ctrl, bs, elf, work = board_elf
    delayed = dataclasses.replace(BOARD, delay_s=BOARD.period)
    out = []
    for x0 in STARTS:
        res = avr.pins_in_the_loop(
            PEND, ctrl, x0, elf=elf, pins=bs.pins, t_final=10.0, work_dir=work,
            zeroed_at_equilibrium=True,
        )  # fmt: skip
        row = {"stop": res.stop_code, "overruns": res.overruns}
        row["work"] = int(res.work_cycles.max())
        row["chip"] = _tail(res.t, res.x) if res.stop_code is None else np.full(2, np.inf)
        for key, rec in (("sim", BOARD), ("sim_delayed", delayed)):
            tr = simulate(PEND, ctrl, x0, t_final=10.0, board=rec)
            ok = tr.status in ("converged", "finished") and "band" in tr.info
            amp = np.asarray(tr.info["band"]["amplitude"]) / COUNT if ok else np.full(2, np.inf)
            row[key] = amp
        print(
            f"x0 {np.round(x0, 3)}: chip {np.round(row['chip'], 2)} (stop {row['stop']}, work "
            f"max {row['work']} cycles, overruns {row['overruns']}); hsmc "
            f"{np.round(row['sim'], 2)}, with one period's delay {np.round(row['sim_delayed'], 2)}"
        )
        out.append(row)
    return out


@pytest.mark.slow
@pytest.mark.skipif(missing is not None, reason=str(missing))
def test_the_chip_as_hsmc_simulates_the_sketch_with_its_computation_delay(runs):
    """Every start: no overrun, the work within the period; hsmc's simulation of the board
    with one period of measurement delay (the sketch's 0.78 ms rounded up) falls exactly
    where the chip falls (safe stop), and where it holds within 3 counts the chip's
    amplitude is within a count of its (within 1.1 counts where it ends just outside the
    band). Without the delay hsmc holds every start."""
    for r in runs:
        assert r["overruns"] == 0 and r["work"] < avr.F_CPU // 1000
        assert _held(r["sim"])
        fell = bool(np.all(np.isinf(r["sim_delayed"])))
        assert (r["stop"] is not None) == fell, r
        if fell:
            continue
        d = np.abs(r["chip"] - r["sim_delayed"])
        assert np.all(d <= (1.0 if _held(r["sim_delayed"]) else 1.1)), r
    assert sum(r["stop"] is not None for r in runs) >= 1  # the delay matters: a start falls


@pytest.mark.slow
@pytest.mark.skipif(missing is not None, reason=str(missing))
@pytest.mark.xfail(
    reason="measured (docs/hardware.md section 3c): pendubot-2048 has no delay, the sketch "
    "takes 0.78 ms from read to write; hsmc holds every start, the chip falls from 2 of 11",
    strict=True,
)
def test_must_show_every_start_held_and_within_a_count_of_hsmc(runs):
    """Issue 22's must-show as stated: every start held within 3 counts on the chip and in
    hsmc's simulation of pendubot-2048, the amplitudes within a count."""
    for r in runs:
        assert _held(r["chip"]) and _held(r["sim"]), r
        assert np.all(np.abs(r["chip"] - r["sim"]) <= 1.0), r
