"""The conversion of file values to SI floats, and the package's single ``pint`` registry.

Values in plant, design, catalog and scenario files are either plain numbers (taken as SI) or
strings with units (``"5.4e-6 kg*m^2"``, ``"2 arcmin"``); they are converted here, once, and
checked for dimension. Inside the toolbox every quantity is an SI float.

Quantity strings come from files, so they are read with a small grammar of their own and never
handed to pint's expression parser (which evaluates ``10**10**10`` and hangs):

.. code-block:: text

    quantity := NUMBER [unit_expr]
    NUMBER   := [+-] (digits [. digits] | . digits) [(e|E) [+-] digits]     (a finite float)
    unit_expr:= factor {("*" | "·" | "/" | whitespace) factor}
    factor   := (NAME | "(" unit_expr ")") [("^" | "**") [+-] DIGIT]       (|exponent| <= 4)
    NAME     := a unit of the registry (letters, digits, "_", "µ", "Ω"), "%" or "°"

Limits: :data:`MAX_QUANTITY_LENGTH` characters, :data:`MAX_UNIT_EXPONENT` on a unit,
:data:`MAX_UNIT_NESTING` levels of parentheses.

A quantity whose unit names are all in :data:`compliantctl.io.unit_table.UNIT_TABLE` (the units
the shipped files use, and their common relatives) is converted with that table's SI factors;
any other is built as the number times the product of the registry's :class:`pint.Unit` objects
and converted by pint, which also words every dimension error. The registry (:data:`ureg`) is
built on first use: about a second that ``compliantctl plants``, ``show`` and ``parts`` do not pay.
"""

from __future__ import annotations

import math
import re
from functools import lru_cache
from typing import TYPE_CHECKING, Any, Callable

from .unit_table import DIMENSIONLESS, UNIT_TABLE, TableUnit

if TYPE_CHECKING:  # pint is imported with the registry, on first use
    import pint

__all__ = ["ureg", "registry", "to_si", "to_si_base", "parse_quantity", "is_dimensionless", "SI_UNITS", "MAX_QUANTITY_LENGTH",
           "MAX_UNIT_EXPONENT", "MAX_UNIT_NESTING"]


@lru_cache(maxsize=None)
def registry() -> pint.UnitRegistry:
    """The package's one ``pint`` registry, built on the first call (about a second).

    Returns
    -------
    pint.UnitRegistry
        pint's default units, plus ``count`` (dimensionless). Also reachable as :data:`ureg`.
    """
    import pint  # start-up: pint (~1 s with its registry) only for units outside the table

    units = pint.UnitRegistry()
    units.define("count = [] = counts")
    return units


def __getattr__(name: str) -> Any:
    # PEP 562: ``ureg`` is the registry, built when first asked for
    if name == "ureg":
        return registry()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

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

#: Longest quantity string read from a file [characters].
MAX_QUANTITY_LENGTH = 200
#: Largest magnitude of an exponent on a unit (``m^4`` is accepted, ``m^5`` is not).
MAX_UNIT_EXPONENT = 4
#: Deepest nesting of parentheses in a unit expression.
MAX_UNIT_NESTING = 4

_NUMBER = re.compile(r"[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?")
_NAME = re.compile(r"[^\W\d]\w*|%|°")
_EXPONENT = re.compile(r"(?:\^|\*\*)\s*([+-]?\d+)")
#: Unit symbols that are not names of the registry.
_SYMBOLS = {"%": "percent", "°": "degree"}


class _Syntax(ValueError):
    """A quantity string outside the grammar (the message says where and what)."""


class _NotInTable(LookupError):
    """A unit name that :data:`~compliantctl.io.unit_table.UNIT_TABLE` does not hold: pint converts it."""


@lru_cache(maxsize=None)
def _unit(unit: str) -> pint.Unit:
    # unit strings of the toolbox's own code (schemas), never of a file
    ureg = registry()
    return ureg.Unit(SI_UNITS.get(unit, unit))


@lru_cache(maxsize=None)
def _table_target(unit: str) -> TableUnit | None:
    """A target unit of the toolbox's code (a key of :data:`SI_UNITS`) from the table, or None."""
    if unit == "1":
        return DIMENSIONLESS
    try:
        parser = _UnitParser(unit, 0, _table_name)
        target = parser.expression(0)
    except (_Syntax, _NotInTable):
        return None
    return target if parser._peek() == "" else None


