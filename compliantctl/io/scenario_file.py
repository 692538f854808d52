"""Verification scenarios and pass/fail specs from TOML (``[verify]`` tables).

A ``[verify]`` table lives inline in a design file or in a scenario file
``designs/<design>-verify.toml`` next to it (``compliantctl verify`` finds that file when the
design has no inline table). Layout::

    schema = "compliantctl-verify/1"     # scenario files only
    design = "ccub-knee-servo.toml"      # optional: the design these scenarios are for (checked)

    [verify]
    duration = "0.6 s"                   # default for every scenario
    seed = 1                             # default noise seed
    nonlinear = "all"                    # or a table of switches (see the engine's NonlinearOptions)

    [verify.sensors]                     # SensorOptions fields (quantisation, noise ...)

    [verify.spec]                        # pass/fail thresholds (every key optional)
    stable = true
    max_overshoot = "15 %"
    max_rise_time = "0.1 s"
    max_settling_time = "0.3 s"
    settling_band = "2 %"
    max_rms_error = "0.01 rad"           # SI value of the tracked output
    max_peak_error = "0.05 rad"
    max_final_error = "0.2 deg"          # steady-state offset (mean error, last 10 % of the run)
    max_residual_oscillation = "0.1 deg" # limit cycle (peak-to-peak error, last 10 % of the run)
    max_torque_fraction = 1.0            # peak gearbox torque / catalog limit
    torque_limit = "peak"                # peak | periodic_peak | average | rated
    max_current_fraction = 1.0           # peak winding current / motor peak current
    max_rms_current_fraction = 1.0       # RMS winding current / continuous current (catalog)
    max_average_torque_fraction = 1.0    # mean |gearbox torque| / catalog limit below
    average_torque_limit = "average"     # average | rated
    max_saturation_time = "0.05 s"       # time the supply voltage clips
    max_linear_deviation = "20 %"        # nonlinear vs linear closed loop, of the tracked outputs
    min_zmp_margin = "1 cm"              # legs: the multibody ZMP this far inside the support polygon
    friction_coefficient = 0.8           # legs: mu of the soles; each welded sole must not lift, rotate or slide
    max_spin_slip = "0.1 mm"             # legs: a sole's rim may creep this far turning about its normal (double support)
    max_sole_slip = "0.1 mm"             # walks: a sole may creep this far sliding (double support)
    max_sole_lift = "0.1 mm"             # walks: a sole's rim may rise this high tilting about an edge (double support)

    [verify.spec.max_peak_error]         # an error threshold per output instead, each in its unit
    theta_r_knee = "3 deg"               # (an output the table does not name is not checked by it)
    l_sole_fy = "10 N"

    [[verify.scenario]]
    name = "step"
    duration = "0.5 s"
    step = [{ output = "theta_L", amplitude = "0.1 rad", time = "0.05 s" }]
    sine = [{ output = "theta_L", amplitude = "0.02 rad", frequency = "2 Hz" }]
    ramp = [{ output = "theta_L", amplitude = "0.1 rad", start = "0.1 s", duration = "0.3 s", shape = "quintic" }]
                                         # linear | cosine | quintic (minimum jerk): a transition, not a step
    impact = [{ disturbance = "tau_L", amplitude = "5 N*m", start = "0.3 s", width = "10 ms" }]
    trajectory = "../out/ccub-dance.npz" # a pattern's joint angles as references (relative to this file;
                                         # the motion from its first sample, see verify.scenarios.joint_trajectory),
                                         # or a pattern file (.toml) whose trajectory verify generates
    trajectory_outputs = ["theta_r_knee"]  # the outputs it drives (default: those the controller tracks)
    initial = { theta_L = "0.01 rad", theta_m = "0.01 rad" }   # offsets of named states at t = 0
                                         # (offset a load and its motor together to start with
                                         #  the spring undeflected; one alone preloads it)
    parameters = { "load.inertia" = { scale = 1.3 }, gear_stiffness = { segment = 1 } }
    nonlinear = { backlash = false }     # overrides of the [verify] switches
    spec = { max_overshoot = "25 %" }    # overrides of [verify.spec]

    [verify.sweep]                       # robustness sweep (compliantctl verify --sweep [N])
    method = "monte_carlo"               # or "grid" (Cartesian product of the parameters' grids)
    runs = 200
    seed = 7
    scenarios = ["step"]                 # default: every scenario
    min_pass_rate = "95 %"

    [verify.sweep.parameters]            # relative = true (default): factors of the nominal value
    "load.inertia" = { distribution = "uniform", low = 0.8, high = 1.2 }
    gear_damping = { distribution = "normal", mean = 1.0, std = "25 %" }   # clipped at 3 sigma
    gear_stiffness = { distribution = "grid", values = ["8400 N*m/rad", "13000 N*m/rad"] }   # absolute
    "actuator.cable_stiffness" = { distribution = "grid", factors = [0.7, 1.0, 1.3] }       # of the nominal

A scenario file's ``design`` (relative to the scenario file) must name the design the gain
file was made from (the same file, or a file with the SHA-256 the gain file records);
``compliantctl verify`` refuses the scenarios otherwise (:func:`check_design_matches`).

Parameter paths are those of the builder's parameter object (dots or ``__``); a change is
``{ value = ... }`` (SI number or quantity), ``{ scale = ... }`` (times the nominal) or, for a
gear stiffness, ``{ segment = k }`` (the k-th stiffness segment, 1-based, of the gearbox curve
beside it; the gearbox's operating torque moves into that segment). A legs plant's URDF links are
``links[<link>].mass`` (``"links[pelvis].mass" = { scale = 1.3 }``; the link's inertia about its
centre of mass scales with it, :mod:`compliantctl.legs.link_masses`). They parse into the plant
changes of :mod:`compliantctl.plants.changes`, applied on the plant the gain file records.
Nothing here is executed; unknown keys are errors naming file, key, value and what was expected.
"""

