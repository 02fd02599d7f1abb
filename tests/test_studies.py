"""Study files, the strict config loader, the run folder's fixed files, checkpoints and resume.

Every file in studies/ runs here in --quick mode; a run killed with SIGKILL in the middle of a
generation and resumed ends bit-identical to an uninterrupted run (PaperGA, NSGA-II, CMA-ES);
the other algorithms are interrupted between generations in-process and resumed.
"""

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import dill
import numpy as np
import pytest
import yaml

from peelshape.geometry import CONSTRAINT_RTOL, DesignSpace, volume
from peelshape.studies import schema
from peelshape.studies.config import ConfigError, load_config, parse_yaml, resolve_config
from peelshape.studies.runner import (PARAMETER_KEYS, SUMMARY_KEYS, place_against_fronts,
                                      run_study)

ROOT = Path(__file__).resolve().parents[1]
STUDIES = sorted((ROOT / "studies").glob("*.yaml"))
ENV = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get(
    "PYTHONPATH", "")}


def quiet(line):
    pass


def cli(*args, timeout=120):
    return subprocess.run([sys.executable, "-m", "peelshape.cli", *map(str, args)],
                          capture_output=True, text=True, env=ENV, timeout=timeout)


def write_yaml(path, text):
    path.write_text(text)
    return path


# ---------------------------------------------------------------------------------------------
# every study file, quick
# ---------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def quick_dir(tmp_path_factory):
    return tmp_path_factory.mktemp("quick")


def run_quick(path, out):
    from peelshape.plotting import study_figures

    cfg = load_config(path, quick=True)
    result = run_study(cfg, out, progress=quiet, source=str(path), quick=True)
    return cfg, result, study_figures(out)


def test_there_are_the_study_files():
    names = {p.stem for p in STUDIES}
    assert names >= {"benchmark", "paper_4_2", "paper_4_2_2", "paper_4_3_weights",
                     "paper_4_4_volume", "paper_4_5_contact", "ga_check", "pareto",
                     "comparison", "default"}


@pytest.mark.parametrize("path", STUDIES, ids=[p.stem for p in STUDIES])
def test_study_file_runs_quick(path, quick_dir):
    out = quick_dir / path.stem
    cfg, result, plots = run_quick(path, out)
    kind = cfg["kind"]
    assert (out / "config.yaml").exists() and (out / "report.md").exists()
    assert plots and all(Path(p).exists() and Path(p).suffix == ".png" for p in plots)
    if kind == "optimize":
        check_run_folder(out)
    elif kind == "family":
        study = json.loads((out / "study.json").read_text())
        assert len(study["members"]) == min(3, len(yaml.safe_load(path.read_text())["members"]))
        for m in study["members"]:
            check_run_folder(out / m["folder"])
        assert (out / "family_shapes.png").exists() and (out / "family_peel_force.png").exists()
    elif kind == "pareto":
        study = json.loads((out / "study.json").read_text())
        assert set(study["fronts"]) == {"nsga2", "nsga3"}
        for label, f in study["fronts"].items():
            check_run_folder(out / label, multi=True)
            assert f["n_nondominated"] >= 1 and f["hypervolume"] > 0
            # hypervolume against evaluations, ending at the final front's values
            hist = f["hv_history"]
            assert len(hist) >= 2 and hist[-1][0] == f["n_evaluations"]
            assert [e for e, _, _ in hist] == sorted(e for e, _, _ in hist)
            assert hist[-1][1] == pytest.approx(f["hypervolume"], rel=1e-12)
            assert hist[-1][2] == f["n_nondominated"]
        assert (out / "pareto_front.png").exists() and (out / "hypervolume.png").exists()
        assert "## Hypervolume against evaluations" in (out / "report.md").read_text()
    elif kind == "comparison":
        study = json.loads((out / "study.json").read_text())
        assert [a["name"] for a in study["algorithms"]] == ["paper_ga", "ga", "de", "pso",
                                                             "cmaes"]
        for a in study["algorithms"]:
            assert len(a["best_at_budget"]) == 2 and all(v is not None
                                                         for v in a["best_at_budget"])
            assert all(e >= study["max_evaluations"] for e in a["evaluations"])
    elif kind == "check":
        check_check_folder(out, cfg)
    elif kind == "benchmark":
        assert (out / "benchmark.csv").exists() and (out / "curves.npz").exists()
        assert "Table 2" in (out / "report.md").read_text()


