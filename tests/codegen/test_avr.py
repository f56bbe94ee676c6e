"""The generated C on the paper's board (ATmega2560, 16 MHz), simulated cycle by cycle in
simavr: cycles per step, the precision guard, and the processor-in-the-loop run."""

import subprocess

import numpy as np
import pytest

from hsmc import codegen, control, systems
from hsmc.codegen import avr
from hsmc.sim.simulate import simulate

missing = avr.available()
needs_avr = pytest.mark.skipif(missing is not None, reason=str(missing))
# the simulated ATmega2560 (cycles, processor in the loop): CI's second pass, `pytest -m slow`
pytestmark = pytest.mark.slow
PEND = systems.get("pendubot")


@needs_avr
def test_double_header_refuses_avr_gcc_whose_double_is_32_bit(tmp_path):
    gen = codegen.generate(control.get("pfl-smc", PEND), precision="double")
    codegen.write(gen, tmp_path, sketch_name="")
    res = subprocess.run(
        [
            "avr-gcc",
            "-mmcu=atmega2560",
            "-c",
            str(tmp_path / "hsmc_controller.c"),
            "-o",
            "/dev/null",
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert res.returncode != 0 and "fewer than 53 mantissa bits" in res.stderr
    # --float compiles
    gen = codegen.generate(control.get("pfl-smc", PEND), precision="float")
    codegen.write(gen, tmp_path, sketch_name="")
    codegen.avr.compile_firmware(tmp_path, tmp_path / "fw.elf", n_steps=1)


@needs_avr
def test_cycles_per_step_measured_in_simavr(tmp_path):
    """The cycle count is the chip's: it equals the count of the same step run twice
    (deterministic), and the step's u equals the host float build's."""
    ctrl = control.get("pfl-smc", PEND)
    gen = codegen.generate(ctrl, rate_hz=1000.0, precision="float")
    x0 = control.paper_x0("pendubot")
    states = np.array([x0, x0, [0.1, -0.3, 0.2, 0.5], [0.0, 0.0, 0.0, 0.0]])
    cycles = avr.measure_cycles(gen, states, tmp_path / "a")
    again = avr.measure_cycles(gen, states, tmp_path / "b")
    assert cycles.shape == (4,) and np.array_equal(cycles, again)
    # soft-float on an 8-bit core: thousands of cycles, not tens (and not a million)
    assert 2_000 < cycles.min() and cycles.max() < 100_000
    print("pendubot Theorem 1 cycles per step:", cycles.tolist())


@needs_avr
@pytest.mark.parametrize("rate", [1000.0, 500.0])
def test_processor_in_the_loop_pendubot_converges_and_matches_host_float(tmp_path, rate):
    """The paper's x(0), the firmware's Timer1 loop at the generated rate, the plant
    integrated over the chip's own time between each read and write: no step runs into the
    next tick, it converges, and the u the chip wrote equal the host float C's."""
    ctrl = control.get("pfl-smc", PEND)
    gen = codegen.generate(ctrl, rate_hz=rate, precision="float")
    x0 = control.paper_x0("pendubot")
    t_final = 2.0
    res = avr.processor_in_the_loop(PEND, ctrl, x0, gen=gen, t_final=t_final, work_dir=tmp_path)
    n, period = int(t_final * rate), 1.0 / rate
    assert len(res.u) == n and np.all(res.codes == 0) and np.all(np.isfinite(res.u))
    assert res.overruns == 0
    # the loop runs at the generated rate: reads one period apart (the chip's clock)
    assert np.allclose(np.diff(res.t_read), period, atol=1e-6)
    assert 0 < res.delay.min() and res.delay.max() < period
    # converging: the angles to 1e-3 rad; the rates keep the sampled-sgn ripple, larger
    # than the ideal loop's with the chip's computation delay
    assert np.max(np.abs(res.x_final[[0, 2]])) < 1e-3
    assert np.max(np.abs(res.x_final[[1, 3]])) < 0.05
    # the host float build replaying the inputs the chip got: the same u to 1e-6 over the
    # first 10 periods (avr-libc and the host differ by about 1e-9 relative at the start);
    # later the host's own (x5, x6), not fed back through the plant, drift from the chip's
    codegen.write(gen, tmp_path / "host", sketch_name="")
    host = codegen.CController(codegen.compile_shared(tmp_path / "host"), "float")
    host.init(avr.as_fed(res.y_init)[0])  # the float32 values the chip received
    uh = np.array([host.step(y, period)[0] for y in avr.as_fed(res.y[:10])])
    assert np.max(np.abs(uh - res.u[:10]) / np.maximum(1.0, np.abs(uh))) < 1e-6
    # and near the host's ideal sampled loop (no computation delay)
    ref = simulate(PEND, ctrl, x0, t_final=t_final, control_period=period)
    assert np.max(np.abs(ref.x[-1, [0, 2]] - res.x_final[[0, 2]])) < 1e-3
    print(
        f"PIL {rate:g} Hz: overruns {res.overruns}, delay {res.delay.min() * 1e3:.3f}-"
        f"{res.delay.max() * 1e3:.3f} ms, final {res.x_final}"
    )


@pytest.mark.skipif(
    avr.arduino_available() is not None or missing is not None,
    reason=str(avr.arduino_available() or missing),
)
def test_the_sketch_itself_at_1khz_in_the_loop(tmp_path):
    """The generated sketch (--fixed, what docs/hardware.md generates for the board), built
    with arduino-builder and the Arduino AVR core (-DHSMC_PIL: sensors and motor through
    the simulator), on the simulated Mega at 1 kHz from the paper's x(0): micros() timing,
    no overrun counted, converging."""
    ctrl = control.get("pfl-smc", PEND)
    gen = codegen.generate(ctrl, rate_hz=1000.0, precision="fixed")
    codegen.write(gen, tmp_path / "pend")
    elf = avr.build_sketch(tmp_path / "pend" / "pend.ino", tmp_path / "build", pil=True)
    x0 = control.paper_x0("pendubot")
    res = avr.processor_in_the_loop(
        PEND, ctrl, x0, gen=gen, t_final=2.0, work_dir=tmp_path / "run", elf=elf
    )
    assert len(res.u) > 1990 and np.all(res.codes == 0) and np.all(np.isfinite(res.u))
    assert res.overruns == 0
    assert np.allclose(np.diff(res.t_read), 1e-3, atol=2e-5)  # micros(): 4 us steps
    assert np.max(np.abs(res.x_final[[0, 2]])) < 1e-3
    assert np.max(np.abs(res.x_final[[1, 3]])) < 0.05
    print(f"sketch PIL 1 kHz: {len(res.u)} periods, overruns {res.overruns}, final {res.x_final}")


@pytest.mark.skipif(avr.arduino_available() is not None, reason=str(avr.arduino_available()))
def test_sketch_builds_with_the_arduino_avr_core(tmp_path):
    """The real sketch (encoder interrupts, PWM and direction pins) for the Mega 2560."""
    gen = codegen.generate(control.get("pfl-smc", PEND), rate_hz=1000.0, precision="float")
    codegen.write(gen, tmp_path / "pend")
    elf = avr.build_sketch(tmp_path / "pend" / "pend.ino", tmp_path / "build")
    syms = subprocess.run(["avr-nm", str(elf)], capture_output=True, text=True).stdout
    assert "hsmc_pil_y" not in syms  # the hardware build
    # the encoder interrupts INT4, INT5 (pins 2, 3 of the Mega) have handlers linked in
    assert " T __vector_5" in syms and " T __vector_6" in syms


MULHI_FIRMWARE = r"""
#include <avr/io.h>
#include <stdint.h>
volatile float hsmc_pil_y[4];
volatile float hsmc_pil_u;
volatile int16_t hsmc_pil_code;
volatile uint16_t hsmc_pil_overruns;
%(helpers)s
%(portable)s
static uint32_t s = 0x9E3779B9UL;
static uint32_t rnd(void) { s ^= s << 13; s ^= s >> 17; s ^= s << 5; return s; }
int main(void)
{
    uint16_t i, bad = 0;
    GPIOR0 = 3; /* one sensor read (the driver's protocol); unused */
    for (i = 0; i < N_OPERANDS; i++) {
        int32_t a = (int32_t)rnd(), b = (int32_t)rnd();
        /* small and extreme magnitudes too: shifted, and the int32 limits */
        if (i & 1) a >>= (uint8_t)(rnd() & 31);
        if (i & 2) b >>= (uint8_t)(rnd() & 31);
        if (i %% 17 == 0) a = (int32_t)0x80000001UL;
        if (i %% 19 == 0) b = 0x7FFFFFFFL;
        if (i %% 23 == 0) b = -1;
        if (hsmc_mulhi(a, b) != ref_mulhi(a, b)) bad++;
    }
    hsmc_pil_code = (int16_t)bad;
    GPIOR0 = 4;
    GPIOR0 = 5;
    return 0;
}
"""


@needs_avr
def test_asm_multiply_equals_the_portable_one_on_the_chip(tmp_path):
    """hsmc_mulhi in AVR assembly against its portable C definition (what the host .so
    runs), both on the simulated chip, on 4,000 random operands of every magnitude."""
    from hsmc.codegen import fixed

    port = "\n".join(fixed.MULHI_C).replace("hsmc_mulhi", "ref_mulhi")
    src = tmp_path / "mulhi.c"
    src.write_text(MULHI_FIRMWARE % {"helpers": "\n".join(fixed.helpers(None)), "portable": port})
    elf = tmp_path / "mulhi.elf"
    cmd = ["avr-gcc", *avr.AVR_FLAGS, "-DN_OPERANDS=4000", "-o", str(elf), str(src)]
    subprocess.run(cmd, check=True, capture_output=True, text=True)
    events = avr.run(elf, tmp_path, lambda kind, c, v: [0.0] * 4 if kind == "R" else None)
    (w,) = [e for e in events if e[0] == "W"]
    assert w[3] == 0  # mismatches


@needs_avr
def test_fixed_on_the_chip_gives_the_host_bits_within_the_cycle_target(tmp_path):
    """--fixed pendubot Theorem 1: the chip's u equal the host .so's bit for bit (the same
    integer arithmetic; one float division and conversions, IEEE on both) at the 1 kHz run's
    states from the paper's x(0) and at random states of the box; at most 8,000 cycles a
    step (0.5 ms) on the run's states, never above 12,000 (0.75 ms) anywhere."""
    ctrl = control.get("pfl-smc", PEND)
    gen = codegen.generate(ctrl, rate_hz=1000.0, precision="fixed")
    x0 = control.paper_x0("pendubot")
    run = simulate(PEND, ctrl, x0, t_final=2.0, control_period=1e-3)
    paper = run.x[np.linspace(0, len(run.x) - 1, 30).astype(int), :4]
    rng = np.random.default_rng(2)
    box = rng.uniform(-1, 1, size=(30, 4)) * [1.0, 5.0, 1.0, 5.0]
    for states, limit in ((paper, 8_000), (box, 12_000)):
        cycles, u, codes = avr.run_steps(gen, states, tmp_path / f"r{limit}")
        codegen.write(gen, tmp_path / "host", sketch_name="")
        host = codegen.CController(codegen.compile_shared(tmp_path / "host"), "fixed")
        fed = avr.as_fed(states)
        host.init(fed[0])
        ref = [host.step(y, 1e-3) for y in fed]
        assert np.array_equal(codes, [c for _, c in ref])
        assert np.array_equal(u, np.array([v for v, _ in ref], np.float32))
        assert (codes == 0).sum() >= 0.8 * len(codes)  # mostly defined states
        assert cycles.max() <= limit, cycles
        print(
            f"fixed pendubot T1 cycles ({'paper' if limit == 8_000 else 'box'}):",
            cycles.min(),
            int(np.median(cycles)),
            cycles.max(),
        )


@needs_avr
def test_processor_in_the_loop_fixed_pendubot_at_1khz(tmp_path):
    """--fixed at 1 kHz from the paper's x(0), the plant integrated over the chip's own time:
    no overrun, converging, every u the host .so's bits replaying the chip's inputs (its
    internal state included), and near the ideal sampled loop."""
    ctrl = control.get("pfl-smc", PEND)
    gen = codegen.generate(ctrl, rate_hz=1000.0, precision="fixed")
    x0 = control.paper_x0("pendubot")
    res = avr.processor_in_the_loop(PEND, ctrl, x0, gen=gen, t_final=2.0, work_dir=tmp_path)
    assert len(res.u) == 2000 and np.all(res.codes == 0) and res.overruns == 0
    assert 0 < res.delay.min() and res.delay.max() < 1e-3
    assert np.max(np.abs(res.x_final[[0, 2]])) < 1e-3
    assert np.max(np.abs(res.x_final[[1, 3]])) < 0.05
    codegen.write(gen, tmp_path / "host", sketch_name="")
    host = codegen.CController(codegen.compile_shared(tmp_path / "host"), "fixed")
    host.init(avr.as_fed(res.y_init)[0])
    uh = np.array([host.step(y, 1e-3)[0] for y in avr.as_fed(res.y)], np.float32)
    assert np.array_equal(uh, res.u.astype(np.float32))
    ref = simulate(PEND, ctrl, x0, t_final=2.0, control_period=1e-3)
    assert np.max(np.abs(ref.x[-1, [0, 2]] - res.x_final[[0, 2]])) < 1e-3
    print(f"PIL fixed 1 kHz: delay {res.delay.max() * 1e3:.3f} ms, final {res.x_final}")


@needs_avr
@pytest.mark.parametrize(
    "name,law",
    [(s, law) for s in ("pendubot", "quadrotor-stand", "furuta") for law in ("pfl-smc", "smc-smc")],
)
def test_every_shipped_law_steps_within_half_a_millisecond_in_a_closed_loop(tmp_path, name, law):
    """--fixed, every shipped system and law, the firmware's 1 kHz loop closed around hsmc's
    plant from the paper's x(0) for 2 s: the worst of the 2,000 steps (timed in the loop,
    not at states replayed apart) is at most 8,000 cycles, 0.5 ms of the 16 MHz chip; no
    overrun; every u the host .so's bits replaying the chip's inputs (the Furuta law's two
    float divisions included)."""
    plant = systems.get(name)
    ctrl = control.get(law, plant)
    gen = codegen.generate(ctrl, rate_hz=1000.0, precision="fixed")
    x0 = control.paper_x0(name, law)
    res = avr.processor_in_the_loop(plant, ctrl, x0, gen=gen, t_final=2.0, work_dir=tmp_path)
    assert np.all(res.codes == 0) and res.overruns == 0
    assert len(res.step_cycles) == 2000 and res.step_cycles.max() <= 8_000
    codegen.write(gen, tmp_path / "host", sketch_name="")
    host = codegen.CController(codegen.compile_shared(tmp_path / "host"), "fixed")
    host.init(avr.as_fed(res.y_init)[0])
    uh = np.array([host.step(y, 1e-3)[0] for y in avr.as_fed(res.y)], np.float32)
    assert np.array_equal(uh, res.u.astype(np.float32))
    c = res.step_cycles
    print(f"{name} {law}: closed-loop step cycles median {int(np.median(c))}, max {c.max()}")


@needs_avr
def test_fixed_sat_anti_windup_on_the_chip_in_a_closed_loop(tmp_path):
    """The tuned pendubot design as the board runs it (Theorem 1, k=6, eta=0.2, k1=45,
    k2=20, sat:0.02, u_max 3 told to the law) under --fixed, the firmware's 1 kHz loop
    closed around the plant from a 1.5 rad/s kick of x4 for 2 s: the law saturates (u = +-3, the
    anti-windup correcting zeta) and recovers; every u the host .so's bits replaying the
    chip's inputs; every step within 8,000 cycles."""
    ctrl = control.get(
        "pfl-smc", PEND, switch="sat:0.02", u_max=3.0, anti_windup=True,
        k=6.0, eta=0.2, k1=45.0, k2=20.0,
    )  # fmt: skip
    gen = codegen.generate(ctrl, rate_hz=1000.0, precision="fixed", u_max=3.0)
    res = avr.processor_in_the_loop(
        PEND, ctrl, [0, 0, 0, 1.5], gen=gen, t_final=2.0, work_dir=tmp_path
    )
    assert np.all(res.codes == 0) and res.overruns == 0
    u = res.u.astype(np.float32)
    assert np.sum(np.abs(u) == 3.0) >= 5  # saturated steps: the anti-windup's branch
    assert np.max(np.abs(res.x_final[[0, 2]])) < 0.05
    codegen.write(gen, tmp_path / "host", sketch_name="")
    host = codegen.CController(codegen.compile_shared(tmp_path / "host"), "fixed")
    host.init(avr.as_fed(res.y_init)[0])
    uh = np.array([host.step(y, 1e-3)[0] for y in avr.as_fed(res.y)], np.float32)
    assert np.array_equal(uh, u)
    c = res.step_cycles
    assert c.max() <= 8_000
    print(f"tuned sat+anti-windup fixed: {np.sum(np.abs(u) == 3.0)} saturated steps, "
          f"cycles median {int(np.median(c))}, max {c.max()}")  # fmt: skip


@needs_avr
def test_pendubot_step_with_its_fixed_estimator_within_half_a_millisecond(tmp_path):
    """The issue's target: the pendubot's tuned Theorem 1 (sgn, u_max 3) under --fixed with
    the board's recommended estimator (pendubot-2048: the 2nd-order 60 Hz filter) under
    --fixed, both in the firmware's 1 kHz loop closed around the plant (the rates estimated
    from the angles and the u last written), 2 s from three kicks: every code OK, no
    overrun, and the estimator and the step together at most 8,000 cycles (0.5 ms).
    Measured: at most 7,841 cycles = 0.490 ms (8,241 with the float division of zeta,
    before its reciprocal table; docs/hardware.md section 3c)."""
    from hsmc.codegen import board_sketch
    from hsmc.codegen.estimators_avr import pil_with_estimator

    ctrl = control.get("pfl-smc", PEND, k=6.0, eta=0.2, k1=45.0, k2=20.0)
    bs = board_sketch.settings("pendubot-2048", PEND, ctrl)
    gen = codegen.generate(ctrl, rate_hz=bs.rate_hz, precision="fixed", u_max=bs.u_max)
    worst = 0
    for i, x0 in enumerate([[0, 0.05, 0, 0], [0, 0.3, 0, 0], [0, 0, 0, 1.0]]):
        res = pil_with_estimator(
            PEND, ctrl, x0, gen=gen, estimator_c=bs.estimator_fixed.source, t_final=2.0,
            work_dir=tmp_path / str(i),
        )  # fmt: skip
        assert np.all(res.codes == 0) and res.overruns == 0 and len(res.step_cycles) == 2000
        worst = max(worst, int(res.step_cycles.max()))
    print(f"estimator + step in the loop: at most {worst} cycles")
    assert worst <= 8_000
