"""The closed-loop kernels: one source, run plain or compiled by numba.

:func:`build` composes a system's affine form, a control law and a disturbance into

- ``control``: the law evaluated on the controller's model parameters,
- ``plant_rhs``: the plant's ``x'`` with input and disturbance,
- ``rk4``: one fixed RK4 step of the plant (input held, or given at the stage times),
- ``accumulate``: the online metrics of one sample,
- ``classify``: diverged / converged / still running,
- ``loop``: a whole run, with the board's measurement and actuator pipeline (neutral for
  the ideal loop), recorded at the controller's rate or not at all (batches).

With ``jit=True`` every piece is compiled with numba (once per combination, cached for the
process); with ``jit=False`` the very same functions run as plain Python, which is how
a Python-callable disturbance is supported. ``simulate``, ``sim.hardware`` and the batch
engine all run ``loop``.
"""

from __future__ import annotations

from functools import lru_cache
from types import SimpleNamespace

import numpy as np

#: Run status codes.
FINISHED, CONVERGED, DIVERGED, SINGULAR = 0, 1, 2, 3
STATUS_NAMES = {
    FINISHED: "finished",
    CONVERGED: "converged",
    DIVERGED: "diverged",
    SINGULAR: "singular",
}

#: Layout of the metrics vector filled by ``accumulate``.
M_LAST_ABOVE, M_PEAK_U, M_IAE, M_ISE, M_ENERGY, M_TV_U, M_U_PREV = 0, 1, 2, 6, 10, 11, 12
N_METRICS = 13
#: Layout of the sampled-data pipeline vector ``board`` of ``loop``.
B_QUANTUM, B_DIFFERENCE, B_DELAY, B_U_MAX, B_TAU = 0, 1, 2, 3, 4
N_BOARD = 5
#: Layout of the actuator counts ``hw``: saturated samples, applied samples, peak |u_command|.
H_SATURATED, H_APPLIED, H_PEAK_COMMAND = 0, 1, 2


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
    def rk4(t, x1, x2, x3, x4, u0, uh, u1, h, p, dp):
        """One RK4 step of the plant; the input at the stage times ``t, t + h/2, t + h`` is
        ``u0, uh, u1`` (all equal for a held input; an actuator lag's exact values keep the
        step fourth order)."""
        a1, a2, a3, a4 = plant_rhs(t, x1, x2, x3, x4, u0, p, dp)
        hh = 0.5 * h
        b1, b2, b3, b4 = plant_rhs(
            t + hh, x1 + hh * a1, x2 + hh * a2, x3 + hh * a3, x4 + hh * a4, uh, p, dp
        )
        c1, c2, c3, c4 = plant_rhs(
            t + hh, x1 + hh * b1, x2 + hh * b2, x3 + hh * b3, x4 + hh * b4, uh, p, dp
        )
        e1, e2, e3, e4 = plant_rhs(
            t + h, x1 + h * c1, x2 + h * c2, x3 + h * c3, x4 + h * c4, u1, p, dp
        )
        w = h / 6.0
        return (
            x1 + w * (a1 + 2.0 * b1 + 2.0 * c1 + e1),
            x2 + w * (a2 + 2.0 * b2 + 2.0 * c2 + e2),
            x3 + w * (a3 + 2.0 * b3 + 2.0 * c3 + e3),
            x4 + w * (a4 + 2.0 * b4 + 2.0 * c4 + e4),
        )

    @wrap
    def control(t, x1, x2, x3, x4, x5, x6, p_model, gains):
        f1, f2, g1, g2 = affine(x1, x2, x3, x4, p_model)
        return law(t, x1, x2, x3, x4, x5, x6, f1, f2, g1, g2, gains)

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
    def quantize(v, q):
        # nearest count, half up (an encoder's reading of the angle); q = 0: exact
        return np.floor(v / q + 0.5) * q if q > 0.0 else v

    @wrap
    def loop(
        x0,
        dt,
        n_sub,
        n_samples,
        p_plant,
        p_model,
        gains,
        dp,
        conv_tol,
        div_bound,
        settle_tol,
        stop_on_converge,
        board,
        noise,
        m,
        hw,
        final,
        record,
        T,
        X,
        Y,
        U,
        Uc,
        s_out,
        S_out,
    ):
        """The closed loop from ``x0`` (shape (6,)) over ``n_samples`` controller periods.

        Parameters beyond ``run``'s
        ---------------------------
        board : ndarray, shape (N_BOARD,)
            The sampled-data pipeline (``B_*`` layout): encoder quantum [rad], velocity by
            backward difference (1) or measured (0), measurement delay [samples], actuator
            limit, actuator time constant [s]. ``neutral_board()`` is the ideal loop.
        noise : ndarray, shape (n_samples + 1, 4) or (1, 4)
            Measurement noise added at sample k (one row: the same at every sample).
        hw : ndarray, shape (3,)
            Actuator counts (``H_*`` layout), accumulated.
        final : ndarray, shape (6,)
            The state at the last sample, written.
        record : bool
            Write the time series ``T, X, U, Uc, s_out, S_out`` at every sample (else they
            may be of length 1). ``Y`` holds the measurements: all of them when recording,
            else a ring of at least ``delay + 2`` rows.

        Returns ``(status, law_code, n)`` with ``n`` the number of samples visited.
        """
        x1, x2, x3, x4, x5, x6 = x0[0], x0[1], x0[2], x0[3], x0[4], x0[5]
        tc = n_sub * dt
        quantum, differenced, delay = (
            board[B_QUANTUM],
            board[B_DIFFERENCE] > 0.0,
            int(board[B_DELAY]),
        )
        u_max, tau = board[B_U_MAX], board[B_TAU]
        # the lag with the command held: ua(t + r) = u + (ua(t) - u) exp(-r / tau), exact
        # at the RK4 stage times r = dt/2 and dt
        ah = np.exp(-0.5 * dt / tau) if tau > 0.0 else 0.0
        a = ah * ah
        ny, n_noise = Y.shape[0], noise.shape[0]
        ua, u_prev = 0.0, 0.0
        status, law_code, n = FINISHED, 0, n_samples + 1
        for k in range(n_samples + 1):
            t = k * tc
            r = k if n_noise > 1 else 0
            y1 = quantize(x1 + noise[r, 0], quantum)
            y3 = quantize(x3 + noise[r, 2], quantum)
            if differenced:
                y2 = (y1 - Y[(k - 1) % ny, 0]) / tc if k > 0 else 0.0
                y4 = (y3 - Y[(k - 1) % ny, 2]) / tc if k > 0 else 0.0
            else:
                y2, y4 = x2 + noise[r, 1], x4 + noise[r, 3]
            i = k % ny
            Y[i, 0], Y[i, 1], Y[i, 2], Y[i, 3] = y1, y2, y3, y4
            j = (k - delay if k >= delay else 0) % ny
            uc, zeta, s, S, code = control(
                t, Y[j, 0], Y[j, 1], Y[j, 2], Y[j, 3], x5, x6, p_model, gains
            )
            # the actuator's limit: a physical model, counted in hw (NaN passes through and
            # is caught as diverged)
            saturated = not abs(uc) <= u_max
            u = (u_max if uc > 0.0 else -u_max) if saturated and uc == uc else uc
            if code != 0:
                u, uc, saturated = u_prev, u_prev, False
            if record:
                T[k] = t
                X[k, 0], X[k, 1], X[k, 2], X[k, 3], X[k, 4], X[k, 5] = x1, x2, x3, x4, x5, x6
                U[k], Uc[k], s_out[k], S_out[k] = u, uc, s, S
            if code != 0:
                accumulate(m, k, t, x1, x2, x3, x4, u, False, tc, settle_tol)
                status, law_code, n = SINGULAR, code, k + 1
                break
            status = classify(x1, x2, x3, x4, x5, x6, conv_tol, div_bound)
            last = (
                k == n_samples or status == DIVERGED or (stop_on_converge and status == CONVERGED)
            )
            accumulate(m, k, t, x1, x2, x3, x4, u, not last, tc, settle_tol)
            if last:
                n = k + 1
                break
            hw[H_APPLIED] += 1.0
            if saturated:
                hw[H_SATURATED] += 1.0
            if abs(uc) > hw[H_PEAK_COMMAND]:
                hw[H_PEAK_COMMAND] = abs(uc)
            for q in range(n_sub):
                if tau > 0.0:
                    u1 = u + (ua - u) * a
                    x1, x2, x3, x4 = rk4(
                        t + q * dt, x1, x2, x3, x4, ua, u + (ua - u) * ah, u1, dt, p_plant, dp
                    )
                    ua = u1
                else:
                    x1, x2, x3, x4 = rk4(t + q * dt, x1, x2, x3, x4, u, u, u, dt, p_plant, dp)
            x5, x6 = advance(x5, x6, zeta, tc)
            u_prev = u
        final[0], final[1], final[2], final[3], final[4], final[5] = x1, x2, x3, x4, x5, x6
        return status, law_code, n

    return SimpleNamespace(
        plant_rhs=plant_rhs,
        rk4=rk4,
        control=control,
        accumulate=accumulate,
        classify=classify,
        quantize=quantize,
        loop=loop,
        jit=jit,
    )


def neutral_board() -> np.ndarray:
    """The ideal sampled-data pipeline: exact measurements, no delay, no actuator limits."""
    board = np.zeros(N_BOARD)
    board[B_U_MAX] = np.inf
    return board


def new_metrics() -> np.ndarray:
    """An empty metrics vector for ``accumulate``."""
    m = np.zeros(N_METRICS)
    m[M_LAST_ABOVE] = -1.0
    return m
