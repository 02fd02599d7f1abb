"""The hybrid: a global search, then a gradient polish of its best designs."""

from __future__ import annotations

import time

import numpy as np
from pymoo.core.algorithm import Algorithm
from pymoo.core.population import Population
from pymoo.core.termination import NoTermination
from pymoo.termination.max_gen import MaximumGenerationTermination
from pymoo.util.display.single import SingleObjectiveOutput
from pymoo.util.optimum import filter_optimum

from peelshape.algorithms.gradient import GradientDescent, StartDesigns
from peelshape.algorithms.options import check_number
from peelshape.algorithms.repairs import repair_counts

__all__ = ["Hybrid"]


class Hybrid(Algorithm):
    """A global search (``explore``, a configured pymoo algorithm that keeps the geometry
    itself) for ``explore_generations`` generations, then :class:`GradientDescent` from its
    ``n_polish`` best distinct feasible designs (one start each, run together).

    Both stages are attributes of this algorithm and pickle with it, so a checkpointed run
    resumes exactly in either stage. One generation of this algorithm is one generation of the
    stage that runs. The registry's ``hybrid`` builds the exploration by name.

    Parameters
    ----------
    explore : pymoo.core.algorithm.Algorithm
        The exploration (not set up; its termination is set here).
    explore_generations : int
        Its generations after the initial population.
    n_polish : int
        Starts of the polish.
    polish_options : dict
        Options of the polish (:class:`GradientDescent`, without ``starts``).
    explore_name : str
        The exploration's registry name (for the repr).
    """

    problem_repairs = False

    def __init__(self, explore, explore_generations=100, n_polish=3, polish_options=None,
                 explore_name=None, output=None, **kwargs):
        if not isinstance(explore, Algorithm):
            raise ValueError(f"explore must be a pymoo algorithm, got {type(explore).__name__}")
        self.explore = explore_name or type(explore).__name__
        self.explore_generations = check_number("explore_generations", explore_generations,
                                                low=0, integer=True)
        self.n_polish = check_number("n_polish", n_polish, low=1, integer=True)
        self.polish_options = dict(polish_options or {})
        if "starts" in self.polish_options:
            raise ValueError("the hybrid's polish starts from the exploration's designs: no "
                             "starts option")
        GradientDescent(**self.polish_options)       # checks the options
        kwargs.setdefault("termination", NoTermination())   # it ends with its polish
        super().__init__(output=SingleObjectiveOutput() if output is None else output,
                         **kwargs)
        self.stage = "explore"
        self.inner = explore
        self.polish = None

    def __repr__(self):
        return (f"Hybrid(explore={self.explore!r}, explore_generations="
                f"{self.explore_generations}, n_polish={self.n_polish}, "
                f"polish={self.polish_options.get('method', 'sqp')!r})")

    def _setup(self, problem, **kwargs):
        if getattr(problem, "repair", False):
            raise ValueError("the hybrid needs a problem with repair=False")
        self.inner.setup(problem, termination=MaximumGenerationTermination(
            int(self.explore_generations) + 1), seed=self.seed)
        self.evaluator.n_eval = 0

    def next(self):
        if self.start_time is None:
            self.start_time = time.time()
        if self.stage == "explore":
            self.inner.next()
            self.off, self.pop = self.inner.off, self.inner.pop
            if not self.inner.has_next():
                self._start_polish()
        else:
            self.polish.next()
            self.off, self.pop = self.polish.off, self.polish.pop
            if not self.polish.has_next():
                self.termination.terminate()
        self.evaluator.n_eval = self.inner.evaluator.n_eval + (
            0 if self.polish is None else self.polish.evaluator.n_eval)
        # pymoo's count: the termination sees this generation's number, then it moves on
        self.n_iter = 1 if self.n_iter is None else self.n_iter
        self.is_initialized = True
        self._set_optimum()
        self.termination.update(self)
        if self.termination.has_terminated():
            self._finalize()
        self.n_iter += 1

    def _start_polish(self):
        pool = self.inner.pop if self.inner.opt is None else Population.merge(self.inner.opt,
                                                                               self.inner.pop)
        X = np.asarray(pool.get("X"), dtype=float)
        F = np.asarray(pool.get("F"), dtype=float)[:, 0]
        CV = np.asarray(pool.get("CV"), dtype=float).reshape(-1)
        starts, picked = [], []
        for i in np.argsort(F):
            if CV[i] > 0 or not np.isfinite(F[i]):
                continue
            if any(np.array_equal(X[i], s) for s in starts):
                continue
            starts.append(X[i])
            picked.append(i)
            if len(starts) == self.n_polish:
                break
        if not starts:
            raise RuntimeError("the exploration found no feasible design to polish")
        names = [f"explored design {k + 1} (Psi {F[i]:.4f})" for k, i in enumerate(picked)]
        self.polish = GradientDescent(starts=StartDesigns(np.array(starts), names),
                                      **self.polish_options)
        self.polish.setup(self.problem, seed=self.seed)
        self.stage = "polish"

    def _set_optimum(self):
        pool = self.pop if self.opt is None else Population.merge(self.opt, self.pop)
        self.opt = filter_optimum(pool, least_infeasible=True)

    def _finalize(self):
        if self.polish is not None:
            self.polish._finalize()

    def repair_counts(self, off, totals):
        if self.stage == "explore" or self.polish is None:
            return repair_counts(self.inner, off, totals)
        return 0, 0, totals

    @property
    def n_gradient_evaluations(self):
        return 0 if self.polish is None else self.polish.n_gradient_evaluations

    def kkt_report(self):
        return [] if self.polish is None else self.polish.kkt_report()
