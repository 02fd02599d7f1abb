"""Physical units at the boundary: SI (or any unit pint knows) in, L0 / E units inside.

Inside peelshape lengths are in ``L0 = 1 nm``, energies in ``E L0^3`` and forces in
``E L0^2`` with ``E = 2 GPa`` (docs/model.md §1).  Only configs and setups accept quantities with
units ("8 nm", "2 GPa", "1e-19 J"); they are converted here, once.  A bare number is
already nondimensional.  pint is imported lazily so ``import peelshape`` stays light.
"""

from __future__ import annotations

import functools
import numbers

#: Reference scales: length L0 and modulus E.
LENGTH_SCALE = "1 nm"
MODULUS_SCALE = "2 GPa"

#: Dimension name -> (pint dimensionality, scale expression in L0 and E).
_DIMENSIONS = {
    "length": ("[length]", "1 nm"),
    "area": ("[length] ** 2", "1 nm ** 2"),
    "volume": ("[length] ** 3", "1 nm ** 3"),
    "stress": ("[mass] / [length] / [time] ** 2", "2 GPa"),
    "energy": ("[mass] * [length] ** 2 / [time] ** 2", "2 GPa * (1 nm) ** 3"),
    "force": ("[mass] * [length] / [time] ** 2", "2 GPa * (1 nm) ** 2"),
    "curvature": ("1 / [length]", "1 / nm"),
    "dimensionless": ("", "1"),
}

DIMENSIONS = tuple(_DIMENSIONS)


@functools.lru_cache(maxsize=1)
def _registry():
    import pint

    return pint.UnitRegistry()


def nondimensional(value, dimension, field="value"):
    """Convert ``value`` to L0 / E units.

    Parameters
    ----------
    value : float or str
        A bare number (already in L0 / E units) or a string with units, e.g. ``"8 nm"``.
    dimension : str
        One of :data:`DIMENSIONS`.
    field : str
        Name used in error messages.

    Returns
    -------
    float

    Raises
    ------
    ValueError
        If the string does not parse or has the wrong dimension.
    """
    if dimension not in _DIMENSIONS:
        raise ValueError(f"dimension must be one of {DIMENSIONS}, got {dimension!r}")
    if isinstance(value, bool):
        raise ValueError(f"{field}: expected a number or a quantity with units of "
                         f"{dimension}, got {value!r}")
    if isinstance(value, numbers.Real):
        return float(value)
    if not isinstance(value, str):
        raise ValueError(f"{field}: expected a number or a quantity with units of "
                         f"{dimension}, got {value!r}")
    ureg = _registry()
    import pint

    try:
        q = ureg.Quantity(value)
    except (pint.errors.PintError, ValueError, TypeError, AttributeError,
            SyntaxError) as exc:
        raise ValueError(f"{field}: cannot read {value!r} as a quantity ({exc})") from None
    dims, scale = _DIMENSIONS[dimension]
    target = ureg.Quantity(scale)
    if q.dimensionality != target.dimensionality:
        raise ValueError(f"{field}: {value!r} has dimension {q.dimensionality}, expected "
                         f"{dimension} ({dims or 'dimensionless'})")
    return float((q / target).to("dimensionless").magnitude)
