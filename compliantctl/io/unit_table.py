"""The units that files commonly write, each with its factor to SI and its dimension.

:mod:`compliantctl.io.units` converts a quantity string with this table when every unit name in
it is a key here, and with the package's ``pint`` registry otherwise (building that registry
costs about a second, which every ``compliantctl`` call would pay). Each factor is written as
pint's definition of the unit computes it (``degree = π / 180 * radian`` is ``(1 / 180) * π``,
the order in which pint multiplies the scales of a definition chain), so that a conversion here
equals pint's to the last bit or within one unit in the last place; the tests check every entry
and every quantity string of the shipped files against pint.

As in pint, the radian is dimensionless (``rad/s`` and ``Hz`` have the same dimension) and
temperatures are kelvin only (offset scales such as ``degC`` are not here, and pint refuses them
in a product).

Names are exactly the ones pint reads for the same unit; a name that is not a key (a prefix or a
plural this table does not list, an imperial unit) goes to pint, never to a guess.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["DIMENSIONS", "TableUnit", "UNIT_TABLE", "DIMENSIONLESS"]

#: The base dimensions of :attr:`TableUnit.dimension`, in order.
DIMENSIONS = ("[mass]", "[length]", "[time]", "[current]", "[temperature]")


@dataclass(frozen=True)
class TableUnit:
    """A product of units as its factor to SI and its dimension; ``*``, ``/`` and ``**`` combine them.

    Attributes
    ----------
    factor : float
        SI magnitude of one of this unit (``1e-3`` for ``mm``, ``(1 / 180) * π`` for ``deg``).
    dimension : tuple of int
        Exponents of :data:`DIMENSIONS` (``(1, 1, -2, 0, 0)`` for the newton).
    """

    factor: float
    dimension: tuple[int, ...]

    def __mul__(self, other: TableUnit) -> TableUnit:
        return TableUnit(self.factor * other.factor, tuple(a + b for a, b in zip(self.dimension, other.dimension)))

    def __truediv__(self, other: TableUnit) -> TableUnit:
        return TableUnit(self.factor / other.factor, tuple(a - b for a, b in zip(self.dimension, other.dimension)))

    def __rtruediv__(self, one: int) -> TableUnit:
        if one != 1:
            return NotImplemented
        return TableUnit(1 / self.factor, tuple(-a for a in self.dimension))

    def __pow__(self, exponent: int) -> TableUnit:
        return TableUnit(self.factor ** exponent, tuple(a * exponent for a in self.dimension))


def _unit(factor: float, mass: int = 0, length: int = 0, time: int = 0, current: int = 0,
          temperature: int = 0) -> TableUnit:
    return TableUnit(factor, (mass, length, time, current, temperature))


#: A pure number.
DIMENSIONLESS = _unit(1)

_PI = math.pi  # pint's π (constants_en.txt) parses to this float
_MINUTE = 60
_KG, _M, _S, _A = _unit(1, mass=1), _unit(1, length=1), _unit(1, time=1), _unit(1, current=1)
_NEWTON = _KG * _M / _S ** 2
_VOLT = _NEWTON * _M / (_A * _S)
_OHM = _VOLT / _A
_HENRY = _VOLT * _S / _A
_PASCAL = _NEWTON / _M ** 2


def _scaled(scale: float, unit: TableUnit) -> TableUnit:
    return TableUnit(scale * unit.factor, unit.dimension)


_DEGREE = _unit((1 / 180) * _PI)
_ARCMINUTE = _unit((1 / 60) * (1 / 180) * _PI)

#: Unit name (as a file writes it, and as pint reads it) -> its SI factor and dimension.
UNIT_TABLE: dict[str, TableUnit] = {
    # pure numbers and angles (dimensionless, as in pint)
    "%": _unit(0.01), "percent": _unit(0.01),
    "count": DIMENSIONLESS, "counts": DIMENSIONLESS,
    "rad": DIMENSIONLESS, "radian": DIMENSIONLESS, "radians": DIMENSIONLESS,
    "mrad": _unit(1e-3),
    "deg": _DEGREE, "degree": _DEGREE, "degrees": _DEGREE, "°": _DEGREE,
    "arcmin": _ARCMINUTE, "arcminute": _ARCMINUTE,
    "arcsec": _unit((1 / 60) ** 2 * (1 / 180) * _PI),
    "turn": _unit(2 * _PI), "revolution": _unit(2 * _PI),
    # mass
    "kg": _KG, "kilogram": _KG, "g": _unit(1000 ** -1, mass=1), "gram": _unit(1000 ** -1, mass=1),
    "mg": _unit(1e-3 * 1000 ** -1, mass=1),
    # length
    "m": _M, "meter": _M, "metre": _M, "km": _unit(1e3, length=1), "cm": _unit(1e-2, length=1),
    "mm": _unit(1e-3, length=1), "um": _unit(1e-6, length=1), "µm": _unit(1e-6, length=1),
    # time and rates
    "s": _S, "second": _S, "ms": _unit(1e-3, time=1), "us": _unit(1e-6, time=1), "µs": _unit(1e-6, time=1),
    "min": _unit(_MINUTE, time=1), "minute": _unit(_MINUTE, time=1),
    "h": _unit(60 * _MINUTE, time=1), "hour": _unit(60 * _MINUTE, time=1),
    "Hz": _S ** -1, "hertz": _S ** -1, "kHz": _unit(1e3, time=-1),
    "rpm": _unit(2 * _PI * _MINUTE ** -1, time=-1),
    # mechanics
    "N": _NEWTON, "newton": _NEWTON, "mN": _scaled(1e-3, _NEWTON), "kN": _scaled(1e3, _NEWTON),
    "J": _NEWTON * _M, "joule": _NEWTON * _M, "W": _NEWTON * _M / _S, "watt": _NEWTON * _M / _S,
    "Pa": _PASCAL, "pascal": _PASCAL, "kPa": _scaled(1e3, _PASCAL), "MPa": _scaled(1e6, _PASCAL),
    "GPa": _scaled(1e9, _PASCAL),
    # electricity and temperature
    "A": _A, "ampere": _A, "mA": _scaled(1e-3, _A),
    "V": _VOLT, "volt": _VOLT, "mV": _scaled(1e-3, _VOLT),
    "ohm": _OHM, "Ω": _OHM, "mohm": _scaled(1e-3, _OHM), "kohm": _scaled(1e3, _OHM),
    "H": _HENRY, "henry": _HENRY, "mH": _scaled(1e-3, _HENRY), "uH": _scaled(1e-6, _HENRY),
    "µH": _scaled(1e-6, _HENRY),
    "K": _unit(1, temperature=1), "kelvin": _unit(1, temperature=1),
}
