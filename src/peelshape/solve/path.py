"""Displacement-controlled peel: Newton, step control, folds, snaps and detachment.

The driver follows SPEC §2: the left end (node 0) is lifted by ``u`` with its horizontal
position held and its rotation free; each load increment is applied through the tangent
(a predictor that solves for the free dofs with the prescribed increment on the right-hand
side), then Newton corrects to a max-norm residual below ``tolerance``.  A failed step is
halved; a step below ``du_min`` marks a fold of the path, where a pseudo-transient
relaxation solve finds where the strip lands.  If less than ``detach_fraction`` of the
initial adhesion energy is left there, the strip has detached; otherwise the snap was
partial and the peel goes on from the landed state.

The model is any object with the interface of :class:`peelshape.fem.model.StripModel`
(``evaluate``, ``min_gap``, ``min_cos``, ``q_ref``, ``ndof``, ``r_eq``, ``section_law``);
``solve_band(ab, rhs)`` solves a band system.  Both are swapped by the fast path.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import solve_banded

from ..fem.model import BANDWIDTH, apply_dirichlet, band_column

#: Dofs held by the support: x and y of node 0 (y is the prescribed one), and its rotation
#: too when the end is clamped.
END_ROTATIONS = ("free", "clamped")
PRESCRIBED = 1

# Sections of the thick law must keep cos(theta) above this at adhesion points: the law
# diverges at 90 degrees (SPEC §8, "a trap").
_THICK_MIN_COS = 1e-3


def solve_band_scipy(ab, rhs):
    """Solve a band system with LAPACK ``gbsv`` (partial pivoting)."""
    return solve_banded((BANDWIDTH, BANDWIDTH), ab, rhs, overwrite_ab=True,
                        check_finite=False)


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
    solve_band : callable
        ``solve_band(ab, rhs) -> x``; may overwrite ``ab``.
    """

    def __init__(self, model, options, contact_energy, snapshot_u=(), solve_band=None):
        self.model = model
        self.opt = options
        self.contact_energy = contact_energy
        self.snapshot_u = sorted(float(s) for s in snapshot_u)
        self.solve_band = solve_band or solve_band_scipy
        self.fixed = [0, 1] if options.end_rotation == "free" else [0, 1, 2]
        self.free = np.ones(model.ndof, bool)
        self.free[self.fixed] = False
        self.gap_min = options.gap_guard * model.r_eq
        self.rec = PathRecord([], [], [], [], [])
        self._work, self._landing = 0.0, None

    # -- linear algebra -------------------------------------------------------------------

    def _predictor(self, ab):
        """Free-dof response ``v`` to a unit lift of the prescribed dof (``v[1] = 1``)."""
        i, col = band_column(ab, PRESCRIBED)
        rhs = np.zeros(self.model.ndof)
        rhs[i] = -col
        rhs[self.fixed] = 0.0
        rhs[PRESCRIBED] = 1.0
        return self.solve_band(apply_dirichlet(ab, self.fixed), rhs)

    def _correction(self, ab, R, shift=None):
        rhs = -R
        rhs[self.fixed] = 0.0
        if shift is not None:
            ab[BANDWIDTH] += shift
        return self.solve_band(apply_dirichlet(ab, self.fixed), rhs)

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

        Returns ``(ok, q, iterations, state)`` with ``state = (e_int, e_adh, R, ab)`` at the
        converged point (tangent included, for the next predictor).
        """
        tol = self.opt.tolerance
        for it in range(self.opt.max_iterations + 1):
            if state is None:
                state = self.model.evaluate(q)
            e_int, e_adh, R, ab = state
            res = np.abs(R[self.free]).max() if np.all(np.isfinite(R)) else np.inf
            if not np.isfinite(res):
                return False, q, it, None
            if res < tol:
                return True, q, it, state
            if it == self.opt.max_iterations:
                break
            self._count()
            dq = self._correction(ab, R.copy())
            q = self._guarded(q, dq)
            state = None
            if q is None:
                return False, None, it + 1, None
        return False, q, self.opt.max_iterations, None

    def _relax(self, q, u_target):
        """Pseudo-transient relaxation at fixed ``u``: where the strip lands after a fold.

        Backward-Euler steps of the gradient flow ``D dq/dt = -R(q)``: each pseudo step
        solves ``R(q) + c D (q - q_old) = 0`` by Newton (``D`` the diagonal of the tangent
        at the start, which makes ``c`` dimensionless).  ``c`` halves after an easy pseudo
        step and grows fourfold after a failed one, so the flow speeds up as the strip comes
        to rest, and it ends at an equilibrium ``R(q) = 0``.
        Returns ``(converged, q, state)``; ``state`` is evaluated at the last ``q``.
        """
        q = q.copy()
        q[PRESCRIBED] = self.model.q_ref[PRESCRIBED] + u_target
        if not self._admissible(q):
            return False, q, None
        state = self.model.evaluate(q)
        D = np.abs(state[3][BANDWIDTH]).copy()
        D[D == 0] = 1.0
        c, tol = 1e-2, self.opt.tolerance
        q_old = q
        used = 0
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
                dq = self._correction(ab, r, shift=c * D)
                qk = self._guarded(qk, dq)
                if qk is None:
                    break
            if not ok:
                c *= 4.0
                state = self.model.evaluate(q_old)
                continue
            q_old = qk
            if np.abs(R[self.free]).max() < tol:
                return True, qk, state
            if it <= self.opt.easy_iterations:
                c *= 0.5
        return False, q_old, state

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
        du = opt.du_max
        while True:
            if rec.n_steps >= opt.max_steps:
                raise _Budget(f"step budget exhausted ({opt.max_steps} steps)")
            if u >= opt.u_max:
                raise _Budget(f"u exceeded u_max = {opt.u_max} before detachment")
            rec.n_steps += 1
            self._count()
            v = self._predictor(state[3])
            qn = self._guarded(q, du * v)
            ok = False
            if qn is not None:
                qn[PRESCRIBED] = self.model.q_ref[PRESCRIBED] + u + du
                ok, qn, it, st = self._newton(qn)
            if ok:
                P_prev = rec.peel_force[-1]
                q, state, u = qn, st, u + du
                self._record(u, q, state)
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
            du = opt.du_max

    def _finish(self):
        rec = self.rec
        rec.external_work = self._work
        landing = self._landing
        e = np.asarray(rec.internal_energy)
        if landing is not None:
            e = np.delete(e, landing)
        rec.max_internal_energy = float(e.max()) if e.size else 0.0
        if rec.status == "running":
            rec.status = "failed"
            rec.reason = rec.reason or "stopped"
