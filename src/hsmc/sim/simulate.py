"""Simulate a closed loop honestly: fixed step, input held per sample, failure as a value."""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

from ..control.controller import Controller
from ..control.hierarchical import SINGULAR_DEN, SINGULAR_G1, SINGULAR_TOL, advance_desired
from ..systems import as_system
from . import disturbance as disturbances
from . import kernel_cache
from .board import BoardRecord
from .board import load as load_board
from .compose import build
from .imperfections import Imperfections
from .kernel import (
    CONVERGED,
    DIVERGED,
    FINISHED,
    N_HW,
    NO_LAW_MARK,
    SINGULAR,
    STATUS_NAMES,
    TWO_PI,
    Outcome,
    Params,
    Record,
    equilibrium_name,
    equilibrium_reached,
    neutral_board,
    new_metrics,
    offset,
    settings,
)
from .trajectory import HardwareTrajectory, Trajectory

#: Bytes recorded per sample: t, u, u_command, s, S, the 6 states and the 4 measurements.
RECORD_BYTES_PER_SAMPLE = 8 * (5 + 6 + 4)
#: Default limit of ``simulate``'s recording [bytes] (``max_record_bytes``).
MAX_RECORD_BYTES = 2**30
#: Most plant steps (``t_final / dt``) of one run.
MAX_STEPS = 1e12

ADAPTIVE = ("RK45", "RK23", "DOP853", "Radau", "BDF", "LSODA")


def check_x0(x0, n=4, what="x0") -> np.ndarray:
    """``x0`` as a float array of ``n`` finite numbers, or a ValueError saying what is wrong."""
    try:
        arr = np.asarray(x0, dtype=float)
    except (TypeError, ValueError):
        raise ValueError(f"{what} must be {n} numbers, got {x0!r}") from None
    if arr.shape != (n,):
        raise ValueError(f"{what} must have {n} entries (x1..x{n}), got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{what} must be finite, got {arr.tolist()}")
    return arr


def augmented_x0(x0, x1d0=None, dx1d0=None) -> np.ndarray:
    """The 6-state initial vector: ``x5(0) = x1d0``, ``x6(0) = dx1d0``.

    Defaults are ``x1(0)`` and ``x2(0)``: no initial tracking error (docs/method.md section 5; with
    ``x1d(0) = 0`` the pendubot design crosses the singular set).
    """
    if np.shape(x0) == (6,):
        return check_x0(x0, 6)
    x0 = check_x0(x0)
    x5 = x0[0] if x1d0 is None else float(x1d0)
    x6 = x0[1] if dx1d0 is None else float(dx1d0)
    if not (math.isfinite(x5) and math.isfinite(x6)):
        raise ValueError(f"x1d0 and dx1d0 must be finite, got {x5}, {x6}")
    return np.concatenate([x0, [x5, x6]])


def _positive(name, value):
    # a bool is an int to Python, never a step size or a tolerance
    if isinstance(value, bool | np.bool_) or not (
        isinstance(value, int | float | np.integer | np.floating)
        and math.isfinite(value)
        and value > 0
    ):
        raise ValueError(f"{name} must be a positive finite number, got {value!r}")
    return float(value)


def check_pieces(controller, jit) -> None:
    """The controller and ``jit`` of a run (``simulate``, ``run_batch``; the system is
    :func:`hsmc.systems.as_system`'s), or ValueError naming the one that is not what is
    accepted."""
    if not isinstance(controller, Controller):
        raise ValueError(
            f"controller must be a Controller (hsmc.control.get(NAME, system)), got {controller!r}"
        )
    if jit is not None:
        _flag("jit", jit)


def _flag(name, value) -> bool:
    """A True/False argument, checked before it reaches the compiled loop."""
    if not isinstance(value, bool | np.bool_):
        raise ValueError(f"{name} must be True or False, got {value!r}")
    return bool(value)


