"""Plots from saved results: each function draws on a given Axes (matplotlib only here).

Axes are labelled in L0 / E units (L0 = 1 nm, E = 2 GPa).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")  # files only: no display is assumed anywhere

import numpy as np  # noqa: E402


def load_npz(path):
    """All arrays of an NPZ file as a dict."""
    with np.load(path, allow_pickle=False) as f:
        return {k: f[k] for k in f.files}


def snapshots_from(data, prefix="snapshot"):
    """``[(u, axis, lower), ...]`` stored as ``{prefix}/{j}/u|axis|lower`` in ``data``."""
    out = []
    j = 0
    while f"{prefix}/{j}/u" in data:
        out.append((float(data[f"{prefix}/{j}/u"]), data[f"{prefix}/{j}/axis"],
                    data[f"{prefix}/{j}/lower"]))
        j += 1
    return out


def peel_force(ax, u, P, label=None, **kw):
    """P(u): peel force against lift."""
    ax.plot(u, P, label=label, **kw)
    ax.set_xlabel("lift u [L0]")
    ax.set_ylabel("peel force P [E L0²]")
    ax.grid(True, alpha=0.3)
    if label is not None:
        ax.legend(fontsize=8)
    return ax


def deformed_strip(ax, snapshots, substrate=True):
    """Lower surface (solid) and axis (dotted) of deformed configurations.

    Parameters
    ----------
    snapshots : list of (u, axis (n, 2), lower (n, 2))
    """
    import matplotlib.pyplot as plt

    cmap = plt.get_cmap("viridis")
    n = max(len(snapshots) - 1, 1)
    for j, (u, axis, lower) in enumerate(snapshots):
        col = cmap(j / n)
        ax.plot(lower[:, 0], lower[:, 1], color=col, label=f"u = {u:.1f}")
        ax.plot(axis[:, 0], axis[:, 1], color=col, ls=":", lw=0.8)
    if substrate:
        ax.axhline(0.0, color="k", lw=1.5)
    ax.set_aspect("equal")
    ax.set_xlabel("x [L0]")
    ax.set_ylabel("y [L0]")
    ax.legend(fontsize=7, ncol=4, loc="upper right")
    return ax


def benchmark_figures(out_dir):
    """Draw the benchmark PNGs from ``curves.npz`` (never re-simulating)."""
    import matplotlib.pyplot as plt

    out = Path(out_dir)
    data = load_npz(out / "curves.npz")
    figs = {
        "peel_force_middle.png": (
            "P(u) through the middle (paper Fig. 4)",
            [("I", "III"), ("III", "III"), ("V", "III"), ("III", "I"), ("III", "V")]),
        "peel_force_corners.png": (
            "P(u) of the corners (paper Fig. 5)",
            [("I", "I"), ("I", "V"), ("V", "I"), ("V", "V"), ("III", "III")]),
    }
    written = []
    for name, (title, shapes) in figs.items():
        fig, ax = plt.subplots(figsize=(6.4, 4.2))
        for h, w in shapes:
            k = f"{h}_{w}"
            peel_force(ax, data[f"u/{k}"], data[f"P/{k}"],
                                label=f"H$^{{({h})}}$, W$^{{({w})}}$")
        ax.set_title(title)
        fig.tight_layout()
        fig.savefig(out / name, dpi=120)
        plt.close(fig)
        written.append(out / name)
    snaps = snapshots_from(data)
    if snaps:
        fig, ax = plt.subplots(figsize=(8, 3.4))
        deformed_strip(ax, snaps)
        ax.set_title("Reference strip (H$^{(III)}$, W$^{(III)}$) at several u")
        fig.tight_layout()
        fig.savefig(out / "deformed_reference.png", dpi=120)
        plt.close(fig)
        written.append(out / "deformed_reference.png")
    return written


# ---------------------------------------------------------------------------------------------
# study results (peelshape run): every function reads the saved files of a run folder
# ---------------------------------------------------------------------------------------------


def read_table(path):
    """Rows of a study CSV (``#`` comment lines skipped) as a dict of float arrays."""
    from .studies.tables import csv_rows

    rows = list(csv_rows(path))
    if not rows:
        return {}
    out = {}
    for key in rows[0]:
        vals = []
        for r in rows:
            try:
                vals.append(float(r[key]) if r[key] != "" else np.nan)
            except ValueError:
                vals.append(np.nan)
        out[key] = np.array(vals)
    return out


def _read_json(path):
    import json

    return json.loads(Path(path).read_text())


def _read_kind(out):
    """``(kind, is_study)`` of a folder: ``study.json`` of a composite study, else the
    ``summary.json`` of a run or check (plotting reads JSON, CSV and NPZ only)."""
    out = Path(out)
    if (out / "study.json").exists():
        return _read_json(out / "study.json")["kind"], True
    return _read_json(out / "summary.json").get("kind", "optimize"), False


def _save(fig, path):
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=120)
    plt.close(fig)
    return Path(path)


