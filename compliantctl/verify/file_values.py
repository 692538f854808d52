"""Values of verification files: SI numbers or quantity strings of any unit, arrays of tables.

Shared by the scenario and sweep parsers (:mod:`compliantctl.verify.scenario_file`,
:mod:`compliantctl.verify.sweep_spec`); the conversion itself is pint's, through the package's
one registry.
"""

from __future__ import annotations

import math
from typing import Any

from ..errors import ScenarioError
from ..io.tables import MISSING, Table
from ..io.units import ureg

__all__ = ["si_value", "any_quantity", "array_of_tables", "REFERENCE_UNIT"]

#: Placeholder signal name of ``ScenarioDefinition.given``: the unit of every referenced output.
REFERENCE_UNIT = "<reference>"


def si_value(raw: Any, where: str) -> float:
    """A number (SI) or a quantity string in any unit, as its SI base magnitude.

    The dimension is checked later, against the signal the value applies to
    (:func:`compliantctl.verify.scenario_model.check_against_model`).
    """
    if isinstance(raw, bool) or not isinstance(raw, (int, float, str)):
        raise ScenarioError(f"{where}: expected a number (SI) or a quantity string such as '0.1 rad', got {raw!r}")
    if isinstance(raw, str):
        try:
            q = ureg.Quantity(raw)
        except Exception as exc:  # pint raises several unrelated types on bad strings
            raise ScenarioError(f"{where}: cannot parse {raw!r} as a quantity ({exc}); "
                                f"expected e.g. '0.1 rad' or '5 N*m'") from None
        value = float(q.to_base_units().magnitude) if isinstance(q, ureg.Quantity) else float(q)
    else:
        value = float(raw)
    if not math.isfinite(value):
        raise ScenarioError(f"{where}: {raw!r} is not finite; expected a finite value")
    return value


def any_quantity(t: Table, key: str, default: Any = MISSING) -> Any:
    """``t[key]`` through :func:`si_value` (``default`` when absent)."""
    raw = t.raw(key, default)
    if raw is default and key not in t:
        return default
    return si_value(raw, t.where(key))


def array_of_tables(t: Table, key: str) -> list[Table]:
    """``t[key]`` as a list of :class:`Table` (one inline table is a list of one)."""
    raw = t.raw(key, [])
    if isinstance(raw, dict):
        raw = [raw]
    if not isinstance(raw, list) or not all(isinstance(r, dict) for r in raw):
        raise t.fail(key, f"expected a table or an array of tables ([[...{key}]]), got {raw!r}")
    return [Table(r, t.source, f"{t._sub(key)}[{i}]", ScenarioError) for i, r in enumerate(raw)]
