"""The 25 benchmark shapes of the paper's Sect. 4.1 (docs/model.md §3): peel, cost, save.

``run_benchmark(out_dir)`` peels all 25 strips, normalises by the computed rectangular
strip (H^(III), W^(III)), and writes

- ``benchmark.csv``: one row per shape, sorted by ``psi`` (columns :data:`CSV_COLUMNS`);
- ``benchmark.json``: units, solver options, reference energies, timings;
- ``curves.npz``: P(u), Pi_int(u), Pi_adh(u) of every shape and deformed configurations of
  the reference strip, from which :func:`peelshape.plotting.benchmark_figures` draws the
  PNGs.
"""

from __future__ import annotations

import csv
import json
import platform
import time
from pathlib import Path

import numpy as np

from .. import geometry
from ..evaluation import make_runner
from ..provenance import provenance
from ..simulate import PeelSetup, Strip, simulate

FAMILIES = ("I", "II", "III", "IV", "V")
CSV_COLUMNS = ("height", "width", "c_H", "psi", "ext_norm", "int_norm", "c_norm", "Pi_ext",
               "Pi_int_max", "Pi_c", "u_inf", "P_max", "status")
UNITS = {"length": "L0 = 1 nm", "energy": "E*L0^3", "force": "E*L0^2", "E": "2 GPa"}
#: Lifts at which the reference strip's deformed shape is stored.
SNAPSHOT_U = (0.0, 10.0, 20.0, 30.0, 40.0, 50.0)


class BenchmarkError(ValueError):
    """The benchmark cannot be normalised (its reference strip did not detach)."""


def benchmark_setup(height, width, **options):
    """Setup of the benchmark strip (H^(height), W^(width)) on the 20-element design mesh."""
    S, H, W, c_H = geometry.benchmark_shape(height, width)
    setup = PeelSetup(Strip(tuple(H), tuple(W), float(S[-1])))
    if options:
        setup = setup.with_options(**options)
    return setup, c_H


def _peel_one(args):
    height, width, options = args
    setup, c_H = benchmark_setup(height, width, **options)
    if (height, width) == ("III", "III"):
        setup = setup.with_options(snapshot_u=SNAPSHOT_U)
    t = time.perf_counter()
    r = simulate(setup)
    return height, width, c_H, r, time.perf_counter() - t


def cost(ext_norm, int_norm, c_norm, c_p=1.0, c_c=1.0):
    """``Psi = c_p / ext + int + c_c / c`` (docs/model.md §4) from normalised energies."""
    return c_p / ext_norm + int_norm + c_c / c_norm


def run_benchmark(out_dir, workers=1, progress=print, **options):
    """Peel the 25 shapes and write the outputs listed in the module docstring.

    Parameters
    ----------
    out_dir : path
    workers : int
        Processes (1 = serial in this process); an integer >= 1
        (:func:`peelshape.evaluation.make_runner`).
    progress : callable or None
        Called with one line per shape.
    **options
        Solver / adhesion options passed to :meth:`PeelSetup.with_options`.

    Returns
    -------
    list of dict
        The CSV rows (sorted by psi).

    Raises
    ------
    BenchmarkError
        If the reference strip (III, III) does not detach with these settings.
    ValueError
        For ``workers`` that is not an integer >= 1.
    """
    out = Path(out_dir)
    jobs = [(h, w, options) for h in FAMILIES for w in FAMILIES]
    started = provenance()          # the software that runs, not the checkout at the end
    t0 = time.perf_counter()
    with make_runner(workers) as runner:  # validates workers (an integer >= 1)
        out.mkdir(parents=True, exist_ok=True)
        results = runner.map(_peel_one, jobs)
    by = {(h, w): (c_H, r, dt) for h, w, c_H, r, dt in results}
    ref = by[("III", "III")][1]
    if ref.status != "detached":
        settings = ", ".join(f"{k} = {v!r}" for k, v in sorted(options.items())) \
            or "the default settings"
        raise BenchmarkError(f"the reference strip (III, III) did not detach with {settings} "
                             f"({ref.reason}): every shape is normalised by it; use settings "
                             "under which it detaches (defaults: n_elements 200, accuracy 1e-3)")
    rows = []
    for (h, w), (c_H, r, dt) in by.items():
        e = r.external_work / ref.external_work
        i = r.max_internal_energy / ref.max_internal_energy
        c = r.contact_energy / ref.contact_energy
        ok = r.status == "detached"
        rows.append(dict(height=h, width=w, c_H=c_H,
                         psi=cost(e, i, c) if ok else float("inf"),
                         ext_norm=e, int_norm=i, c_norm=c, Pi_ext=r.external_work,
                         Pi_int_max=r.max_internal_energy, Pi_c=r.contact_energy,
                         u_inf=r.u_detach, P_max=r.max_peel_force, status=r.status))
        if progress:
            progress(f"({h:>3}, {w:>3})  psi={rows[-1]['psi']:.4f}  {r.status:8s} "
                     f"u_inf={r.u_detach:7.2f}  steps={r.n_steps} newton={r.n_newton} "
                     f"snaps={r.n_snaps}  {dt:.2f}s")
    rows.sort(key=lambda row: row["psi"])
    with open(out / "benchmark.csv", "w", newline="") as f:
        wr = csv.DictWriter(f, fieldnames=CSV_COLUMNS)
        wr.writeheader()
        for row in rows:
            wr.writerow({k: (repr(v) if isinstance(v, float) else v) for k, v in row.items()})
    setup = benchmark_setup("III", "III", **options)[0]
    meta = dict(units=UNITS, columns=list(CSV_COLUMNS),
                normalisation="by the computed (III, III) row",
                reference=dict(Pi_ext=ref.external_work, Pi_int_max=ref.max_internal_energy,
                               Pi_c=ref.contact_energy, u_inf=ref.u_detach,
                               P_max=ref.max_peel_force),
                solver={k: getattr(setup.solver, k) for k in vars(setup.solver)},
                adhesion={k: getattr(setup.adhesion, k) for k in vars(setup.adhesion)},
                peel_seconds={f"{h},{w}": dt for (h, w), (_, _, dt) in by.items()},
                wall_s=time.perf_counter() - t0, workers=workers, provenance=started,
                machine=f"{platform.machine()} {platform.processor() or ''} "
                        f"{platform.python_implementation()} {platform.python_version()}")
    (out / "benchmark.json").write_text(json.dumps(meta, indent=2))
    arrays = {}
    for (h, w), (_, r, _) in by.items():
        k = f"{h}_{w}"
        arrays[f"u/{k}"] = r.u
        arrays[f"P/{k}"] = r.peel_force
        arrays[f"Pi_int/{k}"] = r.internal_energy
        arrays[f"Pi_adh/{k}"] = r.adhesion_energy
    for j, snap in enumerate(ref.snapshots):
        arrays[f"snapshot/{j}/u"] = np.array(snap.u)
        arrays[f"snapshot/{j}/axis"] = snap.axis
        arrays[f"snapshot/{j}/lower"] = snap.lower_surface
    arrays["units"] = np.array(json.dumps(UNITS))
    np.savez_compressed(out / "curves.npz", **arrays)
    return rows
