"""Cost of a peel against the FE mesh: the reference strip at n_el^h = 200, 400, 800 on one
core, median of repetitions, with steps and Newton iterations (default accuracy).

    python benchmarks/peel_scaling.py [--repeat 5]
"""

from __future__ import annotations

import argparse
import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import statistics  # noqa: E402
import time  # noqa: E402

from peelshape import PeelSetup, Strip, simulate  # noqa: E402


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeat", type=int, default=5)
    args = ap.parse_args()
    base = None
    print(f"{'n_el':>5} {'median_ms':>10} {'ratio':>6} {'steps':>6} {'newton':>7} "
          f"{'us/iter':>8} {'Pi_ext':>10} {'Pi_int_max':>10}")
    for n in (200, 400, 800):
        setup = PeelSetup(Strip.uniform()).with_options(n_elements=n)
        simulate(setup)
        times = []
        for _ in range(max(3, args.repeat)):
            t = time.perf_counter()
            r = simulate(setup)
            times.append(time.perf_counter() - t)
        med = statistics.median(times)
        base = base or med
        print(f"{n:>5} {med * 1e3:>10.1f} {med / base:>6.2f} {r.n_steps:>6} {r.n_newton:>7} "
              f"{med / r.n_newton * 1e6:>8.1f} {r.external_work:>10.3f} "
              f"{r.max_internal_energy:>10.3f}")


if __name__ == "__main__":
    main()
