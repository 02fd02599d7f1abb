"""Kind ``check``: the eq. (22) GA check per seed; ``summary.json`` only (with ``config.yaml``,
``report.md``)."""

from __future__ import annotations

import math
import time

import numpy as np
import yaml

from ...provenance import provenance
from .. import report
from ..checkpoint import write_text_atomic
from ..common import check_config, is_finished, machine_description, read_summary, write_json
from ..config import dump_config
from ..loop import refuse_n_gen

#: No peels: the check problem is evaluated in this process.
USES_RUNNER = False


def run(cfg, out, context):
    """The eq. (22) GA check: one short run per seed; summary.json only (plus config, report)."""
    started = provenance()      # the software that runs, not the checkout at the end
    from ...algorithms.registry import generations_termination, make_algorithm
    from ...problems.check import CHECK_OPTIMUM, GACheckProblem

    progress, source, quick = context.progress, context.source, context.quick
    alg_cfg = cfg["algorithm"]
    refuse_n_gen(alg_cfg["options"], cfg["name"])
    out.mkdir(parents=True, exist_ok=True)
    check_config(out, yaml.safe_load(dump_config(cfg)))
    if is_finished(out):
        progress(f"[{cfg['name']}] finished already in {out}: not recomputed")
        return read_summary(out)
    write_text_atomic(out / "config.yaml", dump_config(cfg, source=source, quick=quick))
    # the check takes well under a second per seed: no checkpoints, a killed check restarts
    t0 = time.perf_counter()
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
               "machine": machine_description(), "provenance": started,
               "units": {"x, cost, rel_error": "dimensionless",
                         "generation index": "list position; 0 = initial population"}}
    write_text_atomic(out / "report.md", report.check_report(summary))
    write_json(out / "summary.json", summary)
    return summary