from __future__ import annotations

import math
import os
from dataclasses import MISSING as DATACLASS_MISSING, fields, is_dataclass, replace
from pathlib import Path
from typing import Any, Mapping

from ..errors import ParameterError, PatternError, ScenarioError
from ..plants.changes import PlantChange, ScaleValue, SetValue, StiffnessSegment, parameter_path
from ..verify.scenarios.scenario import HybridOptions, NonlinearOptions, SensorOptions
from ..verify.scenarios.definition import (AVERAGE_TORQUE_LIMITS, RAMP_SHAPES, TORQUE_LIMITS, LoadPulse,
                                          OutputLimits, RampReference, ScenarioDefinition, SineReference,
                                          StepReference, VerifySpec,
                                          VerifyTable)
from ..verify.scenarios.against_model import check_scenario_names
from .pattern_file import read_pattern
from .plant_sections import file_sha256
from .scenario_schema import SCENARIO_FILE, VERIFY, VERIFY_SCHEMA
from .scenario_values import REFERENCE_UNIT, any_quantity, array_of_tables, si_value
from .sweep_file import parse_sweep_table
from .tables import MISSING, Table, read_toml
from .trajectory_file import read_joint_trajectory
from .units import to_si

__all__ = ["parse_verify_table", "load_scenario_file", "check_against_model", "check_design_matches",
           "find_scenario_file", "VERIFY_SCHEMA"]

#: Keys of a scenario's "nonlinear" value that mean every effect on / off.
_PRESETS = ("all", "none")


# ---------------------------------------------------------------------- spec
_SPEC_FIELDS = {f.name for f in fields(VerifySpec)}


