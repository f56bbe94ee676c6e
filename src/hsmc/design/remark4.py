"""Remark 4 in numbers: faster inner-loop eigenvalues move the singular set
``alpha g2/g1 + 1 = 0`` closer to the equilibrium, shrinking the admissible initial states.

For each eigenvalue choice the design is placed (:func:`hsmc.design.place`) and the distance
from the equilibrium to the nearer singular set is measured
(:func:`hsmc.design.distance_to_singular`, Euclidean in the (x1, x3) plane [rad]). The
distance is a proxy; :func:`hsmc.tune.remark4.measure` adds what Remark 4 is about, measured
on the batch engine (the region itself and the transient each design buys).
"""

from __future__ import annotations

import numpy as np

from ..systems import as_system
from .placement import place
from .singular import distance_to_singular


def scaled_poles(base, scales) -> list[list[complex]]:
    """The family ``s * base`` for each scale ``s > 0`` (same shape, faster for ``s > 1``)."""
    out = []
    for s in scales:
        s = float(s)
        if not (np.isfinite(s) and s > 0):
            raise ValueError(f"pole scales must be finite and > 0, got {s}")
        out.append([s * complex(p) for p in base])
    return out


def remark4(system, pole_sets) -> list[dict]:
    """Distance from the equilibrium to the singular set for a family of eigenvalue choices.

    Parameters
    ----------
    system : MechanicalSystem or str
        Or a built-in system's name (:func:`hsmc.systems.as_system`).
    pole_sets : sequence of sequences of 3 numbers
        Eigenvalues of ``A_nominal`` for each design.

    Returns
    -------
    list of dict
        One per pole set and positive placement, in input order, with ``poles``
        (``[re, im]`` pairs), ``alpha``, ``c1``, ``c2`` and ``distance`` [rad] (``inf``:
        no singular point within pi rad). A pole set without a positive real design gives
        one entry with ``alpha = c1 = c2 = distance = None`` and the ``reason``.
    """
    system = as_system(system)
    rows = []
    for poles in pole_sets:
        pairs = [[complex(p).real, complex(p).imag] for p in poles]
        try:
            designs = [p for p in place(system, poles) if p.positive]
            reason = "" if designs else "no placement with positive alpha, c1, c2"
        except ValueError as e:
            designs, reason = [], str(e)
        if not designs:
            rows.append(
                {
                    "poles": pairs,
                    "alpha": None,
                    "c1": None,
                    "c2": None,
                    "distance": None,
                    "reason": reason,
                }
            )
        for d in designs:
            rows.append(
                {
                    "poles": pairs,
                    "alpha": d.alpha,
                    "c1": d.c1,
                    "c2": d.c2,
                    "distance": distance_to_singular(system, d.alpha, np.zeros(4)),
                }
            )
    return rows