def _adhesive_start(summary):
    p = summary["parameters"]
    return p["length"] - p["contact_length"]


def strip_3d(ax, S, H, W, color="tab:orange"):
    """3D view of a strip: x = S, y = ±W/2, z = 0..H (paper Fig. 6, top)."""
    S, H, W = (np.asarray(a, dtype=float) for a in (S, H, W))
    t = np.array([-0.5, 0.5])
    SS, TT = np.meshgrid(S, t, indexing="ij")
    Y = TT * W[:, None]
    ax.plot_surface(SS, Y, np.repeat(H[:, None], 2, axis=1), color=color, alpha=0.9,
                    linewidth=0)
    for sign in (-0.5, 0.5):  # the two side faces
        ZZ = np.column_stack([np.zeros_like(H), H])
        ax.plot_surface(np.repeat(S[:, None], 2, axis=1), np.repeat(sign * W[:, None], 2, 1),
                        ZZ, color=color, alpha=0.6, linewidth=0)
    ax.set_xlabel("S [L0]")
    ax.set_ylabel("y [L0]")
    ax.set_zlabel("z [L0]")
    ax.set_box_aspect((S[-1], max(W.max(), 1.0), max(H.max(), 1.0) * 2))
    return ax


def height_profile(ax, S, H, adhesive_start=None, label=None, **kw):
    """H(S) with the adhesive part shaded."""
    ax.plot(S, H, label=label, **kw)
    if adhesive_start is not None:
        ax.axvspan(adhesive_start, S[-1], color="0.9", zorder=0)
    ax.set_xlabel("S [L0]")
    ax.set_ylabel("H [L0]")
    ax.set_ylim(bottom=0)
    ax.grid(True, alpha=0.3)
    return ax


def width_top_view(ax, S, W, adhesive_start=None, **kw):
    """Top view of the strip: the outline ±W(S)/2."""
    S, W = np.asarray(S), np.asarray(W)
    ax.fill_between(S, -W / 2, W / 2, alpha=0.6, **kw)
    if adhesive_start is not None:
        ax.axvline(adhesive_start, color="k", ls="--", lw=0.8)
    ax.set_xlabel("S [L0]")
    ax.set_ylabel("y [L0]")
    ax.set_aspect("equal")
    return ax


def best_shape_figure(run_dir):
    """``best_shape.png``: 3D view, height profile, width top view (paper Fig. 6)."""
    import matplotlib.pyplot as plt

    out = Path(run_dir)
    data = load_npz(out / "best_peel.npz")
    s = _read_json(out / "summary.json")
    S, H, W = data["S"], data["H"], data["W"]
    a0 = _adhesive_start(s)
    fig = plt.figure(figsize=(7.5, 8.0))
    ax3 = fig.add_subplot(3, 1, 1, projection="3d")
    strip_3d(ax3, S, H, W)
    ax3.set_title(f"{s['label']}: best design, Psi = {s['best_psi']:.4f} (shaded / dashed: "
                  "adhesive part)", fontsize=9)
    height_profile(fig.add_subplot(3, 1, 2), S, H, a0, color="tab:blue")
    width_top_view(fig.add_subplot(3, 1, 3), S, W, a0, color="tab:orange")
    fig.tight_layout()
    return _save(fig, out / "best_shape.png")


