"""Scenarios against a plant model: names and units checked, parameter changes resolved.

A scenario file is parsed without a model (:mod:`compliantctl.verify.scenario_file`); before a
run, :func:`check_against_model` checks it against the plant the gain file was designed for,
and :func:`resolve_parameter_changes` turns ``scale``/``segment`` changes into SI values
(paths as in ``model.rebuilt``).
"""

from __future__ import annotations

from dataclasses import fields, is_dataclass
from typing import Any

from ..errors import ScenarioError
from ..io.units import to_si
from .file_values import REFERENCE_UNIT

__all__ = ["check_against_model", "nominal_parameter", "resolve_parameter_changes", "apply_parameter_changes"]


def check_against_model(scenario: Any, model: Any) -> None:
    """Check a scenario's names and units against a plant model (before simulating it).

    Raises
    ------
    ScenarioError
        For an output, disturbance or state the model does not have (the message lists the
        valid names), a quantity of the wrong dimension, or a bad parameter path.
    """
    units = model.signal_units()
    where = f"{scenario.source}: scenario {scenario.name!r}"
    outputs = set(model.output_names)
    for out in scenario.reference_outputs:
        if out not in outputs:
            raise ScenarioError(f"{where}: reference output {out!r} is not an output of plant {model.name!r}; "
                                f"valid outputs: {sorted(outputs)}")
    for d in scenario.disturbance_inputs:
        if d not in model.disturbance_names:
            raise ScenarioError(f"{where}: impact disturbance {d!r} is not a disturbance input of plant "
                                f"{model.name!r}; valid: {list(model.disturbance_names)}")
    for state in scenario.initial_offsets:
        if state not in model.state_names:
            raise ScenarioError(f"{where}: initial offset of {state!r}, which is not a state of plant "
                                f"{model.name!r}; valid states: {list(model.state_names)}")
    for loc, signal, raw in scenario.given:
        for name in (scenario.reference_outputs if signal == REFERENCE_UNIT else (signal,)):
            if isinstance(raw, str) and name in units:
                to_si(raw, units[name], loc, ScenarioError)
    resolve_parameter_changes(model, scenario.parameter_changes, where=where)


def nominal_parameter(params: Any, path: str, where: str) -> tuple[Any, Any]:
    """(parent object, value) at the dotted ``path`` of a (nested) frozen parameter object."""
    parent, obj = None, params
    for part in path.split("."):
        if not is_dataclass(obj) or part not in {f.name for f in fields(obj)}:
            valid = sorted(f.name for f in fields(obj)) if is_dataclass(obj) else []
            raise ScenarioError(f"{where}: parameter path {path!r}: {part!r} is not a field of "
                                f"{type(obj).__name__}; valid: {valid}")
        parent, obj = obj, getattr(obj, part)
    return parent, obj


def resolve_parameter_changes(model: Any, changes: tuple[Any, ...], *,
                              where: str = "scenario") -> dict[str, float]:
    """The SI values the changes give on ``model``'s parameters, keyed by ``rebuilt`` name (``a__b``).

    ``scale`` multiplies the nominal value; ``segment = k`` takes the k-th stiffness of the
    gear curve stored beside the parameter (``gear_curve`` of the same parameter object).
    """
    if model.params is None:
        if changes:
            raise ScenarioError(f"{where}: plant {model.name!r} has no parameter object; parameters cannot change")
        return {}
    out: dict[str, float] = {}
    for ch in changes:
        parent, nominal = nominal_parameter(model.params, ch.path, where)
        if ch.segment is not None:
            curve = getattr(parent, "gear_curve", None)
            if curve is None or not ch.path.endswith("gear_stiffness"):
                raise ScenarioError(f"{where}: parameter {ch.path!r}: 'segment' needs a gear_stiffness with a "
                                    f"gear_curve beside it (a catalog gearbox); use 'value' or 'scale'")
            if ch.segment > len(curve.stiffnesses):
                raise ScenarioError(f"{where}: parameter {ch.path!r}: segment {ch.segment} does not exist; the "
                                    f"gear curve has segments 1..{len(curve.stiffnesses)} {curve.stiffnesses} N*m/rad")
            value = float(curve.stiffnesses[ch.segment - 1])
        elif isinstance(nominal, bool) or not isinstance(nominal, (int, float)):
            raise ScenarioError(f"{where}: parameter {ch.path!r} is a {type(nominal).__name__}, not a number; "
                                "expected the path of a numeric parameter such as 'load.inertia'")
        elif ch.scale is not None:
            value = float(nominal) * ch.scale
        else:
            value = float(ch.value)
        out[ch.path.replace(".", "__")] = value
    return out


def apply_parameter_changes(model: Any, changes: tuple[Any, ...], *, where: str = "scenario") -> Any:
    """``model.rebuilt(...)`` with the changes (the model itself when there are none)."""
    values = resolve_parameter_changes(model, changes, where=where)
    if not values:
        return model
    try:
        return model.rebuilt(**values)
    except ValueError as exc:  # a parameter out of its physical range
        raise ScenarioError(f"{where}: parameter change {values} gives an invalid plant: {exc}") from None
