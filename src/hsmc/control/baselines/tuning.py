"""Deprecated alias of :mod:`hsmc.tune.baselines` (moved there in hsmc 0.3; this alias goes in 0.4).

Nothing in hsmc imports it: it exists for users' code only (see docs/architecture.md).
"""

import sys
import warnings

from ...tune import baselines as _moved

warnings.warn(
    "hsmc.control.baselines.tuning moved to hsmc.tune.baselines; "
    "this alias will be removed in hsmc 0.4",
    DeprecationWarning,
    stacklevel=2,
)
sys.modules[__name__] = _moved
