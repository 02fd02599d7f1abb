"""An SQP for one local optimisation, as an ask / tell state machine: Kraft's SLSQP algorithm
with a structured QP.

The problem (in the variables ``y``, the scaled design and any extra variables)::

    minimise    f(y)
    subject to  c(y) <= 0           (nonlinear: volume, humps, objective bounds; from the
                                     evaluation, with their Jacobian)
                A y <= b            (linear, constant, sparse: the curvature pairs)
                lb <= y <= ub       (the box)

The iteration is that of SLSQP (Kraft 1988, the Han-Powell method; nlopt's LD_SLSQP, whose
results the committed studies were computed with): the search direction ``d`` solves the QP ::

    minimise    g^T d + 1/2 d^T B d + mu_QP sum(s)
    subject to  c + J d <= s,  s >= 0,   A (y + d) <= b,   lb <= y + d <= ub

(an inconsistent linearisation is relaxed by the slacks ``s``, their weight raised tenfold
while they are needed, as SLSQP's augmented problem), by
:func:`peelshape.algorithms.qp.solve_qp`; an Armijo line search on the l1 merit ``f + sum_j
mu_j max(c_j, 0)`` with Powell's penalties ``mu_j = max(|lambda_j|, (mu_j + |lambda_j|) / 2)``
(``lambda`` the QP's multipliers) takes ``y + alpha d``, alpha from 1 by quadratic
interpolation (at least a tenth of the last), and accepts the tenth trial in any case;
``B`` is the damped BFGS matrix (Powell's damping, 0.2) of the Lagrangian's Hessian, reset to
the identity when the direction is not one of descent (at most 5 times).

Beyond SLSQP:

- **Structure.** The curvature rows stay sparse and the QP costs a small fraction of a peel
  on every design mesh; nlopt's SLSQP holds them as a dense matrix and its subproblem cost 4x
  the physics at 402 variables (benchmarks/optimiser_overhead.py).
- **Failed evaluations.** A trial whose peel or gradient failed shortens the step
  (``alpha / 2``); a start whose first gradient fails is moved by a small random feasible
  perturbation, at most ``perturbations`` times, then skipped with the reason.
- **Accuracy continuation.** The cost of a peel is a staircase in the design below a level set
  by its accuracy (the load steps and brackets jump with the design). A direction whose
  predicted decrease is below that level cannot be judged; instead of ending there, the
  optimiser moves to the next, tighter accuracy of ``levels`` (the current point is evaluated
  again at it, and B is kept), and ends only at the last one.

The state pickles (checkpoints): a resumed start continues exactly.
"""

from __future__ import annotations

import math
import time
from typing import NamedTuple

import numpy as np
from scipy import sparse

from peelshape.algorithms.qp import solve_qp
from peelshape.algorithms.stationarity import first_order_decrease
from peelshape.algorithms.subproblem import sl1qp_step

__all__ = ["NLPPoint", "SQPSettings", "SQPStart", "feasible_perturbation"]


class NLPPoint(NamedTuple):
    """One evaluation of the NLP at ``y``.

    Attributes
    ----------
    y : ndarray (N,)
    f : float
        Objective (``nan`` if the evaluation failed).
    g : ndarray (N,) or None
        Its gradient (None: no gradient).
    c : ndarray (m,)
        Nonlinear constraints (``<= 0`` feasible).
    J : ndarray (m, N) or None
        Their Jacobian.
    feasible : bool
        The design keeps every constraint the problem checks (volume, curvature, box, the peel
        detached): only such points can be the best.
    approximate : bool
        The gradient holds an approximation (counted).
    cost : float
        What the start's best is chosen by among feasible points (the problem's cost; nan:
        ``f``).
    reason : str
        Why a failed point failed.
    """

    y: np.ndarray
    f: float
    g: np.ndarray | None
    c: np.ndarray
    J: np.ndarray | None
    feasible: bool
    approximate: bool = False
    cost: float = np.nan
    reason: str = ""

    @property
    def has_value(self):
        return math.isfinite(self.f)

    @property
    def has_gradient(self):
        return self.has_value and self.g is not None

    @property
    def rank(self):
        """The value the best is chosen by (``cost``, else ``f``)."""
        return float(self.cost) if math.isfinite(self.cost) else float(self.f)


