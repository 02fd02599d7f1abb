"""The compiled fast path against the plain numpy path (same physics, same answers)."""

import numpy as np
import pytest

from peelshape import PeelSetup, Strip, simulate
from peelshape.fem import fast
from peelshape.fem.model import BANDWIDTH, StripModel, band_to_dense
from peelshape.studies.benchmark import benchmark_setup

L = 200.0


def _fast_dense(ab16):
    """Dense matrix of the fast path's band storage ab[j, KV + i - j]."""
    n = ab16.shape[0]
    K = np.zeros((n, n))
    for j in range(n):
        for i in range(max(0, j - BANDWIDTH), min(n, j + BANDWIDTH + 1)):
            K[i, j] = ab16[j, fast.KV + i - j]
    return K


@pytest.mark.parametrize("mode", ["potential", "no_moment", "lever_arm"])
@pytest.mark.parametrize("law", ["exact", "thick"])
def test_residual_and_tangent_match_the_plain_path(law, mode):
    rng = np.random.default_rng(11)
    # the cut-off window [2, 4] is crossed by the random states: both paths must fade alike
    model = StripModel(np.linspace(0, L, 41), lambda S: 25.0 + 0.05 * (S - 100.0),
                       lambda S: 150.0 + 0.3 * (S - 100.0), contact_start=93.0,
                       section_law=law, contact_forces=mode, cutoff=4.0)
    arrays, params = fast.model_arrays(model), fast.law_parameters(model)
    R = np.empty(model.ndof)
    ab = np.empty((model.ndof, fast.NROWS))
    K4 = fast.workspace(arrays)
    for _ in range(5):
        q = model.q_ref.copy()
        q[0::3] += rng.normal(0, 0.2, model.n_nodes)
        q[1::3] += rng.uniform(0.0, 4.0, model.n_nodes)
        q[2::3] += rng.normal(0, 0.05, model.n_nodes)
        e_int, e_adh, R_ref, ab_ref = model.evaluate(q)
        f_int, f_adh = fast.assemble(q, arrays, params, True, R, ab, K4)
        assert f_int == pytest.approx(e_int, rel=1e-12)
        assert f_adh == pytest.approx(e_adh, rel=1e-12, abs=1e-14)
        np.testing.assert_allclose(R, R_ref, rtol=1e-10, atol=1e-11 * np.abs(R_ref).max())
        K_ref = band_to_dense(ab_ref)
        np.testing.assert_allclose(_fast_dense(ab), K_ref, rtol=1e-10,
                                   atol=1e-11 * np.abs(K_ref).max())
        # residual only: same R, tangent untouched
        fast.assemble(q, arrays, params, False, R, ab, K4)
        np.testing.assert_allclose(R, R_ref, rtol=1e-10, atol=1e-11 * np.abs(R_ref).max())


@pytest.mark.parametrize("mode", ["potential", "lever_arm"])
def test_near_horizontal_sections_take_the_series_branch(mode):
    """Sections turned by ~90 degrees (|H cos theta| < 1e-2 y): the vectorised closed form
    is not used there (it divides by H cos theta); the kernel must redo them with the
    series of line_potential, as the plain path does."""
    rng = np.random.default_rng(5)
    model = StripModel(np.linspace(0, L, 41), lambda S: 25.0 + 0.0 * S,
                       lambda S: 150.0 + 0.0 * S, contact_start=93.0, section_law="exact",
                       contact_forces=mode, cutoff=20.0)
    arrays, params = fast.model_arrays(model), fast.law_parameters(model)
    R = np.empty(model.ndof)
    ab = np.empty((model.ndof, fast.NROWS))
    work = fast.workspace(arrays)
    q = model.q_ref.copy()
    q[1::3] += rng.uniform(1.0, 3.0, model.n_nodes)
    q[2::3] = np.where(rng.random(model.n_nodes) < 0.5,
                       0.5 * np.pi - rng.uniform(0.0, 2e-4, model.n_nodes), 0.01)
    y = 0.5 * (q[1::3][:-1] + q[1::3][1:])
    c = np.cos(0.5 * (q[2::3][:-1] + q[2::3][1:]))
    assert np.any(np.abs(25.0 * c) < 1e-2 * y)        # the branch is taken somewhere
    e_int, e_adh, R_ref, ab_ref = model.evaluate(q)
    f_int, f_adh = fast.assemble(q, arrays, params, True, R, ab, work)
    assert f_adh == pytest.approx(e_adh, rel=1e-12)
    np.testing.assert_allclose(R, R_ref, rtol=1e-10, atol=1e-11 * np.abs(R_ref).max())
    K_ref = band_to_dense(ab_ref)
    np.testing.assert_allclose(_fast_dense(ab), K_ref, rtol=1e-10,
                               atol=1e-11 * np.abs(K_ref).max())
    assert np.all(np.isfinite(R))
    assert np.all(np.isfinite(ab[:, fast.KV - fast.KL:fast.KV + fast.KL + 1]))  # the band


