"""The baselines' defaults: one tuning procedure, applied to every baseline alike.

The paper gives no gains for its baselines. Each baseline's defaults for a system are the best
candidate of a stated grid (:data:`GRIDS`), ranked by the same nominal metric:

1. converging from every initial state the paper uses for that system (nominal plant, no
   disturbance), then
2. the success fraction over :data:`N_STATES` seeded initial states in the box
   :data:`BOX` (``numpy.random.default_rng(SEED)``, uniform), success as in the benchmark
   (:func:`hsmc.analysis.benchmark.success`), then
3. the lower mean IAE of ``x1..x4`` over the successful states.

Each candidate runs on the batch engine with :data:`T_FINAL`, :data:`DT`, the nominal plant.
The switching controller is tuned with the paper's switching time of Fig. 5
(``t_switch = 3.2 s``). No candidate borrows another controller's gains: the switching
controller's LQR stage has its own weights in its grid.

``python -m hsmc.tune.baselines pendubot`` reruns the procedure and prints the
ranking; the defaults in :mod:`hsmc.control.baselines` are its output, rounded.
"""

from __future__ import annotations

import itertools

import numpy as np

from .. import control, systems
from ..analysis.benchmark import batch, success
from ..control.baselines.lqr import PARAMETERS as LQR_PARAMETERS
from ..control.baselines.switched import collocated_gains, first_phase_gains
from ..control.hierarchical import N_COMMON
from ..design.defaults import DEFAULTS
from ..inputs import seed_value
from ..systems import as_system

#: Seeded states of the metric: uniform in |x1|, |x3| <= 0.3 rad, |x2|, |x4| <= 0.3 rad/s.
BOX = (0.3, 0.3, 0.3, 0.3)
N_STATES, SEED = 64, 0
T_FINAL, DT = 10.0, 1e-3
#: Shape of the first phase's eigenvalues (scaled by ``lam``): 4 distinct reals.
FIRST_PHASE_SHAPE = (1.0, 1.2, 1.4, 1.6)

_Q = (1.0, 10.0, 100.0)
_QD = (0.1, 1.0, 10.0)

#: First-phase speeds of the switching controller's grids.
LAMS = (1.0, 2.0, 3.0, 4.0, 6.0, 8.0)

#: Candidate grids per baseline (27, 54, 63 and 500 candidates; classic HSMC's stable gains
#: lie in a narrow region of its 4 gains, both signs of alpha tried). ``switching`` is the
#: first phase that holds the passive link, ``switching-collocated`` the paper-faithful one
#: (PFL of x1 alone, :func:`.switched.collocated_gains`; lam up to 10).
GRIDS = {
    "lqr": [dict(q1=a, q2=b, q3=c, q4=b, r=1.0) for a, b, c in itertools.product(_Q, _QD, _Q)],
    "switching": [
        dict(lam=lam, q1=a, q2=b, q3=a, q4=b, r=1.0, t_switch=3.2)
        for lam, a, b in itertools.product(LAMS, _Q, _QD)
    ],
    "switching-collocated": [
        dict(lam=lam, q1=a, q2=b, q3=a, q4=b, r=1.0, t_switch=3.2)
        for lam, a, b in itertools.product((*LAMS, 10.0), _Q, _QD)
    ],
    "classic-hsmc": [
        dict(alpha=s * a, c1=c1, c2=c2, k=k, eta=0.1)
        for s, a, c1, c2, k in itertools.product(
            (-1.0, 1.0),
            (0.5, 1.0, 1.5, 2.0, 3.0),
            (2.0, 5.0, 10.0, 15.0, 20.0),
            (2.0, 5.0, 10.0, 15.0, 20.0),
            (5.0, 15.0),
        )
    ],
}

#: The registered controller each grid tunes (a grid's own name where absent).
CONTROLLER = {"switching-collocated": "switching"}

#: Switching function of the laws that have one (classic HSMC), during tuning.
SWITCH = "sat:0.05"


def states(system_name: str) -> tuple[np.ndarray, np.ndarray]:
    """``(paper, box)``: the paper's initial states for the system, shape (k, 4), and the
    :data:`N_STATES` seeded states of the box, shape (N_STATES, 4)."""

    paper = sorted(
        {x0 for (_, s), (_, x0, src) in DEFAULTS.items() if s == system_name and "paper" in src}
    )
    box = np.random.default_rng(SEED).uniform(-1.0, 1.0, (N_STATES, 4)) * np.array(BOX)
    return np.array(paper, dtype=float).reshape(-1, 4), box


