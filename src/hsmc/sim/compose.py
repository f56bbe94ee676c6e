"""The closed-loop kernels composed over four pieces: the template of :mod:`.closed_loop`
bound to a system's affine form, a law, its internal-state update and a disturbance, plain
or compiled (from the on-disk cache of :mod:`.kernel_cache` when it can be).
"""

from __future__ import annotations

from functools import lru_cache
from types import SimpleNamespace

from ..jit import numba as load_numba
from . import kernel_cache
from .kernel import ENTRIES, NJIT_OPTIONS, PIECE_OPTIONS, PIECES, kernel_affine


def template_instance():
    """A fresh instance of :mod:`hsmc.sim.closed_loop` (not the one in ``sys.modules``), its
    four pieces still unbound."""
    import importlib.util

    spec = importlib.util.find_spec("hsmc.sim.closed_loop")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def over_loop(loop) -> SimpleNamespace:
    """The template's plain ``_cases`` and ``no_record`` over ``loop`` (the ahead-of-time
    library's, :func:`hsmc.sim.kernel_cache.load_loop`, which runs without the GIL): a batch's
    cases one at a time without numba (:func:`hsmc.sim.batch.one_at_a_time`)."""
    mod = template_instance()
    mod.loop = loop
    return SimpleNamespace(_cases=mod._cases, no_record=mod.no_record, jit=False, module=mod)


def _namespace(mod, jit) -> SimpleNamespace:
    names = (*PIECES, *ENTRIES)
    return SimpleNamespace(**{n: getattr(mod, n) for n in names}, jit=jit, module=mod)


@lru_cache(maxsize=64)
def build_lanes(affine, law, advance, disturbance) -> SimpleNamespace:
    """:func:`build`'s compiled kernels from the module of this law alone (the lanes kernel,
    ``run_batch_lanes``, vectorizes across cases over one law: :func:`build`'s module of
    every built-in law chooses the law at run time, which keeps the lanes scalar)."""
    mod = kernel_cache.load(kernel_affine(affine), law, advance, disturbance, lanes=True)
    return build(affine, law, advance, disturbance) if mod is None else _namespace(mod, True)


@lru_cache(maxsize=64)
def build(affine, law, advance, disturbance, jit: bool = True) -> SimpleNamespace:
    """Compose the closed-loop kernels of :mod:`hsmc.sim.closed_loop` over four pieces.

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

    Returns
    -------
    SimpleNamespace
        The template's functions (``loop``, ``run_batch``, ``_cases``, ``rk4``,
        ``control``...), ``jit`` and ``module``. Compiled, they come from the on-disk
        cache of :mod:`hsmc.sim.kernel_cache` when the four pieces are importable functions
        (every built-in law and disturbance), else they are compiled for this process. A
        built-in law's compiled kernels are the module of every built-in law on this
        system and disturbance (one compilation for all): they take the gains with the
        law's mark (:func:`hsmc.sim.kernel_cache.kernel_gains`); its lanes kernel is
        :func:`build_lanes`'s.
    """
    affine = kernel_affine(affine)
    if jit:
        mod = kernel_cache.load(affine, law, advance, disturbance)
        if mod is not None:
            return _namespace(mod, True)
    mod = template_instance()
    if not jit:
        mod.affine, mod.law, mod.own_advance, mod.disturbance = affine, law, advance, disturbance
        mod.advance = mod.advance_one
        return _namespace(mod, False)
    numba = load_numba()

    # numba resolves a function's globals when it compiles it: bind jitted pieces first
    def njit(fn, **kw):
        return numba.njit(fn, **{**NJIT_OPTIONS, **kw})

    mod.affine, mod.law, mod.own_advance, mod.disturbance = (
        numba.njit(f, **PIECE_OPTIONS) for f in (affine, law, advance, disturbance)
    )
    mod.advance = numba.njit(mod.advance_one, **PIECE_OPTIONS)
    mod.prange = numba.prange
    for name in PIECES:
        setattr(mod, name, numba.njit(getattr(mod, name), **PIECE_OPTIONS))
    for name in ENTRIES[:-1]:
        setattr(mod, name, njit(getattr(mod, name)))
    mod.run_batch = njit(mod.run_batch, parallel=True)
    return _namespace(mod, True)
