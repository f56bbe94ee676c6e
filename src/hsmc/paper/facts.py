"""The numbers the paper prints and what docs/method.md section 5 lists, each computed here.

The design numbers come from :mod:`hsmc.design` (``check``, ``place``, ``controllability``,
``singular_terms``); the simulations from :func:`hsmc.sim.simulate`. Nothing is copied from
the paper except the printed values it is compared with (:data:`PAPER`).
"""

from __future__ import annotations

import math

import numpy as np

from .. import control, design, sim, systems

#: What the paper prints, to be compared with what hsmc computes.
PAPER = {
    "pendubot": {
        "design": (0.619, 7.5676, 5.6899),
        "eigenvalues": (-6.9942, -7.9998, -9.0158),
        "poles": (-7.0, -8.0, -9.0),
    },
    "furuta": {"design": (3.741, 2.6387, 6.7434), "poles": (-7.0, -8.0, -9.0)},
    "quadrotor-stand": {"design": (1.0, 5.0, 5.0)},
}


def design_numbers(system_name: str) -> dict:
    """Eigenvalues of ``A_nominal`` for the paper's design and the placement at its poles."""
    plant = systems.get(system_name)
    paper = PAPER[system_name]
    out: dict = {"system": system_name, "paper_design": list(paper["design"])}
    chk = design.check(plant, *paper["design"])
    out["eigenvalues"] = [complex(z) for z in chk.eigenvalues]
    out["hurwitz"] = bool(chk.hurwitz)
    out["failures"] = list(chk.failures)
    if "eigenvalues" in paper:
        out["paper_eigenvalues"] = list(paper["eigenvalues"])
    if "poles" in paper:
        out["poles"] = list(paper["poles"])
        sols = design.place(plant, paper["poles"])
        out["placements"] = [(s.alpha, s.c1, s.c2, bool(s.positive)) for s in sols]
    return out


def singular_crossing(system_name: str, alpha: float, axis: int, hi: float) -> float | None:
    """The smallest ``|x_axis|`` in ``(0, hi)`` where ``alpha g2/g1 + 1`` vanishes, the other
    states 0 (``design.singular_terms``, bisection by SciPy); None if it keeps its sign."""
    from scipy.optimize import brentq

    plant = systems.get(system_name)

    def den(v):
        x = np.zeros(4)
        x[axis] = v
        return float(design.singular_terms(plant, alpha, x)[0])

    grid = np.linspace(0.0, hi, 2001)
    vals = np.array([den(v) for v in grid])
    change = np.flatnonzero(np.sign(vals[:-1]) != np.sign(vals[1:]))
    if not change.size:
        return None
    i = int(change[0])
    return float(brentq(den, grid[i], grid[i + 1], xtol=1e-10))


def singular_facts() -> dict:
    """Where the pendubot's and the Furuta design's zeta divisor vanishes, and how far the
    paper's initial states are from it."""
    pend_alpha, fur_alpha = PAPER["pendubot"]["design"][0], PAPER["furuta"]["design"][0]
    out = {}
    out["pendubot_abs_x3"] = singular_crossing("pendubot", pend_alpha, 2, 3.0)
    x1 = singular_crossing("furuta", fur_alpha, 0, 1.5)
    out["furuta_abs_x1"] = x1
    out["furuta_cos_x1"] = None if x1 is None else math.cos(x1)
    pend = systems.get("pendubot")
    out["pendubot_x0_distance"] = {
        str(x0): float(design.distance_to_singular(pend, pend_alpha, np.array(x0)))
        for x0 in ((0.4, 0.2, -0.55, 0.2), (0.4, 0.3, -0.65, 0.31))
    }
    x0 = control.paper_x0("furuta", "smc-smc")
    out["furuta_x0_distance"] = {
        str(tuple(x0)): float(design.distance_to_singular(systems.get("furuta"), fur_alpha, x0))
    }
    return out


