"""Animated geometry of each built-in system for a simulated run (GIF).

Each system is drawn as a few polylines (links, a cart's outline, a wheel's rim and spoke,
a spring) computed from the state alone by :func:`hsmc.systems.drawing.shapes` (re-exported
here with :func:`link_points`; the Gymnasium environments render the same drawing).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..systems.drawing import SYSTEMS, draw_frame, link_points, setup_axes, shapes

__all__ = ["SYSTEMS", "animate", "link_points", "shapes"]


def animate(traj, path, fps: int = 25, speed: float = 1.0, dpi: int = 80, params=None) -> Path:
    """Write the run ``traj`` (a :class:`~hsmc.sim.Trajectory`) as a GIF at ``path``.

    Parameters
    ----------
    fps : int
        Frames per second of the GIF (> 0).
    speed : float
        Simulated seconds per second of GIF (> 0).
    params : mapping, optional
        The plant's parameters, for its lengths (default: the built-in values).

    Raises
    ------
    ValueError
        For a system not in :data:`SYSTEMS`, a path not ending in ``.gif``, or non-positive
        ``fps``/``speed``.
    """
    system = traj.info.get("system", "")
    path = Path(path)
    if path.suffix.lower() != ".gif":
        raise ValueError(f"animation file must end in .gif, got {str(path)!r}")
    if not (fps > 0 and speed > 0):
        raise ValueError(f"fps and speed must be > 0, got fps={fps}, speed={speed}")
    if system not in SYSTEMS:
        raise ValueError(f"cannot draw system {system!r}; accepted: {', '.join(SYSTEMS)}")
    if params is None:
        from ..systems import get

        params = get(system).params
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.animation import FuncAnimation, PillowWriter

    frame_t = np.arange(0.0, traj.t[-1] + 1e-12, speed / fps)
    idx = np.minimum(np.searchsorted(traj.t, frame_t), traj.t.size - 1)
    polys = shapes(system, traj.x[idx], params)
    fig, ax = plt.subplots(figsize=(4, 4))
    lines, label = setup_axes(ax, polys, f"{system}, {traj.info.get('controller', '')}")

    def draw(i):
        return draw_frame(lines, label, polys, i, traj.t[idx[i]])

    anim = FuncAnimation(fig, draw, frames=len(idx), blit=True)
    path.parent.mkdir(parents=True, exist_ok=True)
    anim.save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return path
