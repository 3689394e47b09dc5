"""Figures of jaxintent, built with matplotlib's object API.

Every function takes arrays or plain Python data and returns a
:class:`matplotlib.figure.Figure`; nothing here imports ``pyplot`` or selects a backend,
so importing it leaves a notebook's backend alone. Write a figure with :func:`save`.
"""

from jaxintent.plots._common import save
from jaxintent.plots._context import context_weights
from jaxintent.plots._early import early_intention, posterior_over_time
from jaxintent.plots._fusion import fusion_methods
from jaxintent.plots._gesture import gesture_primitives
from jaxintent.plots._report import (
    ECE_BINS,
    confusions,
    entropy_per_example,
    reliability_diagrams,
    risk_coverage,
    subsets,
)
from jaxintent.plots._stress import anticipation_tradeoff, gate_risk_coverage

__all__ = [
    "ECE_BINS", "anticipation_tradeoff", "confusions", "context_weights", "early_intention",
    "entropy_per_example", "fusion_methods", "gate_risk_coverage", "gesture_primitives",
    "posterior_over_time", "reliability_diagrams", "risk_coverage", "save", "subsets",
]
