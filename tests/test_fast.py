"""The compiled kernels against the numpy oracle (tests/oracle.py) and finite differences; the
band solvers; the peel against tightly converged runs of the same model."""

import numpy as np
import pytest

from peelshape import PeelSetup, Strip, simulate
from peelshape.fem import fast
from oracle import BANDWIDTH, band_to_dense, evaluate
from peelshape.fem.model import StripModel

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
        e_int, e_adh, R_ref, ab_ref = evaluate(model, q)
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
    e_int, e_adh, R_ref, ab_ref = evaluate(model, q)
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
    from peelshape.solve import driver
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


@pytest.mark.parametrize("points", [2, 3, 8])
def test_extrapolation_orders_agree(points):
    """Every order of the extrapolating predictor gives the answer of the default order
    within the accuracy (the steps differ, the states are equilibria all the same)."""
    quick = simulate(PeelSetup(Strip.uniform()).with_options(extrapolation_points=points))
    default = simulate(PeelSetup(Strip.uniform()))
    for name in ("external_work", "max_internal_energy", "u_detach", "max_peel_force"):
        assert getattr(quick, name) == pytest.approx(getattr(default, name), rel=5e-4), name


@pytest.mark.parametrize("bad", [1, 9, 2.5, True])
def test_extrapolation_points_out_of_range(bad):
    with pytest.raises(ValueError, match="solver.extrapolation_points"):
        PeelSetup(Strip.uniform()).with_options(extrapolation_points=bad)


def test_fast_budgets_and_snapshots():
    s = PeelSetup(Strip.uniform(), snapshot_u=(10.0, 30.0))
    r = simulate(s)
    # the first equilibrium at or beyond each lift
    assert [x.u >= u for x, u in zip(r.snapshots, (10.0, 30.0))] == [True, True]
    for x in r.snapshots:
        assert x.u in set(r.u)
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


def _peel_states(law, mode, us, cutoff=8.0):
    """Real peel states of a thin uniform strip (H 8, W 150) at the lifts ``us`` (its own
    path for each law and force mode): large rotations near the lifted end, parts beyond
    the adhesion cut-off and in its fade window."""
    setup = PeelSetup(Strip.uniform(height=8.0), snapshot_u=us).with_options(
        section_law=law, contact_forces=mode, cutoff=cutoff, contact_length=150.0)
    r = simulate(setup)
    from peelshape.simulate import build_model
    model = build_model(setup)
    states = []
    for sn in r.snapshots:
        q = np.empty(model.ndof)
        q[0::3], q[1::3], q[2::3] = sn.axis[:, 0], sn.axis[:, 1], sn.rotation
        states.append(q)
    return model, states


@pytest.mark.parametrize("law, mode", [("exact", "potential"), ("exact", "no_moment"),
                                       ("exact", "lever_arm"), ("thick", "potential"),
                                       ("thick", "lever_arm")])
