"""Tests of peelshape.geometry: volume, curvature, design space, benchmark shapes (model §3-5)."""

import warnings

import numpy as np
import pytest

from peelshape.geometry import (
    BENCHMARK_FAMILIES,
    CONSTRAINT_RTOL,
    CurveSpec,
    DesignSpace,
    GenomeSpace,
    benchmark_profile,
    benchmark_shape,
    design_nodes,
    interval_weights,
    move_to_volume,
    second_differences,
    tolerance,
    volume,
    volume_gradient,
)

# docs/model.md §3 table: rows width family I..V, columns height family I..V
C_H_TABLE = np.array(
    [
        [23.3402, 23.6518, 25, 26.3482, 26.6598],
        [23.6518, 23.8889, 25, 26.1111, 26.3482],
        [25, 25, 25, 25, 25],
        [26.3482, 26.1111, 25, 23.8889, 23.6518],
        [26.6598, 26.3482, 25, 23.6518, 23.3402],
    ]
)


def _gauss_volume(H, W, length):
    """Independent reference: 2-point Gauss per element (exact for the quadratic H W)."""
    n = H.shape[-1]
    Le = length / (n - 1)
    total = 0.0
    for xi in (-1 / np.sqrt(3), 1 / np.sqrt(3)):
        a, b = (1 - xi) / 2, (1 + xi) / 2
        h = a * H[..., :-1] + b * H[..., 1:]
        w = a * W[..., :-1] + b * W[..., 1:]
        total = total + np.sum(h * w, axis=-1) * Le / 2
    return total


# ---- measures -----------------------------------------------------------------------------


def test_design_nodes():
    S = design_nodes(50, 200.0)
    assert S.shape == (51,)
    assert S[0] == 0 and S[-1] == 200 and np.allclose(np.diff(S), 4.0)
    with pytest.raises(ValueError, match="n_el"):
        design_nodes(0, 200.0)


def test_volume_linear_profiles_closed_form():
    # H = a + b S, W = c + e S: V = ∫_0^L (a + bS)(c + eS) dS, exact for any mesh
    L, a, b, c, e = 200.0, 10.0, 0.1, 150.0, -0.3
    exact = a * c * L + (a * e + b * c) * L**2 / 2 + b * e * L**3 / 3
    for n_el in (1, 3, 50):
        S = design_nodes(n_el, L)
        assert volume(a + b * S, c + e * S, L) == pytest.approx(exact, rel=1e-13)


def test_volume_rectangle_and_random_against_quadrature():
    assert volume(np.full(51, 25.0), np.full(51, 150.0), 200.0) == pytest.approx(7.5e5, rel=1e-14)
    rng = np.random.default_rng(3)
    H = rng.uniform(8, 40, (4, 3, 21))
    W = rng.uniform(5, 300, (4, 3, 21))
    V = volume(H, W, 200.0)
    assert V.shape == (4, 3)
    np.testing.assert_allclose(V, _gauss_volume(H, W, 200.0), rtol=1e-13)
    # fine piecewise-linear sampling with the trapezoid rule converges to the same number
    S, Sf = design_nodes(20, 200.0), np.linspace(0, 200, 200001)
    prod = np.interp(Sf, S, H[0, 0]) * np.interp(Sf, S, W[0, 0])
    trap = np.sum((prod[1:] + prod[:-1]) / 2 * np.diff(Sf))
    assert V[0, 0] == pytest.approx(trap, rel=1e-8)
    # broadcasting a single W against a batch of H
    np.testing.assert_allclose(
        volume(H[:, 0], W[0, 0], 200.0), [volume(h, W[0, 0], 200.0) for h in H[:, 0]]
    )


def test_second_differences_of_a_parabola():
    S = design_nodes(10, 50.0)
    F = 0.3 * S**2 - S + 2
    d2 = second_differences(np.stack([F, -F]), 50.0)
    assert d2.shape == (2, 9)
    np.testing.assert_allclose(d2, 0.6, rtol=1e-9)
    assert second_differences(np.ones(2), 1.0).shape == (0,)


# ---- design space -------------------------------------------------------------------------


def test_design_space_defaults_are_table_11():
    d = DesignSpace()
    assert (d.length, d.n_el_opt, d.H_min, d.H_max, d.W_min, d.W_max) == (200, 50, 8, 40, 5, 300)
    assert d.H_curv_max == 1 / 16 and d.W_curv_max == 7 / 16 and d.V_max == 6e5
    assert d.n_nodes == 51 and d.n_var == 102 and d.n_constr == 1 + 2 * 49
    np.testing.assert_array_equal(d.xl, [8] * 51 + [5] * 51)
    np.testing.assert_array_equal(d.xu, [40] * 51 + [300] * 51)
    X = np.arange(102.0)
    H, W = d.split(X)
    np.testing.assert_array_equal(H, np.arange(51.0))
    np.testing.assert_array_equal(d.join(H, W), X)


