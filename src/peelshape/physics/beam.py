"""Geometrically exact (Reissner) plane beam: strains and section stiffness.

The element energy, force and tangent are compiled in :mod:`peelshape.fem.fast`; a plain
numpy transcription that tests check them against lives in tests/oracle.py.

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
