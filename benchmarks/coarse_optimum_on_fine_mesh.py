"""Is the 4.2.2 result (n_el_opt = 100) limited by the search or by the design space?

Carries the committed 4.2 best design (n_el_opt = 50) to the 4.2.2 design mesh (n_el_opt = 100,
n_el_h = 400) and peels it there with the 4.2.2 problem (c_p = c_c = 1, Table 11 settings):

- ``linear``: the nodal values interpolated linearly. The kinks at the old nodes double the
  second differences on the finer mesh, so a curvature constraint may fail;
- ``cubic``: a cubic spline through the nodal values, clipped to the box [H_min, H_max] x
  [W_min, W_max] (the spline overshoots W_max = 300 next to the width peak).

Prints each variant's Psi (1e6 when infeasible: not peeled), its largest constraint value and
the committed 4.2.2 best Psi next to them. The reference strip and at most two designs are
peeled on the n_el_h = 400 mesh: a few seconds.

    python benchmarks/coarse_optimum_on_fine_mesh.py
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from peelshape.geometry import DesignSpace
from peelshape.problems import WeightedPeelProblem

RESULTS = Path(__file__).resolve().parent.parent / "studies" / "results"


def main():
    coarse = np.genfromtxt(RESULTS / "paper_4_2" / "best_design.csv", delimiter=",", names=True)
    fine = json.loads((RESULTS / "paper_4_2_2" / "summary.json").read_text())
    space = DesignSpace(n_el_opt=100)
    S = np.linspace(0.0, space.length, space.n_el_opt + 1)
    problem = WeightedPeelProblem(space, c_p=1.0, c_c=1.0, n_el_h=400)
    variants = {
        "linear": (np.interp(S, coarse["S"], coarse["H"]), np.interp(S, coarse["S"], coarse["W"])),
        "cubic": (np.clip(CubicSpline(coarse["S"], coarse["H"])(S), space.H_min, space.H_max),
                  np.clip(CubicSpline(coarse["S"], coarse["W"])(S), space.W_min, space.W_max)),
    }
    coarse_psi = json.loads((RESULTS / "paper_4_2" / "summary.json").read_text())["best_psi"]
    print(f"4.2 best design (n_el_opt = 50): Psi {coarse_psi:.5f}")
    print(f"4.2.2 GA best (n_el_opt = 100):  Psi {fine['best_psi']:.5f}")
    for name, (H, W) in variants.items():
        out = problem.evaluate(np.concatenate([H, W])[None, :], return_as_dictionary=True)
        G = out["G"][0]
        print(f"4.2 design on the fine mesh, {name:6s}: Psi {out['F'][0, 0]:.5f}, "
              f"max constraint {G.max():+.4f} ({int((G > 0).sum())} violated)")


if __name__ == "__main__":
    main()
