# Algorithm comparison at an equal evaluation budget: PaperGA, pymoo GA / DE / PSO (with the
# design repair) and CMA-ES (peelshape.algorithms.cmaes, problem in repair mode), c_p = c_c = 1,
# Table 11 design space, three seeds each; best Psi within the first 6000 evaluations.
kind: comparison
description: >
  PaperGA, GA, DE, PSO and CMA-ES at an equal budget of 6000 peels (c_p = c_c = 1), three seeds.
seeds: [0, 1, 2]
max_evaluations: 6000
problem: {c_p: 1.0, c_c: 1.0}
algorithms:
  - {name: paper_ga}
  - {name: ga}
  - {name: de}
  - {name: pso}
  - {name: cmaes}
