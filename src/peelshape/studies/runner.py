"""Run a resolved study config into an output folder: ``run_study(config, out_dir, ...)``.

Kinds and what they write (all numbers in L0 / E units, docs/model.md §1; every file says so):

``optimize``
    one run in ``out_dir``:

    - ``config.yaml``      the resolved config (units in its header)
    - ``log.csv``          one row per generation (:data:`LOG_COLUMNS`, or
      :data:`LOG_COLUMNS_MO` for three objectives), first line a ``#`` units comment
    - ``evaluations.csv``  with ``output.log_evaluations``: every evaluation's cost, in order
    - ``population.npz``   the final population: X, X_eval, F, G, CV
    - ``best_design.csv``  ``S,H,W`` of the best design on the optimisation mesh, repr floats
    - ``best_peel.npz``    the best design peeled once more: u, P, Pi_int, Pi_adh, energies,
      snapshots ``snapshot/j/u|axis|lower``, the design; with ``output.compare_benchmark``
      also ``benchmark/...`` (the benchmark shape's curve)
    - ``summary.json``     fixed keys (:data:`SUMMARY_KEYS`) and more, among them
      ``provenance`` (:func:`peelshape.provenance.provenance`: version, git commit, library
      versions) and ``provenance_earlier`` (those of earlier segments, if a resume was
      allowed across a change), ``defects`` and ``defect_messages`` (peels that raised an
      error: see ``log.csv``), with ``output.refine_check`` ``refined`` (the best design
      re-peeled with 2 n_el_h and accuracy / 2, the reference strip likewise; keys ``n_el_h``,
      ``accuracy``, ``psi``, ``rel_diff``) and ``refined_check`` (``delta``, ``limit`` =
      :data:`REFINED_CHECK_LIMIT`, ``passed``; a failed check is also printed); written
      last: its presence with ``"status": "finished"`` marks a finished run
    - ``report.md``        the result next to the paper's (docs/validation.md §2)
    - ``checkpoint.pkl``   every generation; kept at the end (not a result, ignored by git),
      so that ``resume=True`` with a larger ``generations`` extends the run exactly
``family``
    one ``optimize`` run per member in ``out_dir/<member>/``; ``study.json`` and ``report.md``
``pareto``
    one three-objective run per algorithm in ``out_dir/<label>/`` (also ``front.csv``,
    ``front_designs.npz``; its best design is the front member with the least Psi at
    c_p = c_c = 1); ``study.json`` with the weighted optima of ``weighted_results`` against
    the fronts; ``report.md``
``comparison``
    one run per algorithm and seed in ``out_dir/<label>/seed_<seed>/`` with
    ``evaluations.csv``; ``study.json`` (best Psi within the budget per run), ``report.md``
``check``
    the eq. (22) GA check per seed: ``summary.json`` only (with ``config.yaml``, ``report.md``)
``benchmark``
    :func:`peelshape.studies.benchmark.run_benchmark`: ``benchmark.csv``, ``benchmark.json``,
    ``curves.npz``; ``study.json``, ``report.md``

``log.csv`` columns: ``generation`` (0 = the initial population), ``evaluations``
(cumulative), ``best_cost`` (least Psi found so far), ``median_cost`` (median Psi of the
population's feasible designs), ``feasible_share`` (share of this generation's evaluations with
CV = 0: geometry within bounds and the peel detached), ``repair_fallbacks`` (PaperGA: retry
budgets exhausted, docs/model.md §5; GA / DE / PSO: last resorts of the DesignRepair, curvature shrink or
volume move; CMA-ES: the same for the problem's repair), ``repaired`` (designs a repair
changed), ``defects`` (peels of this generation that raised an exception other than the
model's :class:`~peelshape.errors.GeometryError`: program defects, not failed designs; a
generation whose failures are all defects stops the run with the message, otherwise each is
reported on the console and counted in ``summary.json``), ``elapsed_s``; for three objectives ``n_nondominated`` and ``hypervolume`` (of the
population's feasible non-dominated designs, reference point :data:`HV_REFERENCE`) replace the
costs.

Composite studies (family, pareto, comparison, benchmark) write ``study.json`` last (with
``provenance``); its presence marks them finished. A finished run is never recomputed (it is
extended, from its last checkpoint, when ``resume`` comes with a larger ``generations``).

Long runs. The loop is driven here: ``algorithm.setup(problem, termination, seed)``, then
``while algorithm.has_next(): algorithm.next()``, and after every generation a log row, a
progress line (generation, best Psi or hypervolume, evaluations per second, ETA) and a
checkpoint (:mod:`.checkpoint`, atomic). ``resume=True`` reloads the checkpoint, re-attaches the
runner and continues (a checkpoint records the provenance of the software that wrote it;
resuming with another version, commit, dirty state or library version is refused unless
``allow_provenance_change``): peels are deterministic and every random number comes from the
algorithm's pickled Generator, so the run ends exactly (bit for bit) as an uninterrupted one.
Plots are not made here (studies sit left of plotting): the CLI draws them afterwards from the
saved files (:func:`peelshape.plotting.study_figures`).
"""

from __future__ import annotations

import json
import math
import os
import platform
import time
import warnings
from pathlib import Path

import numpy as np
import yaml

from ..geometry import benchmark_shape
from ..provenance import provenance, provenance_changes
from ..problems.peel import (FAILED_COST, PeelJob, ThreeObjectivePeelProblem,
                             WeightedPeelProblem, peel_setup, reference_energies,
                             weighted_cost)
from ..simulate import Solver, simulate
from . import report
from .checkpoint import CHECKPOINT_NAME, load_checkpoint, save_checkpoint, write_text_atomic
from .tables import append_csv, csv_rows, write_csv
from .config import dump_config, member_configs, n_el_h_of, problem_space, solver_options

__all__ = ["RunError", "UNITS", "SUMMARY_KEYS", "PARAMETER_KEYS", "LOG_COLUMNS",
           "LOG_COLUMNS_MO", "HV_REFERENCE", "run_study", "machine_description",
           "read_summary", "is_finished"]

#: Units of every output (docs/model.md §1).
UNITS = {"length": "L0 = 1 nm", "area": "L0^2", "volume": "L0^3", "curvature": "1/L0",
         "energy": "E*L0^3", "force": "E*L0^2", "E": "2 GPa",
         "normalised energies, Psi, V/V_max, weights": "dimensionless",
         "time": "s (wall clock)"}

#: Keys every ``summary.json`` of a run has (other tools read them).
SUMMARY_KEYS = ("best_psi", "ext_norm", "int_norm", "c_norm", "volume_ratio", "u_inf",
                "n_evaluations", "wall_s", "machine", "parameters")
#: Keys of ``summary["parameters"]`` (L0 units).
PARAMETER_KEYS = ("c_p", "c_c", "V_max", "contact_length", "n_el_opt", "n_el_h", "accuracy",
                  "du_max")

LOG_COLUMNS = ("generation", "evaluations", "best_cost", "median_cost", "feasible_share",
               "repair_fallbacks", "repaired", "defects", "elapsed_s")
LOG_COLUMNS_MO = ("generation", "evaluations", "n_nondominated", "hypervolume",
                  "feasible_share", "repair_fallbacks", "repaired", "defects", "elapsed_s")
EVAL_COLUMNS = ("evaluation", "generation", "cost", "feasible", "status")

#: Largest relative difference of the refined re-peel's Psi (2 n_el_h, accuracy / 2) from the
#: run's re-peel for the mesh to count as converged (``summary["refined_check"]``).
REFINED_CHECK_LIMIT = 0.005

#: Hypervolume reference point in the F space of docs/model.md §4.
HV_REFERENCE = (0.0, 3.0, 0.0)

_LOG_UNITS = ("# units: costs (Psi) and hypervolume dimensionless (energies normalised by the "
              "reference strip); elapsed_s in s; generation 0 = initial population; "
              "evaluations cumulative")
_EVAL_UNITS = "# units: cost = Psi, dimensionless (empty for designs that did not detach)"
_FRONT_UNITS = ("# units: normalised energies, F = (-ext_norm, int_norm, -c_norm), psi_11 "
                "(Psi at c_p = c_c = 1) and volume_ratio dimensionless; u_inf in L0 = 1 nm")


