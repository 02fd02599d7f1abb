"""Geometrically exact (Reissner) plane beam: strains, section stiffness, element terms.

Two-node linear elements with one-point (reduced) integration of the internal terms
(docs/model.md §2; Sauer & Mergel 2014).  Per element the dofs are
``q_e = (x_a, y_a, theta_a, x_b, y_b, theta_b)``: current axis positions and section
rotations of both nodes.

At the element midpoint, with ``a1 = (cos t, sin t)``, ``a2 = (-sin t, cos t)`` and
``t = (theta_a + theta_b)/2``::

    eps   = x' . a1 - 1,   gam = x' . a2,   kappa = theta'

each minus its reference value, and the element energy is
``l/2 [EA (eps-eps0)^2 + GAs (gam-gam0)^2 + EI (kappa-kappa0)^2]``.
All functions are vectorised over elements.
"""

from __future__ import annotations

import numpy as np


def section_stiffness(H, W, E=1.0, nu=0.2, shear_factor=5.0 / 6.0):
    """Section stiffnesses of a rectangular section.

    Parameters
    ----------
    H, W : ndarray, shape (n_el,)
        Height and width at the integration points.

    Returns
    -------
    ndarray, shape (n_el, 3)
        ``(E A, G A_s, E I)`` with ``A = H W``, ``A_s = shear_factor A``, ``I = H^3 W / 12``.
    """
    G = E / (2.0 * (1.0 + nu))
    A = H * W
    return np.stack([E * A, G * shear_factor * A, E * H**3 * W / 12.0], axis=-1)


def section_stiffness_derivatives(H, W, E=1.0, nu=0.2, shear_factor=5.0 / 6.0):
    """Derivatives of :func:`section_stiffness` with respect to the section's H and W.

    Parameters
    ----------
    H, W : ndarray, shape (n_el,)
        Height and width at the integration points.

    Returns
    -------
    d_H, d_W : ndarray, shape (n_el, 3)
        ``d(E A, G A_s, E I)/dH = (E W, G k W, E H^2 W / 4)`` and
        ``d(E A, G A_s, E I)/dW = (E H, G k H, E H^3 / 12)``.
    """
    G = E / (2.0 * (1.0 + nu))
    d_H = np.stack([E * W, G * shear_factor * W, E * H**2 * W / 4.0], axis=-1)
    d_W = np.stack([E * H, G * shear_factor * H, E * H**3 / 12.0], axis=-1)
    return d_H, d_W


def strains(qe, length):
    """Midpoint strains ``(eps, gam, kappa)`` of elements.

    Parameters
    ----------
    qe : ndarray, shape (n_el, 6)
        Dofs of both element nodes.
    length : ndarray, shape (n_el,)
        Reference element lengths.

    Returns
    -------
    ndarray, shape (n_el, 3)
    """
    dx = (qe[:, 3] - qe[:, 0]) / length
    dy = (qe[:, 4] - qe[:, 1]) / length
    t = 0.5 * (qe[:, 2] + qe[:, 5])
    c, s = np.cos(t), np.sin(t)
    return np.stack([dx * c + dy * s - 1.0, -dx * s + dy * c,
                     (qe[:, 5] - qe[:, 2]) / length], axis=-1)


def element_terms(qe, length, stiffness, ref_strain, with_tangent=True):
    """Internal energy, force vector and tangent of beam elements.

    Parameters
    ----------
    qe : ndarray, shape (n_el, 6)
        Dofs of both element nodes.
    length : ndarray, shape (n_el,)
        Reference element lengths.
    stiffness : ndarray, shape (n_el, 3)
        ``(EA, GAs, EI)``.
    ref_strain : ndarray, shape (n_el, 3)
        Strains of the stress-free reference configuration.

    Returns
    -------
    energy : ndarray, shape (n_el,)
    force : ndarray, shape (n_el, 6)
        ``d energy / d qe``.
    tangent : ndarray, shape (n_el, 6, 6) or None
        ``d force / d qe`` (symmetric).
    """
    n = qe.shape[0]
    dx = (qe[:, 3] - qe[:, 0]) / length
    dy = (qe[:, 4] - qe[:, 1]) / length
    t = 0.5 * (qe[:, 2] + qe[:, 5])
    c, s = np.cos(t), np.sin(t)
    eps_raw = dx * c + dy * s - 1.0
    gam_raw = -dx * s + dy * c
    kap = (qe[:, 5] - qe[:, 2]) / length
    de = eps_raw - ref_strain[:, 0]
    dg = gam_raw - ref_strain[:, 1]
    dk = kap - ref_strain[:, 2]
    EA, GA, EI = stiffness[:, 0], stiffness[:, 1], stiffness[:, 2]
    N, Q, M = EA * de, GA * dg, EI * dk
    energy = 0.5 * length * (N * de + Q * dg + M * dk)

    # Strain variations B (n, 3, 6): d(eps, gam, kappa)/d qe.
    il = 1.0 / length
    B = np.zeros((n, 3, 6))
    # d eps: x' . a1 -> a1 / l on x_b, -a1 / l on x_a; d/dtheta_m = gam_raw, theta_m = mean.
    B[:, 0, 0] = -c * il
    B[:, 0, 1] = -s * il
    B[:, 0, 3] = c * il
    B[:, 0, 4] = s * il
    B[:, 0, 2] = B[:, 0, 5] = 0.5 * gam_raw
    # d gam: x' . a2; d/dtheta_m = -(1 + eps_raw)
    B[:, 1, 0] = s * il
    B[:, 1, 1] = -c * il
    B[:, 1, 3] = -s * il
    B[:, 1, 4] = c * il
    B[:, 1, 2] = B[:, 1, 5] = -0.5 * (1.0 + eps_raw)
    B[:, 2, 2] = -il
    B[:, 2, 5] = il

    stress = np.stack([N, Q, M], axis=-1)
    force = length[:, None] * np.einsum("ni,nij->nj", stress, B)
    if not with_tangent:
        return energy, force, None

    DB = stiffness[:, :, None] * B
    K = np.einsum("nij,nik->njk", B, DB)
    # Geometric terms N d2eps + Q d2gam.  Nonzero second derivatives couple the
    # translations with theta_m (d2 eps/dx' dtheta = a2, d2 gam/dx' dtheta = -a1) and
    # theta_m with itself (d2 eps/dtheta2 = -(1+eps), d2 gam/dtheta2 = -gam).
    # Coupling of theta_m (weight 1/2 per node rotation) with x_b - x_a (weight 1/l):
    gx = -0.5 * il * (N * s + Q * c)
    gy = 0.5 * il * (N * c - Q * s)
    gtt = 0.25 * (N * (-(1.0 + eps_raw)) + Q * (-gam_raw))
    G = np.zeros((n, 6, 6))
    for rot in (2, 5):
        G[:, 3, rot] += gx
        G[:, 0, rot] -= gx
        G[:, 4, rot] += gy
        G[:, 1, rot] -= gy
        for rot2 in (2, 5):
            G[:, rot, rot2] += gtt
    # The translation-rotation blocks are symmetric.
    for rot in (2, 5):
        for tr in (0, 1, 3, 4):
            G[:, rot, tr] = G[:, tr, rot]
    K = length[:, None, None] * (K + G)
    return energy, force, K
