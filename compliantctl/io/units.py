"""The package's single ``pint`` registry and the conversion of file values to SI floats.

Values in plant, design and catalog files are either plain numbers (taken as SI) or strings
with units (``"5.4e-6 kg*m^2"``, ``"2 arcmin"``); they are converted here, once, and checked
for dimension. Inside the toolbox every quantity is an SI float.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any, Callable

import pint

__all__ = ["ureg", "to_si", "SI_UNITS"]

ureg = pint.UnitRegistry()
ureg.define("count = [] = counts")

#: SI units used inside the toolbox, keyed by the unit string the schemas use.
SI_UNITS = {
    "kg*m^2": "kilogram * meter ** 2",
    "N*m/rad": "newton * meter / radian",
    "N/m": "newton / meter",
    "N*m*s/rad": "newton * meter * second / radian",
    "N*s/m": "newton * second / meter",
    "N*m": "newton * meter",
    "N": "newton",
    "N*m/A": "newton * meter / ampere",
    "V*s/rad": "volt * second / radian",
    "ohm": "ohm",
    "H": "henry",
    "A": "ampere",
    "V": "volt",
    "m": "meter",
    "m^2": "meter ** 2",
    "Pa": "pascal",
    "rad": "radian",
    "rad/s": "radian / second",
    "s": "second",
    "Hz": "hertz",
    "kg": "kilogram",
    "1": "dimensionless",
}


@lru_cache(maxsize=None)
def _unit(unit: str) -> pint.Unit:
    return ureg.Unit(SI_UNITS.get(unit, unit))


def to_si(value: Any, unit: str, where: str, error: Callable[[str], Exception]) -> float:
    """Convert a file value to an SI float in ``unit``.

    Parameters
    ----------
    value : float or str
        A number (already SI) or a string ``"<number> <unit>"`` parsed by pint.
    unit : str
        Target SI unit (a key of :data:`SI_UNITS` or any pint unit expression).
    where : str
        Location for the message, e.g. ``"plants/knee.toml: [load] inertia"``.
    error : callable
        Exception factory called with the message.

    Returns
    -------
    float
        The magnitude in ``unit``.
    """
    target = _unit(unit)
    if isinstance(value, bool):
        raise error(f"{where}: expected a number or a quantity string in {unit}, got {value!r}")
    if isinstance(value, (int, float)):
        return float(value)
    if not isinstance(value, str):
        raise error(f"{where}: expected a number or a quantity string in {unit}, got {value!r}")
    try:
        quantity = ureg.Quantity(value)
    except Exception as exc:  # pint raises several unrelated types on bad strings
        raise error(f"{where}: cannot parse {value!r} as a quantity ({exc}); expected e.g. '1.5 {unit}'") from None
    if not isinstance(quantity, ureg.Quantity):
        return float(quantity)
    # radians are dimensionless in pint; a plain number means SI already
    try:
        return float(quantity.to(target).magnitude)
    except pint.DimensionalityError:
        raise error(
            f"{where}: {value!r} has dimension {quantity.dimensionality}, expected {unit} "
            f"(dimension {target.dimensionality})"
        ) from None
