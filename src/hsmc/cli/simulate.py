"""``hsmc systems`` and ``hsmc simulate``."""

from __future__ import annotations

from typing import Annotated

import typer

from ._app import EXIT_FAILED, app, console, err_console, fail, print_json, wrote
from .format import num
from .options import (
    ControllerOpt,
    ControlPeriodOpt,
    CountsOpt,
    DelayOpt,
    DisturbanceOpt,
    DtOpt,
    GainsOpt,
    JsonOpt,
    LimitAntiWindupOpt,
    NoiseOpt,
    NoiseSeedOpt,
    OverwriteOpt,
    ParamOpt,
    PlantParamOpt,
    PlotOpt,
    SingularPolicyOpt,
    SwitchOpt,
    TauOpt,
    TFinalOpt,
    UMaxOpt,
    VelocityOpt,
    X0Opt,
)
from .paths import FIGURE_SUFFIXES, output_file
from .setup import (
    board_record,
    build_loops_ahead,
    build_setup,  # noqa: F401  (re-exported: commands of other modules use it)
    check_plant_params,
    given_on_command_line,
    imperfections,
    law_limit,
    warn_singular_approach,
)


@app.command("systems")
def systems_cmd(
    json_out: JsonOpt = False,
    applicability: Annotated[
        bool,
        typer.Option(
            help="for each system: does the method apply (controllability, placement at "
            "real and complex poles, A_nominal, singular sets) and why not"
        ),
    ] = False,
):
    """List the built-in systems: parameters with units, coordinates, conventions, sources.

    State: x1 is the outer-loop coordinate (the method divides by g1, so g1 != 0 near the
    equilibrium), x3 the other, each measured from the equilibrium; x2, x4 their rates.
    Units: rad, rad/s for angles, m, m/s for translations."""
    from rich.table import Table

    from .. import systems

    if applicability:
        _applicability(json_out)
        return
    rows = []
    for n in systems.names():
        r = systems.get(n).summary()
        phys = systems.PHYSICAL.get(n)
        if phys is not None:
            r["physical_parametrization"] = {
                "units": dict(phys.units),
                "defaults": dict(phys.defaults),
                "text": phys.text,
            }
        rows.append(r)
    if json_out:
        print_json(rows)
        return
    for r in rows:
        table = Table(title=f"{r['name']}: {r['description']}", show_header=True)
        table.add_column("parameter")
        table.add_column("value", justify="right")
        table.add_column("unit")
        for k, v in r["params"].items():
            table.add_row(k, f"{v:g}", r["units"].get(k, ""))
        console.print(table)
        state = ", ".join(f"{s['name']} = {s['coordinate']} [{s['unit']}]" for s in r["state"])
        console.print(f"  state: {state}", highlight=False, markup=False)
        console.print(f"  {r['conventions']}", highlight=False, markup=False)
        console.print(f"  values: {r['source']}", highlight=False, markup=False)
        phys = r.get("physical_parametrization")
        if phys:
            names = ", ".join(f"{k} [{u}]" for k, u in phys["units"].items())
            console.print(
                f"  physical parameters (instead of the lumped): {names}",
                highlight=False,
                markup=False,
            )
            console.print(f"    {phys['text']}", highlight=False, markup=False)


def _applicability(json_out: bool) -> None:
    from rich.table import Table

    from .. import systems
    from ..design import applicability

    rows = [applicability(systems.get(n)) for n in systems.names()]
    if json_out:
        print_json(rows)
        return
    table = Table(title="where the method applies (docs/systems.md)")
    for col in (
        "system",
        "x1 / x3",
        "collocated",
        "ctrb rank",
        "placement real / complex",
        "default design",
        "A_nominal",
        "singular sets",
        "applies",
    ):
        table.add_column(col)
    for r in rows:
        d = r["default_design"]
        design = (
            f"alpha={d['alpha']:.4g}, c1={d['c1']:.4g}, c2={d['c2']:.4g} ({d['source']})"
            if d
            else "none"
        )
        sing = "; ".join(f"{v['text']}" for v in (r["singular"] or {}).values())
        table.add_row(
            r["system"],
            f"{r['x1']} / {r['x3']}",
            "yes" if r["collocated"] else "no",
            str(r["controllability_rank"]),
            " / ".join(
                "yes" if r[k]["feasible"] else "no" for k in ("placement_real", "placement_complex")
            ),
            design,
            "Hurwitz" if r["hurwitz"] else "NOT Hurwitz",
            sing or "-",
            "yes" if r["applies"] else "no: " + "; ".join(r["reasons"]),
        )
    console.print(table)


