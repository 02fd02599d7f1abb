"""Does the certificate of stationarity mean what it says? Continue from certified points.

For members of a finished gradient family study (default studies/results/gradient_paper), the
best design of each member is polished further by the same method (the member's problem and
algorithm options, ``--evaluations`` more value-and-gradient evaluations, one start) and the
gain is tabulated against the certificate its best start ended with
(:mod:`peelshape.algorithms.stationarity`): where it said *stationary* (the first-order step
within 1 % of the box predicts less than 0.05 %) continuing should gain less than 0.05 %;
where it said *not stationary*, continuing should gain. Gains are of Psi at the problem's
accuracy (the continuation's best re-peeled there, as the study's summaries are).

    python benchmarks/certificate_check.py [--study studies/results/gradient_paper]
        [--members NAME ...] [--evaluations 100] [--workers 2]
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
    from peelshape.studies.starts import resolve_starts

    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--study", default=str(ROOT / "studies/results/gradient_paper"))
    ap.add_argument("--members", nargs="*", default=None)
    ap.add_argument("--evaluations", type=int, default=100)
    ap.add_argument("--workers", type=int, default=1)
    args = ap.parse_args(argv)
    study = Path(args.study)
    names = args.members or sorted(p.name for p in study.iterdir()
                                   if (p / "summary.json").exists())
    print(f"# continuing each member's best design by {args.evaluations} more evaluations; "
          f"{machine_description()}")
    print("| member | best start's certificate | stationary | Psi | after continuing | gain | "
          "evaluations | s |")
    print("|---|---|---|---|---|---|---|---|")
    with make_runner(args.workers) as runner:
        for name in names:
            s = json.loads((study / name / "summary.json").read_text())
            starts = [r for r in s["gradient"]["starts"] if r.get("best_cost") is not None]
            best = min(starts, key=lambda r: r["best_cost"])
            cert = best.get("certificate") or {}
            problem = _member_problem(s).attach_runner(runner)
            x = resolve_starts([str(study / name / "best_design.csv")], problem.design_space)
            psi0 = float(problem.evaluate(x, return_values_of=["F"])[0, 0])
            opts = {k: v for k, v in s["algorithm"]["options"].items() if k != "starts"}
            opts.update(starts=x, max_evaluations=args.evaluations)
            t0 = time.perf_counter()
            alg = minimize(problem, make_algorithm(s["algorithm"]["name"], problem, opts),
                           seed=0).algorithm
            xb = alg.best_x
            psi1 = float(problem.evaluate(xb[None], return_values_of=["F"])[0, 0]) \
                if xb is not None else psi0
            gain = (psi0 - min(psi0, psi1)) / psi0
            print(f"| {name} | {cert.get('predicted_decrease', float('nan')):.2e} | "
                  f"{'yes' if cert.get('stationary') else 'no'} | {psi0:.6f} | "
                  f"{min(psi0, psi1):.6f} | {100 * gain:.4f} % | "
                  f"{alg.kkt_report()[0]['evaluations']} | {time.perf_counter() - t0:.0f} |",
                  flush=True)


if __name__ == "__main__":
    main()
