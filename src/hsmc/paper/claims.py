"""The paper's claims, checked on experiment results: each a direction with its numbers.

Every check returns a :class:`Claim` with a three-way ``verdict`` (:mod:`.verdicts`): a
deterministic claim is measured under every choice the paper leaves open
(:data:`.verdicts.CHOICES`: the RK4 step and ``x1d'(0)``) and decided only where they all
agree; a claim on a fraction is decided by 95% Wilson intervals. ``margin`` is signed in
the claim's favour and ``evidence`` gives the numbers it was decided on.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .experiments import REF28, T1, T2
from .runner import ExperimentResult, turns_away
from .verdicts import (
    BY_CONSTRUCTION,
    FAILS,
    HOLDS,
    TOL,
    UNDECIDED,
    agreement,
    chain,
    fraction_gap,
    settling,
)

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
    verdict : str
        One of :data:`hsmc.paper.verdicts.VERDICTS`.
    margin : float
        Signed margin in the claim's favour (its unit in ``criterion``); the one nearest to
        deciding the other way.
    evidence : str
        The numbers it was decided on.
    criterion : str
        What a false claim would fail, and the margin's unit.
    words : str
        The paper's own sentence, quoted (empty where the check is hsmc's, not the paper's).
    """

    figure: str
    statement: str
    verdict: str
    margin: float
    evidence: str
    criterion: str = ""
    words: str = ""

    @property
    def holds(self) -> bool:
        """The verdict is ``holds``."""
        return self.verdict == HOLDS

    def to_dict(self) -> dict:
        return {
            "figure": self.figure,
            "statement": self.statement,
            "words": self.words,
            "criterion": self.criterion,
            "verdict": self.verdict,
            "holds": self.holds,
            "margin": self.margin if math.isfinite(self.margin) else None,
            "evidence": self.evidence,
        }


def _spread(per: list) -> str:
    """How the margin moves over the choices (``per``: ``(choice, margin, evidence)``)."""
    if len(per) < 2:
        return ""
    finite = [m for _, m, _ in per if math.isfinite(m)]
    broke = [c.name for c, m, _ in per if not math.isfinite(m)]
    pos = [c.name for c, m, _ in per if m > 0]
    neg = [c.name for c, m, _ in per if not m > 0]
    text = f"; over the {len(per)} open choices the margin runs from " + (
        f"{min(finite):+.3g} to {max(finite):+.3g}" if finite else "- (every run broke down)"
    )
    if broke:
        text += f" (broke down: {', '.join(broke)})"
    if pos and neg:
        text += f"; against the claim: {', '.join(neg)}"
    return text


def decide(figure, statement, criterion, words, measure, runs, by_construction=None) -> Claim:
    """A deterministic claim: ``measure(result) -> (margin, evidence)`` on each of ``runs``
    (``[(choice, result)]``, the figures' choice first), decided by :func:`agreement`;
    ``by_construction`` (a reason) reports it as a check that cannot go the other way."""
    per = [(c, *measure(r)) for c, r in runs]
    verdict, margin = agreement([m for _, m, _ in per])
    evidence = per[0][2] + _spread(per)
    if by_construction:
        verdict, evidence = BY_CONSTRUCTION, f"{by_construction}; {evidence}"
    return Claim(figure, statement, verdict, margin, evidence, criterion, words)


def total_iae(traj) -> float:
    """``sum_i integral |x_i| dt`` over x1..x4 (the 'error' of Fig. 9)."""
    return float(sum(traj.metrics()["iae"]))


def _rel(better: float, worse: float) -> float:
    """``(worse - better) / worse``: positive when ``better`` is the smaller."""
    return (worse - better) / abs(worse) if worse else float("nan")


def _peak_u(result):
    u1 = result.by_label(T1).traj.metrics()["max_abs_u"]
    u2 = result.by_label(T2).traj.metrics()["max_abs_u"]
    return _rel(u2, u1), f"peak |u|: Theorem 2 {u2:.4g} N m, Theorem 1 {u1:.4g} N m"


def peak_u(runs) -> Claim:
    """Figs. 3-4: Theorem 2's peak |u| below Theorem 1's on the nominal pendubot."""
    return decide(
        "fig4",
        "Theorem 2's peak |u| is below Theorem 1's (nominal pendubot)",
        "holds if Theorem 2's peak |u| is below Theorem 1's under every open choice; margin: "
        "(Theorem 1's - Theorem 2's) / Theorem 1's",
        WORDS["fig4"],
        _peak_u,
        _runs(runs),
    )


