"""Analysis over many runs: regions of attraction, parameter sweeps, Dask scale-out.

- :mod:`.roa`: labelled maps over two initial-state coordinates, random sampling of a box.
- :mod:`.sweep`: grids and Monte-Carlo draws over plant mismatch, gains, poles, switching,
  disturbance, initial state; cut into chunks.
- :mod:`.distributed`: chunks on a Dask cluster, streamed into a resumable Zarr store.
- :mod:`.stats`: Wilson intervals of converged fractions.
"""

from .roa import roa_grid, roa_sample
from .stats import wilson_interval

__all__ = ["roa_grid", "roa_sample", "wilson_interval"]
