"""``hsmc design`` (check or place an inner-loop design) and ``hsmc remark4`` (poles vs the
singular set)."""

from __future__ import annotations

import math
from typing import Annotated

import typer
from rich.markup import escape

from ._app import EXIT_FAILED, app, console, err_console, fail, parse_params, print_json, wrote
from .options import JsonOpt, OverwriteOpt, PlotOpt, SystemArg
from .paths import FIGURE_SUFFIXES, output_file

_DEFAULT_SCALES = (0.25, 0.5, 1.0, 2.0, 4.0, 8.0)


def _parse_pole(text: str, what: str = "--poles") -> complex:
    try:
        z = complex(text.replace(" ", "").replace("i", "j"))
    except ValueError:
        fail(f"{what}: {text!r} is not a number; write complex poles as -4+2j")
    if not (math.isfinite(z.real) and math.isfinite(z.imag)):
        fail(f"{what}: {text!r} is not finite")
    return z


def _system(name: str, param: list[str] | None):
    from .. import systems
    from ..systems.checks import check_physical

    params = parse_params(param)
    try:
        system = systems.get(name, **params)
        if params:
            check_physical(system)
        return system
    except ValueError as e:
        fail(str(e))


def _fmt(z) -> str:
    z = complex(z)
    return f"{z.real:.4f}" if z.imag == 0 else f"{z.real:.4f}{z.imag:+.4f}j"


def _paper_outer(system_name: str) -> dict:
    """The default outer loops of both theorems for this system, with their poles."""
    from .. import control

    out = {}
    for ctrl, keys in (("pfl-smc", ("k1", "k2")), ("smc-smc", ("c_outer", "k_outer"))):
        from ..design.defaults import OUTER

        entry = control.DEFAULTS.get((ctrl, system_name))
        g = entry[0] if entry is not None else OUTER[ctrl]
        if ctrl == "pfl-smc":
            k1, k2 = g["k1"], g["k2"]
            disc = complex(k2 * k2 - 4 * k1) ** 0.5
            poles = [(-k2 + disc) / 2, (-k2 - disc) / 2]
        else:
            poles = [complex(-g["c_outer"]), complex(-g["k_outer"])]
        out[ctrl] = {**{k: g[k] for k in keys}, "poles": [[p.real, p.imag] for p in poles]}
    return out


def _outer_from_poles(poles: list[complex]) -> dict:
    from .. import design

    out = {}
    try:
        k1, k2 = design.outer_pfl_gains(poles)
        out["pfl-smc"] = {"k1": k1, "k2": k2}
    except ValueError as e:
        out["pfl-smc"] = {"error": str(e)}
    try:
        c_outer, k_outer = design.outer_smc_gains(poles)
        out["smc-smc"] = {"c_outer": c_outer, "k_outer": k_outer}
    except ValueError as e:
        out["smc-smc"] = {"error": str(e)}
    for v in out.values():
        v["poles"] = [[p.real, p.imag] for p in poles]
    return out