def _parse_spec(t: Table, base: VerifySpec, given: list[tuple[str, str, Any]]) -> VerifySpec:
    """Thresholds of ``t`` over ``base``; ``false`` switches a threshold off.

    Quantity strings of the tracking-error thresholds are appended to ``given`` for the unit
    check against the referenced outputs (:func:`check_against_model`).
    """
    values: dict[str, Any] = {}
    for key in list(t.keys()):
        if key not in _SPEC_FIELDS:
            continue
        if t.data[key] is False and key != "stable":
            t.raw(key)
            values[key] = None
            continue
        if key == "stable":
            values[key] = t.boolean(key)
        elif key == "torque_limit":
            values[key] = t.string(key, choices=TORQUE_LIMITS)
        elif key == "average_torque_limit":
            values[key] = t.string(key, choices=AVERAGE_TORQUE_LIMITS)
        elif key in ("max_overshoot", "settling_band", "max_torque_fraction", "max_current_fraction",
                     "max_rms_current_fraction", "max_average_torque_fraction", "max_linear_deviation",
                     "max_touchdown_torque_fraction"):
            values[key] = t.quantity(key, "1", nonnegative=True)
            if key == "settling_band" and not 0 < values[key] < 1:
                raise t.fail(key, f"{t.data[key]!r}: expected a fraction in (0, 1), e.g. '2 %'")
        elif key in ("max_rise_time", "max_settling_time", "max_saturation_time"):
            values[key] = t.quantity(key, "s", nonnegative=True)
        elif key == "min_zmp_margin":
            values[key] = t.quantity(key, "m")
        elif key in ("max_spin_slip", "max_sole_slip", "max_sole_lift"):
            values[key] = t.quantity(key, "m", nonnegative=True)
        elif key in ("friction_coefficient", "stable_floor_counts"):
            values[key] = t.quantity(key, "1", nonnegative=True)
        elif isinstance(t.data[key], dict):  # a limit per output, each in that output's unit
            values[key] = _output_limits(t.table(key), given)
        else:  # errors in the tracked output's SI unit, checked against the model later
            if isinstance(t.data[key], str):
                given.append((t.where(key), REFERENCE_UNIT, t.data[key]))
            values[key] = any_quantity(t, key)
            if values[key] < 0:
                raise t.fail(key, f"{t.data[key]!r}: expected a value >= 0")
    t.finish()
    return VerifySpec(**{**{f.name: getattr(base, f.name) for f in fields(base)}, **values})


def _output_limits(t: Table, given: list[tuple[str, str, Any]]) -> OutputLimits:
    """A tracking-error threshold given per output (``[verify.spec.max_rms_error]``: output = limit).

    Each value is a number (SI) or a quantity in its output's unit, recorded in ``given`` for the
    unit check against the model (:func:`check_against_model`, which also refuses a name that is
    not an output of the plant).
    """
    limits = []
    for name in list(t.keys()):
        raw = t.data[name]
        given.append((t.where(name), name, raw))
        value = any_quantity(t, name)
        if value < 0:
            raise t.fail(name, f"{raw!r}: expected a value >= 0")
        limits.append((str(name), value))
    t.finish()
    if not limits:
        raise t.error(f"{t.source}: [{t.path}]: an empty table; name each tracked output with its limit "
                      "(e.g. theta_r_knee = \"1 deg\", l_sole_fy = \"5 N\") or give one value for all")
    return OutputLimits(tuple(limits))


# ---------------------------------------------------------------------- engine options
def _field_default(f: Any) -> Any:
    if f.default is not DATACLASS_MISSING:
        return f.default
    if f.default_factory is not DATACLASS_MISSING:
        return f.default_factory()
    return None


def _options(t: Table, cls: Any) -> dict[str, Any]:
    """Option values of ``t`` checked against the fields of the dataclass ``cls``.

    Booleans stay booleans, integers integers, anything else becomes an SI float (numbers or
    quantity strings).
    """
    known = {f.name: f for f in fields(cls)} if cls is not None and is_dataclass(cls) else None
    out: dict[str, Any] = {}
    for key in list(t.keys()):
        if key == "preset":
            continue
        raw = t.data[key]
        if known is not None and key not in known:
            raise t.fail(key, f"unknown option; valid options: {sorted(known)}")
        default = _field_default(known[key]) if known is not None else raw
        if isinstance(default, Mapping):  # e.g. operating torques or counts by signal name
            sub = t.table(key)
            out[key] = {k: (sub.integer(k) if isinstance(sub.data[k], int) and not isinstance(sub.data[k], bool)
                            else any_quantity(sub, k)) for k in list(sub.keys())}
            sub.finish()
        elif isinstance(default, bool):
            out[key] = t.boolean(key)
        elif isinstance(default, int) and isinstance(raw, int) and not isinstance(raw, bool):
            out[key] = t.integer(key)
        elif isinstance(default, str):
            out[key] = t.string(key)
        elif isinstance(raw, bool):
            raise t.fail(key, f"expected a number or a quantity string, got {raw!r}")
        else:
            out[key] = any_quantity(t, key)
    t.finish()
    return out


