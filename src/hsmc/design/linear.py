"""Linear analysis at the equilibrium with python-control: (A, B), controllability, LQR.

The linearization is exact: the Jacobian of the symbolic affine form (2), not finite
differences. The baselines (LQR, the switching controller's local stage) build on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import control as ct
import numpy as np
import sympy as sp

from ..systems.mechanical import X


def linearization(system, p: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of ``x' = A x + B u`` at ``x = 0``, state order ``[x1, x2, x3, x4]``.

    Parameters
    ----------
    system : MechanicalSystem
    p : ndarray, optional
        Parameter vector (default the system's).

    Returns
    -------
    A : ndarray, shape (4, 4)
    B : ndarray, shape (4, 1)
    """
    f1, f2, g1, g2 = system.affine_exprs
    rhs = sp.Matrix([X[1], f1, X[3], f2])
    values = dict(zip(system.param_symbols, system.p if p is None else p, strict=True))
    at0 = {x: 0 for x in X} | values
    A = np.array(rhs.jacobian(X).subs(at0).evalf(), dtype=float)
    B = np.array([[0.0], [float(g1.subs(at0))], [0.0], [float(g2.subs(at0))]])
    return A, B


@dataclass(frozen=True)
class Controllability:
    """Rank of the controllability matrix ``[B, AB, A^2 B, A^3 B]`` (python-control ``ctrb``)."""

    rank: int
    n: int
    singular_values: tuple

    @property
    def controllable(self) -> bool:
        return self.rank == self.n


def controllability(system, tol: float | None = None) -> Controllability:
    """Controllability of the linearization at the equilibrium."""
    A, B = linearization(system)
    W = ct.ctrb(A, B)
    sv = np.linalg.svd(W, compute_uv=False)
    rank = int(np.linalg.matrix_rank(W, tol=tol))
    return Controllability(rank, A.shape[0], tuple(float(v) for v in sv))


def lqr_gain(system, Q=None, R=1.0) -> np.ndarray:
    """LQR state feedback ``u = -K x`` on the linearization (python-control ``lqr``).

    Parameters
    ----------
    Q : array_like, shape (4, 4), optional
        State weight (default identity).
    R : float
        Input weight.

    Returns
    -------
    K : ndarray, shape (4,)

    Raises
    ------
    ValueError
        If the linearization is not stabilizable.
    """
    A, B = linearization(system)
    Q = np.eye(4) if Q is None else np.asarray(Q, dtype=float)
    try:
        K, _, _ = ct.lqr(A, B, Q, np.atleast_2d(R))
    except Exception as e:  # python-control raises several types for unstabilizable pairs
        raise ValueError(f"LQR on the linearization of {system.name} failed: {e}") from e
    return np.asarray(K, dtype=float).ravel()