class RunError(ValueError):
    """A run that cannot start or continue (one-line message; a ValueError, so the CLI
    reports it as one line like a bad config)."""


# ---------------------------------------------------------------------------------------------
# small helpers
# ---------------------------------------------------------------------------------------------


def machine_description():
    """CPU model, cores, OS and Python, as one line (for summaries and reports)."""
    model = platform.processor() or platform.machine()
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    break
    except OSError:
        pass
    return (f"{model}, {os.cpu_count()} logical cores, {platform.system()} "
            f"{platform.release()}, {platform.python_implementation()} "
            f"{platform.python_version()}, {platform.machine()}")


def _json_default(o):
    if isinstance(o, np.integer):
        return int(o)
    if isinstance(o, np.floating):
        return float(o)
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, tuple):
        return list(o)
    raise TypeError(type(o).__name__)


def _write_json(path, data):
    write_text_atomic(path, json.dumps(data, indent=2, default=_json_default,
                                       allow_nan=False) + "\n")


def read_summary(path):
    """``summary.json`` (or ``study.json``) of a folder as a dict, or None."""
    p = Path(path)
    if p.is_dir():
        p = p / "summary.json"
    try:
        return json.loads(p.read_text())
    except (OSError, ValueError):
        return None


def is_finished(folder, marker="summary.json"):
    """Whether ``folder`` holds a finished run (``marker`` with status finished)."""
    s = read_summary(Path(folder) / marker)
    return bool(s) and s.get("status") == "finished"


def _hms(seconds):
    if seconds is None or not math.isfinite(seconds):
        return "--:--:--"
    s = int(round(seconds))
    return f"{s // 3600:d}:{s // 60 % 60:02d}:{s % 60:02d}"


#: Config keys that may change between the sessions of a run (free text).
_FREE_KEYS = ("description",)

#: What marks a folder as a run's (or a study's) folder.
_RUN_MARKERS = ("config.yaml", CHECKPOINT_NAME, "summary.json", "study.json")


def _check_out_folder(out):
    """Refuse an existing non-empty folder that holds no run (hidden files aside)."""
    if not out.is_dir() or any((out / m).exists() for m in _RUN_MARKERS):
        return
    entries = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    if entries:
        shown = ", ".join(entries[:3]) + (", ..." if len(entries) > 3 else "")
        raise RunError(f"{out} is not empty and holds no run ({shown}); choose an empty or new "
                       "--out")


def _check_config(out, cfg_text_dict, resume=False):
    """Refuse a folder that holds a run of another config.

    A change of ``description`` (free text) is allowed; with ``resume`` also a larger
    ``generations`` (the run is extended).

    Returns
    -------
    dict
        ``{"rewrite": bool, "extend": bool}``: whether config.yaml must be rewritten (an
        allowed change) and whether ``generations`` grew.
    """
    path = out / "config.yaml"
    same = {"rewrite": False, "extend": False}
    if not path.exists():
        return same
    try:
        old = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError):
        return same
    if old == cfg_text_dict:
        return same
    new = cfg_text_dict
    if isinstance(old, dict) and isinstance(new, dict):
        free = set(_FREE_KEYS)
        grown = (resume and isinstance(old.get("generations"), int)
                 and isinstance(new.get("generations"), int)
                 and new["generations"] > old["generations"])
        if grown:
            free.add("generations")
        if {k: v for k, v in old.items() if k not in free} == \
                {k: v for k, v in new.items() if k not in free}:
            return {"rewrite": True, "extend": bool(grown)}
    diff = _first_difference(old, new)
    hint = (" (a larger generations extends a run with --resume)"
            if diff.startswith("generations:") and not resume else "")
    raise RunError(f"{out} holds a run of another config ({diff}){hint}; choose another --out "
                   "or delete the folder")


def _first_difference(a, b, prefix=""):
    if isinstance(a, dict) and isinstance(b, dict):
        for k in list(a) + [k for k in b if k not in a]:
            if k not in a or k not in b:
                where = "only in the new config" if k in b else "only in the folder"
                return f"{prefix}{k}: {where}"
            if a[k] != b[k]:
                return _first_difference(a[k], b[k], f"{prefix}{k}.")
        return prefix.rstrip(".") or "?"
    return f"{prefix.rstrip('.')}: {a!r} in the folder, {b!r} now"


# ---------------------------------------------------------------------------------------------
# one optimisation run
# ---------------------------------------------------------------------------------------------


class _Spec:
    """What one optimisation run needs (built from a resolved config)."""

    def __init__(self, *, label, study, description, problem, objectives, algorithm, options,
                 seed, generations=None, max_evaluations=None, output, config, source, quick):
        self.label, self.study, self.description = label, study, description
        self.problem, self.objectives = problem, objectives
        self.algorithm, self.options, self.seed = algorithm, options, seed
        self.generations, self.max_evaluations = generations, max_evaluations
        self.output, self.config, self.source, self.quick = output, config, source, quick

    @property
    def multi(self):
        return self.objectives == "three"

    def termination(self):
        from pymoo.termination.max_eval import MaximumFunctionCallTermination

        from ..algorithms.registry import generations_termination

        if self.max_evaluations is not None:
            return MaximumFunctionCallTermination(int(self.max_evaluations))
        return generations_termination(self.generations)

    def build_problem(self, runner):
        from ..algorithms.registry import problem_repairs

        p = self.problem
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # reported by the loader already
            space = problem_space(p)
        kw = dict(contact_length=p["contact_length"], n_el_h=n_el_h_of(p),
                  solver_options=solver_options(p), runner=runner,
                  repair=problem_repairs(self.algorithm))
        if self.multi:
            return ThreeObjectivePeelProblem(space, **kw)
        return WeightedPeelProblem(space, p["c_p"], p["c_c"], **kw)


def _individuals(pop, key):
    v = pop.get(key)
    if v is None or (isinstance(v, np.ndarray) and v.dtype == object):
        return None
    return np.asarray(v)


def _evaluated_X(pop):
    X = np.asarray(pop.get("X"), dtype=float)
    Xe = _individuals(pop, "X_eval")
    if Xe is None or Xe.shape != X.shape:
        return X
    return np.asarray(Xe, dtype=float)


def _feasible(pop):
    F = np.asarray(pop.get("F"), dtype=float)
    CV = np.asarray(pop.get("CV"), dtype=float).reshape(-1)
    return (CV <= 0) & np.all(np.isfinite(F), axis=1) & np.all(F < FAILED_COST, axis=1)


_OUT_KEYS = ("ext_norm", "int_norm", "c_norm", "Pi_ext", "Pi_int_max", "Pi_c", "u_inf", "P_max",
             "status")


def _record_of(pop, i):
    rec = {"X": np.asarray(pop[i].X, dtype=float).copy(),
           "X_eval": _evaluated_X(pop[[i]])[0].copy(),
           "F": np.asarray(pop[i].F, dtype=float).copy()}
    for k in _OUT_KEYS:
        v = pop[i].get(k)
        rec[k] = None if v is None else float(v)
    return rec


def _repair_counts(algorithm, state, off):
    """(fallbacks, repaired) of this generation (the log.csv columns of the module docstring);
    the algorithm side counts (:func:`peelshape.algorithms.registry.repair_counts`)."""
    from ..algorithms.registry import repair_counts

    fallbacks, repaired, totals = repair_counts(algorithm, off,
                                                state.get("repair_counts", (0, 0)))
    if totals is not None:
        state["repair_counts"] = totals
    return fallbacks, repaired


def _nondominated(F):
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    if len(F) == 0:
        return np.zeros(0, dtype=int)
    return np.asarray(NonDominatedSorting().do(F, only_non_dominated_front=True), dtype=int)


def hypervolume(F):
    """Hypervolume of points F (k, 3) with the reference point :data:`HV_REFERENCE`."""
    from pymoo.indicators.hv import HV

    F = np.asarray(F, dtype=float)
    if len(F) == 0:
        return 0.0
    return float(HV(ref_point=np.array(HV_REFERENCE))(F))


