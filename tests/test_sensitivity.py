"""Design sensitivities at fixed states against central finite differences of ``assemble``.

The states come from a real peel of the reference strip (u = 30 and 50: large rotations of
the lifted part, a peel front in the cut-off window) and from that peel with a rotation of up
to 1.2 rad superposed on its lifted part (sections in the fade window turned far over). The
finite differences (central, fourth order) perturb the model arrays, or rebuild the model
from a perturbed design, and sweep the step; the check takes the best step (where the
differences converge) and must reach 1e-6 relative, which a dropped term or a flipped sign misses by orders of magnitude
(asserted below).  Run with ``-s`` to see the sweeps.
"""

import numpy as np
import pytest

from peelshape import PeelSetup, Strip, simulate
from peelshape.fem import fast
from peelshape.fem import sensitivity as sen
from peelshape.geometry import benchmark_shape
from peelshape.physics import adhesion as vdw
from peelshape.simulate import build_model, contact_energy

L = 200.0
N_DESIGN = 51
H_PEEL = 25.0                   # the reference strip the states come from
STEPS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6)
RTOL = 1e-6


@pytest.fixture(scope="module")
def peel_states():
    """``{name: (axis (n_nodes, 2), rotation (n_nodes,))}`` of the reference peel."""
    res = simulate(PeelSetup(Strip.uniform(), snapshot_u=(30, 50)))
    states = {f"u{round(s.u)}": (s.axis, s.rotation) for s in res.snapshots}
    axis, rot = states["u50"]
    S = np.linspace(0.0, L, rot.shape[0])
    bump = 1.2 * np.sin(np.pi * np.clip(S / 120.0, 0.0, 1.0)) ** 2
    states["u50_turned"] = (axis, rot - bump)
    return states


def _designs():
    rng = np.random.default_rng(7)
    S = np.linspace(0.0, L, N_DESIGN)
    _, Hb, Wb, _ = benchmark_shape("I", "V", n_el_design=N_DESIGN - 1)
    return {
        "rough": (25.0 + 2.0 * np.sin(S / 17.0) + rng.normal(0, 0.2, N_DESIGN),
                  150.0 + 20.0 * np.cos(S / 23.0) + rng.normal(0, 2.0, N_DESIGN)),
        "benchmark_I_V": (Hb, Wb),
    }


DESIGNS = _designs()


def _setup(H, W, **options):
    return PeelSetup(Strip(tuple(H), tuple(W), L)).with_options(**options)


def _model(H, W, **options):
    return build_model(_setup(H, W, **options))


def _state(model, axis, rotation):
    """The peel's state on another strip: the axis moved by the change of H/2 along the
    section, so that the gaps under the lower edges stay those of the peel."""
    q = np.empty(model.ndof)
    shift = 0.5 * (model.H_nodes - H_PEEL)
    q[0::3] = axis[:, 0] - shift * np.sin(rotation)
    q[1::3] = axis[:, 1] + shift * np.cos(rotation)
    q[2::3] = rotation
    return q


def _assemble(q, arrays, law):
    R = np.empty(q.shape[0])
    ab = np.empty((q.shape[0], fast.NROWS))
    e_int, e_adh = fast.assemble(q, arrays, law, False, R, ab, fast.workspace(arrays))
    return e_int, e_adh, R


def _sweep(f, exact, label):
    """Central differences of fourth order, ``(8 (f(h) - f(-h)) - (f(2h) - f(-2h))) / 12h``,
    over STEPS against ``exact``; returns the best relative error (and prints the sweep)."""
    errs = []
    for h in STEPS:
        fd = (8.0 * (f(h) - f(-h)) - (f(2 * h) - f(-2 * h))) / (12.0 * h)
        errs.append(abs(fd - exact) / max(abs(exact), 1e-300))
    print(f"{label}: exact {exact:.10g}; rel. error " +
          " ".join(f"{h:.0e}:{e:.1e}" for h, e in zip(STEPS, errs)))
    return min(errs)


