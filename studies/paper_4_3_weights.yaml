# Paper Sect. 4.3 (docs/validation.md §2): the nine weightings (c_p, c_c) in {0.1, 1, 10}^2, each a PaperGA run
# with Table 11 parameters and 400 generations; one sub-folder per member.
kind: family
description: >
  Paper Sect. 4.3: nine weightings of the cost, PaperGA (Table 11), 400 generations each.
seed: 0
generations: 400
problem:
  n_el_opt: 50
algorithm:
  name: paper_ga
members:
  - {name: cp0.1_cc0.1, problem: {c_p: 0.1, c_c: 0.1}}
  - {name: cp0.1_cc1,   problem: {c_p: 0.1, c_c: 1.0}}
  - {name: cp0.1_cc10,  problem: {c_p: 0.1, c_c: 10.0}}
  - {name: cp1_cc0.1,   problem: {c_p: 1.0, c_c: 0.1}}
  - {name: cp1_cc1,     problem: {c_p: 1.0, c_c: 1.0}}
  - {name: cp1_cc10,    problem: {c_p: 1.0, c_c: 10.0}}
  - {name: cp10_cc0.1,  problem: {c_p: 10.0, c_c: 0.1}}
  - {name: cp10_cc1,    problem: {c_p: 10.0, c_c: 1.0}}
  - {name: cp10_cc10,   problem: {c_p: 10.0, c_c: 10.0}}
