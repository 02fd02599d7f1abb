"""The gradient Pareto method: its reference points, their order, the archive subset, its
options, and a run on the coarse problem (every sub-problem solved or reported)."""

from __future__ import annotations

import numpy as np
import pytest
from pymoo.optimize import minimize

from peelshape.algorithms.pareto_gradient import (ParetoSQP, nondominated, snake_order,
                                                  spread_subset)
from peelshape.algorithms.registry import make_algorithm
from peelshape.geometry import DesignSpace
from peelshape.problems.peel import ThreeObjectivePeelProblem, WeightedPeelProblem
from peelshape.studies.starts import resolve_starts

SPACE = DesignSpace(n_el_opt=10)


class _Stub:
    """What ParetoSQP's set-up reads of a problem, for its grid alone."""

    def __init__(self, n_obj):
        self.n_obj, self.n_var, self.repair = n_obj, SPACE.n_var, False
        self.design_space = SPACE
        self.xl, self.xu = SPACE.xl, SPACE.xu
        self.solver_options = {}

    def __getattr__(self, name):
        raise AttributeError(name)


def _grid(n_partitions, directions="cover", n_obj=3):
    alg = ParetoSQP(n_partitions=n_partitions, directions=directions, bound_humps=0)
    from pymoo.util.ref_dirs import get_reference_directions

    m = n_obj
    if directions == "simplex":
        return np.asarray(get_reference_directions("das-dennis", m, n_partitions=n_partitions))
    W = get_reference_directions("das-dennis", m, n_partitions=(m - 1) * n_partitions)
    A = (m - 1) * W - (m - 2) / m
    return A[A.max(axis=1) - A.min(axis=1) <= 1 + 1e-12], alg


def test_the_covering_grid_spans_the_box_s_projection_at_the_simplex_spacing():
    """157 points at n_partitions 12 (the simplex has 91): all on sum a = 1, every line
    a + t (1, 1, 1) meets [0, 1]^3, the simplex's points among them, and the hexagon's corners
    (the projections of the box's vertices) reached."""
    A, _ = _grid(12)
    assert len(A) == 157
    np.testing.assert_allclose(A.sum(axis=1), 1.0, atol=1e-12)
    assert np.all(A.max(axis=1) - A.min(axis=1) <= 1 + 1e-12)
    S = _grid(12, "simplex")
    assert len(S) == 91
    for w in S:
        assert np.min(np.abs(A - w).max(axis=1)) < 1e-12
    for corner in ([2 / 3, 2 / 3, -1 / 3], [2 / 3, -1 / 3, 2 / 3], [-1 / 3, 2 / 3, 2 / 3]):
        assert np.min(np.abs(A - np.array(corner)).max(axis=1)) < 1e-12
    # the spacing: nearest neighbours 1 / 12 apart in each changed coordinate
    d = np.sort(np.abs(A[:, None, :] - A[None, :, :]).max(axis=2), axis=1)[:, 1]
    np.testing.assert_allclose(d, 1 / 12, atol=1e-12)


def test_the_snake_visits_every_point_once_from_neighbour_to_neighbour():
    A, _ = _grid(6)
    order = snake_order(A)
    assert sorted(order) == list(range(len(A)))
    steps = np.abs(np.diff(A[order], axis=0)).max(axis=1)
    # a nearest-neighbour walk: most steps are one grid spacing, a few jump back
    assert np.mean(steps <= 1 / 6 + 1e-12) > 0.85


def test_nondominated_and_the_spread_subset():
    F = np.array([[0.0, 1.0], [1.0, 0.0], [0.5, 0.5], [0.6, 0.6], [0.5, 0.5], [0.2, 0.8]])
    assert list(nondominated(F)) == [0, 1, 2, 5]       # (0.6, 0.6) dominated, a duplicate out
    pick = spread_subset(F[[0, 1, 2, 5]], 3)
    assert pick[:2] == [0, 1] and pick[2] == 2           # the minimisers, then the farthest


