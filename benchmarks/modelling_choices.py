"""What each modelling choice changes, measured on the 25 benchmark shapes.

Compared with docs/validation.md §1; the choices are those of docs/model.md §2 and §6.

For every variant (section law, contact forces, reference sections, end rotation,
detachment fraction) all 25 shapes are peeled and compared with the paper's published
values: the reference energies and the five Table 2 rows (docs/validation.md §1), the top-five
order, and how many shapes detach.  Prints a Markdown table (docs/modelling-choices.md quotes it).

    python benchmarks/modelling_choices.py [--workers 2] [--out DIR]
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor

from peelshape.simulate import simulate
from peelshape.studies.benchmark import FAMILIES, benchmark_setup, cost
from peelshape.studies.report import PAPER_BENCHMARK, PAPER_BENCHMARK_TOP5

PAPER_REF = dict(Pi_ext=297.267, Pi_int=127.587, Pi_c=229.950)   # docs/validation.md §1
PAPER_ROWS = PAPER_BENCHMARK          # (H, W): psi, ext, int, c  (docs/validation.md §1)
PAPER_TOP5 = PAPER_BENCHMARK_TOP5

VARIANTS = {
    "default (exact, potential, vertical, free, 5 %)": {},
    "thick law": dict(section_law="thick"),
    "no_moment": dict(contact_forces="no_moment"),
    "thick + no_moment": dict(section_law="thick", contact_forces="no_moment"),
    "lever_arm": dict(contact_forces="lever_arm"),
    "thick + lever_arm": dict(section_law="thick", contact_forces="lever_arm"),
    "normal reference sections": dict(reference_sections="normal"),
    "clamped end rotation": dict(end_rotation="clamped"),
    "detach at 1 %": dict(detach_fraction=0.01),
    "detach at 20 %": dict(detach_fraction=0.20),
}


def _peel(args):
    h, w, opts = args
    t = time.perf_counter()
    r = simulate(benchmark_setup(h, w, **opts)[0])
    return (h, w), dict(ext=r.external_work, int=r.max_internal_energy, c=r.contact_energy,
                        u_inf=r.u_detach, P_max=r.max_peel_force, status=r.status,
                        reason=r.reason, newton=r.n_newton, snaps=r.n_snaps,
                        s=time.perf_counter() - t)


def evaluate(opts, workers):
    jobs = [(h, w, opts) for h in FAMILIES for w in FAMILIES]
    with ProcessPoolExecutor(workers) as pool:
        res = dict(pool.map(_peel, jobs))
    ref = res[("III", "III")]
    table = {}
    for k, r in res.items():
        if r["status"] != "detached" or ref["status"] != "detached":
            table[k] = None
            continue
        e, i, c = r["ext"] / ref["ext"], r["int"] / ref["int"], r["c"] / ref["c"]
        table[k] = (cost(e, i, c), e, i, c)
    return res, table


def summarise(name, res, table):
    ref = res[("III", "III")]
    n_det = sum(r["status"] == "detached" for r in res.values())
    errs_psi, errs_e = [], []
    for k, paper in PAPER_ROWS.items():
        got = table.get(k)
        if got is None:
            errs_psi.append(float("inf"))
            errs_e.append(float("inf"))
            continue
        errs_psi.append(abs(got[0] / paper[0] - 1))
        errs_e.append(max(abs(got[j] / paper[j] - 1) for j in (1, 2, 3)))
    ranked = sorted((v[0], k) for k, v in table.items() if v is not None)
    top5 = [k for _, k in ranked[:5]]
    last = ranked[-1][1] if ranked else None
    return dict(
        variant=name, detached=n_det,
        Pi_ext_ref=ref["ext"], Pi_int_ref=ref["int"], Pi_c_ref=ref["c"],
        d_ext=ref["ext"] / PAPER_REF["Pi_ext"] - 1, d_int=ref["int"] / PAPER_REF["Pi_int"] - 1,
        max_psi_err=max(errs_psi), max_energy_err=max(errs_e),
        top5_match=top5 == PAPER_TOP5, last_is_I_I=last == ("I", "I"),
        P_max_ref=ref["P_max"], u_inf_ref=ref["u_inf"],
        max_P_max=max(r["P_max"] for r in res.values()),
        newton_total=sum(r["newton"] for r in res.values()),
        failed=[f"{k}: {r['reason']}" for k, r in res.items() if r["status"] != "detached"])


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--out", default=None, help="write the summaries as JSON here")
    ap.add_argument("--only", default=None, help="comma-separated variant names")
    args = ap.parse_args()
    names = list(VARIANTS) if args.only is None else args.only.split(",")
    rows = []
    for name in names:
        t = time.perf_counter()
        res, table = evaluate(VARIANTS[name], args.workers)
        row = summarise(name, res, table)
        row["wall_s"] = time.perf_counter() - t
        rows.append(row)
        print(json.dumps(row), flush=True)
    print()
    print("| variant | detached | Pi_ext^ref (vs 297.267) | Pi_int^ref (vs 127.587) | "
          "max psi err (5 rows) | max energy err | top 5 / (I,I) last | P_max ref | u_inf ref |")
    print("|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['variant']} | {r['detached']}/25 | {r['Pi_ext_ref']:.2f} "
              f"({100 * r['d_ext']:+.2f} %) | {r['Pi_int_ref']:.2f} ({100 * r['d_int']:+.2f} %) "
              f"| {100 * r['max_psi_err']:.2f} % | {100 * r['max_energy_err']:.2f} % | "
              f"{'yes' if r['top5_match'] else 'no'} / {'yes' if r['last_is_I_I'] else 'no'} "
              f"| {r['P_max_ref']:.3f} | {r['u_inf_ref']:.2f} |")
    if args.out:
        with open(args.out, "w") as f:
            json.dump(rows, f, indent=2)


if __name__ == "__main__":
    main()