def test_tangent_against_finite_differences_at_peel_states(law, mode):
    """The compiled tangent is the derivative of the compiled residual (central differences,
    every dof) at states of a real peel: rotations up to 1.3 rad, adhesion points in contact,
    in the fade window [cutoff/2, cutoff] = [4, 8] and beyond it."""
    model, states = _peel_states(law, mode, (40.0, 100.0))
    arrays, params = fast.model_arrays(model), fast.law_parameters(model)
    n = model.ndof
    work = fast.workspace(arrays)
    R, Rp, Rm = np.empty(n), np.empty(n), np.empty(n)
    ab = np.empty((n, fast.NROWS))
    scratch = np.empty((n, fast.NROWS))
    pts = model.points
    seen = np.zeros(3, bool)
    for q in states:
        y = pts.shape[:, 0] * q[3 * pts.element + 1] + pts.shape[:, 1] * q[3 * pts.element + 4]
        d = y - 0.5 * pts.H
        seen |= [np.any(d < 1.0), np.any((d > 4.0) & (d < 8.0)), np.any(d > 8.0)]
        fast.assemble(q, arrays, params, True, R, ab, work)
        K = _fast_dense(ab)
        h = 1e-6
        K_fd = np.zeros((n, n))
        for j in range(n):
            qp, qm = q.copy(), q.copy()
            qp[j] += h
            qm[j] -= h
            fast.assemble(qp, arrays, params, False, Rp, scratch, work)
            fast.assemble(qm, arrays, params, False, Rm, scratch, work)
            K_fd[:, j] = (Rp - Rm) / (2 * h)
        err = np.abs(K - K_fd).max() / np.abs(K_fd).max()
        assert err < 1e-7, err
        # columns of the adhesive dofs alone (where the law is stiff): the same, relatively
        cols = np.unique(3 * pts.element[d < 1.0] + 1)
        sub = np.abs(K[:, cols] - K_fd[:, cols]).max() / np.abs(K_fd[:, cols]).max()
        assert sub < 1e-6, sub
        if mode == "potential":
            assert np.abs(K - K.T).max() <= 1e-12 * np.abs(K).max()
    assert np.abs(states[-1][2::3]).max() > 1.0                 # large rotations
    assert seen.all(), seen          # in contact, in the fade window, beyond the cut-off


def test_callable_strip_needs_no_second_compile():
    """A strip given by functions peels with the kernels compiled for nodal strips (its
    arrays are writable C copies: read-only views made numba specialise every kernel)."""
    from peelshape.solve import driver
    simulate(PeelSetup(Strip.uniform()).with_options(n_elements=40))
    before = {k: len(f.signatures) for k, f in vars(driver).items()
              if hasattr(f, "signatures")}
    simulate(PeelSetup(Strip(lambda S: np.broadcast_to(25.0, np.shape(S)),
                             lambda S: np.broadcast_to(150.0, np.shape(S)))).with_options(
        n_elements=40))
    after = {k: len(f.signatures) for k, f in vars(driver).items() if hasattr(f, "signatures")}
    assert after == before


CACHE_PROBE = """
import json, sys
from peelshape import PeelSetup, Strip, simulate
r = simulate(PeelSetup(Strip.uniform()).with_options(n_elements=40))
print(json.dumps([r.external_work, r.n_newton]))
"""


@pytest.mark.slow
def test_an_edited_constant_changes_the_next_result(tmp_path):
    """The compiled cache is keyed on the content of every compiled file: a constant edited
    in the kernels' module of a copy of the package changes the next peel's result, driver
    included, without deleting any cache by hand."""
    import json
    import shutil
    import subprocess
    import sys
    from pathlib import Path

    import peelshape
    src = Path(peelshape.__file__).parent
    pkg = tmp_path / "peelshape"
    shutil.copytree(src, pkg, ignore=shutil.ignore_patterns("__pycache__"))
    env = {"PYTHONPATH": str(tmp_path), "PATH": "/usr/bin:/bin"}
    import os
    env = {**os.environ, **env}
    env.pop("NUMBA_CACHE_DIR", None)

    def peel():
        out = subprocess.run([sys.executable, "-c", CACHE_PROBE], env=env, capture_output=True,
                             text=True, timeout=600, check=True)
        return json.loads(out.stdout.strip().splitlines()[-1])

    first = peel()
    assert peel() == first                    # cached: the same answer
    # only the kernels' module changes: the driver, compiled from solve/driver.py and
    # cached under numba's own key for that file, inlines them (numba alone would load the
    # stale driver here)
    fast_py = pkg / "fem" / "fast.py"
    text = fast_py.read_text()
    assert "_SERIES_SWITCH = 1e-2" in text
    fast_py.write_text(text.replace("_SERIES_SWITCH = 1e-2", "_SERIES_SWITCH = 1e3"))
    second = peel()
    assert second != first                    # the series everywhere: another answer
    assert not any(p.name.endswith(".nbi") and p.stat().st_size == 0
                   for p in pkg.rglob("*"))
