"""pymoo problems: the weighted peel cost, the three-objective form, the eq. (22) check."""

from peelshape.problems.check import GACheckProblem
from peelshape.problems.peel import (
    PeelProblem,
    ThreeObjectivePeelProblem,
    WeightedPeelProblem,
    peel_design,
    reference_energies,
)

__all__ = [
    "GACheckProblem",
    "PeelProblem",
    "WeightedPeelProblem",
    "ThreeObjectivePeelProblem",
    "peel_design",
    "reference_energies",
]
