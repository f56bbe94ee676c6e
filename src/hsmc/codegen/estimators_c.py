"""The estimators in C, traced from the simulator's own functions (:mod:`hsmc.sim.estimators`).

The rate estimators are plain Python on scalars, so :func:`hsmc.sim.estimators.estimate`
called with sympy symbols for the angles, the input already sent and the estimator's state
``E`` returns its equations symbolically, for the first sample (``k = 0``) and for every
later one; the C printer writes those very expressions (one source of the equations, as
:mod:`hsmc.codegen.trace` does for the laws). The parameters (``par``: the filter's
coefficients, the differentiator's ``L``, the observer's ``Ad, Bd, M``) are numbers baked in
as literals, designed by the same :meth:`Estimator.parameters` the simulator calls, for the
nominal sample time ``h`` (the simulator's; the C uses ``h``, not the measured period, so the
two run the same recursion).

Two parts branch and cannot be traced; for the trace only, the module globals through which
the estimator reaches them are replaced by opaque functions the C defines with the same
comparisons:

- ``signed_power(e, a)`` (Levant's differentiator) becomes ``hsmc_sgn(e)`` (``a = 0``),
  ``hsmc_spow_1_2(e)`` (``a = 1/2``) or ``hsmc_spow_2_3(e)`` (``a = 2/3``);
- ``offset(x, w)`` (the observer's nearest equivalent upright) becomes ``hsmc_offset1(x)`` /
  ``hsmc_offset3(x)`` for a revolute angle (``x - w floor(x / w + 1/2)``), ``x`` otherwise.

:func:`source` prints single precision (``float``, as ``--float``); :func:`fixed_estimator`
prints the linear estimators in 32-bit fixed point for ``--fixed`` with a derived bound on
their error (Levant's differentiator and the wrapped observers refused: see there).
"""

from __future__ import annotations

import math
from contextlib import contextmanager
from dataclasses import dataclass, replace

import numpy as np
import sympy as sp

from ..sim import estimators as est_mod
from ..sim.estimators import EST_KALMAN, EST_LEVANT, EST_MEASURED, N_EST_STATE, Estimator
from .cprint import float_bits, literal, printer
from .fixed import Emitter
from .fxhelpers import helpers
from .qformat import Fx, q_format

#: The symbols the trace runs on: the two measured angles, the input sent over the last
#: period, the estimator's state.
Y1, Y3, U_PREV = sp.symbols("q1 q3 u_prev", real=True)
E_SYMS = tuple(sp.Symbol(f"hsmc_est_E[{i}]", real=True) for i in range(N_EST_STATE))


class _SignedPower(sp.Function):
    """``signed_power(e, p)`` for one ``p``, printed as the C function of the class's name."""

    nargs = 1

    @classmethod
    def eval(cls, e):
        if e.is_zero:  # 0 at 0, as signed_power: the first sample's state prints as numbers
            return sp.S.Zero
        return None


class hsmc_sgn(_SignedPower):  # noqa: N801  (printed as the C function of that name)
    """``signed_power(e, 0)``: the sign of ``e`` (0 at 0)."""


class hsmc_spow_1_2(_SignedPower):  # noqa: N801
    """``signed_power(e, 1/2)``."""


class hsmc_spow_2_3(_SignedPower):  # noqa: N801
    """``signed_power(e, 2/3)``."""


class hsmc_offset1(sp.Function):  # noqa: N801
    """``offset(x, w1)`` of a revolute x1."""

    nargs = 1


class hsmc_offset3(sp.Function):  # noqa: N801
    """``offset(x, w3)`` of a revolute x3."""

    nargs = 1


_POWERS = {0.0: hsmc_sgn, 0.5: hsmc_spow_1_2, 2.0 / 3.0: hsmc_spow_2_3}
_C_HELPERS = {
    "hsmc_sgn": (
        "static float hsmc_sgn(float e) {{ return e > 0.0F ? 1.0F : (e < 0.0F ? -1.0F : 0.0F); }}"
    ),
    "hsmc_spow_1_2": (
        "static float hsmc_spow_1_2(float e)\n{{\n    const float m = sqrtf(fabsf(e));\n"
        "    return e > 0.0F ? m : (e < 0.0F ? -m : 0.0F);\n}}"
    ),
    "hsmc_spow_2_3": (
        "static float hsmc_spow_2_3(float e)\n{{\n"
        "    const float m = powf(fabsf(e), 2.0F / 3.0F);\n"
        "    return e > 0.0F ? m : (e < 0.0F ? -m : 0.0F);\n}}"
    ),
    "hsmc_offset1": (
        "static float hsmc_offset1(float x) {{ return x - {w} * floorf(x / {w} + 0.5F); }}"
    ),
    "hsmc_offset3": (
        "static float hsmc_offset3(float x) {{ return x - {w} * floorf(x / {w} + 0.5F); }}"
    ),
}


