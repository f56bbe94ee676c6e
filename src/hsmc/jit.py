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

import sys

_PENDING: list = []  # ("jitable", fn, None) or ("overload", target, impl), in marking order
_REGISTERED = False


def _register(kind, target, impl) -> None:
    from numba.extending import overload as nb_overload
    from numba.extending import register_jitable as nb_register_jitable

    if kind == "jitable":
        nb_register_jitable(target)
    else:
        nb_overload(target)(impl)


def register_jitable(fn):
    """Mark ``fn`` as compilable inside numba kernels (``numba.extending.register_jitable``
    once numba is loaded through :func:`numba`); returns ``fn`` itself."""
    if _REGISTERED:
        _register("jitable", fn, None)
    else:
        _PENDING.append(("jitable", fn, None))
    return fn


def overload(target):
    """Decorator: ``impl`` is numba's implementation of the plain function ``target``
    (``numba.extending.overload``, registered once numba is loaded through :func:`numba`)."""

    def mark(impl):
        if _REGISTERED:
            _register("overload", target, impl)
        else:
            _PENDING.append(("overload", target, impl))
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


def loaded() -> bool:
    """Whether numba has been imported in this process (by hsmc or anything else)."""
    return "numba" in sys.modules