def peel_force_figure(run_dir):
    """``peel_force.png``: P(u) of the best design and of the benchmark shape (Fig. 7b)."""
    import matplotlib.pyplot as plt

    out = Path(run_dir)
    data = load_npz(out / "best_peel.npz")
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    peel_force(ax, data["u"], data["P"], label="best design")
    if "benchmark/u" in data:
        peel_force(ax, data["benchmark/u"], data["benchmark/P"],
                   label=f"benchmark {data['benchmark/label']}", ls="--")
    ax.set_title("Peel force of the best design (paper Fig. 7b)")
    fig.tight_layout()
    return _save(fig, out / "peel_force.png")


def deformed_figure(run_dir):
    """``deformed.png``: the best design deformed at several lifts (paper Fig. 7a)."""
    import matplotlib.pyplot as plt

    out = Path(run_dir)
    snaps = snapshots_from(load_npz(out / "best_peel.npz"))
    if not snaps:
        return None
    fig, ax = plt.subplots(figsize=(8, 3.6))
    deformed_strip(ax, snaps)
    ax.set_title("Best design at several u (paper Fig. 7a)")
    fig.tight_layout()
    return _save(fig, out / "deformed.png")


def convergence(ax, log, label=None, **kw):
    """Minimum cost against generation (single objective) from a ``log.csv`` table."""
    ax.plot(log["generation"], log["best_cost"], label=label or "best (min cost)", **kw)
    ax.set_xlabel("generation")
    ax.set_ylabel("Psi")
    ax.grid(True, alpha=0.3)
    return ax


def convergence_figure(run_dir):
    """``convergence.png``: min (and median) cost against generation, or for three
    objectives the hypervolume and the non-dominated count against evaluations."""
    import matplotlib.pyplot as plt

    out = Path(run_dir)
    log = read_table(out / "log.csv")
    if not log:
        return None
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    if "hypervolume" in log:
        ax.plot(log["evaluations"], log["hypervolume"], color="tab:blue")
        ax.set_xlabel("evaluations")
        ax.set_ylabel("hypervolume, ref. (0, 3, 0)", color="tab:blue")
        ax2 = ax.twinx()
        ax2.plot(log["evaluations"], log["n_nondominated"], color="tab:orange", ls="--")
        ax2.set_ylabel("non-dominated designs", color="tab:orange")
        ax.grid(True, alpha=0.3)
        ax.set_title("Hypervolume against evaluations")
    else:
        convergence(ax, log)
        ax.plot(log["generation"], log["median_cost"], ls="--", lw=0.8,
                label="median of the population")
        ax.legend(fontsize=8)
        ax.set_title("Minimum cost against generation")
    fig.tight_layout()
    return _save(fig, out / "convergence.png")


def run_figures(run_dir):
    """All PNGs of one optimisation run folder; returns the paths written."""
    out = []
    for fn in (best_shape_figure, peel_force_figure, deformed_figure, convergence_figure):
        p = fn(run_dir)
        if p is not None:
            out.append(p)
    return out