#: The options of ``simulate`` a result file restores (``--from``), by parameter name.
RERUN_INPUTS = (
    "system",
    "controller",
    "x0",
    "x1d0",
    "dx1d0",
    "t_final",
    "dt",
    "control_period",
    "switch",
    "disturbance",
    "param",
    "method",
    "plant_param",
    "noise",
    "counts_per_rev",
    "velocity",
    "delay",
    "u_max",
    "tau",
    "seed",
    "anti_windup",
    "singular_policy",
    "gains",
    "record_every",
    "board",
)

#: The options a board sets (``--board``): given with it they are refused.
BOARD_SETS = {
    "control_period": "--control-period",
    "noise": "--noise",
    "counts_per_rev": "--counts-per-rev",
    "delay": "--delay",
    "u_max": "--u-max",
    "tau": "--tau",
}


def _board(o: dict):
    """The ``--board`` record (None without one), or exit 2: a bad board, or options the
    board sets given beside it."""
    if o.get("board") is None:
        return None
    clash = [flag for name, flag in BOARD_SETS.items() if o.get(name) not in (None, 0, 0.0)]
    if o.get("velocity") not in (None, "measured"):
        clash.append("--velocity")
    rec = board_record(o["board"], clash)
    if o.get("seed"):  # --seed: another draw of the board's noise
        import dataclasses

        rec = dataclasses.replace(rec, seed=o["seed"])
    return rec


def _load_inputs(path, ctx: typer.Context) -> dict:
    """The ``inputs`` of a ``simulate --json`` result, each checked as the command line
    checks its option (:func:`_from_value`); the file is read by :func:`hsmc.files.read_json`
    (parsed as JSON, never evaluated)."""
    from ..files import FileRefused, read_json

    try:
        doc = read_json(path, "--from")
    except FileRefused as e:
        fail(str(e))
    inputs = doc.get("inputs") if isinstance(doc, dict) else None
    if not isinstance(inputs, dict):
        fail(f"--from {str(path)!r} holds no 'inputs' object (write one with simulate --json)")
    unknown = sorted(set(inputs) - set(RERUN_INPUTS))
    if unknown:
        fail(f"--from {str(path)!r}: unknown inputs {unknown}; accepted: {list(RERUN_INPUTS)}")
    options = {p.name: p for p in ctx.command.params}
    return {name: _from_value(ctx, options[name], value, path) for name, value in inputs.items()}


def _json_kind(kind) -> tuple[tuple[type, ...], str]:
    """The JSON types a value of the click type ``kind`` may have in a ``--from`` file."""
    name = getattr(kind, "name", "")
    if name == "boolean":
        return (bool,), "true or false"
    if name in ("integer", "int"):
        return (int,), "a whole number"
    if name == "float":
        return (int, float), "a number"
    return (str,), "a string"


def _from_value(ctx: typer.Context, option, value, path):
    """One ``--from`` input as the command line would have given it: of the JSON type the
    option's click type reads, then converted by that very type (the CLI's validator), so a
    value is refused as ``--NAME VALUE`` would be. ``param`` and ``plant_param`` may be an
    object of name -> number (as ``--json`` writes them): they become ``NAME=VALUE`` items
    for ``parse_params``."""
    where = f"--from {str(path)!r}: {option.name}"
    if value is None:
        if option.required or option.default is not None:
            fail(f"{where} is null; give a value (or leave it out)")
        return None
    if option.multiple and isinstance(value, dict):
        for k, v in value.items():
            if isinstance(v, bool) or not isinstance(v, int | float):
                fail(f"{where}: {k} = {v!r} is not a number")
        value = [f"{k}={v}" for k, v in value.items()]
    items = value
    if option.multiple or option.nargs != 1:
        if not isinstance(value, list):
            fail(f"{where}: {value!r} is not a list")
        if option.nargs != 1 and len(value) != option.nargs:
            fail(f"{where}: {option.nargs} values needed, got {len(value)}")
    else:
        items = [value]
    kinds = getattr(option.type, "types", None) or [option.type]  # a Tuple's, or the one
    for i, item in enumerate(items):
        ok, what = _json_kind(kinds[min(i, len(kinds) - 1)])
        if isinstance(item, bool) != (ok == (bool,)) or not isinstance(item, ok):
            fail(f"{where}: {item!r} is not {what}")
    try:
        return option.type_cast_value(ctx, value)
    except typer.BadParameter as e:
        fail(f"{where}: {e.message}")


