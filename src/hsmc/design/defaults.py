"""Default designs, gains and initial states that belong to the plant.

- The paper's numbers (:data:`DEFAULTS`) are used only on the plant the paper designed them
  for: its system with Table I-III's parameter values. Each entry says where it comes from.
- On any other plant (other parameter values, or a system the paper does not treat), the
  inner loop ``alpha, c1, c2`` of Theorems 1 and 2 is placed for that plant
  (:func:`placed_inner`): the eigenvalues of ``A_nominal`` (10) at the paper's
  ``{-7, -8, -9}``, or, where that has no positive ``alpha, c1, c2``, at the first of
  :data:`POLE_SCALES` times them that has (the documented default poles). The outer loops
  keep the paper's error dynamics (Theorem 1: ``k1 = 190, k2 = 19``, poles
  ``-9.5 +- 9.99j``; Theorem 2: ``c_outer = 2, k_outer = 2.5``), which do not depend on the
  plant. Where no placement exists the controller refuses, with the reason.

Names are hsmc's (docs/symbols.md maps them to the paper's symbols; Theorem 2's renamed
constants are translated here once).
"""

from __future__ import annotations

import math

from ..systems import BUILTIN, as_system, get
from .placement import place

_PENDUBOT_INNER = dict(alpha=0.619, c1=7.5676, c2=5.6899)  # (50), eigenvalues {-7, -8, -9}
_FURUTA_INNER = dict(alpha=3.741, c1=2.6387, c2=6.7434)  # (54), eigenvalues {-7, -8, -9}
_QUAD_INNER = dict(alpha=1.0, c1=5.0, c2=5.0)  # Section 5
_T1_OUTER = dict(k=2.5, eta=0.1, k1=190.0, k2=19.0)  # (49)
_T2_OUTER = dict(c_outer=2.0, k_outer=2.5, eta_outer=0.1, D1=0.5, k=2.5, eta=0.1, D2=0.5)

