"""Which section law is more robust? Both laws (and force modes) on random A.1 designs.

The 25 benchmark shapes all detach with every variant (benchmarks/modelling_choices.py), so
robustness is measured where the optimiser goes: ``--n`` random A.1 designs (seed 0) of the
Table 11 design space, peeled with each (section law, contact forces) pair: how many fail
and why, the Newton iterations, and the largest peak force (a stuck-tip branch shows as a
peak far above the others).

    python benchmarks/section_law_robustness.py [--n 200] [--workers 2]
"""

from __future__ import annotations

import argparse
import collections
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from peelshape import PeelSetup, Strip, simulate
from peelshape.geometry import DesignSpace
from peelshape.operators import sample_designs

VARIANTS = [("exact", "potential"), ("thick", "potential"), ("exact", "no_moment"),
            ("thick", "no_moment"), ("exact", "lever_arm"), ("thick", "lever_arm")]


def _peel(args):
    H, W, law, mode = args
    r = simulate(PeelSetup(Strip(tuple(H), tuple(W))).with_options(section_law=law,
                                                                   contact_forces=mode))
    return r.status, r.reason, r.n_newton, r.max_peel_force, r.u_detach


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=200)
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args()
    space = DesignSpace()
    X = sample_designs(space, args.n, np.random.default_rng(0)).X
    designs = [space.split(x) for x in X]
    print(f"{args.n} A.1 designs (seed 0), n_el_h = 200, default accuracy")
    with ProcessPoolExecutor(args.workers) as pool:
        for law, mode in VARIANTS:
            res = list(pool.map(_peel, [(H, W, law, mode) for H, W in designs]))
            failed = collections.Counter(r[1].split(" at ")[0].split(" (")[0]
                                         for r in res if r[0] != "detached")
            print(f"{law:>5} {mode:>9}: failed {sum(failed.values()):3d}/{args.n}  "
                  f"Newton mean {np.mean([r[2] for r in res]):7.0f}  "
                  f"P_max max {max(r[3] for r in res):6.2f}  "
                  f"u_inf max {max(r[4] for r in res):6.1f}  {dict(failed)}", flush=True)


if __name__ == "__main__":
    main()
