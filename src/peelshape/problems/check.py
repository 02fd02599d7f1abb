"""The GA check problem of the paper's eq. (22) (docs/model.md §5 "GA check").

``Psi(x) = (1 - cos(2x) / 2)(x² + 1)`` on ``x in [-15, 15]``: one curve of one node, no
curvature or volume constraint; the minimum is ``Psi(0) = 0.5``. Many local minima near
``x = k pi`` make it a test of the paper's GA (docs/validation.md §3: relative error of the best
cost below 1e-6 after ten generations for about 95 % of seeds).
"""

from __future__ import annotations

import numpy as np
from pymoo.core.problem import Problem

from peelshape.geometry import CurveSpec, GenomeSpace

__all__ = ["CHECK_X_BOUND", "CHECK_OPTIMUM", "check_cost", "GACheckProblem"]

#: The box of eq. (22): x in [-CHECK_X_BOUND, CHECK_X_BOUND].
CHECK_X_BOUND = 15.0

#: The global minimum Psi(0) of eq. (22).
CHECK_OPTIMUM = 0.5


def check_cost(x):
    """Eq. (22): ``Psi(x) = (1 - cos(2x) / 2)(x² + 1)``.

    Parameters
    ----------
    x : array_like

    Returns
    -------
    ndarray, shape of ``x``
    """
    x = np.asarray(x, dtype=float)
    return (1.0 - 0.5 * np.cos(2.0 * x)) * (x * x + 1.0)


class GACheckProblem(Problem):
    """Eq. (22) as a pymoo problem: ``n_var = 1``, ``n_obj = 1``, no constraints.

    Attributes
    ----------
    genome_space : GenomeSpace
        One curve (``x``) of one node, box [-15, 15], no curvature or volume bound; read by
        the paper operators.
    """

    def __init__(self):
        super().__init__(n_var=1, n_obj=1, n_ieq_constr=0, xl=-CHECK_X_BOUND, xu=CHECK_X_BOUND)
        self.genome_space = GenomeSpace(
            curves=(CurveSpec(-CHECK_X_BOUND, CHECK_X_BOUND, None, "x"),), n_nodes=1
        )

    def __repr__(self):
        return "GACheckProblem(eq. (22), x in [-15, 15], minimum 0.5 at x = 0)"

    def _evaluate(self, X, out, *args, **kwargs):
        # X: (m, 1) -> F: (m, 1)
        out["F"] = check_cost(X[:, :1])