def _front(pop):
    """Indices (into pop) of the distinct non-dominated feasible individuals."""
    feas = np.flatnonzero(_feasible(pop))
    if len(feas) == 0:
        return feas
    F = np.asarray(pop.get("F"), dtype=float)[feas]
    nd = feas[_nondominated(F)]
    _, first = np.unique(np.asarray(pop.get("F"), dtype=float)[nd], axis=0, return_index=True)
    return nd[np.sort(first)]


def _empty_archive(n_var):
    return {"F": np.zeros((0, 3)), "X_eval": np.zeros((0, n_var)), "u_inf": np.zeros(0),
            "evaluation": np.zeros(0, dtype=int)}


def _dominated_by(A, B):
    """Which rows of A (k, m) some row of B (j, m) dominates (no worse everywhere, better
    somewhere; minimisation)."""
    if len(A) == 0 or len(B) == 0:
        return np.zeros(len(A), dtype=bool)
    le = np.all(B[None, :, :] <= A[:, None, :], axis=2)
    lt = np.any(B[None, :, :] < A[:, None, :], axis=2)
    return np.any(le & lt, axis=1)


def update_archive(archive, F, X_eval, u_inf, evaluation):
    """The archive of every non-dominated feasible design evaluated, updated with one batch.

    Unbounded (no truncation): a point leaves only when a new one dominates it. A new point
    whose F equals an archived one (or an earlier one of the batch) is not added. The order is
    deterministic (survivors in their order, then the new points in batch order), so a resumed
    run rebuilds the same archive bit for bit.

    Parameters
    ----------
    archive : dict
        ``F`` (k, 3), ``X_eval`` (k, n_var), ``u_inf`` (k,), ``evaluation`` (k,) (1-based
        evaluation count of each point).
    F, X_eval, u_inf, evaluation : arrays of the batch's feasible designs (j, 3), (j, n_var),
        (j,), (j,).

    Returns
    -------
    dict
        The new archive (the arrays are new objects).
    """
    F = np.asarray(F, dtype=float).reshape(-1, 3)
    if len(F) == 0:
        return archive
    A = archive["F"]
    keep_new = ~_dominated_by(F, A) & ~_dominated_by(F, F)
    for j in np.flatnonzero(keep_new):  # exact duplicates of archived or earlier points
        if (len(A) and np.any(np.all(A == F[j], axis=1))) or \
                np.any(np.all(F[:j][keep_new[:j]] == F[j], axis=1)):
            keep_new[j] = False
    survivors = ~_dominated_by(A, F[keep_new])
    return {"F": np.vstack([A[survivors], F[keep_new]]),
            "X_eval": np.vstack([archive["X_eval"][survivors],
                                 np.asarray(X_eval, dtype=float)[keep_new]]),
            "u_inf": np.concatenate([archive["u_inf"][survivors],
                                     np.asarray(u_inf, dtype=float)[keep_new]]),
            "evaluation": np.concatenate([archive["evaluation"][survivors],
                                          np.asarray(evaluation, dtype=int)[keep_new]])}


def _archive_generation(algorithm, state):
    """Add this generation's feasible evaluated designs (``algorithm.off``) to the archive."""
    off = algorithm.off
    n_var = algorithm.problem.n_var
    archive = state.get("archive")
    if archive is None:
        archive = state["archive"] = _empty_archive(n_var)
        # an old checkpoint without an archive: the archive starts here
        state["archive_from_generation"] = len(state["rows"])
    if off is None or not len(off):
        return
    ok = np.flatnonzero(_feasible(off))
    if not len(ok):
        return
    n_eval = int(algorithm.evaluator.n_eval)
    first = n_eval - len(off) + 1
    u_inf = _individuals(off, "u_inf")
    state["archive"] = update_archive(
        archive, np.asarray(off.get("F"), dtype=float)[ok], _evaluated_X(off)[ok],
        (np.zeros(len(off)) if u_inf is None else np.asarray(u_inf, dtype=float))[ok],
        first + ok)


def _generation_row(spec, algorithm, state, generation, elapsed):
    pop, off = algorithm.pop, algorithm.off
    n_eval = int(algorithm.evaluator.n_eval)
    feas_off = _feasible(off) if off is not None and len(off) else np.zeros(0, dtype=bool)
    # feasible = the geometry holds and the peel detached (CV = 0), PaperGA's discarded
    # mutants included (their cost was replaced after evaluation, docs/model.md §5 step 8)
    cv_ok = (np.asarray(off.get("CV"), dtype=float).reshape(-1) <= 0
             if off is not None and len(off) else np.zeros(0, dtype=bool))
    fallbacks, repaired = _repair_counts(algorithm, state, off)
    n_defects = int(getattr(algorithm.problem, "n_defects", 0))
    row = {"generation": generation, "evaluations": n_eval,
           "feasible_share": float(cv_ok.mean()) if len(cv_ok) else 0.0,
           "repair_fallbacks": int(fallbacks), "repaired": int(repaired),
           "defects": n_defects - state.get("defects_seen", 0),
           "elapsed_s": round(float(elapsed), 3)}
    if spec.multi:
        idx = _front(pop)
        F = np.asarray(pop.get("F"), dtype=float)[idx]
        row["n_nondominated"] = int(len(idx))
        row["hypervolume"] = hypervolume(F)
        return row
    # best so far, from every evaluated individual of this generation
    if off is not None and len(off):
        F = np.asarray(off.get("F"), dtype=float)[:, 0]
        ok = np.flatnonzero(feas_off)
        if len(ok):
            i = int(ok[np.argmin(F[ok])])
            if state["best"] is None or F[i] < state["best"]["F"][0]:
                state["best"] = _record_of(off, i)
                state["best"]["generation"] = generation
    row["best_cost"] = None if state["best"] is None else float(state["best"]["F"][0])
    Fp = np.asarray(pop.get("F"), dtype=float)[:, 0]
    fp = Fp[_feasible(pop)]
    row["median_cost"] = float(np.median(fp)) if len(fp) else None
    return row


def _eval_rows(algorithm, generation, start):
    off = algorithm.off
    if off is None or not len(off):
        return []
    F = np.array(off.get("F"), dtype=float)
    for j in range(len(off)):  # PaperGA's discarded mutants: the cost they were evaluated at
        fe = off[j].get("F_evaluated")
        if fe is not None:
            F[j] = np.asarray(fe, dtype=float)
    CV = np.asarray(off.get("CV"), dtype=float).reshape(-1)
    feas = (CV <= 0) & np.all(np.isfinite(F), axis=1) & np.all(F < FAILED_COST, axis=1)
    status = _individuals(off, "status")
    rows = []
    for j in range(len(off)):
        rows.append({"evaluation": start + j + 1, "generation": generation,
                     "cost": float(F[j, 0]) if feas[j] and F.shape[1] == 1 else None,
                     "feasible": int(feas[j]),
                     "status": int(status[j]) if status is not None else ""})
    return rows


def _progress_line(spec, row, seg, n_total_gen):
    g = row["generation"]
    if spec.multi:
        what = f"HV {row['hypervolume']:.4f} ({row['n_nondominated']} non-dominated)"
    else:
        b = row["best_cost"]
        what = f"best Psi {b:.5f}" if b is not None else "best Psi  (none feasible yet)"
    dt = time.perf_counter() - seg["t0"]
    evals = row["evaluations"] - seg["evals0"]
    rate = evals / dt if dt > 0 else float("nan")
    gens_done = g - seg["gen0"]
    if spec.max_evaluations is not None:
        left = max(spec.max_evaluations - row["evaluations"], 0)
        eta = left / rate if rate and rate > 0 else None
        where = f"gen {g:>4} | {row['evaluations']}/{spec.max_evaluations} evals"
    else:
        left = n_total_gen - g
        eta = left * dt / gens_done if gens_done > 0 else None
        where = f"gen {g:>4}/{n_total_gen} | {row['evaluations']} evals"
    return (f"[{spec.label}] {where} | {what} | {rate:6.1f} evals/s | elapsed "
            f"{_hms(row['elapsed_s'])} | ETA {_hms(eta)}")