def x1d_initialization(t_final: float = 3.0) -> dict:
    """Theorem 1 on the pendubot from Fig. 3's x(0) with ``x5(0), x6(0)`` = ``x1(0), x2(0)``
    (the default) and = 0: status and reason of each."""
    plant = systems.get("pendubot")
    ctrl = control.get("pfl-smc", plant)
    x0 = list(control.paper_x0("pendubot", "pfl-smc"))
    out = {"x0": x0}
    for name, kw in (
        ("no initial tracking error", {}),
        ("x1d(0) = x1d'(0) = 0", {"x1d0": 0.0, "dx1d0": 0.0}),
    ):
        traj = sim.simulate(plant, ctrl, x0, t_final=t_final, **kw)
        out[name] = {
            "status": traj.status,
            "reason": traj.reason,
            "settling_time": traj.settling_time,
        }
    return out


def quadrotor_facts(traj) -> dict:
    """Controllability at r = 0 and r > 0, A_nominal's eigenvalues for the paper's design, and
    the final angles of the run ``traj`` against the closed form of the offset.

    With ``u1 = u2 = u`` and ``r = 0``, ``Ixx phi'' = Iyy theta'' = u``: ``Ixx phi - Iyy theta``
    is conserved (zero initial rates), and at rest on ``S = 0``, ``e = 0``:
    ``alpha c1 theta + c2 phi = 0``. Together: ``phi_end = (Ixx phi0 - Iyy theta0) /
    (Ixx + Iyy c2 / (alpha c1))``, ``theta_end = -c2 phi_end / (alpha c1)``.
    """
    plant = systems.get("quadrotor-stand")
    p = plant.params
    alpha, c1, c2 = PAPER["quadrotor-stand"]["design"]
    out = {
        "rank_r0": design.controllability(plant).rank,
        "rank_r50": design.controllability(systems.get("quadrotor-stand", r=50.0)).rank,
    }
    out["eigenvalues"] = [complex(z) for z in design.check(plant, alpha, c1, c2).eigenvalues]
    phi0, theta0 = traj.x[0, 0], traj.x[0, 2]
    phi_end = (p["Ixx"] * phi0 - p["Iyy"] * theta0) / (p["Ixx"] + p["Iyy"] * c2 / (alpha * c1))
    out["closed_form_deg"] = (math.degrees(phi_end), math.degrees(-c2 * phi_end / (alpha * c1)))
    out["simulated_deg"] = (math.degrees(traj.x[-1, 0]), math.degrees(traj.x[-1, 2]))
    conserved = p["Ixx"] * traj.x[:, 0] - p["Iyy"] * traj.x[:, 2]
    out["conserved_drift"] = float(np.max(np.abs(conserved - conserved[0])))
    return out


#: Sensors of the board run: angle noise 0.05 deg, rate noise 0.1 deg/s (std, seeded) and
#: 4096-count encoders on both angles (docs/hardware.md).
BOARD = dict(noise_std=(math.radians(0.05), math.radians(0.1)) * 2, counts_per_rev=4096, seed=0)


def quadrotor_rates(rates=(50, 100, 200, 500, 1000), t_final: float = 8.0) -> list[dict]:
    """Figs. 14-15 on a board: the quadrotor stand's Theorem 1 loop sampled at each rate with
    the :data:`BOARD` sensors (``hsmc.sim.hardware.rate_sweep``): offsets and chattering."""
    from ..sim.hardware import Imperfections, rate_sweep

    plant = systems.get("quadrotor-stand")
    ctrl = control.get("pfl-smc", plant)
    return rate_sweep(
        plant,
        ctrl,
        control.paper_x0("quadrotor-stand"),
        rates,
        t_final=t_final,
        tail=2.0,
        imperfections=Imperfections(**BOARD),
    )


#: Remark 4's family: the paper's eigenvalues {-7, -8, -9} scaled (slower < 1 < faster).
REMARK4_SCALES = (0.5, 0.75, 1.0, 1.5, 2.0)


