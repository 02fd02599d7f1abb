# Paper Sect. 4.1 (SPEC §3, §6, §7): the 25 benchmark shapes (H^(I..V), W^(I..V)), peeled once
# each on the default FE mesh (200 elements) and step (du_max 0.1); energies normalised by the
# rectangular strip (H^(III), W^(III)), cost with c_p = c_c = 1.
kind: benchmark
description: >
  The 25 benchmark shapes of the paper's Sect. 4.1 (SPEC §3): energies, cost and P(u), against
  the five rows of the paper's Table 2 quoted in SPEC §7 and its ranking.
problem:
  n_el_h: 200
  backend: numba
  solver:
    du_max: 0.1 nm
