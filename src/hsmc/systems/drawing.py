"""The linkage of each built-in system as polylines computed from the state alone.

What :mod:`hsmc.paper.animation` animates and what the Gymnasium environments render
(:meth:`hsmc.envs.HsmcEnv.render`). Lengths are the system's own where its parameters are
physical (the acrobot's links, the cart-pole's pole of twice ``l``, the crane's cable ``l``,
the inertia wheel's arm ``l1``); the lumped pendubot and Furuta pendulum are drawn with unit
links, a picture of the motion, not a scale drawing.

- pendubot: link 1 at ``q1 = x1 + pi/2`` from the horizontal, link 2 at ``q2 = x3`` relative
  to link 1 (upright: both vertical);
- Furuta: the arm at angle ``x3`` in the horizontal plane, the pendulum at ``x1`` from upright
  in the plane normal to the arm, in an oblique projection of the 3-D picture;
- acrobot: the same two links as the pendubot, shoulder ``x3`` from the upright, elbow
  ``x1``; cart-pole and crane: the cart at ``x1`` [m] and the pole (up) or load (down) at
  ``x3``; inertia wheel: the pendulum at ``x3``, the wheel's spoke at ``x3 + x1``; TORA: the
  cart at ``x3`` [m] on its spring, the rotor's arm at ``x1``; quadrotor stand: the roll
  (``x1``) and pitch (``x3``) bars side by side.
"""

from __future__ import annotations

import numpy as np

from . import BUILTIN

#: The systems drawn: the built-in ones (:func:`hsmc.systems.names`).
SYSTEMS = tuple(BUILTIN)


def _polar_up(length, angle):
    """Offsets ``length`` along a direction ``angle`` from the upright, counter-clockwise."""
    return np.stack([-length * np.sin(angle), length * np.cos(angle)], axis=-1)


def _box(centre, w, h):
    """A closed rectangle around ``centre`` (n, 2): shape (n, 5, 2)."""
    corners = np.array([[-w, -h], [w, -h], [w, h], [-w, h], [-w, -h]]) / 2
    return centre[:, None, :] + corners[None]


def _circle(centre, r, k=24):
    t = np.linspace(0, 2 * np.pi, k)
    return centre[:, None, :] + r * np.stack([np.cos(t), np.sin(t)], -1)[None]


def _p(params, name, default):
    return float(params.get(name, default)) if params else default


def shapes(system: str, x, params=None) -> list[np.ndarray]:
    """The polylines that draw ``system`` at states ``x``.

    Parameters
    ----------
    system : str
        A name of :data:`SYSTEMS`.
    x : array_like, shape (n, >=4)
        States ``(x1, x2, x3, x4, ...)``.
    params : mapping, optional
        The system's parameters (lengths in m); defaults otherwise.

    Returns
    -------
    list of ndarray, each of shape (n, k, 2)
        Points of each polyline per state; the first is the main linkage.

    Raises
    ------
    ValueError
        For a system not in :data:`SYSTEMS`.
    """
    x = np.atleast_2d(np.asarray(x, dtype=float))
    n = x.shape[0]
    zero = np.zeros((n, 2))
    if system in ("pendubot", "furuta"):
        return [link_points(system, x)]
    if system == "acrobot":
        l1, l2 = _p(params, "l1", 1.0), _p(params, "l2", 2.0)
        elbow = _polar_up(l1, x[:, 2])
        tip = elbow + _polar_up(l2, x[:, 2] + x[:, 0])
        return [np.stack([zero, elbow, tip], axis=1)]
    if system in ("cart-pole", "crane"):
        length = 2 * _p(params, "l", 0.33) if system == "cart-pole" else _p(params, "l", 0.33)
        cart = np.stack([x[:, 0], np.zeros(n)], -1)
        sign = 1.0 if system == "cart-pole" else -1.0
        # cart-pole: theta from the upright towards +x; crane: phi from hanging, towards +x
        end = cart + length * np.stack([np.sin(x[:, 2]), sign * np.cos(x[:, 2])], -1)
        w = 0.25 * max(length, 0.2)
        rail = np.array([[-3 * length, 0.0], [3 * length, 0.0]])
        return [np.stack([cart, end], 1), _box(cart, 2 * w, w), np.broadcast_to(rail, (n, 2, 2))]
    if system == "inertia-wheel":
        l1 = _p(params, "l1", 0.2)
        r = np.sqrt(2 * _p(params, "I2", 5.4e-4) / max(_p(params, "m2", 0.3), 1e-9))
        hub = _polar_up(l1, x[:, 2])
        spoke = hub + _polar_up(r, x[:, 2] + x[:, 0])
        return [np.stack([zero, hub], 1), _circle(hub, r), np.stack([hub, spoke], 1)]
    if system == "tora":
        e = _p(params, "e", 0.0592)
        cart = np.stack([x[:, 2], np.zeros(n)], -1)
        mass = cart + np.stack([e * np.sin(x[:, 0]), e * np.cos(x[:, 0])], -1)
        wall = -4 * e
        k = 12
        sx = wall + (x[:, 2:3] - 1.5 * e - wall) * np.linspace(0.0, 1.0, k)[None, :]
        zig = np.where(np.arange(k) % 2 == 1, 1.0, -1.0)
        zig[[0, -1]] = 0.0  # the spring's ends on the wall and on the cart
        sy = 0.3 * e * zig
        spring = np.stack([sx, np.broadcast_to(sy, sx.shape)], -1)
        return [np.stack([cart, mass], 1), _box(cart, 3 * e, 2 * e), spring]
    if system == "quadrotor-stand":
        left, right = np.array([-1.2, 0.0]), np.array([1.2, 0.0])
        bar = []
        for centre, angle in ((left, x[:, 0]), (right, x[:, 2])):
            half = np.stack([np.cos(angle), np.sin(angle)], -1)
            bar.append(np.stack([centre - half, centre + half], 1))
        return bar
    raise ValueError(f"cannot draw system {system!r}; accepted: {', '.join(SYSTEMS)}")


