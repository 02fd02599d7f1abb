"""Thin pymoo wrappers around the kernels of :mod:`peelshape.operators.kernels`.

Each class finds the genome description, passes pymoo's ``random_state`` (a
``numpy.random.Generator``, handed to every ``_do`` by pymoo 0.6.2) to the kernel and adds the
kernel's counts to its attributes ``n_fallbacks`` / ``n_redraws`` (``n_repaired`` /
``n_shrunk`` for the repair), which a log can read after each generation.

The genome description comes from the ``space`` argument or, if that is None, from the
problem: its attribute ``genome_space`` (a :class:`~peelshape.geometry.GenomeSpace`) or
``design_space`` (a :class:`~peelshape.geometry.DesignSpace`); a problem with neither is taken
as ``n_var`` independent one-node curves with its ``xl``/``xu`` as box (no curvature, no
volume), see :func:`problem_genome_space`.
"""

from __future__ import annotations

import numpy as np
from pymoo.core.crossover import Crossover
from pymoo.core.mutation import Mutation
from pymoo.core.repair import Repair
from pymoo.core.sampling import Sampling

from peelshape.geometry import CurveSpec, GenomeSpace
from peelshape.operators.kernels import (
    DEFAULT_FILTER_HALF_WIDTH,
    DEFAULT_MAX_TRIES,
    as_genome_space,
    crossover_pairs,
    mutate_designs,
    repair_designs,
    sample_designs,
)

__all__ = [
    "problem_genome_space",
    "PaperSampling",
    "PaperCrossover",
    "PaperMutation",
    "DesignRepair",
]


def problem_genome_space(problem, space=None):
    """The :class:`GenomeSpace` the operators use for ``problem``.

    Parameters
    ----------
    problem : pymoo.core.problem.Problem
    space : GenomeSpace or DesignSpace or None
        Takes precedence when given.

    Returns
    -------
    GenomeSpace
    """
    if space is not None:
        return as_genome_space(space)
    for name in ("genome_space", "design_space"):
        found = getattr(problem, name, None)
        if found is not None:
            return as_genome_space(found)
    xl = np.broadcast_to(np.asarray(problem.xl, dtype=float), (problem.n_var,))
    xu = np.broadcast_to(np.asarray(problem.xu, dtype=float), (problem.n_var,))
    curves = tuple(
        CurveSpec(float(a), float(b), None, f"x{i}") for i, (a, b) in enumerate(zip(xl, xu))
    )
    return GenomeSpace(curves=curves, n_nodes=1)


def _generator(random_state):
    if not isinstance(random_state, np.random.Generator):
        raise TypeError(
            "the paper operators need pymoo's random_state (a numpy.random.Generator), got "
            f"{type(random_state).__name__}"
        )
    return random_state


class PaperSampling(Sampling):
    """A.1 random geometries (docs/model.md §5).

    See :func:`~peelshape.operators.kernels.sample_designs`.

    Parameters
    ----------
    space : GenomeSpace or DesignSpace or None
        None: taken from the problem (:func:`problem_genome_space`).
    filter_half_width : float
        Hat half-width as a fraction of the curve length.
    max_tries : int
        Draws per genome before the fallback.

    Attributes
    ----------
    n_fallbacks, n_redraws : int
        Accumulated over all calls.
    """

    def __init__(
        self, space=None, filter_half_width=DEFAULT_FILTER_HALF_WIDTH, max_tries=DEFAULT_MAX_TRIES
    ):
        super().__init__()
        self.space = space
        self.filter_half_width = filter_half_width
        self.max_tries = max_tries
        self.n_fallbacks = 0
        self.n_redraws = 0

    def _do(self, problem, n_samples, *args, random_state=None, **kwargs):
        res = sample_designs(
            problem_genome_space(problem, self.space),
            n_samples,
            _generator(random_state),
            filter_half_width=self.filter_half_width,
            max_tries=self.max_tries,
        )
        self.n_fallbacks += res.n_fallbacks
        self.n_redraws += res.n_redraws
        return res.X


class PaperCrossover(Crossover):
    """docs/model.md §5 A.2: 2 parents -> 2 children, always applied (``prob = 1``).

    See :func:`~peelshape.operators.kernels.crossover_pairs`. ``n_fallbacks`` counts pairs.
    """

    def __init__(self, space=None, mu_abs=0.05, mu_rel=0.25, max_tries=DEFAULT_MAX_TRIES, **kwargs):
        super().__init__(2, 2, prob=1.0, **kwargs)
        self.space = space
        self.mu_abs = mu_abs
        self.mu_rel = mu_rel
        self.max_tries = max_tries
        self.n_fallbacks = 0
        self.n_redraws = 0

    def _do(self, problem, X, *args, random_state=None, **kwargs):
        # X: (n_parents = 2, n_matings, n_var) -> (n_offsprings = 2, n_matings, n_var)
        res = crossover_pairs(
            problem_genome_space(problem, self.space),
            X[0],
            X[1],
            _generator(random_state),
            mu_abs=self.mu_abs,
            mu_rel=self.mu_rel,
            max_tries=self.max_tries,
        )
        self.n_fallbacks += res.n_fallbacks
        self.n_redraws += res.n_redraws
        return res.X


class PaperMutation(Mutation):
    """docs/model.md §5 A.3 linear multiplicative mutation, applied to every individual given.

    See :func:`~peelshape.operators.kernels.mutate_designs`.
    """

    def __init__(self, space=None, mu=0.01, max_tries=DEFAULT_MAX_TRIES, **kwargs):
        super().__init__(prob=1.0, **kwargs)
        self.space = space
        self.mu = mu
        self.max_tries = max_tries
        self.n_fallbacks = 0
        self.n_redraws = 0

    def _do(self, problem, X, *args, random_state=None, **kwargs):
        res = mutate_designs(
            problem_genome_space(problem, self.space),
            X,
            _generator(random_state),
            mu=self.mu,
            max_tries=self.max_tries,
        )
        self.n_fallbacks += res.n_fallbacks
        self.n_redraws += res.n_redraws
        return res.X


class DesignRepair(Repair):
    """Move any genome onto box, curvature and volume (for DE, PSO, ...).

    See :func:`~peelshape.operators.kernels.repair_designs`; deterministic.

    Attributes
    ----------
    n_repaired, n_shrunk : int
        Accumulated over all calls.
    """

    def __init__(self, space=None, max_sweeps=50):
        super().__init__()
        self.space = space
        self.max_sweeps = max_sweeps
        self.n_repaired = 0
        self.n_shrunk = 0

    def _do(self, problem, X, **kwargs):
        space = problem_genome_space(problem, self.space)
        res = repair_designs(space, X, max_sweeps=self.max_sweeps)
        self.n_repaired += res.n_repaired
        self.n_shrunk += res.n_shrunk
        return res.X
