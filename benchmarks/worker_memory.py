"""Peak memory (max RSS) of a worker process after 200 peels, imports included.

A fresh worker (spawned, like the process-pool runner's) imports peelshape, peels the first
``--n`` designs of the fixed A.1 batch (seed 0) through the weighted problem's per-design
function, and reports its own ``ru_maxrss``.

    python benchmarks/worker_memory.py [--n 200]
"""

from __future__ import annotations

import argparse
import multiprocessing as mp


def _worker(n, queue):
    import resource

    import numpy as np

    from peelshape.geometry import DesignSpace
    from peelshape.operators import sample_designs
    from peelshape.problems.peel import PeelJob, peel_design

    space = DesignSpace()
    X = sample_designs(space, n, np.random.default_rng(0)).X
    detached = 0
    for x in X:
        H, W = space.split(x)
        out = peel_design(PeelJob(tuple(H), tuple(W), space.length, 0.5 * space.length,
                                  4 * space.n_el_opt, {}))
        detached += out["status"] == 0
    queue.put((resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, detached))


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--n", type=int, default=200)
    args = ap.parse_args()
    ctx = mp.get_context("spawn")
    q = ctx.Queue()
    p = ctx.Process(target=_worker, args=(args.n, q))
    p.start()
    rss, detached = q.get()
    p.join()
    print(f"peels: {args.n} ({detached} detached)")
    print(f"worker_max_rss_mb={rss:.1f}")


if __name__ == "__main__":
    main()