def _transient(result):
    s1, s2 = (settling(result.by_label(lab).traj) for lab in (T1, T2))
    t1, t2 = s1["settling_time"], s2["settling_time"]
    e1, e2 = (total_iae(result.by_label(lab).traj) for lab in (T1, T2))
    settles = t1 is not None and t2 is not None
    margin = min(_rel(t1, t2), _rel(e1, e2)) if settles else float("nan")
    ts = (
        f"settling time of the angles Theorem 1 {t1:.4g} s, Theorem 2 {t2:.4g} s"
        if settles
        else f"settling time Theorem 1 {t1}, Theorem 2 {t2}"
    )
    return margin, f"{ts}; total IAE of x1..x4 Theorem 1 {e1:.4g}, Theorem 2 {e2:.4g}"


def better_transient(runs) -> Claim:
    """Fig. 3: PFL-SMC (Theorem 1) has the better transient than SMC-SMC (Theorem 2) on the
    nominal pendubot: a shorter settling time of the angles and a smaller total IAE, both."""
    return decide(
        "fig3",
        "PFL-SMC gives the better transient than SMC-SMC (nominal pendubot, Fig. 3)",
        f"holds if Theorem 1's angles settle sooner (x1, x3 within {TOL:g} to the end) and "
        "its total IAE is the smaller, under every open choice; margin: the smaller of the "
        "two relative differences in Theorem 1's favour",
        WORDS["fig3"],
        _transient,
        _runs(runs),
    )


def _jump(result):
    r = result.by_label(REF28)
    jump = r.control_jump()
    if jump is None:
        return float("nan"), "the switching controller never switched"
    size, typical = jump
    peak2 = float(result.by_label(T2).traj.metrics()["max_abs_u"])
    ratio = size / peak2 if peak2 > 0 else float("inf")
    return ratio / JUMP_FACTOR - 1.0, (
        f"|u(t_s) - u(t_s-)| = {size:.4g} N m at t_s = {r.switch_time:.4g} s: {ratio:.3g} x "
        f"Theorem 2's peak |u| {peak2:.4g} N m (and {size / typical if typical else 0:.3g} x "
        f"the run's median sample-to-sample change {typical:.3g})"
    )


def settled_before_switch(result) -> str | None:
    """Why the jump check cannot go the other way: ref. [28]'s state was already within
    :data:`TOL` of the upright in every coordinate just before its switch (its first phase
    had settled: both phases then give almost the same input); None otherwise."""
    r = result.by_label(REF28)
    ts = r.switch_time
    if ts is None:
        return None
    k = int(np.searchsorted(r.traj.t, ts))
    worst = float(np.max(np.abs(r.traj.x[max(k - 1, 0), :4])))
    if worst > TOL:
        return None
    return (
        f"the first phase had settled before the switch (max |x1..x4| = {worst:.2g} at "
        f"t_s-): no jump can follow, whatever the claim"
    )


def switching_jump(runs) -> Claim:
    """Figs. 6 and 8: "a very huge jump" of ref. [28]'s input at its switching time, measured
    against the compared controller's (Theorem 2's) own peak |u| in the same figure."""
    runs = _runs(runs)
    result = runs[0][1]
    fig = result.experiment.figures[-1]
    return decide(
        fig,
        "ref. [28]'s control input makes a very huge jump at its switching time",
        f"holds if the jump is at least {JUMP_FACTOR:g} x Theorem 2's own peak |u| in the "
        "same figure under every open choice; margin: jump / peak - 1",
        WORDS["fig6"] if fig == "fig6" else "",
        _jump,
        runs,
        by_construction=settled_before_switch(result),
    )


def _balances(result):
    traj = result.by_label(REF28).traj
    away = turns_away(traj)
    end = float(np.max(np.abs(traj.x[-1, :4])))
    margin = TOL - end if traj.ok and away is None else float("nan")
    where = (
        f"at the upright {away[0]} turn(s) of x1 and {away[1]} of x3 away"
        if away is not None
        else f"max |x1..x4| = {end:.3g}"
    )
    return margin, f"status {traj.status} at {traj.t_event:.3g} s; final state {where}"


def baseline_balances(runs) -> Claim:
    """Figs. 5-8: ref. [28] ends balanced at the upright (the paper's figures show its states
    settling, not a link turned over or a divergence)."""
    runs = _runs(runs)
    return decide(
        runs[0][1].experiment.figures[0],
        "ref. [28] stabilizes the pendubot at the upright (its states settle in the figure)",
        f"holds if the run does not break down and ends within {TOL:g} of x = 0 (not a turn "
        f"away) under every open choice; margin: {TOL:g} - max |x1..x4(end)|",
        WORDS["fig5-ref28"],
        _balances,
        runs,
    )


