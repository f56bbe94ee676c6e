"""The paper's experiments as data, its figures, the checks of its claims and the report.

>>> from hsmc import paper
>>> [e.key for e in paper.EXPERIMENTS]
['fig3-4', 'fig5-6', 'fig7-8', 'fig9', 'fig11-12', 'fig14-15', 'baselines']
>>> rep = paper.reproduce("results")          # doctest: +SKIP
"""

from .experiments import EXPERIMENTS, Experiment, Run, all_figures, get
from .reproduce import Reproduction, reproduce

__all__ = ["EXPERIMENTS", "Experiment", "Reproduction", "Run", "all_figures", "get", "reproduce"]