@app.command("design")
def design_cmd(
    system: SystemArg,
    poles: Annotated[
        tuple[str, str, str] | None,
        typer.Option(help="place A_nominal's eigenvalues: P1 P2 P3 (complex as -4+2j, in pairs)"),
    ] = None,
    alpha: Annotated[float | None, typer.Option(help="check this design: alpha")] = None,
    c1: Annotated[float | None, typer.Option(help="check this design: c1")] = None,
    c2: Annotated[float | None, typer.Option(help="check this design: c2")] = None,
    mu2: Annotated[
        float, typer.Option(help="Corollary 1: bound on |d d2/d x3| for the robust conditions (45)")
    ] = 0.0,
    outer_poles: Annotated[
        tuple[str, str] | None,
        typer.Option(
            help="outer-loop poles P1 P2 -> k1, k2 (Theorem 1) and c_outer, k_outer (Theorem 2)"
        ),
    ] = None,
    x0: Annotated[
        tuple[float, float, float, float] | None,
        typer.Option(
            help="an initial state X1 X2 X3 X4 to measure against the singular sets "
            "(default: the paper's)"
        ),
    ] = None,
    param: Annotated[
        list[str] | None, typer.Option(help="NAME=VALUE: a system parameter (repeatable)")
    ] = None,
    plot: PlotOpt = None,
    overwrite: OverwriteOpt = False,
    json_out: JsonOpt = False,
):
    """Check an inner-loop design (10), (26), (45), or place it from three eigenvalues.

    Without --poles or --alpha/--c1/--c2 it checks the paper's design for SYSTEM.

    Exit 0: the design satisfies the conditions; 1: it does not (inner conditions, or outer
    poles that give no valid outer loop), or no real positive placement.

    Exit 2: bad input.
    """
    from .. import control, design

    plot = output_file(plot, "--plot", FIGURE_SUFFIXES, overwrite=overwrite)
    explicit = [v is not None for v in (alpha, c1, c2)]
    if any(explicit) and not all(explicit):
        fail("give all of --alpha, --c1, --c2, or none of them")
    for option, value in (("--alpha", alpha), ("--c1", c1), ("--c2", c2)):
        if value is not None and not math.isfinite(value):
            fail(f"{option} must be a finite number, got {value}")
    outer = None
    if outer_poles is not None:
        outer = [_parse_pole(p, "--outer-poles") for p in outer_poles]
    sysm = _system(system, param)
    if poles is not None and any(explicit):
        fail("give either --poles or --alpha/--c1/--c2, not both")
    if not (math.isfinite(mu2) and mu2 >= 0):
        fail(f"--mu2 must be a finite number >= 0, got {mu2}")
    placements = None
    if poles is not None:
        try:
            wanted = design.check_poles([_parse_pole(p) for p in poles], 3, stable=True)
        except ValueError as e:
            fail(str(e))
        try:
            placements = design.place(sysm, wanted)
        except ValueError as e:
            if json_out:
                print_json(
                    {
                        "system": system,
                        "poles": [[p.real, p.imag] for p in wanted],
                        "placements": [],
                        "error": str(e),
                    }
                )
            fail(str(e), EXIT_FAILED)
        good = [p for p in placements if p.positive]
        if not good:
            reason = (
                f"no placement of {[_fmt(p) for p in wanted]} on {system} has positive "
                "alpha, c1, c2; real solutions: "
                + "; ".join(
                    f"alpha={p.alpha:.6g}, c1={p.c1:.6g}, c2={p.c2:.6g}" for p in placements
                )
            )
            if json_out:
                print_json(
                    {
                        "system": system,
                        "poles": [[p.real, p.imag] for p in wanted],
                        "placements": [p.to_dict() for p in placements],
                        "error": reason,
                    }
                )
            fail(reason, EXIT_FAILED)
        chosen = good[0]
        a_, c1_, c2_ = chosen.alpha, chosen.c1, chosen.c2
        source = "placed at " + ", ".join(_fmt(p) for p in wanted)
    elif all(explicit):
        a_, c1_, c2_ = alpha, c1, c2
        source = "given"
    else:
        from ..design.defaults import is_paper_plant, placed_inner

        entry = control.DEFAULTS.get(("pfl-smc", system))
        if entry is not None and is_paper_plant(sysm):
            g = entry[0]
            a_, c1_, c2_ = g["alpha"], g["c1"], g["c2"]
            source = f"paper design; {entry[2]}"
        else:
            # the default design that belongs to this plant (design/defaults.py)
            try:
                g, source = placed_inner(sysm)
            except ValueError as e:
                fail(str(e), EXIT_FAILED)
            a_, c1_, c2_ = g["alpha"], g["c1"], g["c2"]
    if x0 is not None:
        x0s = [list(x0)]
    else:
        x0s = []
        for ctrl in ("pfl-smc", "smc-smc"):
            try:
                cand = list(control.paper_x0(system, ctrl))
            except ValueError:
                continue
            if cand not in x0s:
                x0s.append(cand)
    try:
        report = design.design_report(sysm, a_, c1_, c2_, mu2, x0s=x0s, source=source)
    except ValueError as e:
        fail(str(e), EXIT_FAILED)
    if placements is not None:
        report["placements"] = [p.to_dict() for p in placements]
    if outer is not None:
        report["outer"] = _outer_from_poles(outer)
        # the verdict covers the outer loop asked for: poles that give no valid outer gains
        # fail the design (a theorem without a valid outer loop is not a design)
        bad = {k: o["error"] for k, o in report["outer"].items() if "error" in o}
        if bad:
            report["ok"] = False
            report["failures"] = list(report.get("failures", [])) + [
                f"outer loop {k}: {why}" for k, why in bad.items()
            ]
    else:
        report["outer"] = _paper_outer(system)
    if plot is not None:
        _plot(sysm, a_, x0s, plot)
        report["plot"] = str(plot)
    if json_out:
        print_json(report)
    else:
        _print_report(report)
    if plot is not None:
        wrote(plot, "singular sets", json_out=json_out)
    if not report["ok"]:
        for line in report["failures"]:
            err_console.print(line, markup=False)
        raise typer.Exit(EXIT_FAILED)


