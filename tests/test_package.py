"""The package on its own: notebook-safe plotting, short reprs, the CLI's version, peel and plot
commands, the Pareto archive, and docs that cite only what the repository holds."""

import json
import os
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "PYTHONPATH": str(ROOT / "src") + os.pathsep + os.environ.get(
    "PYTHONPATH", "")}
RUN_4_2 = ROOT / "studies" / "results" / "paper_4_2"


def cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "peelshape.cli", *map(str, args)],
                          capture_output=True, text=True, env=ENV, timeout=timeout)


@pytest.fixture(scope="module")
def reference_peel():
    from peelshape import PeelSetup, Solver, Strip, simulate

    return simulate(PeelSetup(Strip.uniform(), solver=Solver(n_elements=40, accuracy=1e-2),
                              snapshot_u=(5, 20, 40)))


# ---- notebook-safe plotting ------------------------------------------------------------------


def test_importing_plotting_keeps_the_backend():
    code = ("import matplotlib; matplotlib.use('svg'); import sys, peelshape.plotting; "
            "print(matplotlib.get_backend(), 'matplotlib.pyplot' in sys.modules)")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=ENV,
                       timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.split() == ["svg", "False"]


def test_helpers_take_the_simulators_objects(reference_peel):
    from matplotlib.figure import Figure

    from peelshape import plotting

    res = reference_peel
    for snaps in (res, res.snapshots, [(s.u, s.axis, s.lower_surface) for s in res.snapshots]):
        ax = Figure().subplots()
        plotting.deformed_strip(ax, snaps)
        labels = [t.get_text() for t in ax.get_legend().get_texts()]
        assert labels[:3] == ["lower surface", "axis", "substrate"]
        assert labels[3:] == [f"u = {s.u:.1f}" for s in res.snapshots]
        # tight limits: the data fill the axes up to a 3 % margin (no blank band)
        xy = np.vstack([np.vstack([s.axis, s.lower_surface]) for s in res.snapshots])
        span = max(np.ptp(xy[:, 0]), xy[:, 1].max())
        assert ax.get_ylim()[1] <= xy[:, 1].max() + 0.031 * span
        assert ax.get_xlim()[0] >= xy[:, 0].min() - 0.031 * span
    ax = Figure().subplots()
    plotting.peel_force(ax, res)
    assert np.array_equal(ax.get_lines()[0].get_ydata(), res.peel_force)
    assert any("nN" in a.get_ylabel() for a in ax.child_axes)  # the force in nN too


def test_run_figures_from_the_committed_4_2_run(tmp_path):
    from peelshape.plotting import outside_reference, study_figures

    run = tmp_path / "paper_4_2"
    shutil.copytree(RUN_4_2, run)
    written = {p.name for p in study_figures(run)}
    assert written == {"best_shape.png", "peel_force.png", "deformed.png", "convergence.png"}
    P = np.array([[1.0, 2.9, 1.0], [1.0, 3.0, 1.0], [0.0, 1.0, 1.0], [2.0, 1.0, 0.5]])
    assert outside_reference(P).tolist() == [False, True, True, False]


# ---- reprs -----------------------------------------------------------------------------------


def test_short_reprs(reference_peel):
    from peelshape.algorithms import make_algorithm
    from peelshape.geometry import DesignSpace
    from peelshape.problems import ThreeObjectivePeelProblem, WeightedPeelProblem
    from peelshape.problems.check import GACheckProblem

    r = repr(reference_peel)
    assert len(r) < 400 and r.startswith("PeelResult(status='detached'")
    assert f"u_detach={reference_peel.u_detach:.6g}" in r and "n_newton=" in r
    assert repr(reference_peel.snapshots[0]).startswith("Snapshot(u=5")
    options = dict(n_el_h=40, solver_options={"accuracy": 1e-2})
    w = WeightedPeelProblem(DesignSpace(n_el_opt=10), c_p=0.1, **options)
    t = ThreeObjectivePeelProblem(DesignSpace(n_el_opt=10), **options)
    objects = [w, t, GACheckProblem(), make_algorithm("paper_ga", w, {"n_gen": 11}),
               make_algorithm("ga", w, {"pop_size": 20}), make_algorithm("de", w),
               make_algorithm("pso", w), make_algorithm("nsga2", t),
               make_algorithm("nsga3", t)]
    for obj in objects:
        text = repr(obj)
        assert " at 0x" not in text and len(text) < 300, text
    assert repr(w).startswith("WeightedPeelProblem(c_p=0.1, c_c=1, n_var=22")
    assert repr(objects[3]).endswith("generations=10)")
    assert repr(objects[4]) == "GA('ga', pop_size=20)"


