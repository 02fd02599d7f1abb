"""Compiled (numba) element kernels, band assembly and band solvers: the fast path.

Same physics as :mod:`peelshape.physics` / :class:`peelshape.fem.model.StripModel` (which
stay the reference this is tested against), written as loops over elements and adhesion
points that add straight into LAPACK-style band storage, without temporaries.

Band storage (the ``gbtrf`` layout transposed, so that a column is contiguous in memory;
5 sub- and 5 super-diagonals): ``A[i, j]`` sits at ``ab[j, KV + i - j]`` with ``KV = 10``,
shape ``(ndof, 16)``; entries 0..4 of each column take the fill-in of the pivoted LU.

The model is passed as a tuple of arrays (see :func:`model_arrays`) and the law as a tuple
of floats, so every kernel is a plain function of arrays (cached compilation).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# No floating-point licences for the compiler (fastmath): with fused multiply-adds the
# rounding depended on how a process specialised a function, and results differed in the
# last bit between a serial and a parallel run (measured: 3 % faster, not bit-stable).
_FM = False
# error_model="numpy" on every kernel: a division by zero gives inf / nan (which the drivers
# treat as a failed step) instead of raising ZeroDivisionError out of a peel.

KL = 5
KV = 10                 # row of the diagonal
NROWS = 16              # 2 KL + KU + 1
EXACT, THICK = 0, 1
POTENTIAL, NO_MOMENT, LEVER_ARM = 0, 1, 2
LAW_CODES = {"exact": EXACT, "thick": THICK}
MODE_CODES = {"potential": POTENTIAL, "no_moment": NO_MOMENT, "lever_arm": LEVER_ARM}
_SERIES_SWITCH = 1e-2   # as physics.adhesion


def model_arrays(model):
    """Arrays of a :class:`StripModel` for the kernels.

    Returns
    -------
    tuple
        ``(length (n_el,), stiffness (n_el, 3), ref_strain (n_el, 3), point_element (m,),
        N_a (m,), N_b (m,), weight (m,), H (m,), W (m,))``.
    """
    pts = model.points
    f = np.ascontiguousarray
    return (f(model.length), f(model.stiffness), f(model.ref_strain),
            f(pts.element.astype(np.int64)), f(pts.shape[:, 0]), f(pts.shape[:, 1]),
            f(pts.weight), f(pts.H), f(pts.W))


def law_parameters(model):
    """``(c9, c3, law code, mode code, cutoff start, cutoff end)`` of a StripModel.

    ``p(r) = c9 r^-9 + c3 r^-3``.
    """
    c = model.hamaker / (2.0 * np.pi * model.r0**3)
    return (c * model.r0**9 / 45.0, -c * model.r0**3 / 3.0,
            float(LAW_CODES[model.section_law]), float(MODE_CODES[model.contact_forces]),
            float(model.cutoff[0]), float(model.cutoff[1]))


@njit(cache=True, inline="always", fastmath=_FM, error_model="numpy")
def _edge(r, c9, c3):
    """p, p', gamma at gap r."""
    inv = 1.0 / r
    i2 = inv * inv
    i3 = i2 * inv
    i4 = i2 * i2
    i8 = i4 * i4
    i9 = i8 * inv
    p = c9 * i9 + c3 * i3
    dp = -9.0 * c9 * i9 * inv - 3.0 * c3 * i4
    g = c9 * i8 * 0.125 + c3 * i2 * 0.5
    return p, dp, g


@njit(cache=True, fastmath=_FM, error_model="numpy")
def _p_derivative(r, c9, c3, k):
    """k-th derivative of p at r."""
    a9, a3 = c9, c3
    n9, n3 = 9.0, 3.0
    for _ in range(k):
        a9 *= -n9
        a3 *= -n3
        n9 += 1.0
        n3 += 1.0
    return a9 * r ** (-n9) + a3 * r ** (-n3)


