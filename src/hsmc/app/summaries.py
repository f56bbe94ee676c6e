"""The page's summaries of a run, as HTML: its status line, its design checks, the board's
line and the benchmark's table (functions of the library's results; :mod:`.page` shows them).
Each carries ``data-`` attributes naming the run and the verdicts, which the browser tests
read."""

from __future__ import annotations

import html

import numpy as np

#: What the paper's numbered symbols mean, shown beside them (hover and short labels).
SYMBOLS = {
    "(10)": "(10): A_nominal Hurwitz, the inner loop's eigenvalues all with negative real parts",
    "(26)": "(26): the Routh-Hurwitz conditions RH1-RH4 on A_nominal's characteristic "
    "polynomial (equivalent to (10))",
    "(45)": "(45): Corollary 1's robust conditions R1-R4, which hold for |d d2/d x3| <= mu2",
    "mu2": "mu2 [1/s^2]: Corollary 1's bound on |d d2/d x3|, how fast the disturbance d2 "
    "[rad/s^2] may change with x3 [rad]",
}


def status_line(run: int, setup, result) -> str:
    """Run ``run``'s status: its verdict and reason, the metrics of its trajectory, the loop
    it ran in (ideal, imperfections, or a board with its band), how long it took.

    Parameters
    ----------
    run : int
        The page's run counter (``data-run``).
    setup : hsmc.app.fields.Setup
    result : hsmc.app.results.Result
    """
    traj = result.trajectory
    m = traj.metrics()
    color = {"converged": "#2e7d32", "finished": "#8d6e00"}.get(traj.status, "#b00020")
    st = m["settling_time"]
    imp, rec = setup.options["imperfections"], setup.options.get("board")
    if rec is not None:
        board = board_line(rec, traj.info.get("band"))
    else:
        board = "ideal loop" if imp is None else "board: " + ", ".join(
            f"{k}={v}" for k, v in imp.describe().items() if k != "seed"
        )  # fmt: skip
    unit = setup.system.input_unit
    return (
        f"<div data-run='{run}' data-status='{traj.status}'>"
        f"<b style='color:{color}'>{traj.status}</b>: {html.escape(traj.reason)}<br>"
        f"settling time {'-' if st is None else f'{st:.3g} s'} &middot; max |u| "
        f"{number(m['max_abs_u'])} {unit} &middot; control energy "
        f"{number(m['control_energy'])} ({unit})^2 s &middot; chattering (TV of u per s) "
        f"{number(m['chattering'])} {unit}/s &middot; {board} &middot; "
        f"<span class='elapsed'>simulated in {1e3 * result.seconds:.0f} ms</span></div>"
    )


def checks_table(run: int, setup, result) -> str:
    """Run ``run``'s design checks: (10), (26) and (45) with their values and verdicts, the
    largest mu2 that (45) tolerates, and how close x(0) and the trajectory come to the
    singular sets (``result.check``, ``distance``, ``min_den``: :func:`.results.assess`);
    a law without the paper's inner loop says they do not apply."""
    c = result.check
    if c is None:
        return (
            f"<p data-run='{run}'>{html.escape(setup.controller.spec.title)} has no inner "
            "loop of the paper: the checks (10), (26), (45) do not apply.</p>"
        )

    def verdict(ok, name):
        word, color = ("pass", "#2e7d32") if ok else ("FAIL", "#b00020")
        return (
            f"<td class='verdict' data-check='{name}' data-pass='{int(ok)}' "
            f"style='color:{color};font-weight:bold'>{word}</td>"
        )

    eig = ", ".join(
        f"{z.real:.4g}" if abs(z.imag) < 1e-12 else f"{z.real:.4g}{z.imag:+.4g}j"
        for z in c.eigenvalues
    )
    a, c1, c2 = setup.inner
    hover = html.escape(SYMBOLS["(26)"] + "; " + SYMBOLS["(45)"], quote=True)
    rows = "".join(
        f"<tr><td title='{hover}'>{rc.name}/{rr.name}</td>"
        f"<td>{html.escape(rc.expression)}</td>"
        f"<td>{rc.value:.5g}</td>{verdict(rc.passed, rc.name)}"
        f"<td>{rr.relation} {rr.bound:.4g}</td>{verdict(rr.passed, rr.name)}</tr>"
        for rc, rr in zip(c.routh_hurwitz, c.robust, strict=True)
    )
    mu = "none: (26) fails" if c.max_mu2 is None else f"{c.max_mu2:.5g}"
    d = result.distance
    dist = "none within pi rad" if d is None or not np.isfinite(d) else f"{d:.4f} rad"
    near = " <b style='color:#b00020'>(close: the law blows up there)</b>" if (
        d is not None and d < 0.2) else ""  # fmt: skip
    md = "-" if result.min_den is None else f"{result.min_den:.4g}"
    return (
        f"<p data-run='{run}' style='margin:2px'>alpha = {a:.5g}, c1 = {c1:.5g}, "
        f"c2 = {c2:.5g}</p>"
        f"<table class='checks-table' style='font-size:12px;border-collapse:collapse'>"
        f"<tr><td title='{html.escape(SYMBOLS['(10)'], quote=True)}'>(10)</td>"
        f"<td>A_nominal eigenvalues {eig}</td><td></td>"
        f"{verdict(c.hurwitz, 'hurwitz')}<td></td><td></td></tr>"
        f"<tr><th></th><th>condition</th><th>value</th><th>(26)</th>"
        f"<th>(45) bound, mu2 = {c.mu2:g}</th><th>(45)</th></tr>{rows}</table>"
        f"<p class='symbols' style='margin:2px;font-size:11px'>"
        + "<br>".join(html.escape(SYMBOLS[k]) for k in ("(10)", "(26)", "(45)", "mu2"))
        + "</p>"
        f"<p style='margin:2px'>largest mu2 [1/s^2] that (45) tolerates: {mu}<br>"
        f"x0 to the nearest singular set: {dist}{near}<br>"
        f"smallest |alpha g2/g1 + 1| along the trajectory: {md}</p>"
    )