def _plot(sysm, alpha, x0s, path):
    import matplotlib

    from .. import design

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 5))
    design.plot_singular_sets(
        sysm, alpha, ax=ax, x1_range=(-2, 2), x3_range=(-2, 2), states=x0s or None
    )
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def _yes(flag: bool) -> str:
    return "[green]pass[/]" if flag else "[bold red]FAIL[/]"


def _print_report(r: dict) -> None:
    from rich.table import Table

    console.print(
        f"[bold]{escape(r['system'])}[/]: alpha = {r['alpha']:.6g}, c1 = {r['c1']:.6g}, "
        f"c2 = {r['c2']:.6g}  ({escape(r['source'])})",
    )
    for p in r.get("placements", [])[1:]:
        console.print(
            f"  other real solution: alpha = {p['alpha']:.6g}, c1 = {p['c1']:.6g}, "
            f"c2 = {p['c2']:.6g} ({'positive' if p['positive'] else 'not positive'})",
            highlight=False,
        )
    a = ", ".join(f"a{i + 1} = {v:.6g}" for i, v in enumerate(r["a"]))
    console.print(f"  A_nominal (10): {a}", highlight=False)
    eig = ", ".join(_fmt(complex(re, im)) for re, im in r["eigenvalues"])
    console.print(
        f"  eigenvalues: {eig}  -> "
        + ("Hurwitz" if r["hurwitz"] else "[bold red]NOT Hurwitz: (10) fails[/]"),
        highlight=False,
    )
    t = Table(title=f"Routh-Hurwitz (26) and robust (45) with mu2 = {r['mu2']:g}")
    for col in ("", "condition", "value", "(26)", "(45) bound", "(45)"):
        t.add_column(col)
    for c, rc in zip(r["routh_hurwitz"], r["robust"], strict=True):
        t.add_row(
            c["name"],
            c["expression"],
            f"{c['value']:.6g}",
            _yes(c["pass"]),
            f"{rc['relation']} {rc['bound']:.6g}",
            _yes(rc["pass"]),
        )
    console.print(t)
    m = r["max_mu2"]
    console.print(
        "  largest mu2 tolerated (45): " + (f"{m:.6g}" if m is not None else "none: (26) fails"),
        highlight=False,
    )
    console.print("  singular sets (zero velocities, (x1, x3) plane):")
    for s in r["singular"].values():
        d = s["distance_from_equilibrium"]
        console.print(
            f"    {s['expression']}: {s['text']}; distance from the equilibrium "
            + (f"{d:.4f} rad" if math.isfinite(d) else "inf"),
            markup=False,
        )
    for s in r["initial_states"]:
        d = s["distance"]
        warn = " [bold yellow](close: the law blows up there)[/]" if d < 0.2 else ""
        console.print(
            escape(f"    x0 = {s['x0']}: distance ")
            + (f"{d:.4f} rad" if math.isfinite(d) else "inf")
            + warn,
        )
    rank = r["controllability_rank"]
    if r["controllable"]:
        console.print(f"  linearization: controllable (rank {rank} of 4)", highlight=False)
    else:
        modes = ", ".join(_fmt(complex(*m)) for m in r["uncontrollable_modes"])
        console.print(
            f"  linearization: [bold red]NOT controllable[/] (rank {rank} of 4; "
            f"uncontrollable modes {modes})",
            highlight=False,
        )
    for ctrl, o in r.get("outer", {}).items():
        if "error" in o:
            console.print(
                f"  outer loop {ctrl}: [bold red]invalid[/]: {escape(o['error'])}",
            )
            continue
        gains = ", ".join(f"{k} = {v:.6g}" for k, v in o.items() if k != "poles")
        poles = ", ".join(_fmt(complex(*p)) for p in o["poles"])
        console.print(f"  outer loop {ctrl}: {gains} (poles {poles})", highlight=False)
    console.print(
        "  verdict: " + ("[green]design OK[/]" if r["ok"] else "[bold red]design fails[/]"),
        highlight=False,
    )


