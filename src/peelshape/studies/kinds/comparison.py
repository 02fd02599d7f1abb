"""Kind ``comparison``: one run per algorithm and seed in ``out/<label>/seed_<seed>/`` with
``evaluations.csv``; ``study.json`` (last; best Psi within the budget per run), ``report.md``."""

from __future__ import annotations

import time

from ...provenance import provenance
from .. import report
from ..checkpoint import write_text_atomic
from ..common import UNITS, finished_study, machine_description, sub_config, write_json
from ..loop import run_optimisation, spec_from
from ..tables import csv_rows

__all__ = ["best_within_budget", "run"]

#: Peels go to the context's runner (process pool or Dask).
USES_RUNNER = True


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



def run(cfg, out, context):
    """One run per algorithm and seed within the budget; returns ``study.json``'s content."""
    started = provenance()      # the software that runs, not the checkout at the end
    source, quick = context.source, context.quick
    done = finished_study(out, cfg, context)
    if done is not None:
        return done
    t0 = time.perf_counter()
    B = int(cfg["max_evaluations"])
    table = []
    for a in cfg["algorithms"]:
        entry = {"label": a["label"], "name": a["name"], "options": a["options"],
                 "seeds": list(cfg["seeds"]), "best_at_budget": [], "best_psi": [],
                 "evaluations": [], "wall_s": [], "folders": []}
        for seed in cfg["seeds"]:
            folder = f"{a['label']}/seed_{seed}"
            sub = sub_config(cfg, kind="optimize", name=f"{cfg['name']}.{a['label']}.{seed}",
                              seed=seed, generations=None,
                              algorithm={"name": a["name"], "options": a["options"]})
            spec = spec_from(cfg, label=f"{cfg['name']}/{folder}", algorithm=a["name"],
                              options=a["options"], seed=seed, source=source, quick=quick,
                              config=sub, max_evaluations=B, generations=0)
            s = run_optimisation(spec, out / folder, context)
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
             "machine": machine_description(), "provenance": started, "units": UNITS,
             "algorithms": table}
    write_text_atomic(out / "report.md", report.comparison_report(study, table))
    write_json(out / "study.json", study)
    return study

