"""The gradient methods' own cost against the physics, by design mesh.

For each method (``sqp``, ``slsqp``, ``mma``, ``ccsaq``) and design mesh (n_el_opt 50, 100,
200 and 400: 102, 202, 402, 802 variables; n_el_h = 4 n_el_opt), one serial run from the
uniform strip 20 x 150 in the bound formulation of ``studies/gradient_mesh.yaml``
(``bound_humps: 10``) for ``--evaluations`` value-and-gradient evaluations. Tabulated: the
wall time of the run, the time in ``simulate`` (peels and sensitivities, as the workers
measure it: ``problem.gradient_seconds``), their ratio, the evaluations done, and for ``sqp``
the time in its QP subproblems. Each cell runs in a subprocess of its own (the kernels loaded
first, not timed) with a time limit: a method whose own work exceeds it is reported as
unfinished with the evaluations it did in that time. Median of ``--repeats`` runs per cell.

    python benchmarks/optimiser_overhead.py [--evaluations 20] [--repeats 3]
        [--sizes 50 100 200 400] [--methods sqp slsqp mma ccsaq] [--limit 300]

The host is shared: compare numbers of one sitting only.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time


def cell(method, n_el_opt, evaluations):
    """One run; prints a JSON line of its timings (the subprocess side)."""
    from pymoo.optimize import minimize

    from peelshape.algorithms.registry import make_algorithm
    from peelshape.geometry import DesignSpace
    from peelshape.problems.peel import WeightedPeelProblem
    from peelshape.simulate import warm_kernels
    from peelshape.studies.starts import resolve_starts

    warm_kernels()
    space = DesignSpace(n_el_opt=n_el_opt)
    problem = WeightedPeelProblem(space)                   # n_el_h = 4 n_el_opt
    starts = resolve_starts([{"uniform": [20.0, 150.0]}], space)
    alg = make_algorithm(method, problem, {"starts": starts, "max_evaluations": evaluations,
                                           "bound_humps": 10})
    done = {"method": method, "n_var": space.n_var, "evaluations": 0}

    def report(_algorithm=None):
        done["evaluations"] = int(_algorithm.evaluator.n_eval) if _algorithm else 0
        done["simulate_s"] = round(sum(problem.gradient_seconds), 4)
        done["wall_s"] = round(time.perf_counter() - t0, 4)
        runs = getattr(_algorithm, "runs", []) if _algorithm else []
        done["qp_s"] = round(sum(getattr(r, "qp_seconds", 0.0) for r in runs), 4)
        print(json.dumps(done), flush=True)

    t0 = time.perf_counter()
    minimize(problem, alg, seed=0, callback=report)


def run_cell(method, n_el_opt, evaluations, limit):
    """The last JSON line a cell printed within ``limit`` s, and whether it finished."""
    cmd = [sys.executable, __file__, "--cell", method, str(n_el_opt), str(evaluations)]
    env = dict(os.environ, OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1")
    try:
        out = subprocess.run(cmd, capture_output=True, text=True, timeout=limit, env=env)
        text, finished = out.stdout, out.returncode == 0
    except subprocess.TimeoutExpired as exc:
        text = exc.stdout.decode() if isinstance(exc.stdout, bytes) else (exc.stdout or "")
        finished = False
    lines = [line for line in text.splitlines() if line.startswith("{")]
    return (json.loads(lines[-1]) if lines else None), finished


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--evaluations", type=int, default=20)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 100, 200, 400])
    ap.add_argument("--methods", nargs="+", default=["sqp", "slsqp", "mma", "ccsaq"])
    ap.add_argument("--limit", type=float, default=300.0,
                    help="seconds per run before it is reported as unfinished")
    ap.add_argument("--cell", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.cell:
        cell(args.cell[0], int(args.cell[1]), int(args.cell[2]))
        return
    from peelshape.studies.common import machine_description

    print(f"# optimiser overhead, {args.evaluations} evaluations per run, median of "
          f"{args.repeats}; {machine_description()}")
    print("| method | variables | evaluations | wall s | in simulate s | wall / simulate | "
          "QP s (sqp) | per evaluation: wall, simulate ms |")
    print("|---|---|---|---|---|---|---|---|")
    for n_el in args.sizes:
        for method in args.methods:
            rows, finished = [], True
            for _ in range(args.repeats):
                got, ok = run_cell(method, n_el, args.evaluations, args.limit)
                finished &= ok
                if got is None:
                    break
                rows.append(got)
                if not ok:
                    break
            if not rows:
                print(f"| {method} | {2 * (n_el + 1)} | 0 | > {args.limit:.0f} | - | - | - | "
                      "- |", flush=True)
                continue
            med = {k: statistics.median(r[k] for r in rows) for k in ("wall_s", "simulate_s",
                                                                       "qp_s", "evaluations")}
            ratio = med["wall_s"] / med["simulate_s"] if med["simulate_s"] > 0 else float("nan")
            n = max(med["evaluations"], 1)
            mark = "" if finished else f" (unfinished at {args.limit:.0f} s)"
            qp = f"{med['qp_s']:.2f}" if method == "sqp" else "-"
            print(f"| {method} | {rows[0]['n_var']} | {med['evaluations']:g}{mark} | "
                  f"{med['wall_s']:.2f} | {med['simulate_s']:.2f} | {ratio:.2f} | {qp} | "
                  f"{1e3 * med['wall_s'] / n:.0f}, {1e3 * med['simulate_s'] / n:.0f} |",
                  flush=True)


if __name__ == "__main__":
    main()
