"""Default gains and initial states per (controller, system): the paper's where it gives them.

Each entry says where its numbers come from. Names are hsmc's (docs/symbols.md maps them
to the paper's symbols; Theorem 2's renamed constants are translated here once).
"""

from __future__ import annotations

import math

_PENDUBOT_INNER = dict(alpha=0.619, c1=7.5676, c2=5.6899)  # (50), eigenvalues {-7, -8, -9}
_FURUTA_INNER = dict(alpha=3.741, c1=2.6387, c2=6.7434)  # (54), eigenvalues {-7, -8, -9}
_QUAD_INNER = dict(alpha=1.0, c1=5.0, c2=5.0)  # Section 5
_T2_OUTER = dict(c_outer=2.0, k_outer=2.5, eta_outer=0.1, D1=0.5, k=2.5, eta=0.1, D2=0.5)

#: (controller, system) -> (gains, x0, source)
DEFAULTS: dict[tuple[str, str], tuple[dict, tuple, str]] = {
    ("pfl-smc", "pendubot"): (
        dict(_PENDUBOT_INNER, k=2.5, eta=0.1, k1=190.0, k2=19.0),
        (0.4, 0.2, -0.55, 0.2),
        "paper (49)-(50), Fig. 3",
    ),
    ("smc-smc", "pendubot"): (
        dict(_PENDUBOT_INNER, **_T2_OUTER),
        (0.4, 0.3, -0.65, 0.31),
        "paper (51), Fig. 5",
    ),
    ("pfl-smc", "furuta"): (
        dict(_FURUTA_INNER, k=2.5, eta=0.1, k1=190.0, k2=19.0),
        (0.6, 0.3, -0.9, 0.3),
        "inner loop (54), outer loop as the pendubot's (not in the paper)",
    ),
    ("smc-smc", "furuta"): (
        dict(_FURUTA_INNER, **_T2_OUTER),
        (0.6, 0.3, -0.9, 0.3),
        "paper (54)-(55), Fig. 11",
    ),
    ("pfl-smc", "quadrotor-stand"): (
        dict(_QUAD_INNER, k=2.5, eta=2.0, k1=190.0, k2=19.0),
        (math.radians(10), 0.0, math.radians(10), 0.0),
        "paper Section 5, Figs. 14-15",
    ),
    ("smc-smc", "quadrotor-stand"): (
        dict(_QUAD_INNER, **dict(_T2_OUTER, eta=2.0)),
        (math.radians(10), 0.0, math.radians(10), 0.0),
        "inner loop of Section 5, outer loop (51) (not in the paper)",
    ),
}


def paper_x0(system: str, controller: str = "pfl-smc") -> tuple:
    """The default initial plant state for a system (and controller)."""
    key = (controller, system) if (controller, system) in DEFAULTS else ("pfl-smc", system)
    return DEFAULTS[key][1]
