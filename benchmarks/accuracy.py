"""Speed against accuracy of the peel, and the accuracy of every benchmark value.

1. **Speed-accuracy table and plot.** The reference strip, (H^(V), W^(I)), (H^(I), W^(I)) and
   the committed 4.2 optimum (studies/results/paper_4_2/best_design.csv, peeled as the study
   peels it: n_el_h 200, L_c = 0.5 L) at a range of ``accuracy`` values: median time per peel
   on one pinned core (warm), and the relative error of Pi_ext^inf, Pi_int^max, u_inf and
   P_max against a tightly converged peel of the same model (accuracy 1e-7, du_max 0.02).
   Written to ``benchmarks/results/speed_accuracy.csv`` and ``speed_accuracy.png``.
2. **The benchmark table** (all 25 shapes, every numeric column of ``peelshape benchmark``'s
   CSV) at the default accuracy against the same table tightly converged: largest relative
   difference per column (target < 0.05 %).
3. **The adhesion cut-off's effect**: default cut-off (20 L0) against none, largest relative
   difference per column (target < 0.05 %).

    python benchmarks/accuracy.py [--workers 2] [--repeat 7] [--skip-table]
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import numpy as np  # noqa: E402

from peelshape import PeelSetup, Strip, simulate  # noqa: E402
from peelshape.studies.benchmark import benchmark_setup, run_benchmark  # noqa: E402

ROOT = Path(__file__).resolve().parent
NUMERIC = ("c_H", "psi", "ext_norm", "int_norm", "c_norm", "Pi_ext", "Pi_int_max", "Pi_c",
           "u_inf", "P_max")
QUANTITIES = (("external_work", "Pi_ext"), ("max_internal_energy", "Pi_int_max"),
              ("u_detach", "u_inf"), ("max_peel_force", "P_max"))
ACCURACIES = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5)
TIGHT = dict(accuracy=1e-7, du_max=0.02)


def designs():
    """(label, setup) of the four designs of the table."""
    rows = np.genfromtxt(ROOT.parent / "studies/results/paper_4_2/best_design.csv",
                         delimiter=",", names=True, comments="#")
    opt = PeelSetup(Strip(tuple(rows["H"]), tuple(rows["W"]), float(rows["S"][-1])))
    return [("reference (III, III)", PeelSetup(Strip.uniform())),
            ("(V, I)", benchmark_setup("V", "I")[0]),
            ("(I, I)", benchmark_setup("I", "I")[0]),
            ("4.2 optimum", opt.with_options(n_elements=200))]


def _median_time(setup, repeat):
    simulate(setup)
    times = []
    for _ in range(repeat):
        t = time.perf_counter()
        r = simulate(setup)
        times.append(time.perf_counter() - t)
    return statistics.median(times), r


def speed_accuracy(repeat):
    rows = []
    for label, setup in designs():
        tight = simulate(setup.with_options(**TIGHT))
        assert tight.detached, (label, tight.reason)
        for acc in ACCURACIES:
            t, r = _median_time(setup.with_options(accuracy=acc), repeat)
            row = {"design": label, "accuracy": acc, "median_ms": 1e3 * t,
                   "steps": r.n_steps, "newton": r.n_newton, "status": r.status}
            for attr, col in QUANTITIES:
                row[f"err_{col}"] = getattr(r, attr) / getattr(tight, attr) - 1.0
            rows.append(row)
            print(f"{label:22s} accuracy {acc:7.0e}: {1e3 * t:7.2f} ms, steps {r.n_steps:4d}, "
                  f"Newton {r.n_newton:4d}; errors " + ", ".join(
                      f"{col} {100 * row['err_' + col]:+.4f} %" for _, col in QUANTITIES))
    return rows


def write_outputs(rows, machine):
    out = ROOT / "results"
    out.mkdir(exist_ok=True)
    cols = list(rows[0])
    with open(out / "speed_accuracy.csv", "w", newline="") as f:
        f.write(f"# peel time (median, one pinned core) against the relative error of each "
                f"result vs accuracy 1e-7, du_max 0.02; {machine}\n")
        w = csv.DictWriter(f, fieldnames=cols)
        w.writeheader()
        w.writerows(rows)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(8.5, 4.2))
    FigureCanvasAgg(fig)
    ax1, ax2 = fig.subplots(1, 2)
    for label in dict.fromkeys(r["design"] for r in rows):
        rs = [r for r in rows if r["design"] == label]
        err = [max(abs(r["err_" + c]) for _, c in QUANTITIES) for r in rs]
        ax1.loglog([r["median_ms"] for r in rs], err, "o-", label=label)
        ax2.loglog([r["accuracy"] for r in rs], err, "o-", label=label)
    ax2.loglog(ACCURACIES, ACCURACIES, "k:", label="error = accuracy")
    ax1.axhline(5e-4, color="grey", lw=0.8, ls="--")
    ax1.set_xlabel("median time per peel (ms, one core)")
    ax1.set_ylabel("largest relative error of Pi_ext, Pi_int^max, u_inf, P_max")
    ax2.set_xlabel("accuracy (solver option)")
    ax1.legend(fontsize=7)
    ax2.legend(fontsize=7)
    for ax in (ax1, ax2):
        ax.grid(True, which="both", lw=0.3)
    fig.suptitle("Peel speed against accuracy (dashed: 0.05 %)", fontsize=10)
    fig.tight_layout()
    fig.savefig(out / "speed_accuracy.png", dpi=110)
    print(f"wrote {out / 'speed_accuracy.csv'} and speed_accuracy.png")


def _table(out, workers, **options):
    run_benchmark(out, workers=workers, progress=None, **options)
    with open(Path(out) / "benchmark.csv") as f:
        return {(r["height"], r["width"]): r for r in csv.DictReader(
            line for line in f if not line.startswith("#"))}


def _largest(a, b):
    worst = {}
    for key in a:
        for c in NUMERIC:
            x, y = float(a[key][c]), float(b[key][c])
            d = abs(x / y - 1.0) if y != 0 else abs(x - y)
            if d >= worst.get(c, (0.0, None))[0]:
                worst[c] = (d, key)
    return worst


def main():
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=7)
    ap.add_argument("--skip-table", action="store_true", help="only part 1")
    args = ap.parse_args()
    cores = sorted(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else []
    if cores:
        os.sched_setaffinity(0, {cores[-1]})
    machine = (f"{platform.machine()}, {os.cpu_count()} cores (pinned to one), Python "
               f"{platform.python_version()}")
    print(machine)
    write_outputs(speed_accuracy(max(3, args.repeat)), machine)
    if args.skip_table:
        return
    if cores:
        os.sched_setaffinity(0, set(cores))
    with tempfile.TemporaryDirectory() as tmp:
        base = _table(f"{tmp}/base", args.workers)
        tight = _table(f"{tmp}/tight", args.workers, **TIGHT)
        nocut = _table(f"{tmp}/nocut", args.workers, cutoff=None)
    for title, other in (("default accuracy vs accuracy 1e-7, du_max 0.02", tight),
                         ("default cut-off (20 L0) vs no cut-off", nocut)):
        print(f"\n{title}: largest relative difference per column (25 shapes)")
        for c, (d, key) in _largest(base, other).items():
            print(f"  {c:11s} {100 * d:.4f} %  at {key}")


if __name__ == "__main__":
    main()
