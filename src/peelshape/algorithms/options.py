"""The check of a numeric algorithm option, shared by the algorithms' constructors."""

from __future__ import annotations

import math
import numbers

__all__ = ["check_number"]


def check_number(name, value, *, integer=False, low=None, allow_none=False):
    """``value`` as a float (an int with ``integer``), checked.

    Raises
    ------
    ValueError
        ``"<name> must be a finite number >= <low>, got <value>"`` (or "an integer", "or None").
    """
    if value is None and allow_none:
        return None
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool)
    if integer:
        ok = ok and isinstance(value, numbers.Integral)
    if ok:
        ok = math.isfinite(value) and (low is None or value >= low)
    if not ok:
        kind = "an integer" if integer else "a finite number"
        bound = f" >= {low}" if low is not None else ""
        extra = " or None" if allow_none else ""
        raise ValueError(f"{name} must be {kind}{bound}{extra}, got {value!r}")
    return int(value) if integer else float(value)
