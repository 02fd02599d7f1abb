"""The peel path of :mod:`peelshape.solve.path`, compiled with numba.

The same algorithm, step for step: tangent predictor, guarded Newton, step halving and
growth, fold -> pseudo-transient relaxation, detachment and partial snaps, budgets.  All
work arrays are allocated once per peel; nothing is allocated inside the Newton loop.
:class:`peelshape.solve.path.PeelDriver` with the numpy model stays the reference this is
tested against (tests/test_fast.py).
"""

from __future__ import annotations

import hashlib
import math
from pathlib import Path

import numpy as np
from numba import njit


def _invalidate_stale_cache():
    """numba's on-disk cache of this module's functions is checked against this file only,
    not against the kernels of :mod:`peelshape.fem.fast` compiled into them: drop it when
    that module changed since the cache was written (a stale driver would run old kernels).
    """
    here = Path(__file__)
    cache = here.parent / "__pycache__"
    kernels = here.parent.parent / "fem" / "fast.py"
    try:
        digest = hashlib.sha256(kernels.read_bytes() + here.read_bytes()).hexdigest()
        marker = cache / "fast.kernels.sha256"
        if marker.exists() and marker.read_text() == digest:
            return
        for f in cache.glob("fast.*.nb[ic]"):
            f.unlink()
        cache.mkdir(exist_ok=True)
        marker.write_text(digest)
    except OSError:  # read-only install: numba then cannot cache either
        pass


_invalidate_stale_cache()

# No floating-point licences for the compiler (fastmath): with fused multiply-adds the
# rounding depended on how a process specialised a function, and results differed in the
# last bit between a serial and a parallel run (measured: 3 % faster, not bit-stable).
_FM = False
# error_model="numpy" on every kernel: a division by zero gives inf / nan (which the drivers
# treat as a failed step) instead of raising ZeroDivisionError out of a peel.

from ..fem.fast import (NROWS, NSYM, THICK, apply_dirichlet, assemble, diag_col, entry,
                        expand_symmetric, is_symmetric, ldlt_factor, ldlt_subst, lu_factor,
                        lu_subst, workspace)
from .path import (CHORD_CONTRACTION, FLOW_DECREASE, FLOW_INCREASE, FLOW_START, RELAX_DECREASE,
                   RELAX_INCREASE, RELAX_MIN, RELAX_START, PathRecord, path_maxima)

PRESCRIBED = 1
_THICK_MIN_COS = 1e-3

# status codes of _peel
RUNNING, DETACHED_FOLD, DETACHED_FOLD_MOVING, DETACHED_GRADUAL = 0, 1, 2, 3
FAIL_START, FAIL_UMAX, FAIL_STEPS, FAIL_NEWTON, FAIL_RELAX = 4, 5, 6, 7, 8


@njit(cache=True, fastmath=_FM, error_model="numpy")
def _admissible(q, model, law, gap_min):
    """Gap guard of PeelDriver._admissible.  A non-finite q passes here and fails at the
    residual check that follows every use."""
    pe, Na, Nb, pH = model[3], model[4], model[5], model[7]
    thick = int(law[2]) == THICK
    cut1 = law[5]
    for k in range(pe.shape[0]):
        i0 = 3 * pe[k]
        y = Na[k] * q[i0 + 1] + Nb[k] * q[i0 + 4]
        d = y - 0.5 * pH[k]
        # y - H/2 |cos t| >= d: only sections that could be too close need their rotation
        if d < gap_min or (thick and d < cut1):
            c = math.cos(Na[k] * q[i0 + 2] + Nb[k] * q[i0 + 5])
            if y - 0.5 * pH[k] * abs(c) < gap_min:
                return False
            if thick and c < _THICK_MIN_COS:
                return False
    return True


@njit(cache=True, fastmath=_FM, error_model="numpy")
def _factor(ab, fixed, ipiv, abw, ag):
    """Factor the tangent ``ab`` with Dirichlet rows in place.

    In symmetric storage: LDL^T when positive definite; otherwise the pivoted LU of its
    general band, built in ``ag`` from the copy ``abw`` taken before.  In general storage:
    the pivoted LU.  Returns 1 (LDL^T of ab), 2 (LU of ab), 3 (LU of ag) or 0 (singular)."""
    apply_dirichlet(ab, fixed)
    if is_symmetric(ab):
        abw[:, :] = ab
        if ldlt_factor(ab):
            return 1
        expand_symmetric(abw, ag)
        return 3 if lu_factor(ag, ipiv) else 0
    return 2 if lu_factor(ab, ipiv) else 0


