"""Design tools: the paper's stability conditions, placement, singular sets, linear analysis.

>>> from hsmc import design, systems
>>> pendubot = systems.get("pendubot")
>>> [p.alpha for p in design.place(pendubot, [-7, -8, -9])]      # doctest: +ELLIPSIS
[0.6190...]
>>> design.check(pendubot, 0.619, 7.5676, 5.6899).hurwitz
True

See ``docs/design.md``.
"""

from .conditions import Condition, DesignCheck, check, max_mu2, robust, routh_hurwitz
from .derived import entries, reduced_jacobian
from .linear import (
    Controllability,
    controllability,
    linearization,
    lqr_gain,
    stabilizable,
    uncontrollable_modes,
)
from .placement import Placement, check_poles, outer_pfl_gains, outer_smc_gains, place
from .reduced import characteristic_coefficients, eigenvalues
from .remark4 import remark4, scaled_poles
from .report import applicability, design_report
from .singular import (
    SingularPoint,
    SingularSetWarning,
    describe_singular,
    distance_to_singular,
    nearest_singular,
    plot_singular_sets,
    singular_terms,
    warn_near_singular,
)

__all__ = [
    "Condition",
    "applicability",
    "Controllability",
    "DesignCheck",
    "Placement",
    "SingularPoint",
    "SingularSetWarning",
    "characteristic_coefficients",
    "check",
    "check_poles",
    "controllability",
    "describe_singular",
    "design_report",
    "distance_to_singular",
    "eigenvalues",
    "entries",
    "linearization",
    "lqr_gain",
    "max_mu2",
    "nearest_singular",
    "outer_pfl_gains",
    "outer_smc_gains",
    "place",
    "plot_singular_sets",
    "reduced_jacobian",
    "remark4",
    "robust",
    "routh_hurwitz",
    "scaled_poles",
    "singular_terms",
    "stabilizable",
    "uncontrollable_modes",
    "warn_near_singular",
]
