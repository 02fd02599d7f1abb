"""Graded stiffness: a Young's modulus E(S) as a third design curve (docs/model.md §8).

Checked: a uniform E on the three-curve genome is the two-curve model bit for bit; a uniform
relative modulus c with the Hamaker constant scaled by c scales every energy by c (the
nondimensionalisation: an independent reference for how E enters the beam); the modulus is
sampled at the elements' quadrature points; the design sensitivities with respect to E(S)
against central differences of peels; the design space, repair, operators, starts and schema.
"""

from __future__ import annotations

import numpy as np
import pytest

from peelshape import PeelSetup, Strip, simulate
from peelshape.geometry import DesignSpace, benchmark_shape
from peelshape.operators.kernels import repair_designs
from peelshape.operators.pymoo_ops import PaperSampling
from peelshape.physics import beam
from peelshape.problems.peel import WeightedPeelProblem
from peelshape.simulate import Adhesion, Material, Solver, build_model

N = 11
S = np.linspace(0.0, 200.0, N)
H0 = 25 + 3 * np.cos(np.pi * S / 200)
W0 = 150 + 20 * np.sin(np.pi * S / 200)
E0 = 1 + 0.4 * np.sin(np.pi * S / 100 + 0.3)           # 0.6 .. 1.4, two humps
_, H_V, W_IV, _ = benchmark_shape("V", "IV", n_el_design=N - 1)
E_SOFT_TIP = np.linspace(1.8, 0.5, N)                   # stiff at the lifted end, soft tip


def setup(H, W, E=None, accuracy=1e-3, **adhesion):
    return PeelSetup(Strip(tuple(H), tuple(W), 200.0, None if E is None else tuple(E)),
                     adhesion=Adhesion(contact_length=100.0, **adhesion),
                     solver=Solver(n_elements=100, accuracy=accuracy))


def same_peel(a, b):
    return (a.status == b.status == "detached" and np.array_equal(a.u, b.u)
            and np.array_equal(a.peel_force, b.peel_force)
            and a.external_work == b.external_work
            and a.max_internal_energy == b.max_internal_energy)


@pytest.mark.parametrize("H, W", [(H0, W0), (H_V, W_IV)], ids=["smooth", "V-IV"])
def test_a_uniform_modulus_is_the_model_without_one_bit_for_bit(H, W):
    assert same_peel(simulate(setup(H, W)), simulate(setup(H, W, np.ones(N))))


def test_a_uniform_modulus_c_is_the_material_modulus_c_and_scales_with_adhesion():
    c = 1.7
    base = simulate(setup(H0, W0))
    graded = simulate(setup(H0, W0, np.full(N, c)))
    material = simulate(setup(H0, W0).with_options(material=Material(E=c)))
    assert same_peel(graded, material)
    # E -> c E with A_H -> c A_H: the energy c Pi(q), the same path, every energy times c
    scaled = simulate(setup(H0, W0, np.full(N, c), hamaker=0.05 * c))
    for name in ("external_work", "max_internal_energy", "contact_energy", "u_detach"):
        want = getattr(base, name) * (c if name != "u_detach" else 1.0)
        assert getattr(scaled, name) == pytest.approx(want, rel=1e-9), name
    # a stiffer strip of the same adhesion stores less and detaches earlier
    assert graded.u_detach < base.u_detach


def test_the_modulus_is_sampled_at_the_quadrature_points():
    model = build_model(setup(H0, W0, E0))
    Sm = 0.5 * (model.S[:-1] + model.S[1:])
    want = beam.section_stiffness(np.interp(Sm, S, H0), np.interp(Sm, S, W0),
                                  np.interp(Sm, S, E0))
    np.testing.assert_allclose(model.stiffness, want, rtol=1e-14)
    assert build_model(setup(H0, W0)).E_mid is None