def _regions(model, q):
    """Adhesion points in full contact, in the fade window and beyond the cut-off."""
    y, _ = model.point_state(q)
    d = y - 0.5 * model.points.H
    c0, c1 = model.cutoff
    return int(np.sum(d <= c0)), int(np.sum((d > c0) & (d < c1))), int(np.sum(d >= c1))


CASES = [("exact", 20.0, "u50"), ("thick", 20.0, "u50_turned"), ("exact", 4.0, "u50_turned"),
         ("thick", 4.0, "u50"), ("exact", 20.0, "u30")]


# ---------------------------------------------------------------------------------------
# level 1: partials with respect to the model arrays


@pytest.mark.parametrize("mode", ["potential", "no_moment", "lever_arm"])
@pytest.mark.parametrize("law,cutoff,state", CASES)
def test_partials_with_respect_to_the_model_arrays(peel_states, law, cutoff, state, mode):
    H, W = DESIGNS["rough"]
    model = _model(H, W, section_law=law, cutoff=cutoff, contact_forces=mode)
    q = _state(model, *peel_states[state])
    if state == "u50":
        contact, window, beyond = _regions(model, q)
        assert contact > 0 and window > 0 and (beyond > 0 or cutoff == 20.0)
    arrays, lawp = fast.model_arrays(model), fast.law_parameters(model)
    n_el, m = model.n_el, model.points.size
    rng = np.random.default_rng(3)
    phi = rng.normal(size=model.ndof)
    out_e = [np.empty((n_el, 3)), np.empty((n_el, 3)), np.empty(m), np.empty(m)]
    out_r = [np.empty((n_el, 3)), np.empty((n_el, 3)), np.empty(m), np.empty(m)]
    e_int, e_adh = sen.energy_partials(q, arrays, lawp, *out_e)
    vR = sen.residual_partials(q, phi, arrays, lawp, *out_r)
    ref_int, ref_adh, R = _assemble(q, arrays, lawp)
    assert e_int == pytest.approx(ref_int, rel=1e-12)
    assert e_adh == pytest.approx(ref_adh, rel=1e-12)
    assert vR == pytest.approx(phi @ R, rel=1e-10)
    # one perturbed array at a time: stiffness, ref_strain, point H, point W (tuple slots)
    for slot, name, part in ((1, "stiffness", 0), (2, "ref_strain", 1), (7, "H", 2), (8, "W", 3)):
        base = arrays[slot]
        # relative perturbations, but heights only by a fraction of the gap r_eq ~ 0.25
        scale = 0.05 if name == "H" else np.abs(base) + 1e-3 * np.abs(base).max()
        dirn = rng.normal(size=base.shape) * scale

        def perturbed(h):
            a = list(arrays)
            a[slot] = np.ascontiguousarray(base + h * dirn)
            return tuple(a)

        def energy(h, which):
            e = _assemble(q, perturbed(h), lawp)
            return e[0] + e[1] if which == "E" else phi @ e[2]

        if mode == "potential":
            err = _sweep(lambda h: energy(h, "E"), float(np.sum(out_e[part] * dirn)),
                         f"{law} {cutoff} {state} dE/d{name}")
            assert err < RTOL
        err = _sweep(lambda h: energy(h, "R"), float(np.sum(out_r[part] * dirn)),
                     f"{law} {cutoff} {state} {mode} phi.dR/d{name}")
        assert err < RTOL


@pytest.mark.parametrize("law", [fast.EXACT, fast.THICK])
@pytest.mark.parametrize("theta", [0.0, 0.4, -1.2, np.pi / 2 - 1e-4])
def test_height_partials_of_the_line_potential(law, theta):
    """``d(phi, phi_y, phi_t)/dH`` against differences of fast.line_potential, also for a
    near-horizontal section (where the exact law's potential takes its series branch and
    the height partial, free of divisions by H cos(theta), does not need one)."""
    if law == fast.THICK and abs(theta) > 1.3:
        pytest.skip("the thick law needs cos(theta) > 0 well away from 0")
    c9, c3 = fast.law_parameters(_model(*DESIGNS["rough"]))[:2]
    H = 25.0
    y = 0.5 * H * np.cos(theta) + 0.3          # lower edge 0.3 above the substrate
    c, s = np.cos(theta), np.sin(theta)
    exact = sen.section_height_partials(y, c, s, H, c9, c3, law)
    for k in range(3):
        err = _sweep(lambda h: fast.line_potential(y, c, s, H + 1e-2 * h, 1.0, c9, c3,
                                                   law)[k],
                     1e-2 * exact[k], f"law {law} theta {theta:.3f} d(phi part {k})/dH")
        assert err < RTOL or abs(exact[k]) < 1e-12