def _nonlinear(parent: Table, key: str, base: Mapping[str, Any], cls: Any) -> dict[str, Any]:
    """``nonlinear = "all" | "none"`` or a table of switches (with an optional ``preset``)."""
    if key not in parent:
        return dict(base)
    raw = parent.data[key]
    if isinstance(raw, str):
        preset = parent.string(key, choices=_PRESETS)
        return {"preset": preset}
    t = parent.table(key)
    out = dict(base)
    if "preset" in t:
        out = {"preset": t.string("preset", choices=_PRESETS)}
    out.update(_options(t, cls))
    _validate_options(cls, out, parent.where(key))
    return out


def _validate_options(cls: Any, values: Mapping[str, Any], where: str) -> None:
    """Let the engine's option class check ranges now, so a bad file fails when it is read."""
    make = getattr(cls, "from_mapping", None)
    if make is not None:
        try:
            make(dict(values), where)
        except ScenarioError as exc:
            text = str(exc)
            raise ScenarioError(text if text.startswith(where) else f"{where}: {text}") from None


# ---------------------------------------------------------------------- scenario pieces
def _parse_parameters(t: Table) -> tuple[PlantChange, ...]:
    changes: list[PlantChange] = []
    for path in list(t.keys()):
        raw = t.data[path]
        where = t.where(path)
        try:
            parameter_path(path)
        except ParameterError:
            raise ScenarioError(f"{where}: {path!r} is not a parameter path; expected names joined by dots, "
                                f"e.g. 'load.inertia' or 'actuator1.gear_stiffness'") from None
        if not isinstance(raw, dict):
            t.raw(path)
            changes.append(SetValue(path, si_value(raw, where)))
            continue
        sub = t.table(path)
        given = [k for k in ("value", "scale", "segment") if k in sub]
        if len(given) != 1:
            raise ScenarioError(f"{where}: expected exactly one of 'value', 'scale' or 'segment', got {sorted(sub.keys())}")
        if given[0] == "value":
            change: PlantChange = SetValue(path, any_quantity(sub, "value"))
        elif given[0] == "scale":
            change = ScaleValue(path, sub.quantity("scale", "1", positive=True))
        else:
            change = StiffnessSegment(path, sub.integer("segment", low=1))
        sub.finish()
        changes.append(change)
    t.finish()
    return tuple(changes)