@njit(cache=True, fastmath=_FM, error_model="numpy")
def _subst(ab, ag, b, ipiv, kind):
    """Solve with the factors of :func:`_factor` (``b`` overwritten)."""
    if kind == 1:
        return ldlt_subst(ab, b)
    if kind == 2:
        return lu_subst(ab, b, ipiv)
    if kind == 3:
        return lu_subst(ag, b, ipiv)
    return False


@njit(cache=True, fastmath=_FM, error_model="numpy")
def _guarded(q, dq, out, model, law, gap_min):
    """``out = q + a dq`` with the largest ``a = 2^-k`` (k <= 10) that is admissible."""
    a = 1.0
    for _ in range(11):
        for i in range(q.shape[0]):
            out[i] = q[i] + a * dq[i]
        if _admissible(out, model, law, gap_min):
            return True
        a *= 0.5
    return False


@njit(cache=True, fastmath=_FM, error_model="numpy")
def _residual_norm(R, free):
    res = 0.0
    for i in range(R.shape[0]):
        if free[i]:
            v = abs(R[i])
            if not math.isfinite(v):
                return np.inf
            if v > res:
                res = v
    return res


@njit(cache=True, fastmath=_FM, error_model="numpy")
def _record(n_rec, n_shot, u, P, e_int, e_adh, q, out_u, out_P, out_Ei, out_Ea, snap_u,
            out_snap, out_snap_u):
    """Append an equilibrium state (and the snapshots it reaches)."""
    out_u[n_rec] = u
    out_P[n_rec] = P
    out_Ei[n_rec] = e_int
    out_Ea[n_rec] = e_adh
    while n_shot < snap_u.shape[0] and u >= snap_u[n_shot] - 1e-12:
        out_snap[n_shot, :] = q
        out_snap_u[n_shot] = u
        n_shot += 1
    return n_rec + 1, n_shot


@njit(cache=True, fastmath=_FM, error_model="numpy")
def _newton(q, model, law, fixed, free, tol, max_it, gap_min, n_newton,
            max_newton, W):
    """Newton at fixed prescribed dofs from ``q`` (updated in place), as PeelDriver._newton:
    chord steps with the last factorization while the residual contracts by
    CHORD_CONTRACTION per iteration (only the residual is assembled for them), a fresh
    tangent otherwise.

    ``W`` is the work-space tuple of :func:`_peel`.  Returns ``(ok, iterations, Pi_int,
    Pi_adh, n_newton)``; on success ``W.R`` holds the residual at the converged ``q``.
    """
    R, ab, rhs, trial, ipiv, abw, ag, AW = W
    ndof = q.shape[0]
    e_int = 0.0
    e_adh = 0.0
    prev = np.inf
    kind = 0
    it = 0
    for it in range(max_it + 1):
        chord = kind != 0
        e_int, e_adh = assemble(q, model, law, not chord, R, ab, AW)
        res = _residual_norm(R, free)
        if not math.isfinite(res):
            return False, it, e_int, e_adh, n_newton
        if res < tol:
            return True, it, e_int, e_adh, n_newton
        if it == max_it or (it >= 2 and res >= prev):
            break
        n_newton += 1
        if n_newton > max_newton:
            break
        if not chord or res > CHORD_CONTRACTION * prev:
            if chord:
                assemble(q, model, law, True, R, ab, AW)
            kind = _factor(ab, fixed, ipiv, abw, ag)
            if kind == 0:
                return False, it + 1, e_int, e_adh, n_newton
        prev = res
        for i in range(ndof):
            rhs[i] = -R[i] if free[i] else 0.0
        if not _subst(ab, ag, rhs, ipiv, kind):
            return False, it + 1, e_int, e_adh, n_newton
        if not _guarded(q, rhs, trial, model, law, gap_min):
            return False, it + 1, e_int, e_adh, n_newton
        q[:] = trial
    return False, it, e_int, e_adh, n_newton


