"""Path sensitivities of one peel against central finite differences of full peels.

Designs (51 nodes per curve, the 50-element design mesh): the reference strip (H 25, W 150);
five benchmark shapes sampled on that mesh; the committed 4.2 optimum
(studies/results/paper_4_2/best_design.csv); three random A.1 designs (seeded). For each, the
gradient of ``simulate(setup, sensitivities=True)`` at the gradient accuracy (default 1e-3,
the default peel) is checked in random directions ``v_i = d_i z_i`` (``z`` standard normal,
so steps are relative to each variable) against ``(f(d + h v) - f(d - h v)) / 2h`` of peels
at accuracy 1e-7, for ``h`` = 1e-2 .. 1e-5.  Relative error ``|g.v - fd| / |fd|``; per design
and output the worst over the directions of the error at the best step (in brackets: the
error relative to ``sum_i |g_i v_i|``, which cancellation in ``g.v`` does not inflate).  A
second table differentiates the located values instead (the final fold and the maxima
located to round-off by the sensitivity code, ``info["located"]``; peels at the gradient
accuracy): those converge where differences of peels are limited by the peel's noise.  Then
the cost of value + gradient against the peel alone (best of repeats; pin to one core with
taskset).  The output of a full run is benchmarks/results/gradient_check.txt.

With ``--graded`` every design also has a graded Young's modulus E(S) / E (docs/model.md §8:
``1 + 0.35 sin(2 pi S / L + 0.7 k)`` for the k-th design, within the graded_stiffness study's
bounds 0.6 .. 1.55) and the directions span (H, W, E):
benchmarks/results/gradient_check_graded.txt. With ``--angle A`` every peel is at the peeling
direction A degrees with stiction (docs/model.md §9): benchmarks/results/gradient_check_A.txt.

    taskset -c 0 python benchmarks/gradient_check.py [--directions 5] [--quick] [--graded]
        [--angle A]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

from peelshape import PeelSetup, Strip, simulate
from peelshape.geometry import DesignSpace, benchmark_shape
from peelshape.operators.kernels import sample_designs
from peelshape.simulate import build_model, contact_energy, contact_energy_design_gradient
from peelshape.solve.driver import run_peel
from peelshape.solve.sensitivity import PathContext, path_sensitivities

ROOT = Path(__file__).resolve().parents[1]
OUTPUTS = ("external_work", "max_internal_energy", "contact_energy", "u_detach",
           "max_peel_force")
STEPS = (1e-2, 1e-3, 1e-4, 1e-5)
#: Steps of the differences of the located values (smooth to round-off: smaller steps, below
#: the switch between two humps of nearly equal height, e.g. benchmark II/III at 90 degrees
#: with stiction, whose two maxima of Pi_int are 3.4e-8 apart, and below the changes of the
#: snap sequence, e.g. A.1 random 1 at 120 degrees, whose two partial snaps within 0.03 of
#: the final fold come and go under perturbations of 1e-7 but not of 1e-8).
LOCATED_STEPS = STEPS + (1e-6, 1e-7, 1e-8)
#: Outputs also checked against differences of their located values (the final fold and the
#: maxima located to round-off by the sensitivity code, peels at the gradient accuracy).
LOCATED = ("external_work", "max_internal_energy", "u_detach", "max_peel_force")
N_DESIGN = 51
BENCHMARK = (("I", "I"), ("II", "III"), ("III", "V"), ("IV", "II"), ("V", "IV"))


def designs(seed=0, graded=False):
    """``{name: d}``, ``d = (H_1..H_51, W_1..W_51[, E_1..E_51])``."""
    out = {"reference": np.concatenate([np.full(N_DESIGN, 25.0), np.full(N_DESIGN, 150.0)])}
    for h, w in BENCHMARK:
        _, H, W, _ = benchmark_shape(h, w, n_el_design=N_DESIGN - 1)
        out[f"benchmark {h}/{w}"] = np.concatenate([H, W])
    best = np.genfromtxt(ROOT / "studies/results/paper_4_2/best_design.csv", delimiter=",",
                         names=True)
    out["4.2 optimum"] = np.concatenate([best["H"], best["W"]])
    X = sample_designs(DesignSpace(), 3, np.random.default_rng(seed)).X
    for i, x in enumerate(X):
        out[f"A.1 random {i}"] = np.asarray(x, float)
    if graded:
        S = np.linspace(0.0, 1.0, N_DESIGN)
        for k, name in enumerate(out):
            out[name] = np.concatenate([out[name], 1 + 0.35 * np.sin(2 * np.pi * S + 0.7 * k)])
    return out


def curves(d):
    """``(H, W, E or None)`` of a design vector."""
    n = N_DESIGN
    return d[:n], d[n:2 * n], (d[2 * n:] if d.size == 3 * n else None)


#: ``--angle``: the peels' solver / adhesion options (empty: the vertical frictionless peel).
PEEL_OPTIONS = {}


def setup_of(d, accuracy):
    H, W, E = curves(d)
    return PeelSetup(Strip(tuple(H), tuple(W), 200.0, None if E is None else tuple(E))
                     ).with_options(accuracy=accuracy, **PEEL_OPTIONS)


def structure(info):
    """What a peel's located values are made of: the number of refined folds and, per
    maximum, the kind and lift of the located one (the largest candidate)."""
    out = {"folds": [f.u for f in info["folds"]]}
    for k in ("max_internal_energy", "max_peel_force"):
        value, kind, lift = info[f"{k}_candidates"][0]
        out[k] = (kind, lift)
    return out


def crosses(base, plus, minus, output):
    """Whether the peels at ``d +- h v`` lie on another piece of the path than the design's
    (their difference is then no derivative): a snap more or less (another sheet of the path,
    e.g. a partial snap that a step passes over), or, for a maximum, another kind or another
    hump (the located maximiser moves on one side only; two humps of nearly equal height)."""
    def jumps(u0, up, um, noise):
        # a smooth shift is antisymmetric to first order; a switch moves one side (or both
        # alike) by the distance between the pieces
        return abs(up + um - 2.0 * u0) > max(0.25 * abs(up - um), noise * max(abs(u0), 1.0))

    if output == "contact_energy":
        return False
    f0, fp, fm = base["folds"], plus["folds"], minus["folds"]
    if len(fp) != len(f0) or len(fm) != len(f0):
        return True
    # the folds located to round-off: each must move smoothly (benchmark II/III at 30 degrees
    # with stiction has three folds within 4e-3 in u; perturbed by 1e-6 its second partial snap
    # is at 19.40191 instead of 19.40284, and on one side that is where it detaches)
    if any(jumps(a, b, c, 1e-7) for a, b, c in zip(f0, fp, fm)):
        return True
    if output in ("max_internal_energy", "max_peel_force"):
        (k0, u0), (kp, up), (km, um) = base[output], plus[output], minus[output]
        if kp != k0 or km != k0:
            return True
        # a hump switch moves the maximiser by the humps' spacing (0.03-0.3 L0 in u); a flat
        # maximum's location is known to ~1e-6 only (its value to round-off)
        return jumps(u0, up, um, 1e-4)
    return False


def check(d, n_dir, rng, grad_accuracy=1e-3, fd_accuracy=1e-7, steps=STEPS,
          located_steps=LOCATED_STEPS):
    # a step whose +- peels do not both detach (e.g. the step budget at a tight accuracy) gives
    # no difference: it is left out and said; a step whose +- peels cross a change of the
    # path's pieces (``crosses``) is left out and counted
    """Directional checks of one design.

    Returns
    -------
    (result, rows, located, crossed) : the PeelResult with sensitivities; per output a list
        over the directions of ``(g.v, {h: fd}, sum_i |g_i v_i|)`` for the differences of peels
        and of the located values; per output the number of (direction, step) pairs left out
        because they cross a change of the path's pieces.
    """
    s = setup_of(d, grad_accuracy)
    res = simulate(s, sensitivities=True)
    if not res.detached:
        raise RuntimeError(f"design does not detach: {res.reason}")
    object.__setattr__(res, "info", path_info(s))
    base = structure(res.info)
    rows = {k: [] for k in OUTPUTS}
    located = {k: [] for k in LOCATED}
    crossed = {k: 0 for k in OUTPUTS}
    for _ in range(n_dir):
        v = d * rng.standard_normal(d.size)
        fds = {k: {} for k in OUTPUTS}
        fdl = {k: {} for k in LOCATED}
        for h in sorted(set(steps) | set(located_steps), reverse=True):
            try:
                ip = path_info(setup_of(d + h * v, grad_accuracy))
                im = path_info(setup_of(d - h * v, grad_accuracy))
            except (RuntimeError, NotImplementedError) as e:
                print(f"    (located values at h = {h:g}: {e})")
                ip = im = None
            cross = {k: ip is not None and crosses(base, structure(ip), structure(im), k)
                     for k in OUTPUTS}
            for k in OUTPUTS:
                crossed[k] += cross[k]
            if h in steps:
                rp = simulate(setup_of(d + h * v, fd_accuracy))
                rm = simulate(setup_of(d - h * v, fd_accuracy))
                if not (rp.detached and rm.detached):
                    print(f"    (FD peels at h = {h:g}, accuracy {fd_accuracy:g}: "
                          f"{rp.reason if not rp.detached else rm.reason}; step left out)")
                else:
                    for k in OUTPUTS:
                        if not cross[k]:
                            fds[k][h] = (getattr(rp, k) - getattr(rm, k)) / (2 * h)
            if ip is not None and h in located_steps:
                for k in LOCATED:
                    if not cross[k]:
                        fdl[k][h] = (ip["located"][k] - im["located"][k]) / (2 * h)
        for k in OUTPUTS:
            g = res.sensitivities[k]
            rows[k].append((float(g @ v), fds[k], float(np.abs(g * v).sum())))
        for k in LOCATED:
            g = res.sensitivities[k]
            located[k].append((float(g @ v), fdl[k], float(np.abs(g * v).sum())))
    return res, rows, located, crossed


def path_info(setup):
    """The path sensitivities' report (refined folds, the located maxima)."""
    model = build_model(setup)
    Pc = contact_energy(setup, model)
    rec = run_peel(model, setup.solver, Pc, keep_states=True)
    ctx = PathContext.of(model, setup.strip.height, setup.strip.width, E=setup.strip.modulus)
    return path_sensitivities(ctx, rec, contact_energy_design_gradient(setup, model),
                              setup.solver.detach_fraction, Pc)[1]


