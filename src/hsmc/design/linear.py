"""Linear analysis at the equilibrium with python-control: (A, B), controllability, LQR.

The linearization is exact: the Jacobian of the symbolic affine form (2), not finite
differences (:meth:`hsmc.systems.MechanicalSystem.linearization`: derived by sympy once
per model and kept on disk, then evaluated without sympy). The baselines (LQR, the switching
controller's local stage) build on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..systems import as_system


def linearization(
    system, p: np.ndarray | None = None, *, x=None, u: float = 0.0
) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of ``system`` at state ``x`` and input ``u``:
    :meth:`hsmc.systems.MechanicalSystem.linearization` (shapes (4, 4) and (4, 1)), with the
    parameter vector ``p`` first as the design functions take it."""
    system = as_system(system)
    return system.linearization(x, u, p=p)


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
    system = as_system(system)
    A, B = linearization(system)
    # [B, AB, A^2 B, A^3 B], as python-control's ctrb: written out so that a design check
    # does not load python-control (with scipy.signal and matplotlib, 2 s of start-up)
    W = np.hstack([np.linalg.matrix_power(A, k) @ B for k in range(A.shape[0])])
    sv = np.linalg.svd(W, compute_uv=False)
    rank = int(np.linalg.matrix_rank(W, tol=tol))
    return Controllability(rank, A.shape[0], tuple(float(v) for v in sv))


def uncontrollable_modes(system, tol: float = 1e-9) -> list[complex]:
    """Distinct eigenvalues ``l`` of ``A`` with ``rank [A - l I, B] < n`` (PBH test), at the
    equilibrium. ``tol`` is relative to the largest singular value of ``[A - l I, B]``.
    """
    system = as_system(system)
    A, B = linearization(system)
    n = A.shape[0]
    modes: list[complex] = []
    for lam in np.linalg.eigvals(A):
        if any(abs(lam - m) <= 1e-7 * max(1.0, abs(m)) for m in modes):
            continue  # a repeated eigenvalue is tested once
        sv = np.linalg.svd(np.hstack([A - lam * np.eye(n), B]), compute_uv=False)
        if sv[-1] <= tol * max(sv[0], 1.0):
            modes.append(complex(lam))
    return modes


def stabilizable(system, tol: float = 1e-9) -> bool:
    """True when every uncontrollable mode of the linearization has a negative real part."""
    system = as_system(system)
    return all(m.real < -tol for m in uncontrollable_modes(system, tol))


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
        If the linearization is not stabilizable (PBH test: python-control's ``lqr`` returns
        a gain without complaint for the quadrotor stand, whose modes at 0 are not
        controllable), or the closed loop ``A - B K`` is not Hurwitz.
    """
    system = as_system(system)
    bad = [m for m in uncontrollable_modes(system) if m.real >= -1e-9]
    if bad:
        raise ValueError(
            f"the linearization of {system.name} is not stabilizable: modes "
            f"{[complex(round(m.real, 9), round(m.imag, 9)) for m in bad]} are uncontrollable "
            f"(controllability rank {controllability(system).rank} of 4); no LQR gain exists"
        )
    A, B = linearization(system)
    Q = np.eye(4) if Q is None else np.asarray(Q, dtype=float)
    try:
        import control as ct

        K, _, _ = ct.lqr(A, B, Q, np.atleast_2d(R))
    except Exception as e:  # python-control raises several types for unstabilizable pairs
        raise ValueError(f"LQR on the linearization of {system.name} failed: {e}") from e
    K = np.asarray(K, dtype=float).ravel()
    closed = np.linalg.eigvals(A - B @ K[None, :])
    if not np.all(closed.real < 0):
        raise ValueError(
            f"LQR on the linearization of {system.name} gave a closed loop that is "
            f"not Hurwitz: eigenvalues {closed}"
        )
    return K