@app.command("simulate")
def simulate_cmd(
    ctx: typer.Context,
    system: Annotated[
        str | None,
        typer.Argument(help="a built-in system (hsmc systems), or --from"),
    ] = None,
    controller: ControllerOpt = None,
    x0: X0Opt = None,
    x1d0: Annotated[float | None, typer.Option(help="x5(0) = x1d(0) [rad] (default x1(0))")] = None,
    dx1d0: Annotated[
        float | None, typer.Option(help="x6(0) = x1d'(0) [rad/s] (default x2(0))")
    ] = None,
    t_final: TFinalOpt = 10.0,
    dt: DtOpt = 1e-4,
    control_period: ControlPeriodOpt = None,
    switch: SwitchOpt = None,
    disturbance: DisturbanceOpt = "none",
    param: ParamOpt = None,
    method: Annotated[
        str, typer.Option(help="rk4 | RK45 | LSODA ... (adaptive: smooth switching only)")
    ] = "rk4",
    plot: PlotOpt = None,
    overwrite: OverwriteOpt = False,
    json_out: JsonOpt = False,
    plant_param: PlantParamOpt = None,
    noise: NoiseOpt = None,
    counts_per_rev: CountsOpt = None,
    velocity: VelocityOpt = "measured",
    delay: DelayOpt = 0,
    u_max: UMaxOpt = None,
    tau: TauOpt = 0.0,
    seed: NoiseSeedOpt = 0,
    anti_windup: LimitAntiWindupOpt = True,
    singular_policy: SingularPolicyOpt = None,
    gains: GainsOpt = None,
    record_every: Annotated[
        int,
        typer.Option(help="record every K-th sample and the last (bounds a long run's memory)"),
    ] = 1,
    board: Annotated[
        str | None,
        typer.Option(
            metavar="NAME|FILE",
            help="run the board's loop: a preset (ideal, pendubot-2048, stand-imu) or a TOML "
            "/ JSON board file (docs/hardware.md): its sensors, estimator, rate, delay and "
            "actuator; the law is told its u_max (anti-windup on). Status converged: both "
            "angles held within the board's resolution band over the last 2 s",
        ),
    ] = None,
    from_: Annotated[
        str | None,
        typer.Option(
            "--from",
            metavar="RESULT.json",
            help="rerun the result a `simulate --json` wrote (options given here override)",
        ),
    ] = None,
):
    """Simulate a closed loop; exit 0 if it converged or finished, 1 if singular or diverged.

    The board's imperfections (--noise, --counts-per-rev, --velocity, --delay, --u-max, --tau,
    --seed; docs/hardware.md) run the sampled-data loop of hsmc.sim.hardware. The JSON
    result holds every input under "inputs": `hsmc simulate --from RESULT.json` reruns it.
    """
    given = dict(locals())
    # --anti-windup typed without a limit is refused (it is the default with one)
    given["anti_windup_asked"] = given_on_command_line(ctx, "anti_windup")
    if from_ is not None:
        for name, value in _load_inputs(from_, ctx).items():
            source = ctx.get_parameter_source(name)
            if getattr(source, "name", None) != "COMMANDLINE":  # the command line wins
                given[name] = value
    if given["system"] is None:
        fail("give a SYSTEM (hsmc systems lists them) or --from RESULT.json")
    _run(given)