@dataclass(frozen=True)
class TracedEstimator:
    """An estimator's two samples as sympy: ``first`` (``k = 0``) and ``later``, each
    ``(outputs (x1, x2, x3, x4), state (N_EST_STATE new values of E))``, in ``Y1, Y3,
    U_PREV`` and ``E_SYMS``."""

    estimator: Estimator
    h: float
    first: tuple
    later: tuple
    wraps: tuple


def _lit(v: float) -> sp.Symbol:
    """A positive constant as a symbol printed as its float literal."""
    return sp.Symbol(literal(float(v), "float"), positive=True)


@contextmanager
def _stand_ins(w1: float, w3: float):
    def signed_power(e, a):
        for key, fn in _POWERS.items():
            if abs(a - key) < 1e-15:
                return fn(e)
        raise ValueError(f"signed_power with the exponent {a!r} has no C stand-in")

    def offset(x, wrap):
        if wrap == 0.0:
            return x
        # kalman() takes the offsets of E[0] (x1, wrap w1) and E[2] (x3, wrap w3)
        if x == E_SYMS[0]:
            return hsmc_offset1(x)
        if x == E_SYMS[2]:
            return hsmc_offset3(x)
        raise ValueError(f"offset of {x} has no C stand-in")

    saved = est_mod.signed_power, est_mod.offset
    est_mod.signed_power, est_mod.offset = signed_power, offset
    try:
        yield
    finally:
        est_mod.signed_power, est_mod.offset = saved


def trace(est: Estimator, h: float, model=None, quantum=(0.0, 0.0), wraps=(0.0, 0.0)):
    """The equations of ``est`` at the sample time ``h`` [s] as :class:`TracedEstimator`:
    :func:`hsmc.sim.estimators.estimate` itself run on sympy symbols, with ``par`` from
    ``est.parameters(h, model, quantum)`` (what the simulator uses); ``wraps``: ``(w1,
    w3)``, 2 pi for a revolute angle, else 0 (the observer's nearest upright)."""
    if not isinstance(est, Estimator):
        raise ValueError(f"estimator must be an hsmc.sim.estimators.Estimator, got {est!r}")
    if est.code == EST_MEASURED:
        raise ValueError(
            "the 'measured' estimator reads the rates from sensors; an encoder sketch has only "
            "the angles: choose difference, filtered, levant, kalman or luenberger"
        )
    if not (isinstance(h, int | float) and math.isfinite(h) and h > 0):
        raise ValueError(f"the sample time h must be a positive number [s], got {h!r}")
    par = [float(v) for v in est.parameters(float(h), model, quantum)]
    if est.code != EST_LEVANT:
        # the coefficients as symbols named by their literal (sign apart): a number times a
        # sum would be distributed by sympy, a symbol is not, so the C keeps the Python's
        # order of operations (and its operation count)
        par = [math.copysign(1.0, v) * _lit(abs(v)) if v != 0.0 else 0.0 for v in par]
    w1, w3 = (float(w) for w in wraps)
    # h as a literal: Levant's differentiator multiplies by it; the differences divide by it,
    # printed as a product with the literal 1/h (a float division costs three products on
    # the ATmega2560; 1/h is exact at the usual rates, 1 kHz: 1000)
    h_arg = _lit(h) if est.code == EST_LEVANT else 1 / _lit(1.0 / h)
    samples = []
    with _stand_ins(w1, w3):
        for k in (0, 1):
            E = list(E_SYMS)
            out = est_mod.estimate(
                est.code, par, E, k, Y1, sp.S.Zero, Y3, sp.S.Zero, U_PREV, h_arg, w1, w3
            )
            samples.append((tuple(sp.sympify(v) for v in out), tuple(sp.sympify(v) for v in E)))
    return TracedEstimator(est, float(h), samples[0], samples[1], (w1, w3))


