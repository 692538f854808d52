"""Run a gain file's scenarios on the nonlinear plant and judge them (what ``compliantctl verify`` does).

:func:`load_target` finds everything a verification needs from a gain file: the controller,
the plant at the design's operating point (:func:`plant_from_gains`: the recorded plant file,
checked against its recorded SHA-256, with the recorded plant changes; the design file is not
read) and the scenarios (``--scenario`` file, else the design's inline ``[verify]``, else
``designs/<design>-verify.toml``, else a default step). :func:`run_scenario` simulates one
scenario, and the same scenario with every nonlinearity off and ideal sensors (the linear
closed-loop prediction), computes the metrics and the verdict.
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

__all__ = ["VerificationTarget", "ScenarioRun", "VerificationResult", "load_target", "plant_from_gains",
           "run_scenario", "verify_target"]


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


def plant_from_gains(gains: Any, gain_file: str | Path, plant_file: str | Path | None = None
                     ) -> tuple[Any, Path, list[str]]:
    """The plant a gain file's controller was designed for, from the gain file alone.

    The recorded plant file is loaded and checked against its recorded SHA-256, then the
    recorded plant changes (``plant.changes``: the design's operating point, tuned λ...) are
    applied (:func:`compliantctl.plants.changes.apply_changes`). The design file is not read.

    Parameters
    ----------
    gains : GainSet
        From :func:`compliantctl.io.gain_file.load_gains`.
    gain_file : path
        The gain file (for messages).
    plant_file : path, optional
        A plant file to use instead of the recorded one (``verify --plant``): no digest check;
        the returned notes say so.

    Returns
    -------
    model : CompliantModel
        The plant at the design's operating point.
    source : Path
        The plant file used.
    notes : list of str
        For the report: an explicit plant, a version-1 gain file.

    Raises
    ------
    PlantFileError
        The recorded plant file is missing or changed since the design (its SHA-256 differs),
        naming the file and the ``--plant`` way out; or the recorded changes do not apply.
    """
    from ..errors import ParameterError, PlantFileError
    from ..io.plant_file import file_sha256, load_plant
    from ..plants.changes import apply_changes
    notes: list[str] = []
    recorded = Path(gains.plant_file)
    if plant_file is None:
        source = recorded
        if not recorded.is_file():
            raise PlantFileError(f"{gain_file}: the plant file it was designed for, {recorded}, is not found; restore "
                                 "it, or verify on another plant file with --plant FILE")
        digest = file_sha256(recorded)
        if gains.plant_sha256 and digest != gains.plant_sha256:
            raise PlantFileError(f"{gain_file}: plant file {recorded} changed since the design (SHA-256 {digest[:12]}... "
                                 f"differs from the recorded {gains.plant_sha256[:12]}...): the controller was designed "
                                 "for the file as it was. Redesign with `compliantctl design`, or verify this "
                                 f"controller on the file as it is now with --plant {recorded}")
    else:
        source = Path(plant_file)
        if not source.is_file():
            raise PlantFileError(f"--plant {source}: plant file not found")
        same = gains.plant_sha256 and file_sha256(source) == gains.plant_sha256
        notes.append(f"plant file {source} given with --plant, not the recorded {recorded}"
                     + (" (same SHA-256 as recorded)" if same else
                        " (its SHA-256 differs from the recorded one: the controller was designed for another plant)"))
    model = load_plant(source)
    try:
        model = apply_changes(model, gains.plant_changes)
    except ParameterError as exc:
        raise PlantFileError(f"{gain_file}: the recorded plant changes "
                             f"{[c.describe() for c in gains.plant_changes]} do not apply to plant file {source}: "
                             f"{exc}") from None
    if gains.metadata.get("schema") == "compliantctl-gains/1":
        notes.append("gain file schema compliantctl-gains/1: its plant.operating_point values are applied as set "
                     "values; an operating torque's effect on the springs was not recorded (regenerate the file with "
                     "`compliantctl design` for the full record)")
    return model, source, notes


def _inline_verify(gains: Any) -> Any:
    """The recorded design file's own ``[verify]`` table (only that table is read), or None."""
    from ..io.tables import read_toml
    design = gains.design_file
    if design is None or not Path(design).is_file():
        return None
    data = read_toml(Path(design), ScenarioError, "design file")
    return load_scenario_file(design) if "verify" in data else None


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


def load_target(gain_file: str | Path, scenario_file: str | Path | None = None, *,
                plant_file: str | Path | None = None) -> VerificationTarget:
    """Everything ``verify`` needs for a gain file.

    The plant comes from the gain file alone (:func:`plant_from_gains`); the design file is
    never read for it. Scenarios are found by path: ``scenario_file``, else the ``[verify]``
    table of the recorded design file (only that table is read), else
    ``<design-stem>-verify.toml`` beside it, else one step per tracked output.

    Parameters
    ----------
    gain_file : path
        A gain file (``compliantctl design ... -o``).
    scenario_file : path, optional
        A scenario file (or a design file with ``[verify]``).
    plant_file : path, optional
        Verify on this plant file instead of the recorded one (``verify --plant``); the
        target's notes say so.
    """
    from ..io.gain_file import load_gains
    from ..io.plant_file import file_sha256
    gain_file = Path(gain_file)
    gains = load_gains(gain_file)
    model, plant_source, notes = plant_from_gains(gains, gain_file, plant_file)
    notes += _trim_notes(gains, model)
    origin = ""
    chosen: Path | None = None
    inline = None if scenario_file is not None else _inline_verify(gains)
    if scenario_file is not None:
        chosen = Path(scenario_file)
        table = load_scenario_file(chosen)
        origin = f"scenario file {chosen}"
    elif inline is not None:
        table = inline
        chosen = Path(gains.design_file)
        origin = f"[verify] of design file {gains.design_file}"
        if gains.design_sha256 and file_sha256(gains.design_file) != gains.design_sha256:
            notes.append(f"design file {gains.design_file} changed since the design; only its [verify] table is "
                         "used, the plant is the one the gain file records")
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
                              scenario_file=chosen, scenario_origin=origin, notes=tuple(notes),
                              plant_file=plant_source, plant_override=Path(plant_file) if plant_file else None)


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