def _config_dict(spec):
    return yaml.safe_load(dump_config(spec.config))


def _check_defects(spec, algorithm, state, row, progress):
    """Report this generation's defects; stop the run if its failures are all defects.

    Raises
    ------
    RunError
        When the generation has defects and no peel that failed for a physical reason (the
        checkpoint of the previous generation is kept).
    """
    from ..problems.peel import STATUS_FAILED

    k = row["defects"]
    if not k:
        return
    problem = algorithm.problem
    messages = getattr(problem, "defect_messages", ()) or ("?",)
    state["defects_seen"] = int(problem.n_defects)
    off = algorithm.off
    status = _individuals(off, "status") if off is not None and len(off) else None
    physical = int(np.count_nonzero(status == STATUS_FAILED)) if status is not None else 0
    what = (f"[{spec.label}] generation {row['generation']}: {k} peel(s) raised an error (a "
            f"defect of the program, not a failed design; {problem.n_defects} in this run), "
            f"first: {messages[0]}")
    if physical == 0:
        raise RunError(f"{what}; the run stops (its failures are defects), the checkpoint of "
                       "the previous generation is kept")
    progress(f"{what}; counted as failed designs, recorded in summary.json")


def _check_provenance(spec, out, state, allow, progress):
    """Refuse (or, with ``allow``, report) a checkpoint written by other software.

    On an allowed change the checkpoint's provenance joins ``state["provenance_earlier"]``
    and the current one is recorded from now on.
    """
    now = provenance()
    old = state.get("provenance")
    changes = provenance_changes(old, now)
    if not changes:
        return
    what = "; ".join(changes)
    if not allow:
        raise RunError(f"{out}: the checkpoint was written by other software ({what}); add "
                       "--allow-provenance-change to continue it anyway, or start afresh in "
                       "another --out")
    progress(f"[{spec.label}] warning: the checkpoint was written by other software ({what}); "
             "continuing as asked")
    state.setdefault("provenance_earlier", []).append(old)
    state["provenance"] = now


def _run_optimisation(spec, out, runner, resume, progress, allow_provenance_change=False):
    """One run into ``out`` (see the module docstring); returns its summary dict."""
    from ..algorithms.registry import make_algorithm

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    ckpt = out / CHECKPOINT_NAME
    change = _check_config(out, _config_dict(spec), resume)
    if change["rewrite"]:  # an allowed change (description, more generations)
        write_text_atomic(out / "config.yaml", dump_config(spec.config, source=spec.source,
                                                           quick=spec.quick))
    if is_finished(out) and not change["extend"]:
        progress(f"[{spec.label}] finished already in {out}: not recomputed")
        return read_summary(out)
    if change["extend"] and not ckpt.exists():
        raise RunError(f"{out}: cannot extend the run to {spec.generations} generations: its "
                       f"final {CHECKPOINT_NAME} is gone; choose another --out")
    if ckpt.exists() and not resume:
        raise RunError(f"{out} holds an unfinished run ({CHECKPOINT_NAME}): add --resume to "
                       "continue it, or choose another --out")
    t_start = time.perf_counter()
    log_path, eval_path = out / "log.csv", out / "evaluations.csv"
    columns = LOG_COLUMNS_MO if spec.multi else LOG_COLUMNS
    log_evals = bool(spec.output.get("log_evaluations"))
    if ckpt.exists():
        try:
            state = load_checkpoint(ckpt)
        except ValueError as exc:
            raise RunError(str(exc)) from None
        _check_provenance(spec, out, state, allow_provenance_change, progress)
        algorithm = state["algorithm"]
        algorithm.problem.attach_runner(runner)
        if change["extend"]:
            if algorithm.termination.force_termination:
                raise RunError(f"{out}: the algorithm stopped on its own; a larger generations "
                               "cannot extend it")
            # the same termination as a run started with the larger number
            algorithm.termination = spec.termination()
            algorithm.termination.update(algorithm)
            progress(f"[{spec.label}] extending the run to {spec.generations} generations")
        progress(f"[{spec.label}] resuming in {out} after generation "
                 f"{state['rows'][-1]['generation'] if state['rows'] else '-'} "
                 f"({state['rows'][-1]['evaluations'] if state['rows'] else 0} evaluations)")
    else:
        if resume:
            progress(f"[{spec.label}] nothing to resume in {out}: starting")
        problem = spec.build_problem(runner)
        algorithm = make_algorithm(spec.algorithm, problem, dict(spec.options))
        algorithm.setup(problem, termination=spec.termination(), seed=int(spec.seed))
        state = {"algorithm": algorithm, "rows": [], "n_eval_rows": 0, "best": None,
                 "elapsed": 0.0, "segments": 0, "provenance": provenance()}
        if spec.multi:
            state["archive"] = _empty_archive(problem.n_var)
            state["archive_from_generation"] = 0
        write_text_atomic(out / "config.yaml", dump_config(spec.config, source=spec.source,
                                                           quick=spec.quick))
    # the log files always restart from the checkpoint's rows (a kill may have left one more)
    write_csv(log_path, _LOG_UNITS, columns, state["rows"])
    if log_evals:
        write_csv(eval_path, _EVAL_UNITS, EVAL_COLUMNS, state.get("eval_rows", []))
    state["segments"] += 1
    elapsed0 = state["elapsed"]
    n_total_gen = spec.generations
    # rates and ETAs from here: the problem is built (the reference strip peeled, so the numba
    # kernels are compiled or loaded), which a first run spends ~40 s on
    seg = {"t0": time.perf_counter(),
           "evals0": state["rows"][-1]["evaluations"] if state["rows"] else 0,
           "gen0": state["rows"][-1]["generation"] if state["rows"] else -1}
    while algorithm.has_next():
        algorithm.next()
        if spec.multi:
            _archive_generation(algorithm, state)
        generation = len(state["rows"])
        elapsed = elapsed0 + time.perf_counter() - t_start
        row = _generation_row(spec, algorithm, state, generation, elapsed)
        append_csv(log_path, columns, [row])
        _check_defects(spec, algorithm, state, row, progress)
        state["rows"].append(row)
        if log_evals:
            ev = _eval_rows(algorithm, generation, len(state.setdefault("eval_rows", [])))
            state["eval_rows"].extend(ev)
            append_csv(eval_path, EVAL_COLUMNS, ev)
        state["elapsed"] = elapsed
        save_checkpoint(ckpt, state)
        progress(_progress_line(spec, row, seg, n_total_gen))
    # the checkpoint stays (ignored by git): a larger generations with --resume extends the run
    return _finish(spec, out, algorithm, state, t_start, elapsed0, runner, progress)


# ---------------------------------------------------------------------------------------------
# the end of a run: re-peel, files, summary, report
# ---------------------------------------------------------------------------------------------


def _tip_x_ratio(H, length):
    """X(L) / L of the reference configuration: dX = sqrt(dS² - dY²), Y = r_eq + H / 2."""
    H = np.asarray(H, dtype=float)
    L_e = length / (len(H) - 1)
    slope = np.diff(H) / L_e / 2.0
    return float(np.sum(L_e * np.sqrt(np.maximum(1.0 - slope**2, 0.0))) / length)


def _shape_description(S, H, W, problem):
    L = problem["length"]
    Lc = problem["contact_length"] if problem["contact_length"] is not None else 0.5 * L
    adh = S >= L - Lc - 1e-9
    i_w = int(np.argmax(W))
    return (f"H = {H[0]:.1f} at the pulled end, {H[-1]:.1f} at the tip (H_min "
            f"{problem['H_min']:g}); mean H {H[~adh].mean():.1f} on the non-adhesive part, "
            f"{H[adh].mean():.1f} on the adhesive part; W peaks at S = {S[i_w] / L:.2f} L "
            f"(W = {W[i_w]:.1f}; the adhesive part starts at S = {(L - Lc) / L:.2f} L), "
            f"W = {W[-1]:.1f} at the tip")


