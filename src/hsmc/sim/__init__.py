"""Closed-loop simulation: fixed-step and sampled-data integration, trajectory results.

>>> from hsmc import control, sim, systems
>>> plant = systems.get("pendubot")
>>> traj = sim.simulate(plant, control.get("pfl-smc", plant), [0.4, 0.2, -0.55, 0.2])
>>> traj.status, traj.metrics()["settling_time"]
"""

from . import disturbance
from .compose import build
from .disturbance import Disturbance
from .kernel import STATUS_NAMES
from .simulate import SingularLaw, augmented_x0, check_x0, closed_loop_rhs, simulate
from .trajectory import Trajectory

__all__ = [
    "Disturbance",
    "STATUS_NAMES",
    "SingularLaw",
    "Trajectory",
    "augmented_x0",
    "build",
    "check_x0",
    "closed_loop_rhs",
    "disturbance",
    "simulate",
]