@njit(cache=True, fastmath=_FM, error_model="numpy")
def line_potential(y, c, s, H, W, c9, c3, law):
    """phi and its (y, theta) derivatives at one point (cf. physics.adhesion)."""
    if law == THICK:
        r1 = y - 0.5 * H * c
        p, dp, g = _edge(r1, c9, c3)
        ic = 1.0 / c
        hs = 0.5 * H * s
        phi = W * g * ic
        py = -W * p * ic
        pt = W * (-p * hs * ic + g * s * ic * ic)
        pyy = -W * dp * ic
        pyt = W * (-dp * hs * ic - p * s * ic * ic)
        ptt = W * (-dp * hs * hs * ic - 0.5 * H * p - 2.0 * p * hs * s * ic * ic
                   + g * (c * c + 2.0 * s * s) * ic * ic * ic)
        return phi, py, pt, pyy, pyt, ptt
    h = H * c
    if abs(h) < _SERIES_SWITCH * y:
        q0 = _p_derivative(y, c9, c3, 0)
        q1 = _p_derivative(y, c9, c3, 1)
        q2 = _p_derivative(y, c9, c3, 2)
        q3 = _p_derivative(y, c9, c3, 3)
        q4 = _p_derivative(y, c9, c3, 4)
        q5 = _p_derivative(y, c9, c3, 5)
        q6 = _p_derivative(y, c9, c3, 6)
        h2 = h * h
        g = q0 + q2 * h2 / 24.0 + q4 * h2 * h2 / 1920.0
        gy = q1 + q3 * h2 / 24.0 + q5 * h2 * h2 / 1920.0
        gyy = q2 + q4 * h2 / 24.0 + q6 * h2 * h2 / 1920.0
        gh = q2 * h / 12.0 + q4 * h2 * h / 480.0
        gyh = q3 * h / 12.0 + q5 * h2 * h / 480.0
        ghh = q2 / 12.0 + q4 * h2 / 160.0
    else:
        p1, dp1, g1 = _edge(y - 0.5 * h, c9, c3)
        p2, dp2, g2 = _edge(y + 0.5 * h, c9, c3)
        ih = 1.0 / h
        g = (g1 - g2) * ih
        gy = (p2 - p1) * ih
        gyy = (dp2 - dp1) * ih
        gh = (0.5 * (p1 + p2) - g) * ih
        gyh = (0.5 * (dp1 + dp2) - gy) * ih
        ghh = (0.25 * (dp2 - dp1) - 2.0 * gh) * ih
    WH = W * H
    hp = -H * s
    return (WH * g, WH * gy, WH * gh * hp, WH * gyy, WH * gyh * hp,
            WH * (ghh * hp * hp - gh * H * c))


