"""CMA-ES as a pymoo Algorithm that checkpoints and resumes exactly.

pymoo's own ``CMAES`` keeps the state of the ``cma`` library in a Python generator, which it
drops when the algorithm is pickled, and ``cma`` draws its samples from numpy's global random
generator (reseeded from the seed). This class instead drives :class:`cma.CMAEvolutionStrategy`
by ask / tell and hands it, as its ``randn`` option, a sampler backed by the run's own
``numpy.random.Generator`` (pymoo's ``random_state``). Both are plain attributes of the
algorithm, so one pickle (dill) of the algorithm holds the whole state, the sampler and
``random_state`` stay one shared object, and a resumed run draws exactly the numbers of an
uninterrupted one.

One generation:

1. ``es.ask()`` gives ``lambda`` points in the normalised box ``z in [0, 1]^n_var``
   (``x = xl + z (xu - xl)``; no bounds inside ``cma``);
2. the problem evaluates them in repair mode (``repair=True``: it moves every point onto box,
   curvature and volume and records the evaluated design in ``out["X_eval"]``);
3. ``es.tell`` receives the *evaluated* (repaired) points with their cost (Lamarckian: the
   distribution follows the designs that were actually peeled; ``cma`` clips steps of points
   it did not generate itself). A failed peel or an infeasible design is told
   ``FAILED_COST + CV``.

Initial mean: the best of ``n_x0`` A.1 designs (:class:`~peelshape.operators.PaperSampling`,
evaluated as the first generation). ``restarts > 0`` gives IPOP restarts: when ``cma``'s own
stopping rules fire, a new strategy starts from the best design so far with twice the
population; with no restart left the run terminates.

Stray draws. Apart from ``randn``, cma 4.6 touches numpy's global generator only in
``Mh.sround`` (mirrored sampling; the draw never changes the result when, as here, the number
of mirrors is an integer). To keep even that reproducible, every ``ask`` / ``tell`` runs with the
global generator seeded from the run's Generator and restored afterwards.
"""

from __future__ import annotations

import contextlib

import numpy as np
from pymoo.core.algorithm import Algorithm
from pymoo.core.population import Population
from pymoo.util.display.single import SingleObjectiveOutput
from pymoo.util.optimum import filter_optimum

from peelshape.algorithms.options import check_number
from peelshape.operators.kernels import DEFAULT_FILTER_HALF_WIDTH, DEFAULT_MAX_TRIES
from peelshape.operators.pymoo_ops import PaperSampling

__all__ = ["GeneratorNormal", "CMAES"]

#: Told to ``cma`` for an evaluated point that is infeasible or whose peel failed (plus CV).
_PENALTY = 1e6


class GeneratorNormal:
    """``randn(*shape)`` for ``cma``'s option ``randn``, drawn from a numpy Generator.

    Parameters
    ----------
    rng : numpy.random.Generator
        The run's generator (shared with the algorithm; pickled with it).
    """

    def __init__(self, rng):
        self.rng = rng

    def __call__(self, *shape):
        return self.rng.standard_normal(shape)


@contextlib.contextmanager
def _global_numpy_seeded(rng):
    """Seed numpy's legacy global generator from ``rng`` inside the block; restore it after."""
    saved = np.random.get_state()
    np.random.seed(int(rng.integers(2**32)))
    try:
        yield
    finally:
        np.random.set_state(saved)


def require_repair(problem):
    """Raise ValueError unless a constrained peel problem repairs X before evaluating it."""
    if getattr(problem, "design_space", None) is not None and not getattr(problem, "repair",
                                                                           False):
        raise ValueError(
            "cmaes accepts no repair operator and its raw samples break the curvature "
            "constraints: build the problem with repair=True (e.g. WeightedPeelProblem(..., "
            "repair=True)); the evaluated designs are then recorded in out['X_eval']")


