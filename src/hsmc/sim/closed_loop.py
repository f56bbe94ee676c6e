"""The closed loop, written once over four pieces it does not import.

This module is a template: its functions call ``affine``, ``law``, ``advance`` and
``disturbance`` (and the batch runner ``prange``) as globals, which
:func:`hsmc.sim.compose.build` binds to a system's affine form, a control law, its internal
state update (called with the gains too, ``advance(x5, x6, zeta, h, gains)``: a module of
every built-in law picks the law's own by the index the gains carry; for one law it is
``advance_one`` over that law's own update) and a disturbance
kernel. The plain path runs a fresh instance of this module
with the plain pieces bound; the compiled path runs the same text, followed by the pieces
and their compilation, as one generated module that numba caches on disk
(:mod:`hsmc.sim.kernel_cache`). There is no other copy of these equations.

Functions
---------
``plant_rhs``, ``rk4``, ``control``, ``accumulate``, ``classify``, ``verdict``, ``quantize``:
one step's pieces; ``model_step``: the predictor's step on the controller's model;
``loop``: one run (docs in :func:`loop`: the board's sensors, the estimator of
:mod:`hsmc.sim.estimators`, the delay and the predictor, the law, the actuator's limit,
steps, noise and lag);
``run_batch``: many runs over threads, one case after another (``_cases``); ``run_lanes``,
``run_batch_lanes``: the ideal loop (no board pipeline but the actuator limit) for many
cases at once, cases innermost in a structure of arrays so that the compiler vectorizes
the law and the RK4 stage across cases (one lane a case), finished cases masked. They call
the very pieces ``loop`` calls, in its order, so a case gives ``loop``'s numbers.
"""

import numpy as np

from hsmc.control.hierarchical import SWITCH_KIND
from hsmc.control.switching import TANH
from hsmc.sim.estimators import N_EST_STATE, estimate
from hsmc.sim.kernel import (
    CH_TORQUE,
    CONVERGED,
    DIVERGED,
    FINISHED,
    H_APPLIED,
    H_PEAK_COMMAND,
    H_SATURATED,
    M_CHATTER,
    M_ENERGY,
    M_IAE,
    M_ISE,
    M_LAST_ABOVE,
    M_PEAK_U,
    M_TV_U,
    M_U_HI,
    M_U_LO,
    M_U_PREV,
    N_HW,
    N_METRICS,
    SINGULAR,
    Outcome,
    Params,
    Record,
    normal,
    offset,
)
from hsmc.sim.kmath import max2, min2, wide_vectors

# bound by hsmc.sim.compose.build (plain functions, or numba dispatchers when compiled);
# ``own_advance``: a law's own update, when ``advance`` is :func:`advance_one` over it
affine = law = advance = disturbance = own_advance = None
prange = range

#: Cases a block of lanes runs at once (``run_lanes``): a constant, so the block has a
#: constant shape; its working rows stay in the first-level cache.
LANES = 128
#: Rows of a block of lanes (one column a lane): the state x1..x6, the held input, whether
#: the lane runs, its outcome (status, law code, samples), the affine form the law saw
#: (f1, f2, g1, g2), metrics, actuator counts, and the lane's sample index and time (each
#: lane is at its own sample: a finished lane takes the next case from the start).
R_X, R_U, R_LIVE, R_ST, R_CD, R_N, R_F, R_M = 0, 6, 7, 8, 9, 10, 11, 15
R_H = R_M + N_METRICS
R_K = R_H + N_HW
R_T = R_K + 1
N_ROWS = R_T + 1


def advance_one(x5, x6, zeta, h, gains):
    """``advance`` for a module of one law: the law's own update ``own_advance(x5, x6,
    zeta, h)``, the gains unused (a module of every built-in law picks the law's update by
    them, so the template passes them)."""
    return own_advance(x5, x6, zeta, h)