def _better28(result):
    t2, t28 = result.by_label(T2).traj, result.by_label(REF28).traj
    e2, e28 = total_iae(t2), total_iae(t28)
    if not t2.ok:
        return float("nan"), f"Theorem 2's run {t2.status}"
    if not t28.ok:
        return 1.0, f"ref. [28] {t28.status} at {t28.t_event:.3g} s; Theorem 2's IAE {e2:.4g}"
    return _rel(e2, e28), f"total IAE of x1..x4: Theorem 2 {e2:.4g}, ref. [28] {e28:.4g}"


def better_than_ref28(runs, speeds: list[dict] | None = None) -> Claim:
    """Figs. 5-8: Theorem 2 performs better than ref. [28]: the smaller total IAE (or ref.
    [28] breaks down). ``speeds`` (:func:`hsmc.paper.facts.ref28_speeds`): ref. [28]'s IAE
    at each first-phase speed of its tuning grid, to say how the verdict depends on it."""
    runs = _runs(runs)
    result = runs[0][1]
    fig = result.experiment.figures[0]
    c = decide(
        fig,
        "Theorem 2 performs better than ref. [28]",
        "holds if Theorem 2's run is ok and its total IAE is the smaller (or ref. [28] breaks "
        "down) under every open choice; margin: (ref. [28]'s - Theorem 2's) / ref. [28]'s "
        "(1 where ref. [28] breaks down)",
        WORDS["fig7"] if fig == "fig7" else WORDS["fig5"],
        _better28,
        runs,
    )
    rows = (speeds or {}).get(result.experiment.key) if speeds else None
    if rows:
        e2 = total_iae(result.by_label(T2).traj)
        better = [r["lam"] for r in rows if not r["ok"] or r["iae"] > e2]
        worse = [r["lam"] for r in rows if r["ok"] and r["iae"] <= e2]
        cells = ", ".join(
            f"{r['lam']:g}: {r['iae']:.3g}" if r["ok"] else f"{r['lam']:g}: {r['status']}"
            for r in rows
        )
        text = (
            f"; with the first phase's speed lam of the tuning grid ({cells}) Theorem 2 is "
            f"better at lam = {', '.join(f'{v:g}' for v in better) or 'none'}"
            f" and not at lam = {', '.join(f'{v:g}' for v in worse) or 'none'}"
        )
        c = Claim(
            c.figure, c.statement, c.verdict, c.margin, c.evidence + text, c.criterion, c.words
        )
    return c


def d2_effect(runs) -> list[Claim]:
    """Fig. 9: a larger D2 gives the smaller error (total IAE), under each disturbance."""
    runs = _runs(runs)
    dists = list(dict.fromkeys(r.run.disturbance for r in runs[0][1].results))
    out = []
    for dist in dists:

        def measure(result, dist=dist):
            group = sorted(
                (r for r in result.results if r.run.disturbance == dist),
                key=lambda r: r.gains["D2"],
            )
            err = [total_iae(r.traj) for r in group]
            steps = [_rel(b, a) for a, b in zip(err, err[1:], strict=False)]
            ok = all(r.traj.ok for r in group)
            pairs = ", ".join(
                f"D2={r.gains['D2']:g}: {e:.4g}" for r, e in zip(group, err, strict=True)
            )
            return (min(steps) if ok else float("nan")), f"total IAE of x1..x4: {pairs}"

        out.append(
            decide(
                "fig9",
                f"a larger D2 gives the smaller error under {dist}",
                "holds if every run is ok and the total IAE falls at each step of D2, under "
                "every open choice; margin: the smallest relative fall",
                WORDS["fig9"],
                measure,
                runs,
            )
        )
    return out


def converges(runs, label: str, tol: float = TOL) -> Claim:
    """The run ``label`` settles: its angles settle and no coordinate chatters above ``tol``
    (docs/method.md, "Settling and chatter"), and it ends within ``tol`` of x = 0."""
    runs = _runs(runs)
    result = runs[0][1]

    def measure(res):
        from .verdicts import describe

        traj = res.by_label(label).traj
        st = settling(traj, tol)
        end = float(np.max(np.abs(traj.x[-1, :4])))
        worst = max([end, *st["chatter"]])
        ok = traj.ok and st["settling_time"] is not None
        return (tol - worst if ok else float("nan")), (
            f"status {traj.status}; {describe(st, tol)}; max |x1..x4(end)| = {end:.3g}"
        )

    return decide(
        result.experiment.figures[0],
        f"{result.experiment.system}: the states converge under {label}",
        f"holds if the run is ok, its angles settle, and every coordinate's chatter amplitude "
        f"and final |x_i| are below {tol:g}, under every open choice; margin: {tol:g} - the "
        "largest of them",
        WORDS["fig11"] if result.experiment.system == "furuta" else "",
        measure,
        runs,
    )