def singular_reason(controller, x, code) -> str:
    """A sentence naming the divisor that vanished at state ``x`` and its value."""
    f1, f2, g1, g2 = controller.model.affine(x[:4])
    tol = controller.gains_vector[SINGULAR_TOL]
    where = "x = [" + ", ".join(f"{v:.4g}" for v in x[:4]) + "]"
    if code == SINGULAR_G1:
        return (
            f"singular set: |g1| = {abs(g1):.3g} below {tol:g} |g1(0)| at {where} (u divides by g1)"
        )
    if code == SINGULAR_DEN:
        alpha = controller.gains.get("alpha", float("nan"))
        den = alpha * g2 / g1 + 1.0
        return (
            f"singular set: |alpha g2/g1 + 1| = {abs(den):.3g} below {tol:g} at {where} "
            "(zeta divides by it)"
        )
    if code == NO_LAW_MARK:  # a caller's bug, not the plant's: said as one
        return (
            f"the compiled kernel of every built-in law got gains without {controller.name}'s "
            "mark (hsmc.sim.kernel_cache.kernel_gains): no law ran"
        )
    what = controller.spec.singular_codes.get(code, f"law code {code}")
    return f"singular set: {what} at {where}"


def steps(t_final, dt, control_period=None) -> tuple[int, int, float]:
    """``(n_sub, n_samples, period)``: plant steps per controller period, controller periods
    in the horizon, and the period [s], with a clear error for inconsistent step sizes."""
    t_final = _positive("t_final", t_final)
    dt = _positive("dt", dt)
    if dt > t_final:
        raise ValueError(f"dt = {dt} must not exceed t_final = {t_final}")
    if t_final / dt > MAX_STEPS:  # before any count is made of it (and printed in full)
        raise ValueError(
            f"t_final / dt = {t_final:g} / {dt:g} = {t_final / dt:.3g} steps, more than "
            f"{MAX_STEPS:.0e} (days of computing); raise dt or shorten t_final"
        )
    period = dt if control_period is None else _positive("control_period", control_period)
    n_sub = int(round(period / dt))
    if n_sub < 1 or abs(n_sub * dt - period) > 1e-9 * period:
        raise ValueError(f"control_period = {period} must be a whole multiple of dt = {dt}")
    n_samples = int(round(t_final / period))
    if abs(n_samples * period - t_final) > 1e-9 * t_final:
        raise ValueError(
            f"t_final = {t_final} must be a whole multiple of the sample period {period}"
        )
    return n_sub, n_samples, n_sub * dt


