"""The study files that come with peelshape, and the algorithms' one-line descriptions
(``peelshape list``, ``peelshape copy NAME DIR``, ``peelshape run NAME``).

The files are ``studies/*.yaml`` at the repository root (where the README runs them); a wheel
installs the same files as ``peelshape/study_files/*.yaml`` (pyproject.toml).
"""

from __future__ import annotations

import re
from pathlib import Path

__all__ = ["study_folder", "study_files", "study_path", "algorithm_descriptions"]

_HERE = Path(__file__).resolve().parent


def study_folder():
    """The folder of the packaged study files: the installed package data, else the
    ``studies/`` folder of the source checkout this package runs from; None if neither."""
    for folder in (_HERE.parent / "study_files", _HERE.parents[2] / "studies"):
        if folder.is_dir() and any(folder.glob("*.yaml")):
            return folder
    return None


def _short(text, width=100):
    """``text`` on one line, cut at a word before ``width`` characters (with "...")."""
    text = " ".join(str(text or "").split())
    if len(text) <= width:
        return text
    return text[:width - 3].rsplit(" ", 1)[0].rstrip(",;:") + " ..."


def study_files():
    """``[(name, kind, description, shortened, path), ...]`` of the packaged studies,
    by name."""
    from .config import ConfigError, parse_yaml

    folder = study_folder()
    out = []
    for path in sorted(folder.glob("*.yaml")) if folder else ():
        try:
            data = parse_yaml(path.read_text(encoding="utf-8"), str(path))
        except (OSError, ConfigError):
            continue
        out.append((path.stem, str(data.get("kind", "optimize")),
                    _short(data.get("description", "")), path))
    return out


def study_path(name):
    """The packaged study file ``name`` (with or without ``.yaml``), or None."""
    folder = study_folder()
    if folder is None:
        return None
    path = folder / (name if str(name).endswith(".yaml") else f"{name}.yaml")
    return path if path.is_file() else None


def algorithm_descriptions():
    """``{name: one line}`` from the table of :mod:`peelshape.algorithms.registry`'s
    docstring (the one place the algorithms are described)."""
    from ..algorithms import registry

    rows, inside, name = {}, 0, None
    for line in (registry.__doc__ or "").splitlines():
        if line.startswith("==="):
            inside += 1
            continue
        if inside != 2:     # the rows lie between the second and third rule
            continue
        if line[:1].strip():
            name, _, text = line.partition(" ")
            rows[name] = text.strip()
        elif name:
            rows[name] += " " + line.strip()
    clean = lambda t: re.sub(r":\w+:`~?([\w.]+)`", lambda m: m.group(1).rsplit(".", 1)[-1], t)
    return {k: _short(clean(v).replace("``", "")) for k, v in rows.items()}