# ---------------------------------------------------------------------------------------
# level 2: the chain to the nodal design variables


def _directions(n, k, seed):
    rng = np.random.default_rng(seed)
    return [np.concatenate([rng.normal(0, 1.0, n), rng.normal(0, 5.0, n)]) for _ in range(k)]


@pytest.mark.parametrize("n_design,n_elements", [(N_DESIGN, 200), (31, 120)])
def test_design_jacobian_against_rebuilt_models(n_design, n_elements):
    """Every design-dependent array of the model, and q_ref, against the model rebuilt from
    a perturbed design (31 design nodes on 120 elements: FE nodes between design nodes)."""
    S = np.linspace(0.0, L, n_design)
    H = 25.0 + 3.0 * np.sin(S / 19.0)
    W = 150.0 + 30.0 * np.cos(S / 29.0)
    model = _model(H, W, n_elements=n_elements)
    jac = sen.design_jacobian(model, H, W)
    J = jac.matrices()
    n = n_design

    def arrays_of(h, v):
        m = _model(H + h * v[:n], W + h * v[n:], n_elements=n_elements)
        a = fast.model_arrays(m)
        return {"stiffness": a[1].ravel(), "ref_strain": a[2].ravel(), "point_H": a[7],
                "point_W": a[8], "q_ref": m.q_ref, "prescribed": m.q_ref[sen.PRESCRIBED]}

    for v in _directions(n, 3, 11):
        h = 1e-4
        plus, minus = arrays_of(h, v), arrays_of(-h, v)
        for key in J:
            fd = (plus[key] - minus[key]) / (2 * h)
            exact = J[key] @ v
            scale = np.max(np.abs(exact)) + 1e-30
            assert np.max(np.abs(fd - exact)) <= 1e-7 * scale, key


def _fixed_lift_state(model_new, model, q):
    """``q`` with the prescribed dof moved with the reference of ``model_new``."""
    qq = q.copy()
    qq[sen.PRESCRIBED] += model_new.q_ref[sen.PRESCRIBED] - model.q_ref[sen.PRESCRIBED]
    return qq


@pytest.mark.parametrize("design", sorted(DESIGNS))
@pytest.mark.parametrize("law,cutoff,state", CASES)
def test_energy_design_gradient_against_rebuilt_models(peel_states, design, law, cutoff,
                                                       state):
    H, W = DESIGNS[design]
    opts = dict(section_law=law, cutoff=cutoff)
    model = _model(H, W, **opts)
    q = _state(model, *peel_states[state])
    arrays, lawp = fast.model_arrays(model), fast.law_parameters(model)
    jac = sen.design_jacobian(model, H, W)
    g_lift = sen.energy_design_gradient(q, arrays, lawp, jac)
    g_q = sen.energy_design_gradient(q, arrays, lawp, jac, fixed_lift=False)
    rng = np.random.default_rng(5)
    phi = rng.normal(size=model.ndof)
    phi[[0, 1]] = 0.0
    r_lift = sen.residual_design_gradient(q, phi, arrays, lawp, jac)
    r_q = sen.residual_design_gradient(q, phi, arrays, lawp, jac, fixed_lift=False)
    n = N_DESIGN

    def value(h, v, lift, directional):
        m = _model(H + h * v[:n], W + h * v[n:], **opts)
        qq = _fixed_lift_state(m, model, q) if lift else q
        e_int, e_adh, R = _assemble(qq, fast.model_arrays(m), fast.law_parameters(m))
        return phi @ R if directional else e_int + e_adh

    # random directions, and H_1 alone (the node that moves the prescribed dof)
    dirs = _directions(n, 2, 13) + [np.eye(2 * n)[0] * 5.0]
    for i, v in enumerate(dirs):
        for lift, g, r in ((True, g_lift, r_lift), (False, g_q, r_q)):
            tag = f"{design} {law} {cutoff} {state} dir{i} lift={lift}"
            assert _sweep(lambda h: value(h, v, lift, False), g @ v, tag + " dE/dd") < RTOL
            assert _sweep(lambda h: value(h, v, lift, True), r @ v, tag + " phi.dR/dd") < RTOL


