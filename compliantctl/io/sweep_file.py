"""Robustness-sweep tables (``[verify.sweep]``) read into a :class:`~compliantctl.verify.scenarios.sweep_spec.SweepSpec`.

The layout is in :mod:`compliantctl.verify.scenarios.sweep_spec`. A grid takes either ``factors``
(dimensionless scale factors of the nominal value) or ``values`` (absolute: quantity strings
with a unit, converted to SI through the package's unit registry; bare SI numbers only with
``relative = false`` stated). A bare number under ``values`` without it is an error naming both
forms, and so is a quantity with a unit where the numbers are factors.
"""

from __future__ import annotations

import math
import re
from typing import Any

import numpy as np

from ..errors import ParameterError, ScenarioError
from ..plants.changes import dotted_path
from ..verify.scenarios.sweep_spec import DISTRIBUTIONS, SWEEP_METHODS, SweepSpec, Uncertainty
from .scenario_values import any_quantity, si_value
from .tables import MISSING, Table
from .units import is_dimensionless, to_si

__all__ = ["parse_sweep_table"]


def _factor(t: Table, key: str, default: Any = MISSING) -> float:
    """``t[key]`` as a dimensionless scale factor (number or ``"25 %"``); a unit is refused."""
    raw = t.raw(key, default)
    if raw is default and key not in t:
        return default
    return _factor_value(raw, t.where(key), "give relative = false for absolute values")


def _factor_value(raw: Any, where: str, instead: str) -> float:
    """A scale factor from a file value; ``instead`` says what to write for a value with a unit."""
    if isinstance(raw, str) and not _dimensionless(raw):
        raise ScenarioError(f"{where} = {raw!r} has a unit, but the numbers here are scale factors of the "
                            f"nominal value; {instead}")
    value = to_si(raw, "1", where, ScenarioError)
    if not math.isfinite(value):
        raise ScenarioError(f"{where} = {raw!r} is not finite; expected a finite scale factor")
    return value


def _dimensionless(raw: str) -> bool:
    """Whether a quantity string parses as a pure number or a dimensionless quantity ("25 %")."""
    return is_dimensionless(raw)  # the package's grammar: pint's parser evaluates "10**10**10" (and hangs)


def _written_unit(raw: Any, where: str) -> dict[str, Any]:
    """``unit`` and ``unit_scale`` of an absolute quantity string as the file wrote it ({} for a bare number)."""
    if not isinstance(raw, str):
        return {}
    unit = re.sub(r"^\s*[+-]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][+-]?\d+)?\s*", "", raw).strip()
    return {"unit": unit, "unit_scale": si_value(f"1 {unit}", where)} if unit else {}


def _grid_entries(t: Table) -> tuple[bool, tuple[float, ...]]:
    """(relative, values) of a grid's ``factors`` or ``values`` list."""
    if "factors" in t and "values" in t:
        raise t.fail("values", "give either factors (scale factors of the nominal value) or values "
                               "(absolute, with units), not both")
    key = "factors" if "factors" in t else "values"
    raw = t.raw(key)
    if not isinstance(raw, list) or not raw:
        raise t.fail(key, f"expected a non-empty list of {key}, got {raw!r}")
    if key == "factors":
        if not t.boolean("relative", True):
            raise t.fail("relative", "factors are relative to the nominal value; for absolute values write "
                                     "values = [...] with units")
        return True, tuple(_factor_value(v, f"{t.where('factors')}[{i}]", "write values = [...] for absolute values")
                           for i, v in enumerate(raw))
    relative = t.boolean("relative", None)
    if relative:
        raise t.fail("relative", "values are absolute; for scale factors of the nominal value write "
                                 f"factors = {raw!r} instead")
    entries = []
    for i, v in enumerate(raw):
        where = f"{t.where('values')}[{i}]"
        if relative is None and not (isinstance(v, str) and not _dimensionless(v)):
            raise ScenarioError(f"{where} = {v!r} has no unit: grid values are absolute and need one (e.g. "
                                f"'8400 N*m/rad'); for scale factors of the nominal value write factors = {raw!r}, "
                                "for SI numbers add relative = false")
        entries.append(si_value(v, where))
    return False, tuple(entries)


