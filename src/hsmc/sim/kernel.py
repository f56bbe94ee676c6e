"""The closed-loop kernels: one source, run plain or compiled by numba.

:func:`build` composes a system's affine form, a control law and a disturbance into

- ``control``: the law evaluated on the controller's model parameters,
- ``rk4``: one fixed RK4 step of the plant with the input held,
- ``sample``: one controller period: ``n_sub`` plant steps with ``u`` held (zero-order
  hold) and the law's internal state ``(x5, x6)`` advanced with ``zeta`` held,
- ``accumulate``: the online metrics of one sample,
- ``run``: a whole trajectory, recorded at the controller's rate.

With ``jit=True`` every piece is compiled with numba (once per combination, cached for the
process); with ``jit=False`` the very same functions run as plain Python, which is how
a Python-callable disturbance is supported. The batch engine reuses these pieces.
"""

from __future__ import annotations

from functools import lru_cache
from types import SimpleNamespace

import numpy as np

#: Run status codes.
FINISHED, CONVERGED, DIVERGED, SINGULAR = 0, 1, 2, 3
STATUS_NAMES = {FINISHED: "finished", CONVERGED: "converged", DIVERGED: "diverged",
                SINGULAR: "singular"}

#: Layout of the metrics vector filled by ``accumulate``.
M_LAST_ABOVE, M_PEAK_U, M_IAE, M_ISE, M_ENERGY, M_TV_U, M_U_PREV = 0, 1, 2, 6, 10, 11, 12
N_METRICS = 13


def _njit(fn):
    import numba

    return numba.njit(fn, cache=False, error_model="numpy", nogil=True)


def _plain(fn):
    return fn


