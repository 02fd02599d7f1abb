"""Optimisation algorithms: the paper's GA (SPEC §5) as a pymoo Algorithm."""

from peelshape.algorithms.paper_ga import PaperGA

__all__ = ["PaperGA"]
