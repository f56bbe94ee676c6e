"""``report.md``: for each figure its settings and metrics, the claims, the design numbers and
the facts of docs/method.md section 5, all from the run that wrote it."""

from __future__ import annotations

import json
import math

from .. import control
from .claims import Claim
from .runner import ExperimentResult, turns_away
from .verdicts import (
    BY_CONSTRUCTION,
    CHOICES,
    HOLDS,
    TOL,
    VERDICTS,
    settled_from_ripple,
    settling,
)


def _f(v, fmt=".4g") -> str:
    if v is None:
        return "-"
    if isinstance(v, complex):
        return f"{v.real:{fmt}}" if v.imag == 0 else f"{v.real:{fmt}}{v.imag:+{fmt}}j"
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return f"{v:{fmt}}"


def _cell(text: str) -> str:
    """Text for a Markdown table cell (``|`` escaped)."""
    return str(text).replace("|", "\\|")


def _gains(d: dict) -> str:
    return ", ".join(f"{k}={v:g}" for k, v in d.items())


def metrics_table(result: ExperimentResult) -> list[str]:
    """Markdown table: one row per run."""
    lines = [
        "| run | status | settling time of x1, x3 [s] | chatter amplitude x1..x4 | settled | "
        "peak \\|u\\| | IAE x1, x2, x3, x4 | control energy | chattering (TV(u)/s) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result.results:
        m = r.traj.metrics()
        st = settling(r.traj)
        iae = ", ".join(_f(v, ".3g") for v in m["iae"])
        amp = ", ".join(_f(v, ".2g") for v in st["chatter"])
        settled = (
            "yes"
            if st["settled"]
            else (f"no: {', '.join(st['chattering'])} chatter" if st["chattering"] else "no")
        )
        if not r.traj.ok:
            settled = f"no: {r.traj.status}"
        lines.append(
            f"| {_cell(r.run.label)} | {r.traj.status} | {_f(st['settling_time'])} | {amp} | "
            f"{settled} | {_f(m['max_abs_u'])} | {iae} | {_f(m['control_energy'])} | "
            f"{_f(m['chattering'])} |"
        )
    return lines + [
        "",
        f"Settling time: x1 and x3 within {TOL:g} rad of the equilibrium reached, to the end; "
        "chatter amplitude: half the peak-to-peak of each coordinate over the last tenth of "
        f'the run; settled: both, every amplitude <= {TOL:g} (docs/method.md, "Settling '
        'and chatter").',
    ]


def experiment_section(result: ExperimentResult, fmt: str) -> list[str]:
    e = result.experiment
    figs = ", ".join(f"Fig. {f[3:]}" if f[3:].isdigit() else f for f in e.figures)
    lines = [f"## {figs}: {e.title}", ""]
    lines += [f"![{f}]({f}.{fmt})" for f in e.figures] + [""]
    period = (
        "every step"
        if e.control_period is None
        else (f"every {e.control_period:g} s ({1 / e.control_period:g} Hz, zero-order hold)")
    )
    lines += [
        f"- system `{e.system}`, x(0) = {list(e.x0)}, x5(0) = x1(0), x6(0) = x2(0)",
        f"- horizon {e.t_final:g} s, RK4 step {e.dt:g} s, controller {period}",
        f"- {e.note}",
    ]
    for r in result.results:
        switch = (
            f"switch `{r.run.switch}`, " if control.REGISTRY[r.run.controller].uses_switch else ""
        )
        lines.append(
            f"- **{r.run.label}**: `{r.run.controller}`, {switch}"
            f"disturbance `{r.run.disturbance}`; {_gains(r.gains)}"
        )
        if r.switch_time is not None:
            lines.append(f"  - switched to LQR at t = {r.switch_time:.4g} s")
        if not r.traj.ok:
            lines.append(f"  - {r.traj.status}: {r.traj.reason}")
        away = turns_away(r.traj)
        if away is not None:
            lines.append(
                f"  - ends at the upright {away[0]} turn(s) of x1 and {away[1]} of x3 "
                "away from x = 0 (a link turned over and was caught there): "
                f"final x = [{', '.join(f'{v:.4g}' for v in r.traj.x[-1, :4])}]"
            )
    lines += [""] + metrics_table(result) + [""]
    return lines


def claims_section(claims: list[Claim]) -> list[str]:
    """Each claim: the paper's words, the criterion a false claim would fail, the verdict
    and hsmc's numbers."""
    count = {v: sum(c.verdict == v for c in claims) for v in VERDICTS}
    tally = ", ".join(f"{n} {v}" for v, n in count.items() if n)
    choices = "; ".join(c.name for c in CHOICES)
    lines = [
        "## The paper's claims, checked",
        "",
        f"{len(claims)} claims: {tally}. A deterministic claim is measured under every "
        f"choice the paper leaves open ({choices}) and decided only where all agree "
        "(**undecided** otherwise); a fraction by its 95% Wilson interval (**undecided** "
        "where the intervals overlap); a check the setup decides by construction is marked "
        f"**{BY_CONSTRUCTION}**, not counted as a test. The margin is signed in the claim's "
        "favour.",
        "",
        "| figure | claim | the paper's words | criterion | verdict | margin | hsmc's numbers |",
        "|---|---|---|---|---|---|---|",
    ]
    for c in claims:
        words = f'"{c.words}"' if c.words and not c.words.startswith("(") else c.words
        verdict = c.verdict if c.verdict == HOLDS else f"**{c.verdict}**"
        lines.append(
            f"| {c.figure} | {_cell(c.statement)} | {_cell(words or '-')} | "
            f"{_cell(c.criterion or '-')} | {verdict} | {_f(c.margin, '+.3g')} | "
            f"{_cell(c.evidence)} |"
        )
    return lines + [""]


def design_section(numbers: list[dict]) -> list[str]:
    lines = ["## Design numbers: the paper's against hsmc.design", ""]
    for d in numbers:
        a, c1, c2 = d["paper_design"]
        lines.append(f"### {d['system']}: (alpha, c1, c2) = ({a:g}, {c1:g}, {c2:g})")
        lines.append("")
        eig = ", ".join(_f(z, ".5g") for z in d["eigenvalues"])
        lines.append(
            f"- eigenvalues of A_nominal (hsmc.design.check): {eig}; "
            f"Hurwitz: {'yes' if d['hurwitz'] else 'no'}"
        )
        for f in d.get("failures", []):
            lines.append(f"  - {f}")
        if "paper_eigenvalues" in d:
            lines.append(
                "- the paper prints: " + ", ".join(f"{v:g}" for v in d["paper_eigenvalues"])
            )
        if "placements" in d:
            poles = ", ".join(f"{p:g}" for p in d["poles"])
            sols = "; ".join(
                f"({a:.5g}, {c1:.5g}, {c2:.5g})" + ("" if pos else " not positive")
                for a, c1, c2, pos in d["placements"]
            )
            lines.append(f"- placement at {{{poles}}} (hsmc.design.place): {sols or 'none'}")
        lines.append("")
    return lines


def facts_section(singular: dict, init: dict, quad: dict | None) -> list[str]:
    lines = ["## What docs/method.md section 5 found, computed by this run", ""]
    lines.append("### The singular set")
    lines.append("")
    lines.append(
        "- pendubot, alpha = 0.619: alpha g2/g1 + 1 = 0 at |x3| = "
        f"{_f(singular['pendubot_abs_x3'])} rad (x1 = x2 = x4 = 0); the paper's "
        "x3(0) = -0.55 and -0.65 rad are close to it"
    )
    for x0, dist in singular["pendubot_x0_distance"].items():
        lines.append(f"  - distance to the singular set from x(0) = {x0}: {_f(dist)}")
    lines.append(
        f"- Furuta, alpha = 3.741: it vanishes at |x1| = "
        f"{_f(singular['furuta_abs_x1'])} rad, cos x1 = "
        f"{_f(singular['furuta_cos_x1'])}; the paper's x1(0) = 0.6 rad is close to it"
    )
    for x0, dist in singular["furuta_x0_distance"].items():
        lines.append(f"  - distance to the singular set from x(0) = {x0}: {_f(dist)}")
    lines += ["", "### The initial value of x1d", ""]
    for name in ("no initial tracking error", "x1d(0) = x1d'(0) = 0"):
        r = init[name]
        lines.append(
            f"- Theorem 1, pendubot, x(0) = {init['x0']}, {name}: **{r['status']}** ({r['reason']})"
        )
    if quad is not None:
        lines += ["", "### The quadrotor stand with u1 = u2", ""]
        lines.append(
            f"- rank of the controllability matrix: {quad['rank_r0']} of 4 at r = 0, "
            f"{quad['rank_r50']} of 4 at r = 50 rad/s (python-control ctrb)"
        )
        eig = ", ".join(_f(z, ".4g") for z in quad["eigenvalues"])
        lines.append(
            f"- A_nominal for alpha = 1, c1 = c2 = 5: eigenvalues {eig}, so "
            "condition (10) does not hold"
        )
        sim_deg, cf = quad["simulated_deg"], quad["closed_form_deg"]
        lines.append(
            f"- final (phi, theta) of the Fig. 14 run: ({sim_deg[0]:.4f}, "
            f"{sim_deg[1]:.4f}) deg; closed form from the conserved Ixx phi - Iyy "
            f"theta: ({cf[0]:.4f}, {cf[1]:.4f}) deg (drift of the conserved quantity "
            f"over the run: {quad['conserved_drift']:.2g})"
        )
        if quad.get("rates"):
            lines += board_rates_section(quad["rates"])
    return lines + [""]


def board_rates_section(rows: list[dict]) -> list[str]:
    """Figs. 14-15 at a board's rates, with noisy, quantized sensors."""
    lines = [
        "",
        "### Figs. 14-15 on a board: the offsets and the chattering against the rate",
        "",
        "Theorem 1 sampled at each rate with zero-order hold; angle noise 0.05 deg and "
        "rate noise 0.1 deg/s (std, seed 0), 4096-count encoders on both angles "
        "(docs/hardware.md has the `hsmc rate-sweep` commands and more). Ripple: "
        "peak-to-peak over the last 2 s; settled: docs/method.md section 7 (the angles "
        "settle and half of every coordinate's ripple is at most 0.01 rad or rad/s).",
        "",
        "| rate [Hz] | status | offset phi, theta [deg] | ripple phi, theta [deg] | "
        "chattering TV(u)/s | peak \\|u\\| | settled (method.md 7) |",
        "|---:|---|---|---|---:|---:|---|",
    ]
    for r in rows:
        off = (
            "-"
            if r["offset"] is None
            else f"{math.degrees(r['offset'][0]):.3f}, {math.degrees(r['offset'][2]):.3f}"
        )
        rip = (
            "-"
            if r["ripple"] is None
            else f"{math.degrees(r['ripple'][0]):.2g}, {math.degrees(r['ripple'][2]):.2g}"
        )
        lines.append(
            f"| {r['rate_hz']:g} | {r['status']} | {off} | {rip} | "
            f"{r['chattering']:.3g} | {r['max_abs_u']:.3g} | "
            f"{settled_from_ripple(r['status'], r['settling_time'], r['ripple'])} |"
        )
    ok = [r for r in rows if r["offset"] is not None]
    if len(ok) >= 2:
        spread = max(abs(math.degrees(r["offset"][0] - ok[0]["offset"][0])) for r in ok)
        tv = [r["chattering"] for r in ok]
        rip = [r["ripple"][0] for r in ok]
        grows = all(b > a for a, b in zip(tv, tv[1:], strict=False))
        shrinks = all(b < a for a, b in zip(rip, rip[1:], strict=False))
        lines += [
            "",
            f"Across the rates the phi offset moves by at most {spread:.3f} deg (the "
            "offset is structural: Ixx phi - Iyy theta is conserved); the chattering "
            f"{'grows' if grows else 'does not grow monotonically'} with the rate "
            f"({tv[0]:.3g} to {tv[-1]:.3g}) and the phi ripple "
            f"{'shrinks' if shrinks else 'does not shrink monotonically'} "
            f"({math.degrees(rip[0]):.2g} to {math.degrees(rip[-1]):.2g} deg).",
        ]
    return lines


def render(
    results: dict,
    claims: list[Claim],
    design: list[dict],
    singular: dict,
    init: dict,
    quad: dict | None,
    fmt: str,
    header: dict,
    region: list[dict] | None = None,
    speeds: dict | None = None,
) -> str:
    """The whole report as Markdown."""
    lines = [
        "# hsmc: the paper's figures, reproduced",
        "",
        "Aminsafaee & Shafiei, Robotica 2020. Written by `hsmc reproduce`; every number "
        "below comes from the run that wrote this file.",
        "",
        "```",
        json.dumps(header, indent=1),
        "```",
        "",
    ]
    lines += claims_section(claims)
    for result in results.values():
        lines += experiment_section(result, fmt)
    lines += design_section(design)
    lines += facts_section(singular, init, quad)
    if speeds:
        lines += speeds_section(results, speeds)
    if region:
        lines += remark4_section(region)
    return "\n".join(lines) + "\n"


def speeds_section(results: dict, speeds: dict) -> list[str]:
    """ref. [28] at every first-phase speed of its tuning grid, beside Theorem 2."""
    from .claims import total_iae
    from .experiments import REF28_LAM, T2

    lines = [
        "## ref. [28]: its first phase's speed",
        "",
        "Figs. 5-8 run ref. [28] with the collocated first phase (Spong's PFL of x1 alone, "
        "`x1'' = -lam^2 x1 - 2 lam x2`): the paper describes a first law that brings the "
        "state near the upright and a switch at which the states vary 'inappropriately' and "
        "the input jumps, which a first phase that is itself a stabilizer cannot show (it "
        "has settled before the switch). The `baselines` figure runs the holding variant "
        "(passive-link feedback, the controller's defaults), the strongest switching "
        "baseline. Below, the collocated first phase at each speed of its tuning grid "
        f"`switching-collocated`; the figures use lam = {REF28_LAM:g}, the grid's best by the "
        "baselines' tuning procedure.",
        "",
        "| experiment | lam | status | total IAE x1..x4 | jump at the switch [N m] | "
        "Theorem 2's IAE |",
        "|---|---:|---|---:|---:|---:|",
    ]
    for key, rows in speeds.items():
        e2 = total_iae(results[key].by_label(T2).traj) if key in results else float("nan")
        for r in rows:
            lines.append(
                f"| {key} | {r['lam']:g} | {r['status']} | {r['iae']:.4g} | "
                f"{_f(r['jump'])} | {e2:.4g} |"
            )
    return lines + [""]


def remark4_section(rows: list[dict]) -> list[str]:
    """Remark 4 measured: Theorem 1's converged fraction for each pole scale."""
    lines = [
        "## Remark 4, measured: the region against the inner loop's speed",
        "",
        f"Theorem 1 (`sat:0.05`, 5 s, 1 ms step) from the same {rows[0]['n']} seeded states "
        "uniform in the benchmark's ROA box |x1|, |x3| <= 0.6 rad, |x2|, |x4| <= 0.5 rad/s; "
        "success as in `hsmc benchmark` (docs/benchmark.md). The distance to the singular "
        "set is the proxy the region was once reported by.",
        "",
        "| pole scale | eigenvalues | alpha, c1, c2 | converged fraction [95% Wilson] | "
        "distance to the singular set [rad] |",
        "|---:|---|---|---|---:|",
    ]
    for r in rows:
        lo, hi = r["wilson"]
        lines.append(
            f"| {r['scale']:g} | {', '.join(f'{p:g}' for p in r['poles'])} | "
            f"{r['alpha']:.4g}, {r['c1']:.4g}, {r['c2']:.4g} | {r['fraction']:.3f} "
            f"[{lo:.3f}, {hi:.3f}] | {r['distance']:.3g} |"
        )
    return lines + [""]
