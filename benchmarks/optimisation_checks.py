"""The optimisation layer on the real peel problem (n_el_opt = 50, Table 11 settings).

Parts (``--part``, default all):

``paper_ga``  PaperGA, c_p = c_c = 1, 60 generations, 2 worker processes: best Psi per
              generation, fallback counts, V/V_max of the best; against the best benchmark
              shape (H^(V), W^(I)), computed here.
``nsga2``     NSGA-II on the three-objective problem: non-dominated feasible designs,
              evaluations and hypervolume (reference point (0, 3, 0), docs/model.md §4).
``each``      every named algorithm (paper_ga, ga, de, pso, cmaes; nsga2, nsga3 on the
              three-objective problem): a short run ends with feasible designs.
``runners``   serial, 2-process and 2-worker Dask (local cluster) runs with one seed give
              bit-identical populations (PaperGA, 2 generations).

    python benchmarks/optimisation_checks.py [--part paper_ga] [--generations 60]
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from pymoo.indicators.hv import HV

from peelshape import simulate
from peelshape.algorithms import make_algorithm
from peelshape.evaluation import DaskRunner, ProcessRunner, SerialRunner
from peelshape.geometry import DesignSpace
from peelshape.problems import ThreeObjectivePeelProblem, WeightedPeelProblem
from peelshape.studies.benchmark import benchmark_setup


def _run(problem, algorithm, seed, n_gen, log=None):
    algorithm.setup(problem, termination=("n_gen", n_gen), seed=seed, verbose=False)
    t0 = time.perf_counter()
    while algorithm.has_next():
        algorithm.next()
        if log is not None:
            log(algorithm, time.perf_counter() - t0)
    return algorithm, time.perf_counter() - t0


def part_paper_ga(args):
    space = DesignSpace()
    ref = simulate(benchmark_setup("V", "I")[0])
    with ProcessRunner(2) as runner:
        problem = WeightedPeelProblem(space, runner=runner)
        e = ref.external_work / problem.ref_external_work
        i = ref.max_internal_energy / problem.ref_max_internal_energy
        c = ref.contact_energy / problem.ref_contact_energy
        psi_vi = 1 / e + i + 1 / c
        print(f"best benchmark shape (V, I): Psi = {psi_vi:.4f}")

        def log(alg, t):
            g = alg.data["generation_log"][-1]
            print(f"gen {g['generation']:3d}  evals {alg.evaluator.n_eval:5d}  best "
                  f"{g['best_cost']:.4f}  fallbacks {g['fallbacks']}  "
                  f"discarded mutants {g.get('mutants_discarded', 0)}  {t:6.0f} s",
                  flush=True)

        alg, wall = _run(problem, make_algorithm("paper_ga", problem), 0,
                         args.generations + 1, log)
    pop = alg.pop
    k = int(np.argmin(pop.get("F")[:, 0] + 1e12 * (pop.get("CV")[:, 0] > 0)))
    x = pop[k].get("X")
    H, W = space.split(x)
    print(json.dumps(dict(best_psi=float(pop[k].get("F")[0]), psi_V_I=psi_vi,
                          volume_ratio=float(space.volume(x) / space.V_max),
                          n_eval=alg.evaluator.n_eval, wall_s=wall,
                          fallback_totals=getattr(alg, "fallback_counts", None),
                          ext_norm=float(pop[k].get("ext_norm")),
                          int_norm=float(pop[k].get("int_norm")),
                          c_norm=float(pop[k].get("c_norm")),
                          u_inf=float(pop[k].get("u_inf")),
                          H_tip=float(H[-1]), W_max_at=float(np.argmax(W) / (len(W) - 1)))))


def _feasible_front(pop):
    F, CV = pop.get("F"), pop.get("CV")[:, 0]
    Ff = F[CV <= 0]
    from pymoo.util.nds.non_dominated_sorting import NonDominatedSorting

    front = Ff[NonDominatedSorting().do(Ff, only_non_dominated_front=True)] if len(Ff) else Ff
    return front


def part_nsga2(args):
    with ProcessRunner(2) as runner:
        problem = ThreeObjectivePeelProblem(DesignSpace(), runner=runner)
        hv = HV(ref_point=np.array([0.0, 3.0, 0.0]))

        def log(alg, t):
            front = _feasible_front(alg.opt if alg.opt is not None else alg.pop)
            print(f"gen {alg.n_gen - 1:3d}  evals {alg.evaluator.n_eval:5d}  "
                  f"non-dominated {len(front):3d}  hypervolume "
                  f"{hv(front) if len(front) else 0.0:.4f}  {t:6.0f} s", flush=True)

        alg, wall = _run(problem, make_algorithm("nsga2", problem, {"pop_size": 40}), 0,
                         args.nsga_generations + 1, log)
    front = _feasible_front(alg.pop)
    print(json.dumps(dict(non_dominated_feasible=len(front), n_eval=alg.evaluator.n_eval,
                          hypervolume=float(hv(front)), wall_s=wall)))


def part_each(args):
    with ProcessRunner(2) as runner:
        for name, objectives, opts in [("paper_ga", 1, {"n_total": 20, "n_child": 4,
                                                        "n_new": 7, "n_mut": 1}),
                                       ("ga", 1, {"pop_size": 20}), ("de", 1, {"pop_size": 20}),
                                       ("pso", 1, {"pop_size": 20}),
                                       ("cmaes", 1, {"pop_size": 12}),
                                       ("nsga2", 3, {"pop_size": 20}),
                                       ("nsga3", 3, {"n_partitions": 4})]:
            cls = WeightedPeelProblem if objectives == 1 else ThreeObjectivePeelProblem
            problem = cls(DesignSpace(), runner=runner, repair=name == "cmaes")
            alg, wall = _run(problem, make_algorithm(name, problem, opts), 1, 4)
            CV = alg.pop.get("CV")[:, 0]
            F = alg.pop.get("F")
            best = float(F[CV <= 0, 0].min()) if np.any(CV <= 0) else float("nan")
            print(f"{name:>8}: evaluations {alg.evaluator.n_eval:4d}, feasible in final "
                  f"population {int(np.sum(CV <= 0))}/{len(CV)}, best F[0] {best:.4f}, "
                  f"{wall:.0f} s", flush=True)


def part_runners(args):
    results = {}
    for label, make in [("serial", SerialRunner), ("2 processes", lambda: ProcessRunner(2)),
                        ("2 dask workers", lambda: DaskRunner(n_workers=2))]:
        with make() as runner:
            problem = WeightedPeelProblem(DesignSpace(), runner=runner)
            alg, wall = _run(problem, make_algorithm("paper_ga", problem), 7, 3)
            results[label] = (alg.pop.get("X"), alg.pop.get("F"))
            print(f"{label:>15}: {alg.evaluator.n_eval} evaluations, {wall:.1f} s", flush=True)
    X0, F0 = results["serial"]
    for label, (X, F) in results.items():
        print(f"{label:>15}: X identical {np.array_equal(X, X0)}, F identical "
              f"{np.array_equal(F, F0)}")


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--part", default="all",
                    choices=("all", "paper_ga", "nsga2", "each", "runners"))
    ap.add_argument("--generations", type=int, default=60)
    ap.add_argument("--nsga-generations", type=int, default=15)
    args = ap.parse_args()
    parts = dict(paper_ga=part_paper_ga, nsga2=part_nsga2, each=part_each,
                 runners=part_runners)
    for name, fn in parts.items():
        if args.part in ("all", name):
            print(f"\n=== {name} ===", flush=True)
            fn(args)


if __name__ == "__main__":
    main()