def simulate(
    system,
    controller,
    x0,
    *,
    t_final: float = 10.0,
    dt: float = 1e-4,
    control_period: float | None = None,
    x1d0: float | None = None,
    dx1d0: float | None = None,
    disturbance=None,
    plant_params: Mapping[str, float] | None = None,
    method: str = "rk4",
    converge_tol: float = 1e-3,
    settle_tol: float = 1e-2,
    diverge_bound: float = 1e2,
    stop_on_converge: bool = False,
    jit: bool | None = None,
    imperfections=None,
    record_every: int = 1,
    max_record_bytes: int = MAX_RECORD_BYTES,
    board=None,
    band_time: float = 2.0,
) -> Trajectory:
    """Simulate the closed loop of ``system`` under ``controller`` from ``x0``.

    Parameters
    ----------
    system : MechanicalSystem or str
        Or a built-in system's name (:func:`hsmc.systems.as_system`).
        The plant. Its parameters (with ``plant_params`` applied) are the true plant's; the
        controller keeps its own model's values.
    controller : Controller
    x0 : array_like, shape (4,) or (6,)
        Initial plant state ``[x1, x2, x3, x4]`` [rad, rad/s, rad, rad/s], or the full
        augmented state with ``x5, x6``.
    t_final : float
        Horizon [s].
    dt : float
        Plant integration step [s] (fixed-step RK4, input held over each step).
    control_period : float, optional
        Sampled-data mode: the controller runs every ``control_period`` seconds (a whole
        multiple of ``dt``) and its output is held in between. Default: ``dt``.
    x1d0, dx1d0 : float, optional
        Initial internal state ``x5(0) = x1d(0)``, ``x6(0) = x1d'(0)``; default ``x1(0)``,
        ``x2(0)``.
    disturbance : str, callable or Disturbance, optional
        See :func:`hsmc.sim.disturbance.make`. Default none.
    plant_params : mapping, optional
        Parameters of the true plant that differ from the system's (model mismatch).
    method : str
        ``"rk4"`` (fixed step, default) or one of SciPy's adaptive solvers (``"RK45"``...),
        allowed for smooth switching functions only; the law is then continuous in time.
    converge_tol : float
        ``converged`` when ``max |x - x*| < converge_tol`` at the end (or, with
        ``stop_on_converge``, as soon as it holds), ``x*`` the equilibrium or an equivalent
        one 2 pi k away in a revolute coordinate (``system.revolute``; the reason names it).
    settle_tol : float
        Band of the coordinates x1, x3 for the settling time (docs/architecture.md,
        "Metrics").
    diverge_bound : float
        ``diverged`` when any of the six states leaves ``[-diverge_bound, diverge_bound]``
        or is not finite.
    jit : bool, optional
        Use the numba-compiled kernels (default: yes, unless the disturbance is a Python
        callable).
    imperfections : hsmc.sim.hardware.Imperfections, optional
        Run the sampled-data loop of :mod:`hsmc.sim.hardware` (noise, quantization, delay,
        actuator saturation, torque noise and lag; ``method="rk4"`` only); returns a
        ``HardwareTrajectory``. Its noise is the stream of case 0 of ``imperfections.seed``:
        the same numbers as case 0 of ``run_batch(..., imperfections=...)``.
    record_every : int
        Record every ``record_every``-th sample (and the last); the metrics still see every
        sample. Default 1.
    max_record_bytes : int
        Refuse (ValueError naming the bytes and ``record_every``) a recording larger than
        this, before allocating it. Default 1 GiB.
    board : BoardRecord or str, optional
        Run the board's loop (:mod:`hsmc.sim.board`: a record, a preset name or a file):
        its pipeline (``imperfections``) at its rate (``control_period``); neither may be
        given with it. A run that reaches ``t_final`` with both angles within the board's
        resolution band (``BoardRecord.band``) over its last ``band_time`` seconds is
        ``converged`` (the band and the limit cycle's amplitude in the reason and in
        ``info["band"]``), else ``finished``: with an encoder's counts the velocities never
        fall below ``converge_tol``; a run shorter than ``band_time`` keeps the usual
        status, its reason says so. The controller is used as given: build it with the
        board's ``u_max`` to tell the law its limit.
    band_time : float
        The final window of the band's test [s]. Default 2.

    Returns
    -------
    Trajectory
    """
    system = as_system(system)
    check_pieces(controller, jit)
    rec_board = None
    if board is not None:
        rec_board = load_board(board)
        if imperfections is not None or control_period is not None:
            raise ValueError(
                f"board {rec_board.name!r} sets the pipeline and the controller rate: give "
                "neither imperfections nor control_period with it (edit the board instead)"
            )
        imperfections, control_period = rec_board.imperfections(), rec_board.period
        band_time = _positive("band_time", band_time)
    n_sub, n_samples, period = steps(t_final, dt, control_period)
    stop_on_converge = _flag("stop_on_converge", stop_on_converge)
    dt = float(dt)
    for name, value in (
        ("converge_tol", converge_tol),
        ("settle_tol", settle_tol),
        ("diverge_bound", diverge_bound),
    ):
        _positive(name, value)
    z0 = augmented_x0(x0, x1d0, dx1d0)
    dist = disturbances.make(disturbance)
    p_plant = system.param_vector(plant_params)
    p_model = controller.model.p
    info = {
        "system": system.name,
        "controller": controller.name,
        "dt": dt,
        "control_period": period,
        "switch": str(controller.switch),
        "disturbance": dist.name,
        "method": method,
        # names and units of x1..x4 for plots and tables ("x1 = x [m]"), and the design used
        "state_labels": " | ".join(getattr(system, "state_labels", ())),
        "input_unit": getattr(system, "input_unit", ""),
        "design": getattr(controller, "design_source", ""),
    }

    if method != "rk4":
        if imperfections is not None:
            raise ValueError("imperfections need the sampled-data loop: method='rk4'")
        return _simulate_adaptive(
            system,
            controller,
            z0,
            t_final,
            period,
            dist,
            plant_params,
            method,
            converge_tol,
            settle_tol,
            diverge_bound,
            info,
        )

    use_jit = dist.compilable if jit is None else jit
    if use_jit and not dist.compilable:
        raise ValueError("a Python-callable disturbance runs on the plain path only (jit=False)")
    if imperfections is not None and not isinstance(imperfections, Imperfections):
        raise ValueError(
            f"imperfections must be an Imperfections, got {type(imperfections).__name__}"
        )
    n_rec_max = record_rows(n_samples, record_every, max_record_bytes)
    # every built-in disturbance through one compiled piece, its kind in the vector
    pieces = (system.affine_kernel, controller.spec.law, controller.spec.advance, dist.piece)
    # the ahead-of-time compiled loop when there is one (the same numbers), else numba's
    loop = kernel_cache.load_loop(*pieces) if use_jit else None
    k = None if loop is not None else build(*pieces, use_jit)
    revolute = revolute_of(system)
    run = settings(
        dt, n_sub, n_samples, converge_tol, diverge_bound, settle_tol, stop_on_converge, revolute
    )
    board = neutral_board()
    if imperfections is not None:
        board = imperfections.board(period, controller.model)
        info["imperfections"] = imperfections.describe()
    if record_every != 1:
        info["record_every"] = int(record_every)
    T, U, Uc, s, S = (np.empty(n_rec_max) for _ in range(5))
    X, Y = np.empty((n_rec_max, 6)), np.empty((n_rec_max, 4))
    rec = Record(True, int(record_every), T, X, Y, U, Uc, s, S)
    out = Outcome(np.empty(6), np.empty(4), new_metrics(), np.zeros(N_HW))
    gains = kernel_cache.kernel_gains(*pieces[1:3], controller.gains_vector)
    par = Params(p_plant, p_model, gains, dist.kernel_dp())
    status, code, _, n_rec = (loop or k.loop)(z0, 0, run, par, board, out, rec)
    if k is not None and k.jit:
        kernel_cache.seal(k.module)
    X, T = X[:n_rec], T[:n_rec]
    measured = status == SINGULAR and imperfections is not None
    # a law that stopped on what it measured: name that state, not the true one
    seen = np.concatenate([out.seen, X[-1, 4:]]) if measured else X[-1]
    reason = _reason(status, code, controller, seen, T[-1], converge_tol, diverge_bound, revolute)
    reason += " (measured state)" if measured else ""
    if rec_board is not None:
        info["board"] = rec_board.name
        if band_time > float(T[-1]) and status in (FINISHED, CONVERGED):
            reason += (
                f" (the board's band is tested over the last {band_time:g} s: the run is shorter)"
            )
        elif status in (FINISHED, CONVERGED) and not stop_on_converge:
            status, reason, info["band"] = _held(rec_board, T, X, band_time, revolute, status,
                                                 reason)  # fmt: skip
    if status == CONVERGED:
        info["equilibrium"] = equilibrium_name(*equilibrium_reached(X[-1], revolute))
    args = (T, X, U[:n_rec], s[:n_rec], S[:n_rec], STATUS_NAMES[status], reason, float(T[-1]),
            out.m, settle_tol, info)  # fmt: skip
    if imperfections is None:
        return Trajectory(*args)
    return HardwareTrajectory(*args, y=Y[:n_rec], u_command=Uc[:n_rec], actuator=out.hw)


