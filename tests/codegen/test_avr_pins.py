"""The generated pendubot sketch on the simulated ATmega2560 through its real sensor path: the
quadrature encoders' pins driven from hsmc's plant at the board's 2048 counts per revolution,
the motor read back from the PWM and direction pins (hsmc.codegen.avr.pins_in_the_loop).

With the sketch's raw backward difference of the counts the pendubot does not balance (issue
21: the estimators are the fix); these tests measure that, and check the path itself."""

from __future__ import annotations

import numpy as np
import pytest

from hsmc import codegen, control, systems
from hsmc.codegen import arduino, avr
from hsmc.sim.hardware import Imperfections
from hsmc.sim.simulate import simulate

missing = avr.available() or avr.arduino_available()
pytestmark = [pytest.mark.slow, pytest.mark.skipif(missing is not None, reason=str(missing))]
PEND = systems.get("pendubot")
PINS = arduino.Pins()
COUNT = 2 * np.pi / (2 * PINS.counts_per_rev)  # one count of the sketch's x2 decoding [rad]


@pytest.fixture(scope="module")
def sketch(tmp_path_factory):
    """The sketch ``hsmc codegen pendubot --controller pfl-smc --target atmega2560`` writes
    (--fixed, 1 kHz), built with the real Arduino core and -DHSMC_TRACE."""
    work = tmp_path_factory.mktemp("pins")
    ctrl = control.get("pfl-smc", PEND)
    gen = codegen.generate(ctrl, rate_hz=1000.0, precision="fixed")
    codegen.write(gen, work / "pendubot")
    elf = avr.build_sketch(work / "pendubot" / "pendubot.ino", work / "build", trace=True)
    return ctrl, elf, work


def _board_sim(ctrl, x0, t_final):
    """hsmc's own simulation of the same board: 2048 counts, backward difference, 3 N m,
    1 kHz; x1d(0) = 0, x1d'(0) = 0 as the sketch's hsmc_init gets them (the counts and the
    difference read 0 at power-up)."""
    imp = Imperfections(counts_per_rev=2 * PINS.counts_per_rev, velocity="difference", u_max=3.0)
    return simulate(
        PEND,
        ctrl,
        x0,
        t_final=t_final,
        control_period=1e-3,
        x1d0=0.0,
        dx1d0=0.0,
        imperfections=imp,
    )


def _tail_amplitude(t, x, window=2.0):
    tail = t > t[-1] - window
    return np.abs(x[tail][:, [0, 2]]).max(axis=0)


def test_kicked_pendubot_through_the_encoder_pins_falls_as_hsmc_simulates(sketch):
    """0.3 rad/s kick at the upright: the encoder counts follow the edges, the motor answers,
    and the loop falls (safe stop), as hsmc's simulation of the same board says."""
    ctrl, elf, work = sketch
    x0 = [0.0, 0.3, 0.0, 0.0]
    res = avr.pins_in_the_loop(PEND, ctrl, x0, elf=elf, pins=PINS, t_final=2.0, work_dir=work)
    running = res.t < (res.t_stop if res.t_stop is not None else np.inf)
    # the sensor path: the sketch's counts (x2 decoding: the A edges) equal the edges fed up
    # to the previous pause at >= 99% of the pauses, never more than one count off
    fed = np.floor((res.position + 1) / 2).astype(int)
    ok = np.all(res.counts[1:] == fed[:-1], axis=1)[running[1:]]
    off = np.abs(res.counts[1:] - fed[:-1])[running[1:]]
    assert ok.mean() >= 0.99 and off.max() <= 1
    # the motor path: torque from the pins, within the driver's full scale, both signs
    u = res.u[running]
    assert np.abs(u).max() <= PINS.u_full + 1e-9 and u.min() < -0.1 and u.max() > 0.1
    # the verdict, the chip's and hsmc's: it falls
    assert res.stop_code is not None or np.abs(res.x[-1]).max() > 1.0
    sim = _board_sim(ctrl, x0, 2.0)
    assert sim.status == "diverged"
    print(
        f"kick 0.3 rad/s: the sketch stops at {res.t_stop} s (code {res.stop_code}); "
        f"hsmc: {sim.reason}; counts exact at {ok.mean():.4f} of pauses; "
        f"work per period max {res.work_cycles.max()} cycles, overruns {res.overruns}"
    )


def test_small_kick_through_the_encoder_pins_is_not_balanced_within_three_counts(sketch):
    """0.05 rad/s kick: the raw difference leaves a limit cycle far beyond the issue's band of
    3 counts; measured on the chip and in hsmc's simulation of the same board."""
    ctrl, elf, work = sketch
    x0 = [0.0, 0.05, 0.0, 0.0]
    t_final = 5.0
    res = avr.pins_in_the_loop(PEND, ctrl, x0, elf=elf, pins=PINS, t_final=t_final, work_dir=work)
    sim = _board_sim(ctrl, x0, t_final)
    chip_amp = _tail_amplitude(res.t, res.x)
    sim_amp = _tail_amplitude(np.asarray(sim.t), np.asarray(sim.x))
    print(
        f"kick 0.05 rad/s over {t_final} s: chip stop {res.t_stop} s (code {res.stop_code}), "
        f"last 2 s max |x1|, |x3| = {chip_amp}; hsmc {sim.status}, {sim_amp} "
        f"(3 counts = {3 * COUNT:.2e} rad)"
    )
    assert chip_amp.min() > 3 * COUNT and sim_amp.min() > 3 * COUNT
