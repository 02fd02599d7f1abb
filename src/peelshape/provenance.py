"""Provenance of a result: which peelshape, which commit, which libraries computed it.

:func:`provenance` returns one small dict, recorded under the key ``provenance`` in every
``summary.json``, ``study.json`` and checkpoint; :func:`provenance_changes` names what differs
between two of them (a resumed run refuses a change unless asked).

Keys: ``peelshape`` (the package version), ``commit`` (the git commit of the checkout the
package is imported from, or None outside a checkout or without git), ``dirty`` (whether that
checkout has uncommitted changes to tracked files or untracked files in the package; None
outside a checkout), ``python``, ``numpy``, ``scipy``, ``numba``, ``pymoo`` (versions; None for
a library that is not installed).

This module imports nothing of peelshape's other modules (the version is read from the
package itself); git runs with a short timeout and any failure means "no checkout".
"""

from __future__ import annotations

import importlib.metadata
import platform
import subprocess
import sys
from pathlib import Path

__all__ = ["PROVENANCE_KEYS", "LIBRARIES", "provenance", "provenance_changes"]

#: Libraries whose versions are recorded (nlopt: a resumed run replays its journal through it;
#: moocore: the Pareto studies' indicators).
LIBRARIES = ("numpy", "scipy", "numba", "pymoo", "nlopt", "moocore")

#: Keys of :func:`provenance`'s dict, in order.
PROVENANCE_KEYS = ("peelshape", "commit", "dirty", "python") + LIBRARIES

_PACKAGE_DIR = Path(__file__).resolve().parent
_GIT_TIMEOUT_S = 5.0


def _git(*args):
    """Output of ``git -C <package dir> args`` (stripped), or None on any failure."""
    try:
        r = subprocess.run(["git", "-C", str(_PACKAGE_DIR), *args], capture_output=True,
                           text=True, timeout=_GIT_TIMEOUT_S, stdin=subprocess.DEVNULL)
    except (OSError, subprocess.SubprocessError, ValueError):
        return None
    return r.stdout.strip() if r.returncode == 0 else None


def _checkout():
    """``(commit, dirty)`` of the git checkout holding this package, or ``(None, None)``."""
    top = _git("rev-parse", "--show-toplevel")
    if not top:
        return None, None
    try:
        # the checkout must be peelshape's own (not some repository the package sits in)
        if Path(top).resolve() / "src" / "peelshape" != _PACKAGE_DIR:
            return None, None
    except OSError:
        return None, None
    commit = _git("rev-parse", "HEAD")
    if not commit:
        return None, None
    tracked = _git("status", "--porcelain", "--untracked-files=no")
    untracked = _git("status", "--porcelain", "--untracked-files=all", "--", str(_PACKAGE_DIR))
    if tracked is None or untracked is None:
        return commit, None
    return commit, bool(tracked or untracked)


def _version(name):
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        module = sys.modules.get(name)
        return getattr(module, "__version__", None) if module else None


_PROCESS = None     # the provenance of this process, taken at its first call


def provenance(refresh=False):
    """What computes this process's results (see the module docstring).

    Taken once per process, at the first call (the CLI makes it when it starts, a run when it
    starts at the latest): the code a process runs is the code it imported, whatever the
    checkout becomes while it runs (a commit during a long run must not relabel its results).

    Parameters
    ----------
    refresh : bool
        Take it again now (the checkout and the libraries as they are).

    Returns
    -------
    dict
        :data:`PROVENANCE_KEYS` -> str, bool or None (a copy).
    """
    global _PROCESS
    if _PROCESS is None or refresh:
        _PROCESS = _taken_now()
    return dict(_PROCESS)


def _taken_now():
    package = sys.modules.get(__package__)
    commit, dirty = _checkout()
    out = {"peelshape": getattr(package, "__version__", None) or _version("peelshape"),
           "commit": commit, "dirty": dirty, "python": platform.python_version()}
    out.update({name: _version(name) for name in LIBRARIES})
    return out


def provenance_changes(old, new):
    """What differs between two :func:`provenance` dicts, as short phrases.

    Parameters
    ----------
    old, new : dict or None
        None (or a dict without the keys) stands for a record without provenance.

    Returns
    -------
    list of str
        E.g. ``["numpy 1.26.4 -> 2.0.0", "dirty False -> True"]``; empty if they agree.
    """
    if not isinstance(old, dict) or not old:
        return ["no provenance recorded before"]
    new = new or {}
    keys = list(PROVENANCE_KEYS) + sorted((set(old) | set(new)) - set(PROVENANCE_KEYS))
    return [f"{k} {old.get(k)!s} -> {new.get(k)!s}" for k in keys if old.get(k) != new.get(k)]
