"""simulate(): the reference strip against the paper, energy balance, convergence, budgets,
bad input."""

import math

import numpy as np
import pytest

from peelshape import Adhesion, PeelSetup, Solver, Strip, simulate
from peelshape.physics import adhesion as vdw
from peelshape.studies.benchmark import benchmark_setup


@pytest.fixture(scope="module")
def reference():
    return simulate(PeelSetup(Strip.uniform(), snapshot_u=(10.0, 30.0)))


def test_reference_strip_against_the_paper(reference):
    r = reference
    assert r.status == "detached", r.reason
    # docs/validation.md §1: Pi_c^ref = 229.950 (paper), w_adh * 150 * 100 analytically
    w = vdw.work_of_adhesion(0.05, 0.4)
    assert r.contact_energy == pytest.approx(w * 150 * 100, rel=1e-12)
    assert r.contact_energy == pytest.approx(229.950, rel=1e-3)
    # Pi_ext^ref = 297.267 and Pi_int^ref = 127.587 (paper) within 2 %
    assert r.external_work == pytest.approx(297.267, rel=0.02)
    assert r.max_internal_energy == pytest.approx(127.587, rel=0.02)
    # The path of docs/model.md §6: peak ~7.65 near u = 23, fold near u = 53 with ~1/4 of the contact
    # energy left and P ~ 4.9 just before it.
    k = int(np.argmax(r.peel_force))
    assert r.max_peel_force == pytest.approx(7.65, rel=0.01)
    assert r.u[k] == pytest.approx(23.0, abs=1.0)
    assert r.u_detach == pytest.approx(53.0, abs=1.5)
    # the path ends at the last equilibrium before the fold
    before = r.adhesion_energy[-1] / r.contact_energy
    assert -0.30 < before < -0.20
    assert r.peel_force[-1] == pytest.approx(4.9, rel=0.05)
    assert r.reason.startswith("remaining contact snapped off")
    assert r.n_snaps == 0


def test_following_the_final_snap_to_rest(reference):
    """docs/model.md §6: after the snap the strip rests on its tip corner with a tiny force; where it
    lands enters no result."""
    r = simulate(PeelSetup(Strip.uniform()).with_options(follow_final_snap=True))
    assert r.status == "detached"
    assert abs(r.adhesion_energy[-1]) < 0.05 * r.contact_energy
    assert abs(r.peel_force[-1]) < 0.2
    # it lands at the upper end of the fold's bracket, u_inf is the bracket's middle
    assert r.u_detach < r.u[-1] <= r.u_detach + 0.1 * 1e-3 * r.u_detach
    for name in ("external_work", "max_internal_energy", "u_detach", "max_peel_force"):
        assert getattr(r, name) == getattr(reference, name), name


def _balance_defect(r):
    """Largest |trapezoid integral of P du - Pi_ext from the state| over the states, relative
    to the total work (a jump at fixed u does no work: the branches are integrated apart)."""
    u, P = r.u, r.peel_force
    steps = 0.5 * np.diff(u) * (P[1:] + P[:-1])
    same = np.diff(u) > 0                          # a snap's landing is at the same u
    work = np.concatenate([[0.0], np.cumsum(np.where(same, steps, 0.0))])
    # Pi_ext from the state: Pi_int + Pi_adh - (its value at u = 0) + released at snaps
    released = np.zeros(len(u))
    for us, e in r.snaps:
        released[u > us] += e
    stored = r.internal_energy + r.adhesion_energy - (r.internal_energy[0]
                                                      + r.adhesion_energy[0]) + released
    np.testing.assert_allclose(stored, r.work, rtol=1e-12, atol=1e-9)
    return np.abs(work - r.work).max() / r.external_work


@pytest.mark.parametrize("shape", [("III", "III"), ("V", "I"), ("I", "V")])
def test_energy_balance_per_state(shape):
    """``potential`` is conservative: at every equilibrium state the external work is the
    stored energy's change plus what earlier snaps released.  On a fine path (du_max 0.02:
    trapezoid error ~ 1e-7 of the work) the integral of P du must agree with the engine's
    state energies to 1e-5 of the work, which a 0.01 % error would break."""
    setup = benchmark_setup(*shape)[0].with_options(du_max=0.02, accuracy=1e-6)
    r = simulate(setup)
    assert r.status == "detached"
    assert _balance_defect(r) < 1e-5
    # Pi_ext^inf: the last state's work plus P held over the half bracket of the fold
    assert r.external_work == pytest.approx(r.work[-1], rel=1e-4)


