"""Optimisation algorithms: the paper's GA (docs/model.md §5) as a pymoo Algorithm, gradient
methods with exact sensitivities (docs/model.md §7), others by name."""

from peelshape.algorithms.gradient import GradientDescent
from peelshape.algorithms.hybrid import Hybrid
from peelshape.algorithms.paper_ga import PaperGA
from peelshape.algorithms.registry import make_algorithm

__all__ = ["PaperGA", "GradientDescent", "Hybrid", "make_algorithm"]