@pytest.mark.parametrize("law", ["exact", "thick"])
def test_symmetric_storage_holds_the_lower_band_bit_for_bit(law):
    """Potential forces: the tangent in symmetric storage is the general band's lower half,
    exactly (the same additions in the same order), Dirichlet rows included."""
    rng = np.random.default_rng(7)
    model = StripModel(np.linspace(0, L, 41), lambda S: 25.0 + 0.05 * (S - 100.0),
                       lambda S: 150.0 + 0.3 * (S - 100.0), contact_start=93.0,
                       section_law=law, contact_forces="potential", cutoff=4.0)
    arrays, params = fast.model_arrays(model), fast.law_parameters(model)
    n = model.ndof
    R, R2 = np.empty(n), np.empty(n)
    ab, sb = np.empty((n, fast.NROWS)), np.empty((n, fast.NSYM))
    work = fast.workspace(arrays)
    fixed = np.array([0, 1, 2, n - 2])
    for _ in range(4):
        q = model.q_ref.copy()
        q[1::3] += rng.uniform(0.0, 4.0, model.n_nodes)
        q[2::3] += rng.normal(0, 0.05, model.n_nodes)
        e1 = fast.assemble(q, arrays, params, True, R, ab, work)
        e2 = fast.assemble(q, arrays, params, True, R2, sb, work)
        assert e1 == e2 and np.array_equal(R, R2)
        K = _fast_dense(ab)
        assert np.array_equal(K, K.T)
        for A in (ab, sb):
            fast.apply_dirichlet(A, fixed)
        for j in range(n):
            for i in range(fast.NSYM):
                assert sb[j, i] == (ab[j, fast.KV + i] if j + i < n else 0.0)
        # and back: the general band rebuilt from the symmetric storage
        ag = np.full((n, fast.NROWS), np.nan)
        fast.expand_symmetric(sb, ag)
        band = slice(fast.KV - fast.KL, fast.KV + fast.KL + 1)
        assert np.array_equal(ag[:, band], ab[:, band])


def test_indefinite_symmetric_tangent_falls_back_to_lu():
    """_factor in symmetric storage: LDL^T on a positive definite matrix (kind 1), and on an
    indefinite one the pivoted LU of the rebuilt general band (kind 3); both solve."""
    from peelshape.solve import fast as driver
    rng = np.random.default_rng(9)
    n = 50
    for shift, kind in ((8.0, 1), (-0.3, 3)):
        K = np.zeros((n, n))
        for d in range(1, BANDWIDTH + 1):
            v = rng.normal(size=n - d)
            K += np.diag(v, d) + np.diag(v, -d)
        K += np.diag(np.full(n, shift) + rng.uniform(0, 0.1, n))
        fixed = np.array([0, 1])
        K[fixed, :] = 0.0
        K[:, fixed] = 0.0
        K[fixed, fixed] = 1.0
        assert (np.linalg.eigvalsh(K).min() > 0) == (kind == 1)
        sb = np.zeros((n, fast.NSYM))
        for j in range(n):
            for i in range(min(fast.NSYM, n - j)):
                sb[j, i] = K[j + i, j]
        abw, ag, ipiv = np.empty_like(sb), np.empty((n, fast.NROWS)), np.empty(n, np.int64)
        got = driver._factor(sb, fixed, ipiv, abw, ag)
        assert got == kind
        b = rng.normal(size=n)
        b[fixed] = 0.0
        x = b.copy()
        assert driver._subst(sb, ag, x, ipiv, got)
        np.testing.assert_allclose(x, np.linalg.solve(K, b), rtol=1e-9, atol=1e-11)