def band_test(board: BoardRecord, X, revolute) -> dict:
    """The board's resolution band and whether the states ``X`` (rows ``[x1, x2, x3, x4,
    ...]``, or one state) stay within it: ``x1``, ``x3`` the band [rad]
    (:attr:`BoardRecord.band`), ``amplitude`` the largest distance of x1, x3 to the upright
    over the rows [rad] (a revolute coordinate to its nearest multiple of 2 pi), ``rule``
    (:attr:`BoardRecord.band_rule`) and ``held`` (both within). The one test behind
    ``simulate(board=...)``'s ``info["band"]`` (over the run's last ``band_time`` s) and
    ``HsmcEnv(board=...)``'s (the state now)."""
    b1, b3 = board.band
    X = np.atleast_2d(np.asarray(X, dtype=float))
    e1 = np.abs(offset(X[:, 0], TWO_PI if revolute[0] else 0.0))
    e3 = np.abs(offset(X[:, 2], TWO_PI if revolute[1] else 0.0))
    a1, a3 = float(np.max(e1)), float(np.max(e3))
    return {"x1": b1, "x3": b3, "amplitude": [a1, a3], "rule": board.band_rule,
            "held": bool(a1 <= b1 and a3 <= b3)}  # fmt: skip


def _held(board: BoardRecord, T, X, band_time, revolute, status, reason):
    """``(status, reason, band)``: converged when both angles stayed within the board's
    resolution band over the last ``band_time`` seconds of a run that reached its end."""
    tail = T >= T[-1] - band_time - 1e-12
    test = band_test(board, X[tail], revolute)
    band = {"x1": test["x1"], "x3": test["x3"], "over_s": band_time, **test}
    (b1, b3), (a1, a3) = board.band, test["amplitude"]
    said = (
        f"over the last {band_time:g} s max |x1| = {a1:.3g}, |x3| = {a3:.3g} rad against "
        f"the board's resolution band {b1:.3g}, {b3:.3g} rad ({board.band_rule})"
    )
    if band["held"]:
        return CONVERGED, f"t = {T[-1]:.4g} s: held within the band: {said}", band
    if status == CONVERGED:
        return status, reason, band
    return FINISHED, f"t = {T[-1]:.4g} s: not held within the band: {said}", band


