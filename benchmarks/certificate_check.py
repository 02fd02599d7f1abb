"""Does the certificate of stationarity mean what it says? Continue from certified points.

For members of a finished gradient family study (default studies/results/gradient_paper), the
best design of each member (``--starts all``: of each of its starts, from ``population.npz``,
whose first rows are the starts' best designs) is polished further by the same method (the
member's problem and algorithm options, ``--evaluations`` more value-and-gradient evaluations,
one start) and the gain is tabulated against the certificate that start ended with
(:mod:`peelshape.algorithms.stationarity`): where it said *stationary* (the first-order step
within 1 % of the box predicts less than 0.05 %) continuing should gain less than 0.05 %;
where it said *not stationary*, continuing should gain. Gains are of Psi peeled at
``--accuracy`` (1e-6, finer than every level the SQP peels at): at the problem's accuracy
(1e-3) a design's Psi can move by ~0.1 % between neighbouring designs (the peel's staircase,
docs/model.md §7), more than the gains in question.

    python benchmarks/certificate_check.py [--study studies/results/gradient_paper]
        [--members NAME ...] [--starts best|all] [--stationary-only] [--evaluations 100]
        [--workers 2]
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def _member_problem(summary):
    from peelshape.geometry import DesignSpace
    from peelshape.problems.peel import WeightedPeelProblem

    p = summary["parameters"]
    space = DesignSpace(length=p["length"], n_el_opt=p["n_el_opt"], H_min=p["H_min"],
                        H_max=p["H_max"], W_min=p["W_min"], W_max=p["W_max"],
                        H_curv_max=p["H_curv_max"], W_curv_max=p["W_curv_max"],
                        V_max=p["V_max"])
    return WeightedPeelProblem(space, p["c_p"], p["c_c"], contact_length=p["contact_length"],
                               n_el_h=p["n_el_h"], solver_options=p["solver_options"])


def main(argv=None):
    from pymoo.optimize import minimize

    from peelshape.algorithms.registry import make_algorithm
    from peelshape.evaluation import make_runner
    from peelshape.studies.common import machine_description

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--study", default=str(ROOT / "studies/results/gradient_paper"))
    ap.add_argument("--members", nargs="*", default=None)
    ap.add_argument("--starts", choices=("best", "all"), default="best")
    ap.add_argument("--stationary-only", action="store_true",
                    help="only the starts certified stationary")
    ap.add_argument("--evaluations", type=int, default=100)
    ap.add_argument("--accuracy", type=float, default=1e-6,
                    help="the peel accuracy the gains are measured at")
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args(argv)
    study = Path(args.study)
    names = args.members or sorted(p.name for p in study.iterdir()
                                   if (p / "summary.json").exists())
    print(f"# continuing each member's best design by {args.evaluations} more evaluations; "
          f"Psi at accuracy {args.accuracy:g}; {machine_description()}")
    print("| member | start | certificate | stationary | Psi | after continuing | gain | "
          "evaluations | s |")
    print("|---|---|---|---|---|---|---|---|---|")
    with make_runner(args.workers) as runner:
        for name in names:
            s = json.loads((study / name / "summary.json").read_text())
            problem = _member_problem(s).attach_runner(runner)
            for label, cert, x in _designs(study / name, s, problem, args.starts):
                if args.stationary_only and not cert.get("stationary"):
                    continue
                psi0 = float(problem.evaluate(x, return_values_of=["F"],
                                              accuracy=args.accuracy)[0, 0])
                opts = {k: v for k, v in s["algorithm"]["options"].items() if k != "starts"}
                opts.update(starts=x, max_evaluations=args.evaluations)
                t0 = time.perf_counter()
                alg = minimize(problem, make_algorithm(s["algorithm"]["name"], problem, opts),
                               seed=0).algorithm
                xb = alg.best_x
                psi1 = float(problem.evaluate(xb[None], return_values_of=["F"],
                                              accuracy=args.accuracy)[0, 0]) \
                    if xb is not None else psi0
                gain = (psi0 - min(psi0, psi1)) / psi0
                print(f"| {name} | {label} | {cert.get('predicted_decrease', float('nan')):.2e}"
                      f" | {'yes' if cert.get('stationary') else 'no'} | {psi0:.6f} | "
                      f"{min(psi0, psi1):.6f} | {100 * gain:.4f} % | "
                      f"{alg.kkt_report()[0]['evaluations']} | {time.perf_counter() - t0:.0f} |",
                      flush=True)


def _designs(folder, summary, problem, which):
    """(label, certificate, genome (1, n_var)) of the member's best start, or of every start."""
    from peelshape.studies.starts import resolve_starts

    starts = [(k, r) for k, r in enumerate(summary["gradient"]["starts"])
              if r.get("best_cost") is not None]
    if which == "best":
        k, r = min(starts, key=lambda kr: kr[1]["best_cost"])
        x = resolve_starts([str(folder / "best_design.csv")], problem.design_space)
        return [(_label(r), r.get("certificate") or {}, x)]
    with np.load(folder / "population.npz") as d:
        X, F = d["X"], d["F"][:, 0]
    out = []
    for k, r in starts:
        # the starts' best designs come first, in the starts' order
        rows = [i for i in range(len(F)) if np.isclose(F[i], r["best_cost"], rtol=1e-12)]
        if not rows:
            raise SystemExit(f"{folder.name}: start {k}'s best design (Psi {r['best_cost']}) "
                             "is not in population.npz")
        out.append((_label(r), r.get("certificate") or {}, X[rows[0]][None]))
    return out


def _label(start):
    """A start's label: a design file by its run folder, else as it is."""
    label = start["label"]
    return "/".join(label.split("/")[-3:-1]) if label.endswith(".csv") else label


if __name__ == "__main__":
    main()
