"""Tests of the model.md §5 operators: kernels (property tests), pymoo wrappers, determinism."""

import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from pymoo.core.population import Population
from pymoo.core.problem import Problem

from peelshape.geometry import CurveSpec, DesignSpace, GenomeSpace, volume
from peelshape.operators import (
    KERNELS,
    DesignRepair,
    PaperCrossover,
    PaperMutation,
    PaperSampling,
    crossover_pairs,
    mutate_designs,
    problem_genome_space,
    repair_designs,
    sample_designs,
)
from peelshape.operators.kernels import (
    hat_filter_matrix,
    lookahead_rise,
    max_slope_for_room,
    random_curves,
)

PROPERTY = settings(
    max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True
)


@st.composite
def design_spaces(draw):
    """Random valid DesignSpace settings, V_max from barely feasible to inactive."""
    H_min = draw(st.floats(0.5, 20.0))
    H_max = H_min + draw(st.floats(0.5, 50.0))
    # a beam: at least twice as long as its thickest section (geometry.MAX_HEIGHT_RATIO)
    length = draw(st.floats(max(10.0, 2.0 * H_max), 500.0))
    W_min = draw(st.floats(0.5, 50.0))
    W_max = W_min + draw(st.floats(0.5, 300.0))
    lo, hi = length * H_min * W_min, length * H_max * W_max
    frac = draw(st.floats(0.0, 1.2))
    V_max = lo * (1.0 + 1e-6) + frac * (hi - lo)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # V_max >= L H_max W_max warns "inactive"
        return DesignSpace(
            length=length,
            n_el_opt=draw(st.integers(1, 16)),
            H_min=H_min,
            H_max=H_max,
            W_min=W_min,
            W_max=W_max,
            H_curv_max=draw(st.floats(1e-4, 1.0)),
            W_curv_max=draw(st.floats(1e-4, 1.0)),
            V_max=V_max,
        )


seeds = st.integers(0, 2**32 - 1)


def assert_feasible(space, X):
    g = space.genome if isinstance(space, DesignSpace) else space
    C = g.to_curves(X)
    assert np.all(g.box_ok(C)), "box"
    assert np.all(g.curvature_ok(C)), "curvature"
    assert np.all(g.volume_ok(C)), "volume"
    assert np.all(g.constraint_values(X) <= 0)


# ---- A.1 building blocks ------------------------------------------------------------------


def _brute_B(s, c):
    rise, slope = 0.0, s
    while slope - c > 0:
        slope -= c
        rise += slope
    return rise


@given(st.floats(-50, 50), st.floats(0.01, 10))
@settings(max_examples=200, deadline=None)
def test_lookahead_rise_is_the_turn_back_sum(s, c):
    assert lookahead_rise(s, c) == pytest.approx(_brute_B(s, c), rel=1e-9, abs=1e-9)


@given(st.floats(0, 100), st.floats(0.01, 10))
@settings(max_examples=200, deadline=None)
def test_max_slope_for_room_solves_s_plus_B(room, c):
    s = float(max_slope_for_room(room, c))
    assert s + _brute_B(s, c) == pytest.approx(room, rel=1e-9, abs=1e-9)
    assert (s * 1.001 + 1e-9) + _brute_B(s * 1.001 + 1e-9, c) > room
    assert max_slope_for_room(room, np.inf) == room


def test_hat_filter_matrix():
    M = hat_filter_matrix(51, 5.0)
    np.testing.assert_allclose(M.sum(axis=1), 1.0)
    np.testing.assert_allclose(M[25, 20:31] * 5, [0, 0.2, 0.4, 0.6, 0.8, 1, 0.8, 0.6, 0.4, 0.2, 0])
    # truncated and renormalised at the ends
    np.testing.assert_allclose(M[0, :5], np.array([1, 0.8, 0.6, 0.4, 0.2]) / 3.0)
    np.testing.assert_array_equal(hat_filter_matrix(7, 1.0), np.eye(7))
    np.testing.assert_array_equal(hat_filter_matrix(1, 3.0), np.eye(1))


@given(design_spaces(), seeds)
@PROPERTY
def test_raw_curves_meet_box_and_curvature(space, seed):
    # the look-ahead keeps every interval non-empty: no raw curve leaves box or curvature
    g = space.genome
    C = random_curves(g, 40, np.random.default_rng(seed))
    assert np.all(g.box_ok(C)) and np.all(g.curvature_ok(C))


