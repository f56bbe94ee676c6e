"""Proportions over many runs: the converged fraction and its Wilson score interval."""

from __future__ import annotations


def wilson_interval(successes: int, n: int, level: float = 0.95) -> tuple[float, float]:
    """Wilson score interval of a binomial proportion (``scipy.stats.binomtest``).

    Parameters
    ----------
    successes : int
        Number of converged runs, ``0 <= successes <= n``.
    n : int
        Number of runs, > 0.
    level : float
        Confidence level in (0, 1).

    Returns
    -------
    (low, high) : tuple of float
    """
    from scipy.stats import binomtest

    if not (isinstance(n, int) and n > 0):
        raise ValueError(f"n must be a positive integer, got {n!r}")
    if not (isinstance(successes, int) and 0 <= successes <= n):
        raise ValueError(f"successes must be an integer in [0, {n}], got {successes!r}")
    if not 0 < level < 1:
        raise ValueError(f"level must be in (0, 1), got {level}")
    ci = binomtest(successes, n).proportion_ci(confidence_level=level, method="wilson")
    return float(ci.low), float(ci.high)