def plant_rhs(t, x1, x2, x3, x4, u, p, dp):
    f1, f2, g1, g2 = affine(x1, x2, x3, x4, p)
    return forced(t, x1, x2, x3, x4, u, f1, f2, g1, g2, dp)


def forced(t, x1, x2, x3, x4, u, f1, f2, g1, g2, dp):
    """The plant's ``x'`` at ``x`` from its affine form there (``f1, f2, g1, g2``): the
    input ``u`` and the disturbance added."""
    d1, d2 = disturbance(t, x1, x2, x3, x4, dp)
    return x2, f1 + g1 * u + d1, x4, f2 + g2 * u + d2


def rk4(t, x1, x2, x3, x4, u0, uh, u1, h, p, dp):
    """One RK4 step of the plant; the input at the stage times ``t, t + h/2, t + h`` is
    ``u0, uh, u1`` (all equal for a held input; an actuator lag's exact values keep the
    step fourth order)."""
    a1, a2, a3, a4 = plant_rhs(t, x1, x2, x3, x4, u0, p, dp)
    return rk4_after(plant_rhs, t, x1, x2, x3, x4, a1, a2, a3, a4, uh, u1, h, p, dp)


def rk4_after(rhs, t, x1, x2, x3, x4, a1, a2, a3, a4, uh, u1, h, p, dp):
    """One RK4 step of ``x' = rhs(t, x1, x2, x3, x4, u, p, dp)`` given its first stage ``a =
    x'(t)``: of the plant (``rk4``; the lanes take ``a`` from the affine form the law was
    evaluated on, when the model is the plant) and of the controller's model
    (``model_step``)."""
    hh = 0.5 * h
    b1, b2, b3, b4 = rhs(t + hh, x1 + hh * a1, x2 + hh * a2, x3 + hh * a3, x4 + hh * a4, uh, p, dp)
    c1, c2, c3, c4 = rhs(t + hh, x1 + hh * b1, x2 + hh * b2, x3 + hh * b3, x4 + hh * b4, uh, p, dp)
    e1, e2, e3, e4 = rhs(t + h, x1 + h * c1, x2 + h * c2, x3 + h * c3, x4 + h * c4, u1, p, dp)
    w = h / 6.0
    return (
        x1 + w * (a1 + 2.0 * b1 + 2.0 * c1 + e1),
        x2 + w * (a2 + 2.0 * b2 + 2.0 * c2 + e2),
        x3 + w * (a3 + 2.0 * b3 + 2.0 * c3 + e3),
        x4 + w * (a4 + 2.0 * b4 + 2.0 * c4 + e4),
    )


def held_period(t, x1, x2, x3, x4, u, ua, n_sub, dt, tau, p, dp):
    """The plant over one control period from ``t``: ``n_sub`` RK4 steps of ``dt`` with the
    command ``u`` held, through the actuator's first-order lag of time constant ``tau`` (0:
    none) from its torque ``ua``: ``ua(t + r) = u + (ua(t) - u) exp(-r / tau)``, exact at
    the RK4 stage times ``r = dt/2`` and ``dt``. Returns the state and the actuator's
    torque at the period's end."""
    if tau > 0.0:
        ah = np.exp(-0.5 * dt / tau)
        a = ah * ah
        for q in range(n_sub):
            u1 = u + (ua - u) * a
            x1, x2, x3, x4 = rk4(
                t + q * dt, x1, x2, x3, x4, ua, u + (ua - u) * ah, u1, dt, p, dp
            )  # fmt: skip
            ua = u1
        return x1, x2, x3, x4, ua
    for q in range(n_sub):
        x1, x2, x3, x4 = rk4(t + q * dt, x1, x2, x3, x4, u, u, u, dt, p, dp)
    return x1, x2, x3, x4, ua


