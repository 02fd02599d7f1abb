"""Exceptions of the model that callers tell apart from defects.

:class:`GeometryError` is raised where the model rejects a strip geometry it cannot represent
(e.g. ``|dH/dS| >= 2``: no reference axis with arc length S exists). An optimisation counts
such a design as failed (:func:`peelshape.problems.peel.peel_design`); any other exception
escaping a peel is a defect, reported as such. This module imports nothing.
"""

from __future__ import annotations

__all__ = ["GeometryError"]


class GeometryError(ValueError):
    """A strip geometry the model cannot represent (a failed design, not a defect)."""