# ---- CLI ---------------------------------------------------------------------------------


def test_version():
    from peelshape import __version__

    r = cli("--version")
    assert r.returncode == 0 and r.stdout.strip() == f"peelshape {__version__}"


def test_peel_the_committed_best_design_gives_the_runs_psi(tmp_path):
    # the committed run's settings from its summary: the same peel, the same Psi
    out = tmp_path / "peel"
    r = cli("peel", RUN_4_2 / "best_design.csv", "--out", out)
    assert r.returncode == 0, r.stderr
    got = json.loads((out / "peel.json").read_text())
    run = json.loads((RUN_4_2 / "summary.json").read_text())
    assert abs(got["psi"] - run["best_psi"]) <= 1e-9
    assert got["settings"]["n_el_h"] == run["parameters"]["n_el_h"]
    assert "backend" not in got["settings"] and "n_rejected" in got["counts"]
    assert got["SI"]["Pi_ext [1e-18 J]"] == pytest.approx(2 * run["Pi_ext"], rel=1e-4)
    assert f"Psi = {run['best_psi']:.4f}"[:10] in r.stdout and "difference" in r.stdout
    assert {p.name for p in out.glob("*.png")} == {"peel_force.png", "deformed.png"}
    # the plain defaults (4 FE elements per design element, L_c = 0.5 L, no du_max cap of
    # the run's) agree as closely
    r = cli("peel", RUN_4_2 / "best_design.csv", "--out", tmp_path / "plain",
            "--no-run-settings", "--no-plots")
    assert r.returncode == 0, r.stderr
    plain = json.loads((tmp_path / "plain" / "peel.json").read_text())
    assert plain["psi"] == pytest.approx(got["psi"], rel=1e-4)
    assert plain["settings"]["from_run"] is None


def test_peel_a_runs_best_design_gives_its_psi(tmp_path):
    from peelshape.studies import runner
    from peelshape.studies.config import load_config

    cfg_path = tmp_path / "c.yaml"
    cfg_path.write_text("kind: optimize\ngenerations: 1\noutput: {refine_check: false}\n")
    s = runner.run_study(load_config(cfg_path, quick=True), tmp_path / "run",
                         progress=lambda line: None, quick=True)
    r = cli("peel", tmp_path / "run" / "best_design.csv", "--out", tmp_path / "peel",
            "--no-plots")
    assert r.returncode == 0, r.stderr
    got = json.loads((tmp_path / "peel" / "peel.json").read_text())
    assert abs(got["psi"] - s["best_psi"]) <= 1e-9 and "difference" in r.stdout


def test_peel_rejects_a_bad_file_in_one_line(tmp_path):
    bad = tmp_path / "bad.csv"
    bad.write_text("S,H\n0,25\n200,25\n")
    r = cli("peel", bad, "--out", tmp_path / "o")
    assert r.returncode == 2 and "missing column" in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


# ---- the Pareto archive --------------------------------------------------------------------


def test_archive_keeps_every_non_dominated_point_once():
    from peelshape.studies.population import empty_archive as _empty_archive, update_archive

    a = _empty_archive(2)
    F1 = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]])  # the third dominated
    a = update_archive(a, F1, np.arange(6.0).reshape(3, 2), np.ones(3), [1, 2, 3])
    assert a["F"].tolist() == F1[:2].tolist() and a["evaluation"].tolist() == [1, 2]
    # a duplicate is not added; a new point dominating the first replaces it
    F2 = np.array([[1.0, 0.0, 0.0], [-1.0, 1.0, 0.0], [0.5, 0.5, 0.0]])
    a = update_archive(a, F2, np.zeros((3, 2)), np.ones(3), [4, 5, 6])
    assert a["F"].tolist() == [[1.0, 0.0, 0.0], [-1.0, 1.0, 0.0], [0.5, 0.5, 0.0]]
    assert a["evaluation"].tolist() == [2, 5, 6]


