"""sin and cos for the kernels: polynomials a compiler can vectorize across cases.

libm's ``sin`` is a call the loop vectorizer cannot widen (without a vector math library it
is called once per lane), so the kernels evaluate the system's affine form with these
instead: Cody-Waite reduction by pi/2 in three parts (exact products for ``|x| < 1.6e6``),
then fdlibm's minimax polynomials of ``sin`` and ``cos`` on ``[-pi/4, pi/4]`` and a
selection by quadrant, all branch-free (selects, which keep every value exact). Within
1e-15 of libm for ``|x| <= 1e6`` (tests/sim/test_lanes.py); beyond that the reduction loses
accuracy (kernels see such arguments only from states already past ``diverge_bound``).
Plain Python on floats and on NumPy arrays, compiled by numba in the kernels: the plain and
compiled paths, the scalar loop and the vector kernel all use these same functions.
"""

from __future__ import annotations

import numpy as np

from ..jit import overload, register_jitable

_SMALL = 0.78
_TWO_OVER_PI = 6.36619772367581382433e-01
# pi/2 in three parts of 33 bits each (fdlibm's pio2_1, pio2_2, pio2_3)
_PIO2_1 = 1.57079632673412561417e00
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21
# fdlibm __kernel_sin and __kernel_cos minimax coefficients on [-pi/4, pi/4]
_S1, _S2, _S3 = -1.66666666666666324348e-01, 8.33333333332248946124e-03, -1.98412698298579493134e-04
_S4, _S5, _S6 = 2.75573137070700676789e-06, -2.50507602534068634195e-08, 1.58969099521155010221e-10
_C1, _C2, _C3 = 4.16666666666666019037e-02, -1.38888888888741095749e-03, 2.48015872894767294178e-05
_C4, _C5, _C6 = -2.75573143513906633035e-07, 2.08757232129817482790e-09, -1.13596475577881948265e-11


def _shortcut(x, p):
    """Whether ``|x| < 0.78``, where the reduction is exact (``n = 0``, ``r = x``, quadrant 0)
    and ``ksin``/``kcos`` may skip it and the quadrant selection: the same bits, fewer operations
    on a one-case loop's critical path. Only for a float ``x`` with ``p`` an array (one case
    at a time); in the lanes kernel (``p`` a tuple) it is False, as a branch there would keep
    the loops from staying branch-free and vectorizing."""
    return np.ndim(x) == 0 and abs(x) < _SMALL


@overload(_shortcut)
def _shortcut_jit(x, p):
    from numba import types

    if isinstance(x, types.Float) and isinstance(p, types.Array):
        return lambda x, p: abs(x) < _SMALL
    return lambda x, p: False


def fma(a, b, c):
    """``a b + c`` rounded once: in the kernels, the processor's fused multiply-add (one
    instruction where a multiply and an add were). Only compiled code calls it: plain
    Python has no exact fused multiply-add below 3.13, so the plain ``ksin``/``kcos`` run
    the compiled functions (:func:`_plain`)."""
    return a * b + c


@overload(fma)
def _fma_jit(a, b, c):
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def fused(typingctx, a, b, c):
        def codegen(context, builder, signature, args):
            return builder.fma(*args)

        return types.float64(types.float64, types.float64, types.float64), codegen

    return lambda a, b, c: fused(float(a), float(b), float(c))


@register_jitable
def _reduce(x):
    """``(r, q)``: ``x = n pi/2 + r`` with ``|r| <= pi/4`` and ``q = n mod 4`` (a float)."""
    n = np.floor(fma(x, _TWO_OVER_PI, 0.5))
    r = fma(-n, _PIO2_3, fma(-n, _PIO2_2, fma(-n, _PIO2_1, x)))
    return r, fma(-4.0, np.floor(0.25 * n), n)


@register_jitable
def _sin_poly(r, z):
    p = fma(z, fma(z, fma(z, fma(z, _S6, _S5), _S4), _S3), _S2)
    return fma(r * z, fma(z, p, _S1), r)


@register_jitable
def _cos_poly(z):
    p = fma(z, fma(z, fma(z, fma(z, fma(z, _C6, _C5), _C4), _C3), _C2), _C1)
    return fma(z * z, p, fma(-0.5, z, 1.0))


def ksin(x, p=None):
    """``sin(x)`` (see the module docstring), on a float or an array; ``p``: the affine
    form's parameters, which only choose whether the exact shortcut may be taken
    (:func:`_shortcut`). Plain Python runs the compiled function (:func:`_plain`)."""
    return _plain(False, x, p)


