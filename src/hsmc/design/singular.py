"""The singular sets of the laws: where ``zeta`` (6)/(25) divides by ``alpha g2/g1 + 1 = 0``
and where ``u`` (5)/(23) divides by ``g1 = 0`` (docs/method.md section 5).

``g = D(q)^-1 B`` depends on the positions only, so both sets are curves in the
``(x1, x3)`` plane, the same at every velocity (the functions here still evaluate at the
state's own velocities, so a system whose ``B`` depends on them stays correct).

The distance to them is **the Euclidean distance in the (x1, x3) plane [rad]** from the
state's ``(x1, x3)`` to the nearest point of either set, searched within ``window`` rad of
the state: the sets are located as sign changes of ``alpha g2 + g1`` (zero exactly where
``alpha g2/g1 + 1`` is, and continuous across ``g1 = 0``, where the quotient changes sign
through a pole) and of ``g1`` on a grid, then the nearest candidates are refined together to
the foot points of the curve by Newton's method on ``f(q) = 0``, ``(q - p) x grad f(q) = 0``
(vectorized in NumPy, derivatives by central differences). A set that only touches zero
without a sign change is not seen. Everything is evaluated with the system's own ``affine``
(nominal parameters); which variables a set depends on comes from the symbolic numerators
kept in the design cache (:mod:`.derived`).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass
from fractions import Fraction

import numpy as np

from ..systems import as_system

#: Names of the two sets, as reported.
DEN, G1 = "alpha g2/g1 + 1 = 0", "g1 = 0"


class SingularSetWarning(UserWarning):
    """An initial state lies close to a singular set of the law."""


def _states(x) -> np.ndarray:
    x = np.asarray(x, dtype=float)
    if x.shape[-1:] != (4,) or x.ndim not in (1, 2):
        raise ValueError(f"x must have shape (4,) or (N, 4), got {x.shape}")
    if not np.all(np.isfinite(x)):
        raise ValueError("x must be finite")
    return x


def _alpha(alpha) -> float:
    a = float(alpha)
    if not math.isfinite(a):
        raise ValueError(f"alpha must be finite, got {alpha!r}")
    return a


def singular_terms(system, alpha: float, x):
    """The two divisors of the laws at states ``x``.

    Parameters
    ----------
    system : MechanicalSystem or str
        Or a built-in system's name (:func:`hsmc.systems.as_system`).
        Evaluated on its nominal parameters.
    alpha : float
    x : array_like, shape (4,) or (N, 4)
        States ``(x1, x2, x3, x4)`` [rad, rad/s].

    Returns
    -------
    den : float or ndarray, shape (N,)
        ``alpha g2/g1 + 1`` (``inf`` with the sign of ``alpha g2`` where ``g1 == 0``).
    g1 : float or ndarray, shape (N,)
    """
    system = as_system(system)
    x = _states(x)
    alpha = _alpha(alpha)
    _, _, g1, g2 = system.affine(x)
    with np.errstate(divide="ignore", invalid="ignore"):
        den = alpha * np.asarray(g2) / np.asarray(g1) + 1.0
    return (den, g1) if x.ndim == 2 else (float(den), float(g1))


def _fields(system, alpha, x1, x3, x2=0.0, x4=0.0):
    """``(alpha g2 + g1, g1)`` on arrays of positions: both continuous, zero on the sets."""
    x1, x3 = np.broadcast_arrays(np.asarray(x1, float), np.asarray(x3, float))
    pts = np.stack([x1.ravel(), np.full(x1.size, x2), x3.ravel(), np.full(x1.size, x4)], -1)
    _, _, g1, g2 = system.affine(pts)
    return (alpha * g2 + g1).reshape(x1.shape), np.asarray(g1).reshape(x1.shape)


def _crossings(F, u, v):
    """Points ``(x1, x3)`` where ``F`` on the grid ``u`` (x1) by ``v`` (x3) changes sign."""
    pts = []
    U, V = np.meshgrid(u, v, indexing="ij")
    exact = F == 0
    pts.append(np.stack([U[exact], V[exact]], -1))
    for axis in (0, 1):
        a = np.take(F, range(F.shape[axis] - 1), axis=axis)
        b = np.take(F, range(1, F.shape[axis]), axis=axis)
        m = (a * b) < 0
        t = a[m] / (a[m] - b[m])  # linear interpolation of the zero along the edge
        ua, va = (
            np.take(U, range(U.shape[axis] - 1), axis)[m],
            np.take(V, range(V.shape[axis] - 1), axis)[m],
        )
        du = (u[1] - u[0]) if axis == 0 else 0.0
        dv = (v[1] - v[0]) if axis == 1 else 0.0
        pts.append(np.stack([ua + t * du, va + t * dv], -1))
    return np.concatenate(pts) if pts else np.zeros((0, 2))


def _foot_points(field, p, q0, scale, step, h=1e-6, iterations=60):
    """Newton on ``f(q) = 0``, ``(q - p) x grad f(q) = 0`` from each row of ``q0`` at once:
    the nearest points of the curve ``f = 0`` to ``p``. ``field(u, v)`` evaluates ``f`` on
    arrays. A row whose Newton does not settle on the curve within ``step`` (a few grid
    spacings) of its start keeps its start.

    ``grad f`` is a central difference with step ``h``; Newton's Jacobian uses second
    differences with step ``sqrt(h)`` (it only steers the iteration: the point solved for is
    the zero of the equations with the first differences).

    Returns
    -------
    ndarray, shape (M, 2)
    """
    q0 = np.asarray(q0, float).reshape(-1, 2)
    q = q0.copy()
    k = math.sqrt(h)

    def equations(q):
        u, v = q[:, 0], q[:, 1]
        f = field(u, v)
        fx = (field(u + h, v) - field(u - h, v)) / (2 * h)
        fy = (field(u, v + h) - field(u, v - h)) / (2 * h)
        d = q - p
        return f, fx, fy, d

    with np.errstate(all="ignore"):
        for _ in range(iterations):
            f, fx, fy, d = equations(q)
            u, v = q[:, 0], q[:, 1]
            fxx = (field(u + k, v) - 2 * f + field(u - k, v)) / k**2
            fyy = (field(u, v + k) - 2 * f + field(u, v - k)) / k**2
            fxy = (
                field(u + k, v + k) - field(u + k, v - k) - field(u - k, v + k)
                + field(u - k, v - k)
            ) / (4 * k**2)  # fmt: skip
            G = np.stack([f / scale, d[:, 0] * fy - d[:, 1] * fx], -1)
            J = np.empty((len(q), 2, 2))
            J[:, 0, 0], J[:, 0, 1] = fx / scale, fy / scale
            J[:, 1, 0] = fy + d[:, 0] * fxy - d[:, 1] * fxx
            J[:, 1, 1] = -fx + d[:, 0] * fyy - d[:, 1] * fxy
            det = J[:, 0, 0] * J[:, 1, 1] - J[:, 0, 1] * J[:, 1, 0]
            ok = np.isfinite(det) & (det != 0)
            dq = np.zeros_like(q)
            dq[ok, 0] = (J[ok, 1, 1] * G[ok, 0] - J[ok, 0, 1] * G[ok, 1]) / det[ok]
            dq[ok, 1] = (J[ok, 0, 0] * G[ok, 1] - J[ok, 1, 0] * G[ok, 0]) / det[ok]
            dq[~np.isfinite(dq)] = 0.0
            q = q - dq
            if np.all(np.abs(dq) <= 1e-15 * (1 + np.abs(q))):
                break
        f = field(q[:, 0], q[:, 1])
    # judged by the residual and the distance travelled
    good = (np.abs(f) <= 1e-12 * scale) & (np.linalg.norm(q - q0, axis=1) <= step)
    good &= np.all(np.isfinite(q), axis=1)
    return np.where(good[:, None], q, q0)


@dataclass(frozen=True)
class SingularPoint:
    """The nearest point of a singular set to a state.

    Attributes
    ----------
    distance : float
        Euclidean distance in the (x1, x3) plane [rad]; ``inf`` when no point of the set
        lies in the search window.
    point : tuple of 2 float or None
        ``(x1, x3)`` of the nearest point.
    set : str
        ``DEN`` or ``G1``.
    """

    distance: float
    point: tuple | None
    set: str

    def to_dict(self) -> dict:
        return {
            "set": self.set,
            "distance": self.distance,
            "point": None if self.point is None else list(self.point),
        }


def nearest_singular(
    system, alpha: float, x, window: float = math.pi, n: int = 361
) -> list[SingularPoint]:
    """The nearest point of each singular set to state ``x`` (see the module docstring).

    Parameters
    ----------
    x : array_like, shape (4,)
    window : float
        Half-width [rad] of the square searched around ``(x1, x3)``.
    n : int
        Grid points per side of the search (refined by Newton afterwards).

    Returns
    -------
    list of 2 SingularPoint
        For ``DEN`` then ``G1``.
    """
    system = as_system(system)
    x = _states(x)
    if x.ndim != 1:
        raise ValueError(f"x must be one state of shape (4,), got {x.shape}")
    if not (math.isfinite(window) and window > 0):
        raise ValueError(f"window must be > 0, got {window}")
    if n < 3:
        raise ValueError(f"n must be >= 3, got {n}")
    alpha = _alpha(alpha)
    p = np.array([x[0], x[2]])
    u = np.linspace(p[0] - window, p[0] + window, n)
    v = np.linspace(p[1] - window, p[1] + window, n)
    U, V = np.meshgrid(u, v, indexing="ij")
    fields = _fields(system, alpha, U, V, x[1], x[3])
    out = []
    for k, (name, F) in enumerate(zip((DEN, G1), fields, strict=True)):
        pts = _crossings(F, u, v)
        if len(pts) == 0:
            out.append(SingularPoint(math.inf, None, name))
            continue
        scale = float(np.max(np.abs(F[np.isfinite(F)]), initial=0.0)) or 1.0

        def field(a, b, k=k):
            return _fields(system, alpha, a, b, x[1], x[3])[k]

        d = np.linalg.norm(pts - p, axis=1)
        near = pts[np.argsort(d)[:4]]  # a few nearest candidates, refined together
        q = _foot_points(field, p, near, scale, 4 * (u[1] - u[0]))
        dq = np.linalg.norm(q - p, axis=1)
        # the nearest; of points equally near (a symmetric set), the one of least (x1, x3)
        tied = np.flatnonzero(dq <= dq.min() * (1 + 1e-9))
        i = int(tied[np.lexsort((q[tied, 1], q[tied, 0]))[0]])
        out.append(SingularPoint(float(dq[i]), (float(q[i, 0]), float(q[i, 1])), name))
    return out


def distance_to_singular(system, alpha: float, x, window: float = math.pi) -> float:
    """Distance from state ``x`` (shape (4,)) to the nearer singular set.

    The metric: Euclidean distance in the (x1, x3) plane [rad] (both sets are curves
    there, see the module docstring), ``inf`` if neither set lies within ``window`` rad.
    """
    system = as_system(system)
    return min(s.distance for s in nearest_singular(system, alpha, x, window))


def warn_near_singular(system, alpha: float, x0, margin: float = 0.2) -> float:
    """Warn (:class:`SingularSetWarning`) when ``x0`` is within ``margin`` rad of a singular
    set; returns the distance."""
    system = as_system(system)
    d = nearest_singular(system, alpha, x0)
    near = min(d, key=lambda s: s.distance)
    if near.distance < margin:
        warnings.warn(
            f"initial state {[float(v) for v in np.asarray(x0, float)]} is "
            f"{near.distance:.3g} rad from the "
            f"singular set {near.set} of {system.name} (alpha = {alpha:g}) at (x1, x3) = "
            f"({near.point[0]:.4g}, {near.point[1]:.4g}): the law blows up there",
            SingularSetWarning,
            stacklevel=2,
        )
    return near.distance


def _depends_on(system, alpha, which, whole: bool = False) -> list[str]:
    """The state variables the set's defining function depends on (symbolically): its
    numerator (where it vanishes), or with ``whole`` the function itself.

    The numerator of ``alpha g2 + g1`` (or ``g1``) over a common denominator is kept in the
    design cache as monomials with coefficients ``c0 + alpha c1``: at this ``alpha`` it
    depends on the variables of the monomials whose coefficient does not vanish.
    """
    from ..systems.exprjson import free_names
    from ..systems.mechanical import STATE_NAMES
    from .derived import derived
    from .reduced import exact

    if whole:
        trees = system.__dict__.get("_affine_trees")
        if trees is None:
            from ..systems.exprjson import to_tree

            trees = [to_tree(e) for e in system.affine_exprs]
        used = free_names(trees[2])
        if which == DEN and exact(alpha) != 0:
            used |= free_names(trees[3])
    else:
        # alpha = 0: the function is g1 itself (over its own denominator)
        a = exact(alpha) if which == DEN else Fraction(0)
        singular = derived(system).need("singular", "the singular sets", system.name)
        monomials = singular["den" if a else "g1"]["monomials"]
        used = set().union(*(free_names(t) for t, c0, c1 in monomials if c0 + a * c1))
    return [n for n in STATE_NAMES if n in used]


def _roots_1d(system, alpha, k, var, span=math.pi, n=4001) -> list[float]:
    """Zeros of field ``k`` along one coordinate in ``[-span, span]`` (the other at 0): the
    grid's sign changes, each bisected (all at once) down to adjacent floats."""
    t = np.linspace(-span, span, n)

    def f(s):
        zero = np.zeros_like(s)
        return _fields(system, alpha, *((s, zero) if var == "x1" else (zero, s)))[k]

    vals = f(t)
    roots = [float(v) for v in t[vals == 0]]
    i = np.flatnonzero(vals[:-1] * vals[1:] < 0)
    lo, hi, flo = t[i], t[i + 1], vals[i]
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        if not np.any((mid > lo) & (mid < hi)):
            break  # every bracket is two adjacent floats
        fm = f(mid)
        left = np.sign(fm) == np.sign(flo)
        lo, flo = np.where(left, mid, lo), np.where(left, fm, flo)
        hi = np.where(left, hi, mid)
        hit = fm == 0
        lo, hi = np.where(hit, mid, lo), np.where(hit, mid, hi)
    roots += [float(r) for r in 0.5 * (lo + hi)]
    return sorted(roots)


