"""Human output of the commands: numbers, intervals, ranges and counts as a reader wants them
(``--json`` prints the raw values instead)."""

from __future__ import annotations

import math

#: The labels of ``roa`` / ``sweep`` summary rows, with their units (``{state}``: the state
#: coordinates' own units, shown per entry).
ROW_LABELS = {
    "n": "cases",
    "seed": "seed",
    "box": "sampled box",
    "grid": "grid (points)",
    "fixed": "fixed coordinates",
    "counts": "outcomes [cases]",
    "t_final": "t_final [s]",
    "dt": "dt [s]",
    "control_period": "control period [s]",
    "singular_tol": "singular tolerance [relative]",
    "param": "parameters",
    "paper_x0_cells": "the paper's x(0) on the map",
}


def num(v, digits: int | str = 4) -> str:
    """A number for a report: ``digits`` significant digits, or a format spec (``".3f"``);
    ``-`` for None (a metric a run did not reach, a non-finite number read back from JSON),
    never a TypeError; anything else as text."""
    if v is None:
        return "-"
    if isinstance(v, bool) or not isinstance(v, int | float):
        return str(v)
    if isinstance(v, float) and not math.isfinite(v):
        return str(v)
    return format(v, digits if isinstance(digits, str) else f".{digits}g")


def interval(value, lo, hi, digits: int = 3) -> str:
    """``"0.304 [0.297, 0.317]"``: a value and its interval, fixed ``digits`` decimals."""
    if value is None or lo is None or hi is None:
        return "-"
    return f"{value:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def _unit(name: str, units) -> str:
    u = (units or {}).get(name, "")
    return f" {u}" if u else ""


def spans(d: dict, units=None) -> str:
    """``{"x1": [-0.5, 0.5]}`` -> ``"x1 -0.5 to 0.5 rad"``; a third entry is a count."""
    parts = []
    for name, v in d.items():
        lo, hi, *n = v
        text = f"{name} {num(lo)} to {num(hi)}{_unit(name, units)}"
        parts.append(text + (f" ({int(n[0])})" if n else ""))
    return ", ".join(parts) or "-"


def values(d: dict, units=None) -> str:
    """``{"x2": 0.0}`` -> ``"x2 0 rad/s"``; ``{}`` -> ``"-"``."""
    return ", ".join(f"{k} {num(v)}{_unit(k, units)}" for k, v in d.items()) or "-"


def counts(d: dict) -> str:
    """Outcome counts, the largest first: ``"converged 12, diverged 3"``."""
    return ", ".join(f"{k} {v}" for k, v in sorted(d.items(), key=lambda kv: -kv[1])) or "-"


def summary_rows(summary: dict, units=None) -> list[tuple[str, str]]:
    """``(label [unit], value)`` rows of a ``roa`` / ``sweep`` summary: the converged fraction
    with its Wilson interval in one row, ranges and counts as text, units in the labels."""
    skip = {"system", "controller", "switch", "by_axis", "wilson", "wilson95", "level"}
    rows = []
    for k, v in summary.items():
        if k in skip or v is None:
            continue
        label = ROW_LABELS.get(k, k.replace("_", " "))
        if k == "converged_fraction":
            level = summary.get("level", 0.95)
            wilson = summary.get("wilson", summary.get("wilson95"))
            if wilson is not None:
                lo, hi = wilson
                rows.append((f"converged fraction [{level:.0%} Wilson]", interval(v, lo, hi)))
            else:
                rows.append(("converged fraction", f"{v:.3f}"))
            continue
        if k in ("box", "grid"):
            text = spans(v, units)
        elif k == "fixed":
            text = values(v, units)
        elif k == "counts":
            text = counts(v)
        elif k == "param":
            text = values(v) if v else "nominal"
        elif k == "paper_x0_cells":
            text = "; ".join(f"{lab}: {c['status']}" for lab, c in v.items()) or "-"
        elif isinstance(v, dict):
            text = values(v)
        elif isinstance(v, (list, tuple)):
            text = ", ".join(num(x) for x in v) or "-"
        else:
            text = num(v)
        rows.append((label, text))
    return rows
