"""Table of the gradient_paper study against the paper and our GA, from committed results.

    python benchmarks/gradient_paper_table.py [--results studies/results] [--previous REV]

For each of the 14 optimisation problems of the paper's Sect. 4: the gradient result's Psi,
the paper's (Psi derived from its energies by eq. (12) for Sect. 4.3), our PaperGA result of the
same problem, the differences, the peel-equivalents, the refined re-peel's difference and the
certificate of the best start (its predicted first-order decrease; "stationary" below its
tolerance). ``--previous REV``: a column with the committed result at git revision REV (e.g.
9175b74, nlopt's SLSQP) and the difference.
"""

from __future__ import annotations

import argparse
import json
import subprocess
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
        starts = [r for r in (s.get("gradient") or {}).get("starts", [])
                  if r.get("best_cost") is not None]
        cert = (min(starts, key=lambda r: r["best_cost"]).get("certificate")
                if starts else None) or {}
        out.append({"member": m["name"], "psi": s["best_psi"], "certificate": cert,
                    "paper": paper["best_psi"] if paper else None,
                    "derived": bool(paper and paper["psi_derived"]),
                    "ga": ga["best_psi"], "peel_equivalents": s["peel_equivalents"],
                    "refined": s["refined"]["rel_diff"], "wall_s": s["wall_s"]})
    return out


def previous_psi(rev, member, results="studies/results"):
    """The member's committed best Psi at git revision ``rev``."""
    path = f"{Path(results).as_posix()}/gradient_paper/{member}/summary.json"
    text = subprocess.run(["git", "show", f"{rev}:{path}"], capture_output=True, text=True,
                          check=True).stdout
    return json.loads(text)["best_psi"]


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", default="studies/results")
    ap.add_argument("--previous", default=None, metavar="REV")
    a = ap.parse_args(argv)
    prev = f" | at {a.previous} | vs it" if a.previous else ""
    print("| problem | gradient Psi | paper Psi | vs paper | our GA Psi | vs GA" + prev
          + " | peel-equivalents | refined re-peel | certificate |")
    print("|---|---|---|---|---|---|---|---|---|" + ("---|---|" if a.previous else ""))
    for r in rows(a.results):
        p = r["paper"]
        vs_p = f"{100 * (r['psi'] / p - 1):+.2f} %" if p else "-"
        mark = " (eq. 12)" if r["derived"] else ""
        cells = ""
        if a.previous:
            q = previous_psi(a.previous, r["member"], a.results)
            cells = f" | {q:.4f} | {100 * (r['psi'] / q - 1):+.3f} %"
        c = r["certificate"]
        ctext = (f"{c['predicted_decrease']:.1e}" + (" stationary" if c.get("stationary")
                                                      else "")) if c else "-"
        print(f"| {r['member']} | {r['psi']:.4f} | {p:.4f}{mark} | {vs_p} | {r['ga']:.4f} | "
              f"{100 * (r['psi'] / r['ga'] - 1):+.2f} %{cells} | {r['peel_equivalents']:.0f} | "
              f"{100 * r['refined']:+.3f} % | {ctext} |")


if __name__ == "__main__":
    main()