def _run(o: dict):
    """``simulate`` with its options in the dict ``o`` (parameter names as keys)."""
    # here, not at the top: the engine (NumPy and hsmc.sim, about 0.13 s), which `hsmc
    # --help` and the other commands' parsing do not need (setup.py's docstring)
    from .. import control
    from ..sim import check_x0
    from ..sim import disturbance as disturbances
    from ..sim import simulate as run_simulation
    from ._app import parse_params

    plot = output_file(o["plot"], "--plot", FIGURE_SUFFIXES, overwrite=o["overwrite"])
    rec = _board(o)
    if rec is None:
        imp = imperfections(
            o["noise"], o["counts_per_rev"], o["velocity"], o["delay"], o["u_max"], o["tau"],
            o["seed"],
        )  # fmt: skip
    else:
        imp = None
    params = parse_params(o["param"])
    plant = parse_params(o["plant_param"], "--plant-param")
    # the actuator's limit (--u-max or the board's) is told to the law, its anti-windup on
    limit = rec.u_max if rec is not None else o["u_max"]
    told = law_limit(limit, o["anti_windup"], asked=o.get("anti_windup_asked", False))
    o["anti_windup"] = told["anti_windup"]
    sysm, ctrl = build_setup(
        o["system"],
        o["controller"],
        params,
        o["switch"],
        gains_file=o["gains"],
        **told,
        singular_policy=o["singular_policy"],
    )
    lumped_plant = check_plant_params(sysm, plant)
    x0 = o["x0"]
    if x0 is None:
        x0 = control.paper_x0(o["system"], ctrl.name)
    try:
        x0 = check_x0(list(x0)).tolist()
        dist = disturbances.parse(o["disturbance"])
        build_loops_ahead()
        traj = run_simulation(
            sysm,
            ctrl,
            x0,
            t_final=o["t_final"],
            dt=o["dt"],
            control_period=o["control_period"],
            x1d0=o["x1d0"],
            dx1d0=o["dx1d0"],
            disturbance=dist,
            method=o["method"],
            imperfections=imp,
            plant_params=lumped_plant or None,
            record_every=o["record_every"],
            board=rec,
        )
    except ValueError as e:
        fail(str(e))
    near = warn_singular_approach(sysm, ctrl, traj)
    summary = traj.summary()
    summary["gains"] = ctrl.gains
    summary["limit"] = {"actuator_u_max": limit, "law_u_max": ctrl.u_max,
                        "anti_windup": ctrl.anti_windup}  # fmt: skip
    summary["disturbance"] = dist.describe()
    if imp is not None:
        summary["imperfections"] = imp.describe()
    if rec is not None:
        summary["board"] = rec.describe()
        summary["imperfections"] = rec.imperfections().describe()
        if "band" in traj.info:
            summary["band"] = traj.info["band"]
    if near is not None:
        summary["closest_singular"] = near
    summary["inputs"] = {
        "system": o["system"],
        "controller": ctrl.name,
        "x0": x0,
        "x1d0": o["x1d0"],
        "dx1d0": o["dx1d0"],
        "t_final": o["t_final"],
        "dt": o["dt"],
        "control_period": o["control_period"],
        "switch": str(ctrl.switch),
        "disturbance": o["disturbance"],
        "param": params,
        "method": o["method"],
        "plant_param": plant,
        "noise": o["noise"],
        "counts_per_rev": o["counts_per_rev"],
        "velocity": o["velocity"],
        "delay": o["delay"],
        "u_max": o["u_max"],
        "tau": o["tau"],
        "seed": o["seed"],
        "anti_windup": o["anti_windup"],
        "singular_policy": o["singular_policy"],
        "gains": o["gains"],
        "record_every": o["record_every"],
        "board": o.get("board"),
    }
    if plot is not None:
        import matplotlib

        matplotlib.use("Agg")
        traj.plot().savefig(plot, dpi=120)
        summary["plot"] = str(plot)
    json_out = o["json_out"]
    if json_out:
        print_json(summary)
    else:
        from rich.markup import escape
        from rich.table import Table

        console.print(
            f"[bold]{escape(o['system'])}[/] with [bold]{escape(ctrl.spec.title)}[/]: "
            f"[bold]{traj.status}[/] ({escape(traj.reason)})"
        )
        console.print(f"  design: {ctrl.design_source}", highlight=False, markup=False)
        console.print(f"  plant: {getattr(sysm, 'source', '')}", highlight=False, markup=False)
        if rec is not None:
            b1, b3 = rec.band
            console.print(
                f"  board: {rec.name} ({rec.rate_hz:g} Hz, estimator {rec.estimator.kind}); "
                f"resolution band |x1| <= {b1:.3g}, |x3| <= {b3:.3g} rad ({rec.band_rule}) "
                "over the last 2 s",
                highlight=False,
                markup=False,
            )
        m = traj.metrics()
        u_unit, x_units = sysm.input_unit, list(sysm.state_units)
        table = Table()
        table.add_column(escape("metric [unit]"))
        table.add_column("value")
        for k, unit in (
            ("settling_time", "s"),
            ("max_abs_u", u_unit),
            ("control_energy", f"({u_unit})^2 s"),
            ("chattering", f"{u_unit}/s"),
        ):
            table.add_row(escape(f"{k.replace('_', ' ')} [{unit}]"), num(m[k]))
        # the integral of |x| dt: rad s for an angle, rad for a rate
        iae_units = ", ".join(u[:-2] if u.endswith("/s") else f"{u} s" for u in x_units)
        table.add_row(escape(f"iae of x1..x4 [{iae_units}]"), ", ".join(num(v) for v in m["iae"]))
        names = [f"x{i + 1}" for i in range(len(traj.final_state))]
        units = (x_units + x_units[:2])[: len(names)]  # x5, x6: x1d, x1d' in x1's units
        table.add_row(
            escape(f"final state {names[0]}..{names[-1]} [{', '.join(units)}]"),
            ", ".join(num(v, 3) for v in traj.final_state),
        )
        if near is not None:
            d = near["distance"]
            when = "" if near["t"] is None else f" at t = {near['t']:.3g} s"
            table.add_row(
                escape("closest to singular set [rad, s]"),
                "farther than 0.2 rad" if d == float("inf") else f"{d:.3g} rad (x1, x3){when}",
            )
        console.print(table)
    if plot is not None:
        wrote(plot, "plot", json_out=json_out)
    if not traj.ok:
        err_console.print(f"{traj.status}: {traj.reason}", markup=False)
        raise typer.Exit(EXIT_FAILED)