def test_snapshots(reference):
    s = reference.snapshots
    assert [round(x.u) for x in s] == [10, 30]
    assert s[0].axis.shape == (201, 2) and s[0].lower_surface.shape == (201, 2)
    # the lifted end's axis is u above its reference height; the tip still lies on the substrate
    y0 = vdw.equilibrium_gap(0.4) + 12.5
    assert s[0].axis[0, 1] == pytest.approx(y0 + s[0].u, abs=1e-12)
    assert s[0].axis[0, 0] == 0.0
    assert s[1].lower_surface[-1, 1] < 0.5


RESULTS = ("external_work", "max_internal_energy", "u_detach", "max_peel_force")


@pytest.mark.parametrize("shape", [("III", "III"), ("V", "I"), ("I", "I")])
def test_default_accuracy_against_a_tightly_converged_peel(shape):
    """At the default accuracy every result is within 0.05 % of a tightly converged peel of
    the same model (accuracy 1e-6, du_max 0.05), and a larger step cap changes nothing: the
    accuracy drives the steps (du_max 1000 once gave Pi_ext 84 % low)."""
    setup = benchmark_setup(*shape)[0]
    base = simulate(setup)
    tight = simulate(setup.with_options(accuracy=1e-6, du_max=0.05))
    capped = simulate(setup.with_options(du_max=1000.0))
    for r in (base, tight, capped):
        assert r.status == "detached", r.reason
    for name in RESULTS:
        assert getattr(base, name) == pytest.approx(getattr(tight, name), rel=5e-4), name
        assert getattr(capped, name) == pytest.approx(getattr(tight, name), rel=5e-4), name
    # the fold is bracketed to a tenth of accuracy * u (docs/model.md §6)
    assert abs(base.u_detach - tight.u_detach) <= 0.1 * 1e-3 * tight.u_detach + 1e-4


@pytest.mark.parametrize("shape", [("III", "III"), ("V", "I")])
def test_mesh_and_tolerance_convergence(shape):
    """Pi_ext^inf, Pi_int^max, u_inf: the accuracy halved moves them by < 0.05 %, the FE mesh
    doubled (200 -> 400 elements) by < 0.5 %, and the changes from one mesh doubling to the
    next (100 -> 800) fall at an order between 1.3 and 2.5 (measured 1.5 to 1.8: the moving peel
    front keeps them from the clean h^2 of the beam alone)."""
    setup = benchmark_setup(*shape)[0]
    base = simulate(setup)
    half = simulate(setup.with_options(accuracy=5e-4))
    # the mesh sequence tightly converged in the load steps (accuracy 1e-5), so that the
    # solver's error (~1e-4 relative at the default) does not blur the mesh's
    meshes = [simulate(setup.with_options(n_elements=n, accuracy=1e-5))
              for n in (100, 200, 400, 800)]
    for name in ("external_work", "max_internal_energy", "u_detach"):
        assert getattr(half, name) == pytest.approx(getattr(base, name), rel=5e-4), name
        v = np.array([getattr(r, name) for r in meshes])
        assert v[2] == pytest.approx(v[1], rel=5e-3), name
        assert getattr(base, name) == pytest.approx(v[1], rel=5e-4), name
        d = np.abs(np.diff(v))
        order = np.polyfit(np.log([1.0, 0.5, 0.25]), np.log(d), 1)[0]   # d ~ h^order
        assert 1.3 < order < 2.5, (name, v)


def test_a_strip_scaled_in_width_peels_alike():
    """Every energy scales with W at fixed H: a reference strip 1e6 wide (Newton's test is
    relative to the force scale w_adh W) gives the reference's results times W / 150."""
    ref = simulate(PeelSetup(Strip.uniform()))
    wide = simulate(PeelSetup(Strip.uniform(width=1e6)))
    assert wide.status == "detached", wide.reason
    k = 1e6 / 150.0
    assert wide.external_work / k == pytest.approx(ref.external_work, rel=1e-5)
    assert wide.max_internal_energy / k == pytest.approx(ref.max_internal_energy, rel=1e-5)
    assert wide.u_detach == pytest.approx(ref.u_detach, rel=1e-5)


def test_budgets_end_in_failed_status_not_exceptions():
    s = PeelSetup(Strip.uniform())
    r = simulate(s.with_options(u_max=10.0))
    assert r.status == "failed" and "u_max" in r.reason
    assert math.isfinite(r.external_work) and math.isfinite(r.u_detach)
    r = simulate(s.with_options(max_steps=50))
    assert r.status == "failed" and "step budget" in r.reason
    r = simulate(s.with_options(max_newton=100))
    assert r.status == "failed" and "Newton budget" in r.reason
    assert not r.detached


