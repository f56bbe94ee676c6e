"""Validators of the numbers a user gives hsmc, shared by every way of giving them.

The command line (``--param NAME=VALUE``), a gains file (``--gains FILE``) and a result
rerun (``simulate --from``) all pass their gains and parameters through :func:`param_value`,
so the same value is refused the same way wherever it comes from; every seed (``--seed``, a
board file's ``seed``, the API's ``seed=``) passes through :func:`seed_value`. Imports
nothing of hsmc.
"""

from __future__ import annotations

import math

#: Largest magnitude of a gain or parameter: beyond it the law's products overflow double
#: precision within a step and a run ends in NaN instead of a verdict.
MAX_PARAM = 1e15


def param_value(value, what: str) -> float:
    """``value`` (a JSON / Python number, or its text) as a float, or ValueError naming
    ``what`` and what is accepted: a finite number of magnitude at most :data:`MAX_PARAM`.
    A bool is not a number here."""
    if isinstance(value, bool) or not isinstance(value, int | float | str):
        raise ValueError(f"{what}: {value!r} is not a number")
    if isinstance(value, int) and abs(value) > MAX_PARAM:
        v = math.inf  # never converted: a 400-digit integer overflows float()
    else:
        try:
            v = float(value)
        except (ValueError, OverflowError):
            raise ValueError(f"{what}: {value!r} is not a number") from None
        if not math.isfinite(v):
            raise ValueError(f"{what}: value must be finite, got {v}")
    if abs(v) > MAX_PARAM:
        raise ValueError(
            f"{what}: |value| above {MAX_PARAM:g} overflows the law's arithmetic in double "
            "precision; give a value in [-1e15, 1e15]"
        )
    return v


#: Seeds are integers in ``[0, SEED_END)``: what ``numpy.random.default_rng`` takes, and the
#: noise streams' two 32-bit words (``hsmc.sim.kernel.hash_words``).
SEED_END = 2**64


def seed_value(value, what: str = "seed") -> int:
    """``value`` as a seed (an ``int``), or ValueError naming ``what`` and what is accepted:
    an integer in ``[0, 2^64)`` (a NumPy integer too; not a bool, not a float)."""
    if isinstance(value, bool) or not hasattr(value, "__index__"):
        raise ValueError(f"{what} must be an integer in [0, 2^64), got {value!r}")
    v = value.__index__()
    if not 0 <= v < SEED_END:
        raise ValueError(f"{what} must be an integer in [0, 2^64), got {v}")
    return v