def _parse_scenario(t: Table, defaults: dict[str, Any], spec: VerifySpec, classes: tuple[Any, Any]) -> ScenarioDefinition:
    name = t.string("name")
    if not name or not all(c.isalnum() or c in "-_." for c in name):
        raise t.fail("name", f"{name!r}: expected a non-empty name of letters, digits, '-', '_' or '.' "
                             "(it names report files)")
    duration = t.quantity("duration", "s", defaults["duration"], positive=True)
    if duration is MISSING:
        raise t.fail("duration", "missing; set it here or as [verify] duration")
    given: list[tuple[str, str, Any]] = []  # (where, signal, raw) for the unit check against the model
    steps = []
    for s in array_of_tables(t, "step"):
        given.append((s.where("amplitude"), s.data.get("output"), s.data.get("amplitude")))
        steps.append(StepReference(output=s.string("output"), amplitude=any_quantity(s, "amplitude"),
                                   time=s.quantity("time", "s", 0.0, nonnegative=True)))
        s.finish()
    sines = []
    for s in array_of_tables(t, "sine"):
        given.append((s.where("amplitude"), s.data.get("output"), s.data.get("amplitude")))
        sines.append(SineReference(output=s.string("output"), amplitude=any_quantity(s, "amplitude"),
                                   frequency=s.quantity("frequency", "Hz", positive=True),
                                   phase=s.quantity("phase", "rad", 0.0),
                                   start=s.quantity("start", "s", 0.0, nonnegative=True),
                                   stop=s.quantity("stop", "s", math.inf, positive=True)))
        s.finish()
    ramps = []
    for s in array_of_tables(t, "ramp"):
        given.append((s.where("amplitude"), s.data.get("output"), s.data.get("amplitude")))
        ramps.append(RampReference(output=s.string("output"), amplitude=any_quantity(s, "amplitude"),
                                   start=s.quantity("start", "s", 0.0, nonnegative=True),
                                   duration=s.quantity("duration", "s", positive=True),
                                   shape=s.string("shape", "linear", choices=RAMP_SHAPES)))
        s.finish()
        if ramps[-1].end > duration:
            raise s.fail("duration", f"{s.data['duration']!r}: the ramp ends at {ramps[-1].end:g} s, after the scenario "
                                     f"({duration:g} s); expected start + duration within the run")
    pulses = []
    for s in array_of_tables(t, "impact"):
        pulses.append(LoadPulse(disturbance=s.string("disturbance"), amplitude=s.quantity("amplitude", "N*m"),
                                start=s.quantity("start", "s", nonnegative=True),
                                width=s.quantity("width", "s", positive=True)))
        s.finish()
    for i, p in enumerate(pulses + steps):
        start = p.start if isinstance(p, LoadPulse) else p.time
        if start >= duration:
            raise t.fail("impact" if isinstance(p, LoadPulse) else "step",
                         f"entry at {start:g} s starts after the scenario ends ({duration:g} s); "
                         "expected a start time inside the duration")
    (trajectory, pattern), trajectory_outputs = defaults["trajectory"], tuple(defaults["trajectory_outputs"])
    if "trajectory" in t:
        trajectory, pattern = _trajectory(t)
    t.raw("trajectory", None)
    if "trajectory_outputs" in t:
        trajectory_outputs = tuple(t.strings("trajectory_outputs"))
    t.raw("trajectory_outputs", None)
    if trajectory_outputs and trajectory is None and pattern is None:
        raise t.fail("trajectory_outputs", "given without a trajectory; name the trajectory file too")
    if trajectory is not None:
        unknown = [o for o in trajectory_outputs if o not in trajectory.outputs()]
        if unknown:
            raise t.fail("trajectory_outputs", f"{unknown} are not outputs of trajectory {trajectory.source}; "
                                               f"expected some of {list(trajectory.outputs())}")
    initial: dict[str, float] = {}
    if "initial" in t:
        it = t.table("initial")
        for key in list(it.keys()):
            given.append((it.where(key), key, it.data[key]))
            initial[key] = any_quantity(it, key)
        it.finish()
    parameters = _parse_parameters(t.table("parameters", {})) if "parameters" in t else ()
    if "parameters" not in t:
        t.raw("parameters", None)
    nonlinear = _nonlinear(t, "nonlinear", defaults["nonlinear"], classes[0])
    t.raw("nonlinear", None)
    sensors = dict(defaults["sensors"])
    if "sensors" in t:
        sensors.update(_options(t.table("sensors"), classes[1]))
        _validate_options(classes[1], sensors, t.where("sensors"))
    hybrid = dict(defaults["hybrid"])
    if "hybrid" in t:
        hybrid.update(_options(t.table("hybrid"), HybridOptions))
        _validate_options(HybridOptions, hybrid, t.where("hybrid"))
    if hybrid.get("simulator") == "hybrid" and pattern is None:
        raise t.fail("hybrid", "simulator = \"hybrid\" walks a pattern: name the pattern file (.toml) as the "
                               "scenario's trajectory")
    given += defaults["spec_given"]
    scen_spec = _parse_spec(t.table("spec"), spec, given) if "spec" in t else spec
    seed = t.integer("seed", defaults["seed"], low=0)
    description = t.string("description", "")
    t.finish()
    return ScenarioDefinition(name=name, duration=duration, steps=tuple(steps), sines=tuple(sines),
                              ramps=tuple(ramps), pulses=tuple(pulses), initial_offsets=initial, parameter_changes=parameters,
                              nonlinear=nonlinear, sensors=sensors, seed=seed, spec=scen_spec,
                              description=description, source=t.source, given=tuple(given),
                              trajectory=trajectory, trajectory_outputs=trajectory_outputs,
                              trajectory_pattern=pattern, hybrid=hybrid)


