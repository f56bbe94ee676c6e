"""The paper's claims, checked on experiment results: each a direction with its numbers.

Every check returns a :class:`Claim` whose ``holds`` is computed from the run, and whose
``evidence`` gives the numbers it was decided on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .experiments import REF28, T1, T2
from .runner import ExperimentResult, turns_away

#: "A very huge jump": the jump of ref. [28]'s input at its switching time is at least this
#: multiple of the compared controller's (Theorem 2's) own peak |u| over the same run.
JUMP_FACTOR = 1.0


#: The paper's sentences behind each claim (Section 4 and Remark 4).
WORDS = {
    "fig3": "in PFL-SMC method, transient response of the closed-loop system is better",
    "fig4": "The amplitude of the control law in SMC-SMC method is less than another method",
    "fig5": "the proposed controller leads to a closed-loop system with a proper transient "
    "response ... in the second method ... the variation of the state trajectories is "
    "inappropriate particularly at the switching time",
    "fig5-ref28": "(not the paper's claim: the paper calls ref. [28]'s transient "
    "'inappropriate', never diverging or caught a turn away)",
    "fig6": "the variation of the control signal in ref. [28] is very huge at the switching time",
    "fig7": "the performance of the proposed controller is better than the result of ref. [28] "
    "with switching time, tswitch = 1.9(s)",
    "fig9": "the response of the closed-loop system for large values of D2 is better",
    "fig11": "Figure 11 shows the appropriate transient response of state variables "
    "convergence to zero",
    "remark4": "If the desired eigenvalues are chosen more negative ..., the transient response "
    "will be improved; however, the admissible range of the initial conditions of the system "
    "will be decreased",
}


@dataclass(frozen=True)
class Claim:
    """A claim of the paper decided on numbers.

    Attributes
    ----------
    figure : str
        Where the paper makes it (``fig3``, ``remark4``...).
    statement : str
        The claim, in the paper's words where it has them.
    holds : bool
        Whether hsmc's numbers support it under ``criterion``.
    evidence : str
        The numbers it was decided on.
    criterion : str
        What a false claim would fail.
    words : str
        The paper's own sentence, quoted (empty where the check is hsmc's, not the paper's).
    """

    figure: str
    statement: str
    holds: bool
    evidence: str
    criterion: str = ""
    words: str = ""

    def to_dict(self) -> dict:
        return {
            "figure": self.figure,
            "statement": self.statement,
            "words": self.words,
            "criterion": self.criterion,
            "holds": self.holds,
            "evidence": self.evidence,
        }


def total_iae(traj) -> float:
    """``sum_i integral |x_i| dt`` over x1..x4 (the 'error' of Fig. 9)."""
    return float(sum(traj.metrics()["iae"]))


def peak_u(result: ExperimentResult) -> Claim:
    """Figs. 3-4: Theorem 2's peak |u| below Theorem 1's on the nominal pendubot."""
    u1 = result.by_label(T1).traj.metrics()["max_abs_u"]
    u2 = result.by_label(T2).traj.metrics()["max_abs_u"]
    return Claim(
        "fig4",
        "Theorem 2's peak |u| is below Theorem 1's (nominal pendubot)",
        bool(u2 < u1),
        f"peak |u|: Theorem 2 {u2:.4g} N m, Theorem 1 {u1:.4g} N m",
        "holds if Theorem 2's peak |u| is below Theorem 1's",
        WORDS["fig4"],
    )


def better_transient(result: ExperimentResult) -> Claim:
    """Fig. 3: PFL-SMC (Theorem 1) has the better transient than SMC-SMC (Theorem 2) on the
    nominal pendubot: a shorter settling time and a smaller total IAE, both."""
    m1, m2 = (result.by_label(lab).traj.metrics() for lab in (T1, T2))
    t1, t2 = m1["settling_time"], m2["settling_time"]
    e1, e2 = float(sum(m1["iae"])), float(sum(m2["iae"]))
    settles = t1 is not None and t2 is not None
    holds = bool(settles and t1 < t2 and e1 < e2)

    def margin(a, b):
        return f"{100 * (b - a) / b:+.1f}%" if b else "-"

    ts = (
        f"settling time Theorem 1 {t1:.4g} s, Theorem 2 {t2:.4g} s ({margin(t1, t2)} "
        "in Theorem 1's favour)"
        if settles
        else f"settling time Theorem 1 {t1}, Theorem 2 {t2}"
    )
    return Claim(
        "fig3",
        "PFL-SMC gives the better transient than SMC-SMC (nominal pendubot, Fig. 3)",
        holds,
        f"{ts}; total IAE of x1..x4 Theorem 1 {e1:.4g}, Theorem 2 {e2:.4g} "
        f"({margin(e1, e2)} in Theorem 1's favour)",
        "holds if Theorem 1 settles sooner (max |x1..x4| <= 0.01 to the end) and has the "
        "smaller total IAE",
        WORDS["fig3"],
    )


def switching_jump(result: ExperimentResult) -> Claim:
    """Figs. 6 and 8: "a very huge jump" of ref. [28]'s input at its switching time, measured
    against the compared controller's (Theorem 2's) own peak |u| in the same figure."""
    r = result.by_label(REF28)
    fig = result.experiment.figures[-1]
    statement = "ref. [28]'s control input makes a very huge jump at its switching time"
    criterion = (
        f"holds if the jump is at least {JUMP_FACTOR:g} x Theorem 2's own peak |u| in the "
        "same figure"
    )
    jump = r.control_jump()
    words = WORDS["fig6"] if fig == "fig6" else ""
    if jump is None:
        return Claim(
            fig, statement, False, "the switching controller never switched", criterion, words
        )
    size, typical = jump
    peak2 = float(result.by_label(T2).traj.metrics()["max_abs_u"])
    ratio = size / peak2 if peak2 > 0 else float("inf")
    return Claim(
        fig,
        statement,
        bool(ratio >= JUMP_FACTOR),
        f"|u(t_s) - u(t_s-)| = {size:.4g} N m at t_s = {r.switch_time:.4g} s: {ratio:.3g} x "
        f"Theorem 2's peak |u| {peak2:.4g} N m (and {size / typical if typical else 0:.3g} x "
        f"the run's median sample-to-sample change {typical:.3g})",
        criterion,
        words,
    )


def baseline_balances(result: ExperimentResult) -> Claim:
    """Figs. 5-8: ref. [28] ends balanced at the upright (the paper's figures show its states
    settling, not a link turned over or a divergence)."""
    traj = result.by_label(REF28).traj
    x = traj.x[-1, :4]
    away = turns_away(traj)
    end = float(np.max(np.abs(x)))
    holds = bool(traj.ok and away is None and end < 1e-2)
    where = (
        f"at the upright {away[0]} turn(s) of x1 and {away[1]} of x3 away"
        if away is not None
        else f"max |x1..x4| = {end:.3g}"
    )
    return Claim(
        result.experiment.figures[0],
        "ref. [28] stabilizes the pendubot at the upright (its states settle in the figure)",
        holds,
        f"status {traj.status} at {traj.t_event:.3g} s; final state {where}",
        "holds if the run does not diverge and ends within 0.01 of x = 0 (not a turn away)",
        WORDS["fig5-ref28"],
    )


def better_than_ref28(result: ExperimentResult) -> Claim:
    """Figs. 5-8: Theorem 2 performs better than ref. [28]: the smaller total IAE."""
    e2, e28 = (total_iae(result.by_label(lab).traj) for lab in (T2, REF28))
    ok2 = result.by_label(T2).traj.ok
    fig = result.experiment.figures[0]
    return Claim(
        fig,
        "Theorem 2 performs better than ref. [28]",
        bool(ok2 and e2 < e28),
        f"total IAE of x1..x4: Theorem 2 {e2:.4g}, ref. [28] {e28:.4g}",
        "holds if Theorem 2's run is ok and its total IAE is the smaller",
        WORDS["fig7"] if fig == "fig7" else WORDS["fig5"],
    )


def remark4(rows: list[dict]) -> list[Claim]:
    """Remark 4, both directions: faster inner-loop eigenvalues shrink the region of initial
    states that converge, slower ones enlarge it; decided by the measured converged fraction
    over a box (``rows`` from :func:`hsmc.paper.facts.remark4_region`), not by the distance
    to the singular set."""
    paper = next(r for r in rows if r["scale"] == 1.0)

    def cell(r):
        lo, hi = r["wilson"]
        return (
            f"x{r['scale']:g}: {r['fraction']:.3f} [{lo:.3f}, {hi:.3f}] (distance to the "
            f"singular set {r['distance']:.3g} rad)"
        )

    out = []
    for side, pick, statement, criterion in (
        (
            "faster",
            lambda r: r["scale"] >= 1.0,
            "faster (more negative) eigenvalues shrink the region of initial states",
            "holds if the converged fraction falls strictly from the paper's poles through "
            "each faster scale",
        ),
        (
            "slower",
            lambda r: r["scale"] <= 1.0,
            "slower eigenvalues enlarge the region of initial states (the converse)",
            "holds if the converged fraction rises strictly from the paper's poles through "
            "each slower scale",
        ),
    ):
        fam = sorted((r for r in rows if pick(r)), key=lambda r: abs(np.log(r["scale"])))
        fr = [r["fraction"] for r in fam]
        ok = all(b < a for a, b in zip(fr, fr[1:], strict=False))
        if side == "slower":
            ok = all(b > a for a, b in zip(fr, fr[1:], strict=False))
        out.append(
            Claim(
                "remark4",
                statement,
                bool(ok and len(fam) > 1),
                f"Theorem 1, {paper['n']} seeded states in the benchmark's ROA box, converged "
                "fraction [95% Wilson] by pole scale of {-7, -8, -9}: "
                + "; ".join(cell(r) for r in fam),
                criterion,
                WORDS["remark4"] if side == "faster" else "",
            )
        )
    return out


def d2_effect(result: ExperimentResult) -> list[Claim]:
    """Fig. 9: a larger D2 gives the smaller error (total IAE), under each disturbance."""
    groups: dict[str, list] = {}
    for r in result.results:
        groups.setdefault(r.run.disturbance, []).append(r)
    out = []
    for dist, runs in groups.items():
        runs = sorted(runs, key=lambda r: r.gains["D2"])
        d2 = [r.gains["D2"] for r in runs]
        err = [total_iae(r.traj) for r in runs]
        ok = all(r.traj.ok for r in runs) and bool(np.all(np.diff(err) < 0))
        pairs = ", ".join(f"D2={a:g}: {b:.4g}" for a, b in zip(d2, err, strict=True))
        out.append(
            Claim(
                "fig9",
                f"a larger D2 gives the smaller error under {dist}",
                ok,
                f"total IAE of x1..x4: {pairs}",
                "holds if every run is ok and the total IAE falls strictly as D2 grows",
                WORDS["fig9"],
            )
        )
    return out


def converges(result: ExperimentResult, label: str, tol: float) -> Claim:
    """The states of run ``label`` end within ``tol`` and stay there over the last tenth."""
    traj = result.by_label(label).traj
    tail = traj.x[traj.t >= 0.9 * traj.t[-1], :4]
    worst = float(np.max(np.abs(tail)))
    return Claim(
        result.experiment.figures[0],
        f"{result.experiment.system}: the states converge under {label}",
        bool(traj.ok and worst < tol),
        f"status {traj.status}; max |x1..x4| over the last 10% of "
        f"{traj.t[-1]:g} s = {worst:.3g} (< {tol:g}); settling time "
        + ("-" if traj.settling_time is None else f"{traj.settling_time:.4g} s"),
        f"holds if the run is ok and max |x1..x4| over its last tenth is below {tol:g}",
        WORDS["fig11"] if result.experiment.system == "furuta" else "",
    )


def check_all(results: dict, remark4_rows: list[dict] | None = None) -> list[Claim]:
    """Every claim for the results ``{experiment key: ExperimentResult}`` present (and
    Remark 4's, given its measured regions)."""
    out = []
    if "fig3-4" in results:
        out.append(peak_u(results["fig3-4"]))
        out.append(better_transient(results["fig3-4"]))
    for key in ("fig5-6", "fig7-8"):
        if key in results:
            out.append(switching_jump(results[key]))
            out.append(baseline_balances(results[key]))
            out.append(better_than_ref28(results[key]))
    if "fig9" in results:
        out += d2_effect(results["fig9"])
    if "fig11-12" in results:
        out.append(converges(results["fig11-12"], T2, 1e-2))
    if remark4_rows:
        out += remark4(remark4_rows)
    return out