def _peel(problem, X_eval, *, snapshot_u=(), n_el_h=None, accuracy=None):
    """Peel one design with the problem's settings (optionally refined)."""
    job = problem.job(X_eval)
    opts = dict(job.solver_options)
    if accuracy is not None:
        opts["accuracy"] = accuracy
    job = job._replace(solver_options=opts, n_el_h=n_el_h or job.n_el_h)
    setup = peel_setup(*job)
    if snapshot_u:
        setup = setup.with_options(snapshot_u=tuple(snapshot_u))
    return simulate(setup), job


def _norm(result, ref):
    return (result.external_work / ref[0], result.max_internal_energy / ref[1],
            result.contact_energy / ref[2])


def _curve_arrays(prefix, result):
    arrays = {f"{prefix}u": np.asarray(result.u), f"{prefix}P": np.asarray(result.peel_force),
              f"{prefix}Pi_int": np.asarray(result.internal_energy),
              f"{prefix}Pi_adh": np.asarray(result.adhesion_energy)}
    for j, snap in enumerate(result.snapshots):
        arrays[f"{prefix}snapshot/{j}/u"] = np.array(snap.u)
        arrays[f"{prefix}snapshot/{j}/axis"] = snap.axis
        arrays[f"{prefix}snapshot/{j}/lower"] = snap.lower_surface
    for key, attr in (("Pi_ext", "external_work"), ("Pi_int_max", "max_internal_energy"),
                      ("Pi_c", "contact_energy"), ("u_inf", "u_detach"),
                      ("P_max", "max_peel_force")):
        arrays[f"{prefix}{key}"] = np.array(float(getattr(result, attr)))
    arrays[f"{prefix}status"] = np.array(result.status)
    return arrays


def _parameters(spec, problem):
    p = spec.problem
    L = p["length"]
    return {"objectives": "three" if spec.multi else "weighted",
            "c_p": float(p["c_p"]) if not spec.multi else None,
            "c_c": float(p["c_c"]) if not spec.multi else None,
            "V_max": float(p["V_max"]),
            "contact_length": float(problem.contact_length),
            "n_el_opt": int(p["n_el_opt"]), "n_el_h": int(problem.n_el_h),
            "accuracy": _effective(p, "accuracy"), "du_max": _effective(p, "du_max"),
            "length": float(L),
            "H_min": p["H_min"], "H_max": p["H_max"], "W_min": p["W_min"], "W_max": p["W_max"],
            "H_curv_max": p["H_curv_max"], "W_curv_max": p["W_curv_max"],
            "solver_options": solver_options(p)}


def _effective(problem, name):
    """The solver option ``name`` a peel of ``problem`` uses (its value, else the default)."""
    v = problem["solver"].get(name)
    return float(getattr(Solver, name) if v is None else v)


def _final_population(out, algorithm):
    pop = algorithm.pop
    arrays = {"X": np.asarray(pop.get("X"), dtype=float),
              "X_eval": _evaluated_X(pop), "F": np.asarray(pop.get("F"), dtype=float),
              "CV": np.asarray(pop.get("CV"), dtype=float)}
    G = pop.get("G")
    if G is not None and np.asarray(G).dtype != object:
        arrays["G"] = np.asarray(G, dtype=float)
    arrays["units"] = np.array("X, X_eval: nodal H then W in L0 = 1 nm; F: Psi or "
                               "(-ext_norm, int_norm, -c_norm), dimensionless; G, CV: "
                               "normalised constraint values")
    np.savez_compressed(out / "population.npz", **arrays)


def _write_front(out, spec, algorithm):
    """front.csv / front_designs.npz of a three-objective run; returns (rows, best index)."""
    pop = algorithm.pop
    idx = _front(pop)
    F = np.asarray(pop.get("F"), dtype=float)[idx]
    Xe = _evaluated_X(pop)[idx]
    space = algorithm.problem.design_space
    rows = []
    for k, i in enumerate(idx):
        e, it, c = -F[k, 0], F[k, 1], -F[k, 2]
        rows.append({"index": k, "F_1": float(F[k, 0]), "F_2": float(F[k, 1]),
                     "F_3": float(F[k, 2]), "ext_norm": float(e), "int_norm": float(it),
                     "c_norm": float(c), "psi_11": float(weighted_cost(e, it, c, 1.0, 1.0)),
                     "volume_ratio": float(space.volume(Xe[k]) / space.V_max),
                     "u_inf": float(pop[int(i)].get("u_inf"))})
    cols = ("index", "F_1", "F_2", "F_3", "ext_norm", "int_norm", "c_norm", "psi_11",
            "volume_ratio", "u_inf")
    write_csv(out / "front.csv", _FRONT_UNITS, cols, rows)
    np.savez_compressed(out / "front_designs.npz", X_eval=Xe, F=F,
                        units=np.array("X_eval: nodal H then W in L0 = 1 nm; F dimensionless"))
    best = int(np.argmin([r["psi_11"] for r in rows])) if rows else None
    return rows, idx, best


def _write_archive(out, algorithm, state):
    """archive_front.csv / archive_designs.npz: every non-dominated feasible design evaluated
    (:func:`update_archive`); returns (size, hypervolume)."""
    archive = state.get("archive") or _empty_archive(algorithm.problem.n_var)
    space = algorithm.problem.design_space
    F, Xe = archive["F"], archive["X_eval"]
    rows = []
    for k in range(len(F)):
        e, it, c = -F[k, 0], F[k, 1], -F[k, 2]
        rows.append({"index": k, "evaluation": int(archive["evaluation"][k]),
                     "F_1": float(F[k, 0]), "F_2": float(F[k, 1]), "F_3": float(F[k, 2]),
                     "ext_norm": float(e), "int_norm": float(it), "c_norm": float(c),
                     "psi_11": float(weighted_cost(e, it, c, 1.0, 1.0)),
                     "volume_ratio": float(space.volume(Xe[k]) / space.V_max),
                     "u_inf": float(archive["u_inf"][k])})
    cols = ("index", "evaluation", "F_1", "F_2", "F_3", "ext_norm", "int_norm", "c_norm",
            "psi_11", "volume_ratio", "u_inf")
    write_csv(out / "archive_front.csv", _FRONT_UNITS + "; evaluation: 1-based count", cols,
              rows)
    np.savez_compressed(out / "archive_designs.npz", X_eval=Xe, F=F,
                        evaluation=archive["evaluation"],
                        units=np.array("X_eval: nodal H then W in L0 = 1 nm; F dimensionless"))
    return len(F), hypervolume(F)


def _refined_check(spec, summary, progress):
    """``summary["refined_check"]`` from ``summary["refined"]``; a failure is printed."""
    ref = summary["refined"]
    delta = ref["rel_diff"]
    passed = delta is not None and abs(delta) <= REFINED_CHECK_LIMIT
    summary["refined_check"] = {"delta": delta, "limit": REFINED_CHECK_LIMIT, "passed": passed}
    if not passed:
        what = (f"Psi differs by {100 * delta:+.3f} %" if delta is not None else
                f"the refined peel did not detach ({ref.get('status')})")
        progress(f"[{spec.label}] warning: refined re-peel check failed: at n_el_h = "
                 f"{ref['n_el_h']}, accuracy = {ref['accuracy']:g}: {what} (limit "
                 f"{100 * REFINED_CHECK_LIMIT:g} %): the mesh or the accuracy is too coarse "
                 "for this design")


