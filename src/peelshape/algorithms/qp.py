"""A convex QP solver for the SQP's subproblems: a primal-dual interior-point
method (Mehrotra's predictor-corrector) that uses their structure.

The subproblems of :mod:`peelshape.algorithms.sqp` are::

    minimise    1/2 x^T Q x + c^T x
    subject to  A_s x <= b_s      (many sparse rows: the curvature pairs, constant, banded)
                A_d x <= b_d      (few dense rows: volume, humps, objective bounds)
                lb <= x <= ub     (the box and any step limit; -inf / inf allowed)

with a dense ``Q`` (a quasi-Newton matrix) of a few hundred to a thousand variables. Each
interior-point iteration solves one dense system ``Q + A_s^T S_s A_s + A_d^T S_d A_d + D``
(``S``, ``D`` diagonal) by LAPACK's Cholesky: the sparse rows enter through a sparse product
(``O(rows)``), the dense rows through a rank-k update, so an iteration costs one Cholesky of
the variables' size and nothing per constraint row. Why not a library: the maintained sparse
QP solvers (clarabel 0.11, piqp 0.7, OSQP 1.1) factorise the dense ``Q`` through their sparse
LDL^T and took 75-180 ms for one such QP at 402 variables and 0.5-0.9 s at 802 (measured here
on one core, benchmarks/optimiser_overhead.py notes), against ~10 ms here; nlopt's SLSQP
treats the sparse rows as dense.

:func:`solve_qp` is checked against scipy (SLSQP on random QPs, HiGHS on LPs) in
tests/test_qp.py.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from scipy import linalg
from scipy import sparse

__all__ = ["QPResult", "SparseRows", "solve_qp"]

#: A solve whose residuals stagnate (round-off) ends "optimal" if its best iterate's relative
#: KKT residual is below this (ample for an SQP step), else "stalled".
ACCEPTABLE = 1e-6


class QPResult(NamedTuple):
    """The solution of :func:`solve_qp`.

    Attributes
    ----------
    x : ndarray (n,)
    y_sparse, y_dense : ndarray
        Multipliers (>= 0) of the sparse and dense rows.
    z_lower, z_upper : ndarray (n,)
        Multipliers (>= 0) of the bounds (0 where a bound is infinite).
    objective : float
    status : str
        ``"optimal"``, or ``"max_iterations"`` / ``"stalled"`` (then ``x`` is the last iterate,
        inside the bounds, with the residuals in ``residual``).
    iterations : int
    residual : float
        The largest relative KKT residual at ``x``.
    """

    x: np.ndarray
    y_sparse: np.ndarray
    y_dense: np.ndarray
    z_lower: np.ndarray
    z_upper: np.ndarray
    objective: float
    status: str
    iterations: int
    residual: float


class SparseRows:
    """Sparse constraint rows ``A`` (m, n) prepared for the normal matrix: ``A^T diag(s) A``
    is added to a dense matrix at its fixed non-zero pattern by one sparse product (the
    pattern and the products of each row's entries computed once; for rows used in many
    solves, e.g. the SQP's constant curvature pairs).

    Parameters
    ----------
    A : scipy.sparse matrix or ndarray (m, n)
    """

    def __init__(self, A):
        A = sparse.csr_matrix(A)
        A.sum_duplicates()
        self.A = A
        self.AT = A.T.tocsr()
        self.shape = A.shape
        m, n = A.shape
        counts = np.diff(A.indptr)
        I, J, V, R = [], [], [], []
        for k in np.unique(counts):
            if k == 0:
                continue
            rows = np.flatnonzero(counts == k)
            start = A.indptr[rows][:, None] + np.arange(k)[None, :]       # (r, k)
            cols, vals = A.indices[start], A.data[start]
            I.append(np.repeat(cols, k, axis=1).ravel())
            J.append(np.tile(cols, (1, k)).ravel())
            V.append((vals[:, :, None] * vals[:, None, :]).reshape(len(rows), -1).ravel())
            R.append(np.repeat(rows, k * k))
        if I:
            I, J, V, R = (np.concatenate(a) for a in (I, J, V, R))
        else:
            I = J = R = np.zeros(0, int)
            V = np.zeros(0)
        key, inv = np.unique(I * n + J, return_inverse=True)
        self.pi, self.pj = key // n, key % n
        self.gram = sparse.csr_matrix((V, (inv, R)), shape=(len(key), m))

    def add_gram(self, M, weights):
        """``M += A^T diag(weights) A`` in place (M dense (n, n))."""
        if len(self.pi):
            M[self.pi, self.pj] += self.gram @ weights


def _max_step(v, dv):
    """Largest ``a`` in (0, 1] with ``v + a dv >= 0`` (``v > 0``)."""
    neg = dv < 0
    if not np.any(neg):
        return 1.0
    return float(min(1.0, np.min(-v[neg] / dv[neg])))


_CONTROLLER = []


def _one_blas_thread():
    """A context with BLAS on one thread (the factorisations of a few hundred unknowns are
    slower on more: measured 3-5x on the 2-core host with a peel running beside them)."""
    if not _CONTROLLER:
        from threadpoolctl import ThreadpoolController

        _CONTROLLER.append(ThreadpoolController())
    return _CONTROLLER[0].limit(limits=1, user_api="blas")


def solve_qp(Q, c, A_s=None, b_s=None, A_d=None, b_d=None, lb=None, ub=None, tol=1e-9,
             max_iter=100):
    """Minimise ``1/2 x^T Q x + c^T x`` subject to ``A_s x <= b_s``, ``A_d x <= b_d`` and
    ``lb <= x <= ub`` (module docstring; :func:`_solve_qp` with BLAS on one thread)."""
    with _one_blas_thread():
        return _solve_qp(Q, c, A_s, b_s, A_d, b_d, lb, ub, tol, max_iter)


def _solve_qp(Q, c, A_s=None, b_s=None, A_d=None, b_d=None, lb=None, ub=None, tol=1e-9,
              max_iter=100):
    """Minimise ``1/2 x^T Q x + c^T x`` subject to ``A_s x <= b_s``, ``A_d x <= b_d`` and
    ``lb <= x <= ub`` (module docstring).

    Parameters
    ----------
    Q : ndarray (n, n)
        Symmetric positive semi-definite (0 for an LP). The system of each iteration is made
        definite by the bounds' barrier terms, so every variable should have a finite bound
        or enter a row (the SQP's variables all do).
    c : ndarray (n,)
    A_s : scipy.sparse matrix, SparseRows (m_s, n) or None
    b_s : ndarray (m_s,) or None
    A_d : ndarray (m_d, n) or None
    b_d : ndarray (m_d,) or None
    lb, ub : ndarray (n,) or None
        Bounds, ``-inf`` / ``inf`` where absent; ``lb < ub`` where both are finite.
    tol : float
        Relative tolerance of the KKT residuals and of the complementarity.
    max_iter : int

    Returns
    -------
    QPResult

    Raises
    ------
    ValueError
        For inconsistent shapes or ``lb > ub``.
    """
    Q = np.asarray(Q, dtype=float)
    c = np.asarray(c, dtype=float)
    n = c.size
    if Q.shape != (n, n):
        raise ValueError(f"Q must have shape ({n}, {n}), got {Q.shape}")
    rows = A_s if isinstance(A_s, SparseRows) else SparseRows(
        sparse.csr_matrix((0, n)) if A_s is None else A_s)
    A_s = rows.A
    b_s = np.zeros(0) if b_s is None else np.asarray(b_s, dtype=float)
    A_d = np.zeros((0, n)) if A_d is None else np.atleast_2d(np.asarray(A_d, dtype=float))
    b_d = np.zeros(0) if b_d is None else np.asarray(b_d, dtype=float)
    lb = np.full(n, -np.inf) if lb is None else np.asarray(lb, dtype=float)
    ub = np.full(n, np.inf) if ub is None else np.asarray(ub, dtype=float)
    if A_s.shape[1] != n or A_d.shape[1] != n or len(b_s) != A_s.shape[0] \
            or len(b_d) != A_d.shape[0] or lb.shape != (n,) or ub.shape != (n,):
        raise ValueError("solve_qp: inconsistent shapes")
    if np.any(lb > ub):
        raise ValueError("solve_qp: a lower bound above its upper bound")
    fixed = np.isfinite(lb) & np.isfinite(ub) & (ub - lb <= 1e-14 * np.maximum(1.0, abs(lb)))
    if np.any(fixed):
        # a variable fixed by its bounds: give it a sliver of room (the barrier needs one)
        lb, ub = lb.copy(), ub.copy()
        lb[fixed] -= 1e-12 * np.maximum(1.0, abs(lb[fixed]))
        ub[fixed] += 1e-12 * np.maximum(1.0, abs(ub[fixed]))
    A_sT = rows.AT
    has_l, has_u = np.isfinite(lb), np.isfinite(ub)
    m_s, m_d = A_s.shape[0], A_d.shape[0]
    b = np.concatenate([b_s, b_d])
    scale = max(1.0, float(np.max(np.abs(c), initial=0.0)),
                float(np.max(np.abs(b), initial=0.0)))

    def A_mul(x):
        return np.concatenate([A_s @ x, A_d @ x])

    def AT_mul(y):
        return A_sT @ y[:m_s] + A_d.T @ y[m_s:]

    # starting point: 0 (the SQP's current point), moved inside the bounds by a tenth of their
    # width (at most 1)
    x = np.zeros(n)
    both = has_l & has_u
    inset = np.minimum(0.1 * (ub - lb), 1.0)
    x[both] = np.clip(0.0, (lb + inset)[both], (ub - inset)[both])
    only_l, only_u = has_l & ~has_u, has_u & ~has_l
    x[only_l] = np.maximum(0.0, lb[only_l] + 1.0)
    x[only_u] = np.minimum(0.0, ub[only_u] - 1.0)
    w = np.maximum(b - A_mul(x), 1.0)           # row slacks
    y = np.ones(m_s + m_d)                       # row multipliers
    p = np.where(has_l, x - lb, 1.0)             # bound slacks (1 where no bound)
    r = np.where(has_u, ub - x, 1.0)
    # bound multipliers that balance the dual residual at the start (6 of 25 iterations
    # fewer on the SQP's subproblems than ones)
    v0 = Q @ x + c + AT_mul(y)
    zl = np.where(has_l, 1.0 + np.where(has_u, np.maximum(v0, 0.0), np.abs(v0)), 0.0)
    zu = np.where(has_u, 1.0 + np.where(has_l, np.maximum(-v0, 0.0), np.abs(v0)), 0.0)
    n_comp = (m_s + m_d) + int(has_l.sum()) + int(has_u.sum())
    status, it, res = "max_iterations", 0, np.inf
    best, since_best = None, 0
    diag = np.diag_indices(n)
    potrf = linalg.lapack.get_lapack_funcs("potrf", (Q,))
    for it in range(1, max_iter + 1):
        Qx = Q @ x
        r_d = Qx + c + AT_mul(y) - zl + zu
        r_p = A_mul(x) + w - b
        r_l = np.where(has_l, x - p - lb, 0.0)       # p = x - lb (kept as its own variable)
        r_u = np.where(has_u, ub - x - r, 0.0)
        gap = (w @ y + np.sum(p[has_l] * zl[has_l]) + np.sum(r[has_u] * zu[has_u]))
        mu = gap / max(n_comp, 1)
        obj = 0.5 * x @ Qx + c @ x
        res = max(np.max(np.abs(r_d), initial=0.0) / scale,
                  np.max(np.abs(r_p), initial=0.0) / scale,
                  np.max(np.abs(r_l), initial=0.0) / scale,
                  np.max(np.abs(r_u), initial=0.0) / scale,
                  gap / (scale * max(1.0, abs(obj))))
        if best is None or res < best[0]:
            best = (res, x.copy(), y.copy(), zl.copy(), zu.copy(), obj)
            since_best = 0
        else:
            since_best += 1
        if res <= tol:
            status = "optimal"
            break
        if since_best >= 4 and best[0] <= ACCEPTABLE:
            # round-off: as the complementarity vanishes the barrier terms grow without bound
            # and the dual residual stops falling; the best iterate is the answer
            status = "optimal"
            break
        # the reduced (normal) system: (Q + A^T (y / w) A + zl / p + zu / r) dx = rhs
        sy = y / w
        M = Q.copy()
        if m_s:
            rows.add_gram(M, sy[:m_s])
        if m_d:
            M += (A_d.T * sy[m_s:]) @ A_d
        dgl = np.where(has_l, zl / p, 0.0)
        dgu = np.where(has_u, zu / r, 0.0)
        M[diag] += dgl + dgu
        U, info = potrf(M, lower=0, overwrite_a=1, clean=0)
        if info != 0:
            M = Q.copy()
            if m_s:
                rows.add_gram(M, sy[:m_s])
            if m_d:
                M += (A_d.T * sy[m_s:]) @ A_d
            M[diag] += dgl + dgu + 1e-10 * max(1.0, float(np.max(np.abs(dgl + dgu))))
            U, info = potrf(M, lower=0, overwrite_a=1, clean=0)
            if info != 0:
                status = "stalled"
                break
        factor = (U, False)

        def direction(sigma_mu, corr_w=0.0, corr_l=0.0, corr_u=0.0):
            # complementarity targets w y = sigma mu (- the corrector's second-order terms)
            c_w = w * y - sigma_mu + corr_w
            c_l = np.where(has_l, p * zl - sigma_mu + corr_l, 0.0)
            c_u = np.where(has_u, r * zu - sigma_mu + corr_u, 0.0)
            # dw = -r_p - A dx ; dy = (-c_w - y dw) / w ; dp = dx + r_l ; dr = -dx + r_u
            # dzl = (-c_l - zl dp) / p ; dzu = (-c_u - zu dr) / r
            rhs = (-r_d - AT_mul((y * r_p - c_w) / w)
                   + np.where(has_l, (-c_l - zl * r_l) / p, 0.0)
                   - np.where(has_u, (-c_u - zu * r_u) / r, 0.0))
            dx = linalg.cho_solve(factor, rhs, check_finite=False)
            dw = -r_p - A_mul(dx)
            dy = (-c_w - y * dw) / w
            dp = np.where(has_l, dx + r_l, 0.0)
            dr = np.where(has_u, -dx + r_u, 0.0)
            dzl = np.where(has_l, (-c_l - zl * dp) / p, 0.0)
            dzu = np.where(has_u, (-c_u - zu * dr) / r, 0.0)
            return dx, dw, dy, dp, dr, dzl, dzu

        def steps(d):
            dx, dw, dy, dp, dr, dzl, dzu = d
            a_p = min(_max_step(w, dw), _max_step(p[has_l], dp[has_l]),
                      _max_step(r[has_u], dr[has_u]))
            a_d = min(_max_step(y, dy), _max_step(zl[has_l], dzl[has_l]),
                      _max_step(zu[has_u], dzu[has_u]))
            return a_p, a_d

        aff = direction(0.0)
        a_p, a_d = steps(aff)
        dx, dw, dy, dp, dr, dzl, dzu = aff
        gap_aff = ((w + a_p * dw) @ (y + a_d * dy)
                   + np.sum((p + a_p * dp)[has_l] * (zl + a_d * dzl)[has_l])
                   + np.sum((r + a_p * dr)[has_u] * (zu + a_d * dzu)[has_u]))
        sigma = min(1.0, (gap_aff / gap) ** 3) if gap > 0 else 0.0
        d = direction(sigma * mu, dw * dy, dp * dzl, dr * dzu)
        a_p, a_d = steps(d)
        eta = min(0.995, max(0.9, 1.0 - 10.0 * mu / scale))   # fraction to the boundary
        a_p, a_d = min(1.0, eta * a_p), min(1.0, eta * a_d)
        dx, dw, dy, dp, dr, dzl, dzu = d
        if not np.all(np.isfinite(dx)):
            status = "stalled"
            break
        x = x + a_p * dx
        w = w + a_p * dw
        p = np.where(has_l, p + a_p * dp, 1.0)
        r = np.where(has_u, r + a_p * dr, 1.0)
        y = y + a_d * dy
        zl = np.where(has_l, zl + a_d * dzl, 0.0)
        zu = np.where(has_u, zu + a_d * dzu, 0.0)
        if max(a_p, a_d) < 1e-12:
            status = "stalled"
            break
    if status != "optimal" and best is not None:
        res, x, y, zl, zu, obj = best
    x = np.clip(x, lb, ub)
    obj = float(0.5 * x @ (Q @ x) + c @ x)
    return QPResult(x, y[:m_s], y[m_s:], zl, zu, obj, status, it, float(res))