# ---- property tests: every operator returns valid genomes ---------------------------------


@given(design_spaces(), seeds, st.sampled_from([0.0, 0.05, 0.1, 0.3]))
@PROPERTY
def test_sampling_is_feasible(space, seed, width):
    rng = np.random.default_rng(seed)
    res = sample_designs(space, 12, rng, filter_half_width=width, max_tries=20)
    assert res.X.shape == (12, space.n_var)
    assert_feasible(space, res.X)
    assert 0 <= res.n_fallbacks <= 12 and res.n_redraws >= res.n_fallbacks


@given(design_spaces(), seeds, st.floats(0.0, 0.5), st.floats(0.0, 1.0))
@PROPERTY
def test_crossover_is_feasible(space, seed, mu_abs, mu_rel):
    rng = np.random.default_rng(seed)
    parents = sample_designs(space, 10, rng, max_tries=20).X
    res = crossover_pairs(
        space, parents[:5], parents[5:], rng, mu_abs=mu_abs, mu_rel=mu_rel, max_tries=10
    )
    assert res.X.shape == (2, 5, space.n_var)
    assert_feasible(space, res.X)


@given(design_spaces(), seeds, st.floats(0.0, 0.5))
@PROPERTY
def test_mutation_is_feasible(space, seed, mu):
    rng = np.random.default_rng(seed)
    X = sample_designs(space, 8, rng, max_tries=20).X
    res = mutate_designs(space, X, rng, mu=mu, max_tries=10)
    assert res.X.shape == X.shape
    assert_feasible(space, res.X)


@given(design_spaces(), seeds, st.floats(0.0, 3.0))
@PROPERTY
def test_repair_makes_any_genome_feasible(space, seed, spread):
    # arbitrary genomes, also far outside the box and wildly kinked
    rng = np.random.default_rng(seed)
    lo, hi = space.xl, space.xu
    X = lo + (hi - lo) * rng.uniform(-spread, 1 + spread, size=(10, space.n_var))
    res = repair_designs(space, X)
    assert_feasible(space, res.X)
    # feasible genomes come back unchanged
    ok = sample_designs(space, 5, rng, max_tries=20).X
    np.testing.assert_array_equal(repair_designs(space, ok).X, ok)


# ---- what the operators compute -----------------------------------------------------------

WIDE = GenomeSpace(
    curves=(CurveSpec(-1e6, 1e6, None, "a"), CurveSpec(-1e6, 1e6, None, "b")), n_nodes=5
)


def test_crossover_formula():
    # wide box, no curvature or volume: the first draw is accepted; replay the draws
    rng = np.random.default_rng(11)
    P = np.random.default_rng(0).uniform(1, 2, (3, WIDE.n_var))
    Q = np.random.default_rng(1).uniform(1, 2, (3, WIDE.n_var))
    res = crossover_pairs(WIDE, P, Q, rng, mu_abs=0.05, mu_rel=0.25)
    assert res.n_redraws == 0 and res.n_fallbacks == 0
    replay = np.random.default_rng(11)
    abs_a, abs_b = replay.uniform(0.95, 1.05, size=(2, 3, 2))
    rel_a, rel_b = replay.uniform(-0.25, 1.25, size=(2, 3, 2))
    i = np.arange(5)
    for pair in range(3):
        for curve in range(2):
            pa = abs_a[pair, curve] + (abs_b[pair, curve] - abs_a[pair, curve]) * i / 4
            pr = rel_a[pair, curve] + (rel_b[pair, curve] - rel_a[pair, curve]) * i / 4
            p, q = P[pair, 5 * curve : 5 * curve + 5], Q[pair, 5 * curve : 5 * curve + 5]
            nodes = slice(5 * curve, 5 * curve + 5)
            np.testing.assert_allclose(res.X[0, pair, nodes], pa * (pr * p + (1 - pr) * q))
            np.testing.assert_allclose(res.X[1, pair, nodes], pa * (pr * q + (1 - pr) * p))
    assert 0.95 <= abs_a.min() and abs_b.max() <= 1.05