def kcos(x, p=None):
    """``cos(x)`` (see the module docstring), on a float or an array; ``p`` as in
    :func:`ksin`."""
    return _plain(True, x, p)


@overload(ksin)
def _ksin_jit(x, p=None):
    return lambda x, p=None: _sin(x, p)


@overload(kcos)
def _kcos_jit(x, p=None):
    return lambda x, p=None: _cos(x, p)


_COMPILED: dict = {}


def _plain(cosine, x, p):
    """``cos`` (``cosine``) or ``sin`` of a float or an array by the compiled functions:
    plain callers get the kernels' bits (fused multiply-adds included), compiled once per
    process (and cached on disk by numba)."""
    fn = _one if np.ndim(x) == 0 else _many
    jitted = _COMPILED.get(fn)
    if jitted is None:
        from ..jit import numba

        jitted = _COMPILED[fn] = numba().njit(cache=True, error_model="numpy")(fn)
    if fn is _one:
        return float(jitted(cosine, float(x), p if isinstance(p, np.ndarray) else None))
    return jitted(cosine, np.asarray(x, dtype=np.float64))


def _one(cosine, x, p):
    return _cos(x, p) if cosine else _sin(x, p)


def _many(cosine, x):
    out = np.empty(x.size)
    flat = x.ravel()
    for i in range(x.size):
        out[i] = _cos(flat[i], None) if cosine else _sin(flat[i], None)
    return out.reshape(x.shape)


@register_jitable
def _reduced(x, p):
    """``(small, r, q)``: the reduction of :func:`_reduce`, or ``x`` itself in quadrant 0
    where the shortcut applies (``small``, :func:`_shortcut`)."""
    small = _shortcut(x, p)
    if small:
        return small, x, 0.0
    r, q = _reduce(x)
    return small, r, q


@register_jitable
def _sin(x, p):
    small, r, q = _reduced(x, p)
    z = r * r
    s = _sin_poly(r, z)
    if small:
        return s  # quadrant 0
    c = _cos_poly(z)
    # quadrant q: s, c, -s, -c
    v = _pick(_odd(q), c, s)
    return _pick(q >= 2.0, -v, v)


@register_jitable
def _cos(x, p):
    small, r, q = _reduced(x, p)
    z = r * r
    c = _cos_poly(z)
    if small:
        return c  # quadrant 0
    s = _sin_poly(r, z)
    # quadrant q: c, -s, -c, s
    odd = _odd(q)
    v = _pick(odd, s, c)
    return _pick(odd != (q >= 2.0), -v, v)


@register_jitable
def _odd(q):
    return (q == 1.0) | (q == 3.0)


def _pick(cond, a, b):
    """``a`` where ``cond`` holds, else ``b``: a selection, so every value is exact and the
    sign of a zero kept (on floats and on arrays; compiled, a branch-free select)."""
    if np.ndim(cond) == 0:
        return a if cond else b
    return np.where(cond, a, b)


@overload(_pick)
def _pick_jit(cond, a, b):
    return lambda cond, a, b: a if cond else b


@register_jitable
def max2(a, b):
    """Python's ``max(a, b)``: ``b`` if ``b > a``, else ``a`` (so a NaN in ``b`` never wins),
    as a selection. numba lowers the builtin to a form that keeps a loop over lanes that
    stores its result from vectorizing."""
    return b if b > a else a


@register_jitable
def min2(a, b):
    """Python's ``min(a, b)`` (``b`` if ``b < a``, else ``a``), as :func:`max2`."""
    return b if b < a else a


#: The vector width [bits] the lanes kernel asks the compiler for (``wide_vectors``).
VECTOR_BITS = 512


def wide_vectors():
    """Inside a compiled function: let the loop vectorizer use ``VECTOR_BITS``-wide vectors
    there (8 doubles in a zmm register on AVX-512). LLVM prefers 256-bit vectors on Intel's
    AVX-512 processors unless a function asks otherwise (its ``prefer-vector-width``); on a
    processor with narrower registers the widest it has are used. Does nothing in plain
    Python."""


@overload(wide_vectors, inline="always")
def _wide_vectors_jit():
    from numba import types
    from numba.extending import intrinsic

    @intrinsic
    def prefer_width(typingctx):
        def codegen(context, builder, signature, args):
            # llvmlite knows no string attributes: add it to the set it prints as it is
            set.add(builder.function.attributes, f'"prefer-vector-width"="{VECTOR_BITS}"')
            return context.get_dummy_value()

        return types.none(), codegen

    return lambda: prefer_width()
