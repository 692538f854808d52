"""Scenarios against a plant model: names checked, parameter changes resolved.

A scenario file is parsed without a model (:mod:`compliantctl.io.scenario_file`, which also
checks the units of its quantity strings against the model); before a run,
:func:`check_scenario_names` checks a scenario's names against the plant the gain file was
designed for (its parameter changes only as far as the parameter objects go:
:func:`check_parameter_changes` builds no plant), and :func:`apply_parameter_changes` builds
the changed plant, once per run (:func:`compliantctl.verify.runner.run_scenario`), with errors
named for the scenario.
"""

from __future__ import annotations

from typing import Any

from ...errors import ScenarioError
from ...synthesis.friction_compensation import FRICTION_REFERENCE_PREFIX
from ...plants.changes import applied_parameters, apply_changes, unread_reason, walk

__all__ = ["check_scenario_names", "check_signal_names", "check_parameter_changes", "resolve_parameter_changes",
           "apply_parameter_changes", "unread_parameter"]


def check_scenario_names(scenario: Any, model: Any) -> None:
    """Check a scenario's signal names and parameter changes against a plant model (before simulating it).

    Parameters
    ----------
    scenario : ScenarioDefinition
        The scenario (:mod:`compliantctl.verify.scenarios.definition`).
    model : CompliantModel
        The plant it runs on.

    Raises
    ------
    ScenarioError
        For an output, disturbance or state the model does not have (the message lists the
        valid names), or a parameter change that does not apply to the parameter object (see
        :func:`check_parameter_changes`; no plant is built).
    """
    check_signal_names(scenario, model)
    check_parameter_changes(model, scenario.parameter_changes, where=f"{scenario.source}: scenario {scenario.name!r}")


def check_signal_names(scenario: Any, model: Any) -> None:
    """Check a scenario's references, disturbances and initial offsets name signals of ``model``.

    Parameters
    ----------
    scenario : ScenarioDefinition
        The scenario (:mod:`compliantctl.verify.scenarios.definition`).
    model : CompliantModel
        The plant it runs on (its names do not depend on parameter values).

    Raises
    ------
    ScenarioError
        For an output, disturbance or state the model does not have (the message lists the
        valid names).
    """
    where = f"{scenario.source}: scenario {scenario.name!r}"
    outputs = set(model.output_names)
    # a friction feedforward's smooth sign of a joint's reference velocity (no plant output; joint_trajectory)
    outputs |= {FRICTION_REFERENCE_PREFIX + j for j in getattr(model, "joint_names", ())}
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


def check_parameter_changes(model: Any, changes: tuple[Any, ...], *, where: str = "scenario") -> Any:
    """Apply ``changes`` to ``model``'s parameter object only (no plant is built), with named errors.

    Catches what the parameter objects check: a path that is not a field, a parameter that
    is not a number, a segment or operating torque without a gear curve, a value out of its
    physical range (``__post_init__``), and a parameter the plant's builder does not read
    (:func:`~compliantctl.plants.changes.unread_reason`: the scenario would run the nominal
    plant under the name of a changed one). What only the builder can find (an invalid plant
    from valid parameters) shows when the plant is built (:func:`apply_parameter_changes`).

    Parameters
    ----------
    model : CompliantModel
        The nominal plant (with its parameter object).
    changes : tuple of PlantChange
        The scenario's parameter changes.
    where : str
        What the changes belong to, for messages (file and scenario).

    Returns
    -------
    dataclass instance
        The changed parameter object (``model.params`` itself without changes).

    Raises
    ------
    ScenarioError
        Naming ``where``, when the plant has no parameter object or a change does not apply;
        naming ``where``, the ``parameters`` key, the change, the nominal value and why, for a
        parameter the plant does not read.
    """
    if not changes:
        return model.params
    if model.params is None:
        raise ScenarioError(f"{where}: plant {model.name!r} has no parameter object; parameters cannot change")
    try:
        changed = applied_parameters(model.params, changes)
    except ValueError as exc:  # a bad path, a segment without a curve, a parameter out of its range
        raise ScenarioError(_cannot_apply(where, model, changes, exc)) from None
    for c in changes:
        unread = unread_parameter(model.params, c.path)
        if unread is not None:
            raise ScenarioError(f"{where}: parameters {c.dotted!r} = {c.describe()} (nominal value "
                                f"{float(walk(model.params, c.path)):.6g}, SI): {unread}")
    return changed


