"""The paper's variation operators (docs/model.md §5, Appendix A) and a repair.

Kernels (plain functions on arrays with an explicit ``numpy.random.Generator``) live in
:mod:`.kernels`; the thin pymoo classes in :mod:`.pymoo_ops`.
"""

from peelshape.operators.kernels import (
    DEFAULT_FILTER_HALF_WIDTH,
    DEFAULT_MAX_TRIES,
    KERNELS,
    OperatorResult,
    RepairResult,
    crossover_pairs,
    mutate_designs,
    repair_designs,
    sample_designs,
)
from peelshape.operators.pymoo_ops import (
    DesignRepair,
    PaperCrossover,
    PaperMutation,
    PaperSampling,
    problem_genome_space,
)

__all__ = [
    "DEFAULT_FILTER_HALF_WIDTH",
    "DEFAULT_MAX_TRIES",
    "KERNELS",
    "OperatorResult",
    "RepairResult",
    "crossover_pairs",
    "mutate_designs",
    "repair_designs",
    "sample_designs",
    "DesignRepair",
    "PaperCrossover",
    "PaperMutation",
    "PaperSampling",
    "problem_genome_space",
]