def _finish(spec, out, algorithm, state, t_start, elapsed0, runner, progress):
    problem = algorithm.problem
    space = problem.design_space
    _final_population(out, algorithm)
    extra = {}
    if spec.multi:
        rows, idx, k = _write_front(out, spec, algorithm)
        if k is None:
            raise RunError(f"[{spec.label}] no feasible design in the final population")
        best = _record_of(algorithm.pop, int(idx[k]))
        best_psi_run = rows[k]["psi_11"]
        n_arch, hv_arch = _write_archive(out, algorithm, state)
        extra = {"n_nondominated": len(rows),
                 "hypervolume": hypervolume([[r["F_1"], r["F_2"], r["F_3"]] for r in rows]),
                 "archive_size": n_arch, "archive_hypervolume": hv_arch,
                 "archive_from_generation": state.get("archive_from_generation", 0),
                 "hv_reference": list(HV_REFERENCE)}
        c_p = c_c = 1.0
    else:
        best = state["best"]
        if best is None:
            raise RunError(f"[{spec.label}] no feasible design was found")
        best_psi_run = float(best["F"][0])
        c_p, c_c = problem.c_p, problem.c_c
    X = best["X_eval"]
    H, W = space.split(X)
    S = space.nodes

    # best_design.csv: fixed form, full precision
    write_csv(out / "best_design.csv", None, ["S", "H", "W"],
              [{"S": s, "H": h, "W": w} for s, h, w in zip(S, H, W)])

    # the best design once more, with snapshots at fractions of its u_inf
    u_inf = best["u_inf"] or 0.0
    snaps = sorted({round(f * u_inf, 9) for f in spec.output["snapshot_fractions"]})
    res, job = _peel(problem, X, snapshot_u=snaps)
    ref = problem.reference
    e, i, c = _norm(res, ref)
    psi = float(weighted_cost(e, i, c, c_p, c_c))
    arrays = _curve_arrays("", res)
    arrays.update({"S": S, "H": np.asarray(H), "W": np.asarray(W),
                   "reference": np.array(ref),
                   "units": np.array(json.dumps(UNITS))})
    summary = {
        "study": spec.study, "label": spec.label, "kind": "pareto" if spec.multi else "optimize",
        "status": "finished", "description": spec.description,
        "best_psi": best_psi_run, "ext_norm": float(e), "int_norm": float(i), "c_norm": float(c),
        "volume_ratio": float(space.volume(X) / space.V_max), "u_inf": float(res.u_detach),
        "P_max": float(res.max_peel_force), "Pi_ext": float(res.external_work),
        "Pi_int_max": float(res.max_internal_energy), "Pi_c": float(res.contact_energy),
        "tip_x_ratio": _tip_x_ratio(H, space.length),
        "shape_description": _shape_description(S, np.asarray(H), np.asarray(W), spec.problem
                                                | {"contact_length": problem.contact_length}),
        "initial_best_psi": (state["rows"][0].get("best_cost") if state["rows"]
                             and not spec.multi else None),
        "n_evaluations": int(algorithm.evaluator.n_eval),
        "generations": len(state["rows"]) - 1,
        "best_found_in_generation": best.get("generation"),
        "wall_s": None, "machine": machine_description(),
        "workers": getattr(runner, "n_workers", 1), "segments": state["segments"],
        "quick": spec.quick,
        "parameters": _parameters(spec, problem),
        "algorithm": {"name": spec.algorithm, "options": spec.options, "seed": spec.seed,
                      "max_evaluations": spec.max_evaluations},
        "reference": {"Pi_ext": ref[0], "Pi_int_max": ref[1], "Pi_c": ref[2]},
        "provenance": provenance(),
        "provenance_earlier": state.get("provenance_earlier", []),
        "defects": int(getattr(problem, "n_defects", 0)),
        "defect_messages": list(getattr(problem, "defect_messages", ())),
        "repeel": {"psi": psi, "status": res.status,
                   "rel_diff": abs(psi - best_psi_run) / abs(best_psi_run)},
        **extra,
        "units": UNITS,
    }
    if spec.output.get("refine_check"):
        n2 = 2 * problem.n_el_h
        acc2 = 0.5 * _effective(spec.problem, "accuracy")
        opts2 = dict(problem.solver_options, accuracy=acc2)
        refined = {"n_el_h": n2, "accuracy": acc2}
        try:
            ref2 = reference_energies(space.length, n2, opts2)
            res2, _ = _peel(problem, X, n_el_h=n2, accuracy=acc2)
            if res2.status == "detached":
                psi2 = float(weighted_cost(*_norm(res2, ref2), c_p, c_c))
                summary["refined"] = {**refined, "psi": psi2, "rel_diff": (psi2 - psi) / psi}
            else:
                summary["refined"] = {**refined, "psi": None, "rel_diff": None,
                                      "status": res2.status}
        except ValueError as exc:
            summary["refined"] = {**refined, "psi": None, "rel_diff": None,
                                  "status": str(exc)}
        _refined_check(spec, summary, progress)
    bench = spec.output.get("compare_benchmark")
    if bench:
        h, w = bench
        Sb, Hb, Wb, c_H = benchmark_shape(h, w)
        bjob = PeelJob(tuple(map(float, Hb)), tuple(map(float, Wb)), float(space.length),
                       problem.contact_length, problem.n_el_h, dict(problem.solver_options))
        rb = simulate(peel_setup(*bjob).with_options(snapshot_u=tuple(snaps)))
        eb, ib, cb = _norm(rb, ref)
        arrays.update(_curve_arrays("benchmark/", rb))
        arrays.update({"benchmark/S": np.asarray(Sb), "benchmark/H": np.asarray(Hb),
                       "benchmark/W": np.asarray(Wb),
                       "benchmark/label": np.array(f"(H^({h}), W^({w}))")})
        summary["benchmark"] = {
            "shape": [h, w], "c_H": float(c_H), "status": rb.status,
            "psi": float(weighted_cost(eb, ib, cb, c_p, c_c)) if rb.status == "detached"
            else None,
            "ext_norm": float(eb), "int_norm": float(ib), "c_norm": float(cb),
            "u_inf": float(rb.u_detach),
            "u_inf_ratio": float(res.u_detach / rb.u_detach) if rb.u_detach > 0 else None}
    np.savez_compressed(out / "best_peel.npz", **arrays)
    summary["wall_s"] = round(elapsed0 + time.perf_counter() - t_start, 3)
    row = report.paper_row(summary["parameters"]) if not spec.multi else None
    if row:
        summary["paper"] = {k: row[k] for k in ("section", "volume_ratio", "ext_norm",
                                                "int_norm", "c_norm", "best_psi", "psi_derived")}
        summary["paper"]["source"] = "Mergel, Sauer & Saxena 2014, Sect. 4 (docs/validation.md §2)"
    write_text_atomic(out / "report.md", report.run_report(summary))
    _write_json(out / "summary.json", summary)
    return summary


# ---------------------------------------------------------------------------------------------
# study kinds
# ---------------------------------------------------------------------------------------------


def _refuse_n_gen(options, label):
    """A study counts ``generations`` only: an ``n_gen`` option (pymoo's count, one more) would
    be overridden by the study's termination, so it is refused (the loader does so too)."""
    if "n_gen" in (options or {}):
        raise RunError(f"[{label}] algorithm option n_gen = {options['n_gen']!r}: not an option "
                       "in a study: give the study's 'generations' (the generations after the "
                       "initial population; n_gen = generations + 1)")


def _spec_from(cfg, *, label, objectives="weighted", algorithm=None, options=None, seed=None,
               source=None, quick=False, config=None, max_evaluations=None, generations=None):
    alg = cfg.get("algorithm", {})
    _refuse_n_gen(options if options is not None else alg.get("options"), label)
    return _Spec(label=label, study=cfg["name"], description=cfg.get("description", ""),
                 problem=cfg["problem"], objectives=objectives,
                 algorithm=algorithm or alg["name"],
                 options=dict(options if options is not None else alg.get("options", {})),
                 seed=int(cfg.get("seed", 0) if seed is None else seed),
                 generations=cfg.get("generations") if generations is None else generations,
                 max_evaluations=max_evaluations, output=cfg["output"],
                 config=config or cfg, source=source, quick=quick)


def _study_started(out, cfg, source, quick, marker="study.json", resume=False):
    """Common start of a composite study; returns True if it is finished already (and not
    extended to more generations)."""
    out.mkdir(parents=True, exist_ok=True)
    change = _check_config(out, yaml.safe_load(dump_config(cfg)), resume)
    if is_finished(out, marker) and not change["extend"]:
        return True
    write_text_atomic(out / "config.yaml", dump_config(cfg, source=source, quick=quick))
    return False


