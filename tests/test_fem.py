"""FE layer: the oracle model's assembled residual and tangent against finite differences,
the reference state, a closed-form beam problem."""

import numpy as np
import pytest

from scipy.linalg import solve_banded

import oracle as vdw
from oracle import BANDWIDTH, apply_dirichlet, band_matvec, band_to_dense, evaluate
from peelshape.fem.model import StripModel, reference_axis


def solve_band_scipy(ab, rhs):
    return solve_banded((BANDWIDTH, BANDWIDTH), ab, rhs)

L = 200.0
H_OF = lambda S: 25.0 + 0.05 * (S - 100.0)
W_OF = lambda S: 150.0 + 0.3 * (S - 100.0)


def _model(n_el=30, **kw):
    return StripModel(np.linspace(0, L, n_el + 1), H_OF, W_OF, contact_start=kw.pop(
        "contact_start", 93.0), **kw)


def _random_state(model, rng):
    """A deformed state whose adhesive part lies within a few nm of the substrate."""
    q = model.q_ref.copy()
    n = model.n_nodes
    q[0::3] += rng.normal(0, 0.2, n)
    q[1::3] += rng.uniform(0.0, 1.5, n)
    q[2::3] += rng.normal(0, 0.03, n)
    return q


def _fd_tangent(model, q, h=1e-6):
    K = np.zeros((model.ndof, model.ndof))
    grad = np.zeros(model.ndof)
    for j in range(model.ndof):
        dq = np.zeros(model.ndof)
        dq[j] = h
        a, b = evaluate(model, q + dq, False), evaluate(model, q - dq, False)
        K[:, j] = (a[2] - b[2]) / (2 * h)
        grad[j] = (a[0] + a[1] - b[0] - b[1]) / (2 * h)
    return K, grad


@pytest.mark.parametrize("E", [1.0, 1e-6], ids=["beam-dominated", "adhesion-dominated"])
@pytest.mark.parametrize("mode", ["potential", "no_moment", "lever_arm"])
@pytest.mark.parametrize("law", ["exact", "thick"])
def test_assembled_tangent_matches_finite_differences(law, mode, E):
    rng = np.random.default_rng(7)
    # contact_start = 93 splits an element: the clipped quadrature is exercised too
    model = _model(E=E, section_law=law, contact_forces=mode)
    for _ in range(2):
        q = _random_state(model, rng)
        e_int, e_adh, R, ab = evaluate(model, q)
        K_fd, grad = _fd_tangent(model, q)
        K = band_to_dense(ab)
        assert np.abs(K - K_fd).max() <= 1e-6 * np.abs(K_fd).max()
        if mode == "potential":
            # the residual is the gradient of the total energy, the tangent symmetric
            assert np.abs(R - grad).max() <= 1e-6 * np.abs(R).max()
            assert np.abs(K - K.T).max() <= 1e-10 * np.abs(K).max()
        v = rng.normal(size=model.ndof)
        np.testing.assert_allclose(band_matvec(ab, v), K @ v, rtol=1e-10,
                                   atol=1e-12 * np.abs(K).max())


def test_reference_state():
    # zero strain in the reference state, with its curved axis
    model = _model(contact_start=100.0, section_law="thick")
    from peelshape.physics import beam
    s = beam.strains(model.element_dofs(model.q_ref), model.length) - model.ref_strain
    assert np.abs(s).max() < 1e-15
    # lower surface flat at r_eq, arc length of the axis = S
    low = model.lower_surface(model.q_ref)
    np.testing.assert_allclose(low[:, 1], model.r_eq, atol=1e-13)
    X, Y = model.q_ref[0::3], model.q_ref[1::3]
    np.testing.assert_allclose(np.hypot(np.diff(X), np.diff(Y)), model.length, rtol=1e-14)
    assert X[-1] < L
    # thick law: zero force and zero moment there
    _, e_adh, R, _ = evaluate(model, model.q_ref)
    # round-off of p(r_eq) ~ 0 times W: far below the Newton tolerance 1e-7
    assert np.abs(R).max() < 1e-10
    w = vdw.work_of_adhesion(0.05, 0.4)
    A_c = 100 * 150.0 + 0.3 * (200**2 - 100**2) / 2 - 0.3 * 100 * 100
    assert e_adh == pytest.approx(-w * A_c, rel=1e-12)