# ---- docs --------------------------------------------------------------------------------


def test_no_reference_to_documents_users_do_not_have():
    hits = []
    paths = [ROOT / "README.md", *(ROOT / "docs").rglob("*.md"), *(ROOT / "src").rglob("*.py"),
             *(ROOT / "studies").rglob("*.md"), *(ROOT / "studies").rglob("*.json"),
             *(ROOT / "studies").rglob("*.yaml")]
    for p in paths:
        text = p.read_text()
        for m in re.finditer(r"SPEC|[Ii]ssue \d", text):
            hits.append(f"{p.relative_to(ROOT)}: {text[max(m.start() - 20, 0):m.end() + 20]!r}")
    assert not hits, hits[:5]
    # every "docs/<page>.md" cited exists
    cited = set()
    for p in paths:
        cited |= set(re.findall(r"docs/([\w-]+\.md)", p.read_text()))
    assert cited and all((ROOT / "docs" / c).exists() for c in cited), cited


def test_studies_doc_holds_the_schema_table():
    from peelshape.studies.schema import schema_table

    text = (ROOT / "docs" / "studies.md").read_text()
    block = text.split("<!-- schema:begin -->\n", 1)[1].split("<!-- schema:end -->", 1)[0]
    assert block.strip() == schema_table().strip(), (
        "docs/studies.md is out of date: paste `peelshape schema` between the schema markers")


# ---- the first run's compile is said and left out of rates ---------------------------------


def test_first_run_says_that_kernels_compile(monkeypatch):
    from peelshape import cli as cli_module

    monkeypatch.setattr(cli_module, "_kernels_cached", lambda: False)
    lines = []
    cli_module.prepare_kernels(say=lines.append)
    assert len(lines) == 2 and "compiling the numba peel kernels" in lines[0]
    assert "leave this out" in lines[1]
    monkeypatch.setattr(cli_module, "_kernels_cached", lambda: True)
    assert cli_module.prepare_kernels(say=lines.append) >= 0.0 and len(lines) == 2


def test_progress_rate_leaves_the_set_up_out(monkeypatch, tmp_path):
    """The set-up (the reference peel, where a first run compiles) is not in the rate."""
    import time

    from peelshape.studies import loop, runner
    from peelshape.studies.config import load_config

    build = loop.RunSpec.build_problem

    def slow_build(self, r):
        time.sleep(5.0)  # a stand-in for the ~40 s compile of a first run
        return build(self, r)

    monkeypatch.setattr(loop.RunSpec, "build_problem", slow_build)
    cfg_path = tmp_path / "c.yaml"
    cfg_path.write_text("kind: optimize\ngenerations: 0\n")
    lines = []
    runner.run_study(load_config(cfg_path, quick=True), tmp_path / "run",
                     progress=lines.append, quick=True)
    rate = float(re.search(r"\|\s*([\d.]+) evals/s", lines[0]).group(1))
    n = int(re.search(r"\| (\d+) evals", lines[0]).group(1))
    assert rate > n / 5.0, lines[0]


# ---- comparisons only where they apply ---------------------------------------------------


def test_reports_compare_with_the_paper_only_where_it_applies():
    from peelshape.studies.report import run_report

    s42 = json.loads((RUN_4_2 / "summary.json").read_text())
    assert "## Result against the paper" in run_report(s42) and "Sect. 4.2" in run_report(s42)
    custom = {**s42, "parameters": {**s42["parameters"], "c_p": 0.5}}
    text = run_report(custom)
    assert "against the paper" not in text and "| - |" not in text
    assert "no result for these settings" in text
    member = json.loads((ROOT / "studies/results/pareto/nsga2/summary.json").read_text())
    text = run_report(member)
    assert "c_p = 1, c_c = 1" not in text and "Sect. 4.2" not in text
    assert "paper's description" not in text and "## Fronts" in text


def test_cli_has_no_backend_option(capsys):
    from peelshape.cli import main

    for command in (["benchmark"], ["peel", "design.csv"]):
        with pytest.raises(SystemExit):
            main([*command, "--backend", "numba"])
        assert "unrecognized arguments: --backend" in capsys.readouterr().err
