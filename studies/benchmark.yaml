# Paper Sect. 4.1 (docs/model.md §3, docs/validation.md §1): the 25 benchmark shapes
# (H^(I..V), W^(I..V)), peeled once
# each on the default FE mesh (200 elements) at the default accuracy (1e-3: the load steps
# follow from it); energies normalised by the rectangular strip (H^(III), W^(III)), cost with
# c_p = c_c = 1.
kind: benchmark
description: >
  The 25 benchmark shapes of the paper's Sect. 4.1: energies, cost and P(u), against the five
  rows of the paper's Table 2 and its ranking (docs/validation.md §1).
problem:
  n_el_h: 200