def test_mutation_factor_is_linear_within_range():
    X = np.random.default_rng(2).uniform(1, 2, (50, WIDE.n_var))
    res = mutate_designs(WIDE, X, np.random.default_rng(3), mu=0.01)
    phi = WIDE.to_curves(res.X / X)
    assert phi.min() >= 0.99 and phi.max() <= 1.01
    np.testing.assert_allclose(np.diff(phi, 2, axis=-1), 0.0, atol=1e-12)  # linear over the nodes
    assert np.ptp(phi[..., 0]) > 0.01  # factors actually drawn


def test_one_node_curve_uses_phi_A():
    g = GenomeSpace(curves=(CurveSpec(-15.0, 15.0, None, "x"),), n_nodes=1)
    P, Q = np.array([[2.0], [-3.0]]), np.array([[1.0], [4.0]])
    res = crossover_pairs(g, P, Q, np.random.default_rng(5))
    replay = np.random.default_rng(5)
    abs_a, _ = replay.uniform(0.95, 1.05, size=(2, 2, 1))
    rel_a, _ = replay.uniform(-0.25, 1.25, size=(2, 2, 1))
    np.testing.assert_allclose(res.X[0], abs_a * (rel_a * P + (1 - rel_a) * Q))


def test_sampling_fallback_is_counted_and_valid():
    # V_max barely above L H_min W_min: smoothed curves (almost) never fit, the fallback does
    space = DesignSpace(n_el_opt=10, V_max=200 * 8 * 5 * 1.01)
    res = sample_designs(space, 20, np.random.default_rng(0), max_tries=3)
    assert res.n_fallbacks == 20 and res.n_redraws == 60
    assert_feasible(space, res.X)
    assert np.allclose(space.volume(res.X), space.V_max, rtol=1e-9)


def test_crossover_fallback_copies_parents():
    space = DesignSpace(n_el_opt=10)
    rng = np.random.default_rng(1)
    X = sample_designs(space, 4, rng).X
    # parents at the upper box bound of H: most children leave the box; one try only
    H, W = space.split(X)
    X = space.join(np.full_like(H, space.H_max), np.full_like(W, space.W_min))
    res = crossover_pairs(space, X[:2], X[2:], rng, max_tries=1)
    fell = res.n_fallbacks
    assert fell >= 1
    assert_feasible(space, res.X)
    same = np.all(res.X[0] == X[:2], axis=-1) & np.all(res.X[1] == X[2:], axis=-1)
    assert np.count_nonzero(same) == fell


def test_mutation_fallback_keeps_original():
    space = DesignSpace(n_el_opt=6)
    n = space.n_nodes
    X = space.join(np.full((3, n), space.H_max), np.full((3, n), space.W_min))
    res = mutate_designs(space, X, np.random.default_rng(0), max_tries=1)
    # phi > 1 on any node of H leaves the box: with one try some fall back to the original
    assert res.n_fallbacks >= 1
    assert_feasible(space, res.X)
    assert np.count_nonzero(np.all(res.X == X, axis=-1)) == res.n_fallbacks


def test_sampling_smooths_and_mostly_passes_at_the_default_width():
    # the documented reason for DEFAULT_FILTER_HALF_WIDTH = 0.1: no smoothed Table 11 curve
    # fails the curvature re-check, so volume alone decides; narrower filters fail at the ends
    g = DesignSpace().genome
    raw = random_curves(g, 400, np.random.default_rng(4))
    smooth = raw @ hat_filter_matrix(g.n_nodes, 5.0).T
    assert np.all(g.curvature_ok(smooth))
    narrow = raw @ hat_filter_matrix(g.n_nodes, 2.0).T
    assert np.mean(g.curvature_ok(narrow)) < 0.6
    d_raw = np.abs(np.diff(raw, 2, axis=-1)).mean()
    d_smooth = np.abs(np.diff(smooth, 2, axis=-1)).mean()
    assert d_smooth < 0.5 * d_raw


def test_repair_keeps_interior_and_fixes_a_kink_locally():
    space = DesignSpace()
    H = np.full(space.n_nodes, 20.0)
    W = np.full(space.n_nodes, 100.0)
    H[25] += 10.0  # one kink of 10 >> c = 1
    res = repair_designs(space, space.join(H, W)[None])
    assert_feasible(space, res.X)
    H2, W2 = space.split(res.X[0])
    np.testing.assert_array_equal(W2, W)
    assert res.n_repaired == 1
    assert H2[25] > 21.0  # smoothed, not flattened away


