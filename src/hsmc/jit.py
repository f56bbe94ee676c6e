"""Functions the kernels compile, marked without importing numba.

Importing numba costs about a quarter of a second, more than a whole ``hsmc simulate`` run
from the ahead-of-time compiled kernel (:mod:`hsmc.sim.kernel_cache`). So the plain-Python
helpers of the laws and kernels are marked here, and handed to numba
(``numba.extending.register_jitable`` / ``overload``) only when something is compiled:
every compiling path gets numba from :func:`numba`, which registers what was marked.

>>> from hsmc.jit import register_jitable
>>> @register_jitable
... def twice(x):
...     return 2.0 * x
"""

from __future__ import annotations

#: numba's options for every helper and overload: a division is IEEE's (a zero divisor
#: gives inf or NaN, as in the kernels that call it) instead of raising ZeroDivisionError,
#: and the function is always inlined (numba's LLVM inliner leaves many small helpers
#: calls): a call, or a check and exit, in a loop over lanes keeps it from vectorizing.
#: No C-callable wrapper (numba makes one for every function by default, for use as a
#: first-class function value, which hsmc never does): generating and compiling those
#: wrappers was about a tenth of a kernel's first compilation.
JITABLE_OPTIONS = {"error_model": "numpy", "forceinline": True, "no_cfunc_wrapper": True}

# ("jitable", fn, None, options) or ("overload", target, impl, options), in marking order
_PENDING: list = []
_REGISTERED = False


def _register(kind, target, impl, options) -> None:
    from numba.extending import overload as nb_overload
    from numba.extending import register_jitable as nb_register_jitable

    if kind == "jitable":
        nb_register_jitable(**{**JITABLE_OPTIONS, **options})(target)
    else:
        nb_overload(target, **{"jit_options": JITABLE_OPTIONS, **options})(impl)


def register_jitable(fn=None, **options):
    """Mark ``fn`` as compilable inside numba kernels (``numba.extending.register_jitable``
    once numba is loaded through :func:`numba`); returns ``fn`` itself. Compiled with
    :data:`JITABLE_OPTIONS`; ``@register_jitable(**options)`` adds or overrides numba's
    options."""
    if fn is None:
        return lambda f: register_jitable(f, **options)
    if _REGISTERED:
        _register("jitable", fn, None, options)
    else:
        _PENDING.append(("jitable", fn, None, options))
    return fn


def overload(target, **options):
    """Decorator: ``impl`` is numba's implementation of the plain function ``target``
    (``numba.extending.overload``, with its ``options``, registered once numba is loaded
    through :func:`numba`)."""

    def mark(impl):
        if _REGISTERED:
            _register("overload", target, impl, options)
        else:
            _PENDING.append(("overload", target, impl, options))
        return impl

    return mark


def numba():
    """The ``numba`` module, with every function marked so far registered with it. Call this,
    not ``import numba``, before compiling anything that calls hsmc's helpers."""
    global _REGISTERED
    import numba as nb

    if not _REGISTERED:
        _REGISTERED = True
        for entry in _PENDING:
            _register(*entry)
        _PENDING.clear()
    return nb