@njit(cache=True, inline="always", fastmath=_FM, error_model="numpy")
def _scatter4(ab, K4, i0):
    """Add the (y, theta) block of both nodes of the element starting at dof i0."""
    for a in range(4):
        ra = i0 + 1 + (a // 2) * 3 + (a % 2)
        for b in range(4):
            cb = i0 + 1 + (b // 2) * 3 + (b % 2)
            ab[cb, KV + ra - cb] += K4[a, b]


@njit(cache=True, fastmath=_FM, error_model="numpy")
def assemble(q, model, law, with_tangent, R, ab, K4):
    """Energies, residual ``R`` and band tangent ``ab`` (both overwritten) at state ``q``.

    ``K4`` (4, 4) is work space (one element's adhesion block).
    Returns ``(Pi_int, Pi_adh)``.
    """
    length, stiff, ref, pe, Na, Nb, wt, pH, pW = model
    c9, c3, lawf, modef, cut0, cut1 = law
    law_code = int(lawf)
    mode = int(modef)
    ndof = q.shape[0]
    n_el = length.shape[0]
    for i in range(ndof):
        R[i] = 0.0
    if with_tangent:
        for j in range(ndof):
            for r in range(KV - KL, KV + KL + 1):
                ab[j, r] = 0.0
    e_int = 0.0
    be = np.empty(6)
    bg = np.empty(6)
    for e in range(n_el):
        i0 = 3 * e
        l = length[e]
        il = 1.0 / l
        dx = (q[i0 + 3] - q[i0]) * il
        dy = (q[i0 + 4] - q[i0 + 1]) * il
        t = 0.5 * (q[i0 + 2] + q[i0 + 5])
        c = math.cos(t)
        s = math.sin(t)
        eps = dx * c + dy * s - 1.0
        gam = -dx * s + dy * c
        kap = (q[i0 + 5] - q[i0 + 2]) * il
        de = eps - ref[e, 0]
        dg = gam - ref[e, 1]
        dk = kap - ref[e, 2]
        EA = stiff[e, 0]
        GA = stiff[e, 1]
        EI = stiff[e, 2]
        N = EA * de
        Q = GA * dg
        M = EI * dk
        e_int += 0.5 * l * (N * de + Q * dg + M * dk)
        be[0] = -c * il
        be[1] = -s * il
        be[2] = 0.5 * gam
        be[3] = c * il
        be[4] = s * il
        be[5] = 0.5 * gam
        bg[0] = s * il
        bg[1] = -c * il
        bg[2] = -0.5 * (1.0 + eps)
        bg[3] = -s * il
        bg[4] = c * il
        bg[5] = -0.5 * (1.0 + eps)
        # kappa variation: -1/l on theta_a, +1/l on theta_b
        for j in range(6):
            R[i0 + j] += l * (N * be[j] + Q * bg[j])
        R[i0 + 2] -= l * M * il
        R[i0 + 5] += l * M * il
        if with_tangent:
            gx = -0.5 * il * (N * s + Q * c)
            gy = 0.5 * il * (N * c - Q * s)
            gtt = 0.25 * (-N * (1.0 + eps) - Q * gam)
            for k in range(6):
                lbk = l * EA * be[k]
                lgk = l * GA * bg[k]
                ab[i0 + k, KV] += lbk * be[k] + lgk * bg[k]
                for j in range(k + 1, 6):
                    v = lbk * be[j] + lgk * bg[j]
                    ab[i0 + k, KV + j - k] += v
                    ab[i0 + j, KV + k - j] += v
            # bending: EI (1/l)^2 l on the theta block
            kb = EI * il
            ab[i0 + 2, KV] += kb
            ab[i0 + 5, KV] += kb
            ab[i0 + 2, KV + 3] -= kb
            ab[i0 + 5, KV - 3] -= kb
            # geometric stiffness (symmetric): translations x rotations, rotations x rotations
            for rot in (2, 5):
                for tr, val in ((3, gx), (0, -gx), (4, gy), (1, -gy)):
                    ab[i0 + rot, KV + tr - rot] += l * val
                    ab[i0 + tr, KV + rot - tr] += l * val
                for rot2 in (2, 5):
                    ab[i0 + rot2, KV + rot - rot2] += l * gtt
    e_adh = 0.0
    e_open = -1
    m = pe.shape[0]
    for k in range(m):
        H = pH[k]
        e = pe[k]
        i0 = 3 * e
        na = Na[k]
        nb = Nb[k]
        y = na * q[i0 + 1] + nb * q[i0 + 4]
        d = y - 0.5 * H
        if d >= cut1:
            continue            # out of reach: chi = 0 (the cut-off of physics.adhesion)
        t = na * q[i0 + 2] + nb * q[i0 + 5]
        c = math.cos(t)
        s = math.sin(t)
        phi, py, pt, pyy, pyt, ptt = line_potential(y, c, s, H, pW[k], c9, c3, law_code)
        if d > cut0:
            w = cut1 - cut0
            tt = (d - cut0) / w
            t2 = tt * tt
            chi = 1.0 - t2 * tt * (10.0 - 15.0 * tt + 6.0 * t2)
            dchi = -30.0 * t2 * (1.0 - tt) ** 2 / w
            ddchi = -60.0 * tt * (1.0 - tt) * (1.0 - 2.0 * tt) / (w * w)
            pyy = chi * pyy + 2.0 * dchi * py + ddchi * phi
            pyt = chi * pyt + dchi * pt
            py = chi * py + dchi * phi
            pt = chi * pt
            ptt = chi * ptt
            phi = chi * phi
        wk = wt[k]
        e_adh += wk * phi
        fy = py
        kyy = pyy
        kyt = pyt
        if mode == POTENTIAL:
            ft = pt
            kty = pyt
            ktt = ptt
        elif mode == NO_MOMENT:
            ft = 0.0
            kty = 0.0
            ktt = 0.0
        else:
            arm = 0.5 * H * s
            ft = py * arm
            kty = pyy * arm
            ktt = pyt * arm + py * 0.5 * H * c
        R[i0 + 1] += wk * na * fy
        R[i0 + 2] += wk * na * ft
        R[i0 + 4] += wk * nb * fy
        R[i0 + 5] += wk * nb * ft
        if with_tangent:
            # local block over (y_a, t_a, y_b, t_b); points of an element are consecutive
            if e != e_open:
                if e_open >= 0:
                    _scatter4(ab, K4, 3 * e_open)
                e_open = e
                for a in range(4):
                    for b in range(4):
                        K4[a, b] = 0.0
            for a in range(2):
                fa = wk * (na if a == 0 else nb)
                for b in range(2):
                    f = fa * (na if b == 0 else nb)
                    K4[2 * a, 2 * b] += f * kyy
                    K4[2 * a, 2 * b + 1] += f * kyt
                    K4[2 * a + 1, 2 * b] += f * kty
                    K4[2 * a + 1, 2 * b + 1] += f * ktt
    if with_tangent and e_open >= 0:
        _scatter4(ab, K4, 3 * e_open)
    return e_int, e_adh


@njit(cache=True, fastmath=_FM, error_model="numpy")
def apply_dirichlet(ab, fixed):
    """Identity rows and columns for the ``fixed`` dofs (in place)."""
    n = ab.shape[0]
    for j in fixed:
        for r in range(NROWS):
            ab[j, r] = 0.0
        for c in range(max(0, j - KL), min(n, j + KL + 1)):
            ab[c, KV + j - c] = 0.0
        ab[j, KV] = 1.0


@njit(cache=True, fastmath=_FM, error_model="numpy")
def ldlt_factor(ab):
    """LDL^T of a symmetric band matrix without pivoting, in place (lower half of the band).

    Only for positive definite matrices, where it is as stable as Cholesky: returns False on
    the first pivot that is not positive and finite (an indefinite matrix, e.g. past a fold
    or in the relaxation), for the caller to fall back to the pivoted :func:`lu_factor`.  The interior columns run loops of constant length KL (unrolled by
    the compiler), the last KL columns the general ones.
    """
    n = ab.shape[0]
    for j in range(n):
        dj = ab[j, KV]
        if not (dj > 0.0 and math.isfinite(dj)):
            return False
        inv = 1.0 / dj
        if j + KL < n:
            # right-looking update of the trailing block with the unscaled column j
            for k in range(1, KL + 1):
                tk = ab[j, KV + k] * inv
                for i in range(k, KL + 1):
                    ab[j + k, KV + i - k] -= ab[j, KV + i] * tk
            for i in range(1, KL + 1):
                ab[j, KV + i] *= inv
        else:
            m = n - 1 - j
            for k in range(1, m + 1):
                tk = ab[j, KV + k] * inv
                for i in range(k, m + 1):
                    ab[j + k, KV + i - k] -= ab[j, KV + i] * tk
            for i in range(1, m + 1):
                ab[j, KV + i] *= inv
    return True


@njit(cache=True, fastmath=_FM, error_model="numpy")
def ldlt_subst(ab, b):
    """Solve with the factors of :func:`ldlt_factor`; ``b`` overwritten.

    The back substitution sums the far terms first, so that only the last product waits on
    the unknown just computed (the chain of dependent operations is one term per row).
    """
    n = ab.shape[0]
    for j in range(n):                      # L z = b
        bj = b[j]
        for i in range(1, min(KL, n - 1 - j) + 1):
            b[j + i] -= ab[j, KV + i] * bj
    for j in range(n):                      # D
        b[j] /= ab[j, KV]
    for j in range(n - 1, n - 1 - KL, -1):  # L^T x = z: last KL rows
        v = b[j]
        for i in range(n - 1 - j, 0, -1):
            v -= ab[j, KV + i] * b[j + i]
        b[j] = v
    for j in range(n - 1 - KL, -1, -1):     # interior rows
        b[j] = (b[j] - ab[j, KV + 5] * b[j + 5] - ab[j, KV + 4] * b[j + 4]
                - ab[j, KV + 3] * b[j + 3] - ab[j, KV + 2] * b[j + 2]
                - ab[j, KV + 1] * b[j + 1])
    return math.isfinite(b[0]) and math.isfinite(b[n - 1])


@njit(cache=True, fastmath=_FM, error_model="numpy")
def lu_factor(ab, ipiv):
    """LU with partial pivoting of a general band matrix in place (LAPACK gbtf2).

    The fill-in entries 0..KL-1 of each column are cleared here.  Returns False on an
    exactly singular or non-finite matrix.
    """
    n = ab.shape[0]
    for j in range(n):
        for r in range(KL):
            ab[j, r] = 0.0
    ju = 0
    for j in range(n):
        km = min(KL, n - 1 - j)
        p = 0
        big = abs(ab[j, KV])
        for i in range(1, km + 1):
            v = abs(ab[j, KV + i])
            if v > big:
                big = v
                p = i
        ipiv[j] = j + p
        if big == 0.0 or not math.isfinite(big):
            return False
        ju = max(ju, min(j + KV - KL + p, n - 1))
        if p != 0:
            for c in range(j, ju + 1):
                a = ab[c, KV + j - c]
                ab[c, KV + j - c] = ab[c, KV + j + p - c]
                ab[c, KV + j + p - c] = a
        piv = ab[j, KV]
        for i in range(1, km + 1):
            ab[j, KV + i] /= piv
        for c in range(j + 1, ju + 1):
            t = ab[c, KV + j - c]
            if t != 0.0:
                for i in range(1, km + 1):
                    ab[c, KV + j + i - c] -= ab[j, KV + i] * t
    return True


@njit(cache=True, fastmath=_FM, error_model="numpy")
def lu_subst(ab, b, ipiv):
    """Solve with the factors of :func:`lu_factor` (LAPACK gbtrs); ``b`` overwritten."""
    n = ab.shape[0]
    for j in range(n):
        km = min(KL, n - 1 - j)
        p = ipiv[j]
        if p != j:
            a = b[j]
            b[j] = b[p]
            b[p] = a
        bj = b[j]
        for i in range(1, km + 1):
            b[j + i] -= ab[j, KV + i] * bj
    for j in range(n - 1, -1, -1):
        b[j] /= ab[j, KV]
        bj = b[j]
        for i in range(1, min(KV, j) + 1):
            b[j - i] -= ab[j, KV - i] * bj
    return math.isfinite(b[0]) and math.isfinite(b[n - 1])
