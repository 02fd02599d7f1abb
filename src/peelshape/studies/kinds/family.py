"""Kind ``family``: one ``optimize`` run per member in ``out/<member>/``; ``study.json`` (last)
and ``report.md``."""

from __future__ import annotations

import time

from ...provenance import provenance
from .. import report
from ..checkpoint import write_text_atomic
from ..common import (SUMMARY_KEYS, UNITS, finished_study, machine_description,
                      write_json)
from ..config import member_configs
from ..loop import run_optimisation, spec_from

#: Peels go to the context's runner (process pool or Dask).
USES_RUNNER = True


def run(cfg, out, context):
    """One optimize run per member into ``out/<member>/``; returns ``study.json``'s content."""
    started = provenance()      # the software that runs, not the checkout at the end
    source, quick = context.source, context.quick
    done = finished_study(out, cfg, context)
    if done is not None:
        return done
    t0 = time.perf_counter()
    members = []
    for name, mcfg in member_configs(cfg):
        mcfg = _earlier_members_resolved(mcfg, out)
        spec = spec_from(mcfg, label=f"{cfg['name']}/{name}", source=source, quick=quick,
                          config=mcfg)
        members.append((name, run_optimisation(spec, out / name, context)))
    study = {"name": cfg["name"], "kind": "family", "status": "finished",
             "description": cfg.get("description", ""), "quick": quick,
             "wall_s": round(sum(s["wall_s"] for _, s in members), 3),
             "wall_s_this_session": round(time.perf_counter() - t0, 3),
             "machine": machine_description(), "provenance": started, "units": UNITS,
             "members": [{"name": n, "folder": n, **{k: s.get(k) for k in SUMMARY_KEYS
                                                       if k != "machine"},
                          "paper": s.get("paper")} for n, s in members]}
    write_text_atomic(out / "report.md", report.family_report(study, members))
    write_json(out / "study.json", study)
    return study


def _earlier_members_resolved(mcfg, out):
    """A member's ``starts`` entries ``{member: NAME}`` as the path of that earlier member's
    ``best_design.csv`` (mesh continuation: e.g. a finer design mesh from a coarser optimum;
    the loader has checked that NAME is an earlier member)."""
    opts = mcfg.get("algorithm", {}).get("options", {})
    starts = opts.get("starts")
    if not isinstance(starts, list) or not any(isinstance(e, dict) and "member" in e
                                               for e in starts):
        return mcfg
    resolved = [str(out / e["member"] / "best_design.csv")
                if isinstance(e, dict) and "member" in e else e for e in starts]
    mcfg = {**mcfg, "algorithm": {**mcfg["algorithm"],
                                  "options": {**opts, "starts": resolved}}}
    return mcfg
