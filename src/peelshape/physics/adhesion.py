"""Van der Waals adhesion: the pointwise law and the section line potentials.

All functions are pure and work elementwise on numpy arrays (docs/model.md §2, paper eq. (5)).

Notation: ``p(r)`` is the interaction pressure (> 0 repulsive), ``gamma(r) = int_r^inf p``
the interaction energy per area; ``r`` is the gap between a material point of the strip's
section and the substrate.  A section of height ``H`` and width ``W`` at axis height ``y``
with rotation ``theta`` has its lower edge at ``r1 = y - H/2 cos(theta)`` and its upper
edge at ``r2 = y + H/2 cos(theta)``.

Section laws (the line potential ``phi`` per unit reference length):

- ``thick``: ``phi = W gamma(r1) / cos(theta)`` (paper eq. (5): the section is a half-space
  seen from the substrate).
- ``exact``: ``phi = W [gamma(r1) - gamma(r2)] / cos(theta)``: the body force integrated over
  the finite section, ``= W H * mean of p over [r1, r2]``; finite for ``cos(theta) -> 0``.

Both return ``phi`` with its first and second partial derivatives in ``(y, theta)``,
which the element routines combine into forces and tangents for each ``contact_forces``
mode.
"""

from __future__ import annotations

import numpy as np

SECTION_LAWS = ("exact", "thick")
CONTACT_FORCES = ("potential", "no_moment", "lever_arm")

# |H cos(theta)| / y below this: use the series of the exact law (the closed form is 0/0
# there).  The series is truncated after h^4, relative error ~ (h / y)^6 < 1e-12; the closed
# form loses ~ eps (y / h)^3 < 1e-10 just above the switch.
_SERIES_SWITCH = 1e-2


def equilibrium_gap(r0):
    """Gap with ``p(r_eq) = 0``: ``r_eq = r0 15^(-1/6)``."""
    return r0 * 15.0 ** (-1.0 / 6.0)


def work_of_adhesion(hamaker, r0):
    """``w_adh = -gamma(r_eq) = 15^(1/3) A_H / (16 pi r0^2)`` (energy per area)."""
    return 15.0 ** (1.0 / 3.0) * hamaker / (16.0 * np.pi * r0**2)


def pressure_derivatives(r, hamaker, r0, order=1):
    """``p(r)`` and its derivatives up to ``order`` (0..4).

    ``p(r) = A_H / (2 pi r0^3) [ (1/45) (r0/r)^9 - (1/3) (r0/r)^3 ]``.

    Returns a list ``[p, p', ..., p^(order)]`` of arrays shaped like ``r``.
    """
    c = hamaker / (2.0 * np.pi * r0**3)
    a9 = c * r0**9 / 45.0   # coefficient of r^-9
    a3 = -c * r0**3 / 3.0   # coefficient of r^-3
    inv = 1.0 / r
    out = []
    k9, k3 = 9, 3
    f9, f3 = a9, a3
    for _ in range(order + 1):
        out.append(f9 * inv**k9 + f3 * inv**k3)
        # d/dr r^-k = -k r^-(k+1)
        f9, f3 = -k9 * f9, -k3 * f3
        k9, k3 = k9 + 1, k3 + 1
    return out


def surface_energy(r, hamaker, r0):
    """``gamma(r) = int_r^inf p = A_H / (2 pi r0^2) [ (1/360)(r0/r)^8 - (1/6)(r0/r)^2 ]``."""
    s = r0 / r
    return hamaker / (2.0 * np.pi * r0**2) * (s**8 / 360.0 - s**2 / 6.0)


def line_potential(y, theta, H, W, hamaker, r0, law="exact"):
    """Line potential of a section and its derivatives.

    Parameters
    ----------
    y, theta : ndarray, shape (m,)
        Axis height above the substrate and section rotation at the m points.
    H, W : ndarray, shape (m,)
        Section height and width at the points.
    hamaker, r0 : float
        Nondimensional Hamaker constant and length scale of the law.
    law : {"exact", "thick"}

    Returns
    -------
    phi, phi_y, phi_t, phi_yy, phi_yt, phi_tt : ndarray, shape (m,)
        ``phi`` per unit reference length and its partial derivatives in ``y`` and
        ``theta``.  Force on the strip along the substrate normal is ``-phi_y``, the
        contact moment ``-phi_t``.
    """
    c = np.cos(theta)
    s = np.sin(theta)
    if law == "thick":
        return _thick(y, c, s, H, W, hamaker, r0)
    if law == "exact":
        return _exact(y, c, s, H, W, hamaker, r0)
    raise ValueError(f"section_law must be one of {SECTION_LAWS}, got {law!r}")


