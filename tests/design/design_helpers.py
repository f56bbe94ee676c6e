"""Shared pieces of the design tests: the closed-loop vector field from the simulation code."""

import numpy as np

from hsmc import control
from hsmc.sim import disturbance
from hsmc.sim.compose import build


def closed_loop_field(system, controller):
    """``z -> z'`` of the 6-state closed loop, built from the simulation kernels' own pieces
    (``control`` then ``plant_rhs``), plain Python so finite differences see double precision.
    """
    none = disturbance.make(None)
    k = build(
        system.affine_kernel, controller.spec.law, controller.spec.advance, none.kernel, False
    )
    p, gains = system.p, controller.gains_vector

    def field(z):
        u, zeta, _, _, code = k.control(0.0, *z, p, gains)
        assert code == 0, f"law singular at {z}"
        dx = k.plant_rhs(0.0, z[0], z[1], z[2], z[3], u, p, none.dp)
        return np.array([*dx, z[5], zeta])

    return field


def fd_jacobian(f, z0, h=1e-6):
    """Central-difference Jacobian of ``f`` at ``z0``."""
    z0 = np.asarray(z0, float)
    cols = []
    for i in range(z0.size):
        e = np.zeros_like(z0)
        e[i] = h
        cols.append((f(z0 + e) - f(z0 - e)) / (2 * h))
    return np.array(cols).T


def pfl(system, **gains):
    return control.get("pfl-smc", system, switch="sat:0.05", **gains)
