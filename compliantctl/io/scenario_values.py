"""Values of verification files: SI numbers or quantity strings of any unit, arrays of tables.

Shared by the scenario and sweep parsers (:mod:`compliantctl.io.scenario_file`,
:mod:`compliantctl.io.sweep_file`); the conversion is
:func:`compliantctl.io.units.to_si_base` (the package's one quantity grammar and pint registry).
"""

from __future__ import annotations

from typing import Any

from ..errors import ScenarioError
from .tables import MISSING, Table
from .units import to_si_base

__all__ = ["si_value", "any_quantity", "array_of_tables", "REFERENCE_UNIT"]

#: Placeholder signal name of ``ScenarioDefinition.given``: the unit of every referenced output.
REFERENCE_UNIT = "<reference>"


def si_value(raw: Any, where: str) -> float:
    """A number (SI) or a quantity string in any unit, as its SI base magnitude.

    The dimension is checked later, against the signal the value applies to
    (:func:`compliantctl.io.scenario_file.check_against_model`).

    Parameters
    ----------
    raw : float or str
        The file value: a number, already SI, or a quantity string (``"5 deg"``).
    where : str
        Location for the message (``file: [table] key``).

    Returns
    -------
    float
        The finite magnitude in SI base units.

    Raises
    ------
    ScenarioError
        When the value is neither.
    """
    return to_si_base(raw, where, ScenarioError, example="0.1 rad")


def any_quantity(t: Table, key: str, default: Any = MISSING) -> Any:
    """``t[key]`` through :func:`si_value` (``default`` when absent).

    Parameters
    ----------
    t : Table
        The table holding the key.
    key : str
        The key.
    default : object, optional
        Returned as it is when the key is absent; without one, an absent key is an error.

    Returns
    -------
    float or object
        The value in SI base units, or ``default``.
    """
    raw = t.raw(key, default)
    if raw is default and key not in t:
        return default
    return si_value(raw, t.where(key))


def array_of_tables(t: Table, key: str) -> list[Table]:
    """``t[key]`` as a list of :class:`Table` (one inline table is a list of one).

    Parameters
    ----------
    t : Table
        The parent table.
    key : str
        The key of the array of tables (``[[...key]]``); absent means an empty list.

    Returns
    -------
    list of Table
        One per entry, with key paths ``key[i]`` and :class:`~compliantctl.errors.ScenarioError`
        as their error, bound to the section ``key`` declares when ``t`` has a schema.
    """
    raw = t.raw(key, [])
    if isinstance(raw, dict):
        raw = [raw]
    if not isinstance(raw, list) or not all(isinstance(r, dict) for r in raw):
        raise t.fail(key, f"expected a table or an array of tables ([[...{key}]]), got {raw!r}")
    section = t.section.key(key).section if t.section is not None else None  # the entries' schema
    return [Table(r, t.source, f"{t.key_path(key)}[{i}]", ScenarioError, schema=section) for i, r in enumerate(raw)]