def model_step(x1, x2, x3, x4, u, h, p):
    """One RK4 step of the controller's model (no disturbance: it does not know one) with
    the input ``u`` held over ``h``: the predictor's step."""
    a1, a2, a3, a4 = model_rhs(0.0, x1, x2, x3, x4, u, p, None)
    return rk4_after(model_rhs, 0.0, x1, x2, x3, x4, a1, a2, a3, a4, u, u, h, p, None)


def model_rhs(t, x1, x2, x3, x4, u, p, dp):
    """The model's ``x'`` with input ``u`` (``t`` and ``dp`` unused: :func:`rk4_after`'s
    ``rhs``)."""
    f1, f2, g1, g2 = affine(x1, x2, x3, x4, p)
    return x2, f1 + g1 * u, x4, f2 + g2 * u


def control(t, x1, x2, x3, x4, x5, x6, p_model, gains):
    f1, f2, g1, g2 = affine(x1, x2, x3, x4, p_model)
    return law(t, x1, x2, x3, x4, x5, x6, f1, f2, g1, g2, gains)


def accumulate(m, i, k, t, x1, x2, x3, x4, u, applied, tc, run, on=True):
    """Add sample ``k`` at time ``t`` to column ``i`` of the metrics ``m`` (shape
    (N_METRICS, n): one column per case); ``applied``: u was held
    over the next ``tc`` seconds (False for the final state); ``on``: the case runs (a
    stopped lane of ``run_lanes`` passes False and its column is left as it is). The
    settling band is on the coordinates x1, x3 (their distance to the nearest equivalent
    equilibrium), so chattering velocities do not delay it; the velocities' peak and the
    range of u after the band was last left are the chattering amplitudes.

    Every entry is written whatever the branch, its old value where nothing changes: the
    loop over lanes then has no conditional stores and vectorizes in one pass of the
    compiler (the values are those of the plain ``if`` form, selected, not recomputed)."""
    band = max2(abs(offset(x1, run.wrap1)), abs(offset(x3, run.wrap3)))
    inside = band <= run.settle_tol
    left = on and not inside  # outside the band: the chattering amplitudes restart
    app = on and applied
    app_in = app and inside
    v = max2(abs(x2), abs(x4))
    chatter = m[M_CHATTER, i]
    m[M_LAST_ABOVE, i] = t if left else m[M_LAST_ABOVE, i]
    m[M_CHATTER, i] = 0.0 if left else (v if on and not v <= chatter else chatter)
    lo, hi = m[M_U_LO, i], m[M_U_HI, i]
    m[M_U_LO, i] = np.inf if left else (min2(lo, u) if app_in else lo)
    m[M_U_HI, i] = -np.inf if left else (max2(hi, u) if app_in else hi)
    au, peak = abs(u), m[M_PEAK_U, i]
    m[M_PEAK_U, i] = au if app and au > peak else peak
    iae1, iae2, iae3, iae4 = m[M_IAE, i], m[M_IAE + 1, i], m[M_IAE + 2, i], m[M_IAE + 3, i]
    m[M_IAE, i] = iae1 + abs(x1) * tc if app else iae1
    m[M_IAE + 1, i] = iae2 + abs(x2) * tc if app else iae2
    m[M_IAE + 2, i] = iae3 + abs(x3) * tc if app else iae3
    m[M_IAE + 3, i] = iae4 + abs(x4) * tc if app else iae4
    ise1, ise2, ise3, ise4 = m[M_ISE, i], m[M_ISE + 1, i], m[M_ISE + 2, i], m[M_ISE + 3, i]
    m[M_ISE, i] = ise1 + x1 * x1 * tc if app else ise1
    m[M_ISE + 1, i] = ise2 + x2 * x2 * tc if app else ise2
    m[M_ISE + 2, i] = ise3 + x3 * x3 * tc if app else ise3
    m[M_ISE + 3, i] = ise4 + x4 * x4 * tc if app else ise4
    energy, tv, u_prev = m[M_ENERGY, i], m[M_TV_U, i], m[M_U_PREV, i]
    m[M_ENERGY, i] = energy + u * u * tc if app else energy
    m[M_TV_U, i] = tv + abs(u - u_prev) if app and k > 0 else tv
    m[M_U_PREV, i] = u if app else u_prev