def check_run_folder(out, multi=False):
    """The fixed forms of summary.json and best_design.csv, and the other files of a run."""
    s = json.loads((out / "summary.json").read_text())
    for key in SUMMARY_KEYS:
        assert key in s, key
    for key in PARAMETER_KEYS:
        assert key in s["parameters"], key
    assert s["status"] == "finished" and s["units"]["length"] == "L0 = 1 nm"
    assert isinstance(s["machine"], str) and s["wall_s"] > 0
    p = s["parameters"]
    lines = (out / "best_design.csv").read_text().splitlines()
    assert lines[0] == "S,H,W"
    rows = [tuple(float(v) for v in line.split(",")) for line in lines[1:]]
    assert len(rows) == p["n_el_opt"] + 1
    S, H, W = map(np.array, zip(*rows))
    assert np.array_equal(S, np.linspace(0.0, p["length"], p["n_el_opt"] + 1))
    # full precision: the design read back meets the volume bound and gives V / V_max exactly
    V = volume(H, W, p["length"])
    assert V <= p["V_max"] * (1 + CONSTRAINT_RTOL)
    assert V / p["V_max"] == s["volume_ratio"]
    for line in lines[1:]:
        for v in line.split(","):
            assert repr(float(v)) == v
    # the re-peel reproduces the run's cost
    assert s["repeel"]["rel_diff"] < 1e-12
    for name in ("config.yaml", "log.csv", "population.npz", "best_peel.npz", "report.md"):
        assert (out / name).exists(), name
    assert not (out / "checkpoint.pkl").exists()
    log = (out / "log.csv").read_text().splitlines()
    assert log[0].startswith("# units")
    assert log[1].split(",")[:2] == ["generation", "evaluations"]
    assert ("hypervolume" in log[1]) == multi
    with np.load(out / "best_peel.npz") as d:
        for key in ("u", "P", "Pi_int", "Pi_adh", "snapshot/0/axis", "snapshot/0/lower", "S",
                    "units"):
            assert key in d.files, key
    if multi:
        front = (out / "front.csv").read_text().splitlines()
        assert front[0].startswith("# units") and front[1].startswith("index,F_1,F_2,F_3")
    return s


def check_check_folder(out, cfg):
    s = json.loads((out / "summary.json").read_text())
    assert not (out / "best_design.csv").exists() and not (out / "log.csv").exists()
    assert set(s["seeds"]) == {str(k) for k in cfg["seeds"]}
    for r in s["seeds"].values():
        for key in ("best_x", "best_cost", "rel_error"):
            assert len(r[key]) == cfg["generations"] + 1
        assert all(b >= a for a, b in zip(r["rel_error"][1:], r["rel_error"]))  # monotone
    assert 0.0 <= s["solved_share"] <= 1.0


def test_paper_4_2_compares_with_the_benchmark_shape(quick_dir):
    out = quick_dir / "paper_4_2"
    if not (out / "summary.json").exists():
        run_quick(ROOT / "studies" / "paper_4_2.yaml", out)
    s = json.loads((out / "summary.json").read_text())
    assert s["benchmark"]["shape"] == ["V", "I"] and s["benchmark"]["u_inf_ratio"] > 0
    assert s["refined"]["n_el_h"] == 2 * s["parameters"]["n_el_h"]
    assert s["paper"]["best_psi"] == 1.948
    with np.load(out / "best_peel.npz") as d:
        assert "benchmark/u" in d.files and "benchmark/P" in d.files
    text = (out / "report.md").read_text()
    assert "1.948" in text and "u_inf / u_inf" in text


def test_pareto_places_the_weighted_optima(quick_dir, tmp_path):
    fam = quick_dir / "paper_4_3_weights"
    if not (fam / "study.json").exists():
        run_quick(ROOT / "studies" / "paper_4_3_weights.yaml", fam)
    cfg_path = write_yaml(tmp_path / "p.yaml", f"kind: pareto\nweighted_results: {fam}\n"
                                               "algorithms: [{name: nsga2}]\n")
    cfg = load_config(cfg_path, quick=True)
    study = run_study(cfg, tmp_path / "out", progress=quiet, quick=True)
    placed = study["weighted_optima"]
    assert len(placed) == 3
    for w in placed:
        r = w["against"]["nsga2"]
        assert r["distance"] >= 0 and isinstance(r["dominated"], bool)
    assert "dominated" in (tmp_path / "out" / "report.md").read_text()


