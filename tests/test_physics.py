"""Pointwise physics of the numpy oracle (tests/oracle.py): the van der Waals law, section
potentials, beam element terms, against finite differences and closed forms.  The compiled
kernels are checked against this oracle in test_fast.py."""

import numpy as np
import pytest

import oracle as vdw
from peelshape.physics import beam

AH, R0 = 0.05, 0.4
R_EQ = vdw.equilibrium_gap(R0)
W_ADH = vdw.work_of_adhesion(AH, R0)


def test_equilibrium_gap_and_work_of_adhesion():
    assert abs(vdw.pressure_derivatives(np.array([R_EQ]), AH, R0, 0)[0][0]) < 1e-14
    # w_adh = -gamma(r_eq), closed form of docs/model.md §2
    assert vdw.surface_energy(R_EQ, AH, R0) == pytest.approx(-W_ADH, rel=1e-14)
    assert W_ADH == pytest.approx(15 ** (1 / 3) * AH / (16 * np.pi * R0**2), rel=1e-15)


@pytest.mark.parametrize("r, share, half_unit",
                         [(1.0, 0.086, 0.0005), (4.0, 0.005, 0.0005), (10.0, 0.0009, 0.00005)])
def test_adhesion_tail(r, share, half_unit):
    # docs/model.md §6: |gamma(r)| / w_adh is 8.6 % at 1 nm, 0.5 % at 4 nm, 0.09 % at 10 nm
    # (compared at the precision quoted).
    got = abs(vdw.surface_energy(r, AH, R0)) / W_ADH
    assert abs(got - share) <= half_unit


def test_pressure_derivatives_by_finite_differences():
    r = np.linspace(0.2, 3.0, 17)
    d = vdw.pressure_derivatives(r, AH, R0, order=6)
    h = 1e-5 * r
    for k in range(6):
        up = vdw.pressure_derivatives(r + h, AH, R0, order=k)[k]
        dn = vdw.pressure_derivatives(r - h, AH, R0, order=k)[k]
        np.testing.assert_allclose((up - dn) / (2 * h), d[k + 1], rtol=1e-6)
    # gamma' = -p
    g = lambda x: vdw.surface_energy(x, AH, R0)
    np.testing.assert_allclose((g(r + h) - g(r - h)) / (2 * h), -d[0], rtol=1e-7, atol=1e-12)


def _fd_check(law, y, t, H, W, rtol):
    out = vdw.line_potential(y, t, H, W, AH, R0, law)
    phi, py, pt, pyy, pyt, ptt = out
    hy, ht = 1e-6, 1e-6
    f = lambda a, b: vdw.line_potential(a, b, H, W, AH, R0, law)
    up_y, dn_y = f(y + hy, t), f(y - hy, t)
    up_t, dn_t = f(y, t + ht), f(y, t - ht)
    scale = lambda a: np.abs(a).max() + 1e-300
    for got, fd in [(py, (up_y[0] - dn_y[0]) / (2 * hy)), (pt, (up_t[0] - dn_t[0]) / (2 * ht)),
                    (pyy, (up_y[1] - dn_y[1]) / (2 * hy)), (pyt, (up_t[1] - dn_t[1]) / (2 * ht)),
                    (ptt, (up_t[2] - dn_t[2]) / (2 * ht))]:
        assert np.abs(got - fd).max() / scale(fd) < rtol


@pytest.mark.parametrize("law", ["exact", "thick"])
def test_line_potential_derivatives(law):
    rng = np.random.default_rng(1)
    m = 200
    H = rng.uniform(8, 40, m)
    W = rng.uniform(5, 300, m)
    t = rng.uniform(-1.2, 1.2, m)
    # lower edge between 0.6 r_eq and 3 nm above the substrate
    r1 = rng.uniform(0.6 * R_EQ, 3.0, m)
    y = r1 + 0.5 * H * np.cos(t)
    _fd_check(law, y, t, H, W, rtol=2e-6)


