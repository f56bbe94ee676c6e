"""The quadrotor stand's sketch: its MPU-6050 read over I2C with Wire, a complementary filter,
four ESCs with the paper's mixing u1 = u2 = u; built with the real Arduino core and run on the
simulated ATmega2560 with the IMU's registers served from hsmc's plant over the TWI bus
(hsmc.codegen.avr.imu_in_the_loop)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hsmc import codegen, control, systems
from hsmc.codegen import arduino, avr
from hsmc.sim.simulate import simulate

QUAD = systems.get("quadrotor-stand")
STAND = arduino.Stand()
missing = avr.available() or avr.arduino_available()
needs_board = pytest.mark.skipif(missing is not None, reason=str(missing))


def test_imu_raw_is_gravity_and_body_rates_in_the_sensor_axes():
    """Independently: gravity rotated into the body by R = Rx(roll) Ry(pitch) (yaw 0), and
    the body rates of the Euler rates, at the sketch's scales."""
    phi, dphi, th, dth = 0.3, -0.7, -0.2, 0.4
    rx = np.array(
        [[1, 0, 0], [0, math.cos(phi), -math.sin(phi)], [0, math.sin(phi), math.cos(phi)]]
    )
    ry = np.array([[math.cos(th), 0, math.sin(th)], [0, 1, 0], [-math.sin(th), 0, math.cos(th)]])
    acc = (ry @ rx).T @ np.array([0, 0, 1.0])  # specific force of a frame at rest, in g
    # body rates: w = dphi e_x(body) + dth e_y(after the roll), in body axes
    w = np.array([dphi, 0, 0]) + rx.T @ np.array([0, dth, 0])
    raw = avr.imu_raw([phi, dphi, th, dth])
    assert raw[:3] == [round(v * 16384) for v in acc]
    assert raw[3:] == [round(math.degrees(v) * 65.5) for v in w]


def test_stand_sketch_is_its_own():
    gen = codegen.generate(control.get("pfl-smc", QUAD), rate_hz=250.0, precision="fixed")
    text = arduino.sketch(gen, "stand")
    for needle in ("#include <Wire.h>", "0x6B, 0x01", "0x1A, 0x01", "0x1B, 0x08", "0x1C, 0x00"):
        assert needle in text
    assert "static void estimate(const float acc[3]" in text and "isrEnc" not in text
    with pytest.raises(ValueError, match="esc_hz"):
        arduino.stand_sketch(gen, "stand", arduino.Stand(esc_hz=1000.0))


@needs_board
@pytest.mark.slow
def test_stand_sketch_with_its_imu_on_i2c_converges_from_the_paper_state(tmp_path):
    """From the paper's x(0) (10 deg roll and pitch): the ESCs held off while they arm (2 s),
    then the loop at 250 Hz: no stop, one IMU burst read a period, the roll and pitch torques
    of the four pulses equal (u1 = u2 = u), and the attitude follows hsmc's own sampled
    simulation to the paper's structural offsets (-0.39, +0.39 deg)."""
    ctrl = control.get("pfl-smc", QUAD)
    gen = codegen.generate(ctrl, rate_hz=250.0, precision="fixed")
    codegen.write(gen, tmp_path / "stand")
    elf = avr.build_sketch(tmp_path / "stand" / "stand.ino", tmp_path / "build", trace=True)
    x0 = control.paper_x0("quadrotor-stand")
    t_final = 6.0
    res = avr.imu_in_the_loop(
        QUAD, ctrl, x0, elf=elf, stand=STAND, t_final=t_final, work_dir=tmp_path
    )
    assert res.stop_code is None
    t0 = res.period_start[0] / avr.F_CPU  # the first period, after the arming
    assert STAND.arm_ms / 1e3 <= t0 < STAND.arm_ms / 1e3 + 0.1
    n = len(res.work_cycles)
    assert abs(n - (t_final - t0) * 250) <= 2 and res.imu_reads in (n + 1, n + 2)
    # every period's work (I2C read, filter, step, ESC write) within the 4 ms period
    assert res.work_cycles.max() < avr.F_CPU / 250
    tick = STAND.arm * 2 * STAND.t_max / 1000 * 0.5  # one 0.5 us step of both motors
    assert np.max(np.abs(res.u_roll - res.u_pitch)) <= tick + 1e-12
    before = res.t < STAND.arm_ms / 1e3
    assert np.allclose(res.x[before], x0) and np.all(res.u_roll[before] == 0)
    sim = simulate(QUAD, ctrl, x0, t_final=4.0, control_period=1.0 / 250)
    ts, xs = np.asarray(sim.t), np.asarray(sim.x)
    for tau in (0.25, 0.5, 1.0, 2.0, 3.5):
        chip = res.x[np.searchsorted(res.t, t0 + tau), [0, 2]]
        ref = xs[np.searchsorted(ts, tau), [0, 2]]
        assert np.max(np.abs(np.degrees(chip - ref))) < 0.3, (tau, chip, ref)
    final = np.degrees(res.x[-1, [0, 2]])
    assert np.allclose(final, [-0.39, 0.39], atol=0.05)
    w = res.work_cycles
    print(
        f"stand sketch: {n} periods from t = {t0:.3f} s, work {w.min()}-{w.max()} cycles "
        f"(median {int(np.median(w))}), {res.imu_reads} IMU reads, final roll, pitch "
        f"{final} deg, hsmc {np.degrees(xs[-1, [0, 2]])} deg"
    )
