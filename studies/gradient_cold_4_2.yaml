# Cold starts of the gradient method on the Sect. 4.2 problem (docs/model.md §7): three uniform
# strips and the 25 benchmark shapes (docs/model.md §3, volume 7.5e5), each moved onto the 4.2
# constraints (box, curvature, V_max = 6e5) by the repair, then SLSQP with exact gradients.
kind: optimize
description: >
  Sect. 4.2 problem (c_p = c_c = 1) from 28 cold starts (uniform strips H x W = 20 x 150,
  15 x 200, 30 x 100 and the 25 benchmark shapes), SLSQP, 60 evaluations each.
seed: 0
generations: 70
problem: {c_p: 1.0, c_c: 1.0, n_el_opt: 50, n_el_h: 200}
algorithm:
  name: slsqp
  options:
    starts:
      - {uniform: [20, 150]}
      - {uniform: [15, 200]}
      - {uniform: [30, 100]}
      - {benchmark: all}
    max_evaluations: 60
