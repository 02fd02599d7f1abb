"""pymoo problems: the weighted peel cost, the three-objective form, the eq. (22) check."""

from peelshape.problems.check import GACheckProblem

__all__ = ["GACheckProblem"]