def _body(pr, outputs, state, indent="        ") -> list[str]:
    """C statements: temporaries, then the outputs and the new state, all from the old."""
    changed = [(i, v) for i, v in enumerate(state) if v != E_SYMS[i]]
    exprs = list(outputs) + [v for _, v in changed]
    subs, reduced = sp.cse(exprs, symbols=sp.numbered_symbols("t"))
    lines = [f"{indent}const float {s} = {pr.doprint(e)};" for s, e in subs]
    n = len(outputs)
    for i, e in enumerate(reduced[:n]):
        lines.append(f"{indent}const float o{i} = {pr.doprint(e)};")
    for j, e in enumerate(reduced[n:]):
        lines.append(f"{indent}const float e{j} = {pr.doprint(e)};")
    for j, (i, _) in enumerate(changed):
        lines.append(f"{indent}hsmc_est_E[{i}] = e{j};")
    lines += [f"{indent}y[{i}] = (hsmc_real)o{i};" for i in range(n)]
    return lines


def source(traced: TracedEstimator) -> str:
    """C (C99 and C++) of the estimator: ``static float hsmc_est_E[]``, the helpers it needs
    and ``static void hsmc_estimate(const float q[2], float u_prev, hsmc_real y[4])``: the
    state the law sees from the measured angles ``q`` and the input sent over the last
    period. Needs ``hsmc_real`` (the generated header) and ``<math.h>``."""
    pr = printer("float")
    pr.known_functions.update({n: n for n in _C_HELPERS})  # the stand-ins print as named
    exprs = [*traced.first[0], *traced.first[1], *traced.later[0], *traced.later[1]]
    used = sorted({type(f).__name__ for e in exprs for f in e.atoms(sp.Function)})
    wmap = {"hsmc_offset1": traced.wraps[0], "hsmc_offset3": traced.wraps[1]}
    helpers = [_C_HELPERS[n].format(w=literal(wmap.get(n, 1.0), "float")) for n in used]
    d = traced.estimator.describe()
    what = ", ".join(f"{k}={v}" for k, v in d.items() if k != "kind")
    lines = [
        f"/* the {d['kind']} estimator{f' ({what})' if what else ''} at h = {traced.h!r} s,",
        " * traced from hsmc.sim.estimators.estimate (hsmc.codegen.estimators_c): the",
        " * simulator's equations, its parameters as literals */",
        f"static float hsmc_est_E[{N_EST_STATE}];",
        "static unsigned char hsmc_est_started = 0;",
        *helpers,
        "static void hsmc_estimate(const float q[2], float u_prev, hsmc_real y[4])",
        "{",
        "    const float q1 = q[0], q3 = q[1];",
        "    (void)q1, (void)q3, (void)u_prev;",
        "    if (!hsmc_est_started) {",
        "        hsmc_est_started = 1;",
        *_body(pr, *traced.first),
        "        return;",
        "    }",
        "    {",
        *_body(pr, *traced.later),
        "    }",
        "}",
    ]
    return "\n".join(lines) + "\n"


def estimator_source(est, h, model=None, quantum=(0.0, 0.0), wraps=(0.0, 0.0)) -> str:
    """:func:`source` of :func:`trace`."""
    return source(trace(est, h, model, quantum, wraps))


# -- --fixed: the linear estimators in 32-bit fixed point, with their error bound ---------
#: The float rounding of an output (int32 to float, to nearest): relative.
_FLT_OUT = 2.0**-24 * (1.0 + 2.0**-23)
#: Relative margin on the derived bounds for the float64 products of two coefficients the
#: folding makes (b0 / h and the like): each within 2^-53 of the real product.
_COEF_MARGIN = 1e-12