@njit(cache=True, fastmath=_FM, error_model="numpy")
def _tangent_predictor(q, du, out, model, law, fixed, gap_min, W):
    """``out = q + du v`` guarded, ``v`` the response to a unit lift through the tangent."""
    R, ab, rhs, trial, ipiv, abw, ag, AW = W
    ndof = q.shape[0]
    assemble(q, model, law, True, R, ab, AW)
    for i in range(ndof):
        rhs[i] = 0.0
    for i in range(max(0, PRESCRIBED - 5), min(ndof, PRESCRIBED + 6)):
        rhs[i] = -entry(ab, i, PRESCRIBED)
    for j in fixed:
        rhs[j] = 0.0
    rhs[PRESCRIBED] = 1.0
    kind = _factor(ab, fixed, ipiv, abw, ag)
    if kind == 0 or not _subst(ab, ag, rhs, ipiv, kind):
        return False
    for i in range(ndof):
        rhs[i] *= du
    return _guarded(q, rhs, out, model, law, gap_min)


@njit(cache=True, fastmath=_FM, error_model="numpy")
def _relax_start(qn, model, law, Dg, W):
    """Assemble at the start of a relaxation and set the damping scaling ``Dg`` (the
    tangent's diagonal, PeelDriver._relax_start).  Returns ``(Pi_int, Pi_adh)``."""
    R, ab, AW = W[0], W[1], W[7]
    e_int, e_adh = assemble(qn, model, law, True, R, ab, AW)
    o = diag_col(ab)
    for i in range(qn.shape[0]):
        Dg[i] = abs(ab[i, o])
        if Dg[i] == 0.0:
            Dg[i] = 1.0
    return e_int, e_adh


@njit(cache=True, fastmath=_FM, error_model="numpy")
def _relax_descent(qn, model, law, fixed, free, tol, gap_min, thresh, follow, budget,
                   n_newton, n_relax, max_newton, Dg, ab_acc, R_acc, W):
    # acceptance as path._descends: energy down, or unchanged to round-off with the
    # residual down
    """PeelDriver._relax_descent: damped-Newton descent of the total energy from ``qn``
    (updated in place).  Returns ``(done, have_state, Pi_int, Pi_adh, n_newton, n_relax)``;
    ``W.R`` holds the residual at the returned ``qn``."""
    R, ab, rhs, trial, ipiv, abw, ag, AW = W
    ndof = qn.shape[0]
    o = diag_col(ab)
    if not _admissible(qn, model, law, gap_min):
        return False, False, 0.0, 0.0, n_newton, n_relax
    e_int, e_adh = _relax_start(qn, model, law, Dg, W)
    merit = e_int + e_adh
    c = RELAX_START
    for _ in range(budget):
        res = _residual_norm(R, free)
        if not math.isfinite(res):
            return False, False, e_int, e_adh, n_newton, n_relax
        if res < tol or (not follow and abs(e_adh) < thresh):
            return True, True, e_int, e_adh, n_newton, n_relax
        n_newton += 1
        n_relax += 1
        if n_newton > max_newton:
            break
        ab_acc[:, :] = ab
        R_acc[:] = R
        for i in range(ndof):
            rhs[i] = -R[i] if free[i] else 0.0
            ab[i, o] += c * Dg[i]
        accepted = False
        kind = _factor(ab, fixed, ipiv, abw, ag)
        if kind != 0 and _subst(ab, ag, rhs, ipiv, kind):
            if _guarded(qn, rhs, trial, model, law, gap_min):
                et_int, et_adh = assemble(trial, model, law, True, R, ab, AW)
                m = et_int + et_adh
                res_t = _residual_norm(R, free)
                if math.isfinite(res_t) and (m < merit or (
                        m <= merit + 1e-12 * max(1.0, abs(merit))
                        and res_t < _residual_norm(R_acc, free))):
                    accepted = True
                    qn[:] = trial
                    e_int, e_adh, merit = et_int, et_adh, m
                    c = max(c * RELAX_DECREASE, RELAX_MIN)
        if not accepted:
            ab[:, :] = ab_acc
            R[:] = R_acc
            c *= RELAX_INCREASE
    return False, True, e_int, e_adh, n_newton, n_relax


