"""Tests of the peel problems (model.md §4): layout, skipping, failures, normalising, pickling."""

import pickle

import numpy as np
import pytest

from peelshape.geometry import DesignSpace
from peelshape.operators import sample_designs
from peelshape.problems import ThreeObjectivePeelProblem, WeightedPeelProblem
from peelshape.problems import peel as peel_module
from peelshape.problems.peel import (
    EXTRA_KEYS,
    FAILED_COST,
    PeelJob,
    PEEL_KEYS,
    STATUS_DETACHED,
    STATUS_FAILED,
    STATUS_SKIPPED,
    peel_design,
    reference_energies,
    weighted_cost,
)
from peelshape.simulate import Adhesion, PeelSetup, PeelWarning, Solver, Strip, simulate
from peelshape.studies.benchmark import cost as benchmark_cost

#: Coarse settings: 10 design elements, 40 FE elements, the coarsest accuracy.
SPACE = DesignSpace(n_el_opt=10)
COARSE = dict(n_el_h=40, solver_options={"accuracy": 1e-2})


class RecordingRunner:
    """A runner that answers every peel with a fixed record and remembers the jobs."""

    def __init__(self, record):
        self.record = record
        self.jobs = []

    def map(self, fn, items):
        items = list(items)
        self.jobs.extend(items)
        return [dict(self.record) for _ in items]


def evaluate(problem, X):
    return problem.evaluate(np.atleast_2d(X), return_values_of=["F", "G"],
                            return_as_dictionary=True)


def designs(n, seed=0):
    return sample_designs(SPACE, n, np.random.default_rng(seed)).X


def infeasible_designs():
    """Two designs that break volume and curvature (inside the box)."""
    big = SPACE.xu.copy()  # V = L H_max W_max > V_max
    zigzag = designs(1, seed=5)[0].copy()
    zigzag[1:SPACE.n_nodes - 1:2] = SPACE.H_max  # H zig-zag: curvature
    zigzag[0:SPACE.n_nodes:2] = SPACE.H_min
    return np.stack([big, zigzag])


@pytest.fixture(scope="module")
def problem():
    return WeightedPeelProblem(SPACE, **COARSE)


def test_layout_and_detached_peels(problem):
    X = designs(2)
    out = evaluate(problem, X)
    assert problem.n_var == 2 * SPACE.n_nodes and problem.n_obj == 1
    assert problem.n_ieq_constr == SPACE.n_constr + 1
    np.testing.assert_array_equal(problem.xl, SPACE.xl)
    np.testing.assert_array_equal(problem.xu, SPACE.xu)
    assert problem.design_space is SPACE
    assert out["F"].shape == (2, 1) and out["G"].shape == (2, SPACE.n_constr + 1)
    np.testing.assert_array_equal(out["G"][:, :-1], SPACE.constraint_values(X))
    np.testing.assert_array_equal(out["G"][:, -1], -1.0)
    np.testing.assert_array_equal(out["status"], STATUS_DETACHED)
    for key in EXTRA_KEYS:
        assert out[key].shape == (2,) and np.all(np.isfinite(out[key])), key
    np.testing.assert_array_equal(out["X_eval"], X)
    # the normalisation and the cost of docs/model.md §4
    np.testing.assert_allclose(out["ext_norm"], out["Pi_ext"] / problem.ref_external_work)
    np.testing.assert_allclose(out["int_norm"], out["Pi_int_max"] / problem.ref_max_internal_energy)
    np.testing.assert_allclose(out["c_norm"], out["Pi_c"] / problem.ref_contact_energy)
    psi = benchmark_cost(out["ext_norm"], out["int_norm"], out["c_norm"])
    np.testing.assert_allclose(out["F"][:, 0], psi, rtol=1e-14)
    # the peel problem agrees with a direct simulate of the same setup
    H, W = SPACE.split(X[0])
    direct = simulate(PeelSetup(Strip(tuple(H), tuple(W), SPACE.length),
                                adhesion=Adhesion(contact_length=0.5 * SPACE.length),
                                solver=Solver(n_elements=40, accuracy=1e-2)))
    assert out["Pi_ext"][0] == direct.external_work
    assert out["Pi_int_max"][0] == direct.max_internal_energy
    assert out["u_inf"][0] == direct.u_detach and out["n_newton"][0] == direct.n_newton


