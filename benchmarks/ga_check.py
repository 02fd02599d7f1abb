"""GA check of the paper's eq. (22) (docs/model.md §5): PaperGA, Table 11, seeds 0-19.

Prints the relative error of the best cost after generation 10 (ten generation loops after the
initial population, pymoo ``n_gen = 11``) per seed, the median and the count below 1e-6.

    python benchmarks/ga_check.py [--seeds 20] [--generations 10]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from peelshape.algorithms import PaperGA
from peelshape.problems.check import CHECK_OPTIMUM, GACheckProblem


def relative_error(seed, generations=10):
    """Relative error ``(Psi_best - 0.5) / 0.5`` after ``generations`` loops for one seed."""
    algorithm = PaperGA(seed=seed, termination=("n_gen", generations + 1))
    algorithm.setup(GACheckProblem())
    while algorithm.has_next():
        algorithm.next()
    best = float(algorithm.pop.get("F").min())
    return (best - CHECK_OPTIMUM) / CHECK_OPTIMUM, algorithm


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--generations", type=int, default=10)
    args = parser.parse_args(argv)
    t0 = time.perf_counter()
    errors = []
    print(f"{'seed':>4}  {'rel. error':>11}  fallbacks (sampling, crossover, mutation)")
    for seed in range(args.seeds):
        err, alg = relative_error(seed, args.generations)
        errors.append(err)
        fb = alg.fallback_counts
        print(f"{seed:4d}  {err:11.3e}  {fb['sampling']}, {fb['crossover']}, {fb['mutation']}")
    errors = np.array(errors)
    print(f"median relative error: {np.median(errors):.3e}")
    print(f"seeds below 1e-6: {np.count_nonzero(errors < 1e-6)} of {len(errors)}")
    print(f"worst: {errors.max():.3e}   time: {time.perf_counter() - t0:.1f} s")


if __name__ == "__main__":
    main()
