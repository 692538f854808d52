"""Verification at the edge: from a gain file to a verdict and a report directory (what ``compliantctl verify`` does).

:func:`load_target` finds everything a verification needs from a gain file: the controller,
the plant at the design's operating point (:func:`plant_from_gains`: the recorded plant file,
checked against its recorded SHA-256, with the recorded plant changes; the design file is not
read for it) and the scenarios (``--scenario`` file, else the design's inline ``[verify]``, else
``designs/<design>-verify.toml``, else a default step). The runs and verdicts are
:func:`compliantctl.verify.runner.verify_target`; :func:`write_report` writes the report
(content from :mod:`compliantctl.verify.checks.report`, plots from :mod:`compliantctl.plotting.verify_plots`,
and for a legs plant the centre of mass and ZMP from :mod:`compliantctl.plotting.legs_balance`).

The report directory is replaced as a whole (:func:`compliantctl.io.atomic.replaced_directory`):
the report is written into a sibling ``.DIR.tmp-<pid>-XXXX`` and swapped in for ``DIR`` when
complete, so an interrupted or killed run leaves the previous report whole, and a finished run
leaves no stale plot of an earlier one.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
from dataclasses import replace
from pathlib import Path
from typing import Any, Callable

import numpy as np

from . import __version__
from .errors import ScenarioError
from .io.atomic import replaced_directory
from .io.sweep_table import sweep_table_files
from .io.gain_file import load_gains
from .io.gain_plant import plant_from_gains
from .io.plant_file import file_sha256
from .io.scenario_file import check_against_model, check_design_matches, find_scenario_file, load_scenario_file
from .io.plant_file import read_plant
from .io.tables import read_toml
from .plants.trim import holding_currents
from .walking.two_stage import generate_pattern
from .verify.checks.report import REPORT_FILES, REPORT_SCHEMA, report_document, summary_html, summary_markdown
from .verify.runner import VerificationTarget
from .legs.linearize import LegsParams
from .legs.model import LegsModel
from .verify.checks.contact_zmp import run_balance_series
from .verify.scenarios.definition import default_verify_table
from .verify.scenarios.joint_trajectory import JointTrajectory
from .verify.scenarios.scenario import sample_count
from .verify.walking_run import is_walking
from .verify.checks.contact_zmp import scenario_foot
from .verify.wrench_reference import closing_wrench_outputs, with_planned_wrench

__all__ = ["load_target", "plant_from_gains", "write_report", "sweep_identity", "PLOTS"]

#: Plot file suffix → plotting function name in :mod:`compliantctl.plotting.verify_plots`.
PLOTS = {"tracking": "plot_tracking", "torques": "plot_torques", "currents": "plot_currents",
         "commands": "plot_commands"}
#: The report plots of a hybrid walking scenario (:mod:`compliantctl.plotting.walking_verify`).
WALK_PLOTS = {"phases": "plot_walk_phases", "zmp": "plot_walk_zmp", "forces": "plot_walk_forces",
              "touchdowns": "plot_walk_touchdowns", "sole-motion": "plot_walk_sole_motion"}


# ---------------------------------------------------------------------- the target
def _inline_verify(gains: Any) -> Any:
    """The recorded design file's own ``[verify]`` table (only that table is read), or None."""
    design = gains.design_file
    if design is None or not Path(design).is_file():
        return None
    data = read_toml(Path(design), ScenarioError, "design file")
    return load_scenario_file(design) if "verify" in data else None


