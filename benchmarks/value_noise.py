"""The noise of the peel's cost at a given accuracy: the staircase that limits small steps.

Psi is sampled along a random direction ``v`` (unit in the scaled design variables) at
``x + h v`` for 41 steps ``h`` in [-1e-3, 1e-3] (scaled: 0.1 % of each variable's range), at
peel accuracies 1e-3 .. 1e-6. The noise is estimated from the second differences of the
samples, robustly (1.4826 times their median absolute deviation over sqrt(6), the standard
deviation of independent noise): a kink of Psi (two humps of Pi_int(u) exchanging the maximum,
the optimum of a min-max) spoils one or two of them, not the median. The gradient methods' accuracy continuation
(:mod:`peelshape.algorithms.sqp`) moves to a tighter accuracy when a step's predicted decrease
falls below ``noise_margin`` times ``noise_per_accuracy * accuracy * |Psi|``; this measures
``noise / accuracy``.

    python benchmarks/value_noise.py [--designs FILE ...] [--n-el-opt 50]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None):
    from peelshape.geometry import DesignSpace
    from peelshape.problems.peel import WeightedPeelProblem
    from peelshape.simulate import warm_kernels
    from peelshape.studies.common import machine_description
    from peelshape.studies.starts import resolve_starts

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--designs", nargs="+", default=[
        str(ROOT / "studies/results/gradient_polish_4_2/best_design.csv"),
        str(ROOT / "studies/results/paper_4_2/best_design.csv")])
    ap.add_argument("--n-el-opt", type=int, default=50)
    ap.add_argument("--accuracies", type=float, nargs="+", default=[1e-3, 1e-4, 1e-5, 1e-6])
    args = ap.parse_args(argv)
    warm_kernels()
    space = DesignSpace(n_el_opt=args.n_el_opt)
    span = space.xu - space.xl
    h = np.linspace(-1e-3, 1e-3, 41)
    print(f"# Psi along x + h v, 41 steps |h| <= 1e-3 (scaled), noise from second differences; "
          f"{machine_description()}")
    print("| design | accuracy | Psi | noise / Psi | noise / (accuracy Psi) |")
    print("|---|---|---|---|---|")
    for k, path in enumerate(args.designs):
        x = resolve_starts([path], space)[0]
        rng = np.random.default_rng(k)
        v = rng.standard_normal(space.n_var)
        v /= np.max(np.abs(v))
        for acc in args.accuracies:
            p = WeightedPeelProblem(space, solver_options={"accuracy": acc})
            X = np.clip(x[None] + h[:, None] * (v * span)[None], space.xl, space.xu)
            F = p.evaluate(X, return_values_of=["F"], peel_infeasible=True)[:, 0]
            if np.any(F >= 1e5):
                print(f"| {Path(path).parent.name} | {acc:g} | (a sample did not detach) | | |")
                continue
            d2 = np.diff(F, 2)
            mad = float(np.median(np.abs(d2 - np.median(d2))))
            psi = float(np.median(F))
            noise = 1.4826 * mad / np.sqrt(6.0) / psi
            print(f"| {Path(path).parent.name} | {acc:g} | {psi:.6f} | {noise:.2e} | "
                  f"{noise / acc:.2e} |", flush=True)


if __name__ == "__main__":
    main()
