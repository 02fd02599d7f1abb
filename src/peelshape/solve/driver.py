"""The peel: displacement control to full detachment, compiled with numba.

The left end (node 0) is lifted by ``u``, its horizontal position held and its rotation free
(or clamped); every other dof is free.  Each load step starts from a predictor (the
polynomial through the last equilibrium states of the branch, or the response to the lift
through the tangent on the first step of a branch) and Newton corrects it to a max-norm
residual below the tolerance (chord steps reuse the last factorization while the residual
contracts fast).

**Energies from the state.**  With the conservative (``potential``) contact forces the stored
energy ``E = Pi_int + Pi_adh`` satisfies ``dE/du = P`` along an equilibrium branch, so the
external work up to a state is ``Pi_ext(u) = E(u) - E(0) + sum of the energies released at
earlier snaps``, exact whatever the step.  The non-conservative modes integrate ``P du`` by the
trapezoid rule (no stored energy to take it from).

**Accuracy-controlled steps.**  One number, ``accuracy``, controls the peel:

- a step is accepted when its energy-balance defect ``|dE - (P_0 + P_1) du / 2|`` (the
  trapezoid rule's error on this step, ``~ P'' du^3 / 12``; a branch jumped over a snap shows
  as a large defect) is at most ``accuracy * Pi_c``; else it is redone shorter.  The next
  step grows or shrinks by ``(accuracy * Pi_c / defect)^(1/3)`` (at most ``growth``, and
  only after an easy Newton solve), capped at ``du_max``.  For the non-conservative modes the
  defect is estimated from the curvature of P(u);
- the steps also keep the extrapolating predictor's miss near :data:`PREDICTOR_MISS`, so that
  Newton needs two or three corrections; near a fold they shrink by themselves;
- a step whose Newton solve fails is halved and the failed lift kept as the upper end of a
  bracket: the fold (the limit point at which the branch ends) is located by bisection to
  ``FOLD_SHARE * accuracy * max(u, 1)`` (a tenth of the accuracy); there the strip snaps and a
  relaxation finds where it lands.  ``u_inf`` is the middle of the final bracket, and
  ``Pi_ext^inf`` the work up to it;
- the maxima ``Pi_int^max`` and ``P_max`` are refined by a parabola through the sampled maximum
  and its neighbours on the same branch (:func:`path_maxima`).

All work arrays are allocated once per peel; nothing is allocated inside the Newton loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._jit import kernel
from ..interrupt import STOP, peeling, raise_if_stopped
from ..fem.fast import (NROWS, NSYM, PRESCRIBED, THICK, apply_dirichlet, assemble, diag_col,
                        entry, expand_symmetric, is_symmetric, ldlt_factor, ldlt_subst,
                        lu_factor, lu_subst, workspace)

#: Dofs held by the support: x and y of node 0 (y is the prescribed one), and its rotation
#: too when the end is clamped.
END_ROTATIONS = ("free", "clamped")
PREDICTORS = ("extrapolate", "tangent")
#: Largest number of branch states the extrapolating predictor may go through.
MAX_EXTRAPOLATION = 8
# Newton reuses the factorization of its last tangent (a chord step) while the residual
# contracts at least this much per iteration, and refactors otherwise.
CHORD_CONTRACTION = 0.01
# ... and gives up (the step is halved) when, from the fourth iteration on, the residual
# contracts less than this: a converging Newton iteration is far faster by then.
NEWTON_STALL = 0.3
# Damping schedule of the relaxation at folds (dimensionless c, see _relax_descent) ...
RELAX_START, RELAX_DECREASE, RELAX_INCREASE, RELAX_MIN = 1e-2, 0.3, 4.0, 1e-14
# ... and of the pseudo-transient flow used for the non-conservative force modes.
FLOW_START, FLOW_DECREASE, FLOW_INCREASE = 1e-2, 0.5, 4.0
# Step control: safety factor and the least change of a step.
STEP_SAFETY, STEP_SHRINK_MIN = 0.9, 0.2
# The fold is bracketed to FOLD_SHARE * accuracy * max(u, 1): Pi_ext^inf then moves by
# P du_inf ~ a tenth of accuracy * Pi_ext.
FOLD_SHARE = 0.1
# Target of the extrapolating predictor's miss (max-norm, rotations times H/2; L0): a few
# percent of r0 = 0.4, over which the adhesion changes, keeps Newton at one or two
# corrections per step.
PREDICTOR_MISS = 0.02
# Sections of the thick law must keep cos(theta) above this at adhesion points: the law
# diverges at 90 degrees.
_THICK_MIN_COS = 1e-3

# status codes of _peel
RUNNING, DETACHED_FOLD, DETACHED_FOLD_MOVING, DETACHED_GRADUAL = 0, 1, 2, 3
FAIL_START, FAIL_UMAX, FAIL_STEPS, FAIL_NEWTON, FAIL_RELAX = 4, 5, 6, 7, 8
# ... and of a peel stopped by a signal (:mod:`peelshape.interrupt`): never a result
STOPPED = 9

@kernel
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


@kernel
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


@kernel
def _subst(ab, ag, b, ipiv, kind):
    """Solve with the factors of :func:`_factor` (``b`` overwritten)."""
    if kind == 1:
        return ldlt_subst(ab, b)
    if kind == 2:
        return lu_subst(ab, b, ipiv)
    if kind == 3:
        return lu_subst(ag, b, ipiv)
    return False


@kernel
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


@kernel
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


@kernel
def _record(n_rec, n_shot, u, P, e_int, e_adh, work, branch, q, out):
    """Append an equilibrium state (and the snapshots it reaches) to the records
    ``out = (u, P, Pi_int, Pi_adh, Pi_ext, branch, snapshot lifts asked, snapshot states,
    snapshot lifts)``."""
    out_u, out_P, out_Ei, out_Ea, out_W, out_seg, snap_u, out_snap, out_snap_u = out
    out_u[n_rec] = u
    out_P[n_rec] = P
    out_Ei[n_rec] = e_int
    out_Ea[n_rec] = e_adh
    out_W[n_rec] = work
    out_seg[n_rec] = branch
    while n_shot < snap_u.shape[0] and u >= snap_u[n_shot] - 1e-12:
        out_snap[n_shot, :] = q
        out_snap_u[n_shot] = u
        n_shot += 1
    return n_rec + 1, n_shot


@kernel
def _keep_state(states, i, q):
    """``states[i] = q``, the buffer doubled first when full; returns the buffer."""
    if i >= states.shape[0]:
        grown = np.empty((2 * states.shape[0] + 1, q.shape[0]))
        grown[:states.shape[0]] = states
        states = grown
    states[i, :] = q
    return states


@kernel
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
        if it == max_it or (it >= 2 and res >= prev) or (it >= 4 and res > NEWTON_STALL * prev):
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


@kernel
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


@kernel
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


@kernel
def _relax_descent(qn, model, law, fixed, free, tol, gap_min, thresh, follow, budget,
                   n_newton, n_relax, max_newton, Dg, ab_acc, R_acc, W, stop):
    # acceptance as path._descends: energy down, or unchanged to round-off with the
    # residual down
    """PeelDriver._relax_descent: damped-Newton descent of the total energy from ``qn``
    (updated in place).  Returns ``(done, have_state, Pi_int, Pi_adh, n_newton, n_relax)``;
    ``W.R`` holds the residual at the returned ``qn``.  A stop asked for (``stop[0] != 0``)
    ends it, not done."""
    R, ab, rhs, trial, ipiv, abw, ag, AW = W
    ndof = qn.shape[0]
    o = diag_col(ab)
    if not _admissible(qn, model, law, gap_min):
        return False, False, 0.0, 0.0, n_newton, n_relax
    e_int, e_adh = _relax_start(qn, model, law, Dg, W)
    merit = e_int + e_adh
    c = RELAX_START
    for _ in range(budget):
        if stop[0] != 0:
            break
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


@kernel
def _relax_flow(qn, model, law, fixed, free, tol, gap_min, thresh, follow, budget, easy,
                max_it, n_newton, n_relax, max_newton, Dg, q_old, R_acc, W, stop):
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
    while used < budget and stop[0] == 0:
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


@kernel
def _branch_start(q, u, P, e_int, hist_q, hist_u, hist_P, hist_I):
    """The first state of a branch as the history of the predictor and the step control;
    returns the number of states in it (1)."""
    hist_q[0, :] = q
    hist_u[0] = u
    hist_P[0] = P
    hist_I[0] = e_int
    return 1


@kernel
def _parabola(xs, ys, n, x):
    """The parabola through the last three of the ``n`` points ``(xs, ys)``, at ``x``."""
    x0, x1, x2 = xs[n - 3], xs[n - 2], xs[n - 1]
    return (ys[n - 3] * (x - x1) * (x - x2) / ((x0 - x1) * (x0 - x2))
            + ys[n - 2] * (x - x0) * (x - x2) / ((x1 - x0) * (x1 - x2))
            + ys[n - 1] * (x - x0) * (x - x1) / ((x2 - x0) * (x2 - x1)))


@kernel
def _predict(q, u_new, qn, hist_q, hist_u, n_hist, extrapolate, model, law, fixed, gap_min,
             prescribed0, W):
    """Start of Newton at ``u_new`` into ``qn``: the polynomial through the ``n_hist`` states
    of the branch (``extrapolate``, two or more states), else the tangent response.  Returns
    whether an admissible start was found and whether a solve was spent."""
    ndof = q.shape[0]
    solved = False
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
        have = True
    else:
        solved = True
        have = _tangent_predictor(q, u_new - hist_u[n_hist - 1], qn, model, law, fixed,
                                  gap_min, W)
    if have:
        qn[PRESCRIBED] = prescribed0 + u_new
        if not _admissible(qn, model, law, gap_min):
            rhs = W[2]
            for i in range(ndof):
                rhs[i] = qn[i] - q[i]
            have = _guarded(q, rhs, qn, model, law, gap_min)
    return have, solved


@kernel(nogil=True)
def _peel(q_ref, model, law, fixed, fopt, iopt, contact_energy, snap_u,
          out_u, out_P, out_Ei, out_Ea, out_W, out_seg, out_snap, out_snap_u, out_rel_u,
          out_rel_E, counters, floats, keep, stop):
    """Run the peel.  Returns ``(status code, states)``; the equilibrium states go to the
    ``out_*`` arrays (lift, force, Pi_int, Pi_adh, Pi_ext, branch number), the snaps to
    ``out_rel_u``, ``out_rel_E`` (lift and released energy).  With ``keep`` the full state of
    every recorded equilibrium is kept: ``states[i]`` (shape (>= n_records, ndof), a buffer
    that doubles when full) is the state of record ``i``; without, ``states`` is empty.
    ``stop`` (1 element, :data:`peelshape.interrupt.STOP`): the peel ends with
    :data:`STOPPED` before the next load step (or relaxation iteration) once it is non-zero;
    the GIL is released meanwhile, so that another thread can set it.

    fopt = (du_max, growth, tolerance, gap_min, u_max, detach_fraction, extrapolate (0/1),
            follow_final_snap (0/1), accuracy)
    iopt = (easy_iterations, max_iterations, max_steps, max_newton, relax_iterations,
            extrapolation_points)
    counters (out) = (n_records, n_steps, n_snaps, n_newton, n_relax, landing, n_snapshots,
                      n_rejected, n_failed, failed_iterations)
    floats (out) = (external_work, u_detach)
    """
    du_max, growth, tol, gap_min, u_max, detach = (fopt[0], fopt[1], fopt[2], fopt[3],
                                                   fopt[4], fopt[5])
    extrapolate = fopt[6] != 0.0
    follow = fopt[7] != 0.0
    accuracy = fopt[8]
    easy, max_it, max_steps, max_newton, relax_budget = (iopt[0], iopt[1], iopt[2], iopt[3],
                                                         iopt[4])
    symmetric = int(law[3]) == 0        # potential forces: symmetric tangent, stored energy
    ndof = q_ref.shape[0]
    free = np.ones(ndof, np.bool_)
    for j in fixed:
        free[j] = False
    q = q_ref.copy()
    qn = np.empty(ndof)
    Dg = np.empty(ndof)
    q_old = np.empty(ndof)
    q_pred = np.empty(ndof)
    n_pts = iopt[5]
    hist_q = np.empty((n_pts, ndof))
    hist_u = np.empty(n_pts)
    hist_P = np.empty(n_pts)        # P and Pi_int of the branch's states (step control)
    hist_I = np.empty(n_pts)
    # the tangent in symmetric storage for the potential forces (LDL^T, with a general band
    # for the LU fallback), in general storage otherwise
    nb = NSYM if symmetric else NROWS
    ab_acc = np.empty((ndof, nb))
    R_acc = np.empty(ndof)
    W = (np.empty(ndof), np.empty((ndof, nb)), np.empty(ndof), np.empty(ndof),
         np.empty(ndof, np.int64), np.empty((ndof, nb)),
         np.empty((ndof if symmetric else 1, NROWS)), workspace(model))
    R = W[0]
    out = (out_u, out_P, out_Ei, out_Ea, out_W, out_seg, snap_u, out_snap, out_snap_u)
    n_rec = 0
    n_steps = 0
    n_snaps = 0
    n_newton = 0
    n_relax = 0
    n_rejected = 0
    n_failed = 0
    failed_its = 0
    landing = -1
    n_shot = 0
    seg = 0
    u_detach = np.nan
    thresh = detach * contact_energy
    e_tol = accuracy * contact_energy       # the energy-balance defect allowed per step
    fold_tol = FOLD_SHARE * accuracy        # the fold's bracket, relative to u
    prescribed0 = q_ref[PRESCRIBED]
    states = np.empty((64 if keep else 0, ndof))

    ok, it, e_int, e_adh, n_newton = _newton(q, model, law, fixed, free, tol, max_it,
                                             gap_min, n_newton, max_newton, W)
    if not ok:
        counters[0] = n_rec
        counters[3] = n_newton
        return FAIL_START, states
    u = 0.0
    E0 = e_int + e_adh
    E = E0
    P = R[PRESCRIBED]
    released = 0.0          # energy released at the snaps so far
    work = 0.0              # Pi_ext: from the state (potential) or the trapezoid rule
    slope = np.nan          # dP/du of the last step (defect estimate, non-conservative)
    n_rec, n_shot = _record(n_rec, n_shot, u, P, e_int, e_adh, work, seg, q, out)
    if keep:
        states = _keep_state(states, n_rec - 1, q)
    n_hist = _branch_start(q, u, P, e_int, hist_q, hist_u, hist_P, hist_I)
    P_scale = abs(P)
    I_scale = e_int
    du = du_max
    u_hi = np.inf           # the lift of the last failed step (the fold's bracket)
    h_half = 0.5 * model[7].max() if model[7].shape[0] > 0 else 1.0   # rotation -> length
    status = RUNNING
    while status == RUNNING:
        if stop[0] != 0:
            status = STOPPED
            break
        if n_steps >= max_steps:
            status = FAIL_STEPS
            break
        if u >= u_max:
            status = FAIL_UMAX
            break
        n_steps += 1
        if u + du > u_max:
            du = u_max - u          # the budget's lift is reached, not overshot
        u_new = u + du
        n_used = n_hist
        have, solved = _predict(q, u_new, qn, hist_q, hist_u, n_hist, extrapolate, model,
                                law, fixed, gap_min, prescribed0, W)
        if solved:
            n_newton += 1
            if n_newton > max_newton:
                status = FAIL_NEWTON
                break
        ok = False
        if have:
            q_pred[:] = qn
            before = n_newton
            ok, it, e_int, e_adh, n_newton = _newton(qn, model, law, fixed, free, tol,
                                                     max_it, gap_min, n_newton, max_newton,
                                                     W)
            if n_newton > max_newton:
                status = FAIL_NEWTON
                break
            if not ok:
                n_failed += 1
                failed_its += n_newton - before
        if ok:
            P_new = R[PRESCRIBED]
            E_new = e_int + e_adh
            trap = 0.5 * du * (P + P_new)
            if symmetric:
                defect = abs(E_new - E - trap)
            elif math.isfinite(slope):
                # trapezoid error ~ du^3 |P''| / 12, P'' from the last two slopes
                defect = du * du * abs((P_new - P) / du - slope) / 6.0
            else:
                defect = 0.0
            ratio = defect / e_tol
            if ratio > 1.0 and du > fold_tol * max(u, 1.0):
                # too long for the accuracy asked (or a branch jumped over a snap): shorter
                n_rejected += 1
                du *= max(STEP_SHRINK_MIN, STEP_SAFETY * ratio ** (-1.0 / 3.0))
                continue
            # the curves P(u), Pi_int(u) resolved for their maxima: the miss of the parabola
            # through the last three states (~ du^3 times the third derivative) against
            # accuracy times their largest value so far
            if n_hist >= 3:
                mP = abs(P_new - _parabola(hist_u, hist_P, n_hist, u_new))
                mI = abs(e_int - _parabola(hist_u, hist_I, n_hist, u_new))
                ratio = max(ratio, mP / (accuracy * P_scale), mI / (accuracy * I_scale))
            slope = (P_new - P) / du
            q[:] = qn
            u = u_new
            if symmetric:
                work = E_new - E0 + released
            else:
                work += trap
            P = P_new
            E = E_new
            n_rec, n_shot = _record(n_rec, n_shot, u, P, e_int, e_adh, work, seg, q, out)
            if keep:
                states = _keep_state(states, n_rec - 1, q)
            if n_hist == n_pts:
                for a in range(n_pts - 1):
                    hist_q[a, :] = hist_q[a + 1]
                    hist_u[a] = hist_u[a + 1]
                    hist_P[a] = hist_P[a + 1]
                    hist_I[a] = hist_I[a + 1]
                n_hist = n_pts - 1
            hist_q[n_hist, :] = q
            hist_u[n_hist] = u
            hist_P[n_hist] = P
            hist_I[n_hist] = e_int
            n_hist += 1
            if abs(P) > P_scale:
                P_scale = abs(P)
            if e_int > I_scale:
                I_scale = e_int
            if abs(e_adh) < thresh:
                status = DETACHED_GRADUAL
                u_detach = u
                break
            f = STEP_SAFETY * ratio ** (-1.0 / 3.0) if ratio > 0.0 else growth
            # ... and keep the predictor's miss near PREDICTOR_MISS, so that Newton needs one
            # or two corrections: its error grows like du^(states used)
            miss = 0.0
            for i in range(ndof):
                d = abs(qn[i] - q_pred[i]) if i % 3 != 2 else h_half * abs(qn[i] - q_pred[i])
                if d > miss:
                    miss = d
            if extrapolate and n_used >= 2 and miss > 0.0:
                f = min(f, STEP_SAFETY * (PREDICTOR_MISS / miss) ** (1.0 / n_used))
            if it > easy:
                f = min(f, 1.0)
            du = min(du * max(STEP_SHRINK_MIN, min(f, growth)), du_max)
            continue
        else:
            # Newton failed: halve the step; the fold is reached when the step is below
            # FOLD_SHARE * accuracy * max(u, 1), having failed there
            u_hi = u_new
            du *= 0.5
            if du >= fold_tol * max(u, 1.0):
                continue
        # ---- fold: no equilibrium on this branch beyond u (bracket [u, u_hi]) ----
        u_snap = u_hi if u_hi < np.inf else u + 2.0 * du
        u_fold = 0.5 * (u + u_snap)
        qn[:] = q
        qn[PRESCRIBED] = prescribed0 + u_snap
        if symmetric:
            done, have_state, e_int, e_adh, n_newton, n_relax = _relax_descent(
                qn, model, law, fixed, free, tol, gap_min, thresh, follow, relax_budget,
                n_newton, n_relax, max_newton, Dg, ab_acc, R_acc, W, stop)
        else:
            done, have_state, e_int, e_adh, n_newton, n_relax = _relax_flow(
                qn, model, law, fixed, free, tol, gap_min, thresh, follow, relax_budget,
                easy, max_it, n_newton, n_relax, max_newton, Dg, q_old, R_acc, W, stop)
        if n_newton > max_newton:
            status = FAIL_NEWTON
            break
        # the branch's work up to the fold (P held over the last sub-bracket)
        work_fold = work + P * (u_fold - u)
        if have_state and abs(e_adh) < thresh:
            status = DETACHED_FOLD if done else DETACHED_FOLD_MOVING
            u_detach = u_fold
            work = work_fold
            if follow:
                landing = n_rec
                n_rec, n_shot = _record(n_rec, n_shot, u_snap, R[PRESCRIBED], e_int, e_adh,
                                        work, seg + 1, qn, out)
                if keep:
                    states = _keep_state(states, n_rec - 1, qn)
            break
        if not done:
            status = FAIL_RELAX
            break
        E_new = e_int + e_adh
        # released: the stored energy carried to u_snap along the branch, less the landing's
        rel = E + P * (u_snap - u) - E_new
        out_rel_u[n_snaps] = u_fold
        out_rel_E[n_snaps] = rel
        n_snaps += 1
        released += rel
        seg += 1
        q[:] = qn
        u = u_snap
        P = R[PRESCRIBED]
        E = E_new
        work = E - E0 + released if symmetric else work_fold
        slope = np.nan
        n_rec, n_shot = _record(n_rec, n_shot, u, P, e_int, e_adh, work, seg, q, out)
        if keep:
            states = _keep_state(states, n_rec - 1, q)
        n_hist = _branch_start(q, u, P, e_int, hist_q, hist_u, hist_P, hist_I)
        du = du_max
        u_hi = np.inf
    counters[0] = n_rec
    counters[1] = n_steps
    counters[2] = n_snaps
    counters[3] = n_newton
    counters[4] = n_relax
    counters[5] = landing
    counters[6] = n_shot
    counters[7] = n_rejected
    counters[8] = n_failed
    counters[9] = failed_its
    floats[0] = work
    floats[1] = u_detach
    return status, states


_REASONS = {
    DETACHED_FOLD: "remaining contact snapped off at a fold",
    DETACHED_FOLD_MOVING: ("remaining contact snapped off at a fold (strip still moving when "
                           "the relaxation budget ran out)"),
    DETACHED_GRADUAL: "adhesion fell below the detachment fraction without a fold",
    FAIL_START: "no equilibrium at u = 0",
    FAIL_RELAX: "no equilibrium found after the fold",
}


@dataclass
class PathRecord:
    """Everything the driver records (arrays over the equilibrium states, and counters).

    ``work[i]`` is Pi_ext up to state i, ``branch[i]`` the number of snaps before it;
    ``snaps`` lists ``(u, released energy)`` per partial snap.
    """

    u: np.ndarray
    peel_force: np.ndarray
    internal_energy: np.ndarray
    adhesion_energy: np.ndarray
    work: np.ndarray
    branch: np.ndarray
    snapshots: list
    snaps: list = field(default_factory=list)
    status: str = "running"
    reason: str = ""
    u_detach: float = float("nan")
    n_steps: int = 0
    n_snaps: int = 0
    n_newton: int = 0
    n_relax: int = 0
    n_rejected: int = 0
    n_failed: int = 0           # steps whose Newton solve failed (halved) ...
    n_failed_newton: int = 0    # ... and the iterations they cost
    external_work: float = 0.0
    max_internal_energy: float = 0.0
    max_peel_force: float = 0.0
    landing: int | None = None      # index of the state the final snap landed in
    #: with ``run_peel(..., keep_states=True)``: the state q of every record, shape
    #: (n_records, ndof); None otherwise
    states: np.ndarray | None = None


def _sampled_maximum(u, v, branch, keep):
    """The sampled maximum of ``v`` over the states ``keep`` and, where it is interior (its two
    neighbours kept and on its branch) and the parabola through the three has its vertex
    between them, that vertex: ``(k, None)`` or ``(k, (x0, x1, x2, c1, c2, xv))`` with the
    abscissas relative to ``u[k]`` and ``p(x) = v[k] + c1 x + c2 x^2``."""
    k = int(keep[np.argmax(v[keep])])
    if 0 < k < len(v) - 1 and k - 1 in keep and k + 1 in keep \
            and branch[k - 1] == branch[k] == branch[k + 1]:
        x0, x1, x2 = u[k - 1] - u[k], 0.0, u[k + 1] - u[k]
        y0, y1, y2 = v[k - 1], v[k], v[k + 1]
        # Newton form of the parabola through the three points, its vertex
        d01 = (y1 - y0) / (x1 - x0)
        d12 = (y2 - y1) / (x2 - x1)
        c2 = (d12 - d01) / (x2 - x0)
        if c2 < 0.0:
            c1 = d01 - c2 * (x0 + x1)       # p(x) = y1 + c1 x + c2 x^2 (x1 = 0)
            xv = -c1 / (2.0 * c2)
            if x0 <= xv <= x2:
                return k, (x0, x1, x2, c1, c2, xv)
    return k, None


def refined_maximum(u, v, branch, keep):
    """Largest value of ``v`` over the states ``keep`` (indices), refined by the parabola
    through the sampled maximum and its two neighbours when they lie on the same branch (an
    interior maximum); the sampled value otherwise (a maximum at a branch end, e.g. the fold).
    """
    keep = np.asarray(keep)
    if keep.size == 0:
        return 0.0
    k, vertex = _sampled_maximum(u, v, branch, keep)
    best = float(v[k])
    if vertex is not None:
        _, _, _, c1, c2, xv = vertex
        best = max(best, float(v[k] + c1 * xv + c2 * xv * xv))
    return best


def refined_maximum_weights(u, v, branch, keep):
    """The states and weights of :func:`refined_maximum`: its value is ``sum_i w_i v[k_i]``
    to rounding, and, the lifts ``u`` held fixed, so is its derivative (the vertex of the
    parabola is stationary in its abscissa: ``d/dd max = sum_i L_i(x_v) dv_i/dd``, ``L_i`` the
    Lagrange basis of the three lifts at the vertex).

    Returns
    -------
    (k, w, interior) : (ndarray of int, ndarray of float, bool)
        Indices (1 or 3) and weights; ``interior`` is whether the parabola's vertex was used
        (else ``k`` is the single sampled maximum, e.g. a branch end before a fold).
    """
    keep = np.asarray(keep)
    if keep.size == 0:
        return np.zeros(0, np.int64), np.zeros(0), False
    k, vertex = _sampled_maximum(u, v, branch, keep)
    if vertex is not None:
        x0, x1, x2, c1, c2, xv = vertex
        if v[k] + c1 * xv + c2 * xv * xv >= v[k]:
            w = np.array([(xv - x1) * (xv - x2) / ((x0 - x1) * (x0 - x2)),
                          (xv - x0) * (xv - x2) / ((x1 - x0) * (x1 - x2)),
                          (xv - x0) * (xv - x1) / ((x2 - x0) * (x2 - x1))])
            return np.array([k - 1, k, k + 1]), w, True
    return np.array([k]), np.ones(1), False


def path_maxima(rec):
    """``(Pi_int^max, P_max)`` over the equilibrium states of a record, excluding the state
    the final snap lands in, each refined by :func:`refined_maximum`."""
    keep = [i for i in range(len(rec.u)) if i != rec.landing]
    return (refined_maximum(rec.u, rec.internal_energy, rec.branch, keep),
            refined_maximum(rec.u, rec.peel_force, rec.branch, keep))


def end_dofs(model, end_rotation):
    """The supported dofs of node 0: its position along the pull (dof 1, prescribed: the lift
    u), across it (dof 0: held with frictionless contact, which cannot take a force across the
    pull; free with stiction, so that the end's force is along the pull) and, clamped, its
    rotation (docs/model.md §9)."""
    dofs = [1] if getattr(model, "stiction", 0.0) > 0.0 else [0, 1]
    return np.array(dofs + ([2] if end_rotation == "clamped" else []), np.int64)


def run_peel(model, options, contact_energy, snapshot_u=(), keep_states=False):
    """Peel ``model`` (a :class:`peelshape.fem.model.StripModel`) with the options of a
    :class:`peelshape.simulate.Solver`.  Returns a :class:`PathRecord`.

    With ``keep_states`` the record also carries ``states`` (n_records, ndof), the full state
    of every recorded equilibrium (what the path sensitivities need); the peel itself is the
    same to the bit.

    Raises
    ------
    KeyboardInterrupt
        (:class:`peelshape.interrupt.Terminated` for SIGTERM) when a signal asked the run to
        stop (:func:`peelshape.interrupt.stop_on_signals`): before the peel, or after the
        kernel stopped at its next load step."""
    from ..fem.fast import law_parameters, model_arrays

    arrays = model_arrays(model)
    law = law_parameters(model)
    fixed = end_dofs(model, options.end_rotation)
    tol = options.tolerance * model.force_scale
    fopt = np.array([options.du_max, options.growth, tol, options.gap_guard * model.r_eq,
                     options.u_max, options.detach_fraction,
                     float(options.predictor == "extrapolate"),
                     float(options.follow_final_snap), options.accuracy])
    iopt = np.array([options.easy_iterations, options.max_iterations, options.max_steps,
                     options.max_newton, options.relax_iterations,
                     options.extrapolation_points], np.int64)
    snaps = np.array(sorted(float(s) for s in snapshot_u), float)
    n_max = options.max_steps + 2
    out = [np.zeros(n_max) for _ in range(5)]
    out_seg = np.zeros(n_max, np.int64)
    out_snap = np.zeros((snaps.size, model.ndof))
    out_snap_u = np.zeros(snaps.size)
    out_rel = [np.zeros(n_max) for _ in range(2)]
    counters = np.zeros(10, np.int64)
    floats = np.zeros(2)
    raise_if_stopped()
    with peeling():     # a signal meanwhile sets STOP, which the kernel reads
        status, states = _peel(model.q_ref.copy(), arrays, law, fixed, fopt, iopt,
                               float(contact_energy), snaps, out[0], out[1], out[2], out[3],
                               out[4], out_seg, out_snap, out_snap_u, out_rel[0], out_rel[1],
                               counters, floats, bool(keep_states), STOP)
    raise_if_stopped()  # a stopped peel is no result: the run stops here, at a safe point
    n = int(counters[0])
    n_snaps = int(counters[2])
    rec = PathRecord(out[0][:n].copy(), out[1][:n].copy(), out[2][:n].copy(),
                     out[3][:n].copy(), out[4][:n].copy(), out_seg[:n].copy(),
                     [(float(out_snap_u[j]), out_snap[j].copy()) for j in range(counters[6])],
                     [(float(out_rel[0][j]), float(out_rel[1][j])) for j in range(n_snaps)])
    rec.n_steps, rec.n_snaps, rec.n_newton, rec.n_relax = (int(c) for c in counters[1:5])
    rec.n_rejected = int(counters[7])
    rec.n_failed, rec.n_failed_newton = int(counters[8]), int(counters[9])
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
    if keep_states:
        rec.states = states[:n].copy()
    return rec