class CMAES(Algorithm):
    """CMA-ES (``cma`` ask / tell) with a resumable random state; see the module docstring.

    Parameters
    ----------
    sigma : float
        Initial step size in the normalised box ``[0, 1]^n_var`` (> 0).
    pop_size : int or None
        ``lambda``; None: ``cma``'s default ``4 + floor(3 ln n_var)``.
    restarts : int
        IPOP restarts (population doubled each time), >= 0.
    n_x0 : int
        A.1 designs evaluated to choose the initial mean (the best is taken), >= 1.
    filter_half_width, max_tries : float, int
        Options of the A.1 sampling (:class:`~peelshape.operators.PaperSampling`).
    cma_options : dict or None
        Further :class:`cma.CMAOptions` (``randn``, ``seed`` and the verbosity options are
        set here and may not be given).
    **kwargs
        Passed to :class:`pymoo.core.algorithm.Algorithm` (``termination``, ...).

    Attributes
    ----------
    es : cma.CMAEvolutionStrategy or None
        The current strategy (None before the initial population is evaluated).
    n_restarts_done : int
    """

    _RESERVED = ("randn", "seed", "verbose", "verb_log", "verb_disp", "verb_filenameprefix")

    #: It has no repair hook: the problem repairs every sample before evaluating it
    #: (:func:`require_repair`; the registry entry builds the problem so).
    problem_repairs = True

    def __init__(self, sigma=0.1, pop_size=None, restarts=0, n_x0=1,
                 filter_half_width=DEFAULT_FILTER_HALF_WIDTH, max_tries=DEFAULT_MAX_TRIES,
                 cma_options=None, output=None, **kwargs):
        self.sigma = check_number("sigma", sigma, low=0.0)
        if self.sigma <= 0:
            raise ValueError(f"sigma must be > 0, got {sigma!r}")
        self.pop_size = check_number("pop_size", pop_size, integer=True, low=2, allow_none=True)
        self.restarts = check_number("restarts", restarts, integer=True, low=0)
        self.n_x0 = check_number("n_x0", n_x0, integer=True, low=1)
        cma_options = dict(cma_options or {})
        bad = sorted(set(cma_options) & set(self._RESERVED))
        if bad:
            raise ValueError(f"cma_options may not set {bad}: they are fixed by peelshape")
        self.cma_options = cma_options
        self.sampling = PaperSampling(filter_half_width=filter_half_width, max_tries=max_tries)
        super().__init__(output=SingleObjectiveOutput() if output is None else output,
                         **kwargs)
        self.es = None
        self.n_restarts_done = 0
        self._lam = self.pop_size

    def __repr__(self):
        return (f"CMAES(sigma={self.sigma:g}, pop_size={self.pop_size}, restarts={self.restarts}"
                f", n_x0={self.n_x0})")

    # ---- pymoo hooks ---------------------------------------------------------------------

    def _setup(self, problem, **kwargs):
        if problem.n_obj != 1:
            raise ValueError(f"CMAES is single-objective, the problem has n_obj={problem.n_obj}")
        require_repair(problem)
        xl, xu = problem.bounds()
        self._xl = np.broadcast_to(np.asarray(xl, dtype=float), (problem.n_var,)).copy()
        self._xu = np.broadcast_to(np.asarray(xu, dtype=float), (problem.n_var,)).copy()
        self._randn = GeneratorNormal(self.random_state)

    def _to_box(self, Z):
        return self._xl + np.asarray(Z, dtype=float) * (self._xu - self._xl)

    def _to_unit(self, X):
        return (np.asarray(X, dtype=float) - self._xl) / (self._xu - self._xl)

    def _start(self, x):
        import cma

        opts = {"randn": self._randn, "seed": np.nan, "verbose": -9, "verb_log": 0,
                "verb_disp": 0, "verb_filenameprefix": "", "bounds": [None, None],
                **self.cma_options}
        if self._lam is not None:
            opts["popsize"] = int(self._lam)
        with _global_numpy_seeded(self.random_state):
            self.es = cma.CMAEvolutionStrategy(list(self._to_unit(x)), self.sigma, opts)
        self._lam = int(self.es.popsize)

    def _initialize_infill(self):
        return self.sampling.do(self.problem, self.n_x0, algorithm=self,
                                random_state=self.random_state)

    def _initialize_advance(self, infills=None, **kwargs):
        self.pop = infills
        self._start(_evaluated(self._best(infills))[0])

    def _infill(self):
        with _global_numpy_seeded(self.random_state):
            Z = np.asarray(self.es.ask(), dtype=float)
        return Population.new(X=self._to_box(Z))

    def _advance(self, infills=None, **kwargs):
        Z = self._to_unit(_evaluated(infills))
        with _global_numpy_seeded(self.random_state):
            self.es.tell(list(Z), list(_told_cost(infills)))
        self.pop = infills
        if self.es.stop():
            if self.n_restarts_done < self.restarts:
                self.n_restarts_done += 1
                self._lam *= 2
                self._start(_evaluated(self._best(Population.merge(self.opt, infills)))[0])
            else:
                self.termination.terminate()

    def _set_optimum(self):
        pool = self.pop if self.opt is None else Population.merge(self.opt, self.pop)
        self.opt = filter_optimum(pool, least_infeasible=True)

    def _best(self, pop):
        return pop[[int(np.argmin(_told_cost(pop)))]]


def _evaluated(pop):
    """The evaluated designs ``X_eval`` of a population (``X`` where the problem has none)."""
    X = pop.get("X")
    X_eval = pop.get("X_eval")
    if X_eval is None or np.shape(X_eval) != np.shape(X):
        return np.asarray(X, dtype=float)
    X_eval = np.asarray(X_eval, dtype=float)
    return np.where(np.isfinite(X_eval), X_eval, X)


def _told_cost(pop):
    """Cost told to ``cma``: F where feasible, else ``_PENALTY + CV``, shape (m,)."""
    F = np.asarray(pop.get("F"), dtype=float)[:, 0]
    CV = pop.get("CV")
    CV = np.zeros(len(F)) if CV is None else np.asarray(CV, dtype=float).reshape(-1)
    bad = (CV > 0) | ~np.isfinite(F)
    return np.where(bad, _PENALTY + np.where(np.isfinite(CV), CV, 0.0), F)
