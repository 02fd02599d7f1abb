"""Evaluation throughput of the weighted peel problem with 1 and 2 worker processes.

A fixed batch of A.1 designs (PaperSampling, ``numpy.random.default_rng(0)``, 120 designs; the
first ``--n`` of them) on the Table 11 design space (``n_el_opt = 50``, FE mesh
``4 n_el_opt``, default solver) is evaluated by ``WeightedPeelProblem.evaluate`` with a
:class:`~peelshape.evaluation.ProcessRunner` of 1 and of 2 workers. Printed: evaluations per
second for each, and the parallel efficiency ``evals/s(2) / (2 evals/s(1))``. The reference
peel (in ``__init__``) and the worker start-up (spawn, imports, numba compilation or cache
load: one warm-up peel per worker) are not timed. The two runs must give identical F.

    python benchmarks/eval_throughput.py [--n 120] [--accuracy 1e-3]
    python benchmarks/eval_throughput.py --n 4 --n-el-opt 10 --accuracy 1e-2   # quick check
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

from peelshape.evaluation import ProcessRunner
from peelshape.geometry import DesignSpace
from peelshape.operators import PaperSampling
from peelshape.problems import WeightedPeelProblem
from peelshape.problems.peel import peel_design

#: Size of the fixed design batch (``--n`` takes its first designs).
BATCH = 120


def design_batch(problem, n):
    """The first ``n`` of the fixed batch of :data:`BATCH` A.1 designs (seed 0)."""
    pop = PaperSampling().do(problem, BATCH, random_state=np.random.default_rng(0))
    return pop.get("X")[:n]


def throughput(problem, X, n_workers):
    """``(evals/s, F)`` of one ``problem.evaluate(X)`` with ``n_workers`` processes."""
    with ProcessRunner(n_workers) as runner:
        # start the workers and load the compiled kernels in each, untimed
        runner.map(peel_design, [problem.job(X[0])] * n_workers)
        problem.attach_runner(runner)
        try:
            t = time.perf_counter()
            out = problem.evaluate(X, return_values_of=["F", "G"], return_as_dictionary=True)
            dt = time.perf_counter() - t
        finally:
            problem.attach_runner(None)
    return len(X) / dt, dt, out


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=BATCH, help=f"designs (<= {BATCH})")
    parser.add_argument("--n-el-opt", type=int, default=50)
    parser.add_argument("--accuracy", type=float, default=None,
                        help="accuracy of the peel (default: the simulator's, 1e-3)")
    args = parser.parse_args(argv)
    if not 1 <= args.n <= BATCH:
        parser.error(f"--n must be in [1, {BATCH}], got {args.n}")
    options = {} if args.accuracy is None else {"accuracy": args.accuracy}
    space = DesignSpace(n_el_opt=args.n_el_opt)
    problem = WeightedPeelProblem(space, solver_options=options)
    X = design_batch(problem, args.n)
    print(f"designs={len(X)}  n_el_opt={space.n_el_opt}  "
          f"n_el_h={problem.n_el_h}  solver_options={options}")
    print(f"machine: {platform.machine()} {platform.python_implementation()} "
          f"{platform.python_version()}")
    rates, results = {}, {}
    for n_workers in (1, 2):
        rate, dt, out = throughput(problem, X, n_workers)
        rates[n_workers], results[n_workers] = rate, out
        counts = np.bincount(out["status"].astype(int), minlength=3)
        print(f"workers={n_workers}  {dt:8.2f} s  {rate:8.3f} evals/s  "
              f"(detached {counts[0]}, failed {counts[1]}, skipped {counts[2]})")
    same = np.array_equal(results[1]["F"], results[2]["F"])
    print(f"parallel efficiency: {rates[2] / (2 * rates[1]):.3f}   "
          f"identical F with 1 and 2 workers: {same}")


if __name__ == "__main__":
    main()