def classify(x1, x2, x3, x4, x5, x6, run):
    """DIVERGED if any state is non-finite or beyond ``div_bound``, CONVERGED if the
    plant state is within ``conv_tol`` of the equilibrium or of an equivalent one
    (a revolute coordinate 2 pi k away), else FINISHED (still running)."""
    # each coordinate compared (a NaN fails its own comparison; max() would pass over it),
    # without branches (the lanes vectorize)
    b = run.div_bound
    inside = (abs(x1) <= b) & (abs(x2) <= b) & (abs(x3) <= b) & (abs(x4) <= b)
    if not (inside & (abs(x5) <= b) & (abs(x6) <= b)):
        return DIVERGED
    e1, e3 = offset(x1, run.wrap1), offset(x3, run.wrap3)
    if max(max(abs(e1), abs(x2)), max(abs(e3), abs(x4))) < run.conv_tol:
        return CONVERGED
    return FINISHED


def verdict(code, x1, x2, x3, x4, x5, x6, run):
    """``(status, law code)`` of a sample whose law answered ``code``: SINGULAR with the
    code when the law met its singular set at a finite state, else :func:`classify` with
    code 0 (a state that went non-finite over the last period is DIVERGED, not the singular
    set its NaN makes the law report)."""
    finite = (x1 - x1 == 0.0) & (x2 - x2 == 0.0) & (x3 - x3 == 0.0) & (x4 - x4 == 0.0)
    finite = finite & (x5 - x5 == 0.0) & (x6 - x6 == 0.0)
    if code != 0 and finite:
        return SINGULAR, code
    return classify(x1, x2, x3, x4, x5, x6, run), 0


def quantize(v, q):
    # nearest count, half up (an encoder's reading of the angle); q = 0: exact
    return np.floor(v / q + 0.5) * q if q > 0.0 else v


