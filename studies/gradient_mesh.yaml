# The Sect. 4.2 problem on three design meshes (102, 202, 402 variables; n_el_h = 4 n_el_opt),
# peelshape's SQP with exact gradients in the bound formulation (bound_humps: Pi_int^max of an
# optimum is a plateau of nearly equal humps, a kink that one gradient does not describe;
# t >= each of the 10 highest humps instead). Every member starts from the uniform strip 20 x 150 and from
# the committed 4.2 GA optimum; the finer two also from the optimum of the next coarser member
# (mesh continuation: carried over by a cubic spline, then repaired). 402 variables take
# longer: 500 evaluations per start there. The SQP's own cost stays a fraction of a peel on
# every mesh (benchmarks/optimiser_overhead.py); nlopt's SLSQP cost 10x the physics at 402.
kind: family
description: >
  Sect. 4.2 (c_p = c_c = 1) at n_el_opt = 50, 100, 200 by SQP from a uniform strip, from the
  4.2 GA optimum and (finer meshes) from the coarser member's optimum, 200 evaluations per start
  (500 at n_el_opt = 200), SQP in the bound formulation.
seed: 0
generations: 510
problem: {c_p: 1.0, c_c: 1.0}
algorithm:
  name: sqp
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
                                  {member: n_el_opt_100}], max_evaluations: 500}}