def test_prescribed_reaction_and_coupling(peel_states):
    H, W = DESIGNS["rough"]
    model = _model(H, W, contact_length=L, cutoff=4.0)   # element 0 adheres as well
    q = _state(model, *peel_states["u50"])
    q[1::3][:3] = model.q_ref[1::3][:3] + 0.3            # node 0 within reach
    arrays, lawp = fast.model_arrays(model), fast.law_parameters(model)
    assert arrays[3][0] == 0
    R = np.empty(model.ndof)
    ab = np.empty((model.ndof, fast.NROWS))
    fast.assemble(q, arrays, lawp, True, R, ab, fast.workspace(arrays))
    assert sen.prescribed_reaction(q, arrays, lawp) == pytest.approx(R[sen.PRESCRIBED],
                                                                     rel=1e-12)
    phi = np.random.default_rng(2).normal(size=model.ndof)
    p = sen.PRESCRIBED
    column = np.array([fast.entry(ab, i, p) for i in range(6)])
    assert sen.prescribed_coupling(q, phi, arrays, lawp) == pytest.approx(phi[:6] @ column,
                                                                          rel=1e-12)


def test_a_dropped_or_flipped_term_fails_the_check(peel_states):
    """Each term of the chain, dropped or with its sign flipped, misses the finite
    differences by far more than the tolerance."""
    H, W = DESIGNS["benchmark_I_V"]
    model = _model(H, W)
    q = _state(model, *peel_states["u50"])
    arrays, lawp = fast.model_arrays(model), fast.law_parameters(model)
    jac = sen.design_jacobian(model, H, W)
    n_el, m, n = model.n_el, model.points.size, N_DESIGN
    parts = [np.empty((n_el, 3)), np.empty((n_el, 3)), np.empty(m), np.empty(m)]
    sen.energy_partials(q, arrays, lawp, *parts)
    P = sen.prescribed_reaction(q, arrays, lawp)
    v = _directions(n, 1, 17)[0]

    def value(h):
        mm = _model(H + h * v[:n], W + h * v[n:])
        e_int, e_adh, _ = _assemble(_fixed_lift_state(mm, model, q), fast.model_arrays(mm),
                                    fast.law_parameters(mm))
        return e_int + e_adh

    def gradient(scale):        # scale: factors of the four partials and the lift term
        g = np.empty(2 * n)
        sen.chain_to_design(*(s * p for s, p in zip(scale[:4], parts)), jac.arrays, g)
        return g + scale[4] * P * jac.prescribed

    assert _sweep(value, gradient([1, 1, 1, 1, 1]) @ v, "all terms") < RTOL
    names = ["stiffness", "ref_strain", "point H", "point W", "lift"]
    for k, name in enumerate(names):
        for factor in (0.0, -1.0):
            scale = [1.0] * 5
            scale[k] = factor
            err = _sweep(value, gradient(scale) @ v, f"{name} x {factor}")
            assert err > 1e3 * RTOL, name


def test_contact_energy_gradient():
    """``Pi_c = w_adh int W`` over the adhesive part: the analytic gradient against the
    model's quadrature (simulate.contact_energy) on rebuilt strips, and against the chain
    through the adhesion points' W; contact start inside a design element."""
    H, W = DESIGNS["rough"]
    Lc = 0.37 * L
    setup = _setup(H, W, contact_length=Lc)
    w_adh = vdw.work_of_adhesion(setup.adhesion.hamaker, setup.adhesion.r0)
    g = sen.contact_energy_gradient(N_DESIGN, L, L - Lc, w_adh)
    assert np.all(g[:N_DESIGN] == 0.0)
    model = build_model(setup)
    jac = sen.design_jacobian(model, H, W)
    chain = w_adh * (jac.matrices()["point_W"].T @ model.points.weight)
    np.testing.assert_allclose(g, chain, rtol=1e-12, atol=1e-14 * np.abs(g).max())
    v = _directions(N_DESIGN, 1, 19)[0]
    n = N_DESIGN
    err = _sweep(lambda h: contact_energy(_setup(H + h * v[:n], W + h * v[n:],
                                                 contact_length=Lc)), g @ v, "Pi_c")
    assert err < 1e-9


