"""``peelshape`` command line."""

from __future__ import annotations

import argparse
import sys


def _benchmark(args):
    from .plotting import benchmark_figures
    from .studies.benchmark import run_benchmark

    options = {}
    if args.n_elements is not None:
        options["n_elements"] = args.n_elements
    if args.du_max is not None:
        options["du_max"] = args.du_max
    if args.section_law is not None:
        options["section_law"] = args.section_law
    if args.contact_forces is not None:
        options["contact_forces"] = args.contact_forces
    if args.backend is not None:
        options["backend"] = args.backend
    rows = run_benchmark(args.out, workers=args.workers, **options)
    plots = benchmark_figures(args.out)
    print(f"\n{'rank':>4} {'H':>4} {'W':>4} {'psi':>7} {'ext':>6} {'int':>6} {'c':>6} status")
    for k, row in enumerate(rows, 1):
        print(f"{k:>4} {row['height']:>4} {row['width']:>4} {row['psi']:7.4f} "
              f"{row['ext_norm']:6.3f} {row['int_norm']:6.3f} {row['c_norm']:6.3f} "
              f"{row['status']}")
    print(f"\nwrote {args.out}/benchmark.csv, benchmark.json, curves.npz and "
          f"{len(plots)} plots")
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(prog="peelshape",
                                     description="Shape optimisation of adhesive micro-strips")
    sub = parser.add_subparsers(dest="command", required=True)
    b = sub.add_parser("benchmark", help="peel the 25 benchmark shapes (paper Sect. 4.1)")
    b.add_argument("--out", default="benchmark", help="output folder (default: ./benchmark)")
    b.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    b.add_argument("--n-elements", type=int, default=None, help="FE elements (default 200)")
    b.add_argument("--du-max", type=float, default=None, help="largest load step (0.1)")
    b.add_argument("--section-law", choices=("exact", "thick"), default=None)
    b.add_argument("--contact-forces", choices=("potential", "no_moment", "lever_arm"),
                   default=None)
    b.add_argument("--backend", choices=("numba", "numpy"), default=None,
                   help="numba: compiled fast path (default); numpy: the plain reference")
    b.set_defaults(func=_benchmark)
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except ValueError as exc:
        print(f"peelshape: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
