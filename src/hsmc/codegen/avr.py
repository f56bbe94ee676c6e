"""The generated C on the paper's board, simulated: avr-gcc for the ATmega2560 and simavr.

Two programs make the measurement (both shipped in ``hsmc/codegen/avr/``):

- ``bench_main.c``, the firmware: it calls ``hsmc_step`` and signals events by writing a code
  to the ATmega2560's GPIOR0 register (mode 0: each call between events 1 and 2; mode 1: a
  Timer1 fixed-rate loop that reads the sensors at event 3 and writes u at event 4);
- ``simavr_driver.c``, compiled for the host against libsimavr: it runs the firmware
  cycle-accurately, prints the cycle count at each event and, at event 3, pauses the
  simulation and reads the sensor values from its stdin.

:func:`measure_cycles` times one ``hsmc_step`` per state given; :func:`processor_in_the_loop`
closes the loop around hsmc's plant, integrated over the simulated time between each sensor
read and each actuator write (the computation delay is the chip's). Everything needs
``avr-gcc`` (gcc-avr, avr-libc) and ``libsimavr-dev``; :func:`available` says what is missing.
"""

from __future__ import annotations

import math
import shutil
import subprocess
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from .c99 import SOURCE

#: The paper's board: an Arduino Mega 2560.
MCU, F_CPU = "atmega2560", 16_000_000
#: Flags of the firmware build (avr-gcc 5.4, as the Arduino AVR core uses: -Os).
AVR_FLAGS = ("-mmcu=" + MCU, f"-DF_CPU={F_CPU}UL", "-Os", "-std=c99", "-Wall", "-Wextra")
_SIMAVR_HEADER = Path("/usr/include/simavr/sim_avr.h")


#: The header the test firmwares share with the simavr driver (its variables and events).
PIL_EVENTS = "pil_events.h"
#: The header every simavr harness starts from (the ELF read, the MCU loaded).
SIMAVR_LOAD = "simavr_load.h"


def _asset(name: str) -> str:
    return resources.files("hsmc.codegen").joinpath("avr", name).read_text()


def available() -> str | None:
    """None when avr-gcc and simavr can be used, else what is missing (for skip messages)."""
    missing = [t for t in ("avr-gcc", "avr-nm") if shutil.which(t) is None]
    if not _SIMAVR_HEADER.exists():
        missing.append("libsimavr-dev (simavr headers)")
    if shutil.which("cc") is None and shutil.which("gcc") is None:
        missing.append("a host C compiler")
    if missing:
        return "needs " + ", ".join(missing) + " (apt-get install gcc-avr avr-libc libsimavr-dev)"
    return None


def _build_harness(work_dir, source: str, exe_name: str) -> Path:
    """Compile the harness ``source`` (an asset of ``codegen/avr``) against libsimavr for the
    host into ``work_dir/exe_name`` (once) and return its path."""
    from .build import compiler

    work = Path(work_dir)
    work.mkdir(parents=True, exist_ok=True)
    exe = work / exe_name
    if exe.exists():
        return exe
    src = work / source
    src.write_text(_asset(source))
    (work / SIMAVR_LOAD).write_text(_asset(SIMAVR_LOAD))  # what every harness includes
    cmd = [compiler(), "-O2", "-Wall", "-o", str(exe), str(src), "-I/usr/include/simavr"]
    res = subprocess.run([*cmd, "-lsimavr"], capture_output=True, text=True, check=False)
    if res.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{res.stderr}")
    return exe


def build_driver(work_dir) -> Path:
    """Compile ``simavr_driver.c`` for the host into ``work_dir`` (once) and return its path."""
    return _build_harness(work_dir, "simavr_driver.c", "hsmc_simavr")


def compile_with_main(c_source: str, header: str, main: str, work_dir, n_steps: int) -> Path:
    """Build the firmware of the asset ``main`` (a ``*_main.c`` of ``codegen/avr``) around
    ``c_source``, written as ``header`` beside it, for ``n_steps`` samples in ``work_dir``
    (avr-gcc, :data:`AVR_FLAGS`); its ELF. A compiler error or warning raises."""
    work = Path(work_dir)
    work.mkdir(parents=True, exist_ok=True)
    (work / header).write_text(c_source)
    src = work / main
    src.write_text(_asset(main))
    (work / PIL_EVENTS).write_text(_asset(PIL_EVENTS))
    elf = work / f"{Path(main).stem}.elf"
    cmd = ["avr-gcc", *AVR_FLAGS, f"-DN_STEPS={int(n_steps)}UL", "-I", str(work)]
    cmd += ["-o", str(elf), str(src), "-lm"]
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if res.returncode != 0 or res.stderr.strip():
        raise RuntimeError(f"{' '.join(cmd)} failed (rc {res.returncode}):\n{res.stderr}")
    return elf