def _trajectory(t: Table) -> tuple[Any, Any]:
    """(JointTrajectory, None) of the ``.npz`` ``t["trajectory"]`` names, or (None, (path, PatternSpec)) of a pattern file.

    The path is relative to the file's folder. A pattern file (``.toml``) is only parsed here;
    the verification step generates its trajectory (:func:`compliantctl.verifier.load_target`).
    """
    name = t.string("trajectory")
    path = Path(name)
    if not path.is_absolute():
        path = Path(os.path.normpath(Path(t.source).parent.absolute() / path))
    if path.suffix.lower() == ".toml":
        try:
            return None, (str(path), read_pattern(path))
        except PatternError as exc:
            raise ScenarioError(f"{t.where('trajectory')}: {exc}") from None
    return read_joint_trajectory(path, t.where("trajectory")), None


def parse_verify_table(table_dict: Mapping[str, Any], source: str | Path) -> VerifyTable:
    """Validate a ``[verify]`` table (inline in a design file or from a scenario file).

    Parameters
    ----------
    table_dict : dict
        The parsed ``[verify]`` table.
    source : str or Path
        File name for messages.

    Returns
    -------
    VerifyTable
        Scenarios (at least one) with their specs, SI units.

    Raises
    ------
    ScenarioError
        On unknown keys, bad values, missing names or duplicate scenario names; the message
        names the file, the key path, the value and what was expected.
    """
    source = str(source)
    t = Table(dict(table_dict), source, "verify", ScenarioError, schema=VERIFY)
    classes = (NonlinearOptions, SensorOptions)
    defaults: dict[str, Any] = {
        "duration": t.quantity("duration", "s", MISSING, positive=True) if "duration" in t else MISSING,
        "seed": t.integer("seed", 0, low=0),
    }
    if "duration" not in t:
        t.raw("duration", None)
    defaults["trajectory"] = _trajectory(t) if "trajectory" in t else (None, None)
    defaults["trajectory_outputs"] = t.strings("trajectory_outputs") if "trajectory_outputs" in t else ()
    t.raw("trajectory", None)
    t.raw("trajectory_outputs", None)
    defaults["nonlinear"] = _nonlinear(t, "nonlinear", {"preset": "all"}, classes[0])
    t.raw("nonlinear", None)
    defaults["sensors"] = _options(t.table("sensors"), classes[1]) if "sensors" in t else {}
    _validate_options(classes[1], defaults["sensors"], t.where("sensors"))
    defaults["hybrid"] = _options(t.table("hybrid"), HybridOptions) if "hybrid" in t else {}
    _validate_options(HybridOptions, defaults["hybrid"], t.where("hybrid"))
    defaults["spec_given"] = []
    spec = _parse_spec(t.table("spec"), VerifySpec(), defaults["spec_given"]) if "spec" in t else VerifySpec()
    if "spec" not in t:
        t.raw("spec", None)
    scenarios = [_parse_scenario(s, defaults, spec, classes) for s in array_of_tables(t, "scenario")]
    sweep = parse_sweep_table(t.table("sweep"), [s.name for s in scenarios]) if "sweep" in t else None
    t.finish()
    if not scenarios:
        raise ScenarioError(f"{source}: [verify] has no [[verify.scenario]]; expected at least one scenario "
                            "with a name and a step, sine, impact or initial offset")
    names = [s.name for s in scenarios]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ScenarioError(f"{source}: [verify] scenario name(s) {dup} used more than once; names must be unique")
    return VerifyTable(scenarios=tuple(scenarios), source=source, sweep=sweep)


def load_scenario_file(path: str | Path) -> VerifyTable:
    """Read a scenario file (``schema = "compliantctl-verify/1"`` and a ``[verify]`` table).

    Design files are accepted too (a file with a ``builder`` or ``plant`` key): their ``[verify]``
    table is read and the rest ignored (the design parser owns it).

    Parameters
    ----------
    path : str or Path
        The scenario (or design) file.

    Returns
    -------
    VerifyTable
        The scenarios and the optional sweep; ``design`` is the file's ``design`` path, resolved
        against the file's folder, when a scenario file names one.

    Raises
    ------
    ScenarioError
        Naming the file, the key, the value and what was expected (also: no ``[verify]`` table).
    """
    path = Path(path)
    data = read_toml(path, ScenarioError, "scenario file")
    if "verify" not in data:
        raise ScenarioError(f"{path}: no [verify] table; expected a scenario file with schema = "
                            f"{VERIFY_SCHEMA!r} and a [verify] table holding [[verify.scenario]] entries")
    if "builder" in data or "plant" in data:  # a design file: only its [verify] table is ours
        return parse_verify_table(data["verify"], path)
    top = Table(data, str(path), "", ScenarioError, schema=SCENARIO_FILE)
    top.schema(VERIFY_SCHEMA)
    design = top.string("design", "")
    top.string("description", "")
    top.raw("notes", None)
    verify = top.raw("verify")
    top.finish()
    if not isinstance(verify, dict):
        raise ScenarioError(f"{path}: verify must be a table [verify], got {verify!r}")
    table = parse_verify_table(verify, path)
    return replace(table, design=Path(os.path.normpath(path.parent.absolute() / design))) if design else table


