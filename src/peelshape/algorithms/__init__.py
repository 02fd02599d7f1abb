"""Optimisation algorithms: the paper's GA (docs/model.md §5) as a pymoo Algorithm, others by
name."""

from peelshape.algorithms.paper_ga import PaperGA
from peelshape.algorithms.registry import make_algorithm

__all__ = ["PaperGA", "make_algorithm"]