def compile_firmware(
    src_dir,
    elf,
    *,
    mode: int = 0,
    n_steps: int = 10,
    rate_hz: float | None = None,
    defines: tuple = (),
) -> Path:
    """Build ``bench_main.c`` with the generated ``hsmc_controller.c`` in ``src_dir``.

    Parameters
    ----------
    mode : {0, 1}
        0: ``n_steps`` timed calls; 1: the fixed-rate loop at ``rate_hz`` for ``n_steps``
        periods (Timer1, prescaler 8: from 31 Hz to 2 MHz).
    defines : tuple of str
        More ``-D`` flags (``"-DHSMC_ESTIMATOR"``: the estimator in ``src_dir``'s
        ``hsmc_estimator.h`` in the loop).
    """
    src_dir, elf = Path(src_dir), Path(elf)
    main = elf.with_name("bench_main.c")
    main.write_text(_asset("bench_main.c"))
    main.with_name(PIL_EVENTS).write_text(_asset(PIL_EVENTS))
    defs = [f"-DN_STEPS={int(n_steps)}UL", f"-DHSMC_PIL_MODE={int(mode)}", *defines]
    if mode == 1:
        ticks = F_CPU / 8 / float(rate_hz)
        if not (2 <= ticks <= 65536):
            raise ValueError(f"rate {rate_hz} Hz is outside Timer1's range (31 Hz to 2 MHz)")
        defs.append(f"-DHSMC_PIL_RATE={float(rate_hz)!r}")
    cmd = [
        "avr-gcc",
        *AVR_FLAGS,
        *defs,
        "-I",
        str(src_dir),
        "-o",
        str(elf),
        str(src_dir / SOURCE),
        str(main),
        "-lm",
    ]
    res = subprocess.run(cmd, capture_output=True, text=True, check=False)
    if res.returncode != 0 or res.stderr.strip():
        raise RuntimeError(f"{' '.join(cmd)} failed (rc {res.returncode}):\n{res.stderr}")
    return elf


#: Flags the Debian Arduino AVR core (1.8.7) needs with avr-gcc 5.4: its WString.cpp uses
#: DECIMAL_DIG, which avr-gcc's float.h does not define in C++ (9: float's digits).
ARDUINO_CORE_FLAGS = "-DDECIMAL_DIG=9"


def arduino_available() -> str | None:
    """None when arduino-builder and the Arduino AVR core are installed, else what is missing."""
    if (
        shutil.which("arduino-builder") is None
        or not Path("/usr/share/arduino/hardware/arduino/avr").exists()
    ):
        return "needs arduino-builder and arduino-core-avr (apt-get install them)"
    return None


def build_sketch(ino, build_dir, *, pil: bool = False, trace: bool = False) -> Path:
    """Build ``ino`` for the Arduino Mega 2560 with arduino-builder; returns the ELF.

    ``pil``: with ``-DHSMC_PIL`` (sensors and motor through the simavr driver's events);
    ``trace``: with ``-DHSMC_TRACE`` (GPIOR0 marks around each period's work, for
    :func:`pins_in_the_loop`; the hardware build otherwise).
    """
    ino, build = Path(ino), Path(build_dir)
    build.mkdir(parents=True, exist_ok=True)
    ctags = '"{cmd.path}" -u --language-force=c++ -f - --c++-kinds=svpf --fields=KSTtzns '
    ctags += '--line-directives "{source_file}"'
    extra = ARDUINO_CORE_FLAGS + (" -DHSMC_PIL" if pil else "") + (" -DHSMC_TRACE" if trace else "")
    cmd = [
        "arduino-builder",
        "-compile",
        "-hardware",
        "/usr/share/arduino/hardware",
        "-tools",
        "/usr/bin",
        "-prefs",
        "tools.ctags.path=/usr/bin",
        "-prefs",
        "tools.ctags.cmd.path={path}/arduino-ctags",
        "-prefs",
        f"tools.ctags.pattern={ctags}",
        "-prefs",
        f"compiler.cpp.extra_flags={extra}",
        "-prefs",
        f"compiler.c.extra_flags={extra}",
        "-fqbn",
        "arduino:avr:mega:cpu=atmega2560",
        "-build-path",
        str(build),
        str(ino),
    ]
    res = subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=600)
    elf = build / (ino.name + ".elf")
    if res.returncode != 0 or not elf.exists():
        raise RuntimeError(f"arduino-builder failed (rc {res.returncode}):\n{res.stdout[-2000:]}")
    return elf


