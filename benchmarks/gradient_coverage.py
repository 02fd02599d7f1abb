"""How often the design sensitivities can be formed: value + gradient of random A.1 designs.

    python benchmarks/gradient_coverage.py [--n-el-opt 50] [--designs 40] [--seed 7]

Prints the count per (peel status, grad_status) and the reasons of the designs without a
gradient (docs/model.md §7).
"""

from __future__ import annotations

import argparse
import warnings
from collections import Counter

import numpy as np

from peelshape.geometry import DesignSpace
from peelshape.operators.pymoo_ops import PaperSampling
from peelshape.problems.peel import WeightedPeelProblem


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--n-el-opt", type=int, default=50)
    ap.add_argument("--designs", type=int, default=40)
    ap.add_argument("--seed", type=int, default=7)
    a = ap.parse_args(argv)
    warnings.simplefilter("ignore")
    problem = WeightedPeelProblem(DesignSpace(n_el_opt=a.n_el_opt))
    X = PaperSampling().do(problem, a.designs,
                           random_state=np.random.default_rng(a.seed)).get("X")
    out = problem.evaluate(X, return_values_of=["F", "dF"], return_as_dictionary=True)
    counts = Counter((int(a), int(b)) for a, b in zip(out["status"], out["grad_status"]))
    print(f"n_el_opt {a.n_el_opt}, n_el_h {problem.n_el_h}, {a.designs} A.1 designs (seed "
          f"{a.seed}); (status, grad_status): count")
    for key in sorted(counts):
        print(f"  {key}: {counts[key]}")
    for m in problem.gradient_messages:
        print("  -", m)


if __name__ == "__main__":
    main()