def _trim_notes(gains: Any, model: Any) -> list[str]:
    """What verify says about the gain file's trim: absent (an older file), or not the plant's own."""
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

    Returns
    -------
    VerificationTarget
        The controller, the plant at the design's operating point, the scenarios checked
        against it, where they came from and the notes for the report; ``reload`` is this
        function (sweep workers make the target again from its files).

    Raises
    ------
    PlantFileError
        The recorded plant file is missing or changed (see :func:`plant_from_gains`).
    ScenarioError
        The scenarios do not fit the plant or the controller, naming the file and the key.
    """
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
    made: dict = {}
    table = replace(table, scenarios=tuple(_played_trajectory(s, model, gains.controller, made)
                                           for s in table.scenarios))
    for s in table.scenarios:
        check_against_model(s, model)
        sample_count(s.duration, gains.controller.Ts, f"{s.source}: scenario {s.name!r}")
        missing = [o for o in s.reference_outputs if o not in gains.controller.references]
        if missing:
            raise ScenarioError(f"{s.source}: scenario {s.name!r} references {missing}, which the controller of "
                                f"{gain_file} does not track; it tracks {list(gains.controller.references)}")
    return VerificationTarget(controller=gains.controller, model=model, verify=table, gain_file=gain_file,
                              scenario_file=chosen, scenario_origin=origin, notes=tuple(notes),
                              plant_file=plant_source, plant_override=Path(plant_file) if plant_file else None,
                              reload=load_target)


def _pattern_trajectory(pattern: tuple[str, Any], made: dict) -> JointTrajectory:
    """The joint trajectory of ``pattern`` = (file, PatternSpec), generated once per file per target."""
    source, spec = pattern
    key = (source, str(spec.plant))
    if key not in made:
        if spec.plant is None:
            raise ScenarioError(f"{source}: plant: the pattern names no legs plant; a trajectory needs one")
        legs = read_plant(spec.plant)
        if not isinstance(legs.params, LegsParams):
            raise ScenarioError(f"{source}: plant: {spec.plant} is not a legs plant (builder = \"legs\")")
        traj = generate_pattern(spec, legs.params)
        motor = np.gradient(traj.motor_angles_in_joint_space, traj.time, axis=0)   # the friction feedforward's sign
        made[key] = JointTrajectory(joint_names=traj.joint_names, time=traj.time, angles=traj.joint_angles,
                                    velocities=traj.joint_velocities, source=str(source), motor_velocities=motor)
    return made[key]


def _walking_pattern(scenario: Any, model: Any) -> Any:
    """The pattern a hybrid walking scenario walks: its pattern file generated on its plant (``hybrid.steps`` steps)."""
    source, spec = scenario.trajectory_pattern
    if spec.plant is None:
        raise ScenarioError(f"{source}: plant: the pattern names no legs plant; a walk needs one")
    legs = read_plant(spec.plant)
    if not isinstance(legs.params, LegsParams) or tuple(legs.params.joint_names) != tuple(model.joint_names):
        raise ScenarioError(f"{scenario.source}: scenario {scenario.name!r}: pattern {source} is made for plant "
                            f"{spec.plant}, whose joints are not those of the gain file's plant {model.name!r}")
    steps = int(dict(scenario.hybrid).get("steps", 0))
    if steps:
        spec = replace(spec, motion=replace(spec.motion, steps=steps))
    return generate_pattern(spec, legs.params)


def _played_trajectory(scenario: Any, model: Any, controller: Any, made: dict) -> Any:
    """The scenario with its trajectory (generated from its pattern file) and outputs resolved, checked against ``model``.

    The outputs default to those ``controller`` tracks. A controller that tracks the closing sole's
    wrench (double support) gets its planned reference from the trajectory
    (:func:`compliantctl.verify.wrench_reference.with_planned_wrench`).
    """
    if is_walking(scenario):
        return replace(scenario, walking_pattern=_walking_pattern(scenario, model))
    if scenario.trajectory is None and scenario.trajectory_pattern is not None:
        scenario = replace(scenario, trajectory=_pattern_trajectory(scenario.trajectory_pattern, made))
    traj = scenario.trajectory
    if traj is None:
        return scenario
    joints = tuple(getattr(model, "joint_names", ()))
    unknown = [j for j in traj.joint_names if j not in joints]
    if unknown:
        raise ScenarioError(f"{scenario.source}: scenario {scenario.name!r}: trajectory file {traj.source} has "
                            f"joint {unknown[0]!r}, which plant {model.name!r} does not have; its joints are "
                            f"{list(joints)} (a pattern made for another plant?)")
    wrench = tuple(o for o in controller.references if o in closing_wrench_outputs(model))
    if wrench and (not scenario.trajectory_outputs or set(wrench) & set(scenario.trajectory_outputs)):
        traj = with_planned_wrench(traj, model, wrench, foot=scenario_foot(scenario))
        scenario = replace(scenario, trajectory=traj)
    outputs = scenario.trajectory_outputs or tuple(o for o in traj.outputs() if o in controller.references)
    if not outputs:
        raise ScenarioError(f"{scenario.source}: scenario {scenario.name!r}: the controller tracks none of the "
                            f"outputs of trajectory file {traj.source} ({list(traj.outputs())}); it tracks "
                            f"{list(controller.references)}")
    return replace(scenario, trajectory_outputs=tuple(outputs))


def sweep_identity(target: VerificationTarget, spec: Any, runs: int | None) -> str:
    """What a sweep's stored runs belong to: a digest of its files, its table and its run count.

    A resumed sweep (``verify --resume``) takes stored runs only under the same identity
    (:class:`compliantctl.io.sweep_state.SweepState`).

    Parameters
    ----------
    target : VerificationTarget
        The target the sweep runs (its gain, scenario and plant files).
    spec : SweepSpec
        The sweep table (parameters, distributions, method, seed, scenarios).
    runs : int or None
        The Monte Carlo run count asked for (None: the table's own).

    Returns
    -------
    str
        SHA-256 hex digest.
    """
    digest = hashlib.sha256()
    for path in (target.gain_file, target.scenario_file, target.plant_file):
        digest.update((file_sha256(path) if path is not None and Path(path).is_file() else "-").encode())
    digest.update(repr((spec, runs, __version__)).encode())
    return digest.hexdigest()


# ---------------------------------------------------------------------- the report directory
def _write(path: Path, write: Callable[[Any], None], mode: str = "w") -> None:
    """One file of the (temporary) report directory, flushed to disk before the swap."""
    with open(path, mode, **({"encoding": "utf-8"} if "b" not in mode else {})) as fh:
        write(fh)
        fh.flush()
        os.fsync(fh.fileno())


def write_report(result: Any, directory: str | Path, *, sweep: Any = None, worst: Any = None,
                 plots: bool = True) -> Path:
    """Write the report of ``result`` (and of an optional sweep) into ``directory``.

    Parameters
    ----------
    result : VerificationResult
    directory : path
        Created if missing; an earlier report there is replaced as a whole once the new one
        is complete (nothing else should live in it: it is replaced, not merged).
    sweep : SweepResult, optional
    worst : ScenarioRun, optional
        The worst sweep run replayed in full (:func:`compliantctl.verify.sweep.replay`): its
        checks and plots join the sweep section.
    plots : bool
        Draw the PNG plots (matplotlib, Agg backend).

    Returns
    -------
    Path
        The directory.
    """
    directory = Path(directory)
    _check_replaceable(directory)
    try:
        with replaced_directory(directory) as building:
            _write_files(building, result, sweep, worst, plots)
    except OSError as exc:
        raise ScenarioError(f"report directory {directory}: cannot write it ({exc.strerror or exc}); any "
                            "previous report there is unchanged") from None
    return directory


def _is_report_file(name: str) -> bool:
    return (name in REPORT_FILES or name.endswith(".png")
            or (name.startswith(".") and name.endswith(".tmp")))


def _check_replaceable(directory: Path) -> None:
    """Refuse to replace a directory that holds anything but an earlier report (``--report ~``)."""
    if not directory.is_dir():
        if directory.exists():
            raise ScenarioError(f"report directory {directory}: exists and is not a directory; give a directory path")
        return
    names = [p.name for p in directory.iterdir()]
    if not names or all(_is_report_file(n) for n in names):
        return
    try:
        schema = json.loads((directory / "metrics.json").read_text(encoding="utf-8")).get("schema", "")
    except (OSError, ValueError, AttributeError):
        schema = ""
    if str(schema).startswith(REPORT_SCHEMA.split("/")[0] + "/"):
        return
    other = sorted(n for n in names if not _is_report_file(n))[:3]
    raise ScenarioError(f"report directory {directory}: holds files that are not a compliantctl report "
                        f"({', '.join(other)}...); the report replaces the whole directory, so give a new or "
                        "an earlier report's directory")


def _write_files(directory: Path, result: Any, sweep: Any, worst: Any, plots: bool) -> None:
    drawn: dict[str, list[str]] = {}
    if plots:
        # matplotlib (and the plotting room over it) only when plots are drawn: start-up time
        import matplotlib
        matplotlib.use("Agg", force=False)
        import matplotlib.pyplot as plt
        from .plotting import legs_balance, verify_plots, walking_verify  # imports matplotlib too
        for run in tuple(result.runs) + ((worst,) if worst is not None else ()):
            names = []
            walk = is_walking(run.definition)
            figures = [(suffix, getattr(walking_verify if walk else verify_plots, fn_name))
                       for suffix, fn_name in (WALK_PLOTS if walk else PLOTS).items()]
            balance = None if walk or not isinstance(run.model, LegsModel) else run_balance_series(run)
            if balance is not None:  # a legs run: its centre of mass and multibody ZMP
                name, margin = run.definition.name, run.definition.spec.min_zmp_margin
                figures += [("com", lambda _r, b=balance, n=name: legs_balance.plot_balance_com(
                                 b, title=f"{n}: centre of mass")),
                            ("zmp", lambda _r, b=balance, n=name, m=margin: legs_balance.plot_balance_zmp(
                                 b, title=f"{n}: multibody ZMP in the support polygon", min_margin=m))]
            for suffix, draw in figures:
                fig = draw(run)
                fname = f"{run.definition.name}-{suffix}.png"
                _write(directory / fname, lambda fh, fig=fig: fig.savefig(fh, format="png", dpi=110), "wb")
                plt.close(fig)
                names.append(fname)
            drawn[run.definition.name] = names
        if sweep is not None and sweep.parameters:
            drawn["sweep"] = []
            for fname, draw in (("sweep.png", verify_plots.plot_sweep),
                                ("sweep-parameters.png", verify_plots.plot_sweep_matrix),
                                ("sweep-checks.png", verify_plots.plot_sweep_checks)):
                fig = draw(sweep)
                _write(directory / fname, lambda fh, fig=fig: fig.savefig(fh, format="png", dpi=110), "wb")
                plt.close(fig)
                drawn["sweep"].append(fname)
    if sweep is not None:  # the sweep as data: one row per run, beside metrics.json
        files, note = sweep_table_files(sweep.table())
        for name, data in files.items():
            _write(directory / name, lambda fh, data=data: fh.write(data), "wb")
        drawn["sweep_table"] = sorted(files)
        if note:
            print(f"note: {note}", file=sys.stderr)
    doc = report_document(result, sweep, worst, toolbox_version=__version__)
    _write(directory / "metrics.json", lambda fh: fh.write(json.dumps(doc, indent=2, sort_keys=True) + "\n"))
    _write(directory / "summary.md", lambda fh: fh.write(summary_markdown(result, sweep, drawn, worst)))
    _write(directory / "summary.html", lambda fh: fh.write(summary_html(result, sweep, drawn, worst)))
