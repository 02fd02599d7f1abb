# The README's first command: a small study that finishes in about a minute on 2 cores.
# The paper's GA (Sect. 3, Appendix A; Table 11 population and operators) for c_p = c_c = 1 on a
# coarse optimisation mesh (n_el_opt = 20) with a FE mesh of 160 elements (1.25 L0: its best
# design's Psi moves by 0.01 % on the refined check's 320 elements; 80 elements moved it by
# 0.5 %, the check's limit), default peel accuracy; the best benchmark shape (H^(V), W^(I)) is
# peeled too, for comparison.
kind: optimize
description: >
  A one-minute taste of Sect. 4.2: PaperGA (Table 11 population) for c_p = c_c = 1 on a
  20-element optimisation mesh; the best design against the best benchmark shape (H^(V), W^(I)).
seed: 0
generations: 30
problem:
  c_p: 1.0
  c_c: 1.0
  n_el_opt: 20
  n_el_h: 160
algorithm:
  name: paper_ga
output:
  compare_benchmark: [V, I]
