"""Run every experiment, write its figures, the claims and ``report.md``: ``hsmc reproduce``."""

from __future__ import annotations

import json
import platform
import time
from dataclasses import dataclass
from pathlib import Path

from .. import control, systems
from ..sim import disturbance as disturbances
from ..sim import kernel_cache
from . import claims as claims_mod
from . import facts, figures, report
from .experiments import EXPERIMENTS
from .runner import run_experiment, warm_run
from .verdicts import CHOICES

#: The experiments whose claims are deterministic: rerun under every open choice.
SPREAD = ("fig3-4", "fig5-6", "fig7-8", "fig9", "fig11-12")


@dataclass
class Reproduction:
    """What :func:`reproduce` wrote and found."""

    out: Path
    results: dict
    claims: list
    figures: list
    report: Path
    wall_s: float

    @property
    def ok(self) -> bool:
        """Every claim holds."""
        return all(c.holds for c in self.claims)


#: ``--only`` name of the Remark 4 check (400 states x 5 pole scales on the batch engine):
#: run with everything, or when named.
REMARK4 = "remark4"


def variants(chosen: list, on_run=None) -> dict:
    """``{choice: {key: ExperimentResult}}``: the deterministic experiments of ``chosen``
    (:data:`SPREAD`) under every open choice but the figures' (:data:`.verdicts.CHOICES`)."""
    from dataclasses import replace

    out = {}
    for choice in CHOICES[1:]:
        out[choice] = {
            e.key: run_experiment(replace(e, dt=choice.dt, dx1d0=choice.dx1d0), on_run)
            for e in chosen
            if e.key in SPREAD
        }
    return out


def select(only=None, t_final=None) -> list:
    """The experiments to run: all, or those whose key or figure is in ``only``; shortened
    to ``t_final`` seconds if given. ``only`` may also name :data:`REMARK4`."""
    chosen = list(EXPERIMENTS)
    if only:
        keys = set(only) - {REMARK4}
        known = {e.key for e in EXPERIMENTS} | {f for e in EXPERIMENTS for f in e.figures}
        known |= {REMARK4}
        unknown = sorted(keys - known)
        if unknown:
            raise ValueError(f"unknown experiment(s) {unknown}; accepted: {sorted(known)}")
        chosen = [e for e in chosen if e.key in keys or set(e.figures) & keys]
    if t_final is not None:
        if not t_final > 0:
            raise ValueError(f"t_final must be > 0, got {t_final}")
        chosen = [e.shortened(t_final) for e in chosen]
    return chosen


def _compile_ahead(chosen: list, with_remark4: bool):
    """Compile the kernels of the experiments' runs (one per system: every built-in law in
    it; none where the loop is built from the shipped IR) in worker processes when two or
    more are missing from the cache, and start Remark 4's (the lanes of Theorem 1 on the
    pendubot) in the background: wait on what this returns before Remark 4 runs."""
    jobs = []
    for e in chosen:
        plant = systems.get(e.system)
        for r in e.runs:
            spec = control.REGISTRY[r.controller]
            pieces = (plant.affine_kernel, spec.law, spec.advance,
                      disturbances.parse(r.disturbance).piece)  # fmt: skip
            jobs.append((pieces, warm_run, (e, r)))
    later = []
    if with_remark4:
        spec, pend = control.REGISTRY["pfl-smc"], systems.get("pendubot")
        lanes = (pend.affine_kernel, spec.law, spec.advance, disturbances.make(None).piece, True)
        later.append((lanes, facts.warm_remark4, ()))
    kernel_cache.compile_ahead(jobs)
    # beside the experiments, which need it last
    return kernel_cache.start_compiling(later, background=True)


def reproduce(
    out, fmt: str = "png", only=None, t_final=None, progress: bool = True, dpi: int = 110
) -> Reproduction:
    """Run the experiments and write ``OUT/figN.FMT``, ``OUT/report.md``, ``OUT/claims.json``.

    Parameters
    ----------
    out : path
        Output folder (created).
    fmt : {"png", "svg", "pdf"}
    only : iterable of str, optional
        Experiment keys or figure names, and ``"remark4"`` for the Remark 4 check (default
        all); only what is named runs.
    t_final : float, optional
        Shorten every horizon to this many seconds (tests; the claims may then not hold).
    progress : bool
        A rich progress bar on stderr, one step per simulated run.
    """
    from ..analysis.progress import progress_bar

    if fmt not in figures.FORMATS:
        raise ValueError(f"unknown figure format {fmt!r}; accepted: {', '.join(figures.FORMATS)}")
    start = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    chosen = select(only, t_final)
    n_spread = sum(len(e.runs) for e in chosen if e.key in SPREAD) * (len(CHOICES) - 1)
    with_remark4 = not only or REMARK4 in set(only)
    # + the open choices, the x1d, design and ref. [28] speed facts, and (when asked) Remark 4
    n_total = sum(len(e.runs) for e in chosen) + n_spread + 3 + with_remark4
    results, written = {}, []
    remark4_kernel = _compile_ahead(chosen, with_remark4)
    with progress_bar(n_total, "hsmc reproduce", unit="runs", enabled=progress) as update:
        done = 0

        def step(_=None):
            nonlocal done
            done += 1
            update(done)

        for e in chosen:
            res = run_experiment(e, on_run=step)
            results[e.key] = res
            written += figures.save(res, out, fmt, dpi=dpi)
        design = [facts.design_numbers(n) for n in ("pendubot", "furuta", "quadrotor-stand")]
        singular = facts.singular_facts()
        step()
        init = facts.x1d_initialization()
        step()
        region = None
        if with_remark4:
            remark4_kernel.wait()
            region = facts.remark4_region()
            step()
        spread = variants(chosen, on_run=step)
        speeds = {e.key: facts.ref28_speeds(e) for e in chosen if e.key in ("fig5-6", "fig7-8")}
        step()
    quad = None
    if "fig14-15" in results:
        quad = facts.quadrotor_facts(results["fig14-15"].results[0].traj)
        quad["rates"] = facts.quadrotor_rates(t_final=min(8.0, t_final or 8.0))
    found = claims_mod.check_all(results, region, spread, speeds)
    wall = time.perf_counter() - start
    header = {
        "experiments": [e.key for e in chosen],
        "format": fmt,
        "shortened_to_s": t_final,
        "python": platform.python_version(),
        "wall_s_before_report": round(wall, 2),
    }
    path = out / "report.md"
    path.write_text(
        report.render(results, found, design, singular, init, quad, fmt, header, region, speeds)
    )
    (out / "claims.json").write_text(json.dumps([c.to_dict() for c in found], indent=1))
    return Reproduction(out, results, found, written, path, time.perf_counter() - start)