def _sub_config(cfg, **changes):
    """A per-run config (kind optimize) for the config.yaml of a sub-folder."""
    c = {k: v for k, v in cfg.items() if k not in ("algorithms", "seeds", "weighted_results",
                                                    "max_evaluations", "members")}
    c.update(changes)
    return c


def _run_family(cfg, out, runner, resume, progress, source, quick, allow=False):
    if _study_started(out, cfg, source, quick, resume=resume):
        progress(f"[{cfg['name']}] finished already in {out}: not recomputed")
        return read_summary(out / "study.json")
    t0 = time.perf_counter()
    members = []
    for name, mcfg in member_configs(cfg):
        spec = _spec_from(mcfg, label=f"{cfg['name']}/{name}", source=source, quick=quick,
                          config=mcfg)
        members.append((name, _run_optimisation(spec, out / name, runner, resume, progress,
                                                          allow)))
    study = {"name": cfg["name"], "kind": "family", "status": "finished",
             "description": cfg.get("description", ""), "quick": quick,
             "wall_s": round(sum(s["wall_s"] for _, s in members), 3),
             "wall_s_this_session": round(time.perf_counter() - t0, 3),
             "machine": machine_description(), "provenance": provenance(), "units": UNITS,
             "members": [{"name": n, "folder": n, **{k: s.get(k) for k in SUMMARY_KEYS
                                                       if k != "machine"},
                          "paper": s.get("paper")} for n, s in members]}
    write_text_atomic(out / "report.md", report.family_report(study, members))
    _write_json(out / "study.json", study)
    return study


