"""The paper's genetic algorithm (paper Sect. 3, Appendix A; docs/model.md §5) as a pymoo
Algorithm.

One generation (docs/model.md §5 steps 1-8):

1. sort by cost: feasible individuals (CV = 0) by F, then infeasible / failed ones by CV;
2. remove the ``n_child + n_new + n_mut`` worst;
3. pair the ``n_child`` best at random, two children per pair (A.2);
4. mutate copies of the ``n_mut`` best (A.3), the originals stay;
5. add ``n_new`` random geometries (A.1);
6./7. evaluate the ``n_child + n_mut + n_new`` new genomes as one batch (one
   ``evaluator.eval`` call: pymoo's infill / advance cycle);
8. a mutation not better than its original gets the very large finite cost
   ``discard_cost``, so it sorts last among the feasible and leaves at the next step 2.

The survivors plus the new genomes make ``n_total`` again.

All random numbers come from ``self.random_state`` (pymoo 0.6.2 creates it in
``Algorithm.setup`` as ``numpy.random.default_rng(seed)``), in a fixed order: pairing
permutation, crossover, mutation, sampling. Same seed, same population.

Generation counting: pymoo's ``n_gen`` is 1 after the initial population, so "generation
10" of the paper (ten generation loops after the initial population) is ``n_gen = 11``;
the default termination is the paper's 400 generations, ``n_gen = 401``. The per-generation
log (``self.data["generation_log"]``, also ``result.data``) uses the paper's count.
"""

from __future__ import annotations

import numpy as np
from pymoo.core.algorithm import Algorithm
from pymoo.core.population import Population
from pymoo.termination.max_gen import MaximumGenerationTermination
from pymoo.util.display.single import SingleObjectiveOutput

from peelshape.operators.kernels import (
    DEFAULT_FILTER_HALF_WIDTH,
    DEFAULT_MAX_TRIES,
    crossover_pairs,
    mutate_designs,
    sample_designs,
)
from peelshape.operators.pymoo_ops import problem_genome_space

__all__ = ["PaperGA", "rank_order", "rank_keys"]

#: Paper Table 11: 400 generation loops after the initial population.
PAPER_GENERATIONS = 400


def rank_keys(F, CV):
    """Sort keys of docs/model.md §5 step 1: ``(group, value)`` per individual.

    Group 0: feasible (``CV <= 0``) with a finite cost, value F; group 1: infeasible or failed
    (``CV > 0``), value CV; group 2: anything else (NaN cost or CV), value 0.

    Parameters
    ----------
    F : array_like, shape (m,) or (m, 1)
    CV : array_like, shape (m,) or (m, 1)

    Returns
    -------
    group : ndarray of int, shape (m,)
    value : ndarray of float, shape (m,)
    """
    F = np.asarray(F, dtype=float).reshape(-1)
    CV = np.asarray(CV, dtype=float).reshape(-1)
    feasible = (CV <= 0.0) & np.isfinite(F)
    infeasible = ~feasible & (CV > 0.0) & np.isfinite(CV)
    group = np.where(feasible, 0, np.where(infeasible, 1, 2))
    value = np.where(feasible, F, np.where(infeasible, CV, 0.0))
    return group, value


def rank_order(F, CV):
    """Indices that sort individuals best first (stable: ties keep their order).

    Parameters
    ----------
    F, CV : array_like, shape (m,) or (m, 1)

    Returns
    -------
    ndarray of int, shape (m,)
    """
    group, value = rank_keys(F, CV)
    order = np.argsort(value, kind="stable")
    return order[np.argsort(group[order], kind="stable")]


def _sorted(pop):
    return pop[rank_order(pop.get("F"), pop.get("CV"))]


class PaperGAOutput(SingleObjectiveOutput):
    """pymoo's single-objective display (``verbose=True``), its ``f_avg`` taken over the
    population's feasible designs less the discarded mutants: their cost is ``discard_cost``
    (1e30) until step 2 drops them, and averaged in, the column read 1e28."""

    def update(self, algorithm):
        super().update(algorithm)
        f, feas = algorithm.pop.get("f", "feas")
        keep = np.asarray(feas, dtype=bool) & (np.asarray(f, dtype=float)
                                               < algorithm.discard_cost)
        self.f_avg.set(float(np.mean(f[keep])) if np.any(keep) else None)


