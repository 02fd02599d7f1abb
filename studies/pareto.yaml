# The multi-objective study the paper leaves as future work: the three energies of docs/model.md §4,
# F = (-bar Pi_ext, bar Pi_int, -bar Pi_c), under the same constraints (Table 11), with NSGA-II
# and NSGA-III (the paper's crossover and mutation); about the evaluations of one 4.2 run each
# (100 + 240 x 100). The nine weighted optima of the 4.3 family are placed against the fronts.
kind: pareto
description: >
  Pareto fronts of the three energies (NSGA-II, NSGA-III) and where the nine weighted optima of
  Sect. 4.3 fall against them.
seed: 0
generations: 240
weighted_results: results/paper_4_3_weights   # relative to this file's folder
algorithms:
  - {name: nsga2, options: {pop_size: 100}}
  - {name: nsga3, options: {n_partitions: 12, pop_size: 100}}