@pytest.mark.parametrize(
    "kwargs, field",
    [
        ({"H_min": 0.0}, "H_min"),
        ({"H_min": 50.0}, "H_min"),
        ({"W_min": -1.0}, "W_min"),
        ({"W_max": 4.0}, "W_min"),
        ({"H_curv_max": 0.0}, "H_curv_max"),
        ({"W_curv_max": -1.0}, "W_curv_max"),
        ({"n_el_opt": 0}, "n_el_opt"),
        ({"n_el_opt": 2.5}, "n_el_opt"),
        ({"length": -1.0}, "length"),
        ({"length": float("nan")}, "length"),
        ({"V_max": 7999.0}, "V_max"),  # L H_min W_min = 200 * 8 * 5 = 8000
    ],
)
def test_design_space_validation_names_the_field(kwargs, field):
    with pytest.raises(ValueError, match=field) as info:
        DesignSpace(**kwargs)
    # the message also shows the offending value
    value = list(kwargs.values())[0]
    assert repr(value) in str(info.value) or str(value) in str(info.value)


def test_design_space_smallest_volume_allowed_and_inactive_volume_warns():
    DesignSpace(V_max=8000.0)  # exactly L H_min W_min: the constant minimum strip is feasible
    with pytest.warns(UserWarning, match="inactive"):
        DesignSpace(V_max=200 * 40 * 300)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        DesignSpace()  # the defaults do not warn


def test_constraint_values_layout_and_normalisation():
    d = DesignSpace(n_el_opt=10)
    n = d.n_nodes
    H, W = np.full(n, 20.0), np.full(n, 100.0)
    G = d.constraint_values(d.join(H, W))
    assert G.shape == (1 + 2 * (n - 2),)
    # volume 200 * 20 * 100 = 4e5: G = V / V_max - 1 (less the tolerance)
    assert G[0] == pytest.approx(4e5 / 6e5 - 1, abs=1e-8)
    np.testing.assert_allclose(G[1:], -1.0, atol=1e-8)  # no curvature at all
    # a kink of the given curvature at H node 4 and W node 7 (0-based)
    Lopt = d.element_length
    H2, W2 = H.copy(), W.copy()
    H2[4] += 2.0 * d.H_curv_max * Lopt**2  # curv = 4 H''_max at node 4, 2 H''_max at nodes 3, 5
    W2[7] -= 0.5 * d.W_curv_max * Lopt**2
    G2 = d.constraint_values(d.join(H2, W2))
    Gh, Gw = G2[1 : n - 1], G2[n - 1 :]
    # slack: tolerance(1/16) / (1/16) = 1.6e-8 in normalised units
    assert Gh[4 - 1] == pytest.approx(4 - 1, abs=1e-7)
    assert Gh[3 - 1] == pytest.approx(2 - 1, abs=1e-7)
    assert Gh[5 - 1] == pytest.approx(2 - 1, abs=1e-7)
    assert Gw[7 - 1] == pytest.approx(1 - 1, abs=1e-7)  # exactly at the bound
    assert Gw[6 - 1] == pytest.approx(0.5 - 1, abs=1e-7)
    # batch
    assert d.constraint_values(np.stack([d.join(H, W)] * 3)).shape == (3, 1 + 2 * (n - 2))


def test_feasibility_uses_the_shared_tolerance():
    d = DesignSpace(n_el_opt=4)
    n = d.n_nodes
    # a constant strip exactly at the volume bound, a hair above, and clearly above
    W = np.full(n, 150.0)
    H_exact = np.full(n, 6e5 / (200 * 150))
    for factor, feasible in ((1.0, True), (1 + 0.1 * CONSTRAINT_RTOL, True), (1 + 1e-6, False)):
        X = d.join(H_exact * factor, W)
        assert bool(d.is_feasible(X)) is feasible
        assert bool(np.all(d.constraint_values(X) <= 0)) is feasible
    # box: a hair outside passes, 1e-6 outside fails
    X = d.join(np.full(n, 8.0 - 0.5 * tolerance(8.0)), np.full(n, 10.0))
    assert d.is_feasible(X)
    X = d.join(np.full(n, 8.0 - 1e-6), np.full(n, 10.0))
    assert not d.is_feasible(X)
    # curvature at the bound exactly
    d = DesignSpace()
    n = d.n_nodes
    Lopt = d.element_length
    H = np.full(n, 20.0)
    H[2] += d.H_curv_max * Lopt**2 / 2
    assert d.is_feasible(d.join(H, np.full(n, 10.0)))
    H[2] += 1e-6
    assert not d.is_feasible(d.join(H, np.full(n, 10.0)))


