"""The paper's claims, checked on experiment results: each a direction with its numbers.

Every check returns a :class:`Claim` whose ``holds`` is computed from the run, and whose
``evidence`` gives the numbers it was decided on.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .experiments import REF28, T1, T2
from .runner import ExperimentResult

#: A control jump is "visible" when it exceeds this multiple of the run's median change of u
#: from one sample to the next.
JUMP_FACTOR = 100.0


@dataclass(frozen=True)
class Claim:
    figure: str
    statement: str
    holds: bool
    evidence: str

    def to_dict(self) -> dict:
        return {
            "figure": self.figure,
            "statement": self.statement,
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
        f"peak |u|: Theorem 2 {u2:.4g}, Theorem 1 {u1:.4g}",
    )


def switching_jump(result: ExperimentResult) -> Claim:
    """Figs. 6 and 8: ref. [28]'s control jumps at its switching time."""
    r = result.by_label(REF28)
    fig = result.experiment.figures[-1]
    jump = r.control_jump()
    if jump is None:
        return Claim(
            fig,
            "ref. [28]'s control jumps at its switching time",
            False,
            "the switching controller never switched",
        )
    size, typical = jump
    ratio = size / typical if typical > 0 else float("inf")
    return Claim(
        fig,
        "ref. [28]'s control jumps at its switching time",
        bool(ratio > JUMP_FACTOR),
        f"|u(t_s) - u(t_s-)| = {size:.4g} at t_s = {r.switch_time:.4g} s, "
        f"{ratio:.3g} x the run's median sample-to-sample change {typical:.3g} "
        f"(visible: > {JUMP_FACTOR:g} x)",
    )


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
        f"{traj.settling_time}",
    )


def check_all(results: dict) -> list[Claim]:
    """Every claim for the results ``{experiment key: ExperimentResult}`` present."""
    out = []
    if "fig3-4" in results:
        out.append(peak_u(results["fig3-4"]))
    for key in ("fig5-6", "fig7-8"):
        if key in results:
            out.append(switching_jump(results[key]))
    if "fig9" in results:
        out += d2_effect(results["fig9"])
    if "fig11-12" in results:
        out.append(converges(results["fig11-12"], T2, 1e-2))
    return out