def loop(x0, case, run, par, board, out, rec):
    """The closed loop from ``x0`` (shape (6,)) over ``run.n_samples`` controller periods.

    Parameters
    ----------
    x0 : ndarray, shape (6,)
    case : int
        The noise stream's case index (0 for ``simulate``).
    run : Settings
    par : Params
    board : Board
    out : Outcome
        Written: ``final`` (6,) the state at the last sample, ``seen`` (4,) the
        measurement the law ran on there; accumulated: ``m`` (N_METRICS,) and ``hw``
        (N_HW,) the actuator counts (``H_*`` layout).
    rec : Record
        When ``rec.on``: every ``rec.every``-th sample (and the last) is written to the
        time series ``T, X, Y, U, Uc, s, S``.

    Returns ``(status, law_code, n, n_rec)``: ``n`` samples visited, ``n_rec`` rows
    recorded.
    """
    x1, x2, x3, x4, x5, x6 = x0[0], x0[1], x0[2], x0[3], x0[4], x0[5]
    dt, n_sub, n_samples = run.dt, run.n_sub, run.n_samples
    tc = n_sub * dt
    quantum, quantum3, delay = board.quantum, board.quantum3, board.delay
    kind, est_par, bias = board.estimator, board.est_par, board.bias
    predict = board.predict and delay > 0
    u_max, u_step, tau = board.u_max, board.u_step, board.tau
    nstd, tstd = board.noise_std, board.torque_std
    noisy = nstd[0] > 0.0 or nstd[1] > 0.0 or nstd[2] > 0.0 or nstd[3] > 0.0
    s_lo, s_hi = board.seed_lo, board.seed_hi
    w1, w3 = run.wrap1, run.wrap3
    # a ring of the last estimates: the delay line
    ny = delay + 1
    Y = np.zeros((ny, 4))
    Uh = np.zeros(ny)  # the inputs sent at the last samples (the predictor's)
    E = np.zeros(N_EST_STATE)  # the estimator's state
    m, hw = out.m.reshape((out.m.shape[0], 1)), out.hw
    # the records' arrays as locals: read once, not per sample (no reference counting)
    p_plant, p_model, gains, dp = par.plant, par.model, par.gains, par.dp
    every, on = rec.every, rec.on
    T, XR, YR, UR, UcR, sR, SR = rec.T, rec.X, rec.Y, rec.U, rec.Uc, rec.s, rec.S
    seen = out.seen
    # ua: the actuator's torque (lag); u_sent: what the law's limit and resolution let
    # through, without the actuator's noise (what the estimator knows was sent)
    ua, u_prev, u_sent = 0.0, 0.0, 0.0
    status, law_code, n, r = FINISHED, 0, n_samples + 1, 0
    for k in range(n_samples + 1):
        t = k * tc
        n1 = n2 = n3 = n4 = 0.0
        if noisy:
            n1 = nstd[0] * normal(s_lo, s_hi, case, k, 0) if nstd[0] > 0.0 else 0.0
            n2 = nstd[1] * normal(s_lo, s_hi, case, k, 1) if nstd[1] > 0.0 else 0.0
            n3 = nstd[2] * normal(s_lo, s_hi, case, k, 2) if nstd[2] > 0.0 else 0.0
            n4 = nstd[3] * normal(s_lo, s_hi, case, k, 3) if nstd[3] > 0.0 else 0.0
        # the sensors (noise, offset, the encoder's count), then the estimator
        y1, y2, y3, y4 = estimate(
            kind, est_par, E, k,
            quantize(x1 + n1 + bias[0], quantum), x2 + n2 + bias[1],
            quantize(x3 + n3 + bias[2], quantum3), x4 + n4 + bias[3],
            u_sent, tc, w1, w3,
        )  # fmt: skip
        i = k % ny
        Y[i, 0], Y[i, 1], Y[i, 2], Y[i, 3] = y1, y2, y3, y4
        kd = k - delay if k >= delay else 0  # the sample the law's estimate is from
        j = kd % ny
        v1, v2, v3, v4 = Y[j, 0], Y[j, 1], Y[j, 2], Y[j, 3]
        if predict:
            # the estimate carried over the delay on the model with the inputs sent since
            for i in range(kd, k):
                v1, v2, v3, v4 = model_step(v1, v2, v3, v4, Uh[i % ny], tc, p_model)
        uc, zeta, s, S, code = control(t, v1, v2, v3, v4, x5, x6, p_model, gains)
        # the actuator's limit: a physical model, counted in hw (NaN passes through and
        # is caught as diverged)
        saturated = not abs(uc) <= u_max
        u = (u_max if uc > 0.0 else -u_max) if saturated and uc == uc else uc
        u = quantize(u, u_step)  # the command's resolution (PWM steps)
        if code != 0:
            u, uc, saturated = u_prev, u_prev, False
        u_sent = u
        Uh[k % ny] = u
        if code == 0 and tstd > 0.0:
            # torque noise: what the actuator adds to what it was told
            u = u + tstd * normal(s_lo, s_hi, case, k, CH_TORQUE)
        status, law_code = verdict(code, x1, x2, x3, x4, x5, x6, run)
        last = (
            code != 0
            or k == n_samples
            or status == DIVERGED
            or (run.stop_on_converge and status == CONVERGED)
        )
        if on and (k % every == 0 or last):
            T[r] = t
            XR[r, 0], XR[r, 1], XR[r, 2], XR[r, 3], XR[r, 4], XR[r, 5] = x1, x2, x3, x4, x5, x6
            YR[r, 0], YR[r, 1], YR[r, 2], YR[r, 3] = y1, y2, y3, y4
            UR[r], UcR[r], sR[r], SR[r] = u, uc, s, S
            r += 1
        accumulate(m, 0, k, t, x1, x2, x3, x4, u, not last, tc, run)
        if last:
            n = k + 1
            seen[0], seen[1], seen[2], seen[3] = v1, v2, v3, v4
            break
        hw[H_APPLIED] += 1.0
        if saturated:
            hw[H_SATURATED] += 1.0
        if abs(uc) > hw[H_PEAK_COMMAND]:
            hw[H_PEAK_COMMAND] = abs(uc)
        x1, x2, x3, x4, ua = held_period(t, x1, x2, x3, x4, u, ua, n_sub, dt, tau, p_plant, dp)
        x5, x6 = advance(x5, x6, zeta, tc, gains)
        u_prev = u
    fin = out.final
    fin[0], fin[1], fin[2], fin[3], fin[4], fin[5] = x1, x2, x3, x4, x5, x6
    return status, law_code, n, r


