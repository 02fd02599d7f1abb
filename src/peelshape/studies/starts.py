"""The starts of the gradient methods from a study file: ``resolve_starts(entries, space)``.

A study's ``starts`` option lists design files, genomes, uniform and benchmark strips and, in
a family, earlier members; they are resolved here into the genomes the algorithms take
(:class:`~peelshape.algorithms.gradient.StartDesigns`, with a label each).
"""

from __future__ import annotations

import math
import numbers
from pathlib import Path

import numpy as np

from ..algorithms.gradient import StartDesigns
from ..geometry import BENCHMARK_FAMILIES, benchmark_shape
from .single import read_design_csv

__all__ = ["resolve_starts"]


def _start_error(i, entry, why):
    return ValueError(f"starts[{i}] = {entry!r}: {why}; allowed: a design CSV path (columns S, "
                      "H, W[, E]), a genome [H_1..H_n, W_1..W_n[, E_1..E_n]], {uniform: [H, W"
                      "[, E]]}, {benchmark: "
                      "[H family, W family]}, {benchmark: all} (families I..V) or, in a "
                      "family, {member: NAME}")


def _onto(nodes, S, F):
    """Nodal values ``F`` at ``S`` carried onto ``nodes``: the values themselves on the same
    nodes, else a cubic spline through them (a piecewise-linear interpolation would double the
    second differences at the old nodes on a mesh twice as fine, breaking the curvature bounds
    an optimum sits on)."""
    if len(S) == len(nodes) and np.allclose(S, nodes, rtol=0, atol=1e-9 * max(abs(S[-1]), 1)):
        return np.asarray(F, dtype=float).copy()
    from scipy.interpolate import CubicSpline

    if len(S) < 4:
        return np.interp(nodes, S, F)
    return CubicSpline(S, F)(nodes)


def resolve_starts(entries, space=None):
    """Initial designs from a study's ``starts`` option, shape (k, n_var).

    Entries: a path to a design CSV (``best_design.csv``: columns S, H, W and, of a graded
    strip, E; on another design mesh carried over by a cubic spline through its nodal values,
    so a design of another mesh is a start too); a genome (``n_var`` numbers);
    ``{"member": NAME}`` (in a family study: the best design of an earlier member, which the
    family kind resolves); ``{"uniform": [H, W]}`` or ``[H, W, E]``; ``{"benchmark": [h, w]}``
    (docs/model.md §3, on this design mesh, volume 7.5e5 as in the paper);
    ``{"benchmark": "all"}`` (the 25 shapes). In a design space with a modulus curve a start
    without one gets E = 1 (the material's modulus); a start with one is refused by a space
    without. Each start is moved onto box, curvature and volume by the algorithm (the repair)
    before it runs.

    With ``space`` None only the entries' form is checked (a config's dry build); returns None.

    Returns
    -------
    StartDesigns or None
        Shape (k, n_var), with ``labels`` naming each start (for the reports).
    """
    if entries is None:
        return None
    if not isinstance(entries, (list, tuple)) or not entries:
        raise ValueError(f"starts must be a non-empty list or null, got {entries!r}")
    rows, names = [], []
    for i, entry in enumerate(entries):
        if isinstance(entry, str):
            path = Path(entry)
            if not path.is_file():
                raise _start_error(i, entry, "no such file")
            if space is None:
                continue
            try:
                S, H, W, E = read_design_csv(path)
            except ValueError as exc:
                raise _start_error(i, entry, f"not a design CSV ({exc})") from None
            if E is not None and not space.graded:
                raise _start_error(i, entry, "the design has a modulus column E, but the "
                                             "design space none (problem.E_min, E_max, "
                                             "E_curv_max)")
            rows.append(space.join(_onto(space.nodes, S, H), _onto(space.nodes, S, W),
                                   None if E is None else _onto(space.nodes, S, E)))
            names.append(str(entry))
        elif isinstance(entry, (list, tuple, np.ndarray)) and np.ndim(entry) == 1:
            g = np.asarray(entry, dtype=float) if all(
                isinstance(v, numbers.Real) and not isinstance(v, bool) for v in entry) else None
            if g is None or not np.all(np.isfinite(g)):
                raise _start_error(i, entry, "a genome needs finite numbers")
            if space is not None:
                if g.size != space.n_var:
                    names_ = ", ".join(f"{F}_1..{F}_n" for F in space.curve_names)
                    raise _start_error(i, "[...]", f"a genome needs {space.n_var} values "
                                                   f"({names_}), got {g.size}")
                rows.append(g)
                names.append(f"genome {i}")
        elif isinstance(entry, dict) and len(entry) == 1 and "member" in entry:
            # a family's earlier member: the family kind puts its best_design.csv here
            if not isinstance(entry["member"], str):
                raise _start_error(i, entry, "member needs the name of an earlier member")
            if space is not None:
                raise _start_error(i, entry, "a member's design is a start only inside a "
                                             "family study (which resolves it)")
        elif isinstance(entry, dict) and len(entry) == 1 and "uniform" in entry:
            v = entry["uniform"]
            if not (isinstance(v, (list, tuple)) and len(v) in (2, 3)
                    and all(isinstance(a, numbers.Real) and not isinstance(a, bool)
                            and math.isfinite(a) and a > 0 for a in v)):
                raise _start_error(i, entry, "uniform needs two or three positive numbers "
                                             "[H, W] or [H, W, E]")
            if space is not None:
                if len(v) == 3 and not space.graded:
                    raise _start_error(i, entry, "uniform [H, W, E] needs a design space with "
                                                 "a modulus curve")
                full = [np.full(space.n_nodes, float(a)) for a in v]
                rows.append(space.join(*full))
                names.append(f"uniform H {v[0]:g}, W {v[1]:g}"
                             + (f", E {v[2]:g}" if len(v) == 3 else ""))
        elif isinstance(entry, dict) and len(entry) == 1 and "benchmark" in entry:
            v = entry["benchmark"]
            if v == "all":
                pairs = [(h, w) for h in BENCHMARK_FAMILIES for w in BENCHMARK_FAMILIES]
            elif (isinstance(v, (list, tuple)) and len(v) == 2
                  and all(f in BENCHMARK_FAMILIES for f in v)):
                pairs = [tuple(v)]
            else:
                raise _start_error(i, entry, "benchmark needs [H family, W family] or all")
            if space is not None:
                for h, w in pairs:
                    _, H, W, _ = benchmark_shape(h, w, n_el_design=space.n_el_opt,
                                                 length=space.length)
                    rows.append(space.join(H, W))
                    names.append(f"benchmark ({h}, {w})")
        else:
            raise _start_error(i, entry, "not a start")
    return None if space is None else StartDesigns(np.array(rows), tuple(names))
