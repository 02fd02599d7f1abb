# peelshape study, resolved: every default filled in, every quantity converted.
# Units (docs/model.md §1): lengths in L0 = 1 nm, areas L0^2, volumes L0^3, curvatures 1/L0,
# energies in E*L0^3, forces in E*L0^2, with E = 2 GPa; costs and weights dimensionless.
# source: studies/ga_check.yaml
kind: check
name: ga_check
description: The GA check of the paper's eq. (22), PaperGA with Table 11 parameters.
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
generations: 10
check_tolerance: 1.0e-06
algorithm:
  name: paper_ga
  options: {n_total: 100, n_child: 20, n_new: 36, n_mut: 4}
quick: {}
