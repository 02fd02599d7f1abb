# Gradient polish of the committed Sect. 4.2 GA optimum (docs/model.md §7): nlopt SLSQP with the
# exact design gradients, the curvature as linear pairs and the volume as constraints.
kind: optimize
description: >
  The committed PaperGA optimum of Sect. 4.2 (c_p = c_c = 1, Table 11) polished by SLSQP with
  exact gradients, at most 250 value-and-gradient evaluations.
seed: 0
generations: 260                 # an upper bound: the run ends with its nlopt run
problem: {c_p: 1.0, c_c: 1.0, n_el_opt: 50, n_el_h: 200}
algorithm:
  name: slsqp
  options:
    starts: [studies/results/paper_4_2/best_design.csv]
    max_evaluations: 250
output:
  compare_benchmark: [V, I]
