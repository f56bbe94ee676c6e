"""One design, everything about it: the conditions, the singular sets, the linearization.

:func:`design_report` is what ``hsmc design`` prints (``--json``) and renders as text.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .conditions import check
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
