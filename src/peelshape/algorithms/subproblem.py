"""The SQP's subproblem at a point: the QP of the search direction (or, with a zero Hessian,
the LP of the first-order certificate), with the linearised nonlinear constraints relaxed by
l1-penalised slacks so that it is always feasible."""

from __future__ import annotations

import numpy as np
from scipy import sparse

from peelshape.algorithms.qp import solve_qp

__all__ = ["sl1qp_step"]


def sl1qp_step(x, A, b, lb, ub, design, radius, B, mu):
    """The QP step at the point ``x`` (module docstring).

    Parameters
    ----------
    x : NLPPoint
        With a gradient.
    A, b : the linear rows ``A y <= b`` (sparse, (m_lin, N)).
    lb, ub : ndarray (N,)
    design : ndarray of bool (N,)
        The variables ``radius`` applies to.
    radius : float
    B : ndarray (N, N)
        The model's Hessian (0: the first-order step, an LP).
    mu : float
        Weight of the slacks ``s`` of the linearised nonlinear constraints.

    Returns
    -------
    (d, s, multipliers, mu) : the step (N,), the slacks (m,), the multipliers of the
    nonlinear constraints, and the slacks' weight (raised tenfold, at most 5 times, while the
    slacks are needed and their multipliers sit at the weight).
    """
    N, m = x.y.size, len(x.c)
    J = x.J if x.J is not None else np.zeros((0, N))
    lo = np.where(design, np.maximum(lb - x.y, -radius), lb - x.y)
    hi = np.where(design, np.minimum(ub - x.y, radius), ub - x.y)
    Q = np.zeros((N + m, N + m))
    Q[:N, :N] = B
    if not np.any(B):                   # an LP: a sliver of curvature on the extra variables
        extra = np.flatnonzero(~design)
        Q[extra, extra] = 1e-10
    A_s = sparse.hstack([A, sparse.csr_matrix((A.shape[0], m))]).tocsr()
    b_s = b - A @ x.y
    A_d = np.hstack([J, -np.eye(m)])
    lbq = np.concatenate([lo, np.zeros(m)])
    # the slacks never need more than the linearisation's largest violation: a finite bound
    # keeps the interior-point iteration centred (unbounded, they ran off to 1e7 on the
    # 402-variable design before coming back, tripling its iterations)
    reach = np.abs(J) @ np.maximum(np.abs(lo), np.abs(hi))
    ubq = np.concatenate([hi, 10.0 * (1.0 + np.abs(x.c) + reach)])
    viol0 = float(np.sum(np.maximum(x.c, 0.0)))
    for _ in range(6):
        cq = np.concatenate([x.g, np.full(m, mu)])
        res = solve_qp(Q, cq, A_s, b_s, A_d, -x.c, lbq, ubq)
        d, s = res.x[:N], np.maximum(res.x[N:], 0.0)
        if m == 0 or float(np.sum(s)) <= 1e-9 * (1.0 + viol0) or mu >= 1e8 \
                or not np.any(res.y_dense >= 0.99 * mu):
            break
        mu *= 10.0
    return d, s, np.asarray(res.y_dense, float), mu
