"""Design sensitivities of one peel: gradients of its outputs along the equilibrium path.

The outputs of :func:`peelshape.solve.driver.run_peel` (``keep_states=True``) are
differentiated with respect to the nodal design ``d = (H_1..H_n, W_1..W_n)`` of a strip given
by nodal values, for the conservative (``potential``) contact forces.  The state-level
partials come from :mod:`peelshape.fem.sensitivity`; this module adds what the path needs.
Notation: ``R(q, d)`` the residual, ``K = dR/dq`` (free-free block ``K_ff``), ``b = K_f,y0``
its column of the prescribed dof ``y_0 = r_eq + H(0)/2 + u``; "at fixed lift" means ``u``
held while ``y_0`` moves with ``H(0)`` (the ``fixed_lift`` terms of the state partials).

Terms
-----
**External work** ``Pi_ext^inf = sum_branches [E(end) - E(start)] + sum_snaps P (u_s - u_b)``
(the driver's bookkeeping, ``E = Pi_int + Pi_adh``).  Its gradient:

- each branch end/start at fixed lift: ``dE/dd = partial E/partial d`` at the converged state
  (envelope theorem, no solve): the state ``u = 0``, the landing state of each partial snap;
- each fold (a partial snap or the final one) by its refined fold state
  (:func:`refine_fold`): ``dE_f/dd = partial E/partial d + P_f du_f/dd``, with the location
  ``du_f/dd = -(phi^T dR/dd) / (phi^T b)``, ``K_ff phi = 0``; the landing state moves with the
  fold: ``- P_land du_f/dd``.  Together: each partial snap adds
  ``(P_before - P_after) du_s/dd``, the final fold ``P_f du_f/dd``;
- snaps without a limit point get the envelope terms only: those that release no energy and
  drop no force (``released < SPURIOUS_SNAP * Pi_c`` and ``|P_before - P_after| <
  SPURIOUS_JUMP * max P``: a Newton failure next to a fold whose relaxation lands on the next
  micro-fold's sheet, see below; at accuracy 1e-7 the driver counts 10-30 of them within 1e-5
  in u of the final fold, 18 on the reference strip dropping 8.7e-7 max P together; their
  location weight ``P_before - P_after`` ~ 0; a snap releasing 1.3e-9 Pi_c can drop the force
  by 1.2e-3 max P: benchmark IV/II at 90 degrees with stiction, accuracy 1e-5, whose location
  term is 4e-3 of dPi_ext and which the released energy alone called spurious), and those
  whose branch has no fold within their bracket (a Newton failure of coarse steps on a branch
  that goes on, its relaxation landing back on it: a perturbed A.1 design at accuracy 1e-3
  has two, releasing 2e-4 and 4e-4, that are absent at accuracy 1e-7).

**The fold** is refined for the sensitivities, not taken at the last recorded state: there
``u_f - u_last`` is up to the bracket ``accuracy * max(u, 1) / 10``, and the last state's
tangent ``dq/du`` used as the null vector gives ``du_f/dd`` with an ``O(sqrt(u_f - u_last))``
error of large constant: on the reference strip at accuracy 1e-3 (``u_f - u_last`` = 1.7e-3)
it is off by 100 % (max-norm, relative).  :func:`refine_fold` parametrises the branch by
``a = l^T (q - q_last)`` (``l`` the unit tangent at the last state; the bordered Jacobian
``[[K_ff, b], [l^T, 0]]`` is regular through the fold), continues in ``a`` until ``du/da``
changes sign and brackets its zero (regula falsi) with Newton at each ``a``: ``|du/da| <
1e-10`` at the fold, ``K_ff phi = 0`` to 1e-9 relative, and ``du_f/dd`` from peels at accuracy
1e-3, 1e-5 and 1e-7 agrees to 6e-7.  At tight accuracies the driver's final detachment breaks
into 10-30 micro-folds (an element-scale effect: sheets of the path within 1e-5 in u of the
first fold, each releasing < 1e-12); the refinement finds the first, where the branch from
the last states ends.  Differences of peels at accuracy 1e-7 follow the last one: that is the
floor of ~1e-5 (relative to ``sum_i |g_i v_i|``) of the check against them, against ~1e-7 for
the differences of the located values.

**Maxima** ``Pi_int^max`` and ``P_max``: the driver's value is the vertex of the parabola
through the sampled maximum and its neighbours (:func:`~peelshape.solve.driver.refined_maximum`).
Interior: the gradient is ``dv/dd`` at fixed lift at the maximiser (envelope in u),
``partial v/partial d - lambda^T dR/dd`` with ``K_ff lambda = partial v/partial q`` (one adjoint
solve; for P, ``lambda = -dq/du``).  The maximiser is located to round-off
(:func:`refine_interior_maximum`: ``dv/du = 0`` by Newton/secant steps in u, equilibrium
solves), among every sampled local maximum within :data:`MAX_CANDIDATES` of the largest (the
benchmark V/IV has two humps of Pi_int 3.3e-6 apart, which the default accuracy orders
wrongly) and, with ``scan_maxima=True`` (off by default: an optimiser needs the gradient of
the value the peel reports, the samples' maximum), every maximum between the samples above
that level that their slopes reveal
(:func:`interior_maxima`: a slope sign change + to -, or a pair of extrema of the Hermite
cubic through two samples' values and slopes; with stiction Pi_int wiggles along a flat top
on the scale of the adhesion points: benchmark II/III at 90 degrees has two humps 3.4e-8 apart
whose lower one the samples show, so that the located value jumped by 6e-7 with the design's
sampling).  Humps that neither show are missed: with stiction at accuracy 1e-3 the benchmark
IV/II at 90 degrees has 13 local maxima of Pi_int 0.32 L0 apart in u and the located maximum
is 5.4e-5 below the largest of a scan of 600 equilibria (docs/model.md §9).  The
alternative, the parabola's Lagrange weights at the vertex applied to the three sampled
states' gradients (``refine_maxima=False``, the derivative of the driver's value
at its fixed lifts), is off by 1.4e-2 (Pi_int) and 4e-2 (P) on the reference strip at accuracy
1e-3: the gradient at fixed lift varies along the flat top faster than the value.  A maximum at
a branch end before a fold (the maximum of ``Pi_int`` sits at the fold when ``Pi_int`` still
rises there, as ``sqrt(u_f - u)``): the value converges to ``v(q_f)`` and its gradient is the
fold state's total derivative (:func:`fold_state_derivative`), checked against refined folds of
perturbed designs to 1e-6.  Where two maxima are equal the maximum is not differentiable (a
kink): the gradient is that of the larger located one (benchmark V/IV: differences with steps
>= 1e-5 cross the switch and disagree by O(1); with steps of 1e-6 .. 1e-7, below it, the
located maximum's differences agree to 4e-8 in 5 random directions).

**u_inf**: the fold location ``du_f/dd``.  Gradual detachment (no fold): the driver's
``u_inf`` is its first state past ``Pi_adh = -detach_fraction * Pi_c`` (a step-resolution
value, piecewise constant in the design: finite differences of peels do not converge); the
gradient is that of the crossing itself, located by Newton in u (:func:`locate_crossing`):
``du_inf/dd = -(dPi_adh/dd at fixed lift + detach_fraction dPi_c/dd) / (dPi_adh/du)`` (one
adjoint solve; the lift tangent), and ``Pi_ext^inf`` gets ``P du_inf/dd``; a maximum at the path's end likewise
``dv/dd + (dv/du) du_inf/dd``.  Checked against the located crossing of perturbed designs.

**Pi_c^inf**: analytic (:func:`peelshape.fem.sensitivity.contact_energy_gradient`).

**Cost** (reference strip, accuracy 1e-3, one core): value + gradient 13.0 ms against 8.3 ms
for the peel alone (1.57x): the kept states, one fold refinement (~15 Newton iterations with
the band LDL^T of the driver), two located maxima (a few equilibrium solves each) and the
compiled state partials.

Neglected
---------
- The step and bracket sequence of the driver (a piecewise-constant function of the design):
  the gradients are those of the converged path (the limit ``accuracy -> 0``: the folds and the
  maxima located to round-off, ``info["located"]`` of :func:`path_sensitivities`), which
  central differences of the located values match to 1e-8 .. 4e-5 (relative to ``sum_i |g_i
  v_i|``: 1e-9 .. 2e-6) and those of peels at accuracy 1e-7 to their noise (1e-5 relative to
  ``sum_i |g_i v_i|``, see benchmarks/gradient_check.py); the value of a peel at accuracy ``a``
  differs from the located one by ``O(a)``.
- Snaps without a limit point (above): their location term, weighted by ``P_before -
  P_after``, is dropped; the driver's released energy there is an artefact of its steps.
- A partial snap releasing less than LOST_FOLD Pi_c whose landing sheet does not reach back
  to the refined fold's lift (a fold of its own inside the driver's bracket; counted in
  ``info["unlanded_snaps"]``): treated as one without a limit point, its location term
  dropped (peels with stiction at accuracy 1e-5 in the peel_direction_polish study meet it;
  failing the gradient instead stopped SLSQP at its start).
- Nothing else: a partial snap's landing state is re-solved at the refined fold's lift (the
  driver lands at its bracket's end) for its envelope term.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import sparse
from scipy.sparse import linalg as sla

from ..fem import fast
from ..fem import sensitivity as fs
from .driver import _factor, _subst, end_dofs

PRESCRIBED = fs.PRESCRIBED
#: A snap releasing less than this times Pi_c, and whose force drops by less than
#: SPURIOUS_JUMP times the largest peel force, is spurious (lands back on its branch).
SPURIOUS_SNAP = 1e-8
#: See SPURIOUS_SNAP: the weight of a snap's location term is its force drop, which stays
#: finite as the energy released (~ drop x the hysteresis width) vanishes.
SPURIOUS_JUMP = 1e-6
#: Snaps this close in u (times max(u, 1)) are one (:func:`snap_clusters`).
SNAP_CLUSTER = 1e-4
#: A snap releasing at least this times Pi_c must have a fold: if none is located the
#: sensitivities fail (RuntimeError) rather than drop its location term.
LOST_FOLD = 1e-3
#: Step (L0, largest displacement) of the central differences of the tangent along the null
#: vector: the adhesion varies over r0 = 0.4; truncation ~ step^2, round-off ~ 1e-16 / step.
FD_STEP = 3e-5
#: Fold refinement: when du/da grows past this times its initial value the branch has turned
#: away from the bordering direction; the continuation restarts along the current tangent,
#: at most MAX_REORIENT times.
REORIENT = 4.0
MAX_REORIENT = 8
#: Longest first step (L0) along the branch's tangent when refining a fold.
MAX_FOLD_STEP = 0.5
#: Sampled local maxima within this fraction of the largest are located before one is chosen.
MAX_CANDIDATES = 1e-3
#: With ``path_sensitivities(..., humps=k)``: the humps of Pi_int(u) returned with their
#: gradients are the sampled local maxima within this fraction of the largest (the k highest).
HUMP_WINDOW = 1e-2
#: Where the Hermite cubic of two samples shows a hidden pair of extrema the slope is also
#: evaluated at this many evenly spaced points between them (:func:`interior_maxima`).
HIDDEN_SCAN = 7
#: The approximations :func:`path_sensitivities` counts in its ``info`` (each makes a gradient
#: approximate, ``grad_status`` 3 of the problems): a real partial snap whose location term is
#: dropped (its fold, or its landing at the fold's lift, not found; below LOST_FOLD Pi_c),
#: among them those whose landing was not found, a maximum between the samples whose
#: bracket lost the branch (``scan_maxima``), a hump of the bound formulation's window left
#: out for want of a gradient.
APPROXIMATIONS = ("dropped_location_terms", "unlanded_snaps", "lost_maxima",
                  "humps_without_gradient")
#: Outputs with a gradient (PeelResult attribute names).
OUTPUTS = ("external_work", "max_internal_energy", "contact_energy", "u_detach",
           "max_peel_force")

__all__ = ["APPROXIMATIONS", "OUTPUTS", "Fold", "PathContext", "Tangent", "equilibrium_at", "fixed_lift_derivative",
           "fold_state_derivative", "path_sensitivities", "peel_force_derivative",
           "refine_fold", "refine_interior_maximum"]


class Tangent:
    """The tangent at a state in symmetric band storage, factorised on the free dofs.

    Parameters
    ----------
    sb : ndarray, shape (ndof, NSYM)
        The band as :func:`peelshape.fem.fast.assemble` returns it (kept unmodified).
    fixed : ndarray of int
        Supported dofs (identity rows in the factorisation).
    """

    def __init__(self, sb, fixed):
        n = sb.shape[0]
        self.sb = sb
        self.fixed = fixed
        self._ab = sb.copy()
        self._ag = np.empty((n, fast.NROWS))
        self._ipiv = np.empty(n, np.int64)
        self._kind = _factor(self._ab, fixed, self._ipiv, np.empty_like(sb), self._ag)
        if self._kind == 0:
            raise RuntimeError("singular tangent")

    def solve(self, v):
        """``x`` (ndof,) with ``K_ff x_f = v_f``, zero on the supported dofs."""
        x = np.array(v, dtype=float)
        x[self.fixed] = 0.0
        if not _subst(self._ab, self._ag, x, self._ipiv, self._kind):
            raise RuntimeError("tangent solve failed")
        return x

    def column(self, j=PRESCRIBED):
        """``K[:, j]`` (ndof,) of the full (unconstrained) tangent."""
        n = self.sb.shape[0]
        out = np.zeros(n)
        for i in range(max(0, j - fast.KL), min(n, j + fast.KL + 1)):
            out[i] = self.sb[min(i, j), abs(i - j)]
        return out

    def matvec(self, v):
        """``K v`` (ndof,) of the full tangent."""
        sb = self.sb
        n = sb.shape[0]
        y = sb[:, 0] * v
        for i in range(1, fast.NSYM):
            y[i:] += sb[:n - i, i] * v[:n - i]
            y[:n - i] += sb[:n - i, i] * v[i:]
        return y

    def sparse(self):
        """The full tangent as a CSC matrix (ndof, ndof)."""
        sb = self.sb
        n = sb.shape[0]
        j = np.repeat(np.arange(n), fast.NSYM)
        i = j + np.tile(np.arange(fast.NSYM), n)
        v = sb.ravel()
        ok = i < n
        i, j, v = i[ok], j[ok], v[ok]
        off = i != j
        return sparse.csc_matrix((np.concatenate([v, v[off]]),
                                  (np.concatenate([i, j[off]]), np.concatenate([j, i[off]]))),
                                 shape=(n, n))


@dataclass
class PathContext:
    """What the path sensitivities need of a model.

    Attributes
    ----------
    arrays, law : tuple
        :func:`peelshape.fem.fast.model_arrays`, :func:`~peelshape.fem.fast.law_parameters`.
    beam : tuple
        ``arrays`` without adhesion points (its residual is ``dPi_int/dq``).
    jac : peelshape.fem.sensitivity.DesignJacobian
    fixed : ndarray of int
        Supported dofs (the prescribed one among them).
    free : ndarray of int, shape (nf,)
        The other dofs.
    y_ref : float
        ``q_ref[PRESCRIBED]`` (``y_0`` at ``u = 0``).
    tol : float
        Newton tolerance (max-norm of the free residual).
    """

    arrays: tuple
    law: tuple
    beam: tuple
    jac: object
    fixed: np.ndarray
    free: np.ndarray
    y_ref: float
    tol: float

    @classmethod
    def of(cls, model, H, W, end_rotation="free", tolerance=4e-8, E=None):
        """The context of a StripModel built from the nodal design ``(H, W)`` (and the nodal
        moduli ``E`` of a graded strip)."""
        arrays = fast.model_arrays(model)
        beam = arrays[:3] + tuple(a[:0].copy() for a in arrays[3:])
        fixed = end_dofs(model, end_rotation)
        free = np.setdiff1d(np.arange(model.ndof), fixed)
        ctx = cls(arrays, fast.law_parameters(model), beam, fs.design_jacobian(model, H, W, E),
                  fixed, free, float(model.q_ref[PRESCRIBED]), tolerance * model.force_scale)
        ctx._work = (fast.workspace(arrays), fast.workspace(beam))
        return ctx

    # -- assembly -------------------------------------------------------------------------

    def assemble(self, q, tangent=True):
        """``(R (ndof,), Tangent or None, Pi_int, Pi_adh)`` at ``q``."""
        n = q.shape[0]
        R = np.empty(n)
        sb = np.empty((n, fast.NSYM))
        e_int, e_adh = fast.assemble(np.ascontiguousarray(q, dtype=float), self.arrays,
                                     self.law, tangent, R, sb, self._work[0])
        return R, (Tangent(sb, self.fixed) if tangent else None), e_int, e_adh

    def beam_residual(self, q):
        """``dPi_int/dq`` (ndof,)."""
        n = q.shape[0]
        R = np.empty(n)
        fast.assemble(np.ascontiguousarray(q, dtype=float), self.beam, self.law, False, R,
                      np.empty((n, fast.NSYM)), self._work[1])
        return R

    def residual_norm(self, R):
        return float(np.max(np.abs(R[self.free])))

    # -- design partials ------------------------------------------------------------------

    def energy_gradient(self, q, P):
        """``dE/dd`` at fixed lift and free dofs (the envelope term), shape (n_var,)."""
        return fs.energy_design_gradient(q, self.arrays, self.law, self.jac, True, reaction=P)

    def residual_gradient(self, q, v, fixed_lift, coupling=None):
        """``v^T dR/dd`` (n_var,), ``v`` (ndof,)."""
        return fs.residual_design_gradient(q, v, self.arrays, self.law, self.jac, fixed_lift,
                                           coupling)

    def internal_energy_partial(self, q):
        """``partial Pi_int / partial d`` at fixed state (the prescribed dof held), (n_var,)."""
        n_el, m = self.arrays[0].shape[0], self.arrays[3].shape[0]
        d_st, d_ref = np.empty((n_el, 3)), np.empty((n_el, 3))
        fs._beam_energy_partials(np.ascontiguousarray(fs.physical(q, self.law), dtype=float),
                                 self.arrays[0], self.arrays[1], self.arrays[2], d_st, d_ref)
        out = np.empty(self.jac.n_var)
        fs.chain_to_design(d_st, d_ref, np.zeros(m), np.zeros(m), self.jac.arrays, out)
        return out

    def adhesion_energy_partial(self, q):
        """``partial Pi_adh / partial d`` at fixed state (the prescribed dof held), (n_var,)."""
        g = fs.energy_design_gradient(q, self.arrays, self.law, self.jac, False)
        return g - self.internal_energy_partial(q)


def _unit(n, i=PRESCRIBED):
    e = np.zeros(n)
    e[i] = 1.0
    return e


# ---------------------------------------------------------------------------------------
# total derivatives at fixed lift


def fixed_lift_derivative(ctx, q, T, v_d, v_q):
    """Total derivative at fixed lift of a state functional ``v(q, d)`` at an equilibrium.

    ``dv/dd = v_d + v_q[y_0] dy_0/dd - lambda^T (dR/dd)_{fixed lift}``, ``K_ff lambda =
    v_q[free]``.

    Parameters
    ----------
    ctx : PathContext
    q : ndarray, shape (ndof,)
        Equilibrium state.
    T : Tangent
        At ``q``.
    v_d : ndarray, shape (n_var,)
        ``partial v/partial d`` at fixed ``q`` (prescribed dof held).
    v_q : ndarray, shape (ndof,)
        ``partial v/partial q``.

    Returns
    -------
    ndarray, shape (n_var,)
    """
    lam = T.solve(v_q)
    return v_d + v_q[PRESCRIBED] * ctx.jac.prescribed - ctx.residual_gradient(q, lam, True)


def lift_tangent(T):
    """``dq/du`` along the branch (ndof,): ``-K_ff^-1 b`` on the free dofs, 1 on ``y_0``."""
    t = -T.solve(T.column())
    t[PRESCRIBED] = 1.0
    return t


def peel_force_derivative(ctx, q, T):
    """``dP/dd`` at fixed lift, ``P = R[y_0]``: ``(dq/du)^T (dR/dd)_{fixed lift}`` (the
    adjoint of ``partial P/partial q = K[y_0, :]`` is ``-dq/du`` on the free dofs)."""
    return ctx.residual_gradient(q, lift_tangent(T), True)


def equilibrium_at(ctx, q, u, max_newton=25):
    """Newton at lift ``u`` from ``q`` (the prescribed dof set to ``y_ref + u``).

    Returns
    -------
    (q, R, T) : the equilibrium (ndof,), its residual and Tangent.

    Raises
    ------
    RuntimeError
        If Newton does not converge to the peel's tolerance.
    """
    q = np.array(q, dtype=float)
    q[PRESCRIBED] = ctx.y_ref + u
    prev = np.inf
    for _ in range(max_newton):
        R, T, _, _ = ctx.assemble(q)
        res = ctx.residual_norm(R)
        if res < 1e-3 * ctx.tol or (res < ctx.tol and res > 0.1 * prev):
            return q, R, T
        prev = res
        q -= T.solve(R)
    if res < ctx.tol:
        return q, R, T
    raise RuntimeError(f"no equilibrium found at u = {u:.6g} (residual {res:.3g})")


def refine_interior_maximum(ctx, us, Qs, kind, u_vertex, curvature, max_iter=12):
    """The state of an interior maximum of ``Pi_int`` (``kind = "int"``) or P (``"P"``)
    along the branch through three states, located to round-off.

    ``dv/du = 0`` by a Newton step from the vertex of the parabola through the sampled values
    (its curvature as the derivative), then secant steps: ``dPi_int/du = (dPi_int/dq) .
    dq/du``, ``dP/du = K[y_0, :] . dq/du``; each at the equilibrium at that lift (Newton from
    the parabola through the three states).

    Parameters
    ----------
    ctx : PathContext
    us : ndarray, shape (3,)
        Lifts of the sampled maximum and its neighbours on one branch.
    Qs : ndarray, shape (3, ndof)
        Their states.
    kind : {"int", "P"}
    u_vertex, curvature : float
        Vertex and second derivative of the parabola through the sampled values.

    Returns
    -------
    (q, T, u) : the maximiser's state, Tangent and lift.
    """
    us = np.asarray(us, float)

    def slope_at(x):
        L = np.array([np.prod([(x - us[j]) / (us[i] - us[j]) for j in range(3) if j != i])
                      for i in range(3)])
        q, R, T = equilibrium_at(ctx, L @ Qs, x)
        t = lift_tangent(T)
        v_q = ctx.beam_residual(q) if kind == "int" else T.column()
        return q, T, float(v_q @ t)

    # the slope at the outer samples: a maximum inside has dv/du > 0 before, < 0 after
    lo, hi = (us[0], slope_at(us[0])[2]), (us[2], slope_at(us[2])[2])
    x = u_vertex
    q, T, g = slope_at(x)
    if not (lo[1] > 0.0 > hi[1]):
        # no bracket (a maximum at a sampled end): Newton from the vertex, clipped
        x_new = min(max(x - g / curvature, us[0]), us[2])
        for _ in range(max_iter):
            if abs(x_new - x) < 1e-10 * max(abs(x), 1.0):
                break
            q_n, T_n, g_n = slope_at(x_new)
            slope = (g_n - g) / (x_new - x)
            x, q, T, g = x_new, q_n, T_n, g_n
            if not slope < 0.0:
                break
            x_new = min(max(x - g / slope, us[0]), us[2])
        return q, T, x
    # bracketed: keep dv/du > 0 at lo and < 0 at hi; Newton / secant steps from the vertex,
    # bisection whenever a step leaves the bracket (a secant through an inflection can walk
    # to a minimum of v: the old iteration did, on the 4.2 optimum, 1.6e-5 below the maximum)
    slope = curvature
    for _ in range(4 * max_iter):
        if g > 0.0:
            lo = (x, g)
        else:
            hi = (x, g)
        if hi[0] - lo[0] < 1e-10 * max(abs(x), 1.0) or g == 0.0:
            break
        x_new = x - g / slope if slope < 0.0 else None
        if x_new is None or not lo[0] < x_new < hi[0]:
            x_new = 0.5 * (lo[0] + hi[0])
        if abs(x_new - x) < 1e-10 * max(abs(x), 1.0):
            break
        q_n, T_n, g_n = slope_at(x_new)
        slope = (g_n - g) / (x_new - x)
        x, q, T, g = x_new, q_n, T_n, g_n
    return q, T, x


def state_slope(ctx, q, kind, T=None):
    """``dv/du`` along the branch at the equilibrium ``q``: ``(dPi_int/dq) . dq/du`` (``kind
    = "int"``) or ``K[y_0, :] . dq/du`` (``"P"``); returns ``(slope, Tangent)``."""
    if T is None:
        T = ctx.assemble(q)[1]
    v_q = ctx.beam_residual(q) if kind == "int" else T.column()
    return float(v_q @ lift_tangent(T)), T


def refine_bracketed_maximum(ctx, lo, hi, kind, max_iter=48):
    """The maximiser of ``Pi_int`` or P on one branch between two equilibria whose slopes
    bracket it (``dv/du > 0`` at ``lo``, ``< 0`` at ``hi``), located to round-off by
    Illinois-weighted regula falsi on the slope (bisection when a step leaves the bracket).

    Parameters
    ----------
    lo, hi : (u, q, slope)

    Returns
    -------
    (q, T, u)
    """
    (u0, q0, g0), (u1, q1, g1) = lo, hi
    side = 0
    q, T, x = q0, None, u0
    for _ in range(max_iter):
        if u1 - u0 < 1e-10 * max(abs(u0), 1.0):
            break
        x_old = x
        x = (u0 * g1 - u1 * g0) / (g1 - g0)
        if not u0 < x < u1:
            x = 0.5 * (u0 + u1)
        if T is not None and abs(x - x_old) < 1e-10 * max(abs(x), 1.0):
            break                           # the secant has converged (as Newton would)
        w = (x - u0) / (u1 - u0)
        q, _, T = equilibrium_at(ctx, (1.0 - w) * q0 + w * q1, x)
        g, T = state_slope(ctx, q, kind, T)
        if g == 0.0:
            break
        if g > 0.0:
            u0, q0, g0 = x, q, g
            if side == 1:
                g1 *= 0.5
            side = 1
        else:
            u1, q1, g1 = x, q, g
            if side == -1:
                g0 *= 0.5
            side = -1
    if T is None:
        q, _, T = equilibrium_at(ctx, q, x)
    return q, T, x


def interior_maxima(ctx, u, Q, values, branch, keep, kind, floor):
    """Every interior local maximum of ``Pi_int`` or P above ``floor`` on the sampled path,
    each located to round-off: ``([(q, T, u), ...], lost)``, ``lost`` the brackets whose
    refinement lost the branch (left to the sampled maxima; ``info["*_lost"]`` of
    :func:`path_sensitivities`).

    The slope ``dv/du`` at each sampled state above ``floor`` and at its neighbours on the
    branch brackets the maxima between samples (a sign change + to -); where the slopes at
    both ends of an interval agree in sign, the Hermite cubic through the two values and
    slopes shows a hidden pair of extrema, and the slopes at its extrema, between them and at
    :data:`HIDDEN_SCAN` points of the interval bracket them (benchmark II/III at 90 degrees
    with stiction: P has a hump 3.3e-7 above the samples' best between two samples whose
    slopes are both positive, and the slope midway between the cubic's extrema is still
    positive, 7e-6: the true minimum is there). ``Pi_int`` along a flat top can wiggle on the
    scale of the adhesion points' spacing: benchmark II/III at 90 degrees with stiction has two
    humps 6.8e-6 (3.4e-8 of Pi_int) apart in height and 0.04 L0 in u, that the samples of a
    peel at accuracy 1e-5 resolve or not depending on the design.
    """
    keepset = set(int(i) for i in keep)
    top = [int(i) for i in keep if values[i] >= floor]
    pairs = sorted({(a, b) for t in top for a, b in ((t - 1, t), (t, t + 1))
                    if a in keepset and b in keepset and branch[a] == branch[b]})
    slopes = {}

    def slope(i):
        if i not in slopes:
            slopes[i] = state_slope(ctx, Q[i], kind)[0]
        return slopes[i]

    brackets = []
    for a, b in pairs:
        ga, gb = slope(a), slope(b)
        if ga > 0.0 > gb:
            brackets.append(((u[a], Q[a], ga), (u[b], Q[b], gb)))
            continue
        if (ga > 0.0) != (gb > 0.0):
            continue                                   # a minimum between them
        h = u[b] - u[a]
        dv = (values[b] - values[a]) / h
        c2 = (3.0 * dv - 2.0 * ga - gb) / h
        c3 = (ga + gb - 2.0 * dv) / (h * h)
        disc = c2 * c2 - 3.0 * c3 * ga
        if c3 == 0.0 or disc <= 0.0:
            continue
        r = np.sort((-c2 + np.array([-1.0, 1.0]) * np.sqrt(disc)) / (3.0 * c3))
        if not (0.0 < r[0] and r[1] < h):
            continue
        # the slope along the interval (the cubic's extrema, the point between them and a
        # grid: the curve is not the cubic), every sign change + to - a bracket
        xs = np.unique(np.concatenate([u[a] + r, [u[a] + 0.5 * (r[0] + r[1])],
                                       np.linspace(u[a], u[b], HIDDEN_SCAN + 2)[1:-1]]))
        pts, q = [(u[a], Q[a], ga)], Q[a]
        try:
            for x in xs:
                q, _, T = equilibrium_at(ctx, q + (x - pts[-1][0]) / (u[b] - pts[-1][0])
                                         * (Q[b] - q), x)
                pts.append((x, q, state_slope(ctx, q, kind, T)[0]))
        except RuntimeError:
            continue
        pts.append((u[b], Q[b], gb))
        brackets += [(p0, p1) for p0, p1 in zip(pts[:-1], pts[1:]) if p0[2] > 0.0 > p1[2]]
    out, lost = [], 0
    for lo, hi in brackets:
        try:
            out.append(refine_bracketed_maximum(ctx, lo, hi, kind))
        except RuntimeError:
            # Newton lost the branch inside the bracket (a coarse interval across a stiff
            # stretch): this maximum is left to the sampled ones, and counted
            lost += 1
    return out, lost


def locate_crossing(ctx, q, u, level, max_iter=30):
    """The lift at which ``Pi_adh`` crosses ``level`` along the branch through ``q`` (at
    lift ``u``): Newton in ``u`` with ``dPi_adh/du = (dPi_adh/dq) . dq/du``.

    Returns
    -------
    (q, R, T, u) : the crossing's state, residual, Tangent and lift.
    """
    for _ in range(max_iter):
        q, R, T = equilibrium_at(ctx, q, u)
        f = ctx.assemble(q, False)[3] - level
        t = lift_tangent(T)
        du = -f / float((R - ctx.beam_residual(q)) @ t)
        if abs(du) < 1e-12 * max(abs(u), 1.0):
            return q, R, T, u
        q = q + du * t
        u += du
    raise RuntimeError(f"the adhesion level {level:.6g} was not located near u = {u:.6g}")


# ---------------------------------------------------------------------------------------
# the fold


@dataclass
class Fold:
    """A refined fold (limit point of the branch in u).

    Attributes
    ----------
    q : ndarray, shape (ndof,)
        Fold state.
    u : float
        Fold lift.
    phi : ndarray, shape (ndof,)
        Null vector of ``K_ff`` (zero on the supported dofs), ``l^T phi = 1``.
    l : ndarray, shape (ndof,)
        Unit tangent at the start state (the parametrisation ``a = l^T (q - q_start)``).
    a : float
        Fold's parameter.
    u_aa : float
        ``d^2 u / da^2`` at the fold (< 0), from the secant (first-order accurate).
    T : Tangent
        Tangent at the fold.
    P : float
        Peel force at the fold.
    du : ndarray, shape (n_var,)
        ``du_f/dd = -(phi^T dR/dd) / (phi^T b)`` (fixed lift).
    iterations : int
        Newton iterations spent.
    residual : float
        ``|du/da|`` left at the fold.
    """

    q: np.ndarray
    u: float
    phi: np.ndarray
    l: np.ndarray
    a: float
    u_aa: float
    T: Tangent
    P: float
    du: np.ndarray
    iterations: int
    residual: float


def _bordered_solve(T, b, l, f, g):
    """``[[K_ff, b], [l^T, 0]] (x, y) = (f, g)`` by block elimination with the factorised
    ``K_ff`` (``b``, ``l``, ``f`` full vectors, zero / ignored on the supported dofs).  Near
    the fold both solves are dominated by the null vector, which cancels in ``x``: the
    Newton corrections and the normalised tangent keep their accuracy."""
    x1 = T.solve(f)
    x2 = T.solve(b)
    y = (l @ x1 - g) / (l @ x2)
    return x1 - x2 * y, y


def refine_fold(ctx, q0, u_guess, max_secant=30, max_newton=25, u_limit=np.inf):
    """Locate the fold of the branch through the equilibrium ``q0`` (just before it).

    The branch is parametrised by ``a = l^T (q - q0)``, ``l`` the unit tangent at ``q0``;
    at each ``a`` Newton solves ``R_f(q) = 0`` for the free dofs and the prescribed one
    (bordered Jacobian, regular through the fold), and a secant iteration on ``a`` drives
    ``du/da`` to zero.

    Parameters
    ----------
    ctx : PathContext
    q0 : ndarray, shape (ndof,)
        Equilibrium state on the branch, before the fold.
    u_guess : float
        Estimate of the fold lift (the driver's ``u_inf`` or snap lift).
    max_secant, max_newton : int
        Iteration budgets.
    u_limit : float
        No fold beyond this lift is looked for (a partial snap's: the end of its bracket).

    Returns
    -------
    Fold

    Raises
    ------
    RuntimeError
        If no fold is found within the budgets.
    """
    n = q0.shape[0]
    e_y = _unit(n)
    n_it = 0
    h_next = None
    for _ in range(MAX_REORIENT + 1):
        reorient = False
        R, T, _, _ = ctx.assemble(q0)
        x2 = T.solve(T.column())
        l = -x2 / np.linalg.norm(x2)
        s0 = 1.0 / np.linalg.norm(x2)           # du/da at a = 0
        u0 = q0[PRESCRIBED] - ctx.y_ref

        def tangent(T):
            x, y = _bordered_solve(T, T.column(), l, np.zeros(n), 1.0)
            return x + y * e_y, y

        def solve_at(a, q):
            nonlocal n_it
            prev = first = np.inf
            for _ in range(max_newton):
                R, T, _, _ = ctx.assemble(q)
                c = l @ (q - q0) - a
                res = ctx.residual_norm(R)
                # to round-off: far below the peel's tolerance, or stagnating below it
                if (res < 1e-3 * ctx.tol or (res < ctx.tol and res > 0.1 * prev)) \
                        and abs(c) < 1e-12 * max(1.0, abs(a)):
                    return q, T, R
                if not np.isfinite(res) or res > 1e3 * min(prev, first):
                    break                   # diverging
                prev = res
                first = min(first, res)
                dq, dy = _bordered_solve(T, T.column(), l, -R, -c)
                q = q + dq + dy * e_y
                n_it += 1
            if res < ctx.tol:
                return q, T, R
            raise RuntimeError(f"fold refinement: Newton did not converge at a = {a:.3g} "
                               f"(residual {res:.3g})")

        # continuation in a with a controlled step until du/da changes sign (a trial whose Newton
        # fails, or lands far from its predictor - on another sheet of the path - is shortened),
        # then a safeguarded secant (Illinois) inside the bracket
        a_lo, g_lo, q_lo, t_lo = 0.0, s0, q0, tangent(T)[0]
        a_hi = g_hi = None
        h = h_next if h_next is not None else min(
            2.0 * max(u_guess - u0, 1e-9 * max(u0, 1.0)) / s0, MAX_FOLD_STEP)
        u_aa = -s0 / max(h, 1e-300)
        side = 0
        for _ in range(max_secant + 100):
            if a_hi is None:
                a = a_lo + h
            else:                                   # regula falsi, Illinois-weighted
                a = (a_lo * g_hi - a_hi * g_lo) / (g_hi - g_lo)
            q_pred = q_lo + (a - a_lo) * t_lo
            try:
                q, T, R = solve_at(a, q_pred)
                ok = np.max(np.abs(q - q_pred)) <= 0.25 * abs(a - a_lo) + 1e-9
            except (RuntimeError, FloatingPointError):
                ok = False
            if not ok:
                if a_hi is not None:
                    raise RuntimeError("fold refinement: lost the branch inside the bracket")
                h *= 0.25
                if h < 1e-9 * max(abs(a_lo), 1.0):
                    raise RuntimeError(
                        f"the branch ends at u = {q_lo[PRESCRIBED] - ctx.y_ref:.9g} without a limit "
                        f"point (du/da = {g_lo:.3g} there, no equilibrium beyond): its location "
                        f"has no derivative")
                continue
            if q[PRESCRIBED] - ctx.y_ref > u_limit:
                raise RuntimeError(f"no limit point of the branch below u = {u_limit:.9g}")
            t, g = tangent(T)
            if abs(a - a_lo) > 1e-6 * abs(a):
                u_aa = (g - g_lo) / (a - a_lo)
            if a_hi is None and g > REORIENT * s0:
                # du/da grows: the branch turns away from l (a = l^T (q - q0) stops being a
                # parameter of it, e.g. before a partial snap of a coarse mesh); continue
                # from this state along its own tangent
                q0, h_next = q, abs(a - a_lo)
                reorient = True
                break
            # du/da is dimensionless; its round-off is ~1e-13
            if abs(g) < 1e-10 or (a_hi is not None and abs(a_hi - a_lo) < 1e-9 * abs(a)):
                break
            if g > 0.0:
                if a_hi is not None and side == 1:
                    g_hi *= 0.5
                a_lo, g_lo, q_lo, t_lo = a, g, q, t
                side = 1
                if a_hi is None:                # grow, but not far past the extrapolated zero
                    h = min(2.0 * h, max(1.5 * (-g / u_aa), 0.25 * h)) if u_aa < 0.0 else 2.0 * h
            else:
                if a_hi is not None and side == -1:
                    g_lo *= 0.5
                a_hi, g_hi = a, g
                side = -1
        else:
            raise RuntimeError("fold refinement: the secant iteration did not converge")
        if not reorient:
            break
    else:
        raise RuntimeError(f"fold refinement: the branch turned away {MAX_REORIENT} times")
    phi = t.copy()
    phi[PRESCRIBED] = 0.0
    coupling = float(phi @ T.column())
    du = -ctx.residual_gradient(q, phi, True, coupling) / coupling
    return Fold(q, float(q[PRESCRIBED] - ctx.y_ref), phi, l, a, u_aa, T, float(R[PRESCRIBED]),
                du, n_it, abs(g))


def fold_state_derivative(ctx, fold, v_d, v_q):
    """Total derivative of a state functional ``v(q, d)`` at the fold state ``q_f(d)``.

    ``dv_f/dd = v_d + v_q . z_d + (v_q . phi) da_f/dd``: ``z_d = (q_d, y_d)`` the state's
    derivative at fixed ``a`` (bordered system ``J z_d = -(dR_f/dd, 0)``, by an adjoint solve
    with the sparse LU of ``J``: at the fold ``K_ff`` is singular), ``da_f/dd = -u_ad/u_aa``
    with ``u_ad = -(phi^T (dK/dd)_a phi) / (b^T phi)`` (the change of ``du/da`` at fixed
    ``a``; the tangent's derivative along ``phi`` by central differences of the assembly) and
    ``u_aa = -(phi^T D^2R[phi, phi]) / (b^T phi)``.

    Parameters
    ----------
    ctx : PathContext
    fold : Fold
    v_d : ndarray, shape (n_var,)
        ``partial v/partial d`` at fixed ``q`` (prescribed dof held).
    v_q : ndarray, shape (ndof,)
        ``partial v/partial q``.

    Returns
    -------
    ndarray, shape (n_var,)
    """
    f = ctx.free
    nf = f.size
    q, phi, T = fold.q, fold.phi, fold.T
    K = T.sparse()
    Kf = K[f][:, np.append(f, PRESCRIBED)]
    row = sparse.csr_matrix(np.append(fold.l[f], 0.0)[None, :])
    lu = sla.splu(sparse.vstack([Kf, row]).tocsc())

    def z_dot(g):
        """``g . z_d`` for all d, g (ndof,): ``J^T nu = (g_f, g_y)``, then ``-nu^T R_d``."""
        nu = lu.solve(np.append(g[f], g[PRESCRIBED]), trans="T")
        v = np.zeros(q.shape[0])
        v[f] = nu[:nf]
        return -ctx.residual_gradient(q, v, False)

    eps = FD_STEP / np.max(np.abs(phi))
    c3 = (ctx.assemble(q + eps * phi)[1].matvec(phi)
          - ctx.assemble(q - eps * phi)[1].matvec(phi)) / (2.0 * eps)    # D^2 R [phi, phi]
    d_phiKphi = (ctx.residual_gradient(q + eps * phi, phi, False)
                 - ctx.residual_gradient(q - eps * phi, phi, False)) / (2.0 * eps)
    b_phi = float(phi @ T.column())
    u_ad = -(d_phiKphi + z_dot(c3)) / b_phi
    # d^2u/da^2 from R(q(a), u(a)) = 0 differentiated twice at the fold (q_a = phi, u_a = 0):
    # K q_aa + b u_aa + D^2R[phi, phi] = 0, projected on phi (the secant's slope is only
    # first-order accurate, and a_d weighs it fully)
    u_aa = -float(phi @ c3) / b_phi
    a_d = -u_ad / u_aa
    return v_d + z_dot(v_q) + float(v_q @ phi) * a_d


# ---------------------------------------------------------------------------------------
# the path


def snap_clusters(starts, u, snaps):
    """Group the driver's snaps into physical ones: ``[(first, last, released), ...]``.

    At tight accuracies one physical snap can show as several: after the first fold the driver
    lands on sheets of the path that end in micro-folds within ~1e-5 in u (an element-scale
    effect, module docstring), each a snap of its own. Consecutive snaps whose landing and the
    next one's start lie within :data:`SNAP_CLUSTER` ``* max(u, 1)`` are one event: its fold is
    the first one's, its landing the last one's, its released energy the sum.

    Parameters
    ----------
    starts : list of int
        Index of the first state after each snap.
    u : ndarray
        Lifts of the recorded states.
    snaps : sequence of (u_s, released)

    Returns
    -------
    list of (int, int, float)
        Indices into ``starts`` / ``snaps`` of each cluster's first and last snap, and the
        energy released by the cluster.
    """
    out = []
    for j, i in enumerate(starts):
        if out and u[i - 1] - u[starts[out[-1][1]]] <= SNAP_CLUSTER * max(abs(u[i - 1]), 1.0):
            first, _, released = out[-1]
            out[-1] = (first, j, released + snaps[j][1])
        else:
            out.append((j, j, snaps[j][1]))
    return out


def path_sensitivities(ctx, rec, contact_gradient, detach_fraction, contact_energy,
                       with_peel_force=True, refine_maxima=True, scan_maxima=False, humps=0):
    """Gradients of a peel's outputs w.r.t. the nodal design.

    Parameters
    ----------
    ctx : PathContext
    rec : peelshape.solve.driver.PathRecord
        A detached peel with ``states`` (``run_peel(..., keep_states=True)``).
    contact_gradient : ndarray, shape (n_var,)
        ``dPi_c/dd``.
    detach_fraction, contact_energy : float
        The detachment threshold's fraction and ``Pi_c``.
    with_peel_force : bool
        Also ``max_peel_force``.
    refine_maxima : bool
        Interior maxima: the gradient at the maximiser located to round-off
        (:func:`refine_interior_maximum`; the gradient of the converged path's maximum), else
        the parabola-weighted gradients of the three sampled states (the derivative of the
        driver's refined value at its fixed lifts).
    scan_maxima : bool
        Also the maxima between the samples that their slopes reveal (:func:`interior_maxima`;
        with ``refine_maxima``): the gradient of the converged path's largest hump. Off by
        default: the peel reports the maximum of its samples (a parabola through the sampled
        hump), and an optimiser needs the gradient of that value; a hidden hump's gradient
        belongs to a value it never sees. Where the samples' maximum moves to another hump
        with the design, the gradient jumps (a kink of the reported value). The scan costs
        0.27 peels on the reference strip (value + gradient 2.00 against 1.73 peels).
    humps : int
        Also the ``humps`` highest local maxima of Pi_int(u) (every located candidate of the
        maximum, from the sampled local maxima within :data:`HUMP_WINDOW` of the largest; with
        ``refine_maxima``), each with its gradient: ``gradients["max_internal_energy_humps"]``
        = ``(values (k,), gradients (k, n_var))``, highest first, k <= ``humps``. For a bound
        formulation of the maximum (``t >= every hump``): where several humps are nearly equal
        the maximum is a kink that one gradient does not describe. The gradient of
        ``max_internal_energy`` is the same with or without, unless a hump sampled between
        :data:`MAX_CANDIDATES` and :data:`HUMP_WINDOW` below the largest is located above it
        (then it is the located maximum's).

    Returns
    -------
    (gradients, info) : (dict, dict)
        ``gradients``: :data:`OUTPUTS` -> ndarray (n_var,); ``info``: the refined folds, the
        cases met, the located maxima (``*_candidates``: value, kind and lift of every local
        maximum considered) and ``located``: the values the gradients are exact derivatives of (the
        final fold and the maxima located to round-off).
    """
    from .driver import refined_maximum_weights

    if humps and not refine_maxima:
        raise ValueError("humps needs refine_maxima=True (the humps are the located maxima)")
    if rec.states is None:
        raise ValueError("the record has no states: run_peel(..., keep_states=True)")
    if rec.status != "detached":
        raise ValueError(f"no gradient of a peel that did not detach ({rec.reason})")
    Q, u, P, br = rec.states, rec.u, rec.peel_force, rec.branch
    n_rec = len(u) if rec.landing is None else rec.landing
    info = {"folds": [], "spurious_snaps": 0, "max_internal_energy": None,
            "max_peel_force": None, **{k: 0 for k in APPROXIMATIONS}}
    folds = {}                       # index of the last state before a fold -> Fold

    g_ext = -ctx.energy_gradient(Q[0], P[0])
    snap_shift = 0.0
    starts = [i for i in range(1, n_rec) if br[i] != br[i - 1]]
    E = lambda q: sum(ctx.assemble(q, False)[2:])
    P_top = float(np.max(np.abs(P[:n_rec])))
    for first, last, released in snap_clusters(starts, u, rec.snaps):
        i0, i1 = starts[first], starts[last]
        u_s = rec.snaps[first][0]
        fold = landing = None
        real = (released >= SPURIOUS_SNAP * contact_energy
                or abs(P[i0 - 1] - P[i1]) >= SPURIOUS_JUMP * P_top)
        if real:
            missing = "fold was not located"
            try:        # a fold within the bracket [u_before, u_land] (and as far again)?
                fold = refine_fold(ctx, Q[i0 - 1], u_s, u_limit=2.0 * u[i1] - u[i0 - 1])
                # the landing branch at the fold's lift (the driver landed at its bracket's
                # end); it can fail to reach back there (a fold of its own in the bracket)
                missing = "landing at the fold's lift was not found"
                landing = equilibrium_at(ctx, Q[i1], fold.u)
            except RuntimeError as exc:
                if released >= LOST_FOLD * contact_energy:
                    raise RuntimeError(
                        f"the snap at u = {u_s:.9g} releases {released:.3g} "
                        f"({released / contact_energy:.2g} Pi_c) but its {missing} "
                        f"({exc})") from None
                # a real snap (it releases energy or drops the force) whose location term is
                # dropped: an approximation, counted
                info["dropped_location_terms"] += 1
                if fold is not None:
                    info["unlanded_snaps"] += 1
                fold = None
        if fold is None:
            # no limit point (the driver's Newton failed on a branch that goes on, coarse
            # steps through a stiff stretch, its relaxation landed back on it), or a small
            # snap whose landing is not found at the fold's lift: the envelope terms at the
            # driver's lifts, the location term dropped
            if not real:
                info["spurious_snaps"] += 1      # (an artefact: no energy, no force drop)
            g_ext += (ctx.energy_gradient(Q[i0 - 1], P[i0 - 1])
                      - ctx.energy_gradient(Q[i1], P[i1]))
            continue
        folds[i0 - 1] = fold
        info["folds"].append(fold)
        q_l, R_l, _ = landing
        P_l = float(R_l[PRESCRIBED])
        g_ext += (ctx.energy_gradient(fold.q, fold.P) + (fold.P - P_l) * fold.du
                  - ctx.energy_gradient(q_l, P_l))
        # the located work from the state before the cluster to the state after it: along
        # the branch to the fold, the jump, along the landing branch; instead of the driver's
        # bookkeeping work[i1] - work[i0 - 1]
        E_b = rec.internal_energy[i0 - 1] + rec.adhesion_energy[i0 - 1]
        E_a = rec.internal_energy[i1] + rec.adhesion_energy[i1]
        snap_shift += ((E(fold.q) - E_b) + (E_a - E(q_l))
                       - (rec.work[i1] - rec.work[i0 - 1]))
    last = n_rec - 1
    gradual = rec.landing is None and u[last] == rec.u_detach and abs(
        rec.adhesion_energy[last]) < detach_fraction * contact_energy
    if gradual:
        # the level crossing Pi_adh = -detach_fraction Pi_c, located by Newton in u from the
        # first state past it; there du = -(dPi_adh/dd)_u / (dPi_adh/du)
        q_c, R_c, T_c, u_c = locate_crossing(ctx, Q[last], u[last],
                                             -detach_fraction * contact_energy)
        R, T = R_c, T_c
        Ra = R - ctx.beam_residual(q_c)
        dadh_du = float(Ra @ lift_tangent(T))
        dadh_dd = fixed_lift_derivative(ctx, q_c, T, ctx.adhesion_energy_partial(q_c), Ra)
        # the level -detach_fraction Pi_c moves with W too
        g_u = -(dadh_dd + detach_fraction * np.asarray(contact_gradient, float)) / dadh_du
        g_ext += ctx.energy_gradient(q_c, R[PRESCRIBED]) + R[PRESCRIBED] * g_u
        info["final"] = "gradual"
        _, _, e_int, e_adh = ctx.assemble(q_c, False)
        E_last = rec.internal_energy[last] + rec.adhesion_energy[last]
        info["located"] = {"u_detach": u_c,
                           "external_work": float(rec.work[last] + e_int + e_adh - E_last
                                                  + snap_shift)}
    else:
        fold = refine_fold(ctx, Q[last], rec.u_detach)
        folds[last] = fold
        info["folds"].append(fold)
        g_u = fold.du
        g_ext += ctx.energy_gradient(fold.q, fold.P) + fold.P * fold.du
        info["final"] = "fold"
        # the values the gradients are of (the folds located to round-off)
        _, _, e_int, e_adh = ctx.assemble(fold.q, False)
        E_last = rec.internal_energy[last] + rec.adhesion_energy[last]
        info["located"] = {"u_detach": fold.u,
                           "external_work": float(rec.work[last] + e_int + e_adh - E_last
                                                  + snap_shift)}

    keep = [i for i in range(len(u)) if i != rec.landing]
    out = {"external_work": g_ext, "u_detach": g_u,
           "contact_energy": np.asarray(contact_gradient, float).copy()}

    def state_value(q, R, kind):
        return float(ctx.assemble(q, False)[2]) if kind == "int" else float(R[PRESCRIBED])

    def interior_gradient(q, T, kind):
        if kind == "int":
            return fixed_lift_derivative(ctx, q, T, ctx.internal_energy_partial(q),
                                         ctx.beam_residual(q))
        return peel_force_derivative(ctx, q, T)

    def fold_gradient(fold, kind):
        if kind == "int":
            v_d, v_q = ctx.internal_energy_partial(fold.q), ctx.beam_residual(fold.q)
        else:
            v_d = ctx.residual_gradient(fold.q, _unit(fold.q.shape[0]), False)
            v_q = fold.T.column()
        return fold_state_derivative(ctx, fold, v_d, v_q)

    def maximum(values, kind):
        name = "max_internal_energy" if kind == "int" else "max_peel_force"
        k, w, interior = refined_maximum_weights(u, values, br, keep)
        if not refine_maxima:
            if interior:
                return sum(wi * interior_gradient(Q[ki], ctx.assemble(Q[ki])[1], kind)
                           for ki, wi in zip(k, w)), "interior"
            candidates = [int(k[0])]
        else:
            # every sampled local maximum close to the best: two humps of nearly equal height
            # (e.g. benchmark V/IV, 5e-5 apart) are told apart by their located maxima only
            best = float(np.max(values[keep]))
            close = (HUMP_WINDOW if kind == "int" and humps else MAX_CANDIDATES) * abs(best)
            candidates = [i for i in keep if values[i] >= best - close
                          and (i - 1 not in keep or br[i - 1] != br[i] or values[i] >= values[i - 1])
                          and (i + 1 not in keep or br[i + 1] != br[i] or values[i] >= values[i + 1])]
        found = []                                       # (value, kind of max, gradient)
        for ki in candidates:
            inner = (ki - 1 in keep and ki + 1 in keep and br[ki - 1] == br[ki] == br[ki + 1])
            if inner:
                uk = u[[ki - 1, ki, ki + 1]]
                vk = values[[ki - 1, ki, ki + 1]]
                d01 = (vk[1] - vk[0]) / (uk[1] - uk[0])
                d12 = (vk[2] - vk[1]) / (uk[2] - uk[1])
                c2 = 2.0 * (d12 - d01) / (uk[2] - uk[0])
                if c2 < 0.0:
                    u_v = 0.5 * (uk[0] + uk[1]) - d01 / c2     # vertex of the parabola
                    q, T, x = refine_interior_maximum(ctx, uk, Q[[ki - 1, ki, ki + 1]], kind,
                                                      float(np.clip(u_v, uk[0], uk[2])), c2)
                    R = ctx.assemble(q, False)[0]
                    found.append((state_value(q, R, kind), "interior", x,
                                  lambda q=q, T=T: interior_gradient(q, T, kind)))
                    continue
            if ki in folds:
                fold = folds[ki]
                R = ctx.assemble(fold.q, False)[0]
                found.append((state_value(fold.q, R, kind), "fold", fold.u,
                              lambda fold=fold: fold_gradient(fold, kind)))
            elif gradual and ki == last:
                q, T = q_c, T_c
                v_q = ctx.beam_residual(q) if kind == "int" else T.column()

                def end_gradient(q=q, T=T, v_q=v_q):
                    # the end of the path moves with u_inf: dv/dd at fixed lift + dv/du du_inf
                    return (interior_gradient(q, T, kind)
                            + float(v_q @ lift_tangent(T)) * g_u)
                v_c = (float(ctx.assemble(q, False)[2]) if kind == "int"
                       else float(R_c[PRESCRIBED]))
                found.append((v_c, "end (gradual)", u_c, end_gradient))
            elif not inner and humps and kind == "int" and (
                    values[ki] < best - MAX_CANDIDATES * abs(best)):
                # a hump of the wider window with no gradient: not bounded (counted)
                info["humps_without_gradient"] += 1
                continue
            elif not inner:
                raise NotImplementedError(
                    f"the maximum sits at state {ki} (u = {u[ki]:.6g}), a branch end that is "
                    f"not a fold (a landing state): no gradient for it")
        if refine_maxima and scan_maxima:
            # ... and those between the samples that their slopes reveal (a maximum both find
            # is kept as refined from the samples)
            scanned, info[f"{name}_lost"] = interior_maxima(ctx, u, Q, values, br, keep, kind,
                                                            best - close)
            info["lost_maxima"] += info[f"{name}_lost"]
            for q, T, x in scanned:
                if not any(f[1] == "interior" and abs(f[2] - x) <= 1e-6 * max(abs(x), 1.0)
                           for f in found):
                    R = ctx.assemble(q, False)[0]
                    found.append((state_value(q, R, kind), "interior", x,
                                  lambda q=q, T=T: interior_gradient(q, T, kind)))
        found.sort(key=lambda f: -f[0])
        value, where, _, grad = found[0]
        info[f"{name}_candidates"] = [(f[0], f[1], f[2]) for f in found]
        info.setdefault("located", {})[name] = value
        gradient = grad()
        if kind == "int" and humps:
            top = found[:int(humps)]
            out[f"{name}_humps"] = (np.array([f[0] for f in top]),
                                    np.array([gradient] + [f[3]() for f in top[1:]]))
        return gradient, where

    out["max_internal_energy"], info["max_internal_energy"] = maximum(rec.internal_energy,
                                                                      "int")
    if with_peel_force:
        out["max_peel_force"], info["max_peel_force"] = maximum(P, "P")
    return out, info