def candidate_gains(system, name: str, cand: dict) -> dict:
    """The controller's gains for one grid entry (the switching controller's ``lam`` becomes
    its first-phase gains by :func:`.switched.first_phase_gains`)."""

    cand = dict(cand)
    if name == "switching":
        lam = cand.pop("lam")
        cand.update(first_phase_gains(system, -lam * np.array(FIRST_PHASE_SHAPE)))
    elif name == "switching-collocated":
        cand.update(collocated_gains(cand.pop("lam")))
    return cand


def evaluate(system, controller, x0: np.ndarray):
    """``(success (n,) bool, total IAE (n,))`` of a controller from ``x0`` (n, 4), nominal."""

    res = batch(system, controller, x0, t_final=T_FINAL, dt=DT)
    return success(system, res), res.metrics()["iae"].sum(axis=1)


def tune(system, name: str, progress=None) -> list[dict]:
    """Every candidate of ``GRIDS[name]`` with its metric, best first.

    Returns
    -------
    list of dict
        ``gains`` (the controller's), ``candidate`` (the grid entry), ``paper_ok`` (converges
        from every paper state), ``fraction`` (success over the box states), ``iae`` (mean
        over the successful box states; inf if none).
    """

    if name not in GRIDS:
        raise ValueError(f"no tuning grid for {name!r}; accepted: {list(GRIDS)}")
    paper, box = states(system.name)
    controller = CONTROLLER.get(name, name)
    switch = "sgn" if controller in ("lqr", "switching") else SWITCH
    rows = []
    for i, cand in enumerate(GRIDS[name]):
        gains = candidate_gains(system, name, cand)
        try:
            ctrl = control.get(controller, system, switch=switch, **gains)
        except ValueError as e:  # e.g. a sign the law does not accept
            rows.append(
                dict(
                    candidate=cand,
                    gains=gains,
                    paper_ok=False,
                    fraction=0.0,
                    iae=np.inf,
                    reason=str(e),
                )
            )
            continue
        ok_p, _ = evaluate(system, ctrl, paper) if len(paper) else (np.ones(0, bool), None)
        ok_b, iae = evaluate(system, ctrl, box)
        rows.append(
            dict(
                candidate=cand,
                gains=gains,
                paper_ok=bool(np.all(ok_p)),
                fraction=float(np.mean(ok_b)),
                iae=float(np.mean(iae[ok_b])) if ok_b.any() else np.inf,
            )
        )
        if progress is not None:
            progress(i + 1)
    rows.sort(key=lambda r: (not r["paper_ok"], -r["fraction"], r["iae"]))
    return rows


def main(argv=None) -> None:  # pragma: no cover - a documented script
    import sys

    args = sys.argv[1:] if argv is None else argv
    system = systems.get(args[0] if args else "pendubot")
    for name in args[1:] or list(GRIDS):
        rows = tune(system, name)
        print(f"## {name} on {system.name}: {len(rows)} candidates, best 3")
        for r in rows[:3]:
            g = ", ".join(f"{k}={v:.4g}" for k, v in r["gains"].items())
            print(f"paper_ok={r['paper_ok']} fraction={r['fraction']:.3f} iae={r['iae']:.4g}: {g}")


def roa_level(system, controller, n: int = 400, seed: int = 0, box=(0.6, 0.5, 0.6, 0.5)):
    """An estimate of the LQR stage's region of attraction as a level of its ``V = x^T P x``:
    the largest ``c`` such that every one of ``n`` seeded states (uniform in the box
    ``|x_i| <= box_i`` [rad, rad/s], ``default_rng(seed)``) with ``V <= c`` is balanced by
    the stage alone (5 s at 1 ms on the batch engine, success as in the benchmark).

    Parameters
    ----------
    system : MechanicalSystem or str
        Or a built-in system's name (:func:`hsmc.systems.as_system`).
    controller : Controller
        A ``switching`` controller (its LQR stage's weights are used).
    n, seed, box
        The sample.

    Returns
    -------
    float
        The level for ``v_switch`` (the largest sampled ``V`` if no state failed).
    """
    system = as_system(system)
    weights = {k: controller.gains[k] for k in LQR_PARAMETERS}
    stage = control.get("lqr", system, **weights)
    x = np.random.default_rng(seed_value(seed)).uniform(-1.0, 1.0, (n, 4)) * np.asarray(box, float)
    ok = success(system, batch(system, stage, x, t_final=5.0, dt=1e-3))
    p_off = N_COMMON + len(LQR_PARAMETERS) + 4
    P = stage.gains_vector[p_off : p_off + 16].reshape(4, 4)
    V = np.einsum("ni,ij,nj->n", x, P, x)
    return float(np.min(V[~ok])) if np.any(~ok) else float(np.max(V))


if __name__ == "__main__":  # pragma: no cover
    main()