def board_line(rec, band) -> str:
    """The board's line of the status: its name, rate, estimator, and the resolution band
    with the residual amplitude over the last seconds (``simulate``'s ``info["band"]``;
    absent for a run that stopped early)."""
    b1, b3 = rec.band
    text = (
        f"board <b class='board'>{html.escape(rec.name)}</b> ({rec.rate_hz:g} Hz, estimator "
        f"{html.escape(rec.estimator.kind)}"
        + ("" if rec.u_max is None else f", limit {rec.u_max:g}")
        + f"): band |x1| &le; {b1:.3g}, |x3| &le; {b3:.3g} rad ({html.escape(rec.band_rule)})"
    )
    if band is None:
        return text + ", not tested (the run did not reach its end)"
    a1, a3 = band["amplitude"]
    verdict = "held" if band["held"] else "not held"
    return (
        text + f"; over the last {band['over_s']:g} s max |x1| = {a1:.3g}, |x3| = {a3:.3g} "
        f"rad: <span class='band' data-held='{str(band['held']).lower()}'>{verdict}</span>"
    )


def number(v, fmt: str = ".4g") -> str:
    """A number for the page, ``-`` where the run has none (a run that broke down)."""
    return "-" if v is None or not np.isfinite(v) else format(v, fmt)


def benchmark_table(res, seconds, quick) -> str:
    """The benchmark's scores per controller (the design first), and how it compares."""
    names = res.controllers
    head = "".join(f"<th>{html.escape(n)}</th>" for n in names)

    def row(label, values, fmt="{:.2f}"):
        cells = "".join(
            f"<td>{'-' if v is None else fmt.format(v)}</td>" for v in values
        )  # fmt: skip
        return f"<tr><td>{html.escape(label)}</td>{cells}</tr>"

    rows = [row(c, [res.scores[n][c] for n in names]) for c in res.categories]
    rows.append(row("robustness (mean)", [res.robustness[n] for n in names]))
    rows.append(
        "<tr><td>converged fraction of the ROA box [95% Wilson]</td>"
        + "".join(
            f"<td>{res.roa_fraction[n]:.2f} [{res.roa_wilson[n][0]:.2f}, "
            f"{res.roa_wilson[n][1]:.2f}]</td>"
            for n in names
        )
        + "</tr>"
    )
    rows.append(row("nominal settling time [s]", [res.nominal[n]["settling_time"] for n in names],
                    "{:.3g}"))  # fmt: skip
    rows.append(row("nominal peak |u|", [res.nominal[n]["max_abs_u"] for n in names], "{:.3g}"))
    design, verdicts = names[0], []
    for other in names[1:]:
        for label, d in (("robustness", res.robustness), ("ROA fraction", res.roa_fraction)):
            if d[other] > d[design]:
                verdicts.append(
                    f"{html.escape(other)} beats the design on {label}: {d[other]:.2f} against "
                    f"{d[design]:.2f}"
                )
    verdict = "<br>".join(verdicts) or "the design scores at least as high as the others"
    return (
        f"<p class='bench-done' style='margin:2px'>{res.system}, "
        f"{'quick' if quick else 'full'} protocol, seed {res.seed}: "
        f"{seconds:.1f} s. The design is the page's controller (gains, switch, options); the "
        "benchmark uses its own initial states, horizon and board (docs/benchmark.md).</p>"
        f"<table class='bench-table' style='font-size:12px'><tr><th></th>{head}</tr>"
        + "".join(rows)
        + f"</table><p style='margin:2px'>{verdict}</p>"
    )
