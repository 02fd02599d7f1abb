"""``peelshape`` command line.

The only module that chooses a matplotlib backend (``Agg``: files only), just before it
draws; the library itself never does (docs/studies.md, "Plots").
"""

from __future__ import annotations

import argparse
import glob
import os
import sys
import time


def _use_file_backend():
    """Draw to files only (no display assumed): the CLI's choice, never the library's."""
    import matplotlib

    matplotlib.use("Agg")


def _kernels_cached():
    """Whether numba's on-disk cache of the peel driver exists in the package (a later run
    loads it; a cache of older sources, or one under NUMBA_CACHE_DIR, is not told apart)."""
    from . import solve

    return bool(glob.glob(os.path.join(os.path.dirname(solve.__file__), "__pycache__",
                                       "driver.*.nbi")))


def prepare_kernels(say=print):
    """Compile (first run) or load the numba kernels before any timing starts.

    Says so on the first run, which takes ~45 s; returns the seconds it took.
    """
    from .simulate import warm_kernels

    first = not _kernels_cached()
    if first:
        say("peelshape: compiling the numba peel kernels (first run only, about 45 s; cached "
            "for later runs) ...")
    dt = warm_kernels()
    if first:
        say(f"peelshape: kernels ready in {dt:.1f} s; rates and ETAs below leave this out")
    return dt


def _benchmark(args):
    from .plotting import benchmark_figures
    from .studies.benchmark import run_benchmark

    options = {}
    if args.n_elements is not None:
        options["n_elements"] = args.n_elements
    for name in ("accuracy", "du_max", "section_law", "contact_forces"):
        if getattr(args, name) is not None:
            options[name] = getattr(args, name)
    prepare_kernels()
    rows = run_benchmark(args.out, workers=args.workers, **options)
    _use_file_backend()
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
    if cfg["kind"] != "check":
        prepare_kernels()
    t0 = time.perf_counter()
    result = run_study(cfg, out, workers=args.workers, dask=args.dask, resume=args.resume,
                       progress=lambda line: print(line, flush=True), source=args.file,
                       quick=args.quick,
                       allow_provenance_change=args.allow_provenance_change)
    plots = []
    if not args.no_plots:
        _use_file_backend()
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


def _plot(args):
    """Re-draw the PNGs of a finished study folder from its saved files."""
    _use_file_backend()
    from .plotting import study_figures

    plots = study_figures(args.folder)
    print(f"peelshape: {len(plots)} plots written in {args.folder}")
    return 0


def _peel(args):
    from .studies.single import peel_csv

    options = {}
    for name in ("accuracy", "du_max", "section_law", "contact_forces", "n_gauss", "tolerance"):
        v = getattr(args, name)
        if v is not None:
            options[name] = v
    prepare_kernels()
    out = args.out or os.path.splitext(args.file)[0] + "_peel"
    r = peel_csv(args.file, out, n_el_h=args.n_el_h, contact_length=args.contact_length,
                 solver_options=options, c_p=args.c_p, c_c=args.c_c,
                 use_run_settings=not args.no_run_settings)
    st = r["settings"]
    if st["from_run"]:
        print(f"peelshape: settings of the run ({st['from_run']}), explicit options applied on "
              "top")
    print(f"peelshape: {args.file}: n_el_opt {st['n_el_opt']}, n_el_h {st['n_el_h']}, L_c "
          f"{st['contact_length']:g}, solver options {st['solver_options']}")
    print(f"  status {r['status']}" + (f" ({r['reason']})" if r["status"] != "detached" else ""))
    ref = r["reference"]
    print(f"  Pi_ext^inf   {r['Pi_ext']:10.4f} E L0^3 ({2 * r['Pi_ext']:.1f}e-18 J), "
          f"against the reference strip {r['ext_norm']:.6f}")
    print(f"  Pi_int^max   {r['Pi_int_max']:10.4f} E L0^3 ({2 * r['Pi_int_max']:.1f}e-18 J), "
          f"against the reference strip {r['int_norm']:.6f}")
    print(f"  Pi_c^inf     {r['Pi_c']:10.4f} E L0^3 ({2 * r['Pi_c']:.1f}e-18 J), against the "
          f"reference strip {r['c_norm']:.6f}")
    print(f"  u_inf {r['u_inf']:.4f} nm, P_max {r['P_max']:.4f} E L0^2 ({2 * r['P_max']:.3f} "
          f"nN); reference strip: Pi_ext {ref['Pi_ext']:.4f}, Pi_int^max "
          f"{ref['Pi_int_max']:.4f}, Pi_c {ref['Pi_c']:.4f}")
    if r["psi"] is not None:
        line = f"  Psi = {r['psi']:.12g} (c_p = {st['c_p']:g}, c_c = {st['c_c']:g})"
        if r.get("psi_minus_run") is not None:
            line += (f"; the run's best Psi {r['run_best_psi']:.12g}, difference "
                     f"{r['psi_minus_run']:+.2e}")
        print(line)
    plots = []
    if not args.no_plots:
        _use_file_backend()
        from .plotting import single_peel_figures

        plots = single_peel_figures(out, name=os.path.basename(args.file))
    print(f"peelshape: wrote {out}/peel.json, peel.npz and {len(plots)} plots")
    return 0 if r["status"] == "detached" else 1


