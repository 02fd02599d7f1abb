"""Table of the gradient_paper study against the paper and our GA, from committed results.

    python benchmarks/gradient_paper_table.py [--results studies/results]

For each of the 14 optimisation problems of the paper's Sect. 4: the gradient result's Psi,
the paper's (Psi derived from its energies by eq. (12) for Sect. 4.3), our PaperGA result of the
same problem, the differences, the peel-equivalents and the refined re-peel's difference.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from peelshape.studies.report import paper_row

#: gradient_paper member -> the folder of our GA result for the same problem
GA_FOLDERS = {**{f"cp{a}_cc{b}": f"paper_4_3_weights/cp{a}_cc{b}"
                 for a in ("0.1", "1", "10") for b in ("0.1", "1", "10")},
              "V_4e5": "paper_4_4_volume/V_2_3", "V_9e5": "paper_4_4_volume/V_3_2",
              "Lc_0.25": "paper_4_5_contact/Lc_0.25", "Lc_0.75": "paper_4_5_contact/Lc_0.75",
              "n_el_opt_100": "paper_4_2_2"}


def rows(results):
    results = Path(results)
    study = json.loads((results / "gradient_paper" / "study.json").read_text())
    out = []
    for m in study["members"]:
        s = json.loads((results / "gradient_paper" / m["folder"] / "summary.json").read_text())
        ga = json.loads((results / GA_FOLDERS[m["name"]] / "summary.json").read_text())
        paper = paper_row(s["parameters"])
        out.append({"member": m["name"], "psi": s["best_psi"],
                    "paper": paper["best_psi"] if paper else None,
                    "derived": bool(paper and paper["psi_derived"]),
                    "ga": ga["best_psi"], "peel_equivalents": s["peel_equivalents"],
                    "refined": s["refined"]["rel_diff"], "wall_s": s["wall_s"]})
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default="studies/results")
    a = ap.parse_args(argv)
    print("| problem | gradient Psi | paper Psi | vs paper | our GA Psi | vs GA | "
          "peel-equivalents | refined re-peel |")
    print("|---|---|---|---|---|---|---|---|")
    for r in rows(a.results):
        p = r["paper"]
        vs_p = f"{100 * (r['psi'] / p - 1):+.2f} %" if p else "-"
        mark = " (eq. 12)" if r["derived"] else ""
        print(f"| {r['member']} | {r['psi']:.4f} | {p:.4f}{mark} | {vs_p} | {r['ga']:.4f} | "
              f"{100 * (r['psi'] / r['ga'] - 1):+.2f} % | {r['peel_equivalents']:.0f} | "
              f"{100 * r['refined']:+.3f} % |")


if __name__ == "__main__":
    main()