#: (controller, system) -> (gains, x0, source): the paper's numbers, for the paper's plants.
DEFAULTS: dict[tuple[str, str], tuple[dict, tuple, str]] = {
    ("pfl-smc", "pendubot"): (
        dict(_PENDUBOT_INNER, **_T1_OUTER),
        (0.4, 0.2, -0.55, 0.2),
        "paper (49)-(50), Fig. 3",
    ),
    ("smc-smc", "pendubot"): (
        dict(_PENDUBOT_INNER, **_T2_OUTER),
        (0.4, 0.3, -0.65, 0.31),
        "paper (51), Fig. 5",
    ),
    ("pfl-smc", "furuta"): (
        dict(_FURUTA_INNER, **_T1_OUTER),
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

#: Default initial states of the systems the paper does not treat (not the paper's):
#: a displacement of the passive coordinate, and of the actuated one, within each one's
#: converged region (docs/systems.md), in the state's units.
X0: dict[str, tuple] = {
    "acrobot": (0.05, 0.0, 0.05, 0.0),  # elbow [rad], shoulder [rad]
    "cart-pole": (0.1, 0.0, 0.1, 0.0),  # x [m], theta [rad]
    "inertia-wheel": (0.0, 0.0, 0.1, 0.0),  # wheel [rad], pendulum [rad]
    "tora": (0.05, 0.0, 0.005, 0.0),  # rotor [rad], cart [m]: 1 cm already diverges
    "crane": (0.2, 0.0, 0.2, 0.0),  # x [m], phi [rad]
}

#: Laws whose inner loop is the paper's ``alpha, c1, c2`` (placed for the plant).
INNER = ("alpha", "c1", "c2")
OUTER = {"pfl-smc": _T1_OUTER, "smc-smc": _T2_OUTER}

#: The default poles: the paper's, scaled by the first of these that places.
PAPER_POLES = (-7.0, -8.0, -9.0)
POLE_SCALES = (1.0, 1.5, 2.0, 3.0, 5.0, 10.0)


def paper_x0(system, controller: str = "pfl-smc") -> tuple:
    """The default initial plant state for a system (a MechanicalSystem or a built-in one's
    name, :func:`hsmc.systems.as_system`; looked up by its name) and controller: the
    paper's, or :data:`X0` for the systems it does not treat.

    Raises
    ------
    ValueError
        For a system with no default initial state.
    """
    system = as_system(system).name
    key = (controller, system) if (controller, system) in DEFAULTS else ("pfl-smc", system)
    if key in DEFAULTS:
        return DEFAULTS[key][1]
    if system in X0:
        return X0[system]
    raise ValueError(f"no default initial state for system {system!r}; give x0")


def is_paper_plant(system) -> bool:
    """Whether ``system`` is the paper's plant: a built-in paper system with the values of
    its table (the paper's gains were designed for exactly that plant)."""
    if system.name not in BUILTIN or ("pfl-smc", system.name) not in DEFAULTS:
        return False
    nominal = get(system.name)
    return system is nominal or (
        dict(system.params) == dict(nominal.params)
        and system.x1 == nominal.x1
        # the same model card (no sympy), or else the same derived expressions
        and (system.model_key == nominal.model_key or system.affine_exprs == nominal.affine_exprs)
    )


def _fmt(p: complex) -> str:
    return f"{p.real:g}" if p.imag == 0 else f"{p.real:g}{p.imag:+g}j"


_PLACED: dict = {}


def _placed(key, system) -> tuple:
    if key not in _PLACED:
        _PLACED[key] = _place_ladder(system)
    return _PLACED[key]


def _place_ladder(system) -> tuple:
    tried = []
    for scale in POLE_SCALES:
        poles = [scale * p for p in PAPER_POLES]
        try:
            good = [p for p in place(system, poles) if p.positive]
        except ValueError as e:
            tried.append(f"{', '.join(map(_fmt, poles))}: {e}")
            continue
        if good:
            d = good[0]
            return (d.alpha, d.c1, d.c2), tuple(poles), ""
        tried.append(f"{', '.join(map(_fmt, poles))}: no solution with alpha, c1, c2 > 0")
    return None, None, "; ".join(tried)


def placed_inner(system) -> tuple[dict, str]:
    """The default inner loop for ``system``: ``alpha, c1, c2`` placed for its parameters.

    Returns
    -------
    gains : dict
        ``alpha``, ``c1``, ``c2``.
    source : str
        Which poles, for which plant.

    Raises
    ------
    ValueError
        If no pole set of the default ladder has a positive placement, with each reason.
    """
    key = (system.name, system.x1, tuple(system.p), system.affine_source)
    design, poles, why = _placed(key, system)
    if design is None:
        raise ValueError(
            f"the method has no default inner loop for {system.name} with these parameters: "
            f"no eigenvalues of A_nominal in {list(POLE_SCALES)} x (-7, -8, -9) can be "
            f"placed with alpha, c1, c2 > 0 ({why}); give alpha, c1, c2 (see hsmc design)"
        )
    scale = poles[0] / PAPER_POLES[0]
    which = "the paper's poles" if scale == 1 else f"{scale:g} x the paper's poles"
    return dict(zip(INNER, design, strict=True)), (
        f"inner loop placed for this plant at {', '.join(map(_fmt, poles))} ({which})"
    )


def plant_defaults(spec, system, given) -> tuple[dict, str]:
    """Default gains of law ``spec`` on ``system`` for the gains not in ``given``.

    Returns
    -------
    gains : dict
        Defaults (``given`` not applied).
    source : str
        Where the design in use comes from, in words (``Controller.describe()['design']``).

    Raises
    ------
    ValueError
        When the paper's method has no default on this plant (no positive placement), with
        the reason.
    """
    if spec.name in OUTER and is_paper_plant(system):
        gains, _, source = DEFAULTS[(spec.name, system.name)]
        inner_given = all(k in given for k in INNER)
        return dict(gains), ("given" if inner_given else f"paper's design: {source}")
    if spec.name in OUTER:
        outer = dict(OUTER[spec.name])
        if all(k in given for k in INNER):
            return outer, "inner loop given; outer loop as the paper's (49)/(51)"
        inner, source = placed_inner(system)
        return dict(outer, **inner), source + "; outer loop as the paper's (49)/(51)"
    gains = dict(spec.defaults.get(system.name, spec.defaults.get("*", {})))
    if system.name in spec.defaults:
        return gains, f"defaults of {spec.name} for {system.name}"
    if gains:
        return gains, f"defaults of {spec.name} for any plant"
    return gains, "given"
