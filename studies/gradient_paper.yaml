# Every optimisation problem of the paper's Sect. 4 (docs/validation.md §2) by peelshape's SQP
# with exact gradients in the bound formulation of Pi_int^max (docs/model.md §7; the peel
# accuracy tightened as it converges, 1e-3 -> 1e-4 -> 1e-5), one member each: the
# nine 4.3 weightings, the 4.4 volumes 4e5 and 9e5, the 4.5 contact lengths 0.25 L and 0.75 L,
# and 4.2.2 (n_el_opt = 100). Two starts per member: our committed PaperGA optimum of the same
# problem and the uniform strip 20 x 150.
kind: family
description: >
  The 14 optimisation problems of the paper's Sect. 4, SQP (bound formulation of Pi_int^max)
  from our GA's optimum and from a uniform strip, 200 evaluations per start.
seed: 0
generations: 210
problem: {c_p: 1.0, c_c: 1.0, n_el_opt: 50}
algorithm:
  name: sqp
  options: {max_evaluations: 200, bound_humps: 10}
members:
  - {name: cp0.1_cc0.1, problem: {c_p: 0.1, c_c: 0.1},
     algorithm_options: {starts: [studies/results/paper_4_3_weights/cp0.1_cc0.1/best_design.csv, {uniform: [20, 150]}]}}
  - {name: cp0.1_cc1, problem: {c_p: 0.1, c_c: 1.0},
     algorithm_options: {starts: [studies/results/paper_4_3_weights/cp0.1_cc1/best_design.csv, {uniform: [20, 150]}]}}
  - {name: cp0.1_cc10, problem: {c_p: 0.1, c_c: 10.0},
     algorithm_options: {starts: [studies/results/paper_4_3_weights/cp0.1_cc10/best_design.csv, {uniform: [20, 150]}]}}
  - {name: cp1_cc0.1, problem: {c_p: 1.0, c_c: 0.1},
     algorithm_options: {starts: [studies/results/paper_4_3_weights/cp1_cc0.1/best_design.csv, {uniform: [20, 150]}]}}
  - {name: cp1_cc1, problem: {c_p: 1.0, c_c: 1.0},
     algorithm_options: {starts: [studies/results/paper_4_3_weights/cp1_cc1/best_design.csv, {uniform: [20, 150]}]}}
  - {name: cp1_cc10, problem: {c_p: 1.0, c_c: 10.0},
     algorithm_options: {starts: [studies/results/paper_4_3_weights/cp1_cc10/best_design.csv, {uniform: [20, 150]}]}}
  - {name: cp10_cc0.1, problem: {c_p: 10.0, c_c: 0.1},
     algorithm_options: {starts: [studies/results/paper_4_3_weights/cp10_cc0.1/best_design.csv, {uniform: [20, 150]}]}}
  - {name: cp10_cc1, problem: {c_p: 10.0, c_c: 1.0},
     algorithm_options: {starts: [studies/results/paper_4_3_weights/cp10_cc1/best_design.csv, {uniform: [20, 150]}]}}
  - {name: cp10_cc10, problem: {c_p: 10.0, c_c: 10.0},
     algorithm_options: {starts: [studies/results/paper_4_3_weights/cp10_cc10/best_design.csv, {uniform: [20, 150]}]}}
  - {name: V_4e5, problem: {V_max: 4e5 nm^3},
     algorithm_options: {starts: [studies/results/paper_4_4_volume/V_2_3/best_design.csv, {uniform: [20, 150]}]}}
  - {name: V_9e5, problem: {V_max: 9e5 nm^3},
     algorithm_options: {starts: [studies/results/paper_4_4_volume/V_3_2/best_design.csv, {uniform: [20, 150]}]}}
  - {name: Lc_0.25, problem: {contact_length: 50 nm},
     algorithm_options: {starts: [studies/results/paper_4_5_contact/Lc_0.25/best_design.csv, {uniform: [20, 150]}]}}
  - {name: Lc_0.75, problem: {contact_length: 150 nm},
     algorithm_options: {starts: [studies/results/paper_4_5_contact/Lc_0.75/best_design.csv, {uniform: [20, 150]}]}}
  - {name: n_el_opt_100, problem: {n_el_opt: 100},
     algorithm_options: {starts: [studies/results/paper_4_2_2/best_design.csv, {uniform: [20, 150]}]}}