@lru_cache(maxsize=4096)
def _pint_name(name: str) -> pint.Unit:
    """One unit name of the registry (a bare name: pint resolves prefixes and plurals only)."""
    import pint  # start-up: pint (~1 s with its registry) only for units outside the table

    ureg = registry()
    try:
        canonical = ureg.get_name(_SYMBOLS.get(name, name))
        definition = ureg._units[canonical]  # pint has no public look-up of one definition
    except (pint.errors.PintError, AttributeError, KeyError, ValueError, TypeError):
        raise _Syntax(f"unknown unit {name!r}") from None
    if not getattr(definition, "is_multiplicative", True):
        raise _Syntax(f"{name!r} is an offset unit (a temperature scale); expected a unit that multiplies")
    return ureg.Unit(canonical)


def _table_name(name: str) -> TableUnit:
    """One unit name of :data:`~compliantctl.io.unit_table.UNIT_TABLE`; raises :class:`_NotInTable` otherwise."""
    try:
        return UNIT_TABLE[name]
    except KeyError:
        raise _NotInTable(name) from None


class _UnitParser:
    """Recursive descent over a unit expression (depth bounded by :data:`MAX_UNIT_NESTING`).

    ``unit_of(name)`` gives the unit of one name: a :class:`pint.Unit` of the registry or a
    :class:`~compliantctl.io.unit_table.TableUnit`; both multiply, divide and take powers alike.
    """

    def __init__(self, text: str, pos: int, unit_of: Callable[[str], Any]):
        self.text, self.pos, self.unit_of = text, pos, unit_of

    def _skip(self) -> None:
        while self.pos < len(self.text) and self.text[self.pos].isspace():
            self.pos += 1

    def _peek(self) -> str:
        self._skip()
        return self.text[self.pos] if self.pos < len(self.text) else ""

    def expression(self, depth: int) -> Any:
        unit = self.factor(depth)
        while True:
            nxt = self._peek()
            if nxt == "" or nxt == ")":
                return unit
            if self.text.startswith("**", self.pos):
                raise _Syntax(f"exponent {self.text[self.pos:self.pos + 10]!r} applies to no unit")
            if nxt in "*·":
                self.pos += 1
                unit = unit * self.factor(depth)
            elif nxt == "/":
                self.pos += 1
                unit = unit / self.factor(depth)
            else:  # juxtaposition ("kg cm^2") multiplies, as in the unit tables of datasheets
                unit = unit * self.factor(depth)

    def factor(self, depth: int) -> Any:
        nxt = self._peek()
        if nxt == "(":
            if depth >= MAX_UNIT_NESTING:
                raise _Syntax(f"more than {MAX_UNIT_NESTING} levels of parentheses")
            self.pos += 1
            unit = self.expression(depth + 1)
            if self._peek() != ")":
                raise _Syntax("missing ')'")
            self.pos += 1
        else:
            self._skip()
            match = _NAME.match(self.text, self.pos)
            if match is None:
                shown = repr(self.text[self.pos:self.pos + 10]) if self.pos < len(self.text) else "the end"
                raise _Syntax(f"expected a unit name, found {shown}")
            self.pos = match.end()
            unit = self.unit_of(match.group())
        self._skip()
        match = _EXPONENT.match(self.text, self.pos)
        if match is not None:
            exponent = int(match.group(1)) if len(match.group(1).lstrip("+-")) <= 2 else MAX_UNIT_EXPONENT + 1
            if abs(exponent) > MAX_UNIT_EXPONENT:
                raise _Syntax(f"exponent {match.group(1)} on a unit; expected an integer in "
                              f"[-{MAX_UNIT_EXPONENT}, {MAX_UNIT_EXPONENT}]")
            self.pos = match.end()
            unit = unit ** exponent
        return unit


def _split(text: str) -> tuple[float, str | None, bool]:
    """``text`` as its number, the unit expression after it (None for a bare number) and whether
    that expression divides (``"5 /s"``); raises :class:`_Syntax` for what is not a quantity."""
    if len(text) > MAX_QUANTITY_LENGTH:
        raise _Syntax(f"{len(text)} characters; expected at most {MAX_QUANTITY_LENGTH}")
    stripped = text.strip()
    match = _NUMBER.match(stripped)
    if match is None:
        raise _Syntax("expected a number first")
    try:
        magnitude = float(match.group())
    except OverflowError:  # pragma: no cover - float() of a decimal literal gives inf instead
        magnitude = math.inf
    if not math.isfinite(magnitude):
        raise _Syntax(f"{match.group()} is not a finite number")
    rest = stripped[match.end():]
    if not rest.strip():
        return magnitude, None, False
    rest = rest.lstrip()
    if rest[:1] == "^" or rest.startswith("**"):
        raise _Syntax("an exponent on the number; exponents apply to units only")
    if rest is stripped[match.end():] and rest[0] not in "*·/(" and not _NAME.match(rest):
        raise _Syntax(f"unexpected {rest[:10]!r} after the number")
    divide = rest[:1] == "/"
    if rest[:1] in ("*", "·", "/"):
        rest = rest[1:]  # "2 * m" is 2 m, "5 /s" is 5 s^-1
    return magnitude, rest, divide