def test_exact_law_near_ninety_degrees():
    """Series branch: continuous with the closed form, FD-consistent, right limit."""
    H, W = np.full(5, 25.0), np.full(5, 150.0)
    y = np.full(5, 1.3)
    # |H cos t| / y from 1e-6 to 5e-2: both sides of the series switch (1e-2)
    ratios = np.array([1e-6, 1e-3, 0.0099, 0.0101, 0.05])
    t = np.arccos(ratios * y / H)
    _fd_check("exact", y, t, H, W, rtol=5e-5)
    below = vdw.line_potential(y[2:3], t[2:3], H[:1], W[:1], AH, R0, "exact")
    above = vdw.line_potential(y[3:4], t[3:4], H[:1], W[:1], AH, R0, "exact")
    for a, b in zip(below, above):
        assert abs(a[0] - b[0]) <= 0.05 * abs(a[0]) + 1e-12
    # cos(theta) -> 0: phi -> W H p(y) (docs/model.md §2)
    p = vdw.pressure_derivatives(y[:1], AH, R0, 0)[0]
    phi = vdw.line_potential(y[:1], np.array([np.pi / 2]), H[:1], W[:1], AH, R0, "exact")[0]
    assert phi[0] == pytest.approx(W[0] * H[0] * p[0], rel=1e-12)


def test_laws_agree_for_thick_sections_near_contact():
    # The far edge of a 25 nm section contributes ~(r0/H)^2 relative: the laws differ little.
    y, t = np.array([R_EQ + 12.5]), np.array([0.0])
    H, W = np.array([25.0]), np.array([150.0])
    thick = vdw.line_potential(y, t, H, W, AH, R0, "thick")[0]
    exact = vdw.line_potential(y, t, H, W, AH, R0, "exact")[0]
    assert thick[0] == pytest.approx(-W[0] * W_ADH, rel=1e-12)
    assert exact[0] == pytest.approx(thick[0], rel=1e-3)


@pytest.mark.parametrize("mode", ["potential", "no_moment", "lever_arm"])
@pytest.mark.parametrize("law", ["exact", "thick"])
def test_point_force_tangents(law, mode):
    rng = np.random.default_rng(2)
    m = 50
    H, W = rng.uniform(8, 40, m), rng.uniform(5, 300, m)
    t = rng.uniform(-0.8, 0.8, m)
    y = rng.uniform(0.7 * R_EQ, 2.0, m) + 0.5 * H * np.cos(t)
    _, f, k = vdw.point_forces(y, t, H, W, AH, R0, law, mode)
    h = 1e-7
    for j, (dy, dt) in enumerate([(h, 0.0), (0.0, h)]):
        up = vdw.point_forces(y + dy, t + dt, H, W, AH, R0, law, mode)[1]
        dn = vdw.point_forces(y - dy, t - dt, H, W, AH, R0, law, mode)[1]
        fd = (up - dn) / (2 * h)
        np.testing.assert_allclose(k[:, :, j], fd, rtol=1e-5, atol=1e-6 * np.abs(fd).max())
    if mode == "potential":
        np.testing.assert_allclose(k[:, 0, 1], k[:, 1, 0])
    if mode == "no_moment":
        assert np.all(f[:, 1] == 0)


def test_beam_strains_reference_and_rigid_motion():
    rng = np.random.default_rng(3)
    n = 30
    length = rng.uniform(0.5, 2.0, n)
    # straight stress-free elements along x: zero strain
    qe = np.zeros((n, 6))
    qe[:, 3] = length
    np.testing.assert_allclose(beam.strains(qe, length), 0.0, atol=1e-15)
    # a rigid motion of arbitrary deformed elements leaves the strains unchanged
    qe = rng.normal(0, 0.1, (n, 6))
    qe[:, 3] += length
    base = beam.strains(qe, length)
    a, c = 0.7, np.array([3.0, -2.0])
    Rm = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    moved = qe.copy()
    for node in (0, 3):
        moved[:, node:node + 2] = qe[:, node:node + 2] @ Rm.T + c
        moved[:, node + 2] = qe[:, node + 2] + a
    np.testing.assert_allclose(beam.strains(moved, length), base, atol=1e-13)


