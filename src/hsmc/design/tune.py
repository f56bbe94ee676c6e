"""Deprecated alias of :mod:`hsmc.tune.search` (moved there in hsmc 0.3; this alias goes in 0.4).

Nothing in hsmc imports it: it exists for users' code only (see docs/architecture.md).
"""

import sys
import warnings

from ..tune import search as _moved

warnings.warn(
    "hsmc.design.tune moved to hsmc.tune.search; this alias will be removed in hsmc 0.4",
    DeprecationWarning,
    stacklevel=2,
)
sys.modules[__name__] = _moved