def test_clamped_end_is_an_option():
    r = simulate(PeelSetup(Strip.uniform()).with_options(end_rotation="clamped"))
    free = simulate(PeelSetup(Strip.uniform()))
    # docs/model.md §6: the clamped end roughly doubles the peak force
    assert r.max_peel_force > 1.5 * free.max_peel_force


@pytest.mark.parametrize("make, field", [
    (lambda: Strip((25.0, -1.0), (150.0, 150.0)), "strip.height"),
    (lambda: Strip((25.0, float("nan")), (150.0, 150.0)), "strip.height"),
    (lambda: Strip((25.0, 25.0), (150.0, 0.0)), "strip.width"),
    (lambda: Strip((25.0, 25.0, 25.0), (150.0, 150.0)), "same number"),
    (lambda: Strip((25.0,), (150.0,)), "strip.height"),
    (lambda: Strip.uniform(length=-3.0), "strip.length"),
    (lambda: PeelSetup(Strip.uniform(), adhesion=Adhesion(contact_length=250.0)),
     "contact_length"),
    (lambda: Adhesion(contact_length=0.0), "contact_length"),
    (lambda: Adhesion(section_law="thin"), "section_law"),
    (lambda: Adhesion(contact_forces="moment"), "contact_forces"),
    (lambda: Solver(n_elements=0), "n_elements"),
    (lambda: Solver(du_max=float("nan")), "du_max"),
    (lambda: Solver(end_rotation="fixed"), "end_rotation"),
    (lambda: PeelSetup(Strip.uniform()).with_options(n_elemnts=10), "n_elemnts"),
    (lambda: Solver(accuracy=0.0), "solver.accuracy"),
    (lambda: Solver(detach_fraction="x"), "solver.detach_fraction"),
    (lambda: Solver(follow_final_snap="no"), "solver.follow_final_snap"),
    (lambda: PeelSetup(Strip.uniform()).with_options(n_elements=2),
     "n_elements = 2: elements of 100 L0"),
    (lambda: Solver(accuracy=0.5), "solver.accuracy"),
    (lambda: PeelSetup.from_dict({"strip": {"height": [25, 25], "width": [150, 150]},
                                  "backend": "numpy"}), "backend"),
])
def test_bad_input_names_the_field(make, field):
    with pytest.raises(ValueError, match=field):
        make()


def test_numpy_integers_and_large_meshes():
    """np.int64 counts are integers; a mesh that makes every peel slow says so."""
    import warnings

    from peelshape import PeelWarning
    assert Solver(n_elements=np.int64(120)).n_elements == 120
    with pytest.warns(PeelWarning, match="n_elements = 100000"):
        PeelSetup(Strip.uniform()).with_options(n_elements=100000)
    with warnings.catch_warnings():
        warnings.simplefilter("error", PeelWarning)
        PeelSetup(Strip.uniform())


def test_steep_profile_is_rejected_by_the_library():
    with pytest.raises(ValueError, match="dH/dS"):
        simulate(PeelSetup(Strip((8.0,) * 5 + (30.0,) + (8.0,) * 5, (150.0,) * 11,
                                 length=100.0)))


def test_callable_geometry_matches_nodal():
    nodal = simulate(PeelSetup(Strip.uniform()).with_options(n_elements=100))
    func = simulate(PeelSetup(Strip(lambda S: np.full_like(S, 25.0),
                                    lambda S: np.full_like(S, 150.0))).with_options(
        n_elements=100))
    assert func.external_work == pytest.approx(nodal.external_work, rel=1e-12)


def test_setup_from_dict_with_units():
    s = PeelSetup.from_dict({
        "strip": {"height": ["25 nm", "25 nm"], "width": [150, "0.15 um"], "length": "200 nm"},
        "adhesion": {"hamaker": "1e-19 J", "r0": "0.4 nm", "contact_length": "100 nm"},
        "material": {"E": "2 GPa", "nu": 0.2},
        "solver": {"du_max": "0.1 nm"},
    })
    np.testing.assert_allclose(s.strip.width, (150.0, 150.0), rtol=1e-14)
    assert s.adhesion.hamaker == pytest.approx(0.05, rel=1e-12)
    assert s.contact_length == pytest.approx(100.0)
    assert s.solver.du_max == pytest.approx(0.1)
    with pytest.raises(ValueError, match="adhesion.hamaker"):
        PeelSetup.from_dict({"strip": {"height": [25, 25], "width": [150, 150]},
                             "adhesion": {"hamaker": "1e-19 m"}})
    with pytest.raises(ValueError, match="unknown solver key"):
        PeelSetup.from_dict({"strip": {"height": [25, 25], "width": [150, 150]},
                             "solver": {"dumax": 1}})
