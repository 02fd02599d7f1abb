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