def remark4(rows: list[dict]) -> list[Claim]:
    """Remark 4, both directions: faster inner-loop eigenvalues shrink the region of initial
    states that converge, slower ones enlarge it; each step between neighbouring scales
    decided by the 95% Wilson intervals of the converged fractions (``rows`` from
    :func:`hsmc.paper.facts.remark4_region`), undecided where they overlap."""
    paper = next(r for r in rows if r["scale"] == 1.0)

    def cell(r):
        lo, hi = r["wilson"]
        return f"x{r['scale']:g}: {r['fraction']:.3f} [{lo:.3f}, {hi:.3f}]"

    out = []
    for side, pick, statement in (
        (
            "faster",
            lambda r: r["scale"] >= 1.0,
            "faster (more negative) eigenvalues shrink the region of initial states",
        ),
        (
            "slower",
            lambda r: r["scale"] <= 1.0,
            "slower eigenvalues enlarge the region of initial states (the converse)",
        ),
    ):
        fam = sorted((r for r in rows if pick(r)), key=lambda r: abs(np.log(r["scale"])))
        # each step: the next scale's fraction below (faster) / above (slower) this one's
        steps = [
            fraction_gap(b["k"], b["n"], a["k"], a["n"])
            if side == "faster"
            else fraction_gap(a["k"], a["n"], b["k"], b["n"])
            for a, b in zip(fam, fam[1:], strict=False)
        ]
        verdict, margin = chain(steps) if steps else (UNDECIDED, float("nan"))
        names = "; ".join(
            f"x{a['scale']:g} to x{b['scale']:g}: {v}"
            for (a, b), (v, _) in zip(zip(fam, fam[1:], strict=False), steps, strict=True)
        )
        out.append(
            Claim(
                "remark4",
                statement,
                verdict,
                margin,
                f"Theorem 1, {paper['n']} seeded states in the benchmark's ROA box, converged "
                "fraction [95% Wilson] by pole scale of {-7, -8, -9}: "
                + "; ".join(cell(r) for r in fam)
                + f"; steps: {names}",
                f"holds if at each step {'faster' if side == 'faster' else 'slower'} the "
                "95% Wilson intervals are disjoint in the claimed direction, does not hold if "
                "one step is disjoint the other way, else undecided; margin: the gap between "
                "the intervals (the difference of the fractions when undecided)",
                WORDS["remark4"] if side == "faster" else "",
            )
        )
    return out


def _runs(runs) -> list:
    """``[(choice, result)]`` from a list of pairs or one ExperimentResult (the figures'
    choice alone)."""
    from .verdicts import CHOICES

    if isinstance(runs, ExperimentResult):
        return [(CHOICES[0], runs)]
    return list(runs)


def check_all(
    results: dict,
    remark4_rows: list[dict] | None = None,
    variants: dict | None = None,
    speeds: dict | None = None,
) -> list[Claim]:
    """Every claim for the results ``{experiment key: ExperimentResult}`` present, each
    deterministic one over ``variants`` (``{choice: {key: ExperimentResult}}``, the other
    open choices), Remark 4's on its measured regions, and the ref. [28] speed dependence
    ``speeds`` (``{key: rows}``)."""
    from .verdicts import CHOICES

    def runs(key):
        out = [(CHOICES[0], results[key])]
        for choice, res in (variants or {}).items():
            if key in res:
                out.append((choice, res[key]))
        return out

    out = []
    if "fig3-4" in results:
        out.append(peak_u(runs("fig3-4")))
        out.append(better_transient(runs("fig3-4")))
    for key in ("fig5-6", "fig7-8"):
        if key in results:
            out.append(switching_jump(runs(key)))
            out.append(baseline_balances(runs(key)))
            out.append(better_than_ref28(runs(key), speeds))
    if "fig9" in results:
        out += d2_effect(runs("fig9"))
    if "fig11-12" in results:
        out.append(converges(runs("fig11-12"), T2))
    if remark4_rows:
        out += remark4(remark4_rows)
    return out


__all__ = ["BY_CONSTRUCTION", "FAILS", "HOLDS", "UNDECIDED", "Claim", "check_all"]
