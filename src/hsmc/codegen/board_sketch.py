"""The encoder sketch set from a board record (:mod:`hsmc.sim.board`): what is simulated is
what is flashed.

:func:`settings` reads the record the simulator runs (``hsmc simulate --board``): the
encoders' counts per revolution (the sketch's x2 decoding: half as many lines), the
controller rate, the measurement delay (the sketch writes each command that many periods
after its read, at a tick), the actuator limit (the driver's full scale ``U_FULL``, told
to the law), the command resolution (the sketch's 255 duty steps) and the estimator, whose
C is traced from the simulator's own function (:mod:`hsmc.codegen.estimators_c`) with the
parameters the simulator designs for the same model, period and encoder steps. What the
sketch cannot carry is refused with the value and what is accepted.
"""

from __future__ import annotations

import math
import tempfile
from dataclasses import dataclass, replace
from pathlib import Path

from ..sim.board import BoardRecord, load
from ..sim.simulate import revolute_of
from .arduino import Pins, sketch
from .avr import F_CPU, available
from .build import _sketch_ident
from .build import write as write_c
from .estimators_c import estimator_source, fixed_estimator
from .predictor_c import predictor_cycles, predictor_source

#: The sketch's duty steps (analogWrite's 8 bits).
SKETCH_PWM_STEPS = 255


@dataclass(frozen=True)
class BoardSketch:
    """The sketch's settings from a board: its wiring, rate, limit and estimator C."""

    board: BoardRecord
    pins: Pins
    rate_hz: float
    u_max: float
    estimator_c: str
    delay_periods: int = 1
    #: the predictor's C (:func:`hsmc.codegen.predictor_c.predictor_source`) when the board
    #: asks for it, else None; its step's largest cost on the chip [cycles] where measured
    predictor_c: str | None = None
    predictor_cycles: int | None = None
    #: the --fixed estimator (:class:`hsmc.codegen.estimators_c.FixedEstimator`), or why
    #: there is none (the message :func:`write` raises for a --fixed law)
    estimator_fixed: object = None


def settings(board, system, controller, pins: Pins = Pins()) -> BoardSketch:
    """The encoder sketch's settings from ``board`` (a :class:`BoardRecord`, a preset name or
    a file) for ``controller`` on ``system``; ``pins``: the wiring apart from the counts and
    the full scale, which the board sets."""
    rec = load(board)
    where = f"board {rec.name!r}"
    if rec.sensor != "encoder":
        raise ValueError(
            f"{where}: the generated encoder sketch reads quadrature encoders; sensors.kind is "
            f"{rec.sensor!r} (accepted: 'encoder'; the stand sketch has its own IMU path)"
        )
    c1, c3 = rec.counts_per_rev
    if c1 != c3 or c1 is None or int(c1) % 2:
        raise ValueError(
            f"{where}: the sketch decodes both encoders x2 (every edge of channel A): "
            "counts_per_rev must be one even number for both angles, got "
            f"{list(rec.counts_per_rev)}"
        )
    if rec.u_max is None:
        raise ValueError(
            f"{where}: the sketch needs actuator.u_max (the torque at full duty), got none"
        )
    if rec.pwm_steps not in (None, SKETCH_PWM_STEPS):
        raise ValueError(
            f"{where}: the sketch drives {SKETCH_PWM_STEPS} duty steps; actuator.pwm_steps is "
            f"{rec.pwm_steps!r} (accepted: {SKETCH_PWM_STEPS} or absent)"
        )
    delay = int(round(rec.delay_s * rec.rate_hz))  # the record checks it is whole
    if delay < 1:
        raise ValueError(
            f"{where}: the sketch writes each command a whole number of periods after its "
            f"read (the work takes most of a period, so 0 is never what is flashed); delay_s "
            f"is {rec.delay_s:g} s (accepted: 1 to 255 periods of {rec.period:g} s)"
        )
    if delay > 255:
        raise ValueError(
            f"{where}: delay_s = {rec.delay_s:g} s is {delay} periods (accepted: 1 to 255)"
        )
    pred_c, pred_cycles = None, None
    if rec.predictor:
        pred_cycles = _predictor_cost(rec, controller, where)
        pred_c = predictor_source(controller.model, rec.period)
    q = 2.0 * math.pi / int(c1)
    wraps = tuple(2.0 * math.pi if r else 0.0 for r in revolute_of(system))
    src = estimator_source(rec.estimator, rec.period, controller.model, (q, q), wraps)
    try:
        fx = fixed_estimator(
            rec.estimator, rec.period, controller.model, (q, q), wraps, u_max=float(rec.u_max)
        )
    except ValueError as e:
        fx = f"{where}: {e}"
    p = replace(pins, counts_per_rev=int(c1) // 2, u_full=float(rec.u_max))
    return BoardSketch(
        rec, p, float(rec.rate_hz), float(rec.u_max), src, delay, pred_c, pred_cycles, fx
    )


def _predictor_cost(rec: BoardRecord, controller, where: str) -> int | None:
    """The predictor step's largest cost on the simulated chip [cycles] (None where avr-gcc
    and simavr are missing); refused when the delay's steps alone fill the period."""
    if available() is not None:
        return None
    with tempfile.TemporaryDirectory() as work:
        cycles = int(predictor_cycles(controller.model, rec.period, work, n=10).max())
    n = int(round(rec.delay_s * rec.rate_hz))
    share = n * cycles / (F_CPU * rec.period)
    if share >= 1.0:
        raise ValueError(
            f"{where}: predictor = true: one predictor step (RK4 on the controller's model, "
            f"float, hsmc.codegen.predictor_c) takes {cycles:,} cycles = "
            f"{cycles / F_CPU * 1e3:.2f} ms on the ATmega2560 (simavr); a delay of {n} "
            f"period(s) needs {n} each period, {share:.2f} times the {rec.period * 1e3:g} ms "
            "period before the estimator and the law: the sketch would overrun (accepted: "
            "false, or a rate at which the steps fit)"
        )
    return cycles


def sketch_estimator(bs: BoardSketch, precision: str) -> str:
    """The C of the board's estimator for a law of ``precision``: the ``--fixed`` law gets
    the fixed-point estimator, or ValueError saying why there is none."""
    if precision != "fixed":
        return bs.estimator_c
    if isinstance(bs.estimator_fixed, str):
        raise ValueError(bs.estimator_fixed)
    return bs.estimator_fixed.source


def write(gen, out_dir, bs: BoardSketch, sketch_name: str | None = None) -> list[Path]:
    """The C files of ``gen`` and the sketch with ``bs``'s settings (as
    :func:`hsmc.codegen.build.write`); ``gen`` must run at the board's rate."""
    if abs(gen.rate_hz - bs.rate_hz) > 1e-9 * bs.rate_hz:
        raise ValueError(
            f"the controller was generated at {gen.rate_hz:g} Hz, the board runs at "
            f"{bs.rate_hz:g} Hz"
        )
    out = Path(out_dir)
    ident = _sketch_ident(out, sketch_name)
    text = None
    if ident:  # made first: a sketch refused leaves no file written
        text = sketch(
            gen,
            ident,
            bs.pins,
            estimator=sketch_estimator(bs, gen.precision),
            delay_periods=bs.delay_periods,
            predictor=bs.predictor_c,
        )
    paths = write_c(gen, out, sketch_name="")
    if text is not None:
        path = out / f"{ident}.ino"
        path.write_text(text)
        paths.append(path)
    return paths
