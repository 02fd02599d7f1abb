"""What every study kind shares: the units, the fixed summary keys, the one-line
:class:`RunError`, JSON and summary files, and the checks of an output folder and its config."""

from __future__ import annotations

import json
import os
import platform
from pathlib import Path

import numpy as np
import yaml

from .checkpoint import CHECKPOINT_NAME, write_text_atomic
from .config import dump_config

__all__ = ["RunError", "UNITS", "SUMMARY_KEYS", "PARAMETER_KEYS", "machine_description",
           "write_json", "read_summary", "is_finished", "check_out_folder", "check_config",
           "finished_study", "sub_config"]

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


class RunError(ValueError):
    """A run that cannot start or continue (one-line message; a ValueError, so the CLI
    reports it as one line like a bad config)."""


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


def write_json(path, data):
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


#: Config keys that may change between the sessions of a run (free text).
_FREE_KEYS = ("description",)


#: What marks a folder as a run's (or a study's) folder.
_RUN_MARKERS = ("config.yaml", CHECKPOINT_NAME, "summary.json", "study.json")


def check_out_folder(out):
    """Refuse an existing non-empty folder that holds no run (hidden files aside)."""
    if not out.is_dir() or any((out / m).exists() for m in _RUN_MARKERS):
        return
    entries = sorted(p.name for p in out.iterdir() if not p.name.startswith("."))
    if entries:
        shown = ", ".join(entries[:3]) + (", ..." if len(entries) > 3 else "")
        raise RunError(f"{out} is not empty and holds no run ({shown}); choose an empty or new "
                       "--out")


def check_config(out, cfg_text_dict, resume=False):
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


def finished_study(out, cfg, context, marker="study.json", resume=None):
    """Common start of a composite study: the config checked against (and written to) ``out``.

    Returns the content of ``out/marker`` if the study finished there already (and is not
    extended to more generations): it is not recomputed, and says so; else None.  ``resume``
    defaults to ``context.resume``.
    """
    out.mkdir(parents=True, exist_ok=True)
    resume = context.resume if resume is None else resume
    change = check_config(out, yaml.safe_load(dump_config(cfg)), resume)
    if is_finished(out, marker) and not change["extend"]:
        context.progress(f"[{cfg['name']}] finished already in {out}: not recomputed")
        return read_summary(out / marker)
    write_text_atomic(out / "config.yaml", dump_config(cfg, source=context.source,
                                                      quick=context.quick))
    return None


def sub_config(cfg, **changes):
    """A per-run config (kind optimize) for the config.yaml of a sub-folder."""
    c = {k: v for k, v in cfg.items() if k not in ("algorithms", "seeds", "weighted_results",
                                                    "compare_with", "max_evaluations",
                                                    "members")}
    c.update(changes)
    return c