def check_design_matches(table: VerifyTable, gain_file: str | Path, design_file: Path | None,
                         design_sha256: str = "") -> None:
    """A scenario file that names a design must name the design of the gain file being verified.

    Parameters
    ----------
    table : VerifyTable
        From :func:`load_scenario_file` (``table.design`` None: nothing to check).
    gain_file : path
        The gain file (for the message).
    design_file : Path or None
        The design file the gain file records.
    design_sha256 : str
        The SHA-256 of that design file the gain file records ("" if none).

    Raises
    ------
    ScenarioError
        Naming the scenario file, its ``design`` key, and the gain file's design, unless both
        are the same file or the named file has the recorded SHA-256 (a copy).
    """
    named = table.design
    if named is None:
        return
    if design_file is None:
        raise ScenarioError(f"{table.source}: design: {named}, but gain file {gain_file} records no design "
                            "file to check it against; remove the design key to use these scenarios anyway")
    if _same_file(named, Path(design_file)):
        return
    if design_sha256 and named.is_file():
        if file_sha256(named) == design_sha256:
            return
    gone = "" if named.is_file() else " (no such file)"
    raise ScenarioError(f"{table.source}: design: {named}{gone} is not the design of gain file {gain_file}, "
                        f"which was made from {design_file}; expected the scenarios of that design (or correct "
                        "the design key)")


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:  # one of them is gone: compare the paths
        return os.path.normpath(a.absolute()) == os.path.normpath(b.absolute())


def find_scenario_file(design_file: str | Path) -> Path | None:
    """``<dir>/<design-stem>-verify.toml`` next to a design file, if it exists.

    Parameters
    ----------
    design_file : str or Path
        The design file.

    Returns
    -------
    Path or None
        The scenario file beside it, or None when there is no such file.
    """
    design_file = Path(design_file)
    candidate = design_file.with_name(f"{design_file.stem}-verify.toml")
    return candidate if candidate.is_file() else None


def check_against_model(scenario: ScenarioDefinition, model: Any) -> None:
    """Check a scenario read from a file against a plant model (before simulating it).

    The names (:func:`compliantctl.verify.scenarios.against_model.check_scenario_names`), and the
    dimension of every quantity string the file gave against the unit of the signal it applies to.

    Parameters
    ----------
    scenario : ScenarioDefinition
        From :func:`parse_verify_table` (its ``given`` holds the file's quantity strings).
    model : CompliantModel
        The plant the gain file was designed for.

    Raises
    ------
    ScenarioError
        For an output, disturbance or state the model does not have (the message lists the
        valid names), a quantity of the wrong dimension, or a bad parameter path.
    """
    check_scenario_names(scenario, model)
    units = model.signal_units()
    for f in fields(VerifySpec):
        limits = getattr(scenario.spec, f.name)
        unknown = [o for o in limits.outputs if o not in units] if isinstance(limits, OutputLimits) else []
        if unknown:
            raise ScenarioError(f"{scenario.source}: scenario {scenario.name!r}: [verify.spec.{f.name}] "
                                f"{unknown[0]} = {dict(limits.limits)[unknown[0]]!r}: {unknown[0]!r} is not an output "
                                f"of plant {model.name!r}; expected one of its outputs (e.g. the tracked "
                                f"{list(scenario.reference_outputs)})")
    for loc, signal, raw in scenario.given:
        for name in (scenario.reference_outputs if signal == REFERENCE_UNIT else (signal,)):
            if isinstance(raw, str) and name in units:
                to_si(raw, units[name], loc, ScenarioError)
