# Pareto fronts of the three energies (docs/model.md §4, §10) by exact gradients, against the
# committed NSGA-II and NSGA-III fronts of studies/pareto.yaml (24,100 peels each):
# - pareto_sqp: the objectives' extremes (Pi_ext and Pi_c bounded by the hypervolume's
#   reference point Pi_int^max <= 3), then one Pascoletti-Serafini sub-problem per reference
#   point on a grid of spacing 1/12 covering the normalised box (157 points), solved by the SQP
#   in the bound formulation of Pi_int^max, each warm-started from its neighbour's solution;
# - pareto_hybrid: NSGA-II as in studies/pareto.yaml (seed 0, population 100) for 40
#   generations, then 120 designs of its archive refined, each along its own direction.
# Both within half of NSGA-II's 24,100 peel-equivalents. The weighted optima of the GA (4.3)
# and of gradient_paper are placed against every front.
kind: pareto
description: >
  Pareto fronts of the three energies by exact gradients (Pascoletti-Serafini sub-problems
  along reference directions, and NSGA-II refined by them) against the NSGA-II and NSGA-III
  fronts of the pareto study, with the weighted optima of Sect. 4.3 placed against them.
seed: 0
generations: 30000              # an upper bound: the gradient methods end on their budgets
weighted_results: [results/paper_4_3_weights, results/gradient_paper]
compare_with: [results/pareto]
output: {refine_check: true}
algorithms:
  - {name: pareto_sqp, options: {starts: [{uniform: [20, 150]}], n_partitions: 12,
                                 max_evaluations: 6000, sub_evaluations: 30,
                                 extreme_evaluations: 120, nadir_cap: [0.0, 3.0, 0.0]}}
  - {name: pareto_hybrid, options: {explore: nsga2, explore_generations: 40,
                                    explore_options: {pop_size: 100}, n_refine: 120,
                                    max_evaluations: 4000, sub_evaluations: 30,
                                    nadir_cap: [0.0, 3.0, 0.0]}}