def _check_directions(H, W, E, directions, h=1e-3, rtol=1e-4):
    """Central differences of peels at accuracy 1e-7 against the gradient of the peel at the
    same accuracy, relative to sum_i |g_i v_i| (a direction can cancel)."""
    res = simulate(setup(H, W, E, accuracy=1e-7), sensitivities=True)
    assert res.sensitivities is not None
    x0 = np.concatenate([H, W, E])
    worst = 0.0
    for v in directions:
        xp, xm = x0 + h * v, x0 - h * v
        rp = simulate(setup(xp[:N], xp[N:2 * N], xp[2 * N:], accuracy=1e-7))
        rm = simulate(setup(xm[:N], xm[N:2 * N], xm[2 * N:], accuracy=1e-7))
        for name in ("external_work", "max_internal_energy", "u_detach"):
            g = res.sensitivities[name]
            assert g.shape == (3 * N,)
            fd = (getattr(rp, name) - getattr(rm, name)) / (2 * h)
            err = abs(g @ v - fd) / np.abs(g * v).sum()
            worst = max(worst, err)
            assert err <= rtol, (name, g @ v, fd, err)
    return worst


def test_sensitivities_with_respect_to_the_modulus_against_central_differences():
    """Two graded strips (smooth; the benchmark V/IV with a tip 3.6 times softer than its
    lifted end: a partial snap, and 13-14 micro-snaps at accuracy 1e-7), a direction in E alone
    and one in (H, W, E) each: observed <= 1.2e-5; 1e-4 catches a missing E block or a wrong
    factor. (At the default accuracy 1e-3 the V/IV strip's partial snap is not resolved and its
    Pi_ext gradient is 9e-4 off the converged path's: docs/model.md §8.)"""
    rng = np.random.default_rng(7)
    for H, W, E in ((H0, W0, E0), (H_V, W_IV, E_SOFT_TIP)):
        only_E = np.r_[np.zeros(2 * N), rng.standard_normal(N)]
        full = np.r_[rng.standard_normal(N), 5 * rng.standard_normal(N),
                     0.2 * rng.standard_normal(N)]
        worst = _check_directions(H, W, E, [only_E, full])
        print(f"worst relative error {worst:.2e}")


def graded_space(**kw):
    return DesignSpace(n_el_opt=10, E_min=0.5, E_max=2.0, E_curv_max=3e-3, **kw)


def test_the_weighted_problem_on_three_curves():
    space, plain = graded_space(), DesignSpace(n_el_opt=10)
    tight = {"accuracy": 1e-7}
    p3 = WeightedPeelProblem(space, n_el_h=40, constraints="pairs", solver_options=tight)
    p2 = WeightedPeelProblem(plain, n_el_h=40, constraints="pairs", solver_options=tight)
    X2 = np.concatenate([17 + 3 * np.sin(np.linspace(0, 3, 11)),
                         135 + 20 * np.cos(np.linspace(0, 2, 11))])
    # E = 1 on the three-curve genome: the two-curve F and dF on H, W, bit for bit
    F3, dF3 = p3.evaluate(space.join(*plain.split(X2))[None], return_values_of=["F", "dF"])
    F2, dF2 = p2.evaluate(X2[None], return_values_of=["F", "dF"])
    assert np.array_equal(F3, F2) and np.array_equal(dF3[..., :22], dF2)
    # a graded design: dF against central differences of F
    X = np.concatenate([X2, 1 + 0.3 * np.cos(np.linspace(0, 3, 11))])
    F, dF = p3.evaluate(X[None], return_values_of=["F", "dF"])
    rng = np.random.default_rng(1)
    h = 1e-3
    for v in (np.r_[np.zeros(22), rng.standard_normal(11)], rng.standard_normal(33)):
        Fp = p3.evaluate((X + h * v)[None], return_values_of=["F"])
        Fm = p3.evaluate((X - h * v)[None], return_values_of=["F"])
        fd = float(Fp[0, 0] - Fm[0, 0]) / (2 * h)
        assert abs(dF[0, 0] @ v - fd) <= 1e-4 * np.abs(dF[0, 0] * v).sum()


