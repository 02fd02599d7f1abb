"""``peelshape`` command line."""

from __future__ import annotations

import argparse
import os
import sys
import time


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


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised in the main thread like the KeyboardInterrupt of a Ctrl-C."""


def _on_sigterm(signum, frame):
    raise Terminated()


def _one_line_warning(message, category, filename, lineno, file=None, line=None):
    print(f"peelshape: warning: {message}", file=sys.stderr)


def _run(args):
    import warnings

    from .studies.config import ConfigWarning, load_config
    from .studies.runner import run_study

    with warnings.catch_warnings():
        warnings.simplefilter("always", ConfigWarning)
        cfg = load_config(args.file, quick=args.quick)
    out = args.out or os.path.join("runs", cfg["name"] + ("_quick" if args.quick else ""))
    if args.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {args.workers}")
    t0 = time.perf_counter()
    result = run_study(cfg, out, workers=args.workers, dask=args.dask, resume=args.resume,
                       progress=lambda line: print(line, flush=True), source=args.file,
                       quick=args.quick,
                       allow_provenance_change=args.allow_provenance_change)
    plots = []
    if not args.no_plots:
        from .plotting import study_figures

        plots = study_figures(out)
    print(_run_summary_line(cfg, result, out, time.perf_counter() - t0, len(plots)))
    return 0


def _run_summary_line(cfg, result, out, seconds, n_plots):
    kind = cfg["kind"]
    if kind in ("optimize",) and result and "best_psi" in result:
        what = (f"best Psi {result['best_psi']:.5f} (ext {result['ext_norm']:.3f}, int "
                f"{result['int_norm']:.3f}, c {result['c_norm']:.3f}, V/V_max "
                f"{result['volume_ratio']:.4f}), {result['n_evaluations']} evaluations")
    elif kind == "check" and result:
        what = f"{100 * result['solved_share']:.0f} % of seeds solved"
    else:
        what = f"{kind} study"
    return (f"peelshape: {cfg['name']}: {what}; {seconds:.1f} s in this session; results in "
            f"{out} ({n_plots} plots)")


def _schema(args):
    from .studies.schema import schema_table

    print(schema_table())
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
    r = sub.add_parser("run", help="run a study file (studies/*.yaml)",
                       description="Run a study file into an output folder: resolved config, "
                                   "per-generation log, checkpoints, summary, report, plots.")
    r.add_argument("file", help="study file (YAML)")
    r.add_argument("--out", default=None,
                   help="output folder (default: runs/<name>, runs/<name>_quick with --quick)")
    r.add_argument("--quick", action="store_true",
                   help="shrink the study to seconds (coarse mesh, few generations)")
    r.add_argument("--workers", type=int, default=1,
                   help="peels in parallel: processes, or local Dask workers (default 1)")
    r.add_argument("--dask", default=None, metavar="local|ADDRESS",
                   help="evaluate on Dask: 'local' (a local cluster of --workers processes) or "
                        "the address of a running scheduler")
    r.add_argument("--resume", action="store_true",
                   help="continue the unfinished run in --out from its checkpoint, or "
                        "extend a run to a larger generations")
    r.add_argument("--allow-provenance-change", action="store_true",
                   help="with --resume: continue a checkpoint written by another peelshape "
                        "version, git commit or library version (refused otherwise)")
    r.add_argument("--no-plots", action="store_true", help="do not draw the PNG plots")
    r.set_defaults(func=_run)
    sc = sub.add_parser("schema", help="print the study-file schema (Markdown table)")
    sc.set_defaults(func=_schema)
    args = parser.parse_args(argv)
    import signal
    import warnings

    warnings.showwarning = _one_line_warning  # warnings (config, workers) as one line
    # SIGTERM (timeout, SLURM, systemd) stops a run like Ctrl-C: checkpoint kept, resume hint
    previous = signal.signal(signal.SIGTERM, _on_sigterm)
    try:
        return args.func(args)
    except ValueError as exc:  # bad configs (ConfigError), unusable folders (RunError), ...
        message = str(exc).splitlines()[0] if str(exc) else repr(exc)
        print(f"peelshape: error: {message}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. output piped into `head` (before OSError: a subclass)
        sys.stderr.close()
        return 1
    except OSError as exc:  # an output folder that cannot be written, ...
        print(f"peelshape: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt as exc:
        terminated = isinstance(exc, Terminated)
        print(f"peelshape: {'terminated (SIGTERM)' if terminated else 'interrupted'}; the "
              "checkpoint is kept: continue with the same command and --resume",
              file=sys.stderr)
        return 128 + signal.SIGTERM if terminated else 130
    finally:
        signal.signal(signal.SIGTERM, previous)


if __name__ == "__main__":
    sys.exit(main())