@dataclass(frozen=True)
class FixedEstimator:
    """A ``--fixed`` estimator: its C and the bound on its error.

    Attributes
    ----------
    source : str
        C (C99 and C++) defining ``static void hsmc_estimate(const float q[2], float u_prev,
        hsmc_real y[4])`` as :func:`source` does, the recursion in 32-bit fixed point.
    err : tuple of 4 floats
        Bound on ``|y_i - exact_i|`` before the output's float rounding, at every sample
        (exact: the Python estimator in real arithmetic on the same float inputs and its
        float64 coefficients); the float rounding adds at most ``|y_i| 2^-24 (1 + 2^-23)``
        (:meth:`at`). 0 for an angle passed on as measured.
    state_err : tuple
        The steady bound on each fixed-point state's error that ``err`` is derived from.
    q_max : (float, float)
        Accepted ``|q1|, |q3|`` [rad]; ``u_max``: accepted ``|u_prev|`` (0: the estimator
        does not read it). Outside them (or NaN) the outputs are NaN (the law then returns
        ``HSMC_BAD_INPUT``) and the estimator starts again at the next sample.
    formats : dict
        Fractional bits of the inputs and states.
    """

    source: str
    err: tuple
    state_err: tuple
    q_max: tuple
    u_max: float
    formats: dict

    def at(self, y):
        """The bound on ``|y - exact|`` at the outputs ``y`` (n, 4) the C gave."""
        return np.asarray(self.err) + np.abs(np.asarray(y, float)) * _FLT_OUT

    def law_input_err(self, y_max) -> tuple:
        """What the law's input bound adds for this estimator at inputs within ``y_max``
        (4 values, the law's accepted box): :attr:`err` plus the float rounding there."""
        return tuple(e + (m * _FLT_OUT if e else 0.0) for e, m in zip(self.err, y_max, strict=True))


def _numeric(e, values: dict):
    """``e`` with the literal symbols replaced by their float64 values, the tree kept (no
    number distributed over a sum: the difference ``q1 - E0`` stays one exact subtraction);
    the numbers of a product multiplied into one coefficient."""
    if e in values:
        return values[e]
    if not e.args:
        return e
    args = [_numeric(a, values) for a in e.args]
    if all(a.is_Number for a in args):
        return e.func(*args)
    if isinstance(e, sp.Mul):
        c = math.prod(float(a) for a in args if a.is_Number)
        rest = [a for a in args if not a.is_Number]
        if c == 0.0:
            return sp.Integer(0)
        if c == 1.0 and len(rest) == 1:
            return rest[0]
        return sp.Mul(*([] if c == 1.0 else [sp.Float(c)]), *rest, evaluate=False)
    return e.func(*args, evaluate=False)


def _gain_sum(A):
    """A function ``v -> bound of sum_j |A^j| v`` (v >= 0) for a stable A: the first N
    powers summed exactly (S), the tail ``T = sum_{j>=N} |A^j| v <= |A^N| (S v + T)``
    bounded row by row with ``||T|| <= t ||S v||``, ``t = ||A^N|| / (1 - ||A^N||)`` (max
    norm): rows of A^N that are 0 (a delay, the last angle) get no tail."""
    n = A.shape[0]
    S, P = np.zeros((n, n)), np.eye(n)
    for _ in range(100_000):
        S += np.abs(P)
        P = P @ A
        if np.abs(P).sum(axis=1).max() <= 1e-6:
            break
    else:
        raise ValueError("--fixed: the estimator's recursion does not settle (unstable)")
    PN = np.abs(P)
    rows = PN.sum(axis=1)
    t = rows.max() / (1.0 - rows.max())

    def g(v):
        w = S @ v
        return (w + PN @ w + rows * t * np.abs(w).max()) * (1.0 + 1e-9)

    def peak(v):
        """Bound of ``max_{k >= 1} |A^k| v``: the first N powers, then the same tail."""
        w, Q = np.zeros(n), A.copy()
        for _ in range(k_max):
            w = np.maximum(w, np.abs(Q) @ v)
            Q = Q @ A
        return (w + PN @ w + rows * t * np.abs(w).max()) * (1.0 + 1e-9)

    k_max = _ + 1
    return g, peak