def describe_singular(system, alpha: float) -> dict:
    """Both singular sets in words and numbers, for reports.

    Returns
    -------
    dict
        ``{"den": {...}, "g1": {...}}``, each with ``expression``, ``depends_on`` (state
        variables), ``values`` (for a set that depends on one coordinate: its zeros in
        ``[-pi, pi]``), ``nearest_to_equilibrium`` (:class:`SingularPoint` as a dict),
        ``distance_from_equilibrium`` [rad] and a one-line ``text``.
    """
    system = as_system(system)
    alpha = _alpha(alpha)
    near = nearest_singular(system, alpha, np.zeros(4))
    out = {}
    for k, (key, name) in enumerate((("den", DEN), ("g1", G1))):
        dep = _depends_on(system, alpha, name)
        entry = {
            "expression": name,
            "depends_on": dep,
            "values": None,
            "nearest_to_equilibrium": near[k].to_dict(),
            "distance_from_equilibrium": near[k].distance,
        }
        if not dep:
            value = singular_terms(system, alpha, np.zeros(4))[k]
            varies = _depends_on(system, alpha, name, whole=True)
            what = name.split(" =")[0]
            if value == 0:
                entry["text"] = "everywhere"
            elif varies:
                # e.g. the pendubot's g1 = theta2 / det(D): a constant numerator, never zero
                entry["text"] = (
                    f"empty: {what} varies with {', '.join(varies)} but its numerator does "
                    f"not depend on the state, so it never vanishes ({value:.6g} at the "
                    "equilibrium)"
                )
            else:
                entry["text"] = f"empty: {what} is the constant {value:.6g}"
        elif dep in (["x1"], ["x3"]):
            roots = _roots_1d(system, alpha, k, dep[0])
            other = "x3" if dep[0] == "x1" else "x1"
            entry["values"] = {dep[0]: roots}
            entry["text"] = (
                f"{dep[0]} = "
                + ", ".join(f"{r:.4f}" for r in roots)
                + f" rad (any {other}) in [-pi, pi]"
                if roots
                else f"empty for {dep[0]} in [-pi, pi]"
            )
        else:
            d = near[k]
            entry["text"] = (
                "a curve in (x1, x3); nearest to the equilibrium at "
                f"({d.point[0]:.4f}, {d.point[1]:.4f}), {d.distance:.4f} rad"
                if d.point
                else "none within pi rad of the equilibrium"
            )
        out[key] = entry
    return out