@njit(cache=True, fastmath=_FM, error_model="numpy")
def _relax_flow(qn, model, law, fixed, free, tol, gap_min, thresh, follow, budget, easy,
                max_it, n_newton, n_relax, max_newton, Dg, q_old, R_acc, W):
    """PeelDriver._relax_flow: backward-Euler pseudo-transient steps from ``qn`` (updated in
    place), for the non-conservative force modes.  Same returns as :func:`_relax_descent`.
    ``q_old`` and ``R_acc`` are work arrays."""
    R, ab, rhs, trial, ipiv, abw, ag, AW = W
    ndof = qn.shape[0]
    if not _admissible(qn, model, law, gap_min):
        return False, False, 0.0, 0.0, n_newton, n_relax
    e_int, e_adh = _relax_start(qn, model, law, Dg, W)
    c = FLOW_START
    q_old[:] = qn
    used = 0
    while used < budget:
        qn[:] = q_old
        ok = False
        itk = 0
        for itk in range(max_it + 8):
            e_int, e_adh = assemble(qn, model, law, True, R, ab, AW)
            fin = True
            rmax = 0.0
            for i in range(ndof):
                if free[i]:
                    r = R[i] + c * Dg[i] * (qn[i] - q_old[i])
                    if not math.isfinite(r):
                        fin = False
                    rhs[i] = -r
                    rmax = max(rmax, abs(r))
                else:
                    rhs[i] = 0.0
            if not fin:
                break
            if rmax < tol:
                ok = True
                break
            n_newton += 1
            n_relax += 1
            used += 1
            if n_newton > max_newton:
                return False, True, e_int, e_adh, n_newton, n_relax
            o = diag_col(ab)
            for i in range(ndof):
                ab[i, o] += c * Dg[i]
            kind = _factor(ab, fixed, ipiv, abw, ag)
            if kind == 0 or not _subst(ab, ag, rhs, ipiv, kind):
                break
            if not _guarded(qn, rhs, trial, model, law, gap_min):
                break
            qn[:] = trial
        if not ok:
            c *= FLOW_INCREASE
            qn[:] = q_old
            e_int, e_adh = assemble(qn, model, law, True, R, ab, AW)
            continue
        q_old[:] = qn
        if _residual_norm(R, free) < tol or (not follow and abs(e_adh) < thresh):
            return True, True, e_int, e_adh, n_newton, n_relax
        if itk <= easy:
            c *= FLOW_DECREASE
    qn[:] = q_old
    return False, True, e_int, e_adh, n_newton, n_relax


