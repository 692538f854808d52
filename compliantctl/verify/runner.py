"""Run a gain file's scenarios on the nonlinear plant and judge them (what ``compliantctl verify`` does).

:func:`load_target` finds everything a verification needs from a gain file: the controller,
the plant at the design's operating point (from the design file the gain file records, else
the plant file and the operating point stored in the gain file) and the scenarios (``--scenario``
file, else the design's inline ``[verify]``, else ``designs/<design>-verify.toml``, else a
default step). :func:`run_scenario` simulates one scenario, and the same scenario with every
nonlinearity off and ideal sensors (the linear closed-loop prediction), computes the metrics
and the verdict.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

from ..errors import ScenarioError
from .metrics import ScenarioMetrics, Verdict, judge, scenario_metrics
from .scenario import sample_count
from .scenario_file import (ScenarioDefinition, VerifyTable, check_design_matches, default_verify_table,
                            find_scenario_file, load_scenario_file)
from .scenario_model import apply_parameter_changes, check_against_model

__all__ = ["VerificationTarget", "ScenarioRun", "VerificationResult", "load_target", "run_scenario", "verify_target"]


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
        Warnings for the report (e.g. a plant file changed since the design).
    """

    controller: Any
    model: Any = field(repr=False)
    verify: VerifyTable
    gain_file: Path | None = None
    scenario_file: Path | None = None
    scenario_origin: str = ""
    notes: tuple[str, ...] = ()


@dataclass(frozen=True, kw_only=True)
class ScenarioRun:
    """One scenario run: the trajectories, the metrics and the verdict."""

    definition: ScenarioDefinition
    model: Any = field(repr=False)
    trajectory: Any = field(repr=False)
    linear: Any = field(default=None, repr=False)
    metrics: ScenarioMetrics
    verdict: Verdict

    @property
    def passed(self) -> bool:
        return self.verdict.passed


@dataclass(frozen=True, kw_only=True)
class VerificationResult:
    """Every scenario of a target, run and judged."""

    target: VerificationTarget = field(repr=False)
    runs: tuple[ScenarioRun, ...]

    @property
    def passed(self) -> bool:
        return all(r.passed for r in self.runs)


def _model_from_gains(gains: Any) -> tuple[Any, Any, list[str]]:
    """(model at the operating point, design spec or None, notes) for a loaded gain file."""
    from ..io.plant_file import file_sha256, load_plant
    notes: list[str] = []
    design = None
    if gains.design_file is not None and Path(gains.design_file).is_file():
        from ..io.design_file import read_design
        design = read_design(gains.design_file)
        model = design.model
    else:
        if gains.design_file is not None:
            notes.append(f"design file {gains.design_file} not found; plant from {gains.plant_file}")
        model = load_plant(gains.plant_file)
        op = dict(gains.metadata.get("plant", {}).get("operating_point", {}) or {})
        if op:
            model = model.rebuilt(**{k.replace(".", "__"): float(v) for k, v in op.items()})
    try:
        if gains.plant_sha256 and file_sha256(gains.plant_file) != gains.plant_sha256:
            notes.append(f"plant file {gains.plant_file} changed since the design (SHA-256 differs): "
                         "the verification uses the current file")
    except OSError:
        pass
    return model, design, notes


def _trim_notes(gains: Any, model: Any) -> list[str]:
    """What verify says about the gain file's trim: absent (an older file), or not the plant's own."""
    from ..plants.trim import holding_currents
    held = holding_currents(model)
    text = ", ".join(f"i_{d.name} = {i:.4g} A" for d, i in zip(model.drives, held))
    if gains.trim is None:
        return [f"the gain file records no trim (written before trims were recorded); the runs start at the "
                f"plant's static equilibrium, holding currents {text}"]
    recorded = [gains.trim.currents.get(f"i_{d.name}") for d in model.drives]
    if any(r is None or abs(r - i) > 1e-6 * max(1.0, abs(i)) for r, i in zip(recorded, held)):
        return [f"the gain file's trim (holding currents {recorded} A) is not the plant's static equilibrium "
                f"({text}): the runs start at the plant's"]
    return []