def family_figures(study_dir):
    """``family_shapes.png`` (Figs. 9-11: H and top view per member) and
    ``family_peel_force.png`` (Fig. 12) of a family folder."""
    import matplotlib.pyplot as plt

    out = Path(study_dir)
    study = _read_json(out / "study.json")
    members = [(m["name"], out / m["folder"]) for m in study["members"]]
    n = len(members)
    cols = min(3, n)
    rows = -(-n // cols)
    fig, axes = plt.subplots(2 * rows, cols, figsize=(4.2 * cols, 3.6 * rows), squeeze=False)
    for k, (name, folder) in enumerate(members):
        r, c = divmod(k, cols)
        data = load_npz(folder / "best_peel.npz")
        s = _read_json(folder / "summary.json")
        a0 = _adhesive_start(s)
        height_profile(axes[2 * r, c], data["S"], data["H"], a0)
        axes[2 * r, c].set_title(f"{name}\nPsi = {s['best_psi']:.3f}", fontsize=8)
        width_top_view(axes[2 * r + 1, c], data["S"], data["W"], a0, color="tab:orange")
        axes[2 * r + 1, c].set_aspect("auto")
    for k in range(n, rows * cols):
        r, c = divmod(k, cols)
        axes[2 * r, c].axis("off")
        axes[2 * r + 1, c].axis("off")
    fig.suptitle(f"{study['name']}: best shapes (H above, top view below; paper Figs. 9-11)",
                 fontsize=10)
    fig.tight_layout()
    written = [_save(fig, out / "family_shapes.png")]
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for name, folder in members:
        data = load_npz(folder / "best_peel.npz")
        peel_force(ax, data["u"], data["P"], label=name)
    ax.set_title(f"{study['name']}: P(u) of the best shapes (paper Fig. 12)")
    fig.tight_layout()
    written.append(_save(fig, out / "family_peel_force.png"))
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for name, folder in members:
        log = read_table(folder / "log.csv")
        if log:
            convergence(ax, log, label=name)
    ax.legend(fontsize=7)
    ax.set_title(f"{study['name']}: minimum cost against generation")
    fig.tight_layout()
    written.append(_save(fig, out / "family_convergence.png"))
    return written


def pareto_figure(study_dir):
    """``pareto_front.png``: pairwise projections and a 3D scatter of every algorithm's front,
    with the weighted optima of ``study.json`` marked."""
    import matplotlib.pyplot as plt

    out = Path(study_dir)
    study = _read_json(out / "study.json")
    names = ("bar Pi_ext", "bar Pi_int", "bar Pi_c")
    fronts = {}
    for label, f in study["fronts"].items():
        t = read_table(out / f["folder"] / "front.csv")
        fronts[label] = (np.column_stack([t["ext_norm"], t["int_norm"], t["c_norm"]])
                         if t else np.zeros((0, 3)))
    W = np.array([[-w["F"][0], w["F"][1], -w["F"][2]] for w in study["weighted_optima"]]) \
        if study["weighted_optima"] else np.zeros((0, 3))
    fig = plt.figure(figsize=(10, 8.5))
    pairs = [(0, 1), (0, 2), (1, 2)]
    markers = ["o", "s", "^", "D"]
    for k, (a, b) in enumerate(pairs):
        ax = fig.add_subplot(2, 2, k + 1)
        for j, (label, P) in enumerate(fronts.items()):
            ax.scatter(P[:, a], P[:, b], s=12, marker=markers[j % 4], alpha=0.7, label=label)
        if len(W):
            ax.scatter(W[:, a], W[:, b], s=90, marker="*", color="k", label="weighted optima")
            for w, p in zip(study["weighted_optima"], W):
                ax.annotate(f"({w['c_p']:g}, {w['c_c']:g})", (p[a], p[b]), fontsize=6,
                            xytext=(3, 3), textcoords="offset points")
        ax.set_xlabel(names[a])
        ax.set_ylabel(names[b])
        ax.grid(True, alpha=0.3)
        if k == 0:
            ax.legend(fontsize=7)
    ax = fig.add_subplot(2, 2, 4, projection="3d")
    for j, (label, P) in enumerate(fronts.items()):
        ax.scatter(P[:, 0], P[:, 1], P[:, 2], s=10, marker=markers[j % 4], label=label)
    if len(W):
        ax.scatter(W[:, 0], W[:, 1], W[:, 2], s=80, marker="*", color="k")
    ax.set_xlabel(names[0])
    ax.set_ylabel(names[1])
    ax.set_zlabel(names[2])
    fig.suptitle("Non-dominated designs: maximise bar Pi_ext and bar Pi_c, minimise bar Pi_int "
                 "(F = (-ext, int, -c), docs/model.md §4); stars: weighted optima (c_p, c_c)",
                 fontsize=9)
    fig.tight_layout()
    return _save(fig, out / "pareto_front.png")


def comparison_figure(study_dir):
    """``comparison.png``: best Psi so far against evaluations, per algorithm and seed."""
    import matplotlib.pyplot as plt

    out = Path(study_dir)
    study = _read_json(out / "study.json")
    B = study["max_evaluations"]
    fig, ax = plt.subplots(figsize=(7, 4.4))
    colors = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for j, a in enumerate(study["algorithms"]):
        col = colors[j % len(colors)]
        curves = []
        for folder in a["folders"]:
            t = read_table(out / folder / "evaluations.csv")
            if not t:
                continue
            cost = np.where(np.isnan(t["cost"]), np.inf, t["cost"])
            best = np.minimum.accumulate(cost)[:B]
            ax.plot(np.arange(1, len(best) + 1), best, color=col, lw=0.6, alpha=0.5)
            curves.append(best)
        if curves:
            n = min(len(c) for c in curves)
            ax.plot(np.arange(1, n + 1), np.median([c[:n] for c in curves], axis=0), color=col,
                    lw=2, label=f"{a['label']} (median of {len(curves)})")
    ax.set_xlabel("evaluations")
    ax.set_ylabel("best Psi so far")
    ax.set_title(f"Algorithms at an equal budget of {B} evaluations")
    finite = []
    for line in ax.get_lines():
        y = np.asarray(line.get_ydata(), dtype=float)
        finite.extend(y[np.isfinite(y)])
    if finite:
        lo, hi = float(np.min(finite)), float(np.percentile(finite, 95))
        ax.set_ylim(lo - 0.02 * (hi - lo + 1e-9), hi + 0.05 * (hi - lo + 1e-9))
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    fig.tight_layout()
    return _save(fig, out / "comparison.png")


def check_figure(study_dir):
    """``ga_check.png``: relative error of the best cost against generation, per seed."""
    import matplotlib.pyplot as plt

    out = Path(study_dir)
    s = _read_json(out / "summary.json")
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for seed, r in s["seeds"].items():
        err = np.maximum(np.asarray(r["rel_error"], dtype=float), 1e-17)
        ax.semilogy(np.arange(len(err)), err, lw=0.8, alpha=0.7)
    ax.axhline(s["tolerance"], color="k", ls="--", lw=1, label=f"{s['tolerance']:g}")
    ax.set_xlabel("generation")
    ax.set_ylabel("relative error of the best cost")
    ax.set_title(f"eq. (22) check: {100 * s['solved_share']:.0f} % of {len(s['seeds'])} "
                 "seeds solved")
    ax.legend(fontsize=8)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    return _save(fig, out / "ga_check.png")


def pareto_hypervolume_figure(study_dir):
    """``hypervolume.png``: the hypervolume against evaluations of every algorithm of a
    Pareto study (from their ``log.csv``)."""
    import matplotlib.pyplot as plt

    out = Path(study_dir)
    study = _read_json(out / "study.json")
    fig, ax = plt.subplots(figsize=(6.4, 4.0))
    for label, f in study["fronts"].items():
        log = read_table(out / f["folder"] / "log.csv")
        if log:
            ax.plot(log["evaluations"], log["hypervolume"], label=label)
    ax.set_xlabel("evaluations")
    ax.set_ylabel(f"hypervolume, ref. {tuple(study['reference_point'])}")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title("Hypervolume against evaluations")
    fig.tight_layout()
    return _save(fig, out / "hypervolume.png")


def study_figures(out_dir):
    """All PNGs of a study folder written by ``peelshape run`` (dispatch on its kind).

    Reads only saved files (summary.json / study.json, CSV, NPZ); returns the paths written.
    """
    out = Path(out_dir)
    kind, is_study = _read_kind(out)
    if kind == "benchmark":
        return benchmark_figures(out)
    if kind == "check":
        return [check_figure(out)]
    if not is_study:  # one optimisation run (a pareto run folder too)
        return run_figures(out)
    study = _read_json(out / "study.json")
    written = []
    if kind == "family":
        for m in study["members"]:
            written += run_figures(out / m["folder"])
        written += family_figures(out)
    elif kind == "pareto":
        for f in study["fronts"].values():
            written += run_figures(out / f["folder"])
        written.append(pareto_figure(out))
        written.append(pareto_hypervolume_figure(out))
    elif kind == "comparison":
        written.append(comparison_figure(out))
    return written