class SQPSettings(NamedTuple):
    """Options of :class:`SQPStart` (the gradient methods' ``sqp`` options)."""

    #: Evaluations of this start (its budget).
    max_evaluations: int = 200
    #: Ends (at the last accuracy level) when the step, in the scaled design variables (the
    #: box is [0, 1]), is below this, or ...
    xtol: float = 1e-6
    #: ... when the merit changes by less than this times max(|f|, 1).
    ftol_rel: float = 1e-9
    #: Largest step of a design variable (scaled); 1: the box alone limits it.
    radius: float = 1.0
    #: Line search: Armijo's fraction, the least step reduction, the trials per direction.
    armijo: float = 0.1
    alpha_min: float = 0.1
    line_trials: int = 10
    #: Resets of B to the identity (a direction that is not one of descent) before it ends.
    resets: int = 5
    #: The accuracy levels (the peel's ``accuracy``), coarsest first; None: the problem's own.
    levels: tuple = (None,)
    #: The problem's own accuracy (level None), for the noise estimate.
    base_accuracy: float | None = None
    #: The relative noise of the cost at accuracy a is about ``noise_per_accuracy * a``: a
    #: direction whose predicted decrease is below ``noise_margin`` times that moves to the
    #: next level.
    noise_per_accuracy: float = 1e-2
    noise_margin: float = 10.0
    #: Before it ends on a step that predicts nothing, the certificate (the first-order
    #: decrease within ``certificate_radius``) must be below ``stationary_tol``, else B is
    #: reset (:meth:`SQPStart._stalled`).
    certificate_radius: float = 1e-2
    stationary_tol: float = 5e-4
    #: A failed first evaluation is retried at this many random feasible perturbations ...
    perturbations: int = 3
    #: ... of this size (scaled variables), growing 3x per try.
    perturbation: float = 1e-3


def feasible_perturbation(y, A, b, lb, ub, mask, size, rng):
    """A random step of about ``size`` (scaled variables where ``mask``) from ``y`` that keeps
    ``A y <= b`` and the box: the nearest such point to ``y + size * r``, r uniform in
    [-1, 1]^N (a QP). Returns the new point."""
    N = y.size
    r = np.where(mask, rng.uniform(-1.0, 1.0, N), 0.0) * size
    lo = np.maximum(lb - y, np.where(mask, -2.0 * size, 0.0))
    hi = np.minimum(ub - y, np.where(mask, 2.0 * size, 0.0))
    res = solve_qp(np.eye(N), -r, A, b - A @ y, lb=lo, ub=hi)
    d = np.where(mask, res.x, 0.0)
    return np.clip(y + d, lb, ub)