def load_target(gain_file: str | Path, scenario_file: str | Path | None = None) -> VerificationTarget:
    """Everything ``verify`` needs for a gain file.

    Parameters
    ----------
    gain_file : path
        A gain file (``compliantctl design ... -o``).
    scenario_file : path, optional
        A scenario file (or a design file with ``[verify]``); default: the design's inline
        ``[verify]``, else ``<design-stem>-verify.toml`` beside the design, else one step per
        tracked output.
    """
    from ..io.gain_file import load_gains
    gain_file = Path(gain_file)
    gains = load_gains(gain_file)
    model, design, notes = _model_from_gains(gains)
    notes += _trim_notes(gains, model)
    origin = ""
    chosen: Path | None = None
    if scenario_file is not None:
        chosen = Path(scenario_file)
        table = load_scenario_file(chosen)
        origin = f"scenario file {chosen}"
    elif design is not None and isinstance(design.verify, VerifyTable):
        table = design.verify
        origin = f"[verify] of design file {design.path}"
    elif gains.design_file is not None and (found := find_scenario_file(gains.design_file)) is not None:
        chosen = found
        table = load_scenario_file(found)
        origin = f"scenario file {found} (found next to the design)"
    else:
        units = model.signal_units()
        table = default_verify_table(tuple(gains.references), units, source=str(gain_file))
        origin = "default scenario (no [verify] table and no <design>-verify.toml found)"
        notes.append("no scenarios given: a default 0.05 (SI) step on each tracked output was run")
    check_design_matches(table, gain_file, gains.design_file, gains.design_sha256)
    for s in table.scenarios:
        check_against_model(s, model)
        sample_count(s.duration, gains.controller.Ts, f"{s.source}: scenario {s.name!r}")
        missing = [o for o in s.reference_outputs if o not in gains.controller.references]
        if missing:
            raise ScenarioError(f"{s.source}: scenario {s.name!r} references {missing}, which the controller of "
                                f"{gain_file} does not track; it tracks {list(gains.controller.references)}")
    return VerificationTarget(controller=gains.controller, model=model, verify=table, gain_file=gain_file,
                              scenario_file=chosen, scenario_origin=origin, notes=tuple(notes))


def run_scenario(model: Any, controller: Any, definition: ScenarioDefinition, *, linear: bool = True,
                 backend: str = "auto") -> ScenarioRun:
    """Simulate one scenario (and its linear prediction), compute the metrics and judge them.

    Parameters
    ----------
    model : CompliantModel
        Nominal plant; the scenario's parameter changes are applied to it (the controller stays).
    controller : DiscreteController
    definition : ScenarioDefinition
    linear : bool
        Also run with every nonlinearity off and ideal sensors, for the linear deviation.
    backend : str
        Passed to :func:`compliantctl.verify.simulate`.
    """
    from .scenario import NonlinearOptions, Scenario, SensorOptions
    from .simulate import simulate
    check_against_model(definition, model)
    scenario = Scenario.from_definition(definition, model)
    trajectory = simulate(model, controller, scenario, backend=backend)
    lin = None
    if linear:
        ideal = replace(scenario, nonlinearities=NonlinearOptions.none(), sensors=SensorOptions.ideal())
        lin = simulate(model, controller, ideal, backend=backend)
    changed = apply_parameter_changes(model, definition.parameter_changes,
                                      where=f"{definition.source}: scenario {definition.name!r}")
    metrics = scenario_metrics(trajectory, changed, definition, torque_limit=definition.spec.torque_limit,
                               linear=lin, tracked=tuple(controller.references))
    return ScenarioRun(definition=definition, model=changed, trajectory=trajectory, linear=lin, metrics=metrics,
                       verdict=judge(metrics, definition.spec))


def verify_target(target: VerificationTarget, *, linear: bool = True, backend: str = "auto") -> VerificationResult:
    """Run and judge every scenario of ``target``."""
    runs = tuple(run_scenario(target.model, target.controller, s, linear=linear, backend=backend)
                 for s in target.verify.scenarios)
    return VerificationResult(target=target, runs=runs)