@app.command("remark4")
def remark4_cmd(
    system: SystemArg,
    poles: Annotated[
        tuple[str, str, str], typer.Option(help="base eigenvalues P1 P2 P3 of A_nominal")
    ] = ("-7", "-8", "-9"),
    scale: Annotated[
        list[float] | None,
        typer.Option(
            help="multiply the base poles by this factor (repeatable; default 0.25 ... 8)"
        ),
    ] = None,
    param: Annotated[
        list[str] | None, typer.Option(help="NAME=VALUE: a system parameter (repeatable)")
    ] = None,
    samples: Annotated[
        int,
        typer.Option(
            help="measure each design: N initial states of the box (0: the distance only)"
        ),
    ] = 1000,
    controller: Annotated[str, typer.Option(help="pfl-smc | smc-smc (measured law)")] = "pfl-smc",
    switch: Annotated[str, typer.Option(help="sgn | sat:EPS | tanh:EPS")] = "sat:0.05",
    seed: Annotated[int, typer.Option(help="seed of the sample")] = 0,
    plot: Annotated[
        str | None, typer.Option(help="FILE.png: region and transient against pole speed")
    ] = None,
    overwrite: OverwriteOpt = False,
    progress: Annotated[bool, typer.Option(help="progress bar on stderr")] = True,
    json_out: JsonOpt = False,
):
    """Remark 4 in numbers: for each pole speed, the measured region of attraction
    (converged fraction of |x1|, |x3| <= 0.6, |x2|, |x4| <= 0.5 with its Wilson interval),
    the transient it buys (settling time) and the distance from the equilibrium to the
    singular set (Euclidean in (x1, x3) [rad]). Exits 1 if no pole set can be placed."""
    from rich.table import Table

    from .. import design
    from ..analysis.progress import progress_bar
    from ..tune.remark4 import measure, plot_remark4

    plot = output_file(plot, "--plot", FIGURE_SUFFIXES, overwrite=overwrite)
    sysm = _system(system, param)
    base = [_parse_pole(p) for p in poles]
    if samples < 0:
        fail(f"--samples must be >= 0, got {samples}")
    if controller not in ("pfl-smc", "smc-smc"):
        fail(f"--controller {controller!r}: remark4 measures pfl-smc or smc-smc")
    if plot and not samples:
        fail("--plot draws the measured region: give --samples N > 0")
    try:
        sets = design.scaled_poles(base, scale or _DEFAULT_SCALES)
        rows = design.remark4(sysm, sets)
        if samples and any(r["alpha"] is not None for r in rows):
            with progress_bar(len(rows), "remark4", unit="designs", enabled=progress) as bar:
                rows = measure(
                    sysm, rows, controller, n=samples, seed=seed, switch=switch, progress=bar
                )
            if plot:
                import matplotlib.pyplot as plt

                plt.close(plot_remark4(rows, system, controller, plot))
    except ValueError as e:
        fail(str(e))
    scales = list(scale or _DEFAULT_SCALES)
    if json_out:
        print_json(
            {
                "system": system,
                "base_poles": [[p.real, p.imag] for p in base],
                "scales": scales,
                "controller": controller if samples else None,
                "samples": samples,
                "seed": seed,
                "switch": switch,
                "rows": rows,
            }
        )
    else:
        measured = any("converged_fraction" in r for r in rows)
        t = Table(
            title=f"Remark 4 on {system}" + (f", {controller} ({switch})" if measured else "")
        )
        cols = ["poles", "alpha", "c1", "c2", "distance [rad]"]
        cols += ["converged % (95%)", "t_s x(0) [s]", "t_s median [s]"] * measured
        for col in cols:
            t.add_column(col, justify="right")

        def fmt(v, f="{:.3g}"):
            return "-" if v is None else f.format(v)

        for row in rows:
            ps = ", ".join(
                f"{p[0]:g}" if p[1] == 0 else f"{p[0]:g}{p[1]:+g}j" for p in row["poles"]
            )
            if row["alpha"] is None:
                t.add_row(ps, "-", "-", "-", row["reason"], *["-"] * (3 * measured))
                continue
            d = row["distance"]
            cells = [
                ps,
                f"{row['alpha']:.4f}",
                f"{row['c1']:.4f}",
                f"{row['c2']:.4f}",
                f"{d:.4f}" if math.isfinite(d) else "inf (none within pi)",
            ]
            if measured:
                lo, hi = row["wilson"]
                cells += [
                    f"{100 * row['converged_fraction']:.1f} ({100 * lo:.1f}-{100 * hi:.1f})",
                    fmt(row["settling_time"])
                    + ("" if row["settling_time"] else f" {row['status']}"),
                    fmt(row["median_settling"]),
                ]
            t.add_row(*cells)
        console.print(t)
        if plot:
            console.print(f"plot: {plot}", highlight=False)
    if all(row["alpha"] is None for row in rows):
        err_console.print(
            f"no pole set could be placed on {system}: {rows[0]['reason']}", markup=False
        )
        raise typer.Exit(EXIT_FAILED)