class PaperGA(Algorithm):
    """The generation loop of docs/model.md §5 (single objective).

    Parameters
    ----------
    n_total, n_child, n_new, n_mut : int
        Population size, children per generation (``n_child / 2`` pairs), new random
        geometries, mutations (paper Table 11: 100, 20, 36, 4).
    mu_abs, mu_rel, mu : float
        Ranges of the crossover and mutation factors (Table 11: 0.05, 0.25, 0.01).
    filter_half_width : float
        A.1 hat half-width as a fraction of the length (see
        :data:`peelshape.operators.kernels.DEFAULT_FILTER_HALF_WIDTH`).
    max_tries : int
        Retry budget of every redraw loop.
    space : GenomeSpace or DesignSpace or None
        None: taken from the problem's ``genome_space`` / ``design_space``.
    sample, crossover, mutate : callable
        Kernels with the signatures of :func:`~peelshape.operators.kernels.sample_designs`,
        :func:`~peelshape.operators.kernels.crossover_pairs`,
        :func:`~peelshape.operators.kernels.mutate_designs`, returning
        :class:`~peelshape.operators.kernels.OperatorResult`.
    discard_cost : float
        The "very large cost" of a mutation that is not better than its original (finite so
        that sorting and statistics stay well-defined).
    termination : pymoo termination or tuple or None
        Default: ``n_gen = 401``, the paper's 400 generations.
    **kwargs
        Passed to :class:`pymoo.core.algorithm.Algorithm` (``seed``, ``verbose``, ...).

    Attributes
    ----------
    fallback_counts : dict
        Totals of the per-generation fallback counts (``sampling``, ``crossover``,
        ``mutation``).
    data["generation_log"] : list of dict
        One entry per generation (0 = initial population): ``generation``, ``n_eval``,
        ``best_cost``, ``fallbacks`` (dict per operator), ``redraws`` (dict per operator),
        ``mutants_discarded``.
    """

    def __init__(
        self,
        n_total=100,
        n_child=20,
        n_new=36,
        n_mut=4,
        mu_abs=0.05,
        mu_rel=0.25,
        mu=0.01,
        filter_half_width=DEFAULT_FILTER_HALF_WIDTH,
        max_tries=DEFAULT_MAX_TRIES,
        space=None,
        sample=sample_designs,
        crossover=crossover_pairs,
        mutate=mutate_designs,
        discard_cost=1e30,
        termination=None,
        output=None,
        **kwargs,
    ):
        sizes = {"n_total": n_total, "n_child": n_child, "n_new": n_new, "n_mut": n_mut}
        for name, value in sizes.items():
            if isinstance(value, bool) or int(value) != value or value < 0:
                raise ValueError(f"{name} must be an integer >= 0, got {value!r}")
        if n_child % 2:
            raise ValueError(f"n_child must be even (pairs give two children), got {n_child!r}")
        n_keep = n_total - (n_child + n_new + n_mut)
        if n_keep < max(n_child, n_mut, 1):
            raise ValueError(
                f"n_total must exceed n_child + n_new + n_mut by at least max(n_child, n_mut, 1) "
                f"so that parents and mutation originals survive step 2, got n_total={n_total!r}, "
                f"n_child={n_child!r}, n_new={n_new!r}, n_mut={n_mut!r}"
            )
        if not (np.isfinite(discard_cost) and discard_cost > 0):
            raise ValueError(f"discard_cost must be finite and > 0, got {discard_cost!r}")
        if termination is None:
            termination = MaximumGenerationTermination(PAPER_GENERATIONS + 1)
        if output is None:
            output = PaperGAOutput()
        super().__init__(termination=termination, output=output, **kwargs)
        self.n_total, self.n_child = int(n_total), int(n_child)
        self.n_new, self.n_mut = int(n_new), int(n_mut)
        #: Designs evaluated per generation after the initial population (progress ETAs).
        self.evaluations_per_generation = self.n_child + self.n_new + self.n_mut
        self.n_keep = int(n_keep)
        self.mu_abs, self.mu_rel, self.mu = mu_abs, mu_rel, mu
        self.filter_half_width = filter_half_width
        self.max_tries = max_tries
        self.space = space
        self.sample, self.crossover, self.mutate = sample, crossover, mutate
        self.discard_cost = float(discard_cost)
        self.genome_space = None
        self._pending = None

    # ---- pymoo hooks ---------------------------------------------------------------------

    def __repr__(self):
        n = getattr(self.termination, "n_max_gen", None)
        gens = f", generations={int(n) - 1}" if n is not None and n != float("inf") else ""
        return (f"PaperGA(n_total={self.n_total}, n_child={self.n_child}, n_new={self.n_new}, "
                f"n_mut={self.n_mut}, mu_abs={self.mu_abs:g}, mu_rel={self.mu_rel:g}, "
                f"mu={self.mu:g}{gens})")

    def _setup(self, problem, **kwargs):
        if problem.n_obj != 1:
            raise ValueError(f"PaperGA is single-objective, the problem has n_obj={problem.n_obj}")
        self.genome_space = problem_genome_space(problem, self.space)
        if self.genome_space.n_var != problem.n_var:
            raise ValueError(
                f"genome space has {self.genome_space.n_var} variables, the problem {problem.n_var}"
            )
        self.data["generation_log"] = []
        self.fallback_counts = {"sampling": 0, "crossover": 0, "mutation": 0}

    def _draw_samples(self, n):
        return self.sample(
            self.genome_space,
            n,
            self.random_state,
            filter_half_width=self.filter_half_width,
            max_tries=self.max_tries,
        )

    def _initialize_infill(self):
        res = self._draw_samples(self.n_total)
        self._pending = {
            "fallbacks": {"sampling": res.n_fallbacks, "crossover": 0, "mutation": 0},
            "redraws": {"sampling": res.n_redraws, "crossover": 0, "mutation": 0},
        }
        return Population.new(X=res.X)

    def _initialize_advance(self, infills=None, **kwargs):
        self.pop = _sorted(infills)
        self._record(mutants_discarded=0)

    def _infill(self):
        rng = self.random_state
        survivors = _sorted(self.pop)[: self.n_keep]  # steps 1 and 2
        X = survivors.get("X")
        n_var = X.shape[1]

        # step 3: random pairs among the n_child best, two children each
        perm = rng.permutation(self.n_child)
        cx = self.crossover(
            self.genome_space,
            X[perm[0::2]],
            X[perm[1::2]],
            rng,
            mu_abs=self.mu_abs,
            mu_rel=self.mu_rel,
            max_tries=self.max_tries,
        )
        # step 4: copies of the n_mut best
        mut = self.mutate(
            self.genome_space, X[: self.n_mut], rng, mu=self.mu, max_tries=self.max_tries
        )
        # step 5
        new = self._draw_samples(self.n_new)

        X_off = np.concatenate([cx.X.reshape(-1, n_var), mut.X, new.X], axis=0)
        self._pending = {
            "survivors": survivors,
            "mut_slice": slice(self.n_child, self.n_child + self.n_mut),
            "originals": survivors[: self.n_mut],
            "fallbacks": {
                "sampling": new.n_fallbacks,
                "crossover": cx.n_fallbacks,
                "mutation": mut.n_fallbacks,
            },
            "redraws": {
                "sampling": new.n_redraws,
                "crossover": cx.n_redraws,
                "mutation": mut.n_redraws,
            },
        }
        # steps 6/7: pymoo's Algorithm.next evaluates this population in one evaluator.eval
        return Population.new(X=X_off)

    def _advance(self, infills=None, **kwargs):
        p = self._pending
        # step 8: a mutation that is not better than its original is discarded
        mutants = infills[p["mut_slice"]]
        originals = p["originals"]
        g_m, v_m = rank_keys(mutants.get("F"), mutants.get("CV"))
        g_o, v_o = rank_keys(originals.get("F"), originals.get("CV"))
        better = (g_m < g_o) | ((g_m == g_o) & (v_m < v_o))
        discarded = mutants[~better]
        if len(discarded):
            discarded.set("F_evaluated", discarded.get("F"))
            discarded.set("F", np.full((len(discarded), 1), self.discard_cost))
        merged = Population.merge(p["survivors"], infills)
        self.pop = _sorted(merged)[: self.n_total]
        self._record(mutants_discarded=int(np.count_nonzero(~better)))

    # ---- log -----------------------------------------------------------------------------

    def repair_counts(self, off, totals):
        """``(fallbacks, repaired, totals)`` of the last generation (the registry's
        :func:`~peelshape.algorithms.registry.repair_counts`): the retry budgets exhausted
        (docs/model.md §5); the operators keep the bounds, so nothing is repaired."""
        log = self.data.get("generation_log") or [{}]
        return int(sum(log[-1].get("fallbacks", {}).values())), 0, None

    def _record(self, mutants_discarded):
        p = self._pending
        for key, value in p["fallbacks"].items():
            self.fallback_counts[key] += value
        F = self.pop.get("F").reshape(-1)
        CV = self.pop.get("CV").reshape(-1)
        feas = (CV <= 0) & np.isfinite(F)
        self.data["generation_log"].append(
            {
                "generation": int(self.n_iter) - 1,
                "n_eval": int(self.evaluator.n_eval),
                "best_cost": float(F[feas].min()) if np.any(feas) else float("nan"),
                "fallbacks": dict(p["fallbacks"]),
                "redraws": dict(p["redraws"]),
                "mutants_discarded": mutants_discarded,
            }
        )
        self._pending = None
