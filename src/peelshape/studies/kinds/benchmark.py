"""Kind ``benchmark``: :func:`peelshape.studies.benchmark.run_benchmark` (``benchmark.csv``,
``benchmark.json``, ``curves.npz``); ``study.json`` (last), ``report.md``."""

from __future__ import annotations

import json
import time

from ...provenance import provenance
from .. import report
from ..checkpoint import write_text_atomic
from ..common import UNITS, finished_study, machine_description, write_json
from ..config import solver_options

#: Its own process pool of ``context.workers`` (run_benchmark), not the context's runner.
USES_RUNNER = False


def run(cfg, out, context):
    """The benchmark families' table into ``out``; returns ``study.json``'s content."""
    started = provenance()      # the software that runs, not the checkout at the end
    from ..benchmark import run_benchmark

    progress, quick = context.progress, context.quick

    done = finished_study(out, cfg, context, resume=False)
    if done is not None:
        return done
    p = cfg["problem"]
    options = dict(solver_options(p))
    options["n_elements"] = int(p["n_el_h"]) if p.get("n_el_h") is not None else 200
    t0 = time.perf_counter()
    rows = run_benchmark(out, workers=context.workers, progress=progress, **options)
    meta = json.loads((out / "benchmark.json").read_text())
    meta["machine"] = machine_description()
    write_text_atomic(out / "report.md", report.benchmark_report(cfg["name"], rows, meta,
                                                                 quick))
    study = {"name": cfg["name"], "kind": "benchmark", "status": "finished", "quick": quick,
             "options": options, "wall_s": round(time.perf_counter() - t0, 3),
             "machine": machine_description(), "provenance": started, "units": UNITS,
             "best": {k: rows[0][k] for k in ("height", "width", "psi")}}
    write_json(out / "study.json", study)
    return study

