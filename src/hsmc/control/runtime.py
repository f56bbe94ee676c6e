"""Deprecated alias of :mod:`hsmc.runtime` (moved there in hsmc 0.3; this alias goes in 0.4).

Nothing in hsmc imports it: it exists for users' code only (see docs/architecture.md).
"""

import sys
import warnings

from .. import runtime as _moved

warnings.warn(
    "hsmc.control.runtime moved to hsmc.runtime; this alias will be removed in hsmc 0.4",
    DeprecationWarning,
    stacklevel=2,
)
sys.modules[__name__] = _moved
