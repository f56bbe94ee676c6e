"""Animated links of the pendubot or the Furuta pendulum for a simulated run (GIF).

Drawn from the state alone, with unit link lengths (the systems' parameters are lumped
inertias, not lengths): a picture of the motion, not a scale drawing.

- pendubot: link 1 at ``q1 = x1 + pi/2`` from the horizontal, link 2 at ``q2 = x3`` relative
  to link 1 (upright: both vertical);
- Furuta: the arm at angle ``x3`` in the horizontal plane, the pendulum at ``x1`` from upright
  in the plane normal to the arm, in an oblique projection of the 3-D picture.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

SYSTEMS = ("pendubot", "furuta")


def link_points(system: str, x) -> np.ndarray:
    """Joint positions, shape (n, 3, 2): base, elbow (arm tip) and tip, for states ``x``
    of shape (n, >=4)."""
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
        raise ValueError(f"cannot draw system {system!r}; accepted: {', '.join(SYSTEMS)}")
    return np.stack([base, elbow, tip], axis=1)


def animate(traj, path, fps: int = 25, speed: float = 1.0, dpi: int = 80) -> Path:
    """Write the run ``traj`` (a :class:`~hsmc.sim.Trajectory`) as a GIF at ``path``.

    Parameters
    ----------
    fps : int
        Frames per second of the GIF (> 0).
    speed : float
        Simulated seconds per second of GIF (> 0).

    Raises
    ------
    ValueError
        For another system, a path not ending in ``.gif``, or non-positive ``fps``/``speed``.
    """
    system = traj.info.get("system", "")
    path = Path(path)
    if path.suffix.lower() != ".gif":
        raise ValueError(f"animation file must end in .gif, got {str(path)!r}")
    if not (fps > 0 and speed > 0):
        raise ValueError(f"fps and speed must be > 0, got fps={fps}, speed={speed}")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    frame_t = np.arange(0.0, traj.t[-1] + 1e-12, speed / fps)
    idx = np.minimum(np.searchsorted(traj.t, frame_t), traj.t.size - 1)
    pts = link_points(system, traj.x[idx])
    fig, ax = plt.subplots(figsize=(4, 4))
    ax.set_xlim(-2.2, 2.2)
    ax.set_ylim(-2.2, 2.2)
    ax.set_aspect("equal")
    ax.axhline(0.0, color="0.8", lw=0.8)
    (line,) = ax.plot([], [], "o-", lw=3, color="tab:blue")
    label = ax.text(-2.1, 2.0, "", fontsize=8)
    ax.set_title(f"{system}, {traj.info.get('controller', '')}", fontsize=9)

    def draw(i):
        line.set_data(pts[i, :, 0], pts[i, :, 1])
        label.set_text(f"t = {traj.t[idx[i]]:.2f} s")
        return line, label

    anim = FuncAnimation(fig, draw, frames=len(idx), blit=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    anim.save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path
