"""Tests of PaperGA (docs/model.md §5): the eq. (22) check, determinism, the generation loop."""

import numpy as np
import pytest
from pymoo.core.evaluator import Evaluator
from pymoo.core.problem import Problem
from pymoo.optimize import minimize

from peelshape.algorithms import PaperGA
from peelshape.algorithms.paper_ga import rank_order
from peelshape.geometry import DesignSpace
from peelshape.operators import OperatorResult
from peelshape.problems import GACheckProblem
from peelshape.problems.check import CHECK_OPTIMUM, check_cost


def run(problem, generations, seed, **kwargs):
    """PaperGA for ``generations`` loops after the initial population (pymoo n_gen + 1)."""
    algorithm = PaperGA(seed=seed, termination=("n_gen", generations + 1), **kwargs)
    algorithm.setup(problem)
    while algorithm.has_next():
        algorithm.next()
    return algorithm


def test_check_cost_eq22():
    assert check_cost(0.0) == 0.5
    x = np.array([1.0, -2.5, 15.0])
    np.testing.assert_allclose(check_cost(x), (1 - np.cos(2 * x) / 2) * (x**2 + 1))
    # the global minimum: below every other sampled point
    grid = np.linspace(-15, 15, 300001)
    assert check_cost(grid).min() == pytest.approx(CHECK_OPTIMUM, abs=1e-9)
    p = GACheckProblem()
    assert p.n_var == 1 and p.n_ieq_constr == 0 and p.xl[0] == -15 and p.xu[0] == 15


def test_eq22_check_reaches_1em6_by_generation_10():
    # docs/validation.md §3: a faithful implementation reaches a relative error below 1e-6 by
    # generation 10 (ten loops after the initial population) for about 95 % of seeds
    errors = []
    for seed in range(20):
        alg = run(GACheckProblem(), 10, seed)
        assert alg.n_gen == 12  # pymoo increments after the last advance
        best = alg.pop.get("F").min()
        errors.append((best - CHECK_OPTIMUM) / CHECK_OPTIMUM)
    errors = np.array(errors)
    assert np.all(errors >= 0)
    assert np.median(errors) < 1e-6
    assert np.count_nonzero(errors < 1e-6) >= 17, errors
    assert np.all(errors < 1e-2), errors


def test_same_seed_same_population():
    a = run(GACheckProblem(), 5, seed=3)
    b = run(GACheckProblem(), 5, seed=3)
    c = run(GACheckProblem(), 5, seed=4)
    np.testing.assert_array_equal(a.pop.get("X"), b.pop.get("X"))
    np.testing.assert_array_equal(a.pop.get("F"), b.pop.get("F"))
    assert not np.array_equal(a.pop.get("X"), c.pop.get("X"))
    space = DesignSpace(n_el_opt=8)
    d = run(_StripProblem(space), 2, seed=1)
    e = run(_StripProblem(space), 2, seed=1)
    np.testing.assert_array_equal(d.pop.get("X"), e.pop.get("X"))


def test_minimize_interface_and_result():
    res = minimize(GACheckProblem(), PaperGA(), ("n_gen", 11), seed=0)
    assert res.F[0] == pytest.approx(0.5, rel=1e-6)
    assert len(res.data["generation_log"]) == 11


class _CountingEvaluator(Evaluator):
    def __init__(self):
        super().__init__()
        self.batches = []

    def _eval(self, problem, pop, evaluate_values_of, **kwargs):
        self.batches.append(len(pop))
        super()._eval(problem, pop, evaluate_values_of, **kwargs)


def test_one_batch_of_60_per_generation_and_log():
    ev = _CountingEvaluator()
    alg = run(GACheckProblem(), 3, seed=0, evaluator=ev)
    assert ev.batches == [100, 60, 60, 60]
    assert len(alg.pop) == 100
    log = alg.data["generation_log"]
    assert [e["generation"] for e in log] == [0, 1, 2, 3]
    assert [e["n_eval"] for e in log] == [100, 160, 220, 280]
    assert all(set(e["fallbacks"]) == {"sampling", "crossover", "mutation"} for e in log)
    best = [e["best_cost"] for e in log]
    assert all(b2 <= b1 for b1, b2 in zip(best, best[1:]))  # elitist: the best survives
    assert alg.fallback_counts == {"sampling": 0, "crossover": 0, "mutation": 0}


def test_mutation_not_better_is_discarded():
    # an identity "mutation" is never better than its original: all n_mut get the discard cost
    def identity(space, X, rng, **kwargs):
        return OperatorResult(np.array(X, copy=True), 0, 0)

    alg = run(GACheckProblem(), 1, seed=0, mutate=identity)
    assert alg.data["generation_log"][-1]["mutants_discarded"] == 4
    F = alg.pop.get("F")[:, 0]
    assert np.count_nonzero(F == alg.discard_cost) == 4
    assert np.all(np.isfinite(F))
    # they sort last and leave at the next step 2
    assert np.all(F[-4:] == alg.discard_cost)
    alg.next()
    assert np.count_nonzero(alg.pop.get("F") == alg.discard_cost) == 4  # only the new ones


def test_rank_order_feasible_first_then_by_cv():
    F = np.array([3.0, 1.0, 2.0, 0.5, np.nan, 0.1])
    CV = np.array([0.0, 0.0, 0.0, 2.0, 0.0, 1.0])
    np.testing.assert_array_equal(rank_order(F, CV), [1, 2, 0, 5, 3, 4])


class _StripProblem(Problem):
    """A cheap constrained problem on the strip design space (stand-in for the peel)."""

    def __init__(self, space):
        self.design_space = space
        super().__init__(
            n_var=space.n_var, n_obj=1, n_ieq_constr=space.n_constr, xl=space.xl, xu=space.xu
        )

    def _evaluate(self, X, out, *args, **kwargs):
        H, W = self.design_space.split(X)
        out["F"] = (H[:, -1] / W[:, :1].sum(axis=1))[:, None]
        out["G"] = self.design_space.constraint_values(X)


def test_strip_population_stays_feasible():
    space = DesignSpace(n_el_opt=10)
    alg = run(_StripProblem(space), 3, seed=2)
    assert np.all(space.is_feasible(alg.pop.get("X")))
    assert np.all(alg.pop.get("CV") <= 0)


def test_parameter_validation():
    with pytest.raises(ValueError, match="n_child"):
        PaperGA(n_child=21)
    with pytest.raises(ValueError, match="n_total"):
        PaperGA(n_total=50)
    with pytest.raises(ValueError, match="discard_cost"):
        PaperGA(discard_cost=np.inf)