def test_infeasible_designs_skip_the_peel(problem):
    detached = {"status": 0, "Pi_ext": 2 * problem.ref_external_work,
                "Pi_int_max": 0.5 * problem.ref_max_internal_energy,
                "Pi_c": problem.ref_contact_energy, "u_inf": 50.0, "P_max": 7.0,
                "n_newton": 10}
    runner = RecordingRunner(detached)
    problem.attach_runner(runner)
    try:
        X = np.concatenate([designs(2), infeasible_designs()])
        out = evaluate(problem, X)
    finally:
        problem.attach_runner(None)
    assert len(runner.jobs) == 2  # only the two feasible designs were peeled
    np.testing.assert_array_equal(runner.jobs[0].height, SPACE.split(X[0])[0])
    assert runner.jobs[0].contact_length == 100.0 and runner.jobs[0].n_el_h == 40
    assert runner.jobs[0].solver_options == {"accuracy": 1e-2}
    np.testing.assert_array_equal(out["status"], [0, 0, STATUS_SKIPPED, STATUS_SKIPPED])
    # the fixed record: ext 2, int 0.5, c 1 -> Psi = 1/2 + 0.5 + 1
    np.testing.assert_allclose(out["F"][:2, 0], 2.0)
    np.testing.assert_array_equal(out["F"][2:, 0], FAILED_COST)
    G = out["G"]
    assert np.all(G[2:, :-1].max(axis=1) > 0)  # the geometric columns show the violation
    np.testing.assert_array_equal(G[:, -1], [-1.0, -1.0, 0.0, 0.0])
    assert G[2, 0] > 0 and np.all(G[2, 1:-1] <= 0)  # volume only
    assert np.any(G[3, 1:SPACE.n_nodes - 1] > 0)  # H curvature
    for key in ("Pi_ext", "ext_norm", "u_inf", "n_newton"):
        np.testing.assert_array_equal(out[key][2:], 0.0)
    for v in out.values():
        assert np.all(np.isfinite(v))


def test_out_of_box_and_nonfinite_designs_are_infeasible(problem):
    runner = RecordingRunner({})
    problem.attach_runner(runner)
    try:
        low = np.empty(SPACE.n_var)
        low[: SPACE.n_nodes] = SPACE.H_min  # uniform H = H_min, W = 1 < W_min = 5:
        low[SPACE.n_nodes :] = 1.0  # only the box is broken, which no G column shows
        nan = designs(1)[0].copy()
        nan[3] = np.nan
        with pytest.warns(PeelWarning, match="1 of 2 designs in X hold NaN"):
            out = evaluate(problem, np.stack([low, nan]))
    finally:
        problem.attach_runner(None)
    assert runner.jobs == []
    np.testing.assert_array_equal(out["status"], STATUS_SKIPPED)
    assert np.all(out["G"][0, :-1] <= 0) and out["G"][0, -1] == 1.0  # CV > 0 nevertheless
    assert np.all(np.isfinite(out["G"])) and out["G"][1].max() > 0
    np.testing.assert_array_equal(out["F"], FAILED_COST)


def test_failed_peel_is_finite_and_infeasible(problem):
    failing = WeightedPeelProblem(SPACE, **COARSE)
    # budget: a lift of 1 only (the peel stops at the first state beyond it: one step of at
    # most du_max)
    failing.solver_options = {"accuracy": 1e-2, "du_max": 1.0, "u_max": 1.0}
    out = evaluate(failing, designs(1))
    assert out["status"][0] == STATUS_FAILED
    assert out["F"][0, 0] == FAILED_COST and out["G"][0, -1] == 1.0
    assert 0 < out["u_inf"][0] <= 2.0 and out["n_newton"][0] > 0
    for key in ("Pi_ext", "Pi_int_max", "Pi_c", "ext_norm", "int_norm", "c_norm"):
        assert out[key][0] == 0.0
    for v in out.values():
        assert np.all(np.isfinite(v))


def test_non_finite_cost_counts_as_failed(problem):
    # a runner's record with zero work would give Psi = inf: recorded as a failed peel
    runner = RecordingRunner({"status": 0, "Pi_ext": 0.0, "Pi_int_max": 1.0, "Pi_c": 1.0,
                              "u_inf": 1.0, "P_max": 1.0, "n_newton": 1})
    problem.attach_runner(runner)
    try:
        out = evaluate(problem, designs(1))
    finally:
        problem.attach_runner(None)
    assert out["status"][0] == STATUS_FAILED and out["G"][0, -1] == 1.0
    assert out["F"][0, 0] == FAILED_COST and out["int_norm"][0] == 0.0


