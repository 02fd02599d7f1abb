"""One design peeled from a CSV file (``peelshape peel FILE.csv``): energies, P(u), shapes.

The file has the columns ``S,H,W`` (a run's ``best_design.csv``, or any design on an
equal-element mesh, in L0 = 1 nm). The design is peeled as a study peels it
(:func:`peelshape.problems.peel.peel_setup`, FE mesh ``n_el_h`` with the design nodes on it)
and normalised by the reference strip peeled with the same settings
(:func:`peelshape.problems.peel.reference_energies`, docs/model.md §4), so a run's best design
gives the run's Psi to the last digit when the run's settings are used. When the CSV sits in a
run folder (a ``summary.json`` beside it), those settings are the defaults; explicit arguments
override them.

Writes ``peel.json`` (settings, energies in E L0³ and in 1e-18 J, normalised energies, Psi) and
``peel.npz`` (u, P, Pi_int, Pi_adh, energies, snapshots, the design; the keys of a run's
``best_peel.npz``).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from ..problems.peel import WeightedPeelProblem, peel_setup, reference_energies, weighted_cost
from ..simulate import max_elements, mesh_cost, simulate
from .checkpoint import write_text_atomic
from .tables import csv_rows

__all__ = ["read_design_csv", "run_settings", "plan_peel", "peel_csv", "SNAPSHOT_FRACTIONS",
           "MAX_ROWS"]

#: Lifts u / u_inf of the stored deformed shapes (as a study's default output).
SNAPSHOT_FRACTIONS = (0.0, 0.2, 0.4, 0.6, 0.8, 0.95)

#: Most design nodes a CSV may have: a design mesh as fine as the finest FE mesh a study may
#: peel at (the FE mesh contains the design nodes; :func:`peelshape.simulate.max_elements`).
MAX_ROWS = 100001

_E_L0_3_IN_1E18_J = 2.0  # 1 E L0^3 = 2e-18 J (E = 2 GPa, L0 = 1 nm)
_E_L0_2_IN_NN = 2.0      # 1 E L0^2 = 2 nN


def read_design_csv(path):
    """``(S, H, W, E)`` float arrays of a CSV with columns S, H, W and optionally E (a graded
    relative modulus; ``E`` None without that column; ``#`` comments skipped).

    Raises
    ------
    ValueError
        A missing column, a non-number, fewer than 2 rows, more than :data:`MAX_ROWS`, or
        nodes not equally spaced from 0.
    """
    path = Path(path)
    rows = []
    try:
        for row in csv_rows(path):
            rows.append(row)
            if len(rows) > MAX_ROWS:
                raise ValueError(f"{path}: more than {MAX_ROWS} rows (design nodes); a design "
                                 f"has at most {MAX_ROWS} nodes (the FE mesh needs elements "
                                 "no shorter than the simulator allows)")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not a text CSV (byte {exc.start} is not UTF-8)") from None
    if len(rows) < 2:
        raise ValueError(f"{path}: needs a header S,H,W and at least 2 rows, got {len(rows)}")
    missing = [c for c in ("S", "H", "W") if c not in rows[0]]
    if missing:
        raise ValueError(f"{path}: missing column(s) {missing} (columns found: "
                         f"{', '.join(map(str, rows[0]))}); the columns are S,H,W")
    cols = ("S", "H", "W", "E") if "E" in rows[0] else ("S", "H", "W")
    try:
        S, H, W, *E = (np.array([float(r[c]) for r in rows]) for c in cols)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{path}: not a number ({exc})") from None
    n = len(S) - 1
    if abs(S[0]) > 1e-9 * max(abs(S[-1]), 1.0) or not np.allclose(
            S, np.linspace(0.0, S[-1], n + 1), rtol=1e-9, atol=1e-9 * abs(S[-1])):
        raise ValueError(f"{path}: S must be equally spaced nodes from 0 to L")
    return S, H, W, (E[0] if E else None)


def run_settings(folder):
    """The peel settings of the run in ``folder`` (its ``summary.json``), or None."""
    p = Path(folder) / "summary.json"
    try:
        s = json.loads(p.read_text())
        par = s["parameters"]
    except (OSError, ValueError, KeyError, TypeError):
        return None
    out = {"n_el_h": par.get("n_el_h"), "contact_length": par.get("contact_length"),
           "solver_options": dict(par.get("solver_options") or {}), "source": str(p)}
    if par.get("c_p") is not None:
        out.update(c_p=par["c_p"], c_c=par["c_c"])
    if s.get("best_psi") is not None:
        out["run_best_psi"] = float(s["best_psi"])
    return out



def plan_peel(path, *, n_el_h=None, contact_length=None, solver_options=None, c_p=None,
              c_c=None, use_run_settings=True):
    """The settings :func:`peel_csv` peels ``path`` with (the same arguments), every rule
    checked, no peel run: a dict with ``S, H, W, E`` (arrays), ``job`` (the arguments of
    :func:`~peelshape.problems.peel.peel_setup`), ``L``, ``n_el_opt``, ``n_el_h``,
    ``contact_length``, ``solver_options``, ``c_p``, ``c_c`` and ``run`` (the run's settings
    or ``{}``).

    Raises
    ------
    ValueError
        Naming the file or the field, the value and what is allowed.
    """
    path = Path(path)
    S, H, W, E = read_design_csv(path)
    L = float(S[-1])
    n_el_opt = len(S) - 1
    run = run_settings(path.parent) if use_run_settings else None
    base = run or {}
    opts = dict(base.get("solver_options", {}))
    opts.update(solver_options or {})
    given = n_el_h is not None
    n_el_h = int(n_el_h if given else base.get("n_el_h") or 4 * n_el_opt)
    if n_el_h % n_el_opt:
        raise ValueError(f"n_el_h must be a multiple of the design's {n_el_opt} elements (the FE "
                         f"mesh must contain the design nodes), got {n_el_h}")
    n_max, why = max_elements(float(S[-1]))
    if n_el_h > n_max:
        what = "" if given else f" (the default, 4 per design element of {path.name})"
        raise ValueError(f"n_el_h = {n_el_h}{what}: more than this machine can peel usefully "
                         f"({mesh_cost(n_el_h)}); allowed: n_el_h <= {n_max} ({why}), a "
                         f"multiple of {n_el_opt} (--n-el-h)")
    Lc = float(contact_length if contact_length is not None
               else base.get("contact_length") or 0.5 * L)
    c_p, c_c = WeightedPeelProblem.check_weights(c_p if c_p is not None else base.get("c_p", 1.0),
                                                 c_c if c_c is not None else base.get("c_c", 1.0))
    job = (tuple(map(float, H)), tuple(map(float, W)), L, Lc, n_el_h, opts, False,
           None if E is None else tuple(map(float, E)))
    peel_setup(*job)    # every rule of the design and the options, before any peel
    return {"S": S, "H": H, "W": W, "E": E, "job": job, "L": L, "n_el_opt": n_el_opt,
            "n_el_h": n_el_h, "contact_length": Lc, "solver_options": opts, "c_p": c_p,
            "c_c": c_c, "run": base}


def peel_csv(path, out_dir, *, n_el_h=None, contact_length=None, solver_options=None,
             c_p=None, c_c=None, snapshot_fractions=SNAPSHOT_FRACTIONS,
             use_run_settings=True):
    """Peel the design of ``path`` and write ``peel.json`` and ``peel.npz`` into ``out_dir``.

    Parameters
    ----------
    path : path
        CSV with columns S, H, W (L0) and optionally E (relative modulus, a graded strip).
    out_dir : path
    n_el_h : int or None
        FE elements (a multiple of the design's elements); None: the run's, else 4 per
        design element.
    contact_length : float or None
        ``L_c``; None: the run's, else 0.5 L.
    solver_options : dict or None
        :class:`~peelshape.simulate.Solver` / :class:`~peelshape.simulate.Adhesion` fields
        (e.g. ``{"accuracy": 1e-4}``), merged over the run's.
    c_p, c_c : float or None
        Weights of Psi; None: the run's, else 1.
    snapshot_fractions : sequence of float
        Lifts u / u_inf of the stored deformed shapes.
    use_run_settings : bool
        Take the defaults from a ``summary.json`` beside the CSV.

    Returns
    -------
    dict
        The content of ``peel.json``.
    """
    plan = plan_peel(path, n_el_h=n_el_h, contact_length=contact_length,
                     solver_options=solver_options, c_p=c_p, c_c=c_c,
                     use_run_settings=use_run_settings)
    path = Path(path)
    S, H, W, E, job = plan["S"], plan["H"], plan["W"], plan["E"], plan["job"]
    L, n_el_opt, n_el_h, Lc = plan["L"], plan["n_el_opt"], plan["n_el_h"], plan["contact_length"]
    opts, c_p, c_c, base = plan["solver_options"], plan["c_p"], plan["c_c"], plan["run"]
    ref = reference_energies(L, n_el_h, opts)
    first = simulate(peel_setup(*job))
    snaps = sorted({round(f * first.u_detach, 9) for f in snapshot_fractions})
    res = simulate(peel_setup(*job).with_options(snapshot_u=tuple(snaps))) if snaps else first
    e, i, c = (res.external_work / ref[0], res.max_internal_energy / ref[1],
               res.contact_energy / ref[2])
    detached = res.status == "detached"
    psi = float(weighted_cost(e, i, c, c_p, c_c)) if detached else None
    summary = {
        "design": str(path), "status": res.status, "reason": res.reason,
        "settings": {"n_el_opt": n_el_opt, "n_el_h": n_el_h, "length": L,
                     "contact_length": Lc, "solver_options": opts,
                     "c_p": c_p, "c_c": c_c,
                     "from_run": base.get("source")},
        "psi": psi, "ext_norm": float(e), "int_norm": float(i), "c_norm": float(c),
        "Pi_ext": res.external_work, "Pi_int_max": res.max_internal_energy,
        "Pi_c": res.contact_energy, "u_inf": res.u_detach, "P_max": res.max_peel_force,
        "SI": {"Pi_ext [1e-18 J]": _E_L0_3_IN_1E18_J * res.external_work,
               "Pi_int_max [1e-18 J]": _E_L0_3_IN_1E18_J * res.max_internal_energy,
               "Pi_c [1e-18 J]": _E_L0_3_IN_1E18_J * res.contact_energy,
               "P_max [nN]": _E_L0_2_IN_NN * res.max_peel_force, "u_inf [nm]": res.u_detach},
        "reference": {"Pi_ext": ref[0], "Pi_int_max": ref[1], "Pi_c": ref[2]},
        "counts": {"n_steps": res.n_steps, "n_snaps": res.n_snaps, "n_newton": res.n_newton,
                   "n_rejected": res.n_rejected},
        "units": {"length": "L0 = 1 nm", "energy": "E*L0^3 = 2e-18 J",
                  "force": "E*L0^2 = 2 nN", "normalised energies, psi": "dimensionless"},
    }
    if "run_best_psi" in base:
        summary["run_best_psi"] = base["run_best_psi"]
        summary["psi_minus_run"] = None if psi is None else psi - base["run_best_psi"]
    text = json.dumps(summary, indent=2, allow_nan=False) + "\n"  # fails before any file
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    arrays = {"u": np.asarray(res.u), "P": np.asarray(res.peel_force),
              "Pi_int": np.asarray(res.internal_energy),
              "Pi_adh": np.asarray(res.adhesion_energy), "S": S, "H": H, "W": W,
              **({} if E is None else {"E": E}),
              "reference": np.array(ref), "status": np.array(res.status)}
    for key in ("Pi_ext", "Pi_int_max", "Pi_c", "u_inf", "P_max"):
        arrays[key] = np.array(float(summary[key]))
    for j, snap in enumerate(res.snapshots):
        arrays[f"snapshot/{j}/u"] = np.array(snap.u)
        arrays[f"snapshot/{j}/axis"] = snap.axis
        arrays[f"snapshot/{j}/lower"] = snap.lower_surface
    np.savez_compressed(out / "peel.npz", **arrays)
    write_text_atomic(out / "peel.json", text)
    return summary
