"""Portable C99 for a controller: one header, one source, nothing beyond ``math.h``/``float.h``.

The expressions are printed from the same symbolic objects the Python path evaluates: the
system's affine form (``MechanicalSystem.affine_exprs``), the law traced by
:mod:`hsmc.codegen.trace`, and the internal-state update traced from the law's ``advance``.
Before printing they are made cheap for a chip without a floating-point unit
(:mod:`hsmc.codegen.exprs`): the model's parameters and the gains are folded into numbers, the
affine form is written over one reciprocal of the mass-matrix determinant (``g2/g1`` then
needs no division at all), sin and cos of each angle come from one ``hsmc_sincos`` call
(sum-angle identities for ``sin(x1 + x3)`` and the like), and one ``sympy.cse`` shares the
subexpressions of the law, its guards and the affine form.

Generated interface (``hsmc_controller.h``)::

    typedef double hsmc_real;              /* float with --float */
    typedef struct { hsmc_real x5, x6, zeta, s, S, u; } hsmc_state;
    void hsmc_init(hsmc_state *st, const hsmc_real y[4]);
    int  hsmc_eval(const hsmc_real y[4], hsmc_real x5, hsmc_real x6, hsmc_real out[4]);
    int  hsmc_step(hsmc_state *st, const hsmc_real y[4], hsmc_real h, hsmc_real *u);

``y`` is the measured plant state ``(x1, x2, x3, x4)`` [rad, rad/s, rad, rad/s] as offsets
from the equilibrium, ``h`` the time [s] until the next call. Return codes: ``HSMC_OK`` 0,
``HSMC_SINGULAR_G1`` 1, ``HSMC_SINGULAR_DEN`` 2, ``HSMC_BAD_STEP`` 3 (h not within
``[HSMC_H_MIN, HSMC_H_MAX]``), ``HSMC_BAD_INPUT`` 4 (a non-finite entry of y, x5, x6),
``HSMC_OUT_OF_RANGE`` 5 (``|y[i]| > HSMC_Y_MAX[i]``), ``HSMC_NONFINITE`` 6 (the law's u or
zeta, or the advanced internal state, is not finite). On any non-OK code u = 0 and the
internal state is left as it was.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import sympy as sp

from ..control.switching import SAT, SGN
from . import chelpers as ch
from . import guards
from . import header as hd
from . import trace as tr
from .chelpers import SIGN_ULPS, SINCOS_OFFSET, SINCOS_TABLE
from .cprint import count_ops, fewer_products, literal, printer
from .exprs import exact, fold, magnitude, magnitude_bound, over_det, trig_symbols
from .header import CODES, H_RANGE, HEADER, SOURCE

__all__ = [
    "CODES",
    "GeneratedC",
    "H_RANGE",
    "HEADER",
    "PRECISIONS",
    "SIGN_ULPS",
    "SINCOS_OFFSET",
    "SINCOS_TABLE",
    "SOURCE",
    "Y_MAX_DEFAULT",
    "count_ops",
    "generate",
]


PRECISIONS = ("double", "float", "fixed")
#: Default input range ``|y[i]|``: one turn of each angle, 50 rad/s of each rate.
Y_MAX_DEFAULT = (2 * math.pi, 50.0, 2 * math.pi, 50.0)


@dataclass
class GeneratedC:
    """The generated files (name -> text) and what they were made from.

    ``counts``: floating-point operations of one ``hsmc_step`` on its longest path
    (``add``, ``mul``, ``div``, ``sincos``, other ``calls``), from the printed expressions.
    """

    files: dict
    precision: str
    rate_hz: float
    system: str
    controller: str
    gains: dict
    params: dict
    switch: str
    counts: dict = field(default_factory=dict)
    u_max: float = math.inf
    y_max: tuple = Y_MAX_DEFAULT
    #: with ``--fixed``: the derived error bounds (:class:`hsmc.codegen.fixed.FixedBounds`)
    fixed_bounds: object = None


def generate(
    controller,
    rate_hz: float = 1000.0,
    precision: str = "double",
    *,
    u_max: float | None = None,
    y_max=None,
    zeta_max: float | None = None,
    input_err=None,
    sincos_order: int | None = None,
) -> GeneratedC:
    """C99 header and source of ``controller`` (its model's nominal parameters, its gains).

    Parameters
    ----------
    controller : hsmc.control.Controller
    rate_hz : float
        The controller rate [Hz]; ``hsmc_step`` accepts steps ``h`` within
        ``H_RANGE`` times ``1 / rate_hz``.
    precision : {"double", "float"}
        ``hsmc_real``; with ``double`` the header refuses to compile (``#error``) where
        ``double`` has fewer than 53 bits of mantissa (avr-gcc: 24).
    u_max : float, optional
        Actuator limit [input unit]: the C clamps ``|u| <= u_max`` (the law's own limit,
        where it has one, applies too: the smaller wins).
    y_max : sequence of 4 floats, optional
        Accepted ``|y[i]|`` (default ``Y_MAX_DEFAULT``); beyond it ``HSMC_OUT_OF_RANGE``.
    zeta_max : float, optional
        ``"fixed"`` only: the range of zeta [x1's unit/s^2] (default
        ``hsmc.codegen.fixed.ZETA_MAX``); a larger ``|zeta|`` returns ``HSMC_FIXED_RANGE``.
    input_err : 4 floats, optional
        ``"fixed"`` only: a bound on the error of the y the law is given (the board's
        ``--fixed`` estimator's, :meth:`hsmc.codegen.estimators_c.FixedEstimator.
        law_input_err`), carried into the stated bounds: they are then against the exact
        law at the exact estimator's outputs.
    sincos_order : {1, 2}, optional
        ``"fixed"`` only: sin and cos between the table's 2^-9 rad steps to first order (two
        products an angle, remainder 4.8e-7) or second (five, 1.6e-10): the cheaper law or
        the tighter bound (docs/hardware.md, "Fixed point"). Default: 2 for a law that
        divides by a cosine (the Furuta model's 1 / cos x1 amplifies the remainder), else 1.
    """
    if precision not in PRECISIONS:
        raise ValueError(f"unknown precision {precision!r}; accepted: {PRECISIONS}")
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ValueError(f"rate must be a positive finite number of Hz, got {rate_hz}")
    if u_max is not None and not (math.isfinite(u_max) and u_max > 0):
        raise ValueError(f"u_max must be a positive finite number, got {u_max}")
    if zeta_max is not None and precision != "fixed":
        raise ValueError(f"zeta_max is a --fixed option; precision is {precision!r}")
    if sincos_order not in (None, 1, 2):
        raise ValueError(f"sincos_order must be 1 or 2, got {sincos_order!r}")
    if sincos_order is not None and precision != "fixed":
        raise ValueError(f"sincos_order is a --fixed option; precision is {precision!r}")
    if input_err is not None:
        if precision != "fixed":
            raise ValueError(f"input_err is a --fixed option; precision is {precision!r}")
        input_err = tuple(float(v) for v in input_err)
        if len(input_err) != 4 or not all(math.isfinite(v) and v >= 0 for v in input_err):
            raise ValueError(f"input_err must be 4 finite numbers >= 0, got {input_err}")
    if precision == "fixed":
        from .fixed import ZETA_MAX

        zeta_max = ZETA_MAX if zeta_max is None else float(zeta_max)
        if not (math.isfinite(zeta_max) and zeta_max > 0):
            raise ValueError(f"zeta_max must be a positive finite number, got {zeta_max}")
    y_max_given = y_max is not None
    y_max = Y_MAX_DEFAULT if y_max is None else tuple(float(v) for v in y_max)
    if len(y_max) != 4 or not all(math.isfinite(v) and v > 0 for v in y_max):
        raise ValueError(f"y_max must be 4 positive finite numbers, got {y_max}")
    model, spec = controller.model, controller.spec
    # --fixed: float interface (hsmc_real), the law in 32-bit fixed point (codegen/fixed.py)
    fixed = precision == "fixed"
    precision = "float" if fixed else precision
    angle_limit = SINCOS_OFFSET * 2 * math.pi / SINCOS_TABLE
    if max(y_max[0], y_max[2]) > angle_limit:
        raise ValueError(f"y_max of x1, x3 must be at most {angle_limit:.0f}, got {y_max}")
    law = tr.trace_law(controller)
    p = printer(precision)
    lit = lambda v: literal(v, precision)  # noqa: E731
    fabs = "fabsf" if precision == "float" else "fabs"
    gv = controller.gains_vector
    kind = int(gv[tr.SWITCH_KIND])
    limit = min(law.u_max, math.inf if u_max is None else float(u_max))

    # --- the expressions: f and g over one determinant, f eliminated exactly ---------------
    X = tr.XS[:4]
    values = {s: float(v) for s, v in zip(model.param_symbols, model.p, strict=True)}
    consts = {law.gain_symbols[k]: float(v) for k, v in controller.gains.items()}
    consts |= {
        tr.EPS: float(gv[tr.SWITCH_EPS]),
        tr.TOL: float(gv[tr.SINGULAR_TOL]),
        tr.G1_REF_SYM: float(gv[tr.G1_REF]),
    }
    nums, det = over_det([sp.sympify(e) for e in model.affine_exprs], X)
    trig, pairs, sums = trig_symbols([*nums, *([det] if det is not None else [])], X)
    nums = trig[:4]
    det = trig[4] if det is not None else None
    D = sp.Symbol("det", real=True)
    dead_band = kind == SGN and precision == "float" and not fixed
    if fixed and (kind not in (SGN, SAT) or not law.den_check):
        raise ValueError(
            "--fixed supports the sgn and sat switches with the stop singular policy "
            f"(got switch {controller.switch}); use --float"
        )
    g1, g2, alpha = law.guards[0]
    lim = law.limits[0] if law.limits else (law.u, law.zeta, tr.G1)
    Z = sp.Symbol("zeta_law", real=True)  # u uses zeta by name: one division, not two
    traced = [exact(sp.sympify(e)) for e in (law.s, law.S, law.zeta, law.u.xreplace({law.zeta: Z}))]
    traced += [exact(sp.sympify(e)) for e in (sp.sympify(alpha) * g2 / g1 + 1, g1, lim[2])]
    # each switching call becomes a symbol sw_i, computed from its argument (below)
    sw_args = []
    for e in traced:
        for a in sorted(e.atoms(tr.hsmc_switch), key=sp.srepr):
            if a.args[0] not in sw_args:
                sw_args.append(a.args[0])
    sw_syms = [sp.Symbol(f"sw{i}", real=True) for i in range(len(sw_args))]
    sw_repl = {tr.hsmc_switch(a): sym for a, sym in zip(sw_args, sw_syms, strict=True)}
    traced = [e.xreplace(sw_repl) for e in traced]
    s_, S_, zeta_, u_, den_, g1_, g1_lim = traced
    if det is not None:
        gs = {tr.G1: nums[2] / D, tr.G2: nums[3] / D}

        def eliminate(E, merge):
            """E (linear in f1, f2) with f = N / det: the det of f cancelled exactly."""
            E0 = E.xreplace({tr.F1: 0, tr.F2: 0}).xreplace(gs)
            b = [sp.diff(E, F).xreplace(gs) for F in (tr.F1, tr.F2)]
            k = [sp.cancel(bi / D) for bi in b]
            if all(D not in ki.free_symbols for ki in k):
                C = sum(ki * Ni for ki, Ni in zip(k, nums[:2], strict=True))
            else:
                C = sp.cancel(
                    sp.together(
                        sum(bi * Ni for bi, Ni in zip(b, nums[:2], strict=True)) / D
                    ).xreplace({D: det})
                )
            # one fraction: zeta's two parts share the divisor alpha g2/g1 + 1
            return sp.cancel(sp.together(E0 + C)) if merge else E0 + C

        zeta_e = eliminate(zeta_, True)
        den_e = den_.xreplace(gs)
        # zeta over the very divisor the guard tests, so both share it
        P, Q = sp.fraction(zeta_e)
        ratio = sp.cancel(den_e / Q)
        varying = set(tr.XS) | {D} | set(sw_syms) | set(sums)
        varying |= {v for pr in pairs.values() for v in pr}
        cosines = {c for _, c in pairs.values()}
        if not ratio.free_symbols & varying:
            zeta_e = sp.Mul(sp.expand(P * ratio), sp.Pow(den_e, -1))
        elif fixed and ratio.free_symbols & varying <= cosines:
            # --fixed (the Furuta model): zeta over the guard's divisor too, the rest over a
            # cosine the accepted range keeps away from 0 (one reciprocal, shared by cse)
            zeta_e = sp.Mul(sp.expand(P * ratio), sp.Pow(den_e, -1))
        u_e = eliminate(u_, False)
        # |g1| >= tol |g1(0)| with g1 = N_g1 / det, as |N_g1| >= tol |g1(0)| |det|: no division
        guard_e = sp.Abs(nums[2]) - consts[tr.TOL] * abs(consts[tr.G1_REF_SYM]) * sp.Abs(D)
        ng1 = sp.sympify(nums[2].xreplace(values))
        if ng1.is_Number:  # |g1| >= tol |g1(0)| is |det| <= |N_g1| / (tol |g1(0)|)
            det_max = abs(float(ng1)) / (consts[tr.TOL] * abs(consts[tr.G1_REF_SYM]))
            guard_e = None
        g1_lim_e = g1_lim.xreplace(gs)
    else:
        fg = dict(zip((tr.F1, tr.F2, tr.G1, tr.G2), nums, strict=True))
        zeta_e = zeta_.xreplace(fg)
        u_e = u_.xreplace(fg)
        den_e = den_.xreplace(fg)
        guard_e = sp.Abs(g1_.xreplace(fg)) - consts[tr.TOL] * abs(consts[tr.G1_REF_SYM])
        det_max = None
        g1_lim_e = g1_lim.xreplace(fg)
    exprs = [s_, S_, sp.Integer(0) if guard_e is None else guard_e, den_e, u_e, zeta_e]
    sw_trig, sw_pairs, sw_sums = trig_symbols([sp.sympify(a) for a in sw_args], X)
    if sw_pairs or sw_sums:
        raise RuntimeError(f"law {spec.name} switches on a trigonometric expression")
    exprs += [sp.expand(a) for a in sw_trig]
    exprs = [fold(e.xreplace(values).xreplace(consts), precision) for e in exprs]
    if det is not None:
        exprs.append(fold(det.xreplace(values), precision))
    g1_lim_e = fold(g1_lim_e.xreplace(values).xreplace(consts), precision)
    det_value = exprs.pop() if det is not None else None
    sw_exprs = exprs[6:]
    exprs = exprs[:6]
    # float sgn: the products c_j x_j of each switching argument as named terms, so its
    # magnitude sum |c_j x_j| reuses them (additions only)
    terms, sw_plain = {}, list(sw_exprs)
    if dead_band:
        for i, arg in enumerate(sw_exprs):
            parts = []
            for j, t in enumerate(sp.Add.make_args(arg)):
                c, m = t.as_coeff_Mul()
                if c.is_Number and abs(c) != 1:
                    q = sp.Symbol(f"q{i}_{j}", real=True)
                    terms[q] = t
                    parts.append(q)
                else:
                    parts.append(t)
            new = sp.Add(*parts)
            exprs = [e.xreplace({arg: new}) for e in exprs]
            sw_exprs[i] = new
    x5, x6, zeta_sym, h = sp.symbols("x5 x6 zeta h", real=True)
    advanced = list(spec.advance(x5, x6, zeta_sym, h))
    keys = ["s", "S", "guard_g1", "den", "u", "zeta"]
    if dead_band:  # S expanded: its terms give its magnitude, shared with the switch
        exprs[1] = sp.expand(exprs[1])

    # --- cse over all of it: the affine form's, the law's and the guards' shared terms -----
    lines = []
    if pairs:
        lines.append("    hsmc_real " + ", ".join(f"{a}, {b}" for a, b in pairs.values()) + ";")
    for angle, (s_sym, c_sym) in pairs.items():
        lines.append(f"    hsmc_sincos({angle}, &{s_sym}, &{c_sym});")
    for sym, value in sums.items():
        lines.append(f"    const hsmc_real {sym} = {p.doprint(value)}; /* sum-angle identity */")
    printed = []
    uses_det = det is not None and (
        guard_e is None or any(D in e.free_symbols for e in exprs + sw_exprs)
    )
    if uses_det:
        dsubs, (dred,) = sp.cse(
            [det_value], symbols=sp.numbered_symbols("d"), optimizations="basic"
        )
        printed += [*dsubs, (D, dred)]
    subs, red = sp.cse(sw_exprs + exprs, symbols=sp.numbered_symbols("t"), optimizations="basic")
    sw_red, red = red[: len(sw_args)], red[len(sw_args) :]
    out = dict(zip(keys, red, strict=True))
    # each sw_i right after the terms its argument needs, before the terms that use it
    sure = []
    subs = [(lhs, fewer_products(rhs)) for lhs, rhs in subs]
    stmts = [(lhs, p.doprint(rhs), rhs.free_symbols) for lhs, rhs in subs]
    for sym, arg, arg_raw, plain in zip(sw_syms, sw_red, sw_exprs, sw_plain, strict=True):
        if dead_band:
            mag = magnitude(arg_raw)
            bound = magnitude_bound(magnitude(plain), y_max)
            sure.append(bound)
            sure_text = lit(SIGN_ULPS * 2.0**-23 * bound)
            text = f"HSMC_SWITCH({p.doprint(arg)}, {p.doprint(mag)}, {sure_text})"
        else:
            text = f"hsmc_switch({p.doprint(arg)})"
        stmts.append((sym, text, arg.free_symbols))
    stmts.append((Z, p.doprint(out["zeta"]), out["zeta"].free_symbols))
    printed_stmts = []
    done = set(tr.XS) | {D} | {v for pr in pairs.values() for v in pr} | set(sums) | set(terms)
    pending = list(stmts)
    while pending:
        for j, (lhs, text, deps) in enumerate(pending):
            if deps <= done | set():
                printed_stmts.append((lhs, text))
                done.add(lhs)
                pending.pop(j)
                break
        else:
            raise RuntimeError(f"cannot order the generated statements: {pending}")
    printed = [(lhs, fewer_products(rhs)) for lhs, rhs in printed] + list(terms.items())
    out = {k: fewer_products(v) for k, v in out.items()}
    lines += [f"    const hsmc_real {lhs} = {p.doprint(rhs)};" for lhs, rhs in printed]
    lines += [f"    const hsmc_real {lhs} = {text};" for lhs, text in printed_stmts]
    counts = count_ops(
        [rhs for _, rhs in printed] + [rhs for _, rhs in subs] + list(sw_red) + list(out.values())
    )
    extra = count_ops(list(sums.values()) + list(terms.values()))
    counts = {k: v + extra[k] for k, v in counts.items()}
    counts["sincos"] = len(pairs)
    counts["switch"] = len(sw_args)
    body_text = "\n".join(lines)
    fx_prog = fx_bounds = None
    if fixed:
        from . import fixed as fxp

        # a law that divides by cos of an angle (the Furuta pendulum's g1 and zeta): the
        # fixed law accepts that angle only where the cosine is at least COS_DIVISOR_MIN
        divided = [p.base for e in [*printed, *subs] for p in e[1].atoms(sp.Pow) if p.exp < 0]
        divided += [p.base for e in out.values() for p in e.atoms(sp.Pow) if p.exp < 0]
        lim = fxp.cos_divisor_angle()
        if sincos_order is None:
            cos_divisor = any(c in divided for _, c in pairs.values())
            sincos_order = 2 if cos_divisor else 1
        for angle, (_, c_sym) in pairs.items():
            i = tr.XS.index(angle)
            if c_sym not in divided or y_max[i] <= lim:
                continue
            if y_max_given:
                raise ValueError(
                    f"--fixed: the law divides by cos {angle}; y_max of {angle} must be at "
                    f"most {lim:.4f} rad (cos >= {fxp.COS_DIVISOR_MIN}), got {y_max[i]}"
                )
            y_max = tuple(lim if j == i else v for j, v in enumerate(y_max))
        defs = dict(printed) | dict(subs) | {Z: out["zeta"]}
        args = dict(
            box=dict(zip(tr.XS, [*y_max, y_max[0], y_max[1]], strict=True)),
            pairs=pairs,
            sums=sums,
            defs=defs,
            switches=list(zip(sw_syms, sw_red, strict=True)),
            out=out,
            zeta_sym=Z,
            g1_guard=(D, det_max) if guard_e is None else (out["guard_g1"], None),
            den_guard=consts[tr.TOL],
            advance=[fold(e, precision) for e in advanced],
            h_box=(H_RANGE[0] / rate_hz, H_RANGE[1] / rate_hz),
            q_max=zeta_max,
            input_err=input_err,
            sincos_order=sincos_order,
            u_clamp=limit if math.isfinite(limit) else None,
            nominal_h=1.0 / rate_hz,
            sat_eps=consts[tr.EPS] if kind == SAT else None,
            windup=(g1_lim_e, limit)
            if law.anti_windup and law.limits and math.isfinite(limit)
            else None,
        )
        if pairs:
            fxp.table_size(max(y_max[0], y_max[2]))  # refused before any work if too large
        fx_prog = fxp.program(**args)
        fx_bounds = fxp.bounds(fx_prog, [fxp.program(**args, **k) for k in fxp.BOUND_RUNS])
        counts = fx_prog["counts"]

    title = f"{spec.title} for {model.name}"
    stamp = (
        f"/* Generated by hsmc codegen: {title}, switch {controller.switch}, "
        + ("fixed-point law (32-bit), float interface" if fixed else f"{precision} precision")
        + ".\n * Do not edit: regenerate with `hsmc codegen`. */"
    )
    period = 1.0 / rate_hz
    header = hd.header(
        stamp,
        precision,
        system=model.name,
        controller=spec.name,
        rate_hz=rate_hz,
        y_max=y_max,
        limit=limit,
        fixed_bounds=fx_bounds if fixed else None,
        zeta_max=zeta_max,
    )
    # constants kept as a record of what was folded in
    folded = [f" *   {s.name} = {lit(v)} (model parameter)" for s, v in values.items()]
    folded += [f" *   gain_{k} = {lit(float(v))}" for k, v in controller.gains.items()]
    folded += [
        f" *   switch eps = {lit(float(gv[tr.SWITCH_EPS]))}, singular tol = "
        f"{lit(float(gv[tr.SINGULAR_TOL]))}, g1(0) = {lit(float(gv[tr.G1_REF]))}"
    ]
    zero = lit(0.0)
    if fixed:
        sincos = fxp.helpers(max(y_max[0], y_max[2]) if pairs else None, fx_prog["recip"])
        sincos += fx_prog["tables"] + ([""] if fx_prog["tables"] else [])
    else:
        sincos = ch.sincos(precision) if pairs else []
    den_fn = [] if law.den_check else ch.den_helper(lit(law.singular_band))
    # no float divisor test, no hsmc_lt (unused-function)
    le, bits, fin = guards.comparisons(precision, with_lt=law.den_check and not fixed)
    ymax = (
        [bits(v) for v in y_max]
        if precision == "float"
        else [f"HSMC_Y_MAX_{i + 1}" for i in range(4)]
    )
    if guard_e is None:
        guard = [f"    if (!hsmc_le(det, {bits(det_max)})) return HSMC_SINGULAR_G1;"]
    else:
        guard = [f"    if (!({p.doprint(out['guard_g1'])} >= {zero})) return HSMC_SINGULAR_G1;"]
    if law.den_check:
        guard.append(
            f"    if (hsmc_lt({p.doprint(out['den'])}, {bits(consts[tr.TOL])})) "
            "return HSMC_SINGULAR_DEN;"
        )
    u_lines = [
        f"    hsmc_real u = {p.doprint(out['u'])};",
        "    hsmc_real zeta = zeta_law;",
    ]
    if math.isfinite(limit):
        aw = law.anti_windup and law.limits
        u_lines += [
            f"    if ({fabs}(u) > HSMC_U_MAX) {{",
            f"        const hsmc_real us = u > {zero} ? HSMC_U_MAX : -HSMC_U_MAX;",
            (
                f"        zeta = zeta + ({p.doprint(g1_lim_e)}) * (us - u); /* anti-windup */"
                if aw
                else "        /* no anti-windup: zeta as the law gave it */"
            ),
            "        u = us;",
            "    }",
        ]
    law_float = [
        "static int hsmc_law(const hsmc_real y[4], hsmc_real x5, hsmc_real x6, hsmc_real out[4])",
        "{",
        *[f"    const hsmc_real x{i + 1} = y[{i}];" for i in range(4)],
        body_text,
        f"    out[2] = {p.doprint(out['s'])};",
        f"    out[3] = {p.doprint(out['S'])};",
        *guard,
        "    {",
        *["    " + ln for ln in u_lines],
        "        out[0] = u;",
        "        out[1] = zeta;",
        "    }",
        "    (void)x1; (void)x2; (void)x3; (void)x4; (void)x5; (void)x6;",
    ]
    law_fixed, update = [], []
    if fixed:
        clamp = []
        if math.isfinite(limit) and not fx_prog["clamped"]:  # else clamped in fixed point
            clamp = [
                "    if (fabsf(out[0]) > HSMC_U_MAX)",
                "        out[0] = out[0] > 0.0F ? HSMC_U_MAX : -HSMC_U_MAX;",
            ]
        law_fixed = [
            "/* fx: zeta, x5, x6 in fixed point, for the update */",
            "static int hsmc_law(const hsmc_real y[4], hsmc_real x5, hsmc_real x6,",
            "                    hsmc_real out[4], int32_t fx[3])",
            "{",
            *["    " + ln for ln in fx_prog["law"]],
            *clamp,
        ]
        update = [
            "    {",
            *["        " + ln for ln in fx_prog["update"]],
            "    }",
        ]
    else:
        n5, n6 = (p.doprint(fold(sp.horner(a, h), precision)) for a in advanced)
        update = [
            "    {",
            "        const hsmc_real x5 = st->x5, x6 = st->x6, zeta = out[1];",
            f"        const hsmc_real n5 = {n5};",
            f"        const hsmc_real n6 = {n6};",
            f"        if (!(hsmc_le(n5, {fin}) && hsmc_le(n6, {fin}))) return HSMC_NONFINITE;",
            "        st->x5 = n5; st->x6 = n6;",
            "    }",
        ]
    fx_arg = ", fx" if fixed else ""
    source_lines = [
        stamp,
        "#include <math.h>",
        "#include <float.h>",
        *(["#include <stdint.h>"] if precision == "float" else []),
        f'#include "{HEADER}"',
        "",
        "/* folded into the expressions below (nominal model, gains):",
        *folded,
        " */",
        "",
        *(
            [f"static const hsmc_real HSMC_SWITCH_EPS = {lit(float(gv[tr.SWITCH_EPS]))};"]
            if kind != SGN and not fixed  # --fixed: 1/eps folded into the sat's product
            else []
        ),
        *([] if fixed else [*ch.switch_body(kind, precision), ""]),
        *den_fn,
        *le,
        *sincos,
        "/* the law at (y, x5, x6): out = (u, zeta, s, S); the caller has checked the inputs */",
        *(law_fixed if fixed else law_float),
        # --fixed: out[0], out[1] are converted from integers (or HSMC_U_MAX): finite
        *(
            []
            if fixed
            else [
                f"    if (!(hsmc_le(out[0], {fin}) && hsmc_le(out[1], {fin}))) "
                "return HSMC_NONFINITE;"
            ]
        ),
        "    return HSMC_OK;",
        "}",
        "",
        *guards.check_function(ymax, fin),
        "",
        "int hsmc_eval(const hsmc_real y[4], hsmc_real x5, hsmc_real x6, hsmc_real out[4])",
        "{",
        *(["    int32_t fx[3];"] if fixed else []),
        "    int code = hsmc_check(y, x5, x6);",
        f"    if (code == HSMC_OK) code = hsmc_law(y, x5, x6, out{fx_arg});",
        f"    if (code != HSMC_OK) {{ out[0] = {zero}; out[1] = {zero}; }}",
        "    if (code == HSMC_BAD_INPUT || code == HSMC_OUT_OF_RANGE) {",
        f"        out[2] = {zero}; out[3] = {zero};",
        "    }",
        "    return code;",
        "}",
        "",
        "void hsmc_init(hsmc_state *st, const hsmc_real y[4])",
        "{",
        "    st->x5 = y[0];",
        "    st->x6 = y[1];",
        *[f"    st->{n} = {zero};" for n in ("zeta", "s", "S", "u")],
        "}",
        "",
        "int hsmc_step(hsmc_state *st, const hsmc_real y[4], hsmc_real h, hsmc_real *u)",
        "{",
        "    hsmc_real out[4];",
        *(["    int32_t fx[3];"] if fixed else []),
        "    int code;",
        f"    *u = {zero};",
        f"    if (!hsmc_in(h, {bits(H_RANGE[0] * period)}, {bits(H_RANGE[1] * period)})) "
        "return HSMC_BAD_STEP;",
        "    code = hsmc_check(y, st->x5, st->x6);",
        f"    if (code == HSMC_OK) code = hsmc_law(y, st->x5, st->x6, out{fx_arg});",
        "    if (code != HSMC_OK) return code;",
        *update,
        "    st->u = out[0]; st->zeta = out[1]; st->s = out[2]; st->S = out[3];",
        "    *u = out[0];",
        "    return HSMC_OK;",
        "}",
        "",
    ]
    source = "\n".join(source_lines)
    return GeneratedC(
        {HEADER: header, SOURCE: source},
        "fixed" if fixed else precision,
        float(rate_hz),
        model.name,
        spec.name,
        dict(controller.gains),
        dict(model.params),
        str(controller.switch),
        counts=counts,
        u_max=limit,
        y_max=y_max,
        fixed_bounds=fx_bounds,
    )
