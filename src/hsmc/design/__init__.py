"""Design tools: the paper's stability conditions, placement, singular sets, linear analysis."""

from .linear import Controllability, controllability, linearization, lqr_gain

__all__ = ["Controllability", "controllability", "linearization", "lqr_gain"]
