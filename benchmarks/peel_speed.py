"""Median wall time of the reference-strip peel (H = 25, W = 150, n_el^h = 200, default
accuracy) on one core; with ``--design best_design.csv`` the peel of a design given as
columns S,H,W (e.g. the committed 4.2 optimum, peeled as its study peels it: n_el_h 200).

Warm-up (and, with a cold cache, compilation) is excluded; at least 5 repetitions.  The
process is pinned to one core (``--core``, default the last one): unpinned, the scheduler's
migrations between the two cores of this machine spread the median by +-15 %.
The last line is ``reference_peel_median_s=<seconds>``.

    python benchmarks/peel_speed.py [--repeat 15] [--design FILE.csv] [--accuracy A]
"""

from __future__ import annotations

import argparse
import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import platform  # noqa: E402
import statistics  # noqa: E402
import time  # noqa: E402

from peelshape import PeelSetup, Strip, simulate  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=15)
    ap.add_argument("--design", default=None, help="a CSV with columns S,H,W")
    ap.add_argument("--accuracy", type=float, default=None)
    ap.add_argument("--core", type=int, default=None, help="core to pin to (default: last)")
    args = ap.parse_args()
    if hasattr(os, "sched_setaffinity"):
        cores = sorted(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {args.core if args.core is not None else cores[-1]})
    repeat = max(5, args.repeat)
    if args.design:
        import numpy as np
        d = np.genfromtxt(args.design, delimiter=",", names=True, comments="#")
        setup = PeelSetup(Strip(tuple(d["H"]), tuple(d["W"]), float(d["S"][-1])))
    else:
        setup = PeelSetup(Strip.uniform())
    if args.accuracy is not None:
        setup = setup.with_options(accuracy=args.accuracy)
    t = time.perf_counter()
    r = simulate(setup)                       # warm-up (compiles or loads the cache)
    warm = time.perf_counter() - t
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        r = simulate(setup)
        times.append(time.perf_counter() - t)
    med = statistics.median(times)
    pinned = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else "-"
    print(f"machine: {platform.machine()}, {os.cpu_count()} cores (pinned to {pinned}), Python "
          f"{platform.python_version()}; {args.design or 'reference strip'}, accuracy "
          f"{setup.solver.accuracy:g}")
    print(f"warm-up (incl. compile or cache load): {warm:.2f} s")
    print(f"peel: {r.status}, Pi_ext = {r.external_work:.4f}, Pi_int_max = "
          f"{r.max_internal_energy:.4f}, u_inf = {r.u_detach:.3f}")
    print(f"steps {r.n_steps}, Newton iterations {r.n_newton} (relaxation {r.n_relax})")
    print(f"repetitions {repeat}: min {min(times) * 1e3:.1f} ms, median {med * 1e3:.1f} ms, "
          f"max {max(times) * 1e3:.1f} ms; {med / r.n_newton * 1e6:.1f} us per iteration")
    print(f"reference_peel_median_s={med:.6f}")


if __name__ == "__main__":
    main()