@lru_cache(maxsize=64)
def build(affine, law, advance, disturbance, jit: bool = True) -> SimpleNamespace:
    """Compose the closed-loop kernels (see the module docstring).

    Parameters
    ----------
    affine : callable
        ``affine(x1, x2, x3, x4, p) -> (f1, f2, g1, g2)`` (``MechanicalSystem.affine_kernel``).
    law : callable
        ``law(t, x1..x6, f1, f2, g1, g2, gains) -> (u, zeta, s, S, code)``.
    advance : callable
        ``advance(x5, x6, zeta, h) -> (x5, x6)``.
    disturbance : callable
        ``disturbance(t, x1, x2, x3, x4, dp) -> (d1, d2)``.
    jit : bool
        Compile with numba (True) or return the plain functions (False).
    """
    wrap = _njit if jit else _plain
    affine, law, advance, disturbance = map(wrap, (affine, law, advance, disturbance))

    @wrap
    def plant_rhs(t, x1, x2, x3, x4, u, p, dp):
        f1, f2, g1, g2 = affine(x1, x2, x3, x4, p)
        d1, d2 = disturbance(t, x1, x2, x3, x4, dp)
        return x2, f1 + g1 * u + d1, x4, f2 + g2 * u + d2

    @wrap
    def rk4(t, x1, x2, x3, x4, u, h, p, dp):
        a1, a2, a3, a4 = plant_rhs(t, x1, x2, x3, x4, u, p, dp)
        hh = 0.5 * h
        b1, b2, b3, b4 = plant_rhs(t + hh, x1 + hh * a1, x2 + hh * a2, x3 + hh * a3,
                                   x4 + hh * a4, u, p, dp)
        c1, c2, c3, c4 = plant_rhs(t + hh, x1 + hh * b1, x2 + hh * b2, x3 + hh * b3,
                                   x4 + hh * b4, u, p, dp)
        e1, e2, e3, e4 = plant_rhs(t + h, x1 + h * c1, x2 + h * c2, x3 + h * c3,
                                   x4 + h * c4, u, p, dp)
        w = h / 6.0
        return (x1 + w * (a1 + 2.0 * b1 + 2.0 * c1 + e1), x2 + w * (a2 + 2.0 * b2 + 2.0 * c2 + e2),
                x3 + w * (a3 + 2.0 * b3 + 2.0 * c3 + e3), x4 + w * (a4 + 2.0 * b4 + 2.0 * c4 + e4))

    @wrap
    def control(t, x1, x2, x3, x4, x5, x6, p_model, gains):
        f1, f2, g1, g2 = affine(x1, x2, x3, x4, p_model)
        return law(t, x1, x2, x3, x4, x5, x6, f1, f2, g1, g2, gains)

    @wrap
    def sample(t, x1, x2, x3, x4, x5, x6, u, zeta, dt, n_sub, p_plant, dp):
        for j in range(n_sub):
            x1, x2, x3, x4 = rk4(t + j * dt, x1, x2, x3, x4, u, dt, p_plant, dp)
        x5, x6 = advance(x5, x6, zeta, n_sub * dt)
        return x1, x2, x3, x4, x5, x6

    @wrap
    def accumulate(m, k, t, x1, x2, x3, x4, u, applied, tc, settle_tol):
        """Add sample ``k`` at time ``t`` to the metrics ``m``; ``applied``: u was held
        over the next ``tc`` seconds (False for the final state)."""
        big = max(max(abs(x1), abs(x2)), max(abs(x3), abs(x4)))
        if not big <= settle_tol:
            m[M_LAST_ABOVE] = t
        if applied:
            au = abs(u)
            if au > m[M_PEAK_U]:
                m[M_PEAK_U] = au
            m[M_IAE] += abs(x1) * tc
            m[M_IAE + 1] += abs(x2) * tc
            m[M_IAE + 2] += abs(x3) * tc
            m[M_IAE + 3] += abs(x4) * tc
            m[M_ISE] += x1 * x1 * tc
            m[M_ISE + 1] += x2 * x2 * tc
            m[M_ISE + 2] += x3 * x3 * tc
            m[M_ISE + 3] += x4 * x4 * tc
            m[M_ENERGY] += u * u * tc
            if k > 0:
                m[M_TV_U] += abs(u - m[M_U_PREV])
            m[M_U_PREV] = u

    @wrap
    def classify(x1, x2, x3, x4, x5, x6, conv_tol, div_bound):
        """DIVERGED if any state is non-finite or beyond ``div_bound``, CONVERGED if the
        plant state is within ``conv_tol``, else FINISHED (still running)."""
        big = max(max(max(abs(x1), abs(x2)), max(abs(x3), abs(x4))), max(abs(x5), abs(x6)))
        if not big <= div_bound:
            return DIVERGED
        if max(max(abs(x1), abs(x2)), max(abs(x3), abs(x4))) < conv_tol:
            return CONVERGED
        return FINISHED

    @wrap
    def run(x0, dt, n_sub, n_samples, p_plant, p_model, gains, dp, conv_tol, div_bound,
            settle_tol, stop_on_converge, T, X, U, s_out, S_out, m):
        """Integrate ``n_samples`` controller periods from ``x0`` (shape (6,)).

        Records sample k at ``T[k] = k n_sub dt``; returns ``(status, law_code, n)`` with
        ``n`` the number of recorded samples.
        """
        x1, x2, x3, x4, x5, x6 = x0[0], x0[1], x0[2], x0[3], x0[4], x0[5]
        tc = n_sub * dt
        u_prev = 0.0
        for k in range(n_samples + 1):
            t = k * tc
            u, zeta, s, S, code = control(t, x1, x2, x3, x4, x5, x6, p_model, gains)
            T[k] = t
            X[k, 0], X[k, 1], X[k, 2], X[k, 3], X[k, 4], X[k, 5] = x1, x2, x3, x4, x5, x6
            s_out[k], S_out[k] = s, S
            if code != 0:
                U[k] = u_prev
                accumulate(m, k, t, x1, x2, x3, x4, u_prev, False, tc, settle_tol)
                return SINGULAR, code, k + 1
            U[k] = u
            status = classify(x1, x2, x3, x4, x5, x6, conv_tol, div_bound)
            last = k == n_samples or status == DIVERGED or (
                stop_on_converge and status == CONVERGED)
            accumulate(m, k, t, x1, x2, x3, x4, u, not last, tc, settle_tol)
            if last:
                return status, 0, k + 1
            x1, x2, x3, x4, x5, x6 = sample(t, x1, x2, x3, x4, x5, x6, u, zeta, dt, n_sub,
                                            p_plant, dp)
            u_prev = u
        return FINISHED, 0, n_samples + 1

    return SimpleNamespace(plant_rhs=plant_rhs, rk4=rk4, control=control, sample=sample,
                           accumulate=accumulate, classify=classify, run=run, jit=jit)


def new_metrics() -> np.ndarray:
    """An empty metrics vector for ``accumulate``."""
    m = np.zeros(N_METRICS)
    m[M_LAST_ABOVE] = -1.0
    return m
