"""``hsmc codegen``: C99 + Arduino sketch for a design (``hsmc rate-sweep`` is in
:mod:`.rate_sweep`).

``--u-max`` means what it means in every command (docs/hardware.md, "One meaning of
--u-max"): the actuator's limit, which the C clamps at, told to the law with its
anti-windup (``--no-anti-windup``: the C clamps after a law that does not know it).
"""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path
from typing import Annotated

import typer

from ._app import app, console, fail, parse_params, print_json, warn

# the options codegen shares with simulate and rate-sweep live in .options (re-exported here
# for code that imported them from this module)
from .options import (  # noqa: F401
    CountsOpt,
    DelayOpt,
    GainsOpt,
    LimitAntiWindupOpt,
    NoiseOpt,
    OverwriteOpt,
    PlantParamOpt,
    SeedOpt,
    SingularPolicyOpt,
    TauOpt,
    UMaxOpt,
    VelocityOpt,
)
from .setup import (
    board_record,
    build_setup,
    given_on_command_line,
    imperfections,  # noqa: F401
    law_limit,
)


@app.command("codegen")
def codegen_cmd(
    ctx: typer.Context,
    system: Annotated[str, typer.Argument(help="a built-in system (hsmc systems)")],
    out: Annotated[Path, typer.Option(help="output folder (the sketch is named after it)")],
    controller: Annotated[
        str | None, typer.Option(help="pfl-smc | smc-smc (default pfl-smc, or --gains')")
    ] = None,
    param: Annotated[
        list[str] | None,
        typer.Option(help="NAME=VALUE: a gain or a model parameter baked into the C (repeatable)"),
    ] = None,
    switch: Annotated[
        str | None, typer.Option(help="sgn | sat:EPS | tanh:EPS (default sgn, or --gains')")
    ] = None,
    rate: Annotated[
        float | None, typer.Option(help="controller rate [Hz] (default 1000, or --board's)")
    ] = None,
    double: Annotated[
        bool | None,
        typer.Option(
            "--double/--float",
            help="hsmc_real is double or float (default: double, --fixed for atmega2560)",
        ),
    ] = None,
    fixed: Annotated[
        bool,
        typer.Option(
            "--fixed",
            help="the law in 32-bit fixed point, float interface (for the ATmega2560: "
            "about half the cycles of --float; overrides --double/--float)",
        ),
    ] = False,
    sketch: Annotated[bool, typer.Option(help="also write the Arduino sketch")] = True,
    target: Annotated[
        str, typer.Option(help="atmega2560 (the paper's Arduino Mega, simavr cycles) | host")
    ] = "host",
    strict: Annotated[
        bool, typer.Option(help="refuse (exit 1) when a step takes more than half the period")
    ] = False,
    u_max: UMaxOpt = None,
    check: Annotated[
        bool, typer.Option(help="compile with -Wall -Wextra -std=c99 -pedantic -Werror")
    ] = True,
    json_out: Annotated[bool, typer.Option("--json", help="print one JSON object")] = False,
    anti_windup: LimitAntiWindupOpt = True,
    singular_policy: SingularPolicyOpt = None,
    gains: GainsOpt = None,
    overwrite: OverwriteOpt = False,
    board: Annotated[
        str | None,
        typer.Option(
            metavar="NAME|FILE",
            help="take the sketch's settings from a board record: a preset (pendubot-2048) or "
            "a TOML / JSON file (docs/hardware.md): encoder counts, rate, u_max (the driver's "
            "full scale, the C's clamp, told to the law as --u-max is) and the estimator, its "
            "C traced from the simulator's",
        ),
    ] = None,
):
    """Write portable C99 for a controller (and an Arduino sketch calling it at --rate)."""
    clash = [f for f, v in (("--rate", rate), ("--u-max", u_max)) if v is not None]
    rec = board_record(board, clash, sets="the rate and the actuator")
    if rec is not None:
        if not sketch:
            fail("--board sets the sketch's settings: drop --no-sketch")
        rate, u_max = rec.rate_hz, rec.u_max
    rate = 1000.0 if rate is None else rate
    if controller not in (None, "pfl-smc", "smc-smc"):
        fail(f"codegen supports --controller pfl-smc or smc-smc, got {controller!r}")
    if not (math.isfinite(rate) and rate > 0):
        fail(f"--rate must be a positive number of Hz, got {rate}")
    # the code generator here, not at the top: `hsmc --help` and the other commands load
    # none of it (cli/_app.py)
    from .. import codegen
    from ..codegen.arduino import sketch_period_us
    from ..codegen.build import LIBRARY, file_names
    from .paths import output_dir, results_dir

    if target not in ("atmega2560", "host"):
        fail(f"--target must be atmega2560 or host, got {target!r}")
    if u_max is not None and not (math.isfinite(u_max) and u_max > 0):
        fail(f"--u-max must be a positive finite number, got {u_max}")
    output_dir(out)  # before any work: an existing file or a read-only folder is refused
    # the actuator's limit (--u-max or the board's): the C clamps at it and the law is told
    # it, its anti-windup on (conditioning zeta on the clamped u), as in simulate
    told = law_limit(u_max, anti_windup, asked=given_on_command_line(ctx, "anti_windup"))
    sysm, ctrl = build_setup(
        system,
        controller,
        parse_params(param),
        switch,
        gains_file=gains,
        **told,
        singular_policy=singular_policy,
    )
    if ctrl.name not in ("pfl-smc", "smc-smc"):
        fail(f"codegen supports pfl-smc or smc-smc, the --gains file has {ctrl.name!r}")
    # the paper's board: the fixed-point law (docs/hardware.md) unless a precision was asked
    by_default = not fixed and double is None and target == "atmega2560"
    if fixed or by_default:
        precision = "fixed"
    else:
        precision = "double" if double in (None, True) else "float"
    if target == "atmega2560" and precision == "double":
        warn(
            "avr-gcc's double is 32-bit; the --double header refuses to compile there "
            "(#error): use --fixed or --float"
        )
    try:
        gen = codegen.generate(ctrl, rate_hz=rate, precision=precision, u_max=u_max)
    except ValueError as e:
        if not by_default:
            fail(str(e))
        # a law --fixed cannot bound (the Furuta pendulum's): the chip's soft float, said so
        warn(f"{e}; generating --float instead")
        precision = "float"
        try:
            gen = codegen.generate(ctrl, rate_hz=rate, precision=precision, u_max=u_max)
        except ValueError as e2:
            fail(str(e2))
    sketch_name = None if sketch else ""
    bs = None
    if rec is not None:
        from ..codegen import board_sketch

        try:
            bs = board_sketch.settings(rec, sysm, ctrl)
        except ValueError as e:
            fail(f"--board: {e}")
    if sketch_name != "":
        try:  # the sketch's period and estimator, before its folder is made
            sketch_period_us(rate)
            if bs is not None:
                board_sketch.sketch_estimator(bs, precision)
        except ValueError as e:
            fail(str(e))
    # the folder may be the user's: none of the files written may be there already
    results_dir(out, [*file_names(gen, out, sketch_name), *([LIBRARY] if check else [])], overwrite)
    try:  # a sketch refused (its rate, say) writes nothing
        if bs is not None:
            paths = board_sketch.write(gen, out, bs, sketch_name=sketch_name)
        else:
            paths = codegen.write(gen, out, sketch_name=sketch_name)
    except ValueError as e:
        fail(str(e))
    cycles, fraction, why = None, None, None
    if target == "atmega2560" and precision != "double":
        why = codegen.avr.available()
        if why is None:
            from .. import control as _control

            x0 = _control.paper_x0(system, controller)
            states = [x0, x0, [0.0, 0.0, 0.0, 0.0]]
            import tempfile

            with tempfile.TemporaryDirectory() as work:  # the firmware build: not in --out
                c = codegen.avr.measure_cycles(gen, states, work)
                lo, hi = int(c.min()), int(c.max())
                if bs is not None:
                    # the board's estimator too: the step the sketch takes is both
                    from ..codegen.estimators_avr import estimator_cycles

                    est_c = bs.estimator_c
                    if precision == "fixed" and not isinstance(bs.estimator_fixed, str):
                        est_c = bs.estimator_fixed.source  # what the --fixed sketch carries
                    e = estimator_cycles(est_c, Path(work) / "estimator")
                    lo, hi = lo + int(e.min()), hi + int(e.max())
                    if bs.predictor_cycles is not None:  # and the delay's predictor steps
                        lo += bs.delay_periods * bs.predictor_cycles
                        hi += bs.delay_periods * bs.predictor_cycles
            cycles = {"min": lo, "max": hi}
            fraction = hi / codegen.avr.F_CPU * rate
    if fraction is not None and fraction > 0.5:
        msg = (
            f"one step takes {cycles['max']} cycles = {cycles['max'] / 16:.0f} us on the "
            f"ATmega2560, {100 * fraction:.0f} % of the {1e6 / rate:.0f} us period at "
            f"{rate:g} Hz (more than half)"
        )
        if strict:
            fail(msg + "; lower --rate or drop --strict", 1)
        warn(msg)
    compiled = None
    if check:
        try:
            compiled = str(codegen.compile_shared(out))
        except RuntimeError as e:
            fail(f"the generated C does not compile cleanly: {e}", 1)
    summary = {
        "system": gen.system,
        "controller": gen.controller,
        "precision": precision,
        "rate_hz": rate,
        "switch": gen.switch,
        "gains": gen.gains,
        "params": gen.params,
        "files": [str(p) for p in paths],
        "compiled": compiled,
        "target": target,
        "u_max": u_max,
        "limit": {
            "actuator_u_max": u_max,
            "law_u_max": ctrl.u_max,
            "anti_windup": ctrl.anti_windup,
        },
        "operations": gen.counts,
        "cycles_per_step": cycles,
        "period_fraction": fraction,
        "cycles_skipped": why,
        "fixed_bounds": None if gen.fixed_bounds is None else asdict(gen.fixed_bounds),
        "board": None
        if bs is None
        else {
            "name": rec.name,
            "counts_per_rev": 2 * bs.pins.counts_per_rev,
            "estimator": rec.estimator.describe(),
            "delay_periods": bs.delay_periods,
            # the --fixed estimator's bound on |y_i - exact_i| (None: the float one is flashed)
            "estimator_err": list(bs.estimator_fixed.err)
            if precision == "fixed" and not isinstance(bs.estimator_fixed, str)
            else None,
            "predictor": bs.predictor_c is not None,
            "predictor_cycles": bs.predictor_cycles,
        },
    }
    if json_out:
        print_json(summary)
        return
    console.print(
        f"[bold]{ctrl.spec.title}[/] for [bold]{gen.system}[/], {precision}, "
        f"{rate:g} Hz, switch {gen.switch}",
        highlight=False,
    )
    if bs is not None:
        d = rec.estimator.describe()
        what = ", ".join(f"{k}={v}" for k, v in d.items() if k != "kind")
        console.print(
            f"  board {rec.name}: {2 * bs.pins.counts_per_rev} counts/rev, u_max {u_max:g}, "
            f"estimator {d['kind']}{f' ({what})' if what else ''} (cycles below include it)",
            highlight=False,
        )
        if bs.predictor_c is not None:
            cost = (
                "not measured"
                if bs.predictor_cycles is None
                else (f"{bs.predictor_cycles:,} cycles a step, included below")
            )
            console.print(
                f"  predictor over {bs.delay_periods} period(s) of delay ({cost})",
                highlight=False,
            )
    for p in paths:
        console.print(f"  wrote {p}", highlight=False)
    if compiled:
        console.print(f"  compiled warning-free: {compiled}", highlight=False)
    ops = gen.counts
    console.print(
        f"  one step: {ops['mul']} multiplications, {ops['add']} additions, {ops['div']} "
        f"divisions, {ops['sincos']} sin/cos pairs, {ops['calls']} other calls"
        + (f", {ops['shift']} bits of shifts" if "shift" in ops else ""),
        highlight=False,
    )
    b = gen.fixed_bounds
    if b is not None:
        console.print(
            f"  fixed point: |u - exact| <= {b.u0:.2g} + {b.u_per_zeta:.3g} |zeta error| "
            f"({b.u:.2g} over the whole box); "
            + (
                f"sgn dead band |S| <= {b.dead_band[0]:.2g}" if b.dead_band else "sat: no dead band"
            ),
            highlight=False,
        )
    est_err = summary["board"]["estimator_err"] if bs is not None else None
    if est_err is not None:
        console.print(
            "  fixed-point estimator: |y - exact| <= "
            + ", ".join(f"{e:.2g}" for e in est_err)
            + " (x1..x4; the law's bound above is at the inputs it gives: "
            "codegen.generate(input_err=) carries it through, docs/hardware.md)",
            highlight=False,
        )
    if cycles:
        console.print(
            f"  ATmega2560 (simavr, 16 MHz): {cycles['min']}-{cycles['max']} cycles per step, "
            f"{100 * fraction:.0f} % of the period at {rate:g} Hz",
            highlight=False,
        )
    elif why:
        console.print(f"  cycles not measured: {why}", highlight=False)
