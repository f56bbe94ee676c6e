"""One design, everything about it: the conditions, the singular sets, the linearization.

:func:`design_report` is what ``hsmc design`` prints (``--json``) and renders as text.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..systems import as_system
from .conditions import check
from .defaults import DEFAULTS, is_paper_plant, placed_inner
from .linear import controllability, uncontrollable_modes
from .singular import describe_singular, nearest_singular


def design_report(
    system,
    alpha: float,
    c1: float,
    c2: float,
    mu2: float = 0.0,
    x0s: Sequence | None = None,
    source: str = "",
) -> dict:
    """The JSON-ready report of a design ``(alpha, c1, c2)`` on ``system``.

    Parameters
    ----------
    x0s : sequence of array_like of shape (4,), optional
        Initial states whose distance to the singular sets is reported.
    source : str
        Where the design comes from (e.g. ``"paper (50)"``, ``"placed at -7, -8, -9"``).

    Returns
    -------
    dict
        :meth:`DesignCheck.to_dict` plus ``source``, ``ok`` (Hurwitz, and (45) for
        ``mu2``), ``failures`` (sentences), ``singular`` (:func:`describe_singular`),
        ``initial_states`` (distance of each ``x0``), ``controllable``,
        ``controllability_rank``, ``uncontrollable_modes`` (``[re, im]``).
    """
    system = as_system(system)
    result = check(system, alpha, c1, c2, mu2)
    out = result.to_dict()
    ctrb = controllability(system)
    out.update(
        source=source,
        ok=result.hurwitz and result.robust_ok,
        failures=result.failures,
        singular=describe_singular(system, alpha),
        initial_states=[_initial_state(system, alpha, x0) for x0 in (x0s or [])],
        controllable=ctrb.controllable,
        controllability_rank=ctrb.rank,
        uncontrollable_modes=[[m.real, m.imag] for m in uncontrollable_modes(system)],
        params=dict(system.params),
    )
    out["a"] = list(out["a"])
    out["eigenvalues"] = [list(map(float, e)) for e in np.asarray(out["eigenvalues"])]
    return out


def _initial_state(system, alpha, x0) -> dict:
    near = nearest_singular(system, alpha, x0)
    return {
        "x0": [float(v) for v in x0],
        "distance": min(s.distance for s in near),
        "nearest": [s.to_dict() for s in near],
    }


#: The pole sets the applicability check places: the paper's, and a complex pair.
REAL_POLES = (-7.0, -8.0, -9.0)
COMPLEX_POLES = (-7.0, complex(-8, 2), complex(-8, -2))


def _placement_answer(system, poles) -> dict:
    from .placement import place

    try:
        sols = place(system, poles)
    except ValueError as e:
        return {"feasible": False, "solutions": [], "reason": str(e)}
    good = [p for p in sols if p.positive]
    reason = (
        ""
        if good
        else "every real solution has a parameter <= 0: "
        + "; ".join(f"alpha={p.alpha:.4g}, c1={p.c1:.4g}, c2={p.c2:.4g}" for p in sols)
    )
    return {"feasible": bool(good), "solutions": [p.to_dict() for p in sols], "reason": reason}


def applicability(system) -> dict:
    """Where the method applies to ``system``: the paper's conditions, answered.

    Returns
    -------
    dict
        ``system``; ``collocated`` (``x1`` is the actuated coordinate, ``x3`` unactuated);
        ``controllable``, ``controllability_rank``; ``placement_real`` and
        ``placement_complex`` (:data:`REAL_POLES`, :data:`COMPLEX_POLES`: ``feasible``,
        ``solutions``, ``reason``); ``default_design`` (``alpha, c1, c2``, ``source``) and
        its ``eigenvalues``, ``hurwitz``; ``divisor_at_equilibrium`` (``alpha g2/g1 + 1`` at
        the origin: near 0, zeta's gain is huge there); ``singular`` (:func:`describe_singular`
        of the default design); ``applies`` and ``reasons`` (why not, in sentences).
    """
    system = as_system(system)
    B = list(system.input_entries)
    i = system.outer
    out = {
        "system": system.name,
        "collocated": bool(B[i] != 0 and B[1 - i] == 0),
        "x1": system.state_names[0],
        "x3": system.state_names[2],
    }
    ctrb = controllability(system)
    out.update(controllable=ctrb.controllable, controllability_rank=ctrb.rank)
    out["placement_real"] = _placement_answer(system, REAL_POLES)
    out["placement_complex"] = _placement_answer(system, COMPLEX_POLES)
    reasons = []
    if not ctrb.controllable:
        reasons.append(f"the linearization is not controllable (rank {ctrb.rank} of 4)")
    design = None
    if is_paper_plant(system):
        g, _, src = DEFAULTS[("pfl-smc", system.name)]
        design = dict(alpha=g["alpha"], c1=g["c1"], c2=g["c2"], source=f"paper: {src}")
    else:
        try:
            g, src = placed_inner(system)
            design = dict(g, source=src)
        except ValueError as e:
            reasons.append(str(e))
    out["default_design"] = design
    if design is not None:
        result = check(system, design["alpha"], design["c1"], design["c2"])
        out["eigenvalues"] = [[float(z.real), float(z.imag)] for z in result.eigenvalues]
        out["hurwitz"] = bool(result.hurwitz)
        if not result.hurwitz:
            reasons.append(
                "A_nominal (10) of the default design is not Hurwitz: " + "; ".join(result.failures)
            )
        # how far the origin is from zeta's singular set, in the divisor's own value
        _, _, g1, g2 = system.affine(np.zeros(4))
        out["divisor_at_equilibrium"] = float(design["alpha"] * g2 / g1 + 1.0)
        sing = describe_singular(system, design["alpha"])
        out["singular"] = {
            k: {"text": v["text"], "distance": v["distance_from_equilibrium"]}
            for k, v in sing.items()
        }
    else:
        out["eigenvalues"], out["hurwitz"], out["singular"] = None, False, None
        out["divisor_at_equilibrium"] = None
    out["applies"] = not reasons
    out["reasons"] = reasons
    return out
