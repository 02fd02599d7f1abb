# Paper Sect. 4.2.2 (docs/validation.md §2): as 4.2 on a finer optimisation mesh, n_el_opt = 100 (n_el_h = 400),
# 1600 generations. Paper: Psi = 1.946, a visibly different shape.
kind: optimize
description: >
  Paper Sect. 4.2.2: PaperGA (Table 11) for c_p = c_c = 1 with n_el_opt = 100, 1600 generations.
seed: 0
generations: 1600
problem:
  c_p: 1.0
  c_c: 1.0
  n_el_opt: 100
  n_el_h: 400
algorithm:
  name: paper_ga
output:
  compare_benchmark: [V, I]
