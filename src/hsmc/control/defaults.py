"""Deprecated alias of :mod:`hsmc.design.defaults` (the default designs belong to the plant;
moved there in hsmc 0.3; this alias goes in 0.4). Nothing in hsmc imports it.
"""

import sys
import warnings

from ..design import defaults as _moved

warnings.warn(
    "hsmc.control.defaults moved to hsmc.design.defaults; this alias will be removed in hsmc 0.4",
    DeprecationWarning,
    stacklevel=2,
)
sys.modules[__name__] = _moved