def fixed_estimator(
    est: Estimator,
    h: float,
    model=None,
    quantum=(0.0, 0.0),
    wraps=(0.0, 0.0),
    q_max=(2 * math.pi, 2 * math.pi),
    u_max: float | None = None,
) -> FixedEstimator:
    """The ``--fixed`` C of a linear estimator (difference, filtered, kalman, luenberger):
    the equations :func:`trace` gives, printed by the law's fixed-point emitter
    (:class:`hsmc.codegen.fixed.Emitter`: Q formats from an interval analysis, 10-MUL
    products, the error bound of each value) with the states kept as ``int32_t``.

    The recursion's error is bounded as a linear system's: at each sample the computed
    state is ``A s + B w + r`` with ``|r| <= rho`` (the emitter's bound of one sample's
    rounding, inputs' truncation included, over the states' range), so its error is at most
    ``sum_j |A^j| rho`` (A stable); the states' range is ``sum_j |A^j| |B| w_max`` (and the
    first sample's), from the accepted inputs ``q_max``, ``u_max``.

    Raises
    ------
    ValueError
        For Levant's differentiator (its signed powers have no Lipschitz bound at 0: an
        error does not stay bounded by a fixed-point recursion's rounding), an observer with
        a revolute wrap (its nearest-upright offset is a jump an error can straddle), the
        ``measured`` kind; each naming ``--float``.
    """
    if est.code == EST_LEVANT:
        raise ValueError(
            "--fixed has no Levant differentiator: its signed powers |e|^(1/2), |e|^(2/3) "
            "have no Lipschitz bound at e = 0, so no bound on a fixed-point recursion's error "
            "holds; use --float (or a difference, filtered, kalman or luenberger estimator)"
        )
    if est.code == EST_KALMAN and any(w != 0.0 for w in wraps):
        raise ValueError(
            f"--fixed {est.kind}: the observer's nearest-upright offset for a revolute angle "
            f"(wraps {tuple(wraps)}) is a jump of 2 pi that an error can straddle, so no bound "
            "holds; use --float, or wraps (0, 0) (the observer about the upright at 0)"
        )
    q_max = tuple(float(v) for v in q_max)
    if len(q_max) != 2 or not all(math.isfinite(v) and v > 0 for v in q_max):
        raise ValueError(f"q_max must be 2 positive finite numbers [rad], got {q_max}")
    tr_ = trace(est, h, model, quantum, wraps)
    atoms = set()
    for part in (*tr_.first, *tr_.later):
        for e in part:
            atoms |= sp.sympify(e).free_symbols
    values = {
        s: sp.Float(float(s.name[:-1]))
        for s in atoms
        if s not in (Y1, Y3, U_PREV, *E_SYMS) and s.name.endswith("F")
    }
    uses_u = any(U_PREV in sp.sympify(e).free_symbols for e in tr_.later[0] + tr_.later[1])
    if uses_u:
        if u_max is None or not (math.isfinite(u_max) and u_max > 0):
            raise ValueError(
                f"--fixed {est.kind}: the observer reads the input sent; u_max (its accepted "
                f"|u_prev|, the actuator's limit) must be a positive finite number, got {u_max}"
            )
        u_max = float(u_max)
    else:
        u_max = 0.0
    zero_E = {s: sp.Integer(0) for s in E_SYMS}
    first_out = [sp.sympify(e).xreplace(zero_E) for e in tr_.first[0]]
    first_state = [sp.sympify(e).xreplace(zero_E) for e in tr_.first[1]]
    later_out = [sp.sympify(e) for e in tr_.later[0]]
    later_state = [sp.sympify(e) for e in tr_.later[1]]
    act = [i for i in range(N_EST_STATE) if later_state[i] != E_SYMS[i]]
    frozen = {E_SYMS[i]: first_state[i] for i in range(N_EST_STATE) if i not in act}
    if any(not sp.sympify(v).is_Number for v in frozen.values()):
        raise RuntimeError("--fixed estimator: a state read but never updated is not a number")
    later_out = [e.xreplace(frozen) for e in later_out]
    later_state = [later_state[i].xreplace(frozen) for i in act]
    first_state = [first_state[i] for i in act]
    W = [Y1, Y3, U_PREV]
    S = [E_SYMS[i] for i in act]
    n = len(act)

    def jac(exprs, syms):
        out = np.zeros((len(exprs), len(syms)))
        for r, e in enumerate(exprs):
            en = sp.expand(e.xreplace(values))
            poly = sp.Poly(en, *W, *S)
            if poly.total_degree() > 1 or float(poly.coeff_monomial(1)) != 0.0:
                raise ValueError(f"--fixed estimator: {est.kind} is not linear ({en})")
            for c, s in enumerate(syms):
                out[r, c] = float(en.coeff(s))
        return out

    A, B = jac(later_state, S), jac(later_state, W)
    B0 = jac(first_state, W)
    Cm = jac(later_out, S)
    if np.abs(np.linalg.eigvals(A)).max() >= 1.0:
        raise ValueError(f"--fixed {est.kind}: the estimator's recursion is not stable")
    gsum, peak = _gain_sum(A)
    w_max = np.array([q_max[0], q_max[1], u_max])
    # the state at sample k: B0 w_0 (the first sample's) at k = 1, then
    # A^(k-1) B0 w_0 + sum_(j < k-1) A^j B w_(k-1-j)
    v0 = np.abs(B0) @ w_max
    M = np.maximum(v0, peak(v0) + gsum(np.abs(B) @ w_max))
    M = M * (1 + _COEF_MARGIN)

    f_in = [q_format(q_max[0]), q_format(q_max[1]), q_format(u_max) if uses_u else 0]
    env_in = {
        W[i]: Fx(f"v_{W[i]}", f_in[i], -w_max[i], w_max[i], 2.0 ** -f_in[i])
        for i in range(3)
        if i < 2 or uses_u
    }

    def emit(state_exprs, out_exprs, box):
        """The sample's C: (lines, new states' Fx in the states' formats, outputs' Fx)."""
        env = dict(env_in)
        fs = [q_format(b) for b in box]
        for j, s in enumerate(S):
            env[s] = Fx(f"s{act[j]}", fs[j], -box[j], box[j], 0.0)
        exprs = [*state_exprs, *out_exprs]
        subs, red = sp.cse(exprs, symbols=sp.numbered_symbols("t"), optimizations="basic")
        defs = {lhs: _numeric(rhs, values) for lhs, rhs in subs}
        em = Emitter(defs, env, prefix="", share_products=True)
        em.lines = []
        news = []
        for j, e in enumerate(red[:n]):
            v = em.value(_numeric(e, values))
            k = fs[j] - v.f
            if k > 0:  # exact: the state fits its format (its range M + e)
                text = v.c
                while k > 0:
                    text, k = f"hsmc_sl({text}, {min(k, 7)})", k - 7
                v = replace_fx(v, c=text, f=fs[j])
            elif k < 0:
                v = replace_fx(v, c=f"hsmc_sr({v.c}, {-k})", f=fs[j], err=v.err + 2.0 ** -fs[j])
            em.lines.append(f"const int32_t n{act[j]} = {v.c};")
            news.append(replace_fx(v, c=f"n{act[j]}"))
        outs = []
        for e in red[n:]:
            if e in (Y1, Y3):  # the angle as measured: the float itself
                outs.append(None)
                continue
            v = em.value(_numeric(e, values)) if not e.is_Number else None
            outs.append(v)
        return em.lines, news, outs, fs

    # the steady state error: e = G (rho + rho0), rho over the states' range M + e
    e = np.zeros(n)
    for _ in range(8):
        _, news, _, _ = emit(later_state, later_out, M + e)
        rho = np.array([v.err for v in news])
        _, news0, _, _ = emit(first_state, first_out, M + e)
        rho0 = np.array([v.err for v in news0])
        e_new = gsum(rho + rho0)
        if np.all(e_new <= e):
            break
        e = np.maximum(e, e_new) * (1 + 1e-6)
    else:
        raise RuntimeError("--fixed estimator: the error bound does not settle")
    box = M + e
    lines, news, outs, fs = emit(later_state, later_out, box)
    lines0, news0, outs0, _ = emit(first_state, first_out, box)
    err = []
    for i, (v, v0) in enumerate(zip(outs, outs0, strict=True)):
        if later_out[i] in (Y1, Y3):
            err.append(0.0)
            continue
        # the local error over the range, plus the state's error through C
        e_i = (v.err if v is not None else 0.0) + float(np.abs(Cm[i]) @ e)
        e_i = max(e_i, v0.err if v0 is not None else 0.0)
        err.append(e_i * (1 + _COEF_MARGIN) + _COEF_MARGIN * (v.m if v is not None else 0.0))
    src = _fixed_source(tr_, lines, news, outs, lines0, news0, outs0, act, fs, q_max, u_max,
                        f_in, uses_u, later_out, first_out)  # fmt: skip
    formats = {"q1": f_in[0], "q3": f_in[1], **({"u_prev": f_in[2]} if uses_u else {})}
    formats |= {f"E{i}": f for i, f in zip(act, fs, strict=True)}
    return FixedEstimator(src, tuple(err), tuple(float(v) for v in e), q_max, u_max, formats)


