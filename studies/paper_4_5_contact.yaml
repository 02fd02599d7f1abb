# Paper Sect. 4.5 (docs/validation.md §2): L_c / L = 0.25, 0.5, 0.75 with c_p = c_c = 1, PaperGA (Table 11),
# 400 generations each; normalised by the reference strip with L_c = 0.5 L in every member
# (docs/model.md §4). Paper Psi: 2.884, 1.948, 1.575 (Psi improves with L_c).
kind: family
description: >
  Paper Sect. 4.5: three adhesive lengths, c_p = c_c = 1, PaperGA (Table 11), 400 generations each.
seed: 0
generations: 400
problem: {c_p: 1.0, c_c: 1.0}
algorithm: {name: paper_ga}
members:
  - {name: Lc_0.25, problem: {contact_length: 50 nm}}
  - {name: Lc_0.5,  problem: {contact_length: 100 nm}}
  - {name: Lc_0.75, problem: {contact_length: 150 nm}}