def test_place_against_fronts_geometry():
    front = {"a": np.array([[-1.0, 1.0, -1.0], [-2.0, 2.0, -2.0]])}
    summ = lambda e, i, c: {"ext_norm": e, "int_norm": i, "c_norm": c,  # noqa: E731
                            "parameters": {"c_p": 1.0, "c_c": 1.0}}
    placed = place_against_fronts([("on", summ(1.0, 1.0, 1.0)), ("worse", summ(0.5, 1.5, 0.5)),
                                   ("better", summ(3.0, 0.5, 3.0))], front)
    on, worse, better = (p["against"]["a"] for p in placed)
    assert on["distance"] == 0 and not on["dominated"]
    assert worse["dominated"] and worse["distance"] > 0
    assert not better["dominated"] and better["dominates_front_points"] == 2


# ---------------------------------------------------------------------------------------------
# resume: SIGKILL mid-generation (subprocess), and in-process interruption for the others
# ---------------------------------------------------------------------------------------------

RESUME_CONFIGS = {
    "paper_ga": ("optimize", "kind: optimize\nalgorithm: {name: paper_ga}\ngenerations: 3\n"),
    "cmaes": ("optimize", "kind: optimize\nalgorithm: {name: cmaes}\ngenerations: 3\n"),
    "nsga2": ("pareto", "kind: pareto\nalgorithms: [{name: nsga2}]\ngenerations: 3\n"
                        "weighted_results: nowhere\n"),
}


def _run_folder(out, kind, name):
    return out / name if kind == "pareto" else out


def _checkpoint_generations(path):
    """Generations recorded in a checkpoint (it is replaced atomically: safe to read)."""
    with open(path, "rb") as f:
        return len(dill.load(f)["rows"])


def _population(folder):
    with np.load(folder / "population.npz") as d:
        return d["X"], d["F"]


@pytest.mark.parametrize("name", sorted(RESUME_CONFIGS))
def test_sigkill_mid_generation_then_resume_is_bit_identical(name, tmp_path):
    kind, text = RESUME_CONFIGS[name]
    cfg_path = write_yaml(tmp_path / f"{name}.yaml", text)
    # the uninterrupted run (in this process)
    ref = tmp_path / "ref"
    run_study(load_config(cfg_path, quick=True), ref, progress=quiet, quick=True)
    # the same run in a subprocess, killed after its second checkpoint
    out = tmp_path / "killed"
    folder = _run_folder(out, kind, name)
    ckpt = folder / "checkpoint.pkl"
    proc = subprocess.Popen([sys.executable, "-m", "peelshape.cli", "run", str(cfg_path),
                             "--quick", "--out", str(out), "--no-plots"],
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=ENV)
    seen, deadline = None, time.time() + 90
    try:
        while time.time() < deadline:
            if ckpt.exists():
                st = ckpt.stat()
                if (st.st_ino, st.st_mtime_ns) != seen:
                    seen = (st.st_ino, st.st_mtime_ns)
                    if _checkpoint_generations(ckpt) >= 2:
                        break
            assert proc.poll() is None, proc.stderr.read().decode()
            time.sleep(0.005)
        else:
            pytest.fail("no second checkpoint within 90 s")
        proc.send_signal(signal.SIGKILL)
    finally:
        proc.wait(timeout=30)
    assert proc.returncode == -signal.SIGKILL
    # killed inside generation 2: the checkpoint holds generations 0 and 1, nothing finished
    assert _checkpoint_generations(ckpt) == 2
    assert not (folder / "summary.json").exists()
    # without --resume the folder is refused, with one line
    r = cli("run", cfg_path, "--quick", "--out", out, "--no-plots")
    assert r.returncode != 0 and "--resume" in r.stderr and len(r.stderr.splitlines()) == 1
    r = cli("run", cfg_path, "--quick", "--out", out, "--no-plots", "--resume")
    assert r.returncode == 0, r.stderr
    assert "resuming" in r.stdout
    X0, F0 = _population(_run_folder(ref, kind, name))
    X1, F1 = _population(folder)
    assert np.array_equal(X0, X1) and np.array_equal(F0, F1)
    s0 = json.loads((_run_folder(ref, kind, name) / "summary.json").read_text())
    s1 = json.loads((folder / "summary.json").read_text())
    assert s0["best_psi"] == s1["best_psi"] and s1["segments"] == 2
    assert s0["n_evaluations"] == s1["n_evaluations"]
    if kind == "pareto":  # the archive of every non-dominated design survives the kill
        _assert_same_archive(_run_folder(ref, kind, name), folder)
    # the log restarted from the checkpoint: one row per generation, no duplicates
    gens = [int(row["generation"]) for row in csv.DictReader(
        line for line in (folder / "log.csv").read_text().splitlines()
        if not line.startswith("#"))]
    assert gens == list(range(4))
    # a finished run is not recomputed
    mtime = (folder / "summary.json").stat().st_mtime_ns
    r = cli("run", cfg_path, "--quick", "--out", out, "--no-plots")
    assert r.returncode == 0 and "not recomputed" in r.stdout
    assert (folder / "summary.json").stat().st_mtime_ns == mtime


