# Paper Sect. 4.2 (docs/validation.md §2): the GA of Sect. 3 / Appendix A with the parameters of Table 11 for
# c_p = c_c = 1, 400 generations. Paper: V/V_max 1.000, bar Pi_ext 1.569, bar Pi_int 0.746,
# bar Pi_c 1.772, Psi 1.948, against 2.604 for the best benchmark shape (H^(V), W^(I)).
kind: optimize
description: >
  Paper Sect. 4.2: PaperGA (Table 11) for c_p = c_c = 1, 400 generations; the best benchmark
  shape (H^(V), W^(I)) is peeled too, for Fig. 7b and the u_inf ratio.
seed: 0
generations: 400
problem:
  c_p: 1.0
  c_c: 1.0
  length: 200 nm
  contact_length: 100 nm       # L_c = 0.5 L
  n_el_opt: 50
  n_el_h: 200                  # 4 n_el_opt
  V_max: 6e5 nm^3
  H_min: 8 nm
  H_max: 40 nm
  W_min: 5 nm
  W_max: 300 nm
  H_curv_max: 0.0625           # 1/16 per L0
  W_curv_max: 0.4375           # 7/16 per L0
algorithm:
  name: paper_ga
  options: {n_total: 100, n_child: 20, n_new: 36, n_mut: 4, mu_abs: 0.05, mu_rel: 0.25, mu: 0.01}
output:
  compare_benchmark: [V, I]