def test_options_and_problems_it_refuses():
    with pytest.raises(ValueError, match="n_partitions must be an integer >= 1, got 0"):
        ParetoSQP(n_partitions=0)
    with pytest.raises(ValueError, match="directions must be 'cover' or 'simplex', got 'grid'"):
        ParetoSQP(directions="grid")
    with pytest.raises(ValueError, match="nadir_cap must be a list"):
        ParetoSQP(nadir_cap="3")
    with pytest.raises(ValueError, match="sub_evaluations must be an integer >= 2"):
        ParetoSQP(sub_evaluations=1)
    problem = WeightedPeelProblem(SPACE, n_el_h=40)
    with pytest.raises(ValueError, match="multi-objective"):
        make_algorithm("pareto_sqp", problem, {})
    three = ThreeObjectivePeelProblem(SPACE, n_el_h=40)
    with pytest.raises(ValueError, match="nadir_cap needs 3 values"):
        ParetoSQP(nadir_cap=[0.0, 3.0]).setup(three)
    with pytest.raises(ValueError, match="max_evaluations = 5 cannot work: the 3 extremes"):
        ParetoSQP(max_evaluations=5).setup(three)
    with pytest.raises(ValueError, match="explore must be nsga2 or nsga3, got 'paper_ga'"):
        make_algorithm("pareto_hybrid", three, {"explore": "paper_ga"})


def test_a_coarse_front_every_sub_problem_in_the_report():
    """The extremes, then the 6 reference points of n_partitions 2 (simplex): each sub-problem
    in the report with its outcome and certificate; the normalisation capped; the solutions
    are the population."""
    problem = ThreeObjectivePeelProblem(SPACE, n_el_h=40)
    starts = resolve_starts([{"uniform": [20.0, 140.0]}], SPACE)
    alg = make_algorithm("pareto_sqp", problem, {
        "starts": starts, "n_partitions": 2, "directions": "simplex", "chains": 2,
        "max_evaluations": 120, "sub_evaluations": 8, "extreme_evaluations": 8,
        "bound_humps": 0, "nadir_cap": [0.0, 3.0, 0.0]})
    res = minimize(problem, alg, seed=0)
    a = res.algorithm
    subs = a.front_report()
    kinds = [s["kind"] for s in subs]
    assert kinds.count("extreme") == 3
    solved = [s for s in subs if not s.get("failed")]
    assert len(subs) >= 3 + 6 - len([s for s in subs if s.get("failed")])
    for s in solved:
        c = s["certificate"]
        assert c["predicted_decrease"] >= 0 and isinstance(c["stationary"], bool)
    n = a.normalisation
    assert np.all(np.array(n["nadir"]) > np.array(n["ideal"]))
    assert n["nadir"][1] <= 3.0 + 1e-12                     # the cap
    F = np.asarray(a.pop.get("F"))
    assert len(F) == len(solved) and np.all(F[:, 1] > 0)


def test_a_sub_problem_without_any_gradient_is_reported_and_counted(monkeypatch):
    """The hybrid's refinement of two archive designs, every sensitivity failing (forced):
    each sub-problem's start and its perturbation have no gradient, so it has no solution; it
    is reported as failed (with the reason), never silently missing."""
    import peelshape.solve.sensitivity as sens
    from peelshape.algorithms.pareto_gradient import ParetoRefinement

    problem = ThreeObjectivePeelProblem(SPACE, n_el_h=40)
    X = resolve_starts([{"uniform": [20.0, 140.0]}, {"uniform": [15.0, 180.0]},
                        {"benchmark": ["V", "I"]}], SPACE)
    X = np.asarray(X)
    F = problem.evaluate(X, return_values_of=["F"])

    def fail(*args, **kwargs):
        raise RuntimeError("the fold was not located (forced)")

    monkeypatch.setattr(sens, "path_sensitivities", fail)
    alg = ParetoRefinement(X, F, n_refine=2, chains=2, max_evaluations=20,
                           sub_evaluations=4, perturbations=1, bound_humps=0)
    a = minimize(problem, alg, seed=0).algorithm
    subs = a.front_report()
    assert len(subs) == 2 and all(s["failed"] for s in subs)
    assert all(s["outcome"].startswith("skipped: no gradient") for s in subs)
    assert all(s["evaluations"] == 2 for s in subs)            # the start and 1 perturbation