def test_design_space_with_a_modulus_curve():
    space = graded_space()
    assert space.curve_names == ("H", "W", "E") and space.n_var == 33
    assert space.n_constr == 1 + 3 * 9
    X = PaperSampling().do(WeightedPeelProblem(space, n_el_h=40), 8,
                           random_state=np.random.default_rng(0)).get("X")
    assert np.all(space.is_feasible(X))
    H, W, E = space.split(X)
    assert np.all((E >= 0.5) & (E <= 2.0)) and np.ptp(E) > 0.1
    # the volume and its gradient do not see E
    X2 = X.copy()
    X2[:, 22:] = 1.3
    np.testing.assert_array_equal(space.volume(X), space.volume(X2))
    assert np.all(space.volume_gradient(X)[:, 22:] == 0.0)
    # the repair's volume shrink leaves E alone
    big = space.join(np.full((1, 11), 35.0), np.full((1, 11), 250.0), E[:1])
    fixed = repair_designs(space, big).X
    assert space.volume(fixed)[0] <= space.V_max * (1 + 1e-9)
    np.testing.assert_array_equal(space.split(fixed)[2], E[:1])
    with pytest.raises(ValueError, match="E_min, E_max and E_curv_max must be given together"):
        DesignSpace(E_min=0.5, E_max=2.0)
    with pytest.raises(ValueError, match="E_min must be > 0 and < E_max"):
        DesignSpace(E_min=2.0, E_max=1.0, E_curv_max=1e-3)
    with pytest.raises(ValueError, match="no modulus curve"):
        DesignSpace().join(H[0], W[0], E[0])


def test_starts_on_a_graded_space(tmp_path):
    from peelshape.studies.starts import resolve_starts

    space = graded_space()
    plain = tmp_path / "plain.csv"
    plain.write_text("S,H,W\n" + "".join(f"{s},{h},{w}\n" for s, h, w in zip(S, H0, W0)))
    X = resolve_starts([str(plain), {"uniform": [20, 150, 1.5]}, {"benchmark": ["I", "V"]}],
                       space)
    np.testing.assert_array_equal(X[0, 22:], 1.0)          # no E column: the material's
    np.testing.assert_array_equal(X[1, 22:], 1.5)
    np.testing.assert_array_equal(X[2, 22:], 1.0)
    graded = tmp_path / "graded.csv"
    graded.write_text("S,H,W,E\n" + "".join(f"{s},{h},{w},{e}\n"
                                             for s, h, w, e in zip(S, H0, W0, E0)))
    np.testing.assert_allclose(resolve_starts([str(graded)], space)[0, 22:], E0, rtol=1e-15)
    with pytest.raises(ValueError, match="modulus column E, but the design space none"):
        resolve_starts([str(graded)], DesignSpace(n_el_opt=10))
    with pytest.raises(ValueError, match=r"needs a design space with a modulus curve"):
        resolve_starts([{"uniform": [20, 150, 1.5]}], DesignSpace(n_el_opt=10))


def test_the_schema_takes_the_modulus_bounds(tmp_path):
    from peelshape.studies.config import load_config

    base = ("kind: optimize\nseed: 0\ngenerations: 2\nproblem: {n_el_opt: 10%s}\n"
            "algorithm: {name: slsqp}\n")
    ok = tmp_path / "ok.yaml"
    ok.write_text(base % ", E_min: 0.5, E_max: 2.0, E_curv_max: 0.003")
    load_config(ok)
    bad = tmp_path / "bad.yaml"
    bad.write_text(base % ", E_min: 0.5")
    with pytest.raises(ValueError, match="E_min, E_max and E_curv_max must be given together"):
        load_config(bad)
    neg = tmp_path / "neg.yaml"
    neg.write_text(base % ", E_min: -1, E_max: 2.0, E_curv_max: 0.003")
    with pytest.raises(ValueError, match="problem.E_min"):
        load_config(neg)