def _unit_expression(rest: str, divide: bool, unit_of: Callable[[str], Any]) -> Any:
    """The unit of the expression ``rest`` (after the number), with ``unit_of`` giving each name's unit."""
    parser = _UnitParser(rest, 0, unit_of)
    unit = parser.expression(0)
    if parser._peek() != "":
        raise _Syntax(f"unexpected {rest[parser.pos:parser.pos + 10]!r}")
    return 1 / unit if divide else unit


def _parse(text: str) -> pint.Quantity:
    """``text`` as a pint quantity; raises :class:`_Syntax` (a message without location) otherwise."""
    import pint  # start-up: pint (~1 s with its registry) only for units outside the table

    magnitude, rest, divide = _split(text)
    ureg = registry()
    if rest is None:
        return ureg.Quantity(magnitude, ureg.dimensionless)
    try:
        return ureg.Quantity(magnitude, _unit_expression(rest, divide, _pint_name))
    except (pint.errors.PintError, OverflowError, ZeroDivisionError, TypeError) as exc:  # offset units (degC * m)
        raise _Syntax(f"not a unit expression ({exc})") from None


def _parse_with_table(text: str) -> tuple[float, TableUnit] | None:
    """``text`` as its number and its unit from the table, or None when a name is not in the table
    (then pint converts it, or words the error).

    Raises :class:`_Syntax` for what is not a quantity: the names before the fault are in the
    table, hence pint's, so :func:`_parse` would stop at the same place with the same message.
    """
    magnitude, rest, divide = _split(text)
    if rest is None:
        return magnitude, DIMENSIONLESS
    try:
        return magnitude, _unit_expression(rest, divide, _table_name)
    except _NotInTable:
        return None


def _cannot_parse(text: str, where: str, reason: _Syntax, example: str) -> str:
    return f"{where}: cannot parse {text!r} as a quantity ({reason}); expected e.g. {example!r}"


def parse_quantity(text: str, where: str, error: Callable[[str], Exception], example: str = "1.5 kg*m^2") -> pint.Quantity:
    """A quantity string of a file as a :class:`pint.Quantity` (grammar in the module docstring).

    Builds the pint registry (:func:`registry`); :func:`to_si` and :func:`to_si_base` convert
    the units of :data:`~compliantctl.io.unit_table.UNIT_TABLE` without it.

    Parameters
    ----------
    text : str
        ``"<number> <unit expression>"``, e.g. ``"5.4e-6 kg*m^2"``, ``"2 arcmin"``, ``"10 %"``.
    where : str
        Location for the message, e.g. ``"plants/knee.toml: [load] inertia"``.
    error : callable
        Exception factory (the toolbox error of the file kind) called with the message.
    example : str
        A valid value shown in the message.

    Returns
    -------
    pint.Quantity
        Magnitude (a finite float) times the unit; a bare number is dimensionless.
    """
    try:
        return _parse(text)
    except _Syntax as exc:
        raise error(_cannot_parse(text, where, exc, example)) from None


def is_dimensionless(text: str) -> bool:
    """Whether a quantity string of a file is a pure number or dimensionless (``"1.2"``, ``"25 %"``).

    Read by the grammar of this module (never by pint's expression parser); a string outside the
    grammar counts as dimensionless, so that :func:`to_si` in ``"1"`` reports what is wrong with it.

    Parameters
    ----------
    text : str
        The quantity string.

    Returns
    -------
    bool
        False when it has a unit of some dimension (``"2 m"``; radians are dimensionless, as in pint).
    """
    try:
        tabled = _parse_with_table(text)
        if tabled is not None:
            return tabled[1].dimension == DIMENSIONLESS.dimension
        return bool(_parse(text).dimensionless)
    except _Syntax:
        return True


def _finite(value: float, raw: Any, where: str, error: Callable[[str], Exception], unit: str) -> float:
    if not math.isfinite(value):
        raise error(f"{where}: {raw!r} is not a finite number in {unit}; expected a finite value")
    return value


