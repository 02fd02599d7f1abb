"""First-order optimality of a local optimum: the certificate and the KKT check.

**The certificate** (:func:`first_order_decrease`): the predicted decrease of the best
first-order step within a trust region of ``radius`` (in the scaled design variables, the box
being [0, 1]): an LP over the linearised nonlinear constraints (volume, the humps of
Pi_int(u), objective bounds, with their l1 penalty), the curvature pairs and the box, relative
to ``max(|f|, 1)``. It is 0 at a KKT point (of the smooth formulation: the humps' maximum
included), and for a locally convex cost it bounds what any step of that size can gain (the
linearisation lies below a convex function). Unlike the KKT residual it does not depend on
which constraints are called active: a constraint with a small slack limits the step by its
slack. A start is **certified stationary** when the decrease at ``radius`` is below
``tol`` (:data:`CERTIFICATE_RADIUS`, :data:`STATIONARY_TOL`: no step of 1 % of the box
gains 0.05 % of the cost to first order).

**The KKT check** (:func:`kkt_check`): multipliers ``lambda >= 0`` of the constraints active
within ``active_tol`` by non-negative least squares on ``grad f + sum lambda_i grad g_i = 0``
and the residual's norm against ``|grad f|`` (a constraint 1e-5 from its bound is not active
for it, so the residual can stay large at a point the certificate calls stationary).
"""

from __future__ import annotations

import numpy as np

from peelshape.algorithms.subproblem import sl1qp_step

__all__ = ["CERTIFICATE_RADIUS", "HUMP_ACTIVE", "STATIONARY_TOL", "first_order_decrease",
           "kkt_check"]

#: Trust radius of the certificate (scaled design variables: 1 % of each variable's range).
CERTIFICATE_RADIUS = 1e-2
#: Certified stationary: the first-order decrease at CERTIFICATE_RADIUS below this (relative).
STATIONARY_TOL = 5e-4
#: The KKT check of the bound formulation: humps within this (normalised Pi_int) of the
#: highest are active.
HUMP_ACTIVE = 1e-4


def first_order_decrease(point, A, b, lb, ub, design, radius=CERTIFICATE_RADIUS, mu=10.0):
    """The certificate at ``point`` (module docstring): the predicted decrease of the merit by
    the best first-order step within ``radius``, relative to ``max(|f|, 1)`` (>= 0).

    Parameters
    ----------
    point : peelshape.algorithms.sqp.NLPPoint
        With a gradient.
    A, b : the linear rows ``A y <= b``.
    lb, ub : ndarray (N,)
    design : ndarray of bool (N,)
    radius : float
    mu : float
        Penalty of the nonlinear constraints' violation (at least 10).
    """
    N = point.y.size
    mu = max(float(mu), 10.0)
    d, s, _, mu = sl1qp_step(point, A, b, lb, ub, design, radius, np.zeros((N, N)), mu)
    viol0 = float(np.sum(np.maximum(point.c, 0.0)))
    predicted = mu * viol0 - (float(point.g @ d) + mu * float(np.sum(s)))
    return max(predicted, 0.0) / max(abs(float(point.f)), 1.0)


def kkt_check(space, x, grad_z, span, active_tol=1e-6, margin=0.0, humps=None,
              hump_tol=HUMP_ACTIVE):
    """First-order optimality of design ``x`` in the scaled variables.

    Parameters
    ----------
    space : DesignSpace
    x : ndarray (n_var,)
    grad_z : ndarray (n_var,)
        Gradient of the cost w.r.t. the scaled variables ``z = (x - xl) / span``.
    span : ndarray (n_var,)
        ``xu - xl``.
    active_tol : float
    margin : float
        The algorithm's constraint margin (a constraint at ``-margin`` is active).
    humps : (ndarray (k,), ndarray (k, n_var)) or None
        The bound formulation: the humps of the normalised Pi_int(u) and their gradients in
        the scaled variables; ``grad_z`` is then the gradient of the cost without its
        Pi_int^max term. The humps within ``hump_tol`` of the highest are active, with
        multipliers ``mu >= 0`` summing to 1 (the condition on t):
        ``grad f + sum mu_j grad hump_j + J_A^T lambda = 0``, ``1 - sum mu_j = 0``.
    hump_tol : float

    Returns
    -------
    dict
        ``grad_norm`` (|grad f|; with ``humps``, of f plus the highest hump), ``residual_norm``
        (|grad f + J_A^T lambda|, the projected gradient; with ``humps`` the t row too),
        ``relative_residual`` (their ratio), the active counts (``volume``, ``curvature_H``,
        ``curvature_W``, ``lower_bounds``, ``upper_bounds``; with ``humps`` also ``humps``),
        the volume multiplier, the largest curvature multiplier and the multipliers' sum
        (of the geometric ones).
    """
    from scipy.optimize import nnls

    G = space.constraint_values_pairs(x)
    J = space.constraint_jacobian_pairs(x) * span
    z = (x - space.xl) / span
    act = np.flatnonzero(G >= -active_tol - margin)
    lower = np.flatnonzero(z <= active_tol)
    upper = np.flatnonzero(z >= 1 - active_tol)
    n = len(x)
    cols = [J[act].T]
    if len(lower):
        cols.append(-np.eye(n)[:, lower])     # -z <= 0
    if len(upper):
        cols.append(np.eye(n)[:, upper])      # z - 1 <= 0
    A = np.concatenate(cols, axis=1) if cols else np.zeros((n, 0))
    g = np.asarray(grad_z, dtype=float)
    n_geo = A.shape[1]
    n_humps = 0
    if humps is not None:
        h, dh = np.asarray(humps[0], float), np.asarray(humps[1], float)
        on = np.flatnonzero(h >= np.max(h) - hump_tol)
        n_humps = len(on)
        # unknowns (lambda, mu); rows: the design variables, then t
        A = np.concatenate([np.concatenate([A, np.zeros((1, n_geo))]),
                            np.concatenate([dh[on].T, np.ones((1, n_humps))])], axis=1)
        b = np.concatenate([-g, [1.0]])
        gn = float(np.linalg.norm(g + dh[int(np.argmax(h))]))
    else:
        b = -g
        gn = float(np.linalg.norm(g))
    if A.shape[1]:
        lam, res = nnls(A, b, maxiter=50 * max(A.shape))
    else:
        lam, res = np.zeros(0), float(np.linalg.norm(b))
    m = space.n_nodes - 2                      # curvature pairs per curve and sign
    kind = np.where(act == 0, "volume", np.where(act <= 2 * m, "curvature_H", "curvature_W"))
    lam_c = lam[:len(act)]
    active = {"volume": int(np.sum(kind == "volume")),
              "curvature_H": int(np.sum(kind == "curvature_H")),
              "curvature_W": int(np.sum(kind == "curvature_W")),
              "lower_bounds": int(len(lower)), "upper_bounds": int(len(upper))}
    if humps is not None:
        active["humps"] = n_humps
    return {"grad_norm": gn, "residual_norm": float(res),
            "relative_residual": float(res / gn) if gn > 0 else 0.0,
            "active": active,
            "volume_multiplier": float(lam_c[kind == "volume"].sum()),
            "max_curvature_multiplier": float(lam_c[kind != "volume"].max())
            if np.any(kind != "volume") else 0.0,
            "multiplier_sum": float(lam[:n_geo].sum())}