def _thick(y, c, s, H, W, hamaker, r0):
    # phi = W gamma(r1) / c with r1 = y - H/2 c.
    r1 = y - 0.5 * H * c
    g = surface_energy(r1, hamaker, r0)
    p, dp = pressure_derivatives(r1, hamaker, r0, order=1)
    ic = 1.0 / c
    hs = 0.5 * H * s                     # dr1/dtheta
    phi = W * g * ic
    phi_y = -W * p * ic
    # d/dtheta [g / c] = -p hs / c + g s / c^2
    phi_t = W * (-p * hs * ic + g * s * ic * ic)
    phi_yy = -W * dp * ic
    # d/dtheta [-p / c] = -dp hs / c - p s / c^2
    phi_yt = W * (-dp * hs * ic - p * s * ic * ic)
    # d/dtheta of (-p hs / c + g s / c^2), with d hs/dtheta = H/2 c:
    #   -dp hs^2 / c - p (H/2) - p hs s / c^2
    #   - p hs s / c^2 + g (c^2 + 2 s^2) / c^3
    phi_tt = W * (-dp * hs * hs * ic - 0.5 * H * p - 2.0 * p * hs * s * ic * ic
                  + g * (c * c + 2.0 * s * s) * ic**3)
    return phi, phi_y, phi_t, phi_yy, phi_yt, phi_tt


def _exact(y, c, s, H, W, hamaker, r0):
    # phi = W H g(y, h) with h = H c and g(y, h) = [gamma(y - h/2) - gamma(y + h/2)] / h,
    # the mean of p over [y - h/2, y + h/2].  Derivatives of g in (y, h), then the chain rule
    # with dh/dtheta = -H s, d2h/dtheta2 = -H c.
    h = H * c
    g, gy, gh, gyy, gyh, ghh = _mean_pressure(y, h, hamaker, r0)
    WH = W * H
    hp = -H * s
    phi = WH * g
    phi_y = WH * gy
    phi_t = WH * gh * hp
    phi_yy = WH * gyy
    phi_yt = WH * gyh * hp
    phi_tt = WH * (ghh * hp * hp - gh * H * c)
    return phi, phi_y, phi_t, phi_yy, phi_yt, phi_tt


def _mean_pressure(y, h, hamaker, r0):
    """``g(y, h)`` = mean of p over [y - h/2, y + h/2] and its derivatives.

    Closed form where |h| is not small against y, a series in h elsewhere.
    Returns g, g_y, g_h, g_yy, g_yh, g_hh.
    """
    small = np.abs(h) < _SERIES_SWITCH * y
    # Closed form (safe h: avoid division by ~0 where the series is taken instead).
    hs = np.where(small, 1.0, h)
    r1 = y - 0.5 * hs
    r2 = y + 0.5 * hs
    D = surface_energy(r1, hamaker, r0) - surface_energy(r2, hamaker, r0)
    p1, dp1 = pressure_derivatives(r1, hamaker, r0, order=1)
    p2, dp2 = pressure_derivatives(r2, hamaker, r0, order=1)
    Dy = p2 - p1
    Dh = 0.5 * (p1 + p2)
    Dyy = dp2 - dp1
    Dyh = 0.5 * (dp1 + dp2)
    Dhh = 0.25 * (dp2 - dp1)
    ih = 1.0 / hs
    g = D * ih
    gy = Dy * ih
    gyy = Dyy * ih
    gh = (Dh - g) * ih
    gyh = (Dyh - gy) * ih
    ghh = (Dhh - 2.0 * gh) * ih
    if np.any(small):
        # Series: g = p + p'' h^2/24 + p'''' h^4/1920 + O(h^6)
        q = pressure_derivatives(y, hamaker, r0, order=4)
        # p^(5), p^(6) for g_y and g_yy to the same order: cheap enough to compute directly.
        q56 = pressure_derivatives(y, hamaker, r0, order=6)[5:]
        h2 = h * h
        gs = q[0] + q[2] * h2 / 24.0 + q[4] * h2 * h2 / 1920.0
        gys = q[1] + q[3] * h2 / 24.0 + q56[0] * h2 * h2 / 1920.0
        gyys = q[2] + q[4] * h2 / 24.0 + q56[1] * h2 * h2 / 1920.0
        ghs = q[2] * h / 12.0 + q[4] * h2 * h / 480.0
        gyhs = q[3] * h / 12.0 + q56[0] * h2 * h / 480.0
        ghhs = q[2] / 12.0 + q[4] * h2 / 160.0
        g = np.where(small, gs, g)
        gy = np.where(small, gys, gy)
        gyy = np.where(small, gyys, gyy)
        gh = np.where(small, ghs, gh)
        gyh = np.where(small, gyhs, gyh)
        ghh = np.where(small, ghhs, ghh)
    return g, gy, gh, gyy, gyh, ghh