def no_record():
    """The record of an unrecorded run (batches)."""
    one = np.empty(1)
    return Record(False, 1, one, np.empty((1, 6)), np.empty((1, 4)), one, one, one, one)


def _cases(w, stride, X0, first, run, P_plant, P_model, G, DP, board, status, code, n_rec,
           final, seen, M, H, rec):  # fmt: skip
    """Cases ``w, w + stride, ...`` of a batch (``run_batch``'s arguments; ``rec`` the record
    they skip, :func:`no_record`), one ``loop`` each. The batch engine also runs it as
    Python over the compiled ``loop`` (:func:`hsmc.sim.batch.one_at_a_time`)."""
    for i in range(w, X0.shape[0], stride):
        par = Params(P_plant[i], P_model[i], G[i], DP[i])
        out = Outcome(final[i], seen[i], M[i], H[i])
        st, cd, nr, _ = loop(X0[i], first + i, run, par, board, out, rec)
        status[i], code[i], n_rec[i] = st, cd, nr


def run_batch(X0, first, run, P_plant, P_model, G, DP, board, status, code, n_rec, final,
              seen, M, H):  # fmt: skip
    """Cases ``first + i`` (their noise streams) of a batch, rows ``i`` of the arrays
    (:func:`hsmc.sim.batch.build_batch` documents them), spread over threads."""
    n = X0.shape[0]
    # interleave: worker w takes cases w, w + stride, ...; neighbouring cases (which tend to
    # stop at similar times) land on different threads
    stride = min(n, 256)
    for w in prange(stride):
        # the record made here: numba's parallel loop cannot take a tuple from outside
        _cases(w, stride, X0, first, run, P_plant, P_model, G, DP, board, status, code, n_rec,
               final, seen, M, H, no_record())  # fmt: skip