def test_exact_law_reference_residual():
    # the exact law counts the far edge: a repulsive force W p(r_eq + H) per length
    H, W = 25.0, 150.0
    model = StripModel(np.linspace(0, L, 41), lambda S: np.full_like(S, H),
                       lambda S: np.full_like(S, W), contact_start=100.0)
    _, _, R, _ = evaluate(model, model.q_ref)
    p_far = vdw.pressure_derivatives(np.array([model.r_eq + H]), 0.05, 0.4, 0)[0][0]
    assert -W * p_far == pytest.approx(2.5e-5, rel=0.05)       # docs/model.md §2
    # total vertical force on the strip, -sum(R_y), equals the closed form over L_c = 100
    assert -R[1::3].sum() == pytest.approx(-W * p_far * 100.0, abs=1e-10)
    assert np.abs(R[0::3]).max() < 1e-14


def test_steep_height_is_rejected():
    with pytest.raises(ValueError, match="dH/dS"):
        reference_axis(np.array([0.0, 1.0, 2.0]), np.array([10.0, 12.5, 12.0]), 0.3)


def _cantilever_tip(n_el, M_frac=1.0):
    """Clamped at S = 0, end moment M = pi EI / L (rolls into a half circle)."""
    H, W = 2.0, 1.0
    model = StripModel(np.linspace(0, L, n_el + 1), lambda S: np.full_like(S, H),
                       lambda S: np.full_like(S, W), contact_start=None)
    EI = H**3 * W / 12
    M = M_frac * np.pi * EI / L
    fixed = [0, 1, 2]
    q = model.q_ref.copy()
    f_ext = np.zeros(model.ndof)
    for lam in np.linspace(0, 1, 21)[1:]:
        f_ext[-1] = lam * M
        for _ in range(30):
            _, _, R, ab = evaluate(model, q)
            r = R - f_ext
            r[fixed] = 0.0
            if np.abs(r).max() < 1e-11:
                break
            q = q + solve_band_scipy(apply_dirichlet(ab, fixed), -r)
        else:
            raise AssertionError("cantilever Newton did not converge")
    Rad = EI / M
    exact = np.array([Rad * np.sin(L / Rad), Rad * (1 - np.cos(L / Rad))])
    tip = np.array([q[-3] - q[0], q[-2] - q[1]])
    # rotation of the tip section is exact for the 1-point rule: theta = M L / EI
    assert q[-1] == pytest.approx(M * L / EI, rel=1e-7)
    return np.linalg.norm(tip - exact)


def test_cantilever_end_moment_converges_at_rate_two():
    n = np.array([10, 20, 40, 80])
    err = np.array([_cantilever_tip(k) for k in n])
    rate = -np.polyfit(np.log(L / n) * -1, np.log(err), 1)[0]
    assert rate == pytest.approx(2.0, abs=0.05)
    assert err[-1] < 0.05  # tip of a half circle of radius 63.7, 80 elements


def test_reference_axis_derivative_against_central_differences():
    from peelshape.fem.model import reference_axis, reference_axis_derivative

    rng = np.random.default_rng(22)
    S = np.linspace(0.0, 200.0, 21)
    H = 25.0 + 8.0 * np.sin(S / 30.0)
    r_eq = vdw.equilibrium_gap(0.4)
    dY, dX, dX_ddY = reference_axis_derivative(S, H, r_eq)
    X, Y, _ = reference_axis(S, H, r_eq)
    np.testing.assert_allclose(dY, np.diff(Y), rtol=1e-14)
    np.testing.assert_allclose(dX, np.diff(X), rtol=1e-14)
    v, h = rng.normal(size=S.size), 1e-5
    Xp, Yp, _ = reference_axis(S, H + h * v, r_eq)
    Xm, Ym, _ = reference_axis(S, H - h * v, r_eq)
    np.testing.assert_allclose((Yp - Ym) / (2 * h), 0.5 * v, rtol=1e-8)
    d_dY = 0.5 * np.diff(v)
    np.testing.assert_allclose(np.diff(Xp - Xm) / (2 * h), dX_ddY * d_dY, rtol=1e-6,
                               atol=1e-12)
