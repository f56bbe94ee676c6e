"""Searches over gains, by measured region or robustness: the step above the analysis.

- :mod:`.search`: CMA-ES over a law's gains under the paper's conditions (``hsmc tune``).
- :mod:`.remark4`: Remark 4 by measured region (the design of :func:`hsmc.design.remark4`
  run on the batch engine).
- :mod:`.baselines`: the baselines' common tuning procedure and the switched baseline's
  region estimate (:func:`.baselines.roa_level`).
"""

from .baselines import roa_level
from .remark4 import measure, plot_remark4
from .search import BOUNDS, DEFAULT_BOX, tune

__all__ = ["BOUNDS", "DEFAULT_BOX", "measure", "plot_remark4", "roa_level", "tune"]
