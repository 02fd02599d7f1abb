# The Sect. 4.2 problem on three design meshes (102, 202, 402 variables; n_el_h = 4 n_el_opt),
# SLSQP with exact gradients from the same two starts on each: the uniform strip 20 x 150 and the
# committed 4.2 GA optimum (interpolated onto the finer meshes, then repaired).
kind: family
description: >
  Sect. 4.2 (c_p = c_c = 1) at n_el_opt = 50, 100, 200 by SLSQP from a uniform strip and from
  the 4.2 GA optimum, 200 evaluations per start.
seed: 0
generations: 210
problem: {c_p: 1.0, c_c: 1.0}
algorithm:
  name: slsqp
  options:
    starts: [{uniform: [20, 150]}, studies/results/paper_4_2/best_design.csv]
    max_evaluations: 200
members:
  - {name: n_el_opt_50,  problem: {n_el_opt: 50}}
  - {name: n_el_opt_100, problem: {n_el_opt: 100}}
  - {name: n_el_opt_200, problem: {n_el_opt: 200}}