def run_lanes(X0, run, par, u_max, status, code, n_rec, final, M, H):
    """The ideal loop for the cases of ``X0`` (rows), ``LANES`` at a time, cases innermost
    (one lane a case); arrays as ``run_batch_lanes``'s.

    The lanes live in one block ``L`` (``R_*`` rows, one column a lane) of constant shape,
    so every row lies at a fixed distance from the others and the loops over lanes
    vectorize without pointer checks. ``par`` holds tuples (no reference counting in the
    lane loops). Each lane does what ``loop`` does with the neutral board but for the
    limit ``u_max``, at its own sample index.

    Per sample: one loop over the lanes for the law, the outcome, the metrics and the
    internal state (:func:`_sample_lanes`: a copy for ``tanh`` and one for the other
    switching functions, so that only the first computes ``tanh``), then one per RK4
    step. Finished lanes are masked; when a quarter of the running ones has finished,
    the finished ones are written to their cases, the running ones move to the front and
    the freed lanes take the next cases (``_retire``, ``_refill``), so the lanes stay full
    until the last cases.
    """
    wide_vectors()
    dt, n_sub = run.dt, run.n_sub
    p_plant, dp = par.plant, par.dp
    same_model = p_plant == par.model
    kind = int(par.gains[SWITCH_KIND])
    L = np.zeros((N_ROWS, LANES))
    lane_case = np.arange(LANES)  # lane i runs case lane_case[i]
    na, nxt = _refill(L, 0, lane_case, 0, X0, M, H, run.n_samples)
    while na > 0:
        # two copies of the sample: the switch's kind is every lane's, so the compiler
        # knows in each whether the law's tanh is needed (a vector loop runs every branch)
        if kind == TANH:
            running = _sample_lanes(L, na, run, par, u_max)
        else:
            running = _sample_lanes(L, na, run, par, u_max)
        for q in range(n_sub if running > 0 else 0):
            if q == 0 and same_model:
                # the first stage at the sample: the plant's affine form is the model's the
                # law just evaluated (the same function of the same numbers)
                for i in range(na):
                    tq = L[R_T, i]
                    x1, x2, x3, x4 = L[R_X, i], L[R_X + 1, i], L[R_X + 2, i], L[R_X + 3, i]
                    u = L[R_U, i]
                    f1, f2, g1, g2 = L[R_F, i], L[R_F + 1, i], L[R_F + 2, i], L[R_F + 3, i]
                    a1, a2, a3, a4 = forced(tq, x1, x2, x3, x4, u, f1, f2, g1, g2, dp)
                    y1, y2, y3, y4 = rk4_after(
                        plant_rhs, tq, x1, x2, x3, x4, a1, a2, a3, a4, u, u, dt, p_plant, dp
                    )
                    on = L[R_LIVE, i] > 0.0
                    L[R_X, i] = y1 if on else x1
                    L[R_X + 1, i] = y2 if on else x2
                    L[R_X + 2, i] = y3 if on else x3
                    L[R_X + 3, i] = y4 if on else x4
            else:
                for i in range(na):
                    tq = L[R_T, i] + q * dt
                    x1, x2, x3, x4 = L[R_X, i], L[R_X + 1, i], L[R_X + 2, i], L[R_X + 3, i]
                    u = L[R_U, i]
                    y1, y2, y3, y4 = rk4(tq, x1, x2, x3, x4, u, u, u, dt, p_plant, dp)
                    on = L[R_LIVE, i] > 0.0
                    L[R_X, i] = y1 if on else x1
                    L[R_X + 1, i] = y2 if on else x2
                    L[R_X + 2, i] = y3 if on else x3
                    L[R_X + 3, i] = y4 if on else x4
        if running <= 0.75 * na:
            na = _retire(L, na, lane_case, status, code, n_rec, final, M, H)
            na, nxt = _refill(L, na, lane_case, nxt, X0, M, H, run.n_samples)


