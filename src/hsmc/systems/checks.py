"""Is a system's parameter set physical? Positive masses and inertias, ``D(q)`` positive
definite where the run can go.

Used by the CLI on every ``--param`` / ``--plant-param`` that changes a system's values, and
available to the API as :func:`check_physical`.
"""

from __future__ import annotations

import math

import numpy as np

#: Half-width [rad] of the square of ``(x1, x3)`` on which ``D`` is checked, and its points.
GRID_SPAN, GRID_POINTS = math.pi, 25


def _positive_by_unit(unit: str) -> bool:
    """A parameter measured in kg (a mass, an inertia, a mass moment) must be > 0."""
    return "kg" in unit.replace(" ", "").split("/")[0]


def inertia_on_grid(system, span: float = GRID_SPAN, n: int = GRID_POINTS) -> np.ndarray:
    """``D`` on an ``n`` x ``n`` grid of ``(x1, x3)`` in ``[-span, span]`` around the
    equilibrium, shape (n * n, 2, 2) (``D`` depends on the positions only).

    A system read from its model card evaluates the card's checked trees of ``D`` (no
    sympy); any other lambdifies its sympy ``D``."""
    t = np.linspace(-span, span, n)
    a, b = (v.ravel() for v in np.meshgrid(t, t, indexing="ij"))
    # the equilibrium itself first (a grid of odd n holds it too)
    a, b = np.concatenate([[0.0], a]), np.concatenate([[0.0], b])
    zero = np.zeros_like(a)
    out = np.empty((a.size, 2, 2))
    trees = system.__dict__.get("_D_trees")
    if trees is not None:
        from .exprjson import evaluate

        params = dict(zip(system.params, system.p, strict=True))
        for k, (u, v) in enumerate(zip(a, b, strict=True)):
            values = {"x1": u, "x2": 0.0, "x3": v, "x4": 0.0, **params}
            out[k] = np.reshape([evaluate(tree, values) for tree in trees], (2, 2))
        return out
    import sympy as sp

    from .mechanical import X

    sub, _ = system._to_state()
    D = system.D.subs(sub)
    for i in range(2):
        for j in range(2):
            entry = sp.lambdify([X, system.param_symbols], D[i, j], "numpy")
            out[:, i, j] = np.broadcast_to(
                np.asarray(entry((a, zero, b, zero), system.p), float), a.shape
            )
    return out


def check_physical(system, span: float = GRID_SPAN, n: int = GRID_POINTS) -> None:
    """Raise ValueError naming the parameter and the reason when ``system`` is not physical.

    Checked: every parameter finite; each one measured in kg (``system.units``) > 0;
    ``D(q)`` symmetric positive definite at the equilibrium and on an ``n`` x ``n`` grid of
    the two positions over ``[-span, span]`` [rad] around it.
    """
    values = dict(system.params)
    for name, v in values.items():
        if not math.isfinite(v):
            raise ValueError(f"{system.name}: parameter {name}={v} is not finite")
        unit = system.units.get(name, "")
        if _positive_by_unit(unit) and not v > 0:
            raise ValueError(
                f"{system.name}: parameter {name}={v:g} [{unit}] must be > 0 "
                "(a mass, an inertia or a mass moment)"
            )
    D = inertia_on_grid(system, span, n)
    if not np.all(np.isfinite(D)):
        raise ValueError(f"{system.name}: D(q) is not finite with parameters {values}")
    d11, d12, d21, d22 = D[:, 0, 0], D[:, 0, 1], D[:, 1, 0], D[:, 1, 1]
    det = d11 * d22 - d12 * d21
    scale = np.maximum(np.abs(d11) + np.abs(d22), np.finfo(float).tiny)
    bad = np.flatnonzero((d11 <= 0) | (det <= 1e-12 * scale**2))
    if bad.size:
        i = int(bad[0])
        where = "at the equilibrium" if i == 0 else "at (x1, x3) = ({:.3g}, {:.3g}) rad"
        t = np.linspace(-span, span, n)
        if i:
            where = where.format(t[(i - 1) // n], t[(i - 1) % n])
        raise ValueError(
            f"{system.name}: D(q) is not positive definite {where} with parameters "
            f"{values} (D11 = {d11[i]:.4g}, det D = {det[i]:.4g}): not a physical plant"
        )