def test_unrepresentable_geometry_is_a_failed_peel(monkeypatch):
    # |H'| >= 2 raises GeometryError in the simulator: a failed peel, not an exception
    from peelshape.errors import GeometryError

    record = peel_design(((8.0,) * 5 + (30.0,) + (8.0,) * 5, (150.0,) * 11, 100.0, 50.0, 20,
                          {}))
    assert record["status"] == STATUS_FAILED and set(record) == set(PEEL_KEYS)
    assert all(np.isfinite(v) for v in record.values())
    problem = WeightedPeelProblem(SPACE, **COARSE)

    def raising(setup):
        raise GeometryError("not representable")

    monkeypatch.setattr(peel_module, "simulate", raising)
    out = evaluate(problem, designs(2))
    np.testing.assert_array_equal(out["status"], STATUS_FAILED)
    np.testing.assert_array_equal(out["G"][:, -1], 1.0)
    np.testing.assert_array_equal(out["F"], FAILED_COST)


def test_reference_energies_are_the_reference_strip(problem):
    direct = simulate(PeelSetup(Strip.uniform(25.0, 150.0, SPACE.length),
                                adhesion=Adhesion(contact_length=100.0),
                                solver=Solver(n_elements=40, accuracy=1e-2)))
    assert direct.status == "detached"
    expected = (direct.external_work, direct.max_internal_energy, direct.contact_energy)
    assert problem.reference == expected
    assert all(type(v) is float for v in problem.reference)
    # L_c = 0.5 L always, whatever the problem's contact length (docs/model.md §4)
    other = WeightedPeelProblem(SPACE, contact_length=150.0, **COARSE)
    assert other.reference == expected
    assert reference_energies(SPACE.length, 40, {"accuracy": 1e-2}) == expected


def test_three_objective_problem(problem):
    runner = RecordingRunner({"status": 0, "Pi_ext": 2 * problem.ref_external_work,
                              "Pi_int_max": 0.5 * problem.ref_max_internal_energy,
                              "Pi_c": 3 * problem.ref_contact_energy, "u_inf": 1.0,
                              "P_max": 1.0, "n_newton": 1})
    p3 = ThreeObjectivePeelProblem(SPACE, runner=runner, **COARSE)
    assert p3.n_obj == 3 and p3.n_ieq_constr == SPACE.n_constr + 1
    assert p3.reference == problem.reference
    out = evaluate(p3, np.concatenate([designs(1), infeasible_designs()[:1]]))
    np.testing.assert_allclose(out["F"][0], [-2.0, 0.5, -3.0])
    np.testing.assert_array_equal(out["F"][1], [FAILED_COST] * 3)
    np.testing.assert_array_equal(out["G"][:, -1], [-1.0, 0.0])


def test_weighted_cost():
    assert weighted_cost(1.0, 1.0, 1.0) == 3.0
    assert weighted_cost(2.0, 0.5, 4.0, c_p=10.0, c_c=0.0) == 5.5
    assert benchmark_cost(1.569, 0.746, 1.772) == pytest.approx(weighted_cost(1.569, 0.746, 1.772))


@pytest.mark.parametrize(
    "kwargs, field",
    [
        (dict(c_p=-1.0), "c_p"),
        (dict(c_c=float("nan")), "c_c"),
        (dict(c_p=0.0, c_c=0.0), "c_p and c_c"),
        (dict(contact_length=0.0), "contact_length"),
        (dict(contact_length=250.0), "contact_length"),
        (dict(n_el_h=45), "n_el_h"),
        (dict(n_el_h=0), "n_el_h"),
        (dict(solver_options={"n_elements": 80}), "n_el_h"),
        (dict(solver_options={"contact_length": 80.0}), "contact_length"),
        (dict(solver_options={"du_maxx": 1.0}), "du_maxx"),
        (dict(solver_options={"du_max": -1.0}), "du_max"),
        (dict(solver_options={"accuracy": 0.5}), "accuracy"),
        (dict(solver_options={"du_min": 0.01}), "du_min"),
        (dict(repair="yes"), "repair"),
        (dict(runner=object()), "runner"),
    ],
)
def test_bad_settings_raise_naming_the_field(kwargs, field):
    args = {**COARSE, **kwargs}
    with pytest.raises(ValueError, match=field):
        WeightedPeelProblem(SPACE, **args)


def test_problems_and_jobs_have_no_backend():
    # one compiled implementation: the argument and the job field are gone
    with pytest.raises(TypeError, match="backend"):
        WeightedPeelProblem(SPACE, backend="numba", **COARSE)
    assert "backend" not in PeelJob._fields