def best_errors(rows):
    """Per direction: ``(best step, relative error there, error at every step, error there
    relative to the scale sum_i |g_i v_i|)`` (the second measure is not inflated by
    cancellation in the directional derivative)."""
    out = []
    for g, fds, scale in rows:
        errs = {h: abs(g - fd) / max(abs(fd), 1e-300) for h, fd in fds.items()}
        if not errs:                    # no step where both peels detached
            out.append((float("nan"), float("nan"), {}, float("nan")))
            continue
        h = min(errs, key=errs.get)
        out.append((h, errs[h], errs, abs(g - fds[h]) / max(scale, 1e-300)))
    return out


def summarise(be):
    """``(worst error, worst scaled error, sweep of the worst direction, steps chosen)`` over
    the directions with at least one step (the others: every step crossed a change of the
    path's pieces or failed, shown as ``-`` in the steps chosen)."""
    ok = [e for e in be if e[2]]
    if not ok:
        return float("nan"), float("nan"), "no step", ",".join("-" for _ in be)
    i = int(np.argmax([e[1] for e in ok]))
    sweep = "  ".join(f"{h:g}:{e:.1e}" for h, e in ok[i][2].items())
    hs = ",".join(f"{e[0]:g}" if e[2] else "-" for e in be)
    return ok[i][1], max(e[3] for e in ok), sweep, hs