def symbol_addresses(elf) -> dict:
    """Data-space addresses of the firmware's ``hsmc_pil_*`` variables (from avr-nm)."""
    out = subprocess.run(["avr-nm", str(elf)], capture_output=True, text=True, check=True).stdout
    addr = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2].startswith("hsmc_pil_"):
            addr[parts[2]] = int(parts[0], 16) - 0x800000  # SRAM is mapped at 0x800000
    names = ("hsmc_pil_y", "hsmc_pil_u", "hsmc_pil_code", "hsmc_pil_overruns")
    missing = [n for n in names if n not in addr]
    if missing:
        raise RuntimeError(f"{elf} lacks the symbols {missing}")
    return {n: addr[n] for n in names}


def run(elf, work_dir, on_event, *, max_cycles: int = 10**10, until_max: bool = False) -> list:
    """Run ``elf`` in simavr, calling ``on_event(kind, cycle, values)`` at each event in order.

    At ``kind == "R"`` (a sensor read) ``on_event`` returns the state y (4,) to feed.
    ``until_max``: the firmware loops forever (the Arduino sketch); reaching ``max_cycles``
    ends the run normally. Kinds
    and values: ``B``/``E`` (a timed call begins/ends), ``R``, ``W`` (u, code, overruns),
    ``D`` (overruns); see ``simavr_driver.c``. Returns the events ``(kind, cycle, *values)``.
    """
    exe = build_driver(work_dir)
    a = symbol_addresses(elf)
    cmd = [str(exe), str(elf), MCU, str(F_CPU), str(int(max_cycles))] + [str(v) for v in a.values()]
    proc = subprocess.Popen(
        cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    events = []
    try:
        for line in proc.stdout:
            parts = line.split()
            if not parts or parts[0] not in ("B", "E", "R", "W", "D"):
                # simavr's own messages: "Loaded 32458 .text at address 0x0" is no event
                # (taken for one, it advanced the plant by the flash size in cycles)
                continue
            kind, cycle, *rest = parts
            cycle = int(cycle)
            if kind == "W":
                rest = [float(rest[0]), int(rest[1]), int(rest[2])]
            elif kind == "D":
                rest = [int(rest[0])]
            reply = on_event(kind, cycle, rest)
            if kind == "R":
                y = np.asarray(reply, float)
                proc.stdin.write(" ".join(f"{v:.9g}" for v in y) + "\n")
                proc.stdin.flush()
            events.append((kind, cycle, *rest))
    finally:
        proc.stdin.close()
        rc = proc.wait()
        err = proc.stderr.read()
        proc.stderr.close()
        proc.stdout.close()
    if rc != 0 and not (until_max and rc == 3):
        what = {3: "ran past max_cycles", 4: "stopped before reporting done"}.get(rc, "failed")
        raise RuntimeError(f"simavr run of {elf} {what} (rc {rc}): {err.strip()}")
    return events


def as_fed(states) -> np.ndarray:
    """The float32 values the firmware receives for ``states`` (through the driver's text)."""
    return np.array([[float(f"{v:.9g}") for v in y] for y in np.atleast_2d(states)], np.float32)


def run_steps(gen, states, work_dir):
    """One ``hsmc_step`` on the ATmega2560 at each of ``states`` (n, 4).

    ``hsmc_init`` takes the first state; each call then gets the next one with
    ``h = HSMC_PERIOD_S``. Returns ``(cycles, u, codes)``, each (n,): the cycles are
    simavr's, between the two GPIOR0 writes around the call (each write is one ``out``
    instruction: the count includes one cycle of it); u and the code are what the chip
    computed (u exactly: a float printed with 9 digits). The chip gets
    :func:`as_fed` of the states.
    """
    from .build import write

    states = np.atleast_2d(np.asarray(states, float))
    work = Path(work_dir)
    write(gen, work / "src", sketch_name="")
    elf = compile_firmware(work / "src", work / "bench.elf", n_steps=len(states))
    feed = iter([states[0], *states])
    events = run(elf, work, lambda kind, c, v: next(feed) if kind == "R" else None)
    begin = [e[1] for e in events if e[0] == "B"]
    end = [e[1] for e in events if e[0] == "E"]
    writes = [e for e in events if e[0] == "W"]
    u = np.array([w[2] for w in writes], np.float32)
    codes = np.array([w[3] for w in writes], int)
    return np.array(end) - np.array(begin), u, codes


def measure_cycles(gen, states, work_dir) -> np.ndarray:
    """Cycles of one ``hsmc_step`` at each of ``states`` (n, 4): :func:`run_steps`'s."""
    return run_steps(gen, states, work_dir)[0]


@dataclass
class PILResult:
    """A processor-in-the-loop run.

    Attributes
    ----------
    t_read, t_write : ndarray (n,)
        Simulated times [s] of each sensor read and of the actuator write that followed.
    y : ndarray (n, 4)
        The plant state at each read (what the firmware got).
    u : ndarray (n,)
        What the firmware wrote.
    codes : ndarray (n,)
        ``hsmc_step``'s return codes.
    overruns : int
        Periods whose step ran into the next tick (the firmware's count).
    x_final : ndarray (4,)
        The plant state at the last write.
    y_init : ndarray (4,)
        The state the firmware read for ``hsmc_init`` (before its first period).
    step_cycles : ndarray (n,)
        Cycles of each period's ``hsmc_step`` in this closed loop (between the firmware's
        events 1 and 2; empty for a firmware that does not mark them).
    """

    t_read: np.ndarray
    t_write: np.ndarray
    y: np.ndarray
    u: np.ndarray
    codes: np.ndarray
    overruns: int
    x_final: np.ndarray
    y_init: np.ndarray
    step_cycles: np.ndarray = None

    @property
    def delay(self) -> np.ndarray:
        """Sensor-to-actuator delay of each period [s]."""
        return self.t_write - self.t_read


def processor_in_the_loop(
    system, controller, x0, *, gen, t_final: float, work_dir, dt_max: float = 1e-4, elf=None
) -> PILResult:
    """The generated controller on the simulated chip, closing the loop around ``system``.

    Parameters
    ----------
    system : MechanicalSystem
        The plant (integrated with hsmc's RK4 kernel, steps of at most ``dt_max`` [s]).
    controller : Controller
        The controller ``gen`` was generated from (its law only builds the kernel).
    x0 : array_like (4,)
        The plant's initial state; u = 0 until the first write.
    gen : GeneratedC
        The generated controller; the firmware loop runs at ``gen.rate_hz``.
    t_final : float
        Simulated time [s]: ``round(t_final * rate)`` periods.
    elf : path, optional
        A firmware speaking the same events (the Arduino sketch built with ``HSMC_PIL``);
        default: ``bench_main.c`` in mode 1 (the Timer1 fixed-rate loop).

    The plant is integrated with the last written u over the simulated time up to each
    sensor read and each actuator write: the delay between them is the chip's.
    """
    from ..sim import compose, disturbance
    from .build import write

    n = int(round(t_final * gen.rate_hz))
    work = Path(work_dir)
    work.mkdir(parents=True, exist_ok=True)
    if elf is None:
        write(gen, work / "src", sketch_name="")
        elf = compile_firmware(
            work / "src", work / "pil.elf", mode=1, n_steps=n, rate_hz=gen.rate_hz
        )
    sketch = elf is not None
    dist = disturbance.make(None)
    spec = controller.spec
    k = compose.build(system.affine_kernel, spec.law, spec.advance, dist.kernel, True)
    st = {"x": np.array(x0, float), "t": 0.0, "u": 0.0}
    p = system.p
    t_r, t_w, ys, us, codes, over = [], [], [], [], [], [0]
    marks = {"B": [], "E": []}

    def advance(t):
        while st["t"] < t - 1e-15:
            h = min(dt_max, t - st["t"])
            st["x"] = np.array(k.rk4(st["t"], *st["x"], st["u"], st["u"], st["u"], h, p, dist.dp))
            st["t"] += h

    def on_event(kind, cycle, values):
        if kind in marks:
            marks[kind].append(cycle)
            return None
        advance(cycle / F_CPU)
        if kind == "R":
            t_r.append(cycle / F_CPU)
            ys.append(st["x"].copy())
            return st["x"]
        if kind == "W":
            u, code, over[0] = values
            # a non-finite u would be the firmware's fault: the plant gets none (test it)
            st["u"] = u if np.isfinite(u) else 0.0
            t_w.append(cycle / F_CPU)
            us.append(u)
            codes.append(code)
        elif kind == "D":
            over[0] = values[0]
        return None

    if sketch:
        # the sketch loops forever: run t_final of simulated time after its setup()
        run(elf, work, on_event, max_cycles=int((t_final + 0.01) * F_CPU), until_max=True)
    else:
        run(elf, work, on_event, max_cycles=int((t_final + 1.0) * F_CPU))
    m = len(t_w)
    # the first read initializes (hsmc_init), then each period reads before it writes
    reads = np.array(t_r[-m:]) if m else np.zeros(0)
    return PILResult(
        reads,
        np.array(t_w),
        np.array(ys[-m:]) if m else np.zeros((0, 4)),
        np.array(us),
        np.array(codes, int),
        int(over[0]),
        st["x"].copy(),
        np.array(ys[0]) if ys else np.full(4, np.nan),
        np.array(marks["E"]) - np.array(marks["B"][: len(marks["E"])]),
    )


#: Port and bit of the Arduino Mega 2560's digital pins (its ``pins_arduino.h``) that the
#: sketch may use for encoders (2, 3, 18-21: the external-interrupt pins), their B channels,
#: the PWM and the direction pins.
MEGA_PINS = {
    2: "E4",
    3: "E5",
    4: "G5",
    5: "E3",
    6: "H3",
    7: "H4",
    8: "H5",
    9: "H6",
    10: "B4",
    11: "B5",
    12: "B6",
    13: "B7",
    18: "D3",
    19: "D2",
    20: "D1",
    21: "D0",
}


def _periods(marks) -> tuple:
    """What the firmware's marks say (``(cycle, value)``: 1 a period's work begins, 2 it ends,
    16 + code the sketch stopped): ``(work cycles of each period, the cycle each began, the
    stop code or None, the time of the stop [s] or None)``."""
    starts = [c for c, v in marks if v == 1]
    ends = [c for c, v in marks if v == 2]
    m = min(len(starts), len(ends))
    stops = [(c, v - 16) for c, v in marks if v >= 16]
    return (
        np.array(ends[:m]) - np.array(starts[:m]),
        np.array(starts[:m]),
        stops[0][1] if stops else None,
        stops[0][0] / F_CPU if stops else None,
    )


def build_pins_driver(work_dir) -> Path:
    """Compile ``simavr_pins.c`` (the encoder and motor pins' harness) into ``work_dir``."""
    return _build_harness(work_dir, "simavr_pins.c", "hsmc_simavr_pins")


#: The compare units behind the Mega's Timer2 PWM pins (phase-correct, duty OCR / 255 in the
#: Arduino core): pin -> (TCCR2A, its COM bit, OCR2x), data addresses.
MEGA_PWM = {9: (0xB0, 5, 0xB4), 10: (0xB0, 7, 0xB3)}


def _sketch_symbols(elf, names) -> list[int]:
    """Data-space addresses of the sketch's static variables ``names`` (avr-nm)."""
    out = subprocess.run(
        ["avr-nm", "-C", str(elf)], capture_output=True, text=True, check=True
    ).stdout
    addr = {}
    for line in out.splitlines():
        parts = line.split()
        if len(parts) == 3 and parts[2] in names:
            addr[parts[2]] = int(parts[0], 16) - 0x800000
    missing = [n for n in names if n not in addr]
    if missing:
        raise RuntimeError(f"{elf} lacks the symbols {missing} (not the hsmc sketch?)")
    return [addr[n] for n in names]


def _mega_pin(pin: int) -> str:
    if pin not in MEGA_PINS:
        raise ValueError(f"pin {pin} is not one the harness maps; accepted: {sorted(MEGA_PINS)}")
    return MEGA_PINS[pin]


@dataclass
class PinsResult:
    """A run of the sketch with its real sensor path (:func:`pins_in_the_loop`).

    Attributes
    ----------
    t : ndarray (n,)
        Simulated times [s] of the harness's pauses (every ``interval_us``).
    x : ndarray (n, 4)
        The plant state at each pause.
    u : ndarray (n,)
        The torque the pins gave over the interval ending there [N m]: ``u_full`` times the
        PWM pin's high fraction, signed by the direction pin.
    position : ndarray (n, 2)
        The encoders' quadrature positions fed at each pause.
    work_cycles : ndarray (m,)
        Cycles of each period's work, read to write (GPIOR0 marks 1 to 2 of the sketch
        built with ``HSMC_TRACE``).
    period_start : ndarray (m,)
        Cycle of each period's first mark.
    stop_code : int or None
        The code of a safe stop (mark 16 + code), None if the loop ran to the end.
    t_stop : float or None
        When it stopped [s].
    counts : ndarray (n, 2)
        The sketch's own encoder counts (``count1``, ``count2`` in its SRAM) at each pause,
        before that pause's positions are fed.
    overruns : int
        The sketch's overrun counter at the end.
    writes : ndarray (k, 2)
        Each change of the pins' torque: the cycle and the new signed level (the PWM pin's
        mean level, signed by the direction pin; times ``u_full``: the torque).
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    position: np.ndarray
    work_cycles: np.ndarray
    period_start: np.ndarray
    stop_code: int | None
    t_stop: float | None
    counts: np.ndarray
    overruns: int
    writes: np.ndarray


def quadrature_position(angle, lines: int):
    """Quadrature position of an encoder of ``lines`` lines at ``angle`` [rad] (0 at 0):
    ``floor(angle 4 lines / 2 pi)``; the sketch's x2 decoding counts the A edges, half as
    many."""
    return np.floor(np.asarray(angle, float) * (4 * lines / (2 * np.pi))).astype(np.int64)


def pins_in_the_loop(
    system,
    controller,
    x0,
    *,
    elf,
    pins,
    t_final: float,
    work_dir,
    interval_us: float = 50.0,
    after_stop: float = 0.1,
    zeroed_at_equilibrium: bool = False,
) -> PinsResult:
    """The sketch on the simulated chip with its real sensor path, around ``system``.

    The harness (``simavr_pins.c``) drives the two encoders' A and B pins from the plant's
    angles x1, x3 (quadrature edges at ``pins.counts_per_rev`` lines,
    :func:`quadrature_position`; zero at the start, as the sketch assumes) and reads the
    torque back from the PWM and direction pins: ``pins.u_full`` times the PWM pin's mean
    level over each ``interval_us`` (its compare unit's duty OCR / 255 while the timer
    drives it, since simavr 1.6 does not drive compare-output pins; the pin's level
    otherwise), with the sign the direction pin gives. The plant is integrated with that
    torque over each interval (one RK4 step of the kernel). An edge reaches the chip at most
    one interval after the plant crossed it.

    Parameters
    ----------
    elf : path
        The sketch built with ``-DHSMC_TRACE`` (:func:`build_sketch` with ``trace=True``).
    pins : hsmc.codegen.arduino.Pins
        The wiring it was generated for.
    after_stop : float
        Simulated time [s] the run goes on after the sketch's safe stop (the plant then
        moves with the motor off), before it ends early.
    zeroed_at_equilibrium : bool
        The encoders were zeroed at the equilibrium and the links then moved to ``x0``: the
        pins start at ``x0``'s positions and the sketch's counts are preset to them (before
        its setup reads them), so it sees ``x0``; False: the counts start at 0 whatever
        ``x0`` (the sketch reads ``x0`` as the equilibrium).
    """
    from ..sim import compose, disturbance

    work = Path(work_dir)
    exe = build_pins_driver(work)
    interval = int(round(interval_us * 1e-6 * F_CPU))
    if interval < 16:
        raise ValueError(f"interval_us must be at least 1 us, got {interval_us}")
    names = [pins.enc1_a, pins.enc1_b, pins.enc2_a, pins.enc2_b, pins.pwm, pins.direction]
    cmd = [str(exe), str(elf), MCU, str(F_CPU), str(int(t_final * F_CPU)), str(interval)]
    cmd += [_mega_pin(n) for n in names]
    if pins.pwm not in MEGA_PWM:
        raise ValueError(f"PWM pin {pins.pwm}: the harness reads Timer2's pins {sorted(MEGA_PWM)}")
    cmd += [str(v) for v in MEGA_PWM[pins.pwm]]
    cmd += [str(v) for v in _sketch_symbols(elf, ("count1", "count2", "overruns"))]
    if zeroed_at_equilibrium:
        n0 = quadrature_position(np.asarray(x0, float)[[0, 2]], pins.counts_per_rev)
        cmd += [str(int(v)) for v in n0]
    dist = disturbance.make(None)
    spec = controller.spec
    k = compose.build(system.affine_kernel, spec.law, spec.advance, dist.kernel, True)
    p = system.p
    ran_away, stopped = False, None
    x = np.array(x0, float)
    ts, xs, us, ns, marks, counts, over, writes = [], [], [], [], [], [], [0], []
    t_prev = 0.0
    proc = subprocess.Popen(
        cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        for line in proc.stdout:
            parts = line.split()
            if not parts or parts[0] not in ("M", "P", "W"):
                continue  # simavr's own messages
            if len(parts) != (6 if parts[0] == "P" else 3):
                continue
            kind, cycle, value = parts[:3]
            if kind == "W":
                writes.append((int(cycle), float(value)))
                continue
            if kind == "M":
                marks.append((int(cycle), int(value)))
                if int(value) >= 16 and stopped is None:
                    stopped = int(cycle) / F_CPU
                continue
            counts.append((int(parts[3]), int(parts[4])))
            over[0] = int(parts[5])
            t = int(cycle) / F_CPU
            dt = t - t_prev
            u = pins.u_full * float(value) / (dt * F_CPU) if dt > 0 else 0.0
            if dt > 0:
                x = np.array(k.rk4(t_prev, *x, u, u, u, dt, p, dist.dp))
            t_prev = t
            n = quadrature_position(x[[0, 2]], pins.counts_per_rev)
            proc.stdin.write(f"{n[0]} {n[1]}\n")
            proc.stdin.flush()
            ts.append(t)
            xs.append(x.copy())
            us.append(u)
            ns.append(n)
            late = stopped is not None and t > stopped + after_stop
            if late or not np.all(np.isfinite(x)) or np.max(np.abs(x)) > 1e3:
                ran_away = True  # nothing more to learn
                break
    finally:
        if ran_away:
            proc.kill()
        proc.stdin.close()
        rc = proc.wait()
        err = proc.stderr.read()
        proc.stderr.close()
        proc.stdout.close()
    if rc != 3 and not ran_away:
        what = {4: "crashed or stopped"}.get(rc, "failed")
        raise RuntimeError(f"simavr run of {elf} {what} (rc {rc}): {err.strip()}")
    return PinsResult(
        np.array(ts),
        np.array(xs).reshape(-1, 4),
        np.array(us),
        np.array(ns).reshape(-1, 2),
        *_periods(marks),
        np.array(counts).reshape(-1, 2),
        over[0],
        np.array(writes, float).reshape(-1, 2),
    )


#: The stand sketch's four ESC compare registers (front, back, left, right): OCR3A, OCR3B,
#: OCR3C, OCR4A (data addresses; 0.5 us ticks, a pulse of OCR + 1 ticks).
STAND_OCR = (0x98, 0x9A, 0x9C, 0xA8)
#: MPU-6050 scales the stand sketch sets: LSB per g (+-2 g), LSB per deg/s (+-500 deg/s).
ACC_LSB, GYRO_LSB = 16384.0, 65.5


def build_imu_driver(work_dir) -> Path:
    """Compile ``simavr_imu.c`` (the IMU and ESC harness) into ``work_dir`` (once)."""
    return _build_harness(work_dir, "simavr_imu.c", "hsmc_simavr_imu")


def imu_raw(x) -> list[int]:
    """The MPU-6050's raw (ax, ay, az, gx, gy, gz) on the stand at state x = (roll, roll rate,
    pitch, pitch rate): gravity in body axes (the IMU at the pivot: no other acceleration)
    and the body rates of those Euler rates (yaw held), rounded to the sketch's scales and
    clipped to int16."""
    phi, dphi, th, dth = (float(v) for v in x[:4])
    acc = (-math.sin(th), math.sin(phi) * math.cos(th), math.cos(phi) * math.cos(th))
    gyro = (dphi, dth * math.cos(phi), -dth * math.sin(phi))
    raw = [a * ACC_LSB for a in acc] + [math.degrees(g) * GYRO_LSB for g in gyro]
    return [int(min(max(round(v), -32768), 32767)) for v in raw]


@dataclass
class StandResult:
    """A run of the stand sketch with its IMU and ESCs in the loop (:func:`imu_in_the_loop`).

    Attributes
    ----------
    t, x : ndarray (n,), (n, 4)
        Pause times [s] and the plant state there.
    u_roll, u_pitch : ndarray (n,)
        The torques [N m] the four ESC pulses latched by then give: arm (left - right) and
        arm (front - back); the plant gets their mean (the model's one input).
    pulses_us : ndarray (n, 4)
        The pulses [us] in the ESC registers (front, back, left, right).
    imu_reads : int
        Burst reads of ACCEL_XOUT_H the IMU model served.
    work_cycles, period_start : ndarray (m,)
        Cycles of each period's work (marks 1 to 2), and where each began.
    stop_code : int or None
        A safe stop's code (mark 16 + code), None if the loop ran on.
    t_stop : float or None
    """

    t: np.ndarray
    x: np.ndarray
    u_roll: np.ndarray
    u_pitch: np.ndarray
    pulses_us: np.ndarray
    imu_reads: int
    work_cycles: np.ndarray
    period_start: np.ndarray
    stop_code: int | None
    t_stop: float | None


def imu_in_the_loop(
    system, controller, x0, *, elf, stand, t_final: float, work_dir, interval_us: float = 250.0
) -> StandResult:
    """The stand sketch on the simulated chip with its IMU on the I2C bus and its ESCs.

    ``simavr_imu.c`` serves the MPU-6050's registers over the TWI (the sketch's own ``Wire``
    transactions: set-up, WHO_AM_I, 14-byte burst reads), the data registers from the plant
    at each ``interval_us`` (:func:`imu_raw`; the IMU's filter and noise are not modelled);
    the four ESC pulses are read from their compare registers, and an ESC takes a new pulse
    once per its period (``stand.esc_hz``). Thrust linear in the pulse (``stand.t_max``);
    the plant (one RK4 step of the kernel per interval) gets the mean of the roll and pitch
    torques, which the mixing makes equal.

    Parameters
    ----------
    elf : path
        The stand sketch built with ``-DHSMC_TRACE`` (:func:`build_sketch`).
    stand : hsmc.codegen.arduino.Stand
        The hardware it was generated for.
    """
    from ..sim import compose, disturbance

    work = Path(work_dir)
    exe = build_imu_driver(work)
    interval = int(round(interval_us * 1e-6 * F_CPU))
    if interval < 16:
        raise ValueError(f"interval_us must be at least 1 us, got {interval_us}")
    cmd = [str(exe), str(elf), MCU, str(F_CPU), str(int(t_final * F_CPU)), str(interval)]
    cmd += [str(a) for a in STAND_OCR]
    dist = disturbance.make(None)
    spec = controller.spec
    k = compose.build(system.affine_kernel, spec.law, spec.advance, dist.kernel, True)
    p = system.p
    x = np.array(x0, float)
    esc_period = 1.0 / stand.esc_hz
    latched = np.full(4, 1000.0)  # the pulses the ESCs act on (motors off at power-up)
    ts, xs, ur, up, pulses, marks = [], [], [], [], [], []
    reads = [0]
    t_prev, u = 0.0, 0.0
    proc = subprocess.Popen(
        cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    try:
        for line in proc.stdout:
            parts = line.split()
            if not parts or parts[0] not in ("M", "P") or len(parts) != (3, 7)[parts[0] == "P"]:
                continue  # simavr's own messages
            if parts[0] == "M":
                marks.append((int(parts[1]), int(parts[2])))
                continue
            t = int(parts[1]) / F_CPU
            if t > t_prev:
                x = np.array(k.rk4(t_prev, *x, u, u, u, t - t_prev, p, dist.dp))
            now = (np.array([int(v) for v in parts[2:6]]) + 1) / 2.0
            if int(t / esc_period) != int(t_prev / esc_period):  # a new ESC period began
                latched = now
            reads[0] = int(parts[6])
            thrust = stand.t_max * (np.clip(latched, 1000.0, 2000.0) - 1000.0) / 1000.0
            u_r = stand.arm * (thrust[2] - thrust[3])
            u_p = stand.arm * (thrust[0] - thrust[1])
            u = 0.5 * (u_r + u_p)
            t_prev = t
            proc.stdin.write(" ".join(str(v) for v in imu_raw(x)) + "\n")
            proc.stdin.flush()
            ts.append(t)
            xs.append(x.copy())
            ur.append(u_r)
            up.append(u_p)
            pulses.append(now)
    finally:
        proc.stdin.close()
        rc = proc.wait()
        err = proc.stderr.read()
        proc.stderr.close()
        proc.stdout.close()
    if rc != 3:
        raise RuntimeError(f"simavr run of {elf} failed (rc {rc}): {err.strip()}")
    return StandResult(
        np.array(ts),
        np.array(xs).reshape(-1, 4),
        np.array(ur),
        np.array(up),
        np.array(pulses).reshape(-1, 4),
        reads[0],
        *_periods(marks),
    )