def _assert_same_archive(a, b):
    sa = json.loads((a / "summary.json").read_text())
    sb = json.loads((b / "summary.json").read_text())
    assert sa["archive_size"] == sb["archive_size"] >= sa["n_nondominated"] > 0
    assert sa["archive_hypervolume"] == sb["archive_hypervolume"] >= sa["hypervolume"]
    with np.load(a / "archive_designs.npz") as da, np.load(b / "archive_designs.npz") as db:
        for key in ("X_eval", "F", "evaluation"):
            assert np.array_equal(da[key], db[key])
    assert (a / "archive_front.csv").read_text() == (b / "archive_front.csv").read_text()


class _Stop(KeyboardInterrupt):
    pass


@pytest.mark.parametrize("name", ["ga", "de", "pso", "nsga3"])
def test_interrupted_then_resumed_equals_uninterrupted(name, tmp_path):
    multi = name.startswith("nsga")
    text = (f"kind: pareto\nalgorithms: [{{name: {name}}}]\ngenerations: 3\n"
            "weighted_results: nowhere\n" if multi else
            f"kind: optimize\nalgorithm: {{name: {name}}}\ngenerations: 3\n")
    cfg = load_config(write_yaml(tmp_path / "c.yaml", text), quick=True)
    run_study(cfg, tmp_path / "ref", progress=quiet, quick=True)
    calls = []

    def stop_after_two(line):
        calls.append(line)
        if len(calls) == 2:  # after the second checkpoint
            raise _Stop

    with pytest.raises(_Stop):
        run_study(cfg, tmp_path / "cut", progress=stop_after_two, quick=True)
    run_study(cfg, tmp_path / "cut", progress=quiet, resume=True, quick=True)
    sub = name if multi else ""
    X0, F0 = _population(tmp_path / "ref" / sub)
    X1, F1 = _population(tmp_path / "cut" / sub)
    assert np.array_equal(X0, X1) and np.array_equal(F0, F1)
    if multi:
        _assert_same_archive(tmp_path / "ref" / sub, tmp_path / "cut" / sub)


def test_cmaes_state_survives_pickling():
    from pymoo.termination.max_gen import MaximumGenerationTermination

    from peelshape.algorithms import make_algorithm
    from peelshape.algorithms.cmaes import CMAES, GeneratorNormal
    from peelshape.problems import GACheckProblem

    problem = GACheckProblem()
    alg = make_algorithm("cmaes", problem, {"pop_size": 4})
    assert isinstance(alg, CMAES)
    alg.setup(problem, termination=MaximumGenerationTermination(6), seed=1)
    alg.next()
    alg.next()
    copy = dill.loads(dill.dumps(alg))
    # the sampler and the algorithm share one Generator after unpickling
    assert isinstance(copy.es.opts["randn"], GeneratorNormal)
    assert copy.es.opts["randn"].rng is copy.random_state
    np.random.seed(123)  # the global generator must not matter
    while alg.has_next():
        alg.next()
    np.random.seed(999)
    while copy.has_next():
        copy.next()
    assert np.array_equal(alg.pop.get("X"), copy.pop.get("X"))


# ---------------------------------------------------------------------------------------------
# the strict loader
# ---------------------------------------------------------------------------------------------