class SQPStart:
    """One start of the SQP (module docstring).

    Parameters
    ----------
    index : int
        The start's number (its reports, its random generator).
    y0 : ndarray (N,)
        Initial point inside the box.
    lb, ub : ndarray (N,)
    A : scipy.sparse matrix (m_lin, N)
    b : ndarray (m_lin,)
    design : ndarray of bool (N,)
        The design variables (``radius`` and the perturbations apply to them); the others are
        extra variables entering f and c linearly.
    settings : SQPSettings
    seed : int or sequence of int
        Seeds the generator of the perturbations (:func:`numpy.random.default_rng`).
    extras : callable or None
        ``extras(point) -> point``: the extra variables' starting values from the first
        evaluation (e.g. t on the highest hump), or None.
    B0 : ndarray (N, N) or None
        The initial quasi-Newton matrix (a warm start: a neighbouring sub-problem's); None:
        the identity.
    initial : NLPPoint or None
        The evaluation at ``y0`` if it is known already (a warm start from a solved
        neighbour: no evaluation is spent on it).
    """

    def __init__(self, index, y0, lb, ub, A, b, design, settings=SQPSettings(), seed=0,
                 extras=None, B0=None, initial=None):
        self.index = int(index)
        self.lb, self.ub = np.array(lb, float), np.array(ub, float)
        self.A = sparse.csr_matrix(A)
        self.b = np.asarray(b, float)
        self.design = np.asarray(design, bool)
        self.s = settings
        self.rng = np.random.default_rng(seed)
        self.extras = extras
        self.y0 = np.asarray(y0, float).copy()
        self.n_eval = 0
        self.level = 0
        self.current = None          # the accepted NLPPoint (with a gradient)
        self.pending = None          # (y, level, kind) asked and not told
        self.search = None           # the line search of the current direction
        self.B = None
        self.mu_qp = 100.0           # weight of the QP's slacks
        self.mu = None               # Powell's penalties of the merit, per constraint
        self.resets = 0
        self.done = False
        self.outcome = None
        self.best = None             # (rank, y, evaluation, level) of the best feasible point
        self.best_point = None
        self.n_failed = 0
        self.n_no_gradient = 0
        self.n_approximate = 0
        self.n_perturbed = 0
        self.n_accepted = 0
        self.initial = None
        self.levels_visited = []
        self.qp_seconds = 0.0
        #: per trial: (value told (nan: none), alpha, predicted decrease, accepted)
        self.trace = []
        self.pending = (self.y0, 0, "initial")
        if B0 is not None:
            self.B = np.array(B0, dtype=float)
        if initial is not None:
            self._tell_known(initial)

    def _tell_known(self, point):
        """The first point's evaluation, known already (not counted as an evaluation)."""
        self.n_eval -= 1
        self.tell(point)

    # ---- requests ---------------------------------------------------------------------

    @property
    def accuracy(self):
        """The accuracy of the current level (None: the problem's own)."""
        return self.s.levels[self.level]

    def ask(self):
        """``(y, accuracy)`` to evaluate next, or None when the start has ended."""
        if self.done:
            return None
        return self.pending[0], self.s.levels[self.pending[1]]

    def _finish(self, result):
        self.done = True
        self.pending = None
        self.outcome = result

    # ---- answers ----------------------------------------------------------------------

    def tell(self, point):
        """The evaluation of the pending point (an :class:`NLPPoint` at its ``y``)."""
        if self.pending is None:
            raise RuntimeError(f"start {self.index}: told a point it did not ask for")
        _, level, kind = self.pending
        self.pending = None
        self.n_eval += 1
        if kind in ("initial", "perturbed") and self.extras is not None:
            point = self.extras(point)          # t from the first evaluation
        if not point.has_value:
            self.n_failed += 1
        elif not point.has_gradient:
            self.n_no_gradient += 1
        if point.approximate and point.has_gradient:
            self.n_approximate += 1
        if point.has_gradient and point.feasible and (
                self.best is None or level > self.best[3] or point.rank < self.best[0]):
            self.best = (point.rank, point.y.copy(), self.n_eval, level)
            self.best_point = point
        if kind == "trial":
            self._tell_trial(point)
        else:
            self._tell_base(point, kind)
        if not self.done and self.n_eval >= self.s.max_evaluations:
            self._finish("maxeval reached")
        if not self.done and self.pending is None:
            self._direction()

    def _tell_base(self, point, kind):
        """The start's first point, a perturbation of it, or the current point at a new
        accuracy level."""
        if point.has_gradient:
            if kind != "level" and self.initial is None:
                self.initial = point.rank
            self.current = point
            self.levels_visited.append(self.level)
            if self.B is None:
                self.B = np.eye(point.y.size)
            if self.mu is None:
                self.mu = np.zeros(len(point.c))
            return
        if kind == "level":
            # the accepted point cannot be evaluated at the tighter accuracy: end at the last
            # level that worked
            self.level -= 1
            self._finish(f"converged at accuracy level {self.level} (the next level's "
                         f"evaluation failed: {point.reason or 'no gradient'})")
            return
        if kind == "initial" and self.initial is None and point.has_value:
            self.initial = point.rank
        # the first gradient failed: a random feasible perturbation, a few times
        if self.n_perturbed >= self.s.perturbations:
            self._finish(f"skipped: no gradient at the start and at {self.n_perturbed} "
                         f"perturbations of it ({point.reason or 'no gradient'})")
            return
        size = self.s.perturbation * 3.0 ** self.n_perturbed
        self.n_perturbed += 1
        y = feasible_perturbation(self.y0, self.A, self.b, self.lb, self.ub, self.design, size,
                                  self.rng)
        self.pending = (y, self.level, "perturbed")

    def merit(self, point, mu=None):
        """``f + sum_j mu_j max(c_j, 0)`` (Powell's penalties)."""
        mu = self.mu if mu is None else mu
        return float(point.f) + float(mu @ np.maximum(point.c, 0.0))

    def _noise(self, point):
        acc = self.accuracy if self.accuracy is not None else self.s.base_accuracy
        if acc is None:
            return 0.0
        return self.s.noise_per_accuracy * acc * max(abs(point.f), 1.0)

    # ---- the direction and its line search ----------------------------------------------

    def _direction(self):
        """The QP's direction at the current point, and the first trial along it."""
        if self.current is None:          # (a perturbation or a level request is pending)
            return
        x = self.current
        t0 = time.perf_counter()
        d, s, lam, self.mu_qp = sl1qp_step(x, self.A, self.b, self.lb, self.ub, self.design,
                                           self.s.radius, self.B, self.mu_qp)
        self.qp_seconds += time.perf_counter() - t0
        # Powell's penalties from the multipliers, then the merit's directional derivative
        # along d (its linearisation)
        self.mu = np.maximum(np.abs(lam), 0.5 * (self.mu + np.abs(lam)))
        viol = np.maximum(x.c, 0.0)
        lin = np.maximum(x.c + (x.J @ d if x.J is not None and len(x.c) else 0.0), 0.0)
        slope = float(x.g @ d) + float(self.mu @ (lin - viol))
        step = float(np.max(np.abs(d[self.design]), initial=0.0))
        noise = self._noise(x)
        if slope >= 0.0:
            # not a direction of descent: SLSQP resets B to the identity
            if step < self.s.xtol or -slope < self.s.noise_margin * noise:
                self._next_level("no direction of descent at this accuracy")
                return
            self.resets += 1
            if self.resets > self.s.resets:
                self._next_level(f"no direction of descent after {self.s.resets} resets of "
                                 "the quasi-Newton matrix")
                return
            self.B = np.eye(x.y.size)
            self._direction()
            return
        tol = self.s.ftol_rel * max(abs(x.f), 1.0)
        if step < self.s.xtol or -slope < tol:
            self._stalled(x, f"the step ({step:.2g}) is below xtol" if step < self.s.xtol
                          else "the predicted decrease is below ftol")
            return
        if -slope < self.s.noise_margin * noise:
            self._stalled(x, "the predicted decrease is below the cost's noise")
            return
        self.search = {"d": d, "lam": lam, "slope": slope, "alpha": 1.0, "trials": 0,
                       "merit0": self.merit(x)}
        self._trial()

    def _stalled(self, x, why):
        """The quasi-Newton step predicts (almost) nothing. If the first-order certificate at
        the point still predicts a decrease above ``stationary_tol``, the matrix B is the
        reason (stiff along the directions of descent, after gradient jumps): start it afresh
        from the identity, at most ``resets`` times in a row; else the point is stationary at
        this accuracy: the next level, or the end."""
        probe = x if self.extras is None else self.extras(x)   # (t without slack)
        if self.resets < self.s.resets and first_order_decrease(
                probe, self.A, self.b, self.lb, self.ub, self.design,
                self.s.certificate_radius,
                float(np.max(self.mu, initial=10.0))) > self.s.stationary_tol:
            self.resets += 1
            self.B = np.eye(x.y.size)
            self._direction()
            return
        self._next_level(why)

    def _trial(self):
        x, ls = self.current, self.search
        y = np.clip(x.y + ls["alpha"] * ls["d"], self.lb, self.ub)
        ls["trials"] += 1
        self.pending = (y, self.level, "trial")

    def _tell_trial(self, point):
        x, ls = self.current, self.search
        alpha, slope = ls["alpha"], ls["slope"]
        h3 = alpha * slope                             # the linear model's change (< 0)
        h1 = self.merit(point) - ls["merit0"] if point.has_value else np.nan
        accept = point.has_gradient and (h1 <= self.s.armijo * h3
                                         or ls["trials"] >= self.s.line_trials)
        self.trace.append((float(point.f), float(alpha), float(-h3), bool(accept)))
        if accept:
            self._update_B(x, point, ls["lam"])
            self.current = point
            self.n_accepted += 1
            self.resets = 0
            self.search = None
            change = abs(h1)
            if change < self.s.ftol_rel * max(abs(x.f), 1.0):
                self._next_level("the merit changes by less than ftol")
            return
        if ls["trials"] >= self.s.line_trials:
            # a direction along which no point has a gradient: start afresh from the identity
            self.search = None
            self.resets += 1
            if self.resets > self.s.resets:
                self._next_level(f"{self.s.line_trials} trials along a direction without a "
                                 "gradient, after resets")
                return
            self.B = np.eye(x.y.size)
            return
        if point.has_value and math.isfinite(h1) and point.has_gradient:
            # quadratic interpolation of the merit along d, at least a tenth of the step
            ls["alpha"] = alpha * max(h3 / (2.0 * (h3 - h1)), self.s.alpha_min)
        else:
            # no value or no gradient there: half the step
            ls["alpha"] = alpha * max(0.5, self.s.alpha_min)
        noise = self._noise(x)
        if point.has_value and abs(h1) < noise and -h3 < self.s.noise_margin * noise:
            self.search = None
            self._next_level("the line search is below the cost's noise")
            return
        self._trial()

    def _update_B(self, x, p, lam):
        """Damped BFGS (Powell, 0.2) on the Lagrangian's gradient (SLSQP's update)."""
        s = p.y - x.y
        if not np.any(s):
            return
        gx = x.g + (x.J.T @ lam if x.J is not None and len(lam) else 0.0)
        gp = p.g + (p.J.T @ lam if p.J is not None and len(lam) else 0.0)
        u = gp - gx
        v = self.B @ s
        h1, h2 = float(s @ u), float(s @ v)
        if h2 <= 0.0:
            return
        if h1 < 0.2 * h2:
            h4 = (h2 - 0.2 * h2) / (h2 - h1)
            u = h4 * u + (1.0 - h4) * v
            h1 = 0.2 * h2
        B = self.B + np.outer(u, u) / h1 - np.outer(v, v) / h2
        self.B = 0.5 * (B + B.T)

    def _next_level(self, why):
        """Move to the next accuracy level (the current point evaluated at it), or end."""
        self.search = None
        if self.level + 1 < len(self.s.levels):
            self.level += 1
            self.resets = 0
            self.pending = (self.current.y, self.level, "level")
        else:
            self._finish(f"converged ({why})")