def cutoff_factor(d, start, end):
    """Smooth (C^2) fade ``chi(d)`` of the adhesion with the distance ``d``, and its
    derivatives.

    ``chi = 1`` for ``d <= start``, ``0`` for ``d >= end``, a quintic smoothstep between.
    ``d = y - H/2`` is the lowest any point of the section can be, whatever its rotation, so
    the fade depends on ``y`` alone.  ``end = inf`` disables it.

    Returns
    -------
    chi, dchi, ddchi : ndarray
        ``chi`` and its first two derivatives in ``d`` (hence in ``y``).
    """
    if not np.isfinite(end):
        one = np.ones_like(d)
        return one, 0.0 * one, 0.0 * one
    w = end - start
    t = np.clip((d - start) / w, 0.0, 1.0)
    t2 = t * t
    chi = 1.0 - t2 * t * (10.0 - 15.0 * t + 6.0 * t2)
    dchi = -30.0 * t2 * (1.0 - t) ** 2 / w
    ddchi = -60.0 * t * (1.0 - t) * (1.0 - 2.0 * t) / (w * w)
    return chi, dchi, ddchi


def point_forces(y, theta, H, W, hamaker, r0, law="exact", mode="potential",
                 cutoff=(np.inf, np.inf)):
    """Generalised adhesion forces at points on the (y, theta) dofs and their tangent.

    The forces are the contribution to the residual ``R = dPi/dq`` (i.e. minus the force
    acting on the strip), per unit reference length.  ``cutoff = (start, end)`` fades the
    line potential to zero between those distances of the section from the substrate
    (:func:`cutoff_factor`): ``phi -> chi(y - H/2) phi``.

    Returns
    -------
    phi : ndarray (m,)
        Line potential (energy per length), for every mode.
    f : ndarray (m, 2)
        ``(f_y, f_theta)``.
    k : ndarray (m, 2, 2)
        ``d f / d (y, theta)``; symmetric for ``potential`` only.
    """
    phi, py, pt, pyy, pyt, ptt = line_potential(y, theta, H, W, hamaker, r0, law)
    if np.isfinite(cutoff[1]):
        chi, dchi, ddchi = cutoff_factor(y - 0.5 * H, cutoff[0], cutoff[1])
        phi, py, pt, pyy, pyt, ptt = (chi * phi, chi * py + dchi * phi, chi * pt,
                                      chi * pyy + 2.0 * dchi * py + ddchi * phi,
                                      chi * pyt + dchi * pt, chi * ptt)
    m = np.shape(y)[0]
    f = np.empty((m, 2))
    k = np.empty((m, 2, 2))
    f[:, 0] = py
    k[:, 0, 0] = pyy
    k[:, 0, 1] = pyt
    if mode == "potential":
        f[:, 1] = pt
        k[:, 1, 0] = pyt
        k[:, 1, 1] = ptt
    elif mode == "no_moment":
        # The paper's literal M_c = 0: the force acts on the y dof only.
        f[:, 1] = 0.0
        k[:, 1, 0] = 0.0
        k[:, 1, 1] = 0.0
    elif mode == "lever_arm":
        # The normal force -phi_y acts at the lower edge, whose height moves by
        # d y_low = dy + (H/2) sin(theta) dtheta.
        arm = 0.5 * H * np.sin(theta)
        darm = 0.5 * H * np.cos(theta)
        f[:, 1] = py * arm
        k[:, 1, 0] = pyy * arm
        k[:, 1, 1] = pyt * arm + py * darm
    else:
        raise ValueError(f"contact_forces must be one of {CONTACT_FORCES}, got {mode!r}")
    return phi, f, k