def unread_parameter(params: Any, path: Any) -> str | None:
    """Why changing the parameter at ``path`` changes no plant, and what to change instead; None when it is read.

    One wording for the scenarios' parameter changes and the sweep's parameters
    (:func:`~compliantctl.plants.changes.unread_reason` gives the reason).

    Parameters
    ----------
    params : dataclass instance
        The builder's parameter object (``model.params``).
    path : str or tuple of str
        The parameter path (:func:`~compliantctl.plants.changes.parameter_path`).

    Returns
    -------
    str or None
        ``"changes no plant: <reason>; change a parameter the plant reads (...)"``; None for
        a parameter the builder reads.
    """
    unread = unread_reason(params, path)
    if unread is None:
        return None
    return (f"changes no plant: {unread}; change a parameter the plant reads (its drive's fields, e.g. "
            "'...drive.rotor_inertia', or a series-elastic actuator's stiffness), or set tangent_at_equilibrium = "
            "false for this joint in the plant file")


def _cannot_apply(where: str, model: Any, changes: tuple[Any, ...], exc: BaseException) -> str:
    return (f"{where}: parameter change {[c.describe() for c in changes]} cannot be applied to plant "
            f"{model.name!r}: {exc}")


def resolve_parameter_changes(model: Any, changes: tuple[Any, ...], *,
                              where: str = "scenario") -> dict[str, float]:
    """The SI value each change gives its parameter on ``model``, by dotted path (for reports).

    ``scale`` multiplies the nominal value; ``segment = k`` takes the k-th stiffness of the
    gear curve beside the parameter (:mod:`compliantctl.plants.changes`).

    Parameters
    ----------
    model : CompliantModel
        The nominal plant (with its parameter object).
    changes : tuple of PlantChange
        The scenario's parameter changes.
    where : str
        What the changes belong to, for messages (file and scenario).

    Returns
    -------
    dict of str to float
        Dotted parameter path → its value after the changes (SI unit of the parameter).

    Raises
    ------
    ScenarioError
        Naming ``where``, for a bad path, a non-numeric parameter or a value out of its range.
    """
    changed = check_parameter_changes(model, changes, where=where)
    return {c.dotted: float(walk(changed, c.path)) for c in changes}


def apply_parameter_changes(model: Any, changes: tuple[Any, ...], *, where: str = "scenario") -> Any:
    """:func:`compliantctl.plants.changes.apply_changes` with errors named for the scenario.

    Parameters
    ----------
    model : CompliantModel
        The nominal plant.
    changes : tuple of PlantChange
        The scenario's parameter changes (:mod:`compliantctl.plants.changes`).
    where : str
        What the changes belong to, for messages (file and scenario).

    Returns
    -------
    CompliantModel
        The plant rebuilt with the changes; ``model`` itself when there are no changes.

    Raises
    ------
    ScenarioError
        Naming ``where``, when the plant has no parameter object or a change cannot be
        applied (bad path, a segment without a curve, a value out of its range).
    """
    if not changes:
        return model
    if model.params is None:
        raise ScenarioError(f"{where}: plant {model.name!r} has no parameter object; parameters cannot change")
    try:
        return apply_changes(model, changes)
    except ValueError as exc:  # a bad path, a segment without a curve, a parameter out of its range
        raise ScenarioError(_cannot_apply(where, model, changes, exc)) from None
