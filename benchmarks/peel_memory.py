"""Memory and time of one peel per FE element (the constants of peelshape.simulate's mesh
limit: ``PEEL_BYTES_PER_ELEMENT``, ``PEEL_SECONDS_PER_ELEMENT``).

Each mesh is peeled in a fresh process (the reference strip, kernels loaded first); the peak
resident memory above the process's before the peel, per element, and the wall time per
element are printed.

    python benchmarks/peel_memory.py [--elements 2000 20000 100000]
"""

from __future__ import annotations

import argparse
import subprocess
import sys

_CHILD = r"""
import resource, sys, time, warnings
warnings.simplefilter("ignore")
from peelshape.simulate import PeelSetup, Solver, Strip, simulate, warm_kernels
warm_kernels(sensitivities=False)
n = int(sys.argv[1])
before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
t = time.perf_counter()
r = simulate(PeelSetup(Strip.uniform(), solver=Solver(n_elements=n)))
dt = time.perf_counter() - t
after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
print(f"{n:>7} elements: {(after - before) * 1024 / n:7.0f} B and {dt / n * 1e6:5.1f} us per "
      f"element ({dt:.2f} s, {r.n_steps} steps, {r.n_newton} Newton iterations, {r.status})")
"""


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--elements", type=int, nargs="+", default=[2000, 20000, 100000])
    args = ap.parse_args()
    for n in args.elements:
        subprocess.run([sys.executable, "-c", _CHILD, str(n)], check=True)


if __name__ == "__main__":
    main()
