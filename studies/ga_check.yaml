# Paper eq. (22) (docs/model.md §5 "GA check"): the paper's GA on Psi(x) = (1 - cos(2x)/2)(x^2 + 1),
# x in [-15, 15], minimum Psi(0) = 0.5; relative error of the best cost below 1e-6 after ten
# generations for about 95 % of seeds. Twenty seeds.
kind: check
description: The GA check of the paper's eq. (22), PaperGA with Table 11 parameters.
seeds: [0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 12, 13, 14, 15, 16, 17, 18, 19]
generations: 10
check_tolerance: 1.0e-6
algorithm:
  name: paper_ga
  options: {n_total: 100, n_child: 20, n_new: 36, n_mut: 4}