def _sample_lanes(L, na, run, par, u_max):
    """A sample of ``run_lanes``'s first ``na`` lanes, each at its own sample index
    (row ``R_K``; its time goes to ``R_T`` for the RK4 step): the law, the outcome, the
    metrics and the internal state over the hold; returns how many lanes go on."""
    tc = run.n_sub * run.dt
    n_samples = run.n_samples
    p_model, gains = par.model, par.gains
    stop_on_converge = run.stop_on_converge
    m = L[R_M:R_H]  # the metrics rows, as accumulate indexes them
    running = 0
    for i in range(na):
        k = L[R_K, i]
        t = k * tc
        final = k == n_samples
        L[R_T, i] = t
        on = L[R_LIVE, i] > 0.0
        x1, x2, x3 = L[R_X, i], L[R_X + 1, i], L[R_X + 2, i]
        x4, x5, x6 = L[R_X + 3, i], L[R_X + 4, i], L[R_X + 5, i]
        # control(), keeping the affine form for the first RK4 stage
        f1, f2, g1, g2 = affine(x1, x2, x3, x4, p_model)
        uc, zeta, s, S, cd = law(t, x1, x2, x3, x4, x5, x6, f1, f2, g1, g2, gains)
        L[R_F, i], L[R_F + 1, i], L[R_F + 2, i], L[R_F + 3, i] = f1, f2, g1, g2
        saturated = not abs(uc) <= u_max
        u = (u_max if uc > 0.0 else -u_max) if saturated and uc == uc else uc
        if cd != 0:
            u, uc, saturated = L[R_U, i], L[R_U, i], False
        st, cd = verdict(cd, x1, x2, x3, x4, x5, x6, run)
        last = cd != 0 or final or st == DIVERGED or (stop_on_converge and st == CONVERGED)
        accumulate(m, i, k, t, x1, x2, x3, x4, u, not last, tc, run, on)
        # every row written, its old value where nothing changes (no conditional
        # stores: see accumulate)
        ends = on and last
        L[R_ST, i] = st if ends else L[R_ST, i]
        L[R_CD, i] = cd if ends else L[R_CD, i]
        L[R_N, i] = k + 1 if ends else L[R_N, i]
        going = on and not last
        peak = L[R_H + H_PEAK_COMMAND, i]
        L[R_H + H_APPLIED, i] += 1.0 if going else 0.0
        L[R_H + H_SATURATED, i] += 1.0 if going and saturated else 0.0
        L[R_H + H_PEAK_COMMAND, i] = max2(peak, abs(uc)) if going else peak
        running += 1 if going else 0
        L[R_LIVE, i] = 1.0 if going else 0.0
        L[R_K, i] = k + 1.0 if going else k
        L[R_U, i] = u
        # the internal state over the hold (RK4 does not read it): where loop moves it
        y5, y6 = advance(x5, x6, zeta, tc, gains)
        L[R_X + 4, i] = y5 if going else x5
        L[R_X + 5, i] = y6 if going else x6
    return running


def _retire(L, na, lane_case, status, code, n_rec, final, M, H):
    """Write the stopped lanes among the first ``na`` of ``L`` to their cases' rows, move
    the running ones to the front; returns how many run."""
    j = 0
    for i in range(na):
        c = lane_case[i]
        if L[R_LIVE, i] > 0.0:
            if j != i:
                for r in range(N_ROWS):
                    L[r, j] = L[r, i]
                lane_case[j] = c
            j += 1
        else:
            status[c], code[c], n_rec[c] = int(L[R_ST, i]), int(L[R_CD, i]), int(L[R_N, i])
            for r in range(6):
                final[c, r] = L[R_X + r, i]
            for r in range(N_METRICS):
                M[c, r] = L[R_M + r, i]
            for r in range(N_HW):
                H[c, r] = L[R_H + r, i]
    return j


def _refill(L, na, lane_case, nxt, X0, M, H, n_samples):
    """Start the cases ``nxt, nxt + 1, ...`` of ``X0`` in the lanes after the first ``na``
    (as many as are free and left); returns the lanes in use and the next case."""
    while na < LANES and nxt < X0.shape[0]:
        for r in range(6):
            L[R_X + r, na] = X0[nxt, r]
        for r in range(N_METRICS):
            L[R_M + r, na] = M[nxt, r]
        for r in range(N_HW):
            L[R_H + r, na] = H[nxt, r]
        L[R_U, na] = 0.0  # loop's u_prev before the first sample
        L[R_LIVE, na] = 1.0
        L[R_ST, na], L[R_CD, na], L[R_N, na] = FINISHED, 0.0, n_samples + 1
        L[R_K, na] = 0.0
        lane_case[na] = nxt
        na += 1
        nxt += 1
    return na, nxt


def run_batch_lanes(X0, run, par, u_max, status, code, n_rec, final, M, H):
    """``run_lanes`` on the cases of ``X0``; arrays as ``run_batch``'s (rows are cases;
    ``M`` initialized, ``H`` zeros). Threads call it on disjoint rows (it holds no GIL):
    numba's parallel loops do not take the tuples of ``par``."""
    wide_vectors()  # run_lanes may be inlined here
    run_lanes(X0, run, par, u_max, status, code, n_rec, final, M, H)