@njit(cache=True, fastmath=_FM, error_model="numpy")
def _peel(q_ref, model, law, fixed, fopt, iopt, contact_energy, snap_u,
          out_u, out_P, out_Ei, out_Ea, out_snap, out_snap_u, counters, floats):
    """Run the peel (PeelDriver._run, compiled).  Returns the status code; records go to
    the ``out_*`` arrays.

    fopt = (du_max, du_min, growth, tolerance, gap_min, u_max, detach_fraction,
            extrapolate (0/1), follow_final_snap (0/1))
    iopt = (easy_iterations, max_iterations, max_steps, max_newton, relax_iterations,
            extrapolation_points)
    counters (out) = (n_records, n_steps, n_snaps, n_newton, n_relax, landing, n_snapshots)
    floats (out) = (external_work, u_detach)
    """
    du_max, du_min, growth, tol, gap_min, u_max, detach = (fopt[0], fopt[1], fopt[2],
                                                           fopt[3], fopt[4], fopt[5], fopt[6])
    extrapolate = fopt[7] != 0.0
    follow = fopt[8] != 0.0
    easy, max_it, max_steps, max_newton, relax_budget = (iopt[0], iopt[1], iopt[2], iopt[3],
                                                         iopt[4])
    symmetric = int(law[3]) == 0
    ndof = q_ref.shape[0]
    free = np.ones(ndof, np.bool_)
    for j in fixed:
        free[j] = False
    q = q_ref.copy()
    qn = np.empty(ndof)
    Dg = np.empty(ndof)
    q_old = np.empty(ndof)
    n_pts = iopt[5]
    hist_q = np.empty((n_pts, ndof))
    hist_u = np.empty(n_pts)
    # the tangent in symmetric storage for the potential forces (LDL^T, with a general band
    # for the LU fallback), in general storage otherwise
    nb = NSYM if symmetric else NROWS
    ab_acc = np.empty((ndof, nb))
    R_acc = np.empty(ndof)
    W = (np.empty(ndof), np.empty((ndof, nb)), np.empty(ndof), np.empty(ndof),
         np.empty(ndof, np.int64), np.empty((ndof, nb)),
         np.empty((ndof if symmetric else 1, NROWS)), workspace(model))
    R, ab, rhs, trial = W[0], W[1], W[2], W[3]
    n_rec = 0
    n_steps = 0
    n_snaps = 0
    n_newton = 0
    n_relax = 0
    landing = -1
    n_shot = 0
    work = 0.0
    u_detach = np.nan
    thresh = detach * contact_energy

    ok, it, e_int, e_adh, n_newton = _newton(q, model, law, fixed, free, tol, max_it,
                                             gap_min, n_newton, max_newton, W)
    if not ok:
        counters[0] = n_rec
        counters[3] = n_newton
        return FAIL_START
    u = 0.0
    n_rec, n_shot = _record(n_rec, n_shot, u, R[PRESCRIBED], e_int, e_adh, q, out_u, out_P,
                            out_Ei, out_Ea, snap_u, out_snap, out_snap_u)
    hist_q[0, :] = q
    hist_u[0] = u
    n_hist = 1
    du = du_max
    status = RUNNING
    while status == RUNNING:
        if n_steps >= max_steps:
            status = FAIL_STEPS
            break
        if u >= u_max:
            status = FAIL_UMAX
            break
        n_steps += 1
        u_new = u + du
        # ---- predictor (PeelDriver._predict) ----
        have = True
        if extrapolate and n_hist >= 2:
            for i in range(ndof):
                qn[i] = 0.0
            for a in range(n_hist):
                w = 1.0
                for b in range(n_hist):
                    if b != a:
                        w *= (u_new - hist_u[b]) / (hist_u[a] - hist_u[b])
                for i in range(ndof):
                    qn[i] += w * hist_q[a, i]
        else:
            n_newton += 1
            if n_newton > max_newton:
                status = FAIL_NEWTON
                break
            have = _tangent_predictor(q, du, qn, model, law, fixed, gap_min, W)
        if have:
            qn[PRESCRIBED] = q_ref[PRESCRIBED] + u_new
            if not _admissible(qn, model, law, gap_min):
                for i in range(ndof):
                    rhs[i] = qn[i] - q[i]
                have = _guarded(q, rhs, qn, model, law, gap_min)
        ok = False
        if have:
            ok, it, e_int, e_adh, n_newton = _newton(qn, model, law, fixed, free, tol,
                                                     max_it, gap_min, n_newton, max_newton,
                                                     W)
            if n_newton > max_newton:
                status = FAIL_NEWTON
                break
        if ok:
            P_prev = out_P[n_rec - 1]
            q[:] = qn
            u = u_new
            n_rec, n_shot = _record(n_rec, n_shot, u, R[PRESCRIBED], e_int, e_adh, q, out_u,
                                    out_P, out_Ei, out_Ea, snap_u, out_snap, out_snap_u)
            if n_hist == n_pts:
                for a in range(n_pts - 1):
                    hist_q[a, :] = hist_q[a + 1]
                    hist_u[a] = hist_u[a + 1]
                n_hist = n_pts - 1
            hist_q[n_hist, :] = q
            hist_u[n_hist] = u
            n_hist += 1
            work += 0.5 * du * (P_prev + R[PRESCRIBED])
            if abs(e_adh) < thresh:
                status = DETACHED_GRADUAL
                u_detach = u
                break
            if it <= easy:
                du = min(du * growth, du_max)
            continue
        du *= 0.5
        if du >= du_min:
            continue
        # ---- fold: relaxation at u + du_min (PeelDriver._relax) ----
        u_snap = u + du_min
        qn[:] = q
        qn[PRESCRIBED] = q_ref[PRESCRIBED] + u_snap
        if symmetric:
            done, have_state, e_int, e_adh, n_newton, n_relax = _relax_descent(
                qn, model, law, fixed, free, tol, gap_min, thresh, follow, relax_budget,
                n_newton, n_relax, max_newton, Dg, ab_acc, R_acc, W)
        else:
            done, have_state, e_int, e_adh, n_newton, n_relax = _relax_flow(
                qn, model, law, fixed, free, tol, gap_min, thresh, follow, relax_budget,
                easy, max_it, n_newton, n_relax, max_newton, Dg, q_old, R_acc, W)
        if n_newton > max_newton:
            status = FAIL_NEWTON
            break
        if have_state and abs(e_adh) < thresh:
            status = DETACHED_FOLD if done else DETACHED_FOLD_MOVING
            u_detach = u_snap
            if follow:
                landing = n_rec
                n_rec, n_shot = _record(n_rec, n_shot, u_snap, R[PRESCRIBED], e_int, e_adh,
                                        qn, out_u, out_P, out_Ei, out_Ea, snap_u, out_snap,
                                        out_snap_u)
            break
        if not done:
            status = FAIL_RELAX
            break
        n_snaps += 1
        q[:] = qn
        u = u_snap
        n_rec, n_shot = _record(n_rec, n_shot, u, R[PRESCRIBED], e_int, e_adh, q, out_u, out_P,
                                out_Ei, out_Ea, snap_u, out_snap, out_snap_u)
        hist_q[0, :] = q
        hist_u[0] = u
        n_hist = 1
        du = du_max
    counters[0] = n_rec
    counters[1] = n_steps
    counters[2] = n_snaps
    counters[3] = n_newton
    counters[4] = n_relax
    counters[5] = landing
    counters[6] = n_shot
    floats[0] = work
    floats[1] = u_detach
    return status