def _schema(args):
    from .studies.schema import schema_table

    print(schema_table())
    return 0


def main(argv=None):
    parser = argparse.ArgumentParser(prog="peelshape",
                                     description="Shape optimisation of adhesive micro-strips")
    from . import __version__

    parser.add_argument("--version", action="version", version=f"peelshape {__version__}")
    sub = parser.add_subparsers(dest="command", required=True)
    b = sub.add_parser("benchmark", help="peel the 25 benchmark shapes (paper Sect. 4.1)")
    b.add_argument("--out", default="benchmark", help="output folder (default: ./benchmark)")
    b.add_argument("--workers", type=int, default=1, help="worker processes (default 1)")
    b.add_argument("--n-elements", type=int, default=None, help="FE elements (default 200)")
    b.add_argument("--accuracy", type=float, default=None,
                   help="accuracy of the peel: energy-balance defect per step / Pi_c, fold "
                        "bracket (1e-3)")
    b.add_argument("--du-max", type=float, default=None,
                   help="cap on the load step (5); the accuracy sets the steps")
    b.add_argument("--section-law", choices=("exact", "thick"), default=None)
    b.add_argument("--contact-forces", choices=("potential", "no_moment", "lever_arm"),
                   default=None)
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
    pl = sub.add_parser("plot", help="re-draw the plots of a study folder from its saved files")
    pl.add_argument("folder", help="output folder of `peelshape run` or `peelshape benchmark`")
    pl.set_defaults(func=_plot)
    pe = sub.add_parser(
        "peel", help="peel one design from a CSV (columns S,H,W, e.g. a best_design.csv)",
        description="Peel one design (CSV with columns S,H,W in L0 = 1 nm, nodes equally "
                    "spaced) as a study peels it; write peel.json (energies, normalised "
                    "energies, Psi), peel.npz and the P(u) and deformed-strip plots. In a run "
                    "folder (summary.json beside the CSV) the run's settings are the "
                    "defaults, so its best_design.csv gives the run's Psi.")
    pe.add_argument("file", help="CSV with columns S,H,W")
    pe.add_argument("--out", default=None, help="output folder (default: FILE without .csv + "
                                                "'_peel')")
    pe.add_argument("--n-el-h", type=int, default=None,
                    help="FE elements (a multiple of the design elements; default: the run's, "
                         "else 4 per design element)")
    pe.add_argument("--contact-length", type=float, default=None,
                    help="adhesive length L_c in L0 (default: the run's, else 0.5 L)")
    pe.add_argument("--accuracy", type=float, default=None,
                    help="accuracy of the peel: energy-balance defect per step / Pi_c, fold "
                         "bracket (default: the run's, else 1e-3)")
    pe.add_argument("--du-max", type=float, default=None,
                    help="cap on the load step (default: the run's, else 5)")
    pe.add_argument("--tolerance", type=float, default=None,
                    help="Newton tolerance, relative to the force scale w_adh * mean width "
                         "(4e-8)")
    pe.add_argument("--n-gauss", type=int, default=None, help="adhesion Gauss points (4)")
    pe.add_argument("--section-law", choices=("exact", "thick"), default=None)
    pe.add_argument("--contact-forces", choices=("potential", "no_moment", "lever_arm"),
                    default=None)
    pe.add_argument("--c-p", type=float, default=None, help="weight c_p of Psi (default: the "
                                                            "run's, else 1)")
    pe.add_argument("--c-c", type=float, default=None, help="weight c_c of Psi (default: the "
                                                            "run's, else 1)")
    pe.add_argument("--no-run-settings", action="store_true",
                    help="ignore a summary.json beside the CSV (use the defaults above)")
    pe.add_argument("--no-plots", action="store_true", help="do not draw the PNG plots")
    pe.set_defaults(func=_peel)
    args = parser.parse_args(argv)
    if args.command in ("run", "benchmark"):
        from .provenance import provenance
        provenance()    # this process's: taken now, before a long run lets the checkout move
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