def link_points(system: str, x) -> np.ndarray:
    """Joint positions of the pendubot or the Furuta pendulum, shape (n, 3, 2): base,
    elbow (arm tip) and tip, for states ``x`` of shape (n, >=4), unit links."""
    x = np.atleast_2d(np.asarray(x, dtype=float))
    n = x.shape[0]
    base = np.zeros((n, 2))
    if system == "pendubot":
        q1, q12 = x[:, 0] + np.pi / 2, x[:, 0] + np.pi / 2 + x[:, 2]
        elbow = np.stack([np.cos(q1), np.sin(q1)], axis=1)
        tip = elbow + np.stack([np.cos(q12), np.sin(q12)], axis=1)
    elif system == "furuta":
        arm = np.stack([np.cos(x[:, 2]), np.sin(x[:, 2]), np.zeros(n)], axis=1)
        normal = np.stack([-np.sin(x[:, 2]), np.cos(x[:, 2]), np.zeros(n)], axis=1)
        pend = np.sin(x[:, 0])[:, None] * normal + np.cos(x[:, 0])[:, None] * np.array(
            [0.0, 0.0, 1.0]
        )
        project = np.array([[1.0, 0.0], [0.45, 0.3], [0.0, 1.0]])  # oblique: (x, y, z) -> 2-D
        elbow, tip = arm @ project, (arm + pend) @ project
    else:
        raise ValueError(f"no links of system {system!r} here; accepted: pendubot, furuta")
    return np.stack([base, elbow, tip], axis=1)


#: Line styles of the polylines of :func:`shapes`, in order (the last for any further one).
STYLES = (
    dict(marker="o", lw=3, color="tab:blue"),
    dict(lw=1.5, color="0.3"),
    dict(lw=1.5, color="tab:orange"),
    dict(lw=1.5, color="0.5"),
)


def view(polys) -> tuple[tuple[float, float], tuple[float, float]]:
    """Square axis limits ``(xlim, ylim)`` holding every point of ``polys`` with a margin."""
    every = np.concatenate([np.asarray(p).reshape(-1, 2) for p in polys])
    lo, hi = every.min(axis=0), every.max(axis=0)
    half = 0.55 * max(float(np.max(hi - lo)), 1e-3)
    mid = (lo + hi) / 2
    return (mid[0] - half, mid[0] + half), (mid[1] - half, mid[1] + half)


def setup_axes(ax, polys, title: str = ""):
    """Prepare ``ax`` (matplotlib) to draw ``polys``: limits of :func:`view`, equal aspect, the
    ground line, one empty line per polyline in :data:`STYLES` and a time label.

    Returns ``(lines, label)``; :func:`draw_frame` fills them."""
    xlim, ylim = view(polys)
    ax.set_xlim(*xlim)
    ax.set_ylim(*ylim)
    ax.set_aspect("equal")
    ax.axhline(0.0, color="0.85", lw=0.8)
    lines = [ax.plot([], [], **STYLES[min(i, len(STYLES) - 1)])[0] for i in range(len(polys))]
    label = ax.text(0.02, 0.95, "", fontsize=8, transform=ax.transAxes)
    ax.set_title(title, fontsize=9)
    return lines, label


def draw_frame(lines, label, polys, i: int, t: float) -> tuple:
    """Set ``lines`` to frame ``i`` of ``polys`` and ``label`` to the time ``t`` [s]."""
    for line, p in zip(lines, polys, strict=True):
        line.set_data(p[i, :, 0], p[i, :, 1])
    label.set_text(f"t = {t:.2f} s")
    return (*lines, label)
