"""The ``hsmc`` command line. Each command group lives in its own module of this package.

The modules import only typer, rich and the CLI's own helpers at the top: what a command
computes with is imported inside it, so ``hsmc --help`` loads neither numba nor sympy.
"""

from __future__ import annotations

from . import app as _app_page  # noqa: F401  (registers commands)
from . import benchmark as _benchmark  # noqa: F401  (registers commands)
from . import codegen as _codegen  # noqa: F401  (registers commands)
from . import design as _design  # noqa: F401  (registers commands)
from . import rate_sweep as _rate_sweep  # noqa: F401  (registers commands)
from . import reproduce as _reproduce  # noqa: F401  (registers commands)
from . import roa as _roa  # noqa: F401  (registers commands)
from . import simulate as _simulate  # noqa: F401  (registers commands)
from . import tune as _tune  # noqa: F401  (registers commands)
from . import warmup as _warmup  # noqa: F401  (registers commands)
from ._app import app

__all__ = ["app"]


def main():  # pragma: no cover
    app()