def replace_fx(v, **kw):
    """:class:`Fx` ``v`` with the fields ``kw`` replaced."""
    return replace(v, **kw)


def _fixed_source(tr_, lines, news, outs, lines0, news0, outs0, act, fs, q_max, u_max, f_in,
                  uses_u, later_out, first_out) -> str:  # fmt: skip
    """The C of :func:`fixed_estimator` from its emitted samples."""
    d = tr_.estimator.describe()
    what = ", ".join(f"{k}={v}" for k, v in d.items() if k != "kind")

    def body(lns, nws, ots, out_exprs, ind):
        text = [f"{ind}{ln}" for ln in lns]
        text += [f"{ind}hsmc_est_X[{j}] = {v.c};" for j, v in enumerate(nws)]
        for i, (v, e) in enumerate(zip(ots, out_exprs, strict=True)):
            if e in (Y1, Y3):
                val = "q[0]" if e == Y1 else "q[1]"
            elif v is None:
                val = literal(float(e), "float")
            else:
                val = f"hsmc_flt({v.c}, {v.f})"
            text.append(f"{ind}y[{i}] = (hsmc_real){val};")
        return text

    n = len(act)
    checks = [f"hsmc_est_in(q[0], 0x{float_bits(q_max[0]):08X}UL)",
              f"hsmc_est_in(q[1], 0x{float_bits(q_max[1]):08X}UL)"]  # fmt: skip
    if uses_u:
        checks.append(f"hsmc_est_in(u_prev, 0x{float_bits(u_max):08X}UL)")
    loads = [f"            const int32_t s{i} = hsmc_est_X[{j}];" for j, i in enumerate(act)]
    voids = "            " + " ".join(f"(void)s{i};" for i in act)
    out = [
        f"/* the {d['kind']} estimator{f' ({what})' if what else ''} at h = {tr_.h!r} s in",
        " * --fixed: traced from hsmc.sim.estimators.estimate (hsmc.codegen.estimators_c), the",
        " * simulator's equations and coefficients printed in 32-bit fixed point by the law's",
        " * emitter (hsmc.codegen.fixed); states E"
        + ", E".join(f"{i} in Q{f}" for i, f in zip(act, fs, strict=True))
        + ". Outside |q1| <= "
        + f"{q_max[0]:.9g}, |q3| <= {q_max[1]:.9g}"
        + (f", |u_prev| <= {u_max:.9g}" if uses_u else "")
        + " (or NaN) the outputs are NaN",
        " * and the estimator starts again at the next sample. */",
        "#include <stdint.h>",
        *helpers(None),
        "/* |x| <= bound (false for NaN), on the IEEE bits */",
        "static int hsmc_est_in(float x, uint32_t bound_bits)",
        "{",
        "    union { float f; uint32_t u; } v;",
        "    v.f = x;",
        "    return (v.u & 0x7FFFFFFFUL) <= bound_bits;",
        "}",
        f"static int32_t hsmc_est_X[{n}];",
        "static unsigned char hsmc_est_started = 0;",
        "static void hsmc_estimate(const float q[2], float u_prev, hsmc_real y[4])",
        "{",
        "    (void)u_prev;",
        f"    if (!({' && '.join(checks)})) {{",
        "        hsmc_est_started = 0;",
        "        y[0] = y[1] = y[2] = y[3] = (hsmc_real)NAN;",
        "        return;",
        "    }",
        "    {",
        f"        const int32_t v_q1 = hsmc_fx(q[0], {f_in[0]});",
        f"        const int32_t v_q3 = hsmc_fx(q[1], {f_in[1]});",
        *([f"        const int32_t v_u_prev = hsmc_fx(u_prev, {f_in[2]});"] if uses_u else []),
        "        (void)v_q1; (void)v_q3;" + (" (void)v_u_prev;" if uses_u else ""),
        "        if (!hsmc_est_started) {",
        "            hsmc_est_started = 1;",
        *body(lines0, news0, outs0, first_out, "            "),
        "            return;",
        "        }",
        "        {",
        *loads,
        voids,
        *body(lines, news, outs, later_out, "            "),
        "        }",
        "    }",
        "}",
    ]
    # the law's translation unit defines hsmc_mulhi in assembly too: under the sketch's
    # link-time optimization both top-level asm blocks meet, so this one has its own name
    text = "\n".join(out).replace("hsmc_mulhi", "hsmc_est_mulhi")
    decl = "int32_t hsmc_est_mulhi(int32_t a, int32_t b);"  # the assembly's, unmangled in C++
    text = text.replace(decl, '#ifdef __cplusplus\nextern "C"\n#endif\n' + decl)
    return text + "\n"
