"""Peel time of every design of a run's final population (mean and median), one core.

Reads ``population.npz`` (the evaluated genomes ``X_eval``) and ``summary.json`` (the
problem's parameters) of a run folder, peels each design once to warm up and once timed,
pinned to one core, and prints the mean and median, with the run-wide mean implied by the
run's wall time (workers x wall / evaluations) for comparison.

    python benchmarks/population_peel_times.py [studies/results/paper_4_2]
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

from peelshape.geometry import DesignSpace  # noqa: E402
from peelshape.problems.peel import PeelJob, peel_design  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("run", nargs="?", default="studies/results/paper_4_2")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[-1]})
    run = Path(args.run)
    summary = json.loads((run / "summary.json").read_text())
    p = summary["parameters"]
    space = DesignSpace(length=p["length"], n_el_opt=p["n_el_opt"])
    X = np.load(run / "population.npz")["X_eval"]
    times, steps = [], []
    for x in X:
        H, W = space.split(x)
        job = PeelJob(tuple(H), tuple(W), p["length"], p["contact_length"], p["n_el_h"],
                      p.get("solver_options", {}))
        peel_design(job)
        t = time.perf_counter()
        out = peel_design(job)
        times.append(time.perf_counter() - t)
        steps.append(out["n_newton"])
    ms = [1e3 * t for t in times]
    print(f"{run}: {len(ms)} designs of the final population")
    print(f"peel time: mean {statistics.mean(ms):.1f} ms, median {statistics.median(ms):.1f} ms, "
          f"min {min(ms):.1f}, max {max(ms):.1f}; linear solves: mean {statistics.mean(steps):.0f}")
    if summary.get("wall_s") and summary.get("n_evaluations"):
        w = summary.get("workers", 1)
        print(f"run-wide mean (workers x wall / evaluations): "
              f"{1e3 * w * summary['wall_s'] / summary['n_evaluations']:.1f} ms per evaluation")


if __name__ == "__main__":
    main()