def test_genome_space_for_one_curve_one_node():
    g = GenomeSpace(curves=(CurveSpec(-15.0, 15.0, None, "x"),), n_nodes=1)
    assert g.n_var == 1 and g.n_constr == 0
    X = np.array([[-15.0], [0.0], [15.0], [15.1]])
    np.testing.assert_array_equal(g.is_feasible(X), [True, True, True, False])
    assert g.constraint_values(X).shape == (4, 0)
    with pytest.raises(ValueError, match="lower < upper"):
        CurveSpec(1.0, 1.0)


# ---- volume fallback ----------------------------------------------------------------------


def test_move_to_volume_hits_the_bound_with_one_t():
    d = DesignSpace()
    rng = np.random.default_rng(7)
    H = rng.uniform(8, 40, (6, d.n_nodes))
    # rows scaled from 30 % to 100 % of the box: some above V_max, some below
    W = 5 + rng.uniform(0, 295, (6, d.n_nodes)) * np.linspace(0.3, 1.0, 6)[:, None]
    V = volume(H, W, d.length)
    H2, W2 = move_to_volume(H, W, d)
    V2 = volume(H2, W2, d.length)
    over = V > d.V_max
    assert over.any() and (~over).any()
    np.testing.assert_allclose(V2[over], d.V_max, rtol=1e-12)
    np.testing.assert_array_equal(H2[~over], H[~over])
    # one t for both curves: F - F_min scales by the same factor
    tH = (H2 - d.H_min) / (H - d.H_min)
    tW = (W2 - d.W_min) / (W - d.W_min)
    for i in np.flatnonzero(over):
        assert np.ptp(tH[i]) < 1e-12 and np.ptp(tW[i]) < 1e-12
        assert tH[i, 0] == pytest.approx(tW[i, 0], rel=1e-12) and 0 < tH[i, 0] < 1
    # box kept, second differences scaled by t <= 1
    assert np.all(d.genome.box_ok(np.stack([H2, W2], -2)))
    np.testing.assert_allclose(
        second_differences(H2, d.length),
        tH[:, :1] * second_differences(H, d.length),
        rtol=1e-9,
        atol=1e-12,
    )


def test_move_to_volume_largest_t_against_bisection():
    # an independent solution of V(t) = V_max by bisection
    d = DesignSpace(n_el_opt=8)
    S = d.nodes
    H, W = 30 + 5 * np.sin(S / 40), 250 - 0.2 * S
    H2, _ = move_to_volume(H, W, d)
    t_ref_lo, t_ref_hi = 0.0, 1.0
    for _ in range(100):
        mid = 0.5 * (t_ref_lo + t_ref_hi)
        Vm = volume(d.H_min + mid * (H - d.H_min), d.W_min + mid * (W - d.W_min), d.length)
        t_ref_lo, t_ref_hi = (mid, t_ref_hi) if Vm <= d.V_max else (t_ref_lo, mid)
    assert (H2[0] - d.H_min) / (H[0] - d.H_min) == pytest.approx(t_ref_lo, rel=1e-12)


# ---- benchmark shapes (docs/model.md §3) -------------------------------------------------


def test_benchmark_profile_formulas():
    L = 200.0
    S = np.array([0.0, 50.0, 100.0, 200.0])
    c, d = 10.0, 0.1
    I_ref = c - d * np.cos(np.pi * S / L) * 100
    np.testing.assert_allclose(benchmark_profile("I", c, d, S, L), I_ref)
    np.testing.assert_allclose(benchmark_profile("II", c, d, S, L), [0.0, 5.0, 10.0, 20.0])
    np.testing.assert_allclose(benchmark_profile("III", c, d, S, L), 10.0)
    np.testing.assert_allclose(benchmark_profile("IV", c, d, S, L), [20.0, 15.0, 10.0, 0.0])
    V_ref = [20.0, 10 + 10 / np.sqrt(2), 10.0, 0.0]
    np.testing.assert_allclose(benchmark_profile("V", c, d, S, L), V_ref, atol=1e-12)
    with pytest.raises(ValueError, match="family"):
        benchmark_profile("VI", c, d, S, L)