@pytest.mark.parametrize("body, expected", [
    ("problem:\n  c_pp: 1\n", ["problem.c_pp", "did you mean 'c_p'"]),
    ("problem:\n  c_p: abc\n", ["problem.c_p", "'abc'", "expected a number"]),
    ("problem:\n  V_max: 1000\n", ["problem.V_max", "1000.0", "L*H_min*W_min", "8000.0"]),
])
def test_bad_config_gives_one_clear_line(body, expected, tmp_path):
    path = write_yaml(tmp_path / "bad.yaml", body)
    r = cli("run", path, "--out", tmp_path / "out")
    assert r.returncode != 0
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1, r.stderr
    assert "Traceback" not in r.stderr
    for text in expected:
        assert text in lines[0], lines[0]
    assert "line 2" in lines[0]
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("body, expected", [
    ("generations: 2.5\n", "generations = 2.5: expected an integer"),
    ("generations: -1\n", "out of range"),
    ("kind: optimise\n", "did you mean 'optimize'"),
    ("algorithm: {name: nsga2}\n", "algorithm.name = 'nsga2': not allowed"),
    ("algorithm: {options: {n_totl: 5}}\n", "did you mean 'n_total'"),
    ("algorithm: {options: {n_total: 5}}\n", "n_total must exceed"),
    ("seeds: [1, 2]\n", "seeds: not used by a study of kind 'optimize'"),
    ("problem: {n_el_h: 33}\n", "must be a multiple of n_el_opt"),
    ("problem: {contact_length: 300}\n", "(0, L]"),
    ("problem: {V_max: 100 nm}\n", "units of volume"),
    ("problem: {H_min: 50}\n", "must be < H_max"),
    ("problem: {c_p: 0, c_c: 0}\n", "must not both be 0"),
    ("problem: {c_p: true}\n", "got a boolean"),
    ("problem:\n  c_p: 1\n  c_p: 2\n", "given twice"),
    ("problem: [1\n", "not valid YAML"),
    ("quick: {problem: {n_el_op: 3}}\n", "quick.problem.n_el_op"),
    ("kind: family\n", "members: required key missing"),
    ("kind: family\nmembers: [{problem: {V_max: 10}}]\n", "members[0].problem.V_max"),
    ("kind: comparison\nalgorithms: [{name: nsga2}]\n", "not allowed"),
    ("kind: check\nproblem: {c_p: 1}\n", "problem: not used by a study of kind 'check'"),
    ("output: {compare_benchmark: [V]}\n", "two entries"),
])
def test_loader_rejects(body, expected):
    with pytest.raises(ConfigError) as info:
        resolve_config(parse_yaml(body, "t.yaml"), source="t.yaml")
    msg = str(info.value)
    assert "\n" not in msg and expected in msg, msg


def test_quantities_with_units_are_converted(tmp_path):
    a = load_config(write_yaml(tmp_path / "a.yaml", (
        "problem:\n  V_max: 6e-4 um^3\n  contact_length: 100 nm\n  H_min: 0.008 um\n"
        "  solver: {du_max: 0.1 nm, hamaker: 1e-19 J, tolerance: 1e-7}\n")))
    p = a["problem"]
    assert p["V_max"] == pytest.approx(6e5) and p["contact_length"] == pytest.approx(100.0)
    assert p["H_min"] == pytest.approx(8.0) and p["solver"]["hamaker"] == pytest.approx(0.05)
    assert p["solver"]["du_max"] == pytest.approx(0.1)


def test_defaults_come_from_the_schema(tmp_path):
    cfg = load_config(write_yaml(tmp_path / "d.yaml", "kind: optimize\n"))
    assert cfg["name"] == "d" and cfg["generations"] == 400 and cfg["seed"] == 0
    space = DesignSpace()
    p = cfg["problem"]
    for key in ("length", "n_el_opt", "H_min", "H_max", "W_min", "W_max", "H_curv_max",
                "W_curv_max", "V_max"):
        assert p[key] == getattr(space, key)
    assert p["solver"]["du_max"] == 0.1 and p["backend"] == "numba"
    assert cfg["algorithm"] == {"name": "paper_ga", "options": {}}
    check = load_config(write_yaml(tmp_path / "c.yaml", "kind: check\n"))
    assert check["seeds"] == list(range(20)) and check["generations"] == 10


def test_resolved_config_reloads_to_itself(tmp_path):
    for path in STUDIES:
        for quick in (False, True):
            cfg = load_config(path, quick=quick)
            from peelshape.studies.config import dump_config

            again = resolve_config(parse_yaml(dump_config(cfg)), base_dir=path.parent)
            assert again == cfg, path


def test_quick_rules_shrink_the_study():
    cfg = load_config(ROOT / "studies" / "paper_4_3_weights.yaml", quick=True)
    assert cfg["problem"]["n_el_opt"] <= 10 and cfg["generations"] <= 3
    assert cfg["problem"]["n_el_h"] == 4 * cfg["problem"]["n_el_opt"]
    assert cfg["problem"]["solver"]["du_max"] >= 0.5 and len(cfg["members"]) == 3
    assert cfg["algorithm"]["options"]["n_total"] <= 20


def test_schema_table_has_one_row_per_key():
    rows = [line for line in schema.schema_table().splitlines()[2:]]
    assert [r.split(" | ")[0].lstrip("| ") for r in rows] == [f.path for f in schema.FIELDS]
    assert schema.schema_table() in schema.__doc__
    for f in schema.FIELDS:
        assert f.meaning and f.describe_allowed()


def test_default_study_is_small():
    cfg = load_config(ROOT / "studies" / "default.yaml")
    alg = cfg["algorithm"]
    n_total = alg["options"].get("n_total", 100)
    n_eval = n_total + cfg["generations"] * 60
    assert n_eval <= 2000 and cfg["problem"]["n_el_opt"] <= 20
