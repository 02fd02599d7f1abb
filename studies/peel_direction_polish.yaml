# The peel_direction optima polished by peelshape's SQP with exact gradients (stiction,
# docs/model.md §9) in the bound formulation of Pi_int^max (10 humps):
# at 30, 60 and 90 degrees from the PaperGA optimum of that direction (100 generations) and from
# the polished Sect. 4.2 optimum (designed for the vertical frictionless peel). Accuracy 1e-5:
# at the default 1e-3 the maxima of shallow peels are sampled too coarsely for their gradients;
# one tighter level (1e-6) as the SQP converges.
kind: family
description: >
  SQP polish (bound formulation) of the peeling-direction optima (stiction) at 30, 60 and 90 degrees from the
  GA optimum of each direction and from the polished 4.2 optimum, 100 evaluations per start.
seed: 0
generations: 110
problem: {c_p: 1.0, c_c: 1.0, n_el_opt: 50, n_el_h: 200,
          solver: {tangential: stiction, accuracy: 1.0e-5}}
algorithm:
  name: sqp
  options: {max_evaluations: 100, bound_humps: 10, accuracy_levels: 1}
members:
  - {name: theta_30, problem: {solver: {tangential: stiction, accuracy: 1.0e-5, peel_angle: 30}},
     algorithm_options: {starts: [studies/results/peel_direction/theta_30/best_design.csv,
                                  studies/results/gradient_polish_4_2/best_design.csv]}}
  - {name: theta_60, problem: {solver: {tangential: stiction, accuracy: 1.0e-5, peel_angle: 60}},
     algorithm_options: {starts: [studies/results/peel_direction/theta_60/best_design.csv,
                                  studies/results/gradient_polish_4_2/best_design.csv]}}
  - {name: theta_90, problem: {solver: {tangential: stiction, accuracy: 1.0e-5, peel_angle: 90}},
     algorithm_options: {starts: [studies/results/peel_direction/theta_90/best_design.csv,
                                  studies/results/gradient_polish_4_2/best_design.csv]}}