def remark4_region(
    system_name: str = "pendubot",
    scales=REMARK4_SCALES,
    n: int = 3000,
    seed: int = 0,
    t_final: float = 5.0,
) -> list[dict]:
    """Theorem 1's measured region for slower, the paper's and faster inner-loop eigenvalues.

    Each scale ``s`` places ``s * {-7, -8, -9}`` (:func:`hsmc.design.place`, the positive
    design), and Theorem 1 (other gains the paper's, ``sat:0.05``) runs from ``n`` seeded
    states uniform in the benchmark's ROA box (:func:`hsmc.analysis.benchmark.roa_states`)
    on the batch engine, ``t_final`` = 5 s at a 1 ms step; success as in the benchmark.

    Returns
    -------
    list of dict
        One per scale, in the order given: ``scale``, ``poles``, ``alpha``, ``c1``, ``c2``,
        ``fraction``, ``k`` (converged), ``wilson`` (95%), ``n``, ``distance`` (to the
        singular set [rad]).
    """
    from dataclasses import replace

    from ..analysis import benchmark as bm
    from ..analysis.stats import wilson_interval

    plant = systems.get(system_name)
    base = PAPER[system_name]["poles"]
    x0 = bm.roa_states(replace(bm.FULL, roa_samples=n), seed, system_name)
    rows = []
    for s in scales:
        poles = [s * p for p in base]
        d = next((d for d in design.place(plant, poles) if d.positive), None)
        if d is None:
            raise ValueError(f"no positive design places {poles} for {system_name}")
        ctrl = control.get(
            "pfl-smc", plant, switch=bm.DEFAULT_SWITCH, alpha=d.alpha, c1=d.c1, c2=d.c2
        )
        res = bm.batch(plant, ctrl, x0, t_final=t_final, dt=1e-3)
        k = int(np.sum(bm.success(plant, res)))
        rows.append(
            {
                "scale": float(s),
                "poles": [round(p, 6) for p in poles],
                "alpha": d.alpha,
                "c1": d.c1,
                "c2": d.c2,
                "fraction": k / n,
                "k": k,
                "wilson": wilson_interval(k, n),
                "n": n,
                "distance": float(design.distance_to_singular(plant, d.alpha, np.zeros(4))),
            }
        )
    return rows


def warm_remark4() -> None:
    """:func:`remark4_region` in small (its kernel, the lanes of Theorem 1 on the pendubot:
    sixteen states, the fewest that run in lanes, over ten steps): what a compile-ahead
    worker of ``hsmc reproduce`` runs."""
    remark4_region(scales=(1.0,), n=16, t_final=0.01)


def ref28_speeds(experiment, lams=None) -> list[dict]:
    """ref. [28] in ``experiment`` (Figs. 5-8) at each first-phase speed ``lam`` of its
    tuning grid (default: the grid ``switching-collocated``'s), the rest as in the figure:
    ``lam``, ``status``, ``ok``, ``iae`` (total of x1..x4), ``jump`` [N m] (None if it
    never switched). How the "Theorem 2 performs better" verdict depends on that speed."""
    from dataclasses import replace

    from ..tune.baselines import GRIDS
    from .experiments import REF28, ref28_gains
    from .runner import simulate_run

    if lams is None:
        lams = sorted({c["lam"] for c in GRIDS["switching-collocated"]})
    run = next(r for r in experiment.runs if r.label == REF28)
    rows = []
    for lam in lams:
        res = simulate_run(experiment, replace(run, gains={**run.gains, **ref28_gains(lam)}))
        jump = res.control_jump()
        rows.append(
            {
                "lam": float(lam),
                "status": res.traj.status,
                "ok": res.traj.ok,
                "iae": float(sum(res.traj.metrics()["iae"])),
                "jump": None if jump is None else jump[0],
            }
        )
    return rows
