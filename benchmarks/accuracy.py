"""Accuracy of the fast path and of the adhesion cut-off on every benchmark value.

1. ``peelshape benchmark`` values (all 25 shapes, every numeric CSV column) with the fast
   (numba) backend against the plain numpy path, same cut-off setting: largest relative
   difference per column (issue target < 0.2 %).
2. The cut-off's effect: fast path with the default cut-off (20 L0) against no cut-off:
   largest relative difference per column (target < 0.05 %).

    python benchmarks/accuracy.py [--workers 2]
"""

from __future__ import annotations

import argparse
import csv
import tempfile
from pathlib import Path

from peelshape.studies.benchmark import run_benchmark

NUMERIC = ("c_H", "psi", "ext_norm", "int_norm", "c_norm", "Pi_ext", "Pi_int_max", "Pi_c",
           "u_inf", "P_max")


def _table(out, workers, **options):
    run_benchmark(out, workers=workers, progress=None, **options)
    with open(Path(out) / "benchmark.csv") as f:
        return {(r["height"], r["width"]): r for r in csv.DictReader(f)}


def _compare(a, b, label):
    print(f"\n{label}: largest relative difference over the 25 shapes")
    worst = 0.0
    for col in NUMERIC:
        d = max(abs(float(a[k][col]) / float(b[k][col]) - 1.0) for k in a)
        worst = max(worst, d)
        print(f"  {col:>11}: {100 * d:.5f} %")
    same = all(a[k]["status"] == b[k]["status"] for k in a)
    print(f"  status identical: {same}; worst {100 * worst:.5f} %")
    return worst


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        fast = _table(f"{tmp}/fast", args.workers, backend="numba")
        plain = _table(f"{tmp}/plain", args.workers, backend="numpy")
        nocut = _table(f"{tmp}/nocut", args.workers, backend="numba", cutoff=None)
    w1 = _compare(fast, plain, "fast (numba) vs plain (numpy), cut-off 20 in both")
    w2 = _compare(fast, nocut, "cut-off 20 vs no cut-off (numba)")
    print(f"\nfast_vs_plain_max_rel={w1:.3e}\ncutoff_effect_max_rel={w2:.3e}")


if __name__ == "__main__":
    main()
