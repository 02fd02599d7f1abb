"""Displacement-controlled peel: Newton, step control, folds, snaps and detachment.

The driver follows docs/model.md §2: the left end (node 0) is lifted by ``u`` with its horizontal
position held and its rotation free; each load increment is applied through the tangent
(a predictor that solves for the free dofs with the prescribed increment on the right-hand
side; later steps start from the extrapolated branch), then Newton corrects to a max-norm
residual below ``tolerance``.  A failed step is halved; a step below ``du_min`` marks a fold
of the path, where a relaxation solve (damped Newton descent) finds where the strip lands.  If less than ``detach_fraction`` of the
initial adhesion energy is left there, the strip has detached; otherwise the snap was
partial and the peel goes on from the landed state.

The model is any object with the interface of :class:`peelshape.fem.model.StripModel`
(``evaluate``, ``min_gap``, ``min_cos``, ``q_ref``, ``ndof``, ``r_eq``, ``section_law``).
:mod:`peelshape.solve.fast` is the same algorithm compiled; this driver is its reference.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import lapack, solve_banded

from ..fem.model import BANDWIDTH, apply_dirichlet, band_column

#: Dofs held by the support: x and y of node 0 (y is the prescribed one), and its rotation
#: too when the end is clamped.
END_ROTATIONS = ("free", "clamped")
PREDICTORS = ("extrapolate", "tangent")
#: Largest number of branch states the extrapolating predictor may go through.
MAX_EXTRAPOLATION = 8
PRESCRIBED = 1

# Damping schedule of the relaxation at folds (dimensionless c, see PeelDriver._relax).
RELAX_START, RELAX_DECREASE, RELAX_INCREASE, RELAX_MIN = 1e-2, 0.3, 4.0, 1e-14
# ... and of the pseudo-transient flow used for the non-conservative force modes.
FLOW_START, FLOW_DECREASE, FLOW_INCREASE = 1e-2, 0.5, 4.0

# Sections of the thick law must keep cos(theta) above this at adhesion points: the law
# diverges at 90 degrees (docs/model.md §6, "a trap").
_THICK_MIN_COS = 1e-3


# Newton reuses the factorization of its last tangent (a chord step) while the residual
# contracts at least this much per iteration, and refactors otherwise.
CHORD_CONTRACTION = 0.1


def solve_band_scipy(ab, rhs):
    """Solve a band system with LAPACK ``gbsv`` (partial pivoting)."""
    return solve_banded((BANDWIDTH, BANDWIDTH), ab, rhs, overwrite_ab=True,
                        check_finite=False)


class BandLU:
    """LU factors (LAPACK ``gbtrf``, partial pivoting) of a band matrix, for repeated solves.

    Parameters
    ----------
    ab : ndarray, shape (2 * BANDWIDTH + 1, n)
        The matrix in :func:`scipy.linalg.solve_banded` layout (not modified).
    """

    def __init__(self, ab):
        n = ab.shape[1]
        work = np.zeros((3 * BANDWIDTH + 1, n), order="F")
        work[BANDWIDTH:] = ab
        self.lu, self.piv, info = lapack.dgbtrf(work, BANDWIDTH, BANDWIDTH, overwrite_ab=1)
        self.ok = info == 0 and np.all(np.isfinite(self.lu))

    def solve(self, rhs):
        x, info = lapack.dgbtrs(self.lu, BANDWIDTH, BANDWIDTH, rhs, self.piv)
        if info != 0 or not np.all(np.isfinite(x)):
            raise np.linalg.LinAlgError("band solve failed")
        return x


@dataclass
class PathRecord:
    """Everything the driver records (plain arrays and counters)."""

    u: list
    peel_force: list
    internal_energy: list
    adhesion_energy: list
    snapshots: list
    status: str = "running"
    reason: str = ""
    u_detach: float = float("nan")
    n_steps: int = 0
    n_snaps: int = 0
    n_newton: int = 0
    n_relax: int = 0
    external_work: float = 0.0
    max_internal_energy: float = 0.0
    max_peel_force: float = 0.0
    landing: int | None = None      # index of the state the final snap landed in


def path_maxima(rec):
    """``(Pi_int^max, P_max)`` over the equilibrium states of a record, excluding the state
    the final snap lands in (docs/model.md §2)."""
    keep = [i for i in range(len(rec.u)) if i != rec.landing]
    if not keep:
        return 0.0, 0.0
    return (float(max(rec.internal_energy[i] for i in keep)),
            float(max(rec.peel_force[i] for i in keep)))


def _descends(energy, energy_old, residual, residual_old):
    """Acceptance of a relaxation step: the energy decreases -- or, near rest, where energy
    changes (~ |R|^2 / K) fall below its round-off, it stays within round-off while the
    residual decreases."""
    if energy < energy_old:
        return True
    return (energy <= energy_old + 1e-12 * max(1.0, abs(energy_old))
            and residual < residual_old)


class _Budget(Exception):
    """Raised inside the driver when a budget runs out (never leaves :func:`peel`)."""


class PeelDriver:
    """Runs one peel on a model.

    Parameters
    ----------
    model : StripModel-like
    options : SolverOptions-like
        Attributes ``du_max, du_min, growth, easy_iterations, max_iterations, tolerance,
        gap_guard, u_max, max_steps, max_newton, detach_fraction, relax_iterations``.
    contact_energy : float
        ``w_adh A_c``: the adhesion energy of the fully attached strip (> 0).
    snapshot_u : sequence of float
        Displacements at which to store deformed configurations.
    """

    def __init__(self, model, options, contact_energy, snapshot_u=()):
        self.model = model
        self.opt = options
        self.contact_energy = contact_energy
        self.snapshot_u = sorted(float(s) for s in snapshot_u)
        self.fixed = [0, 1] if options.end_rotation == "free" else [0, 1, 2]
        self.free = np.ones(model.ndof, bool)
        self.free[self.fixed] = False
        self.gap_min = options.gap_guard * model.r_eq
        self.rec = PathRecord([], [], [], [], [])
        self._work, self._landing = 0.0, None

    # -- linear algebra -------------------------------------------------------------------

    def _factor(self, ab, shift=None):
        """Factors of the tangent ``ab`` with Dirichlet rows (``ab`` is not modified)."""
        ab = ab.copy()
        if shift is not None:
            ab[BANDWIDTH] += shift
        F = BandLU(apply_dirichlet(ab, self.fixed))
        if not F.ok:
            raise np.linalg.LinAlgError("singular tangent")
        return F

    def _predictor(self, ab):
        """Free-dof response ``v`` to a unit lift of the prescribed dof (``v[1] = 1``)."""
        i, col = band_column(ab, PRESCRIBED)
        rhs = np.zeros(self.model.ndof)
        rhs[i] = -col
        rhs[self.fixed] = 0.0
        rhs[PRESCRIBED] = 1.0
        return self._factor(ab).solve(rhs)

    def _correction(self, F, R):
        rhs = -R
        rhs[self.fixed] = 0.0
        return F.solve(rhs)

    def _admissible(self, q):
        if not np.all(np.isfinite(q)):
            return False
        if self.model.min_gap(q) < self.gap_min:
            return False
        if self.model.section_law == "thick" and self.model.min_cos(q) < _THICK_MIN_COS:
            return False
        return True

    def _guarded(self, q, dq):
        """Largest step ``q + a dq`` with ``a = 2^-k``, k <= 10, that keeps the gaps guarded."""
        a = 1.0
        for _ in range(11):
            trial = q + a * dq
            if self._admissible(trial):
                return trial
            a *= 0.5
        return None

    def _count(self, n=1):
        self.rec.n_newton += n
        if self.rec.n_newton > self.opt.max_newton:
            raise _Budget(f"Newton budget exhausted ({self.opt.max_newton} iterations)")

    # -- equilibrium solves ---------------------------------------------------------------

    def _newton(self, q, state=None):
        """Newton at fixed prescribed dofs from ``q``.

        After a Newton step the factorization is reused (a chord step) while the residual
        contracts by at least :data:`CHORD_CONTRACTION` per iteration; otherwise the
        current tangent is factored.  Gives up early when the residual stops decreasing
        from the second correction on (a step that will not converge is halved sooner).
        Returns ``(ok, q, iterations, state)`` with ``state = (e_int, e_adh, R, ab)`` at the
        converged point.
        """
        tol = self.opt.tolerance
        prev = np.inf
        F = None
        for it in range(self.opt.max_iterations + 1):
            if state is None:
                state = self.model.evaluate(q)
            e_int, e_adh, R, ab = state
            res = np.abs(R[self.free]).max() if np.all(np.isfinite(R)) else np.inf
            if not np.isfinite(res):
                return False, q, it, None
            if res < tol:
                return True, q, it, state
            if it == self.opt.max_iterations or (it >= 2 and res >= prev):
                break
            self._count()
            if F is None or res > CHORD_CONTRACTION * prev:
                F = self._factor(ab)
            prev = res
            q = self._guarded(q, self._correction(F, R.copy()))
            state = None
            if q is None:
                return False, None, it + 1, None
        return False, q, it, None

    def _predict(self, history, u_new, state):
        """Start of the Newton iteration at ``u_new``.

        ``extrapolate``: the polynomial through the last (up to ``extrapolation_points``)
        equilibrium states of the branch, evaluated at ``u_new`` (no solve; the default 5
        points, quartic, leaves a residual ~20x below the quadratic's and most steps need one
        Newton correction).  ``tangent``, and the
        first step of every branch: the response to the lift through the tangent (a solve
        with the prescribed increment on the right-hand side, docs/model.md §6).
        """
        u_last, q_last = history[-1]
        if self.opt.predictor == "extrapolate" and len(history) >= 2:
            us = [h[0] for h in history]
            qp = np.zeros_like(q_last)
            for a, (ua, qa) in enumerate(history):
                w = 1.0
                for b, ub in enumerate(us):
                    if b != a:
                        w *= (u_new - ub) / (ua - ub)
                qp += w * qa
        else:
            self._count()
            ab = state[3] if state[3] is not None else self.model.evaluate(q_last)[3]
            # the solves overwrite their matrix: keep the converged tangent for retries
            qp = self._guarded(q_last, (u_new - u_last) * self._predictor(ab))
            if qp is None:
                return None
        qp[PRESCRIBED] = self.model.q_ref[PRESCRIBED] + u_new
        return qp if self._admissible(qp) else self._guarded(q_last, qp - q_last)

    def _relax(self, q, u_target):
        """Where the strip lands after a fold, at fixed ``u``: :meth:`_relax_descent` for the
        conservative ``potential`` forces, :meth:`_relax_flow` for the others."""
        if self.model.contact_forces == "potential":
            return self._relax_descent(q, u_target)
        return self._relax_flow(q, u_target)

    def _relax_start(self, q, u_target):
        """``(q, state, D)`` at the start of a relaxation: ``q`` moved to ``u_target``, its
        state and the diagonal scaling ``D`` of the damping; ``state`` is None if that ``q``
        is not admissible."""
        q = q.copy()
        q[PRESCRIBED] = self.model.q_ref[PRESCRIBED] + u_target
        if not self._admissible(q):
            return q, None, None
        state = self.model.evaluate(q)
        D = np.abs(state[3][BANDWIDTH]).copy()
        D[D == 0] = 1.0
        return q, state, D

    def _relax_flow(self, q, u_target):
        """Backward-Euler steps of the gradient flow ``D dq/dt = -R(q)``.

        Each pseudo step solves ``R(q) + c D (q - q_old) = 0`` by Newton; ``c`` halves after
        an easy pseudo step and grows fourfold after a failed one.  Needs no merit function,
        so it serves the non-conservative force modes (slower than the descent).
        Returns ``(done, q, state)`` like :meth:`_relax_descent`.
        """
        q, state, D = self._relax_start(q, u_target)
        if state is None:
            return False, q, None
        c, tol = FLOW_START, self.opt.tolerance
        q_old, used = q, 0
        while used < self.opt.relax_iterations:
            qk, ok = q_old.copy(), False
            for it in range(self.opt.max_iterations + 8):
                e_int, e_adh, R, ab = state = self.model.evaluate(qk)
                if not np.all(np.isfinite(R)):
                    break
                r = R + c * D * (qk - q_old)
                if np.abs(r[self.free]).max() < tol:
                    ok = True
                    break
                self._count()
                self.rec.n_relax += 1
                used += 1
                qk = self._guarded(qk, self._correction(self._factor(ab, shift=c * D), r))
                if qk is None:
                    break
            if not ok:
                c *= FLOW_INCREASE
                state = self.model.evaluate(q_old)
                continue
            q_old = qk
            if np.abs(R[self.free]).max() < tol:
                return True, qk, state
            if not self.opt.follow_final_snap and self._detached(e_adh):
                return True, qk, state
            if it <= self.opt.easy_iterations:
                c *= FLOW_DECREASE
        return False, q_old, state

    def _relax_descent(self, q, u_target):
        """A damped-Newton (Levenberg-Marquardt) descent of the total energy.

        Steps solve ``(K + c D) dq = -R`` (``D`` the diagonal of the tangent at the start,
        which makes ``c`` dimensionless) and are taken when they decrease the merit
        ``Pi_int + Pi_adh`` (:func:`_descends`); then ``c`` shrinks, else it grows and the
        step is retried.  Far
        from rest this is a short gradient step, near rest Newton.  It ends at an
        equilibrium ``R(q) = 0`` -- or, unless ``follow_final_snap``, as soon as the
        adhesion left falls below the detachment fraction (docs/model.md §2: then the strip has
        detached, and where it comes to rest enters no result).

        Returns ``(done, q, state)`` with ``state`` evaluated at the returned ``q``.
        """
        q, state, D = self._relax_start(q, u_target)
        if state is None:
            return False, q, None
        merit = state[0] + state[1]
        c, tol = RELAX_START, self.opt.tolerance
        for _ in range(self.opt.relax_iterations):
            e_int, e_adh, R, ab = state
            if not np.all(np.isfinite(R)):
                return False, q, None
            if np.abs(R[self.free]).max() < tol:
                return True, q, state
            if not self.opt.follow_final_snap and self._detached(e_adh):
                return True, q, state
            self._count()
            self.rec.n_relax += 1
            # the solve overwrites its matrix; the tangent at q is needed again on rejection
            trial = self._guarded(q, self._correction(self._factor(ab, shift=c * D),
                                                      R.copy()))
            if trial is not None:
                st = self.model.evaluate(trial)
                m = st[0] + st[1]
                if np.all(np.isfinite(st[2])) and _descends(
                        m, merit, np.abs(st[2][self.free]).max(),
                        np.abs(R[self.free]).max()):
                    q, state, merit = trial, st, m
                    c = max(c * RELAX_DECREASE, RELAX_MIN)
                    continue
            c *= RELAX_INCREASE
        return False, q, state

    # -- recording ------------------------------------------------------------------------

    def _record(self, u, q, state):
        e_int, e_adh, R, _ = state
        r = self.rec
        r.u.append(u)
        r.peel_force.append(float(R[PRESCRIBED]))
        r.internal_energy.append(e_int)
        r.adhesion_energy.append(e_adh)
        while self.snapshot_u and u >= self.snapshot_u[0] - 1e-12:
            self.snapshot_u.pop(0)
            r.snapshots.append((u, q.copy()))

    def _detached(self, e_adh):
        return abs(e_adh) < self.opt.detach_fraction * self.contact_energy

    # -- the path -------------------------------------------------------------------------

    def run(self):
        """Peel to detachment or failure.  Never raises for a physical failure."""
        rec = self.rec
        try:
            self._run()
        except _Budget as exc:
            rec.status, rec.reason = "failed", str(exc)
        except (FloatingPointError, np.linalg.LinAlgError, ValueError) as exc:
            rec.status, rec.reason = "failed", f"numerical failure: {exc}"
        self._finish()
        return rec

    def _run(self):
        opt, rec = self.opt, self.rec
        q = self.model.q_ref.copy()
        ok, q, it, state = self._newton(q)
        if not ok:
            rec.status, rec.reason = "failed", "no equilibrium at u = 0"
            return
        u = 0.0
        self._record(u, q, state)
        history = [(u, q)]          # equilibrium states of the current branch
        du = opt.du_max
        while True:
            if rec.n_steps >= opt.max_steps:
                raise _Budget(f"step budget exhausted ({opt.max_steps} steps)")
            if u >= opt.u_max:
                raise _Budget(f"u exceeded u_max = {opt.u_max} before detachment")
            rec.n_steps += 1
            qn = self._predict(history, u + du, state)
            ok = False
            if qn is not None:
                ok, qn, it, st = self._newton(qn)
            if ok:
                P_prev = rec.peel_force[-1]
                q, state, u = qn, st, u + du
                self._record(u, q, state)
                history = (history + [(u, q)])[-opt.extrapolation_points:]
                self._work += 0.5 * du * (P_prev + rec.peel_force[-1])
                if self._detached(state[1]):
                    rec.status, rec.u_detach = "detached", u
                    rec.reason = "adhesion fell below the detachment fraction without a fold"
                    break
                if it <= opt.easy_iterations:
                    du = min(du * opt.growth, opt.du_max)
                continue
            du *= 0.5
            if du >= opt.du_min:
                continue
            # Fold: no equilibrium on this branch just beyond u.  Let the strip snap.
            u_snap = u + opt.du_min
            conv, ql, stl = self._relax(q, u_snap)
            if stl is not None and self._detached(stl[1]):
                rec.status, rec.u_detach = "detached", u_snap
                rec.reason = ("remaining contact snapped off at a fold" if conv else
                              "remaining contact snapped off at a fold (strip still moving "
                              "when the relaxation budget ran out)")
                if opt.follow_final_snap:
                    # the landed state is recorded but enters neither maximum
                    self._landing = len(rec.u)
                    self._record(u_snap, ql, stl)
                break
            if not conv:
                rec.status = "failed"
                rec.reason = f"no equilibrium found after the fold at u = {u:.6g}"
                break
            rec.n_snaps += 1
            q, state, u = ql, stl, u_snap
            self._record(u, q, state)
            history = [(u, q)]
            du = opt.du_max

    def _finish(self):
        rec = self.rec
        rec.external_work = self._work
        rec.landing = self._landing
        rec.max_internal_energy, rec.max_peel_force = path_maxima(rec)
        if rec.status == "running":
            rec.status = "failed"
            rec.reason = rec.reason or "stopped"