def plot_singular_sets(
    system,
    alpha: float,
    ax=None,
    x1_range=(-1.0, 1.0),
    x3_range=(-1.0, 1.0),
    n: int = 401,
    states=None,
):
    """Draw both singular sets in the (x1, x3) plane at zero velocities.

    Parameters
    ----------
    ax : matplotlib.axes.Axes, optional
        Drawn into (a new figure otherwise).
    x1_range, x3_range : (float, float)
        Plot window [rad].
    n : int
        Grid points per side.
    states : array_like, shape (M, 4), optional
        States to mark (e.g. initial states).

    Returns
    -------
    matplotlib.axes.Axes
    """
    system = as_system(system)
    from matplotlib.lines import Line2D

    if ax is None:
        import matplotlib.pyplot as plt

        _, ax = plt.subplots(figsize=(5, 4.5))
    alpha = _alpha(alpha)
    for lo, hi in (x1_range, x3_range):
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ValueError(f"a plot range must be (lo, hi) with lo < hi, got {(lo, hi)}")
    u = np.linspace(*x1_range, n)
    v = np.linspace(*x3_range, n)
    U, V = np.meshgrid(u, v, indexing="ij")
    hden, g1 = _fields(system, alpha, U, V)
    handles = []
    for F, color, style, label in ((hden, "tab:red", "-", DEN), (g1, "tab:purple", "--", G1)):
        seen = bool(
            np.any(F == 0) or np.any(F[:-1] * F[1:] < 0) or np.any(F[:, :-1] * F[:, 1:] < 0)
        )
        if seen:
            ax.contour(U, V, F, levels=[0.0], colors=color, linestyles=style)
        handles.append(
            Line2D(
                [],
                [],
                color=color,
                linestyle=style,
                label=label + ("" if seen else " (none in view)"),
            )
        )
    ax.plot([0], [0], marker="+", color="k", ms=10, ls="none")
    handles.append(Line2D([], [], marker="+", color="k", ls="none", label="equilibrium"))
    if states is not None:
        s = _states(states).reshape(-1, 4)
        ax.plot(s[:, 0], s[:, 2], "o", color="tab:blue", ms=5)
        handles.append(Line2D([], [], marker="o", color="tab:blue", ls="none", label="x0"))
    ax.set_xlim(*x1_range)
    ax.set_ylim(*x3_range)
    labels = getattr(system, "state_labels", ("x1 [rad]", "", "x3 [rad]"))
    ax.set_xlabel(labels[0])
    ax.set_ylabel(labels[2])
    ax.set_title(f"singular sets of {system.name}, alpha = {alpha:g}")
    ax.legend(handles=handles, loc="best", fontsize="small")
    return ax