@pytest.mark.parametrize("i_w, width", list(enumerate(BENCHMARK_FAMILIES)))
@pytest.mark.parametrize("i_h, height", list(enumerate(BENCHMARK_FAMILIES)))
def test_benchmark_c_H_reproduces_spec_table(i_h, height, i_w, width):
    S, H, W, c_H = benchmark_shape(height, width)
    assert S.shape == H.shape == W.shape == (21,)
    assert round(c_H, 4) == pytest.approx(C_H_TABLE[i_w, i_h], abs=1e-9)
    assert volume(H, W, 200.0) == pytest.approx(7.5e5, rel=1e-13)
    # every width family has lower-surface area 3e4 (trapezoid = exact for linear W)
    assert np.sum((W[1:] + W[:-1]) / 2 * np.diff(S)) == pytest.approx(3e4, rel=1e-13)
    np.testing.assert_allclose(H, benchmark_profile(height, c_H, 0.1, S, 200.0), rtol=1e-14)


def test_benchmark_c_H_needs_the_20_element_mesh():
    # docs/model.md §6: only the 20-element design mesh gives the table to four decimals
    c_fine = benchmark_shape("I", "I", n_el_design=200)[3]
    assert abs(c_fine - 23.3402) > 1e-3


# ---- gradients of the geometric constraints -----------------------------------------------


def _central(f, X, v, h):
    return (f(X + h * v) - f(X - h * v)) / (2.0 * h)


def test_volume_gradient_against_central_differences():
    """Bilinear volume: central differences are exact up to rounding at any step."""
    rng = np.random.default_rng(4)
    space = DesignSpace()
    for _ in range(5):
        X = rng.uniform(space.xl, space.xu)
        g = space.volume_gradient(X)
        for h in (1e-1, 1e-3):
            v = rng.normal(size=X.size)
            fd = _central(space.volume, X, v, h)
            assert fd == pytest.approx(g @ v, rel=1e-10)
    # broadcasting over a batch, and the module function agrees with the method
    Xb = rng.uniform(space.xl, space.xu, size=(3, space.n_var))
    H, W = space.split(Xb)
    np.testing.assert_allclose(space.volume_gradient(Xb),
                               np.concatenate(volume_gradient(H, W, space.length), axis=-1))


def test_curvature_pairs_hold_the_same_feasible_set():
    """The pair form: the larger of each pair is the existing |second difference| entry,
    which keeps its layout."""
    rng = np.random.default_rng(8)
    space = DesignSpace(n_el_opt=20)
    m = space.n_nodes - 2
    X = rng.uniform(space.xl, space.xu, size=(4, space.n_var))
    G = space.constraint_values(X)
    P = space.constraint_values_pairs(X)
    assert P.shape == (4, space.n_constr_pairs) == (4, 1 + 4 * m)
    np.testing.assert_array_equal(P[:, 0], G[:, 0])
    for c in range(2):
        plus = P[:, 1 + 2 * c * m: 1 + (2 * c + 1) * m]
        minus = P[:, 1 + (2 * c + 1) * m: 1 + (2 * c + 2) * m]
        np.testing.assert_allclose(np.maximum(plus, minus), G[:, 1 + c * m: 1 + (c + 1) * m],
                                   rtol=0, atol=1e-15)
    assert np.array_equal(np.all(P <= 0, axis=-1), np.all(G <= 0, axis=-1))


def test_constraint_jacobian_pairs_against_central_differences():
    rng = np.random.default_rng(9)
    space = DesignSpace(n_el_opt=20)
    J0 = space.genome.curvature_pair_jacobian()
    for _ in range(4):
        X = rng.uniform(space.xl, space.xu)
        J = space.constraint_jacobian_pairs(X)
        assert J.shape == (space.n_constr_pairs, space.n_var)
        np.testing.assert_array_equal(J[1:], J0)          # linear: constant rows
        for _ in range(3):
            v = rng.normal(size=X.size)
            fd = _central(space.constraint_values_pairs, X, v, 1e-3)
            np.testing.assert_allclose(fd, J @ v, rtol=1e-8, atol=1e-9 * np.abs(J @ v).max())
    Jb = space.constraint_jacobian_pairs(rng.uniform(space.xl, space.xu, (2, 3, space.n_var)))
    assert Jb.shape == (2, 3, space.n_constr_pairs, space.n_var)


def test_interval_weights_integrate_linear_interpolants_exactly():
    rng = np.random.default_rng(12)
    L, n = 200.0, 11
    S = design_nodes(n - 1, L)
    F = rng.uniform(1.0, 2.0, n)
    for a, b in ((0.0, L), (100.0, L), (37.3, 151.9), (40.0, 40.0)):
        fine = np.linspace(a, b, 200001)
        trapezoid = getattr(np, "trapezoid", None) or np.trapz     # numpy < 2
        ref = trapezoid(np.interp(fine, S, F), fine) if b > a else 0.0
        assert interval_weights(n, L, a, b) @ F == pytest.approx(ref, rel=1e-9, abs=1e-12)