def to_si(value: Any, unit: str, where: str, error: Callable[[str], Exception]) -> float:
    """Convert a file value to an SI float in ``unit``.

    A quantity string whose units are all in :data:`~compliantctl.io.unit_table.UNIT_TABLE` is
    converted with the table's factors (equal to pint's conversion); any other, and any whose
    dimension is not the unit's, with pint (which words the error).

    Parameters
    ----------
    value : float or str
        A number (already SI) or a quantity string (see :func:`parse_quantity`).
    unit : str
        Target SI unit (a key of :data:`SI_UNITS` or any pint unit expression of the toolbox).
    where : str
        Location for the message, e.g. ``"plants/knee.toml: [load] inertia"``.
    error : callable
        Exception factory called with the message.

    Returns
    -------
    float
        The magnitude in ``unit`` (a number given as a number is returned as it is, also when
        not finite: callers range-check it).
    """
    if isinstance(value, bool):
        raise error(f"{where}: expected a number or a quantity string in {unit}, got {value!r}")
    if isinstance(value, (int, float)):
        try:
            return float(value)
        except OverflowError:  # a TOML integer beyond the float range
            raise error(f"{where}: {value!r} is not a finite number in {unit}; expected a finite value") from None
    if not isinstance(value, str):
        raise error(f"{where}: expected a number or a quantity string in {unit}, got {value!r}")
    try:
        tabled, target = _parse_with_table(value), _table_target(unit)
    except _Syntax as exc:
        raise error(_cannot_parse(value, where, exc, f"1.5 {unit}")) from None
    if tabled is not None and target is not None and tabled[1].dimension == target.dimension:
        magnitude, source = tabled
        # as pint: the magnitude times one factor (radians are dimensionless; a plain number means SI already)
        return _finite(magnitude * (source.factor / target.factor), value, where, error, unit)
    return _to_si_with_pint(value, unit, where, error)


def _to_si_with_pint(value: str, unit: str, where: str, error: Callable[[str], Exception]) -> float:
    """:func:`to_si` of a quantity string by pint (units outside the table, and every dimension error)."""
    import pint  # start-up: pint (~1 s with its registry) only for units outside the table

    target = _unit(unit)
    quantity = parse_quantity(value, where, error, example=f"1.5 {unit}")
    try:
        return _finite(float(quantity.to(target).magnitude), value, where, error, unit)
    except pint.DimensionalityError:
        raise error(
            f"{where}: {value!r} has dimension {quantity.dimensionality}, expected {unit} "
            f"(dimension {target.dimensionality})"
        ) from None
    except (OverflowError, ZeroDivisionError, pint.errors.PintError):
        raise error(f"{where}: {value!r} is not a finite number in {unit}; expected a finite value") from None


def to_si_base(value: Any, where: str, error: Callable[[str], Exception], example: str = "0.1 rad") -> float:
    """A number (SI) or a quantity string of any unit as its SI base magnitude (finite).

    The dimension is the caller's to check (against the signal or parameter it applies to).
    Units of :data:`~compliantctl.io.unit_table.UNIT_TABLE` are converted with the table, any
    other with pint.

    Parameters
    ----------
    value : float or str
        A number (already SI) or a quantity string (see :func:`parse_quantity`).
    where : str
        Location for the message.
    error : callable
        Exception factory called with the message.
    example : str
        A valid value shown in messages.

    Returns
    -------
    float
        The magnitude in SI base units.
    """
    if isinstance(value, bool) or not isinstance(value, (int, float, str)):
        raise error(f"{where}: expected a number (SI) or a quantity string such as {example!r}, got {value!r}")
    if isinstance(value, str):
        try:
            tabled = _parse_with_table(value)
        except _Syntax as exc:
            raise error(_cannot_parse(value, where, exc, example)) from None
        if tabled is not None:
            magnitude = tabled[0] * tabled[1].factor  # a float product: inf on overflow, never an exception
        else:
            import pint  # start-up: pint (~1 s with its registry) only for units outside the table

            quantity = parse_quantity(value, where, error, example=example)
            try:
                magnitude = float(quantity.to_base_units().magnitude)
            except (OverflowError, ZeroDivisionError, pint.errors.PintError):
                magnitude = math.inf
    else:
        try:
            magnitude = float(value)
        except OverflowError:
            magnitude = math.inf
    if not math.isfinite(magnitude):
        raise error(f"{where}: {value!r} is not finite; expected a finite value")
    return magnitude