def test_design_jacobian_rejects_a_foreign_model():
    H, W = DESIGNS["rough"]
    model = _model(H, W)
    with pytest.raises(ValueError, match="not built from this design"):
        sen.design_jacobian(model, H + 1.0, W)
    normal = _model(H, W, reference_sections="normal")
    with pytest.raises(ValueError, match="vertical"):
        sen.design_jacobian(normal, H, W)
    jac = sen.design_jacobian(model, H, W)
    other = _model(H, W, n_elements=100)
    with pytest.raises(ValueError, match="belong together"):
        sen.energy_design_gradient(other.q_ref, fast.model_arrays(other),
                                   fast.law_parameters(other), jac)


def _equilibrium(model, q, tol=1e-9, max_it=30):
    """Newton at the fixed dofs of the peel (x_0 held, y_0 prescribed) from ``q``, down to
    the rounding floor of the residual (~2e-10 here)."""
    arrays, lawp = fast.model_arrays(model), fast.law_parameters(model)
    work = fast.workspace(arrays)
    R = np.empty(model.ndof)
    ab = np.empty((model.ndof, fast.NROWS))
    ipiv = np.empty(model.ndof, np.int64)
    fixed = np.array([0, sen.PRESCRIBED], np.int64)
    q = q.copy()
    for _ in range(max_it):
        fast.assemble(q, arrays, lawp, True, R, ab, work)
        R[fixed] = 0.0
        if np.max(np.abs(R)) < tol:
            return q
        fast.apply_dirichlet(ab, fixed)
        assert fast.lu_factor(ab, ipiv)
        fast.lu_subst(ab, R, ipiv)
        q -= R
    raise AssertionError("no equilibrium")


@pytest.mark.parametrize("design", ["reference", "graded"])
def test_envelope_theorem_at_an_equilibrium_of_the_peel(peel_states, design):
    """At an equilibrium at fixed lift (u = 50, before the fold), the total derivative of the
    stored energy, equilibrium re-solved for each perturbed design, is the partial gradient
    with the prescribed dof moving with the reference (no state sensitivity needed)."""
    S = np.linspace(0.0, L, N_DESIGN)
    H = np.full(N_DESIGN, H_PEEL)
    W = np.full(N_DESIGN, 150.0)
    if design == "graded":      # near enough to the peeled strip for Newton from its state
        H, W = H + 0.3 * np.sin(S / 17.0), W + 15.0 * np.cos(S / 23.0)
    model = _model(H, W)
    q = _equilibrium(model, _state(model, *peel_states["u50"]))
    arrays, lawp = fast.model_arrays(model), fast.law_parameters(model)
    jac = sen.design_jacobian(model, H, W)
    g = sen.energy_design_gradient(q, arrays, lawp, jac)
    n = N_DESIGN

    def energy(h, v):
        m = _model(H + h * v[:n], W + h * v[n:])
        qq = _equilibrium(m, _fixed_lift_state(m, model, q))
        e_int, e_adh, _ = _assemble(qq, fast.model_arrays(m), fast.law_parameters(m))
        return e_int + e_adh

    for i, v in enumerate(_directions(n, 2, 23)):
        errs = []
        for h in (1e-3, 1e-4):
            fd = (energy(h, v) - energy(-h, v)) / (2 * h)
            errs.append(abs(fd - g @ v) / abs(g @ v))
        print(f"envelope {design} dir{i}: dE/dd {g @ v:.10g}; rel. error h 1e-3:{errs[0]:.1e} "
              f"1e-4:{errs[1]:.1e}")
        assert min(errs) < 1e-6
