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
    K4 = np.empty((4, 4))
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