@pytest.mark.parametrize("symmetric", [True, False])
def test_band_solvers(symmetric):
    rng = np.random.default_rng(3)
    n = 60
    K = np.zeros((n, n))
    for d in range(-BANDWIDTH, BANDWIDTH + 1):
        K += np.diag(rng.normal(size=n - abs(d)), d)
    K += np.diag(np.full(n, 8.0))
    if symmetric:
        K = 0.5 * (K + K.T)
    ab = np.zeros((n, fast.NROWS))
    for j in range(n):
        for i in range(max(0, j - BANDWIDTH), min(n, j + BANDWIDTH + 1)):
            ab[j, fast.KV + i - j] = K[i, j]
    b = rng.normal(size=n)
    x_ref = np.linalg.solve(K, b)
    lu, x = ab.copy(), b.copy()
    ipiv = np.empty(n, np.int64)
    assert fast.lu_factor(lu, ipiv) and fast.lu_subst(lu, x, ipiv)
    np.testing.assert_allclose(x, x_ref, rtol=1e-10, atol=1e-12)
    if symmetric:
        ld, x = ab.copy(), b.copy()
        assert fast.ldlt_factor(ld) and fast.ldlt_subst(ld, x)
        np.testing.assert_allclose(x, x_ref, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("shape", [("III", "III"), ("V", "I"), ("I", "I")])
def test_fast_peel_gives_the_plain_answers(shape):
    setup = benchmark_setup(*shape)[0]
    plain = simulate(setup.with_options(backend="numpy"))
    quick = simulate(setup.with_options(backend="numba"))
    assert quick.status == plain.status == "detached"
    for name in ("external_work", "max_internal_energy", "contact_energy", "u_detach",
                 "max_peel_force"):
        assert getattr(quick, name) == pytest.approx(getattr(plain, name), rel=2e-3), name
    # the same algorithm: same path, to round-off
    assert quick.n_steps == plain.n_steps
    assert quick.external_work == pytest.approx(plain.external_work, rel=1e-9)


@pytest.mark.parametrize("points", [2, 3, 8])
def test_extrapolation_orders_agree(points):
    """Every order of the extrapolating predictor: fast and plain take the same path, and
    the answer does not depend on the order beyond the Newton tolerance."""
    setup = PeelSetup(Strip.uniform()).with_options(extrapolation_points=points)
    plain = simulate(setup.with_options(backend="numpy"))
    quick = simulate(setup)
    default = simulate(PeelSetup(Strip.uniform()))
    assert (quick.n_steps, quick.n_newton) == (plain.n_steps, plain.n_newton)
    assert quick.external_work == pytest.approx(plain.external_work, rel=1e-9)
    assert quick.external_work == pytest.approx(default.external_work, rel=1e-6)
    assert quick.max_internal_energy == pytest.approx(default.max_internal_energy, rel=1e-6)


@pytest.mark.parametrize("bad", [1, 9, 2.5, True])
def test_extrapolation_points_out_of_range(bad):
    with pytest.raises(ValueError, match="solver.extrapolation_points"):
        PeelSetup(Strip.uniform()).with_options(extrapolation_points=bad)


def test_fast_budgets_and_snapshots():
    s = PeelSetup(Strip.uniform(), backend="numba", snapshot_u=(10.0, 30.0))
    r = simulate(s)
    assert [round(x.u) for x in r.snapshots] == [10, 30]
    plain = simulate(s.with_options(backend="numpy"))
    np.testing.assert_allclose(r.snapshots[1].axis, plain.snapshots[1].axis, atol=1e-8)
    f = simulate(s.with_options(u_max=10.0))
    assert f.status == "failed" and "u_max" in f.reason
    f = simulate(s.with_options(max_newton=100))
    assert f.status == "failed" and "Newton budget" in f.reason


def test_vectorised_sincos_is_within_one_ulp_of_libm():
    rng = np.random.default_rng(2)
    k = np.arange(-40, 41)
    t = np.concatenate([rng.uniform(-60.0, 60.0, 20000), rng.normal(0.0, 1e-3, 1000),
                        k * np.pi / 4, k * np.pi / 2 + 1e-12, [0.0, -0.0, 1e-300, 1e4]])
    c, s = np.empty_like(t), np.empty_like(t)
    fast.sincos_rows(t, c, s, t.size)
    for got, ref in ((c, np.cos(t)), (s, np.sin(t))):
        ulp = np.spacing(np.maximum(np.abs(ref), 1e-300))
        assert np.all(np.abs(got - ref) <= np.maximum(ulp, 1.2e-16)), np.abs(got - ref).max()
    assert np.mean(c == np.cos(t)) > 0.8
