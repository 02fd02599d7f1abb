# The Sect. 4.2 problem on three design meshes (102, 202, 402 variables; n_el_h = 4 n_el_opt),
# SLSQP with exact gradients in the bound formulation (bound_humps: Pi_int^max of an optimum is
# a plateau of nearly equal humps, a kink that one gradient does not describe; t >= each of
# the 10 highest humps instead). Every member starts from the uniform strip 20 x 150 and from
# the committed 4.2 GA optimum; the finer two also from the optimum of the next coarser member
# (mesh continuation: carried over by a cubic spline, then repaired). 402 variables take SLSQP
# longer: 500 evaluations per start there, and a start whose SLSQP ends early restarts from
# its best design with a fresh one.
kind: family
description: >
  Sect. 4.2 (c_p = c_c = 1) at n_el_opt = 50, 100, 200 by SLSQP from a uniform strip, from the
  4.2 GA optimum and (finer meshes) from the coarser member's optimum, 200 evaluations per start.
seed: 0
generations: 510
problem: {c_p: 1.0, c_c: 1.0}
algorithm:
  name: slsqp
  options:
    starts: [{uniform: [20, 150]}, studies/results/paper_4_2/best_design.csv]
    max_evaluations: 200
    bound_humps: 10
members:
  - {name: n_el_opt_50,  problem: {n_el_opt: 50}}
  - {name: n_el_opt_100, problem: {n_el_opt: 100},
     algorithm_options: {starts: [{uniform: [20, 150]}, studies/results/paper_4_2/best_design.csv,
                                  {member: n_el_opt_50}]}}
  - {name: n_el_opt_200, problem: {n_el_opt: 200},
     algorithm_options: {starts: [{uniform: [20, 150]}, studies/results/paper_4_2/best_design.csv,
                                  {member: n_el_opt_100}], max_evaluations: 500,
                         restarts: 5}}
