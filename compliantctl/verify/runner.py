"""Run a verification target's scenarios on the nonlinear plant and judge them.

A :class:`VerificationTarget` (controller, plant, scenarios) is made from a gain file at the
edge (:func:`compliantctl.verifier.load_target`). :func:`run_scenario` simulates one
scenario, and the same scenario with every nonlinearity off and ideal sensors (the linear
closed-loop prediction), computes the metrics and the verdict; :func:`verify_target` runs
them all.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field, fields, replace
from pathlib import Path
from typing import Any, Callable

from .._summary import compact_repr
from .checks.metrics import ScenarioMetrics, Verdict, judge, scenario_metrics
from ..legs.model import LegsModel
from ..legs.servo_stiffness import model_sensitivity
from .engine.nonlinear_plant import nonlinear_plant
from .scenarios.against_model import apply_parameter_changes, check_signal_names
from .scenarios.definition import ScenarioDefinition, VerifyTable, same_field_value
from .scenarios.scenario import NonlinearOptions, Scenario, SensorOptions
from .simulate import simulate
from .walking_run import is_walking, judge_walk, run_walking, walking_metrics

__all__ = ["VerificationTarget", "ScenarioRun", "VerificationResult", "run_scenario", "verify_target"]


@dataclass(frozen=True, kw_only=True)
class VerificationTarget:
    """A controller, the plant it was designed for, and the scenarios to run.

    Attributes
    ----------
    controller : DiscreteController
    model : CompliantModel
        The plant at the design's operating point.
    verify : VerifyTable
        Scenarios and specs.
    gain_file, scenario_file : Path or None
        Where they came from (workers of a sweep reload them from here).
    scenario_origin : str
        How the scenarios were found (for the report).
    notes : tuple of str
        Warnings for the report (e.g. a plant file given with ``--plant``).
    plant_file : Path or None
        The plant file the model was built from.
    plant_override : Path or None
        The plant file given explicitly (``verify --plant``) instead of the recorded one.
    reload : callable or None
        ``reload(gain_file, scenario_file, plant_file=plant_override)`` makes this target again from its
        files (a module-level function, so sweep workers in other processes can call it:
        :func:`compliantctl.verifier.load_target`); None: the target is not made from files.
    """

    controller: Any
    model: Any = field(repr=False)
    verify: VerifyTable
    gain_file: Path | None = None
    scenario_file: Path | None = None
    scenario_origin: str = ""
    notes: tuple[str, ...] = ()
    plant_file: Path | None = None
    plant_override: Path | None = None
    reload: Callable[..., "VerificationTarget"] | None = field(default=None, repr=False, compare=False)

    def __repr__(self) -> str:
        return compact_repr(self)


@dataclass(frozen=True, kw_only=True)
class ScenarioRun:
    """One scenario run: the trajectories, the metrics and the verdict."""

    definition: ScenarioDefinition
    model: Any = field(repr=False)
    trajectory: Any = field(repr=False)
    linear: Any = field(default=None, repr=False)
    metrics: ScenarioMetrics
    verdict: Verdict

    def __repr__(self) -> str:
        return compact_repr(self, f"ScenarioRun {self.definition.name!r}: {'pass' if self.passed else 'FAIL'}")

    @property
    def passed(self) -> bool:
        """True when every check of the verdict passed."""
        return self.verdict.passed


@dataclass(frozen=True, kw_only=True)
class VerificationResult:
    """Every scenario of a target, run and judged."""

    target: VerificationTarget = field(repr=False)
    runs: tuple[ScenarioRun, ...]

    def __repr__(self) -> str:
        return compact_repr(self, f"VerificationResult: {sum(r.passed for r in self.runs)}/{len(self.runs)} scenarios pass")

    @property
    def passed(self) -> bool:
        """True when every scenario run passed (also for a target without scenarios)."""
        return all(r.passed for r in self.runs)


def _foot_check_spring_laws(model: Any, definition: ScenarioDefinition, scenario: Scenario, trajectory: Any,
                            controller: Any) -> tuple:
    """The run's spring laws, which only the legs' foot-contact check reads (else none).

    Building the nonlinear plant's springs costs a sweep run time it does not need, so they are
    built only for a legs run whose spec judges the feet.
    """
    if not isinstance(model, LegsModel) or definition.spec.friction_coefficient is None:
        return ()
    return tuple(nonlinear_plant(model, scenario.nonlinearities, step=trajectory.step or controller.Ts).springs)


def _foot_check_servo(model: Any, definition: ScenarioDefinition, controller: Any) -> tuple | None:
    """The controller and its measurements' sensitivity to the motor angles, for a double-support legs
    run's spin estimate with the motors under the servo (:func:`compliantctl.legs.servo_stiffness.model_sensitivity`);
    None for any other run or one whose spec does not judge the feet."""
    if not isinstance(model, LegsModel) or definition.spec.friction_coefficient is None \
            or model.params.support.closing_frame is None:
        return None
    return (controller,) + model_sensitivity(model, tuple(controller.measurements))


#: The last scenario simulated: (its definition's fields but the parameter changes, the scenario).
_LAST_SCENARIO: list[tuple[tuple, Scenario]] = []


def _scenario_without_changes(definition: ScenarioDefinition) -> Scenario:
    """``Scenario.from_definition(definition)`` with no parameter changes (the run applies them to the plant).

    The scenario reads every field of the definition but its parameter changes, so a sweep's
    runs, whose definitions differ from their base in the changes only (``replace`` keeps the
    other fields' objects, which are immutable, and freezes equal copies of its maps), share
    one: the last one is kept while every other field is the same (:func:`same_field_value`).
    """
    names = _definition_fields(type(definition))
    key = (type(definition),) + tuple(getattr(definition, name) for name in names)
    last = next(iter(_LAST_SCENARIO), None)  # one read: another thread may replace the entry
    if last is not None and len(last[0]) == len(key) and all(same_field_value(a, b) for a, b in zip(last[0], key)):
        return last[1]
    scenario = replace(Scenario.from_definition(definition), parameter_changes=())
    _LAST_SCENARIO[:] = [(key, scenario)]  # (the key holds its objects: their ids stay theirs)
    return scenario


@functools.cache
def _definition_fields(kind: type) -> tuple[str, ...]:
    return tuple(f.name for f in fields(kind) if f.name != "parameter_changes")


def run_scenario(model: Any, controller: Any, definition: ScenarioDefinition, *, linear: bool = True,
                 backend: str = "auto") -> ScenarioRun:
    """Simulate one scenario (and its linear prediction), compute the metrics and judge them.

    Parameters
    ----------
    model : CompliantModel
        Nominal plant; the scenario's parameter changes are applied to it once (the changed
        plant is what the simulations and the metrics take; the controller stays).
    controller : DiscreteController
        The controller, sample time T_s [s]; its references are the tracked outputs.
    definition : ScenarioDefinition
        The scenario: references, events, changes, options and its spec.
    linear : bool
        Also run with every nonlinearity off and ideal sensors, for the linear deviation.
    backend : {"auto", "compiled", "casadi"}
        Passed to :func:`compliantctl.verify.simulate`.

    Returns
    -------
    ScenarioRun
        The changed plant, the trajectory (and the linear one), the metrics and the verdict.

    Raises
    ------
    ScenarioError
        For a name the plant does not have or a parameter change that does not apply.
    """
    if is_walking(definition):  # a pattern walked on the hybrid simulator (contact, impacts, exchanges)
        changed, walk = run_walking(model, controller, definition)
        metrics = walking_metrics(walk, changed, definition)
        return ScenarioRun(definition=definition, model=changed, trajectory=walk, linear=None, metrics=metrics,
                           verdict=judge_walk(metrics, definition))
    check_signal_names(definition, model)
    # the changed plant is built once, here (its changes checked as they apply), and every
    # step below takes it: the scenario the simulation gets carries no change of its own
    # (simulate would apply them again)
    changed = apply_parameter_changes(model, definition.parameter_changes,
                                      where=f"{definition.source}: scenario {definition.name!r}")
    scenario = _scenario_without_changes(definition)
    trajectory = simulate(changed, controller, scenario, backend=backend)
    lin = None
    if linear:
        ideal = replace(scenario, nonlinearities=NonlinearOptions.none(), sensors=SensorOptions.ideal())
        lin = simulate(changed, controller, ideal, backend=backend)
    metrics = scenario_metrics(trajectory, changed, definition, torque_limit=definition.spec.torque_limit,
                               linear=lin, tracked=tuple(controller.references),
                               spring_laws=_foot_check_spring_laws(changed, definition, scenario, trajectory,
                                                                   controller),
                               servo=_foot_check_servo(changed, definition, controller))
    return ScenarioRun(definition=definition, model=changed, trajectory=trajectory, linear=lin, metrics=metrics,
                       verdict=judge(metrics, definition.spec))


def verify_target(target: VerificationTarget, *, linear: bool = True, backend: str = "auto") -> VerificationResult:
    """Run and judge every scenario of ``target``.

    Parameters
    ----------
    target : VerificationTarget
        Controller, plant and scenarios.
    linear : bool
        Also run each scenario's linear prediction (see :func:`run_scenario`).
    backend : {"auto", "compiled", "casadi"}
        Passed to :func:`compliantctl.verify.simulate`.

    Returns
    -------
    VerificationResult
        One :class:`ScenarioRun` per scenario, in the table's order.
    """
    runs = tuple(run_scenario(target.model, target.controller, s, linear=linear, backend=backend)
                 for s in target.verify.scenarios)
    return VerificationResult(target=target, runs=runs)