def revolute_of(system) -> tuple[bool, bool]:
    """Which of the coordinates (x1, x3) are revolute (``system.revolute`` is given for
    (q1, q2); reordered when ``x1`` is ``q2``)."""
    rq = tuple(bool(v) for v in getattr(system, "revolute", (True, True)))
    return rq if getattr(system, "x1", "q1") == "q1" else (rq[1], rq[0])


def record_rows(n_samples: int, every, max_bytes) -> int:
    """Rows a recording of ``n_samples`` controller periods takes at ``every`` (the samples
    ``0, every, 2 every, ...`` and the last), or a ValueError naming the bytes when they
    exceed ``max_bytes`` (checked before anything is allocated)."""
    if not (isinstance(every, int | np.integer) and not isinstance(every, bool) and every >= 1):
        raise ValueError(f"record_every must be a whole number >= 1, got {every!r}")
    if not (isinstance(max_bytes, int | float) and max_bytes > 0):
        raise ValueError(f"max_record_bytes must be a positive number, got {max_bytes!r}")
    rows = n_samples // int(every) + 2
    need = rows * RECORD_BYTES_PER_SAMPLE
    if need > max_bytes:
        fit = -(-(n_samples + 1) * RECORD_BYTES_PER_SAMPLE // int(max_bytes))
        raise ValueError(
            f"recording {rows - 1:,} samples needs {need:,} bytes ({need / 2**30:.3g} GiB), "
            f"over the limit of {int(max_bytes):,} bytes; record every {fit:,}-th sample "
            f"(record_every={fit}, CLI --record-every {fit}), shorten t_final, or raise "
            "max_record_bytes"
        )
    return rows


def _reason(status, code, controller, x, t, converge_tol, diverge_bound, revolute) -> str:
    if status == SINGULAR:
        return f"t = {t:.4g} s: " + singular_reason(controller, x, code)
    if status == DIVERGED:
        big = np.max(np.abs(x)) if np.all(np.isfinite(x)) else float("inf")
        return (
            f"t = {t:.4g} s: diverged, max |x| = {big:.3g} beyond the bound "
            f"{diverge_bound:g} (or not finite)"
        )
    plant = float(np.max(np.abs(x[:4])))
    if status == CONVERGED:
        k1, k3 = equilibrium_reached(x, revolute)
        if (k1, k3) == (0, 0):
            return f"t = {t:.4g} s: max |x1..x4| = {plant:.3g} below {converge_tol:g}"
        e = np.array([x[0] - 2 * np.pi * k1, x[1], x[2] - 2 * np.pi * k3, x[3]])
        return (
            f"t = {t:.4g} s: converged to the equivalent equilibrium "
            f"{equilibrium_name(k1, k3)} (revolute), max |x - x*| = "
            f"{float(np.max(np.abs(e))):.3g} below {converge_tol:g}"
        )
    assert status == FINISHED
    return f"t = {t:.4g} s: reached t_final with max |x1..x4| = {plant:.3g} (>= {converge_tol:g})"


def closed_loop_rhs(system, controller, disturbance=None, plant_params=None):
    """The closed loop as a continuous-time ODE ``z' = F(t, z)`` on the 6-state vector, the
    law evaluated at every call (what an adaptive solver integrates; smooth laws only).

    Built from the same plain kernels as the fixed-step loop. Raises ``SingularLaw`` (with
    ``.t``, ``.z``, ``.code``) where the law is undefined.

    Returns
    -------
    callable
        ``rhs(t, z) -> list of 6 floats``, order ``[x1', x2', x3', x4', x5', x6']``.
    """
    system = as_system(system)
    dist = disturbances.make(disturbance)
    k = build(
        system.affine_kernel, controller.spec.law, controller.spec.advance, dist.kernel, False
    )
    gains, p_model = controller.gains_vector, controller.model.p
    p_plant, dp = system.param_vector(plant_params), dist.dp

    def rhs(t, z):
        u, zeta, _, _, code = k.control(t, *z, p_model, gains)
        if code:
            raise SingularLaw(t, z, code)
        return [*k.plant_rhs(t, z[0], z[1], z[2], z[3], u, p_plant, dp), z[5], zeta]

    return rhs


def _simulate_adaptive(
    system,
    controller,
    z0,
    t_final,
    period,
    dist,
    plant_params,
    method,
    converge_tol,
    settle_tol,
    diverge_bound,
    info,
) -> Trajectory:
    """SciPy's adaptive solver on the 6-state ODE (smooth laws only), sampled at ``period``."""
    from scipy.integrate import solve_ivp

    if method not in ADAPTIVE:
        raise ValueError(f"unknown method {method!r}; accepted: rk4, {', '.join(ADAPTIVE)}")
    if not controller.switch.smooth:
        raise ValueError(
            f"method {method} cannot integrate the discontinuous sgn switching function "
            "(adaptive steps stall on it); use method='rk4' or switch='sat:EPS'/'tanh:EPS'"
        )
    if controller.spec.advance is not advance_desired:
        raise ValueError(
            f"controller {controller.name} has a discrete internal state; use method='rk4'"
        )
    rhs = closed_loop_rhs(system, controller, dist, plant_params)
    k = build(
        system.affine_kernel,
        controller.spec.law,
        controller.spec.advance,
        dist.kernel,
        False,
    )
    gains, p_model = controller.gains_vector, controller.model.p
    t_eval = np.linspace(0.0, t_final, int(round(t_final / period)) + 1)
    status, code, tail, t_end = FINISHED, 0, None, t_final
    while True:
        try:
            sol = solve_ivp(
                rhs,
                (0.0, t_end),
                z0,
                method=method,
                t_eval=t_eval[t_eval <= t_end],
                rtol=1e-8,
                atol=1e-10,
            )
            break
        except SingularLaw as e:
            # integrate again to the last sample before the breakdown; the record ends with
            # the state where the law broke down
            status, code, tail = SINGULAR, e.code, e if tail is None else tail
            earlier = t_eval[t_eval < e.t]
            if earlier.size < 2:
                sol = None
                break
            t_end = earlier[-1]
    T, X = (sol.t, sol.y.T) if sol is not None else (np.array([0.0]), z0[None, :])
    if tail is not None:
        T, X = np.append(T, tail.t), np.vstack([X, tail.z])
    elif not sol.success:
        status = DIVERGED
    outs = np.array([k.control(t, *x, p_model, gains) for t, x in zip(T, X, strict=True)])
    revolute = revolute_of(system)
    run = settings(period, 1, len(T), converge_tol, diverge_bound, settle_tol, False, revolute)
    m = new_metrics()
    column = m.reshape(-1, 1)  # accumulate fills a column of (N_METRICS, n)
    for i, (t, x) in enumerate(zip(T, X, strict=True)):
        k.accumulate(column, 0, i, t, *x[:4], outs[i, 0], i < len(T) - 1, period, run)
    if status == FINISHED:
        status = k.classify(*X[-1], run)
    reason = _reason(status, code, controller, X[-1], T[-1], converge_tol, diverge_bound, revolute)
    if status == CONVERGED:
        info["equilibrium"] = equilibrium_name(*equilibrium_reached(X[-1], revolute))
    return Trajectory(
        T,
        X,
        outs[:, 0],
        outs[:, 2],
        outs[:, 3],
        STATUS_NAMES[status],
        reason,
        float(T[-1]),
        m,
        settle_tol,
        info,
    )


class SingularLaw(Exception):
    """The law is undefined at ``z`` (time ``t``): ``code`` says which divisor vanished."""

    def __init__(self, t, z, code):
        super().__init__(f"law singular (code {code}) at t = {t}")
        self.t, self.z, self.code = float(t), np.array(z, dtype=float), int(code)
