"""Van der Waals adhesion: the law's names and closed-form constants.

The law itself (pressure, section line potentials, the fade-out window) is compiled in
:mod:`peelshape.fem.fast`, the one implementation the peel uses (docs/model.md §2, paper
eq. (5)); a plain numpy transcription that tests check it against lives in tests/oracle.py.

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

def equilibrium_gap(r0):
    """Gap with ``p(r_eq) = 0``: ``r_eq = r0 15^(-1/6)``."""
    return r0 * 15.0 ** (-1.0 / 6.0)


def work_of_adhesion(hamaker, r0):
    """``w_adh = -gamma(r_eq) = 15^(1/3) A_H / (16 pi r0^2)`` (energy per area)."""
    return 15.0 ** (1.0 / 3.0) * hamaker / (16.0 * np.pi * r0**2)
