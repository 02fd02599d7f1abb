"""Per-call cost of the design gradients at a fixed state (fem.sensitivity), against one
assembly of the residual (and tangent) of the same model.

Reference strip (H 25, W 150) given by 51 design nodes, n_el 200, default adhesion; states
of its peel at u = 30 and 50 (snapshots) and the reference state.

    python benchmarks/sensitivity_cost.py
"""

from __future__ import annotations

import timeit

import numpy as np

from peelshape import PeelSetup, Strip, simulate
from peelshape.fem import fast
from peelshape.fem import sensitivity as sen
from peelshape.simulate import build_model

N_DESIGN = 51


def _us(f, number=2000):
    return min(timeit.repeat(f, number=number, repeat=7)) / number * 1e6


def main():
    H, W = np.full(N_DESIGN, 25.0), np.full(N_DESIGN, 150.0)
    setup = PeelSetup(Strip(tuple(H), tuple(W)), snapshot_u=(30.0, 50.0))
    model = build_model(setup)
    arrays, law = fast.model_arrays(model), fast.law_parameters(model)
    jac = sen.design_jacobian(model, H, W)
    states = {"reference": model.q_ref}
    for s in simulate(setup).snapshots:
        q = np.empty(model.ndof)
        q[0::3], q[1::3], q[2::3] = s.axis[:, 0], s.axis[:, 1], s.rotation
        states[f"u = {s.u:.0f}"] = q
    R = np.empty(model.ndof)
    ab = np.empty((model.ndof, fast.NROWS))
    work = fast.workspace(arrays)
    rng = np.random.default_rng(0)
    phi = rng.normal(size=model.ndof)
    phi[[0, 1]] = 0.0
    print(f"n_el {model.n_el}, {model.points.size} adhesion points, {N_DESIGN} design nodes; "
          "microseconds per call (best of 7)")
    for name, q in states.items():
        P = sen.prescribed_reaction(q, arrays, law)
        c = sen.prescribed_coupling(q, phi, arrays, law)
        sen.energy_design_gradient(q, arrays, law, jac)         # compile / load the cache
        sen.residual_design_gradient(q, phi, arrays, law, jac)
        rows = {
            "energy_design_gradient": lambda: sen.energy_design_gradient(q, arrays, law, jac),
            "  ... reaction given": lambda: sen.energy_design_gradient(q, arrays, law, jac,
                                                                       reaction=P),
            "residual_design_gradient": lambda: sen.residual_design_gradient(q, phi, arrays,
                                                                             law, jac),
            "  ... coupling given": lambda: sen.residual_design_gradient(q, phi, arrays, law,
                                                                         jac, coupling=c),
            "assemble (residual)": lambda: fast.assemble(q, arrays, law, False, R, ab, work),
            "assemble (residual + tangent)": lambda: fast.assemble(q, arrays, law, True, R, ab,
                                                                   work),
        }
        print(f"\n{name}")
        for label, f in rows.items():
            print(f"  {label:<32} {_us(f):7.1f}")


if __name__ == "__main__":
    main()