_REASONS = {
    DETACHED_FOLD: "remaining contact snapped off at a fold",
    DETACHED_FOLD_MOVING: ("remaining contact snapped off at a fold (strip still moving when "
                           "the relaxation budget ran out)"),
    DETACHED_GRADUAL: "adhesion fell below the detachment fraction without a fold",
    FAIL_START: "no equilibrium at u = 0",
    FAIL_RELAX: "no equilibrium found after the fold",
}


def run_fast(model, options, contact_energy, snapshot_u=()):
    """Peel ``model`` (a :class:`StripModel`) with the compiled driver.

    Returns a :class:`peelshape.solve.path.PathRecord`, like ``PeelDriver.run``.
    """
    from ..fem.fast import law_parameters, model_arrays

    arrays = model_arrays(model)
    law = law_parameters(model)
    fixed = np.array([0, 1] if options.end_rotation == "free" else [0, 1, 2], np.int64)
    fopt = np.array([options.du_max, options.du_min, options.growth, options.tolerance,
                     options.gap_guard * model.r_eq, options.u_max, options.detach_fraction,
                     float(options.predictor == "extrapolate"),
                     float(options.follow_final_snap)])
    iopt = np.array([options.easy_iterations, options.max_iterations, options.max_steps,
                     options.max_newton, options.relax_iterations,
                     options.extrapolation_points], np.int64)
    snaps = np.array(sorted(float(s) for s in snapshot_u), float)
    n_max = options.max_steps + 2
    out = [np.zeros(n_max) for _ in range(4)]
    out_snap = np.zeros((snaps.size, model.ndof))
    out_snap_u = np.zeros(snaps.size)
    counters = np.zeros(7, np.int64)
    floats = np.zeros(2)
    status = _peel(model.q_ref.copy(), arrays, law, fixed, fopt, iopt, float(contact_energy),
                   snaps, out[0], out[1], out[2], out[3], out_snap, out_snap_u, counters,
                   floats)
    n = int(counters[0])
    rec = PathRecord(list(out[0][:n]), list(out[1][:n]), list(out[2][:n]), list(out[3][:n]),
                     [(float(out_snap_u[j]), out_snap[j].copy()) for j in range(counters[6])])
    rec.n_steps, rec.n_snaps, rec.n_newton, rec.n_relax = (int(c) for c in counters[1:5])
    rec.external_work = float(floats[0])
    if status in (DETACHED_FOLD, DETACHED_FOLD_MOVING, DETACHED_GRADUAL):
        rec.status = "detached"
        rec.u_detach = float(floats[1])
    else:
        rec.status = "failed"
    if status == FAIL_UMAX:
        rec.reason = f"u exceeded u_max = {options.u_max} before detachment"
    elif status == FAIL_STEPS:
        rec.reason = f"step budget exhausted ({options.max_steps} steps)"
    elif status == FAIL_NEWTON:
        rec.reason = f"Newton budget exhausted ({options.max_newton} iterations)"
    elif status == FAIL_RELAX:
        rec.reason = f"no equilibrium found after the fold at u = {rec.u[-1]:.6g}"
    else:
        rec.reason = _REASONS.get(status, "stopped")
    rec.landing = int(counters[5]) if counters[5] >= 0 else None
    rec.max_internal_energy, rec.max_peel_force = path_maxima(rec)
    return rec