def cost(d, repeat=7):
    """``(peel alone, value + gradient)`` in seconds, best of ``repeat``."""
    s = setup_of(d, 1e-3)
    simulate(s, sensitivities=True)
    t_peel, t_grad = np.inf, np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        simulate(s)
        t_peel = min(t_peel, time.perf_counter() - t)
        t = time.perf_counter()
        simulate(s, sensitivities=True)
        t_grad = min(t_grad, time.perf_counter() - t)
    return t_peel, t_grad


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--directions", type=int, default=5)
    ap.add_argument("--grad-accuracy", type=float, default=1e-3)
    ap.add_argument("--fd-accuracy", type=float, default=1e-7,
                    help="accuracy of the peels differenced (default 1e-7)")
    ap.add_argument("--quick", action="store_true", help="reference strip and one random design")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--only", nargs="*", help="design names to check (default: all)")
    ap.add_argument("--graded", action="store_true",
                    help="a graded modulus E(S) on every design, directions in (H, W, E)")
    ap.add_argument("--angle", type=float, default=None,
                    help="peel at this direction (degrees) with stiction")
    args = ap.parse_args(argv)
    if args.angle is not None:
        PEEL_OPTIONS.update(peel_angle=args.angle, tangential="stiction")
    ds = designs(args.seed, args.graded)
    if args.quick:
        ds = {k: ds[k] for k in ("reference", "A.1 random 0")}
    if args.only:
        ds = {k: ds[k] for k in args.only}
    rng = np.random.default_rng(args.seed + 1)
    print(f"gradient at accuracy {args.grad_accuracy:g}, central FD of peels at accuracy "
          f"{args.fd_accuracy:g}, "
          f"steps h = {', '.join(f'{h:g}' for h in STEPS)} (relative to each variable; "
          "located values also at "
          f"{', '.join(f'{h:g}' for h in LOCATED_STEPS if h not in STEPS)}), "
          f"{args.directions} random directions per design"
          + (", graded modulus E(S) (directions in H, W, E)" if args.graded else "")
          + (f", peeled at {args.angle:g} degrees with stiction" if args.angle else ""))
    print("per design and output: worst over the directions of the relative error at the best "
          "step [the steps chosen]; then the error at each step for the worst direction\n")
    worst_all, worst_loc = {}, {}
    for name, d in ds.items():
        t = time.perf_counter()
        res, rows, located, crossed = check(d, args.directions, rng, args.grad_accuracy,
                                            args.fd_accuracy)
        cands = res.info["max_internal_energy_candidates"]
        gap = (f", next local max of Pi_int {(cands[0][0] - cands[1][0]) / cands[0][0]:.1e} "
               f"lower" if len(cands) > 1 else "")
        info = (f"u_inf {res.u_detach:.4f}, {res.n_snaps} snaps, Pi_int^max {res.info['max_internal_energy']}"
                f"{gap}; {time.perf_counter() - t:.0f} s")
        print(f"{name}  ({info})")
        n_pairs = args.directions * len(set(STEPS) | set(LOCATED_STEPS))
        for k in OUTPUTS:
            be = best_errors(rows[k])
            worst, scaled, sweep, hs = summarise(be)
            worst_all[(name, k)] = (worst, scaled)
            print(f"  {k:20s} worst {worst:8.2e} (scaled {scaled:8.2e})  [{hs}]   sweep {sweep}"
                  + (f"   ({crossed[k]} of {n_pairs} direction-steps cross a change of the "
                     f"path's pieces: left out)" if crossed[k] else ""))
        for k in LOCATED:
            be = best_errors(located[k])
            worst, scaled, sweep, _ = summarise(be)
            worst_loc[(name, k)] = (worst, scaled)
            print(f"  {k + ' (located)':30s} worst {worst:8.2e} (scaled {scaled:8.2e})   "
                  f"sweep {sweep}")
    print("\nsummary: worst relative error per design at the best FD step, relative to |fd| "
          "(and to sum_i |g_i v_i|)")
    short = {"external_work": "Pi_ext", "max_internal_energy": "Pi_int^max",
             "contact_energy": "Pi_c", "u_detach": "u_inf", "max_peel_force": "P_max"}
    print(f"  {'design':22s} " + "  ".join(f"{short[k]:>19s}" for k in OUTPUTS))
    for name in ds:
        print(f"  {name:22s} " + "  ".join(
            f"{worst_all[(name, k)][0]:8.1e} ({worst_all[(name, k)][1]:7.1e})" for k in OUTPUTS))
    print("\nagainst differences of the located values (final fold and maxima located to "
          "round-off, peels at the gradient accuracy): worst relative error per design")
    print(f"  {'design':22s} " + "  ".join(f"{short[k]:>19s}" for k in LOCATED))
    for name in ds:
        print(f"  {name:22s} " + "  ".join(
            f"{worst_loc[(name, k)][0]:8.1e} ({worst_loc[(name, k)][1]:7.1e})" for k in LOCATED))
    tp, tg = cost(next(iter(ds.values())))
    print(f"\ncost ({next(iter(ds))}, default accuracy): peel {tp * 1e3:.1f} ms, value + gradient "
          f"{tg * 1e3:.1f} ms, ratio {tg / tp:.2f}")


if __name__ == "__main__":
    main()