def test_settings_without_designs_are_rejected():
    with pytest.raises(ValueError, match="V_max"):
        WeightedPeelProblem(DesignSpace(n_el_opt=10, V_max=1000.0), **COARSE)
    with pytest.raises(ValueError, match="space"):
        WeightedPeelProblem("default", **COARSE)


def test_reference_that_does_not_detach_is_rejected():
    with pytest.raises(ValueError, match="reference strip"):
        WeightedPeelProblem(SPACE, n_el_h=40, solver_options={"accuracy": 1e-2, "u_max": 1.0})


def test_pickled_problem_is_small_and_has_no_runner(problem):
    runner = RecordingRunner({})
    problem.attach_runner(runner)
    try:
        blob = pickle.dumps(problem)
    finally:
        problem.attach_runner(None)
    assert len(blob) < 20_000
    clone = pickle.loads(blob)
    assert clone.runner is None and problem.runner is None
    assert clone.reference == problem.reference and clone.design_space == SPACE
    assert clone.solver_options == problem.solver_options


def test_repair_mode_records_feasible_designs():
    runner = RecordingRunner({"status": 0, "Pi_ext": 300.0, "Pi_int_max": 130.0, "Pi_c": 230.0,
                              "u_inf": 50.0, "P_max": 7.0, "n_newton": 10})
    problem = WeightedPeelProblem(SPACE, repair=True, runner=runner, **COARSE)
    rng = np.random.default_rng(3)
    X = SPACE.xl + (SPACE.xu - SPACE.xl) * rng.random((4, SPACE.n_var))  # raw box samples
    assert not np.any(SPACE.is_feasible(X))
    out = evaluate(problem, X)
    assert np.all(SPACE.is_feasible(out["X_eval"]))
    assert np.all(out["G"][:, :-1] <= 0)
    np.testing.assert_array_equal(out["G"][:, :-1], SPACE.constraint_values(out["X_eval"]))
    assert len(runner.jobs) == 4
    np.testing.assert_array_equal(runner.jobs[0].width, SPACE.split(out["X_eval"][0])[1])
    # feasible designs pass unchanged
    Xf = designs(2)
    np.testing.assert_array_equal(evaluate(problem, Xf)["X_eval"], Xf)


@pytest.mark.parametrize("d, expected", [
    ({"strip": {"heigth": [10.0, 10.0], "width": [10.0, 10.0]}},
     "strip: unknown key(s) ['heigth'], missing ['height']"),
    ({"strip": {"width": [10.0, 10.0]}}, "strip: missing ['height']"),
    ({"strip": {"height": [10.0, 10.0], "width": [10.0, 10.0]}, "solver": {"du_maxx": 1}},
     "unknown solver key(s) ['du_maxx']"),
])
def test_setup_from_dict_names_a_misspelt_key(d, expected):
    with pytest.raises(ValueError) as info:
        PeelSetup.from_dict(d)
    msg = str(info.value)
    assert "\n" not in msg and expected in msg, msg


def test_only_the_models_geometry_error_is_a_failed_design(monkeypatch):
    from peelshape.errors import GeometryError
    from peelshape.problems.peel import STATUS_DEFECT

    problem = WeightedPeelProblem(SPACE, **COARSE)

    def geometry(setup):
        raise GeometryError("not representable")

    monkeypatch.setattr(peel_module, "simulate", geometry)
    out = evaluate(problem, designs(2))
    np.testing.assert_array_equal(out["status"], STATUS_FAILED)
    assert problem.n_defects == 0

    def bug(setup):
        raise ZeroDivisionError("float division by zero\nsecond line")

    monkeypatch.setattr(peel_module, "simulate", bug)
    record = peel_design(problem.job(designs(1)[0]))
    assert record["status"] == STATUS_DEFECT
    assert record["defect"] == "ZeroDivisionError: float division by zero"
    out = evaluate(problem, designs(3))
    np.testing.assert_array_equal(out["status"], STATUS_DEFECT)
    np.testing.assert_array_equal(out["G"][:, -1], 1.0)  # infeasible, like a failed peel
    np.testing.assert_array_equal(out["F"], FAILED_COST)
    assert problem.n_defects == 3
    assert problem.defect_messages == ("ZeroDivisionError: float division by zero",) * 3
    # the count travels with the problem (checkpoints)
    assert pickle.loads(pickle.dumps(problem)).n_defects == 3