def test_beam_element_derivatives():
    rng = np.random.default_rng(4)
    n = 20
    length = rng.uniform(0.5, 2.0, n)
    D = beam.section_stiffness(rng.uniform(8, 40, n), rng.uniform(5, 300, n))
    ref = rng.normal(0, 0.01, (n, 3))
    qe = rng.normal(0, 0.2, (n, 6))
    qe[:, 3] += length
    e, f, K = vdw.element_terms(qe, length, D, ref)
    h = 1e-6
    for j in range(6):
        dq = np.zeros((n, 6))
        dq[:, j] = h
        ep, fp, _ = vdw.element_terms(qe + dq, length, D, ref)
        em, fm, _ = vdw.element_terms(qe - dq, length, D, ref)
        np.testing.assert_allclose(f[:, j], (ep - em) / (2 * h), rtol=1e-6,
                                   atol=1e-7 * np.abs(f).max())
        np.testing.assert_allclose(K[:, :, j], (fp - fm) / (2 * h), rtol=1e-6,
                                   atol=1e-7 * np.abs(K).max())
    np.testing.assert_allclose(K, np.transpose(K, (0, 2, 1)), rtol=1e-12, atol=1e-9)


def test_cutoff_factor_is_c2_and_consistent():
    d = np.linspace(4.0, 22.0, 2001)
    chi, dchi, ddchi = vdw.cutoff_factor(d, 10.0, 20.0)
    assert chi[0] == 1.0 and chi[-1] == 0.0
    h = 1e-6
    up, dn = vdw.cutoff_factor(d + h, 10.0, 20.0), vdw.cutoff_factor(d - h, 10.0, 20.0)
    np.testing.assert_allclose(dchi, (up[0] - dn[0]) / (2 * h), atol=1e-8)
    np.testing.assert_allclose(ddchi, (up[1] - dn[1]) / (2 * h), atol=1e-7)
    # C^2: derivatives vanish at both ends of the fade
    ends = vdw.cutoff_factor(np.array([10.0, 20.0]), 10.0, 20.0)
    np.testing.assert_allclose(ends[1], 0.0, atol=1e-15)
    np.testing.assert_allclose(ends[2], 0.0, atol=1e-15)


@pytest.mark.parametrize("law", ["exact", "thick"])
def test_point_force_tangents_with_cutoff(law):
    rng = np.random.default_rng(5)
    m = 60
    H, W = rng.uniform(8, 40, m), rng.uniform(5, 300, m)
    t = rng.uniform(-0.8, 0.8, m)
    y = rng.uniform(3.0, 12.0, m) + 0.5 * H      # across the fade window [4, 8]
    cut = (4.0, 8.0)
    phi, f, k = vdw.point_forces(y, t, H, W, AH, R0, law, "potential", cut)
    h = 1e-6
    up = vdw.point_forces(y + h, t, H, W, AH, R0, law, "potential", cut)
    dn = vdw.point_forces(y - h, t, H, W, AH, R0, law, "potential", cut)
    np.testing.assert_allclose(f[:, 0], (up[0] - dn[0]) / (2 * h), rtol=1e-5,
                               atol=1e-9 * np.abs(f).max())
    np.testing.assert_allclose(k[:, :, 0], (up[1] - dn[1]) / (2 * h), rtol=1e-5,
                               atol=1e-9 * np.abs(k).max())


def test_section_stiffness_derivatives_against_central_differences():
    rng = np.random.default_rng(21)
    H, W = rng.uniform(8, 40, 6), rng.uniform(5, 300, 6)
    d_H, d_W = beam.section_stiffness_derivatives(H, W, 1.3, 0.25, 0.8)
    h = 1e-4
    for d, dH, dW in ((d_H, h, 0.0), (d_W, 0.0, h)):
        fd = (beam.section_stiffness(H + dH, W + dW, 1.3, 0.25, 0.8)
              - beam.section_stiffness(H - dH, W - dW, 1.3, 0.25, 0.8)) / (2 * h)
        np.testing.assert_allclose(d, fd, rtol=1e-9)