def _parse_uncertainty(t: Table, path: str) -> Uncertainty:
    try:
        clean = dotted_path(path)
    except ParameterError as exc:
        raise t.fail("distribution", f"{path!r} is not a parameter path: {exc}") from None
    listed = "values" in t or "factors" in t
    dist = t.string("distribution", "grid" if listed else ("normal" if "std" in t else "uniform"),
                    choices=DISTRIBUTIONS)
    if dist == "grid" and listed:
        relative, values = _grid_entries(t)
        written = {} if relative else _written_unit(t.data["values"][0], t.where("values"))
        t.finish()
        return Uncertainty(path=clean, distribution=dist, relative=relative, values=values, **written)
    relative = t.boolean("relative", True)
    value = (lambda k, d=MISSING: _factor(t, k, d)) if relative else (lambda k, d=MISSING: any_quantity(t, k, d))
    kw: dict[str, Any] = {"path": clean, "distribution": dist, "relative": relative}
    if not relative:
        first = "mean" if dist == "normal" else "low"
        kw.update(_written_unit(t.data.get(first), t.where(first)))
    if dist == "normal":
        kw["mean"] = value("mean", 1.0 if relative else MISSING)
        kw["std"] = value("std")
        if kw["std"] <= 0:
            raise t.fail("std", f"{t.data['std']!r}: expected a standard deviation > 0")
        kw["truncate"] = t.quantity("truncate", "1", 3.0, positive=True)
    else:  # uniform, or a grid of ``points`` in [low, high]
        kw["low"], kw["high"] = value("low"), value("high")
        if not kw["high"] > kw["low"]:
            raise t.fail("high", f"{t.data['high']!r}: expected high > low ({t.data['low']!r})")
        if dist == "grid":
            n = t.integer("points", 3, low=2)
            kw["values"] = tuple(np.linspace(kw["low"], kw["high"], n))
    t.finish()
    return Uncertainty(**kw)


def parse_sweep_table(t: Table, scenario_names: list[str]) -> SweepSpec:
    """A :class:`SweepSpec` from the ``[verify.sweep]`` table ``t`` (scenario names checked).

    Keys: ``method`` (default ``"monte_carlo"``), ``runs`` (default 100), ``seed`` (default 0),
    ``scenarios`` (default all), ``min_pass_rate`` in [0, 1] (default 1) and the table
    ``parameters``, one uncertain parameter per dotted path (at least one).

    Parameters
    ----------
    t : Table
        The ``[verify.sweep]`` table (finished here).
    scenario_names : list of str
        The names of the scenarios of the ``[verify]`` table, which ``scenarios`` must be among.

    Returns
    -------
    SweepSpec
        The sweep.

    Raises
    ------
    ScenarioError
        Naming the file, the key, the value and what was expected.
    """
    method = t.string("method", "monte_carlo", choices=SWEEP_METHODS)
    runs = t.integer("runs", 100, low=1)
    seed = t.integer("seed", 0, low=0)
    names = tuple(t.strings("scenarios", []))
    for n in names:
        if n not in scenario_names:
            raise t.fail("scenarios", f"{n!r} is not a scenario of this table; scenarios: {scenario_names}")
    rate = t.quantity("min_pass_rate", "1", 1.0, low=0.0, high=1.0)
    pt = t.table("parameters")
    params = tuple(_parse_uncertainty(pt.table(k), k) for k in list(pt.keys()))
    pt.finish()
    if not params:
        raise t.fail("parameters", "no parameters to sweep; expected e.g. "
                                   "\"load.inertia\" = { distribution = \"uniform\", low = 0.8, high = 1.3 }")
    t.finish()
    return SweepSpec(method=method, runs=runs, seed=seed, scenarios=names, parameters=params, min_pass_rate=rate)
