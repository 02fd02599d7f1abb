"""peelshape: shape optimisation of adhesive micro-strips.

A geometrically exact (Reissner) beam peeled off a substrate it adheres to by van der Waals
forces, and the strip shape that adheres strongest with the least strain, as pymoo problems.

The top level exposes the simulator only, so ``import peelshape`` stays light (numpy and
scipy); optimisation lives in :mod:`peelshape.problems`, :mod:`peelshape.operators`,
:mod:`peelshape.algorithms`, studies in :mod:`peelshape.studies`.
"""

from .simulate import (COLUMNS, Adhesion, Material, PeelResult, PeelSetup, PeelWarning,
                       Snapshot, Solver, Strip, simulate)

__all__ = ["simulate", "PeelSetup", "PeelResult", "PeelWarning", "Strip", "Material", "Adhesion",
           "Solver",
           "Snapshot", "COLUMNS"]
__version__ = "0.1.0"
