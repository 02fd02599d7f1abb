"""Run a resolved study config into an output folder: ``run_study(config, out_dir, ...)``.

The kinds (``optimize``, ``family``, ``pareto``, ``comparison``, ``check``, ``benchmark``) and
the files each writes are described in :mod:`peelshape.studies.kinds`, one module per kind
looked up by name in :data:`peelshape.studies.kinds.KINDS`; the loop they share (checkpoint,
log rows, progress line) is :mod:`peelshape.studies.loop`, the end of a run (re-peel, files,
summary, report) :mod:`peelshape.studies.finish`. The names other tools read (summary keys,
units, log columns, the archive and front helpers) are re-exported here.
"""

from __future__ import annotations

from pathlib import Path

from .common import (PARAMETER_KEYS, SUMMARY_KEYS, UNITS, RunError, check_out_folder,
                     is_finished, machine_description, read_summary)
from .finish import REFINED_CHECK_LIMIT
from .kinds import KINDS, Context
from .kinds.comparison import best_within_budget
from .kinds.pareto import place_against_fronts
from .loop import LOG_COLUMNS, LOG_COLUMNS_MO
from .population import HV_REFERENCE, hypervolume, update_archive

__all__ = ["RunError", "UNITS", "SUMMARY_KEYS", "PARAMETER_KEYS", "LOG_COLUMNS",
           "LOG_COLUMNS_MO", "HV_REFERENCE", "REFINED_CHECK_LIMIT", "run_study",
           "uses_gradients", "study_meshes", "check_run_resources",
           "machine_description", "read_summary", "is_finished", "hypervolume",
           "update_archive", "place_against_fronts", "best_within_budget"]


def uses_gradients(cfg):
    """Whether a resolved study runs a gradient method (its peels form sensitivities)."""
    from ..algorithms.gradient import METHODS

    names = [cfg.get("algorithm", {}).get("name")] + [a.get("name") for a in
                                                      cfg.get("algorithms", [])]
    return any(n in METHODS or n == "hybrid" for n in names)


def study_meshes(cfg):
    """``(length, n_el_h)`` of every problem a resolved study peels."""
    from .config import member_configs, n_el_h_of

    problems = [cfg["problem"]] if "problem" in cfg else []
    if cfg["kind"] == "family":
        problems += [c["problem"] for _, c in member_configs(cfg)]
    return [(p["length"], n_el_h_of(p)) for p in problems if "n_el_opt" in p]


def check_run_resources(cfg, workers=1, dask=None):
    """Refuse (RunError) a study whose peels at once (``workers`` on this machine) would not
    fit its memory, or a worker count above :func:`peelshape.evaluation.max_local_workers`
    (no peel is run)."""
    from ..evaluation import check_workers
    from ..simulate import max_elements, mesh_cost

    local = dask is None or dask == "local"
    try:
        check_workers("workers", workers, local=local)
    except ValueError as exc:
        raise RunError(str(exc)) from None
    concurrent = workers if local else 1
    for length, n in study_meshes(cfg):
        n_max, why = max_elements(length, concurrent)
        if n > n_max:
            raise RunError(f"problem.n_el_h = {n} with {workers} worker(s): more than this "
                           f"machine holds ({mesh_cost(n)}); allowed: n_el_h <= {n_max} "
                           f"({why}), or fewer workers")


def run_study(cfg, out_dir, *, workers=1, dask=None, resume=False, progress=print,
              source=None, quick=False, allow_provenance_change=False):
    """Run the resolved study ``cfg`` into ``out_dir`` (its kind: :mod:`.kinds`).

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
        ``resume``, a checkpoint of other software without ``allow_provenance_change``, or an
        unknown kind.
    """
    from ..evaluation import make_runner

    progress = progress or (lambda line: None)
    out = Path(out_dir)
    check_out_folder(out)
    kind = KINDS.get(cfg["kind"])
    if kind is None:
        raise RunError(f"unknown study kind {cfg['kind']!r}; allowed: {', '.join(KINDS)}")
    check_run_resources(cfg, workers, dask)
    runner = (make_runner(workers, dask, warm_sensitivities=uses_gradients(cfg))
              if kind.USES_RUNNER else None)
    context = Context(runner=runner, workers=workers, resume=resume, progress=progress,
                      source=source, quick=quick,
                      allow_provenance_change=allow_provenance_change)
    try:
        if callable(getattr(runner, "start", None)):
            runner.start()  # the workers load the kernels before any rate is timed
        return kind.run(cfg, out, context)
    finally:
        if runner is not None:
            runner.close()