# ---- determinism ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", ["paper_sampling", "paper_crossover", "paper_mutation"])
def test_same_seed_same_arrays(name):
    space = DesignSpace(n_el_opt=20)
    X = sample_designs(space, 8, np.random.default_rng(99)).X
    kernel = KERNELS[name]

    def run(seed):
        rng = np.random.default_rng(seed)
        if name == "paper_sampling":
            return kernel(space, 8, rng).X
        if name == "paper_crossover":
            return kernel(space, X[:4], X[4:], rng).X
        return kernel(space, X, rng).X

    np.testing.assert_array_equal(run(5), run(5))
    assert not np.array_equal(run(5), run(6))


def test_kernels_do_not_touch_global_random_state():
    np.random.seed(123)
    before = np.random.random()
    np.random.seed(123)
    space = DesignSpace(n_el_opt=8)
    X = sample_designs(space, 6, np.random.default_rng(0)).X
    crossover_pairs(space, X[:3], X[3:], np.random.default_rng(1))
    mutate_designs(space, X, np.random.default_rng(2))
    assert np.random.random() == before


# ---- pymoo wrappers ----------------------------------------------------------------------


class _StripProblem(Problem):
    def __init__(self, space):
        self.design_space = space
        super().__init__(
            n_var=space.n_var, n_obj=1, n_ieq_constr=space.n_constr, xl=space.xl, xu=space.xu
        )

    def _evaluate(self, X, out, *args, **kwargs):
        out["F"] = self.design_space.volume(X)[:, None]
        out["G"] = self.design_space.constraint_values(X)


def test_pymoo_wrappers_use_the_given_generator():
    space = DesignSpace(n_el_opt=12)
    problem = _StripProblem(space)
    assert problem_genome_space(problem) == space.genome

    sampling = PaperSampling()
    pop1 = sampling.do(problem, 10, random_state=np.random.default_rng(7))
    pop2 = PaperSampling().do(problem, 10, random_state=np.random.default_rng(7))
    X = pop1.get("X")
    np.testing.assert_array_equal(X, pop2.get("X"))
    assert_feasible(space, X)
    assert sampling.n_redraws > 0 and sampling.n_fallbacks == 0

    crossover = PaperCrossover()
    assert crossover.n_parents == 2 and crossover.n_offsprings == 2
    parents = np.arange(10).reshape(5, 2)
    off = crossover.do(problem, pop1, parents, random_state=np.random.default_rng(8))
    assert len(off) == 10
    assert_feasible(space, off.get("X"))

    mutation = PaperMutation()
    mut = mutation.do(problem, Population.new(X=X), random_state=np.random.default_rng(9))
    assert_feasible(space, mut.get("X"))
    assert not np.array_equal(mut.get("X"), X)

    repair = DesignRepair()
    bad = Population.new(X=np.random.default_rng(0).uniform(0, 400, (6, space.n_var)))
    fixed = repair.do(problem, bad)
    assert_feasible(space, fixed.get("X"))
    assert repair.n_repaired == 6


def test_problem_without_space_is_independent_one_node_curves():
    class Box(Problem):
        def __init__(self):
            super().__init__(n_var=3, n_obj=1, xl=[-1, 0, 2], xu=[1, 5, 3])

    g = problem_genome_space(Box())
    assert g.n_curves == 3 and g.n_nodes == 1 and not g.has_volume
    np.testing.assert_array_equal(g.xl, [-1, 0, 2])


def test_wrappers_refuse_a_missing_generator():
    space = DesignSpace(n_el_opt=4)
    with pytest.raises(TypeError, match="random_state"):
        PaperSampling(space)._do(_StripProblem(space), 3, random_state=None)


def test_volume_of_samples_reported_consistently():
    # the sampling's volume check and geometry.volume agree (one formula, docs/model.md §4)
    space = DesignSpace()
    X = sample_designs(space, 30, np.random.default_rng(0)).X
    H, W = space.split(X)
    assert np.all(volume(H, W, space.length) <= space.V_max * (1 + 1e-9))
