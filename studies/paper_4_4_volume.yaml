# Paper Sect. 4.4 (docs/validation.md §2): V_max / 6e5 = 2/3, 1, 3/2 with c_p = c_c = 1, PaperGA (Table 11),
# 400 generations each. Paper Psi: 2.106, 1.948, 1.828.
kind: family
description: >
  Paper Sect. 4.4: three volume bounds, c_p = c_c = 1, PaperGA (Table 11), 400 generations each.
seed: 0
generations: 400
problem: {c_p: 1.0, c_c: 1.0}
algorithm: {name: paper_ga}
members:
  - {name: V_2_3, problem: {V_max: 4e5 nm^3}}
  - {name: V_1,   problem: {V_max: 6e5 nm^3}}
  - {name: V_3_2, problem: {V_max: 9e5 nm^3}}