def _weighted_optima(folder):
    """Summaries of the weighted runs in a family results folder: list of (name, summary)."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    out = []
    for sub in sorted(p for p in folder.iterdir() if p.is_dir()):
        s = read_summary(sub)
        if s and s.get("status") == "finished" and all(k in s for k in ("ext_norm", "int_norm",
                                                                        "c_norm")):
            out.append((sub.name, s))
    return out


def place_against_fronts(weighted, fronts):
    """Distance and dominance of weighted optima against fronts (docs/model.md §4 F space).

    Parameters
    ----------
    weighted : list of (name, summary)
    fronts : dict label -> ndarray (k, 3) of F

    Returns
    -------
    list of dict
        ``name``, ``c_p``, ``c_c``, ``F``, ``against`` {label: {distance, dominated,
        dominates}}; distances with every objective scaled by its range over all fronts and
        weighted optima.
    """
    pts = [np.array([-s["ext_norm"], s["int_norm"], -s["c_norm"]]) for _, s in weighted]
    allF = [f for f in fronts.values() if len(f)] + ([np.array(pts)] if pts else [])
    if not allF:
        return []
    stack = np.vstack(allF)
    scale = np.ptp(stack, axis=0)
    scale[scale <= 0] = 1.0
    out = []
    for (name, s), f in zip(weighted, pts):
        entry = {"name": name, "c_p": s["parameters"]["c_p"], "c_c": s["parameters"]["c_c"],
                 "F": f.tolist(), "against": {}}
        for label, FF in fronts.items():
            if not len(FF):
                continue
            d = np.sqrt((((FF - f) / scale) ** 2).sum(axis=1))
            dominated = bool(np.any(np.all(FF <= f, axis=1) & np.any(FF < f, axis=1)))
            dominates = int(np.count_nonzero(np.all(f <= FF, axis=1) & np.any(f < FF, axis=1)))
            entry["against"][label] = {"distance": float(d.min()), "dominated": dominated,
                                       "dominates_front_points": dominates}
        out.append(entry)
    return out


def _hv_history(folder, n_samples=6):
    """Hypervolume against evaluations from a three-objective run's ``log.csv``:
    ``[[evaluations, hypervolume, n_nondominated], ...]`` at about ``n_samples`` generations
    spread over the run (first and last included)."""
    path = Path(folder) / "log.csv"
    if not path.exists():
        return []
    rows = list(csv_rows(path))
    if not rows:
        return []
    pick = sorted(set(np.linspace(0, len(rows) - 1, n_samples).round().astype(int).tolist()))
    return [[int(rows[i]["evaluations"]), float(rows[i]["hypervolume"]),
             int(rows[i]["n_nondominated"])] for i in pick]


def _read_front_F(folder):
    rows = list(csv_rows(Path(folder) / "front.csv"))
    return np.array([[float(r["F_1"]), float(r["F_2"]), float(r["F_3"])] for r in rows]) \
        if rows else np.zeros((0, 3))


def _run_pareto(cfg, out, runner, resume, progress, source, quick, allow=False):
    if _study_started(out, cfg, source, quick, resume=resume):
        progress(f"[{cfg['name']}] finished already in {out}: not recomputed")
        return read_summary(out / "study.json")
    t0 = time.perf_counter()
    runs = []
    for a in cfg["algorithms"]:
        sub = _sub_config(cfg, kind="optimize", name=f"{cfg['name']}.{a['label']}",
                          algorithm={"name": a["name"], "options": a["options"]})
        spec = _spec_from(cfg, label=f"{cfg['name']}/{a['label']}", objectives="three",
                          algorithm=a["name"], options=a["options"], source=source,
                          quick=quick, config=sub)
        runs.append((a["label"], _run_optimisation(spec, out / a["label"], runner, resume,
                                                   progress, allow)))
    fronts = {label: _read_front_F(out / label) for label, _ in runs}
    weighted = _weighted_optima(cfg["weighted_results"])
    placed = place_against_fronts(weighted, fronts)
    ours = runs[0][1]["parameters"] if runs else {}
    for w, (_, s) in zip(placed, weighted):
        wp = s["parameters"]
        w["settings_differ"] = any(wp.get(k) != ours.get(k) for k in
                                   ("n_el_opt", "n_el_h", "accuracy", "du_max", "V_max",
                                    "contact_length"))
    study = {"name": cfg["name"], "kind": "pareto", "status": "finished",
             "description": cfg.get("description", ""), "quick": quick,
             "reference_point": list(HV_REFERENCE),
             # relative to the study folder: committed results name no machine's paths
             "weighted_results": os.path.relpath(cfg["weighted_results"], out),
             "wall_s": round(sum(s["wall_s"] for _, s in runs), 3),
             "wall_s_this_session": round(time.perf_counter() - t0, 3),
             "machine": machine_description(), "provenance": provenance(), "units": UNITS,
             "fronts": {label: {"folder": label, "n_nondominated": s["n_nondominated"],
                                "hypervolume": s["hypervolume"],
                                "archive_size": s.get("archive_size"),
                                "archive_hypervolume": s.get("archive_hypervolume"),
                                "n_evaluations": s["n_evaluations"], "wall_s": s["wall_s"],
                                "best_psi": s["best_psi"],
                                "hv_history": _hv_history(out / label)} for label, s in runs},
             "weighted_optima": placed}
    write_text_atomic(out / "report.md", report.pareto_report(
        study, list(study["fronts"].items()), placed))
    _write_json(out / "study.json", study)
    return study


def best_within_budget(eval_csv, budget):
    """Least cost among the first ``budget`` evaluations listed in ``evaluations.csv``."""
    best = None
    for r in csv_rows(eval_csv):
        if int(r["evaluation"]) > budget:
            break
        if r["cost"]:
            c = float(r["cost"])
            best = c if best is None or c < best else best
    return best


def _run_comparison(cfg, out, runner, resume, progress, source, quick, allow=False):
    if _study_started(out, cfg, source, quick, resume=resume):
        progress(f"[{cfg['name']}] finished already in {out}: not recomputed")
        return read_summary(out / "study.json")
    t0 = time.perf_counter()
    B = int(cfg["max_evaluations"])
    table = []
    for a in cfg["algorithms"]:
        entry = {"label": a["label"], "name": a["name"], "options": a["options"],
                 "seeds": list(cfg["seeds"]), "best_at_budget": [], "best_psi": [],
                 "evaluations": [], "wall_s": [], "folders": []}
        for seed in cfg["seeds"]:
            folder = f"{a['label']}/seed_{seed}"
            sub = _sub_config(cfg, kind="optimize", name=f"{cfg['name']}.{a['label']}.{seed}",
                              seed=seed, generations=None,
                              algorithm={"name": a["name"], "options": a["options"]})
            spec = _spec_from(cfg, label=f"{cfg['name']}/{folder}", algorithm=a["name"],
                              options=a["options"], seed=seed, source=source, quick=quick,
                              config=sub, max_evaluations=B, generations=0)
            s = _run_optimisation(spec, out / folder, runner, resume, progress, allow)
            entry["best_at_budget"].append(best_within_budget(out / folder / "evaluations.csv",
                                                              B))
            entry["best_psi"].append(s["best_psi"])
            entry["evaluations"].append(s["n_evaluations"])
            entry["wall_s"].append(s["wall_s"])
            entry["folders"].append(folder)
        table.append(entry)
    study = {"name": cfg["name"], "kind": "comparison", "status": "finished",
             "description": cfg.get("description", ""), "quick": quick,
             "max_evaluations": B,
             "wall_s": round(sum(sum(r["wall_s"]) for r in table), 3),
             "wall_s_this_session": round(time.perf_counter() - t0, 3),
             "machine": machine_description(), "provenance": provenance(), "units": UNITS,
             "algorithms": table}
    write_text_atomic(out / "report.md", report.comparison_report(study, table))
    _write_json(out / "study.json", study)
    return study


def _run_check(cfg, out, progress, source, quick):
    """The eq. (22) GA check: one short run per seed; summary.json only (plus config, report)."""
    from ..algorithms.registry import make_algorithm
    from ..problems.check import CHECK_OPTIMUM, GACheckProblem

    out.mkdir(parents=True, exist_ok=True)
    _check_config(out, yaml.safe_load(dump_config(cfg)))
    if is_finished(out):
        progress(f"[{cfg['name']}] finished already in {out}: not recomputed")
        return read_summary(out)
    write_text_atomic(out / "config.yaml", dump_config(cfg, source=source, quick=quick))
    # the check takes well under a second per seed: no checkpoints, a killed check restarts
    from ..algorithms.registry import generations_termination

    t0 = time.perf_counter()
    alg_cfg = cfg["algorithm"]
    _refuse_n_gen(alg_cfg["options"], cfg["name"])
    seeds = {}
    tol = float(cfg["check_tolerance"])
    for seed in cfg["seeds"]:
        problem = GACheckProblem()
        algorithm = make_algorithm(alg_cfg["name"], problem, dict(alg_cfg["options"]))
        algorithm.setup(problem, termination=generations_termination(cfg["generations"]),
                        seed=int(seed))
        rec = {"best_x": [], "best_cost": [], "rel_error": []}
        best = (math.inf, None)
        while algorithm.has_next():
            algorithm.next()
            F = np.asarray(algorithm.off.get("F"), dtype=float)[:, 0]
            X = np.asarray(algorithm.off.get("X"), dtype=float)[:, 0]
            j = int(np.argmin(F))
            if F[j] < best[0]:
                best = (float(F[j]), float(X[j]))
            rec["best_cost"].append(best[0])
            rec["best_x"].append(best[1])
            rec["rel_error"].append((best[0] - CHECK_OPTIMUM) / CHECK_OPTIMUM)
        rec["solved"] = rec["rel_error"][-1] < tol
        seeds[str(seed)] = rec
        progress(f"[{cfg['name']}] seed {seed}: best cost {best[0]:.10f} at x = {best[1]:.3e}, "
                 f"relative error {rec['rel_error'][-1]:.2e} after {cfg['generations']} "
                 "generations")
    share = float(np.mean([r["solved"] for r in seeds.values()]))
    summary = {"study": cfg["name"], "kind": "check", "status": "finished",
               "problem": "eq. (22): Psi(x) = (1 - cos(2x)/2)(x^2 + 1), x in [-15, 15]",
               "optimum": CHECK_OPTIMUM, "tolerance": tol, "generations": cfg["generations"],
               "algorithm": {"name": alg_cfg["name"], "options": alg_cfg["options"]},
               "solved_share": share,
               "paper": {"solved_share": report.PAPER_NOTES["check_share"],
                         "source": "Mergel, Sauer & Saxena 2014, Sect. 3, eq. (22) "
                                   "(docs/validation.md §3)"},
               "seeds": seeds, "wall_s": round(time.perf_counter() - t0, 3),
               "machine": machine_description(), "provenance": provenance(),
               "units": {"x, cost, rel_error": "dimensionless",
                         "generation index": "list position; 0 = initial population"}}
    write_text_atomic(out / "report.md", report.check_report(summary))
    _write_json(out / "summary.json", summary)
    return summary


def _run_benchmark(cfg, out, workers, progress, source, quick):
    from .benchmark import run_benchmark

    if _study_started(out, cfg, source, quick):
        progress(f"[{cfg['name']}] finished already in {out}: not recomputed")
        return read_summary(out / "study.json")
    p = cfg["problem"]
    options = dict(solver_options(p))
    options["n_elements"] = int(p["n_el_h"]) if p.get("n_el_h") is not None else 200
    t0 = time.perf_counter()
    rows = run_benchmark(out, workers=workers, progress=progress, **options)
    meta = json.loads((out / "benchmark.json").read_text())
    meta["machine"] = machine_description()
    write_text_atomic(out / "report.md", report.benchmark_report(cfg["name"], rows, meta,
                                                                 quick))
    study = {"name": cfg["name"], "kind": "benchmark", "status": "finished", "quick": quick,
             "options": options, "wall_s": round(time.perf_counter() - t0, 3),
             "machine": machine_description(), "provenance": provenance(), "units": UNITS,
             "best": {k: rows[0][k] for k in ("height", "width", "psi")}}
    _write_json(out / "study.json", study)
    return study


def run_study(cfg, out_dir, *, workers=1, dask=None, resume=False, progress=print,
              source=None, quick=False, allow_provenance_change=False):
    """Run the resolved study ``cfg`` into ``out_dir`` (see the module docstring).

    Parameters
    ----------
    cfg : dict
        A resolved config (:func:`peelshape.studies.config.load_config`).
    out_dir : path
    workers : int
        Peels in parallel (1: in this process).
    dask : str or None
        None, ``"local"`` or a scheduler address (:func:`peelshape.evaluation.make_runner`).
    resume : bool
        Continue an unfinished run from its checkpoint, or extend a run (finished or not) whose
        config now asks for more ``generations``: the result equals a run started with that
        number. A change of ``description`` alone is always allowed.
    progress : callable or None
        Receives one line per generation (and status lines).
    source : str or None
        The study file (recorded in ``config.yaml``).
    quick : bool
        Whether ``--quick`` was applied (recorded in the outputs).
    allow_provenance_change : bool
        Resume a checkpoint written by another peelshape version, commit, dirty state or
        library version (:mod:`peelshape.provenance`); without it such a resume is refused.

    Returns
    -------
    dict
        The run's ``summary.json`` or the study's ``study.json`` content.

    Raises
    ------
    RunError
        For a folder that holds another run or files but no run, an unfinished run without
        ``resume``, or a
        checkpoint of other software without ``allow_provenance_change``.
    """
    from ..evaluation import make_runner

    progress = progress or (lambda line: None)
    out = Path(out_dir)
    _check_out_folder(out)
    kind = cfg["kind"]
    if kind == "check":
        return _run_check(cfg, out, progress, source, quick)
    if kind == "benchmark":
        return _run_benchmark(cfg, out, workers, progress, source, quick)
    runner = make_runner(workers, dask)
    try:
        if kind == "optimize":
            spec = _spec_from(cfg, label=cfg["name"], source=source, quick=quick)
            return _run_optimisation(spec, out, runner, resume, progress,
                                     allow_provenance_change)
        if kind == "family":
            return _run_family(cfg, out, runner, resume, progress, source, quick,
                               allow_provenance_change)
        if kind == "pareto":
            return _run_pareto(cfg, out, runner, resume, progress, source, quick,
                               allow_provenance_change)
        if kind == "comparison":
            return _run_comparison(cfg, out, runner, resume, progress, source, quick,
                                   allow_provenance_change)
        raise ValueError(f"unknown study kind {kind!r}")
    finally:
        runner.close()
