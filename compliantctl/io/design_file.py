"""Design files: TOML descriptions of a controller design (``designs/*.toml``).

Layout (every key, its unit and default: ``docs/reference/design-files.md``, generated from
the schema the reader is bound to, :mod:`compliantctl.io.design_schema`; background:
``docs/design-files.md``; ``designs/*.toml`` are complete, commented examples)::

    schema = "compliantctl-design/1"
    name = "ccub-knee-servo"
    plant = "../plants/ccub-knee.toml"   # relative to this file
    sample_time = "1 ms"                 # Ts
    delay_steps = 1                      # 0, or 1: u[k] is applied from sample k+1
    discretization = "zoh"               # zoh | tustin
    references = ["theta_L"]             # tracked outputs (controller inputs ref_<name>)

    [operating_point]                    # optional: the plant at the design point
    operating_torque = "8 N*m"           # tangent stiffness of every catalog gearbox (or
                                         # stiffness_segment = 2)
    decoupling_gain = "tuned"            # waist lambda of G_dec: a number, or "tuned" (computed by the
                                         # designer, compliantctl.analysis.decoupling.tune_decoupling)
    parameters = { "load.inertia" = "0.1 kg*m^2" }   # any parameter, by dotted path

    [regulator]
    method = "dlqr"                      # dlqr (cost on samples) | lqrd (continuous cost)
    structure = "full"                   # full | per_joint (legs: one servo per joint, see the designer)
    plant_limits = true                  # Bryson defaults: supply voltage, peak gearbox torque
    [regulator.maxima]                   # Bryson: weight 1/max^2 on states, outputs, commands
    theta_L = "0.5 deg"
    V_m = "24 V"
    [regulator.weights]                  # explicit weights [1/unit^2], added to the Bryson ones
    [regulator.integral]                 # integral action: output -> max integrated error
    theta_L = "0.01 rad*s"

    [observer]
    type = "kalman"                      # kalman | poles (then speed_factor = 3, or poles = [...])
    form = "current"                     # current (filter) | predictor (delayed)
    [observer.process_noise]             # std of input-referred noise per sample, by input name
    tau_L = "0.5 N*m"

    [sensors]                            # measured outputs -> noise std (unit of the output)
    theta_m = "2e-5 rad"

    [output]
    path = "../out/ccub-knee-gains.json" # relative to this file
    format = "json"                      # json | npz | mat | yaml

    [verify]                             # scenarios: compliantctl.io.scenario_file

Values are SI numbers or quantity strings, dimension-checked against the unit of the
named signal. Unknown keys and unknown signal names are errors that name the file, the key,
the value and what was expected. Parsing reads the plant file (and builds the model with the
``[operating_point]`` plant changes) so that every signal name can be checked here. Reading
computes nothing: ``decoupling_gain = "tuned"`` and ``plant_limits = true`` are recorded as the
file says them and resolved by the designer (:func:`compliantctl.designer.resolve_design`), which
also does the design itself (:mod:`compliantctl.designer`).
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

from .._summary import compact_repr
from ..errors import DesignError, ParameterError, PlantFileError
from ..plants.changes import (OperatingTorque, PlantChange, SetValue, StiffnessSegment, apply_changes,
                              gear_stiffness_paths, walk)
from ..legs.model import LegsModel
from ..plants.model import CompliantModel
from .design_schema import (DESIGN_FILE, DESIGN_SCHEMA, DISCRETIZATIONS, OBSERVER_FORMS, OBSERVER_TYPES,
                            REGULATOR_METHODS, REGULATOR_STRUCTURES)
from .gain_file import GAIN_FORMATS, format_from_path
from .plant_file import PlantSpec, file_sha256, read_plant
from .scenario_file import parse_verify_table
from .tables import Table, read_toml
from .units import to_si_base

__all__ = ["DESIGN_SCHEMA", "DISCRETIZATIONS", "REGULATOR_METHODS", "REGULATOR_STRUCTURES", "OBSERVER_TYPES", "OBSERVER_FORMS",
           "GAIN_FORMATS", "RegulatorSpec", "ObserverSpec", "DesignSpec", "read_design"]

#: A sample time above this is almost surely a unit slip ("1" meaning 1 ms) for a joint servo [s].
MAX_SAMPLE_TIME = 1.0
#: The highest reference derivative a design may feed forward (``[regulator] derivative_feedforward``).
MAX_FEEDFORWARD_ORDER = 4


def _ro(d: Mapping[str, Any]) -> Mapping[str, Any]:
    return MappingProxyType(dict(d))


@dataclass(frozen=True, kw_only=True)
class RegulatorSpec:
    """The state-feedback part of a design.

    Parameters
    ----------
    method : {"dlqr", "lqrd"}
        ``dlqr``: the cost is a sum over samples; ``lqrd``: a continuous cost ∫ xᵀQx + uᵀRu dt
        discretised exactly (the MATLAB ``lqrd`` way).
    maxima : mapping of str to float
        Bryson maxima by state, output or command name, SI (weight 1/max²), as the file gives them.
    plant_limits : bool
        The file's ``plant_limits``: complete the maxima from the plant (supply voltage or peak
        torque of the commands, peak gearbox torque of ``tau_gear``); the designer does it
        (:func:`compliantctl.designer.resolve_design`).
    weights : mapping of str to float
        Explicit weights by the same names [1/unit²], added to the Bryson ones.
    integral : mapping of str to float
        Outputs with integral action → maximum integrated error [unit·s] (weight 1/max²).
    structure : {"full", "per_joint"}
        ``full``: one LQR on the whole model; ``per_joint`` (legs plants, ``dlqr``): one servo per
        joint on that joint's drive and link inertia, joined block-diagonally
        (:func:`compliantctl.designer.design`).
    derivative_feedforward : int
        q: feed the references' derivatives 1 … q forward through the design model's inverse
        (:mod:`compliantctl.synthesis.trajectory_feedforward`); 0: none.
    derivative_filter : float
        ω_f [rad/s] of the filter that forms those derivatives (2π × the file's frequency [Hz]).
    friction_feedforward : float
        α in [0, 1]: add α F_c R/K_t tanh(v_r/v_s) to each drive's command, v_r its reference
        velocity (:mod:`compliantctl.synthesis.friction_compensation`); 0: none.
    friction_commands : tuple of str
        The commands whose drives get it (empty: every drive with Coulomb friction).
    """

    method: str = "dlqr"
    maxima: Mapping[str, float] = field(default_factory=dict)
    plant_limits: bool = False
    weights: Mapping[str, float] = field(default_factory=dict)
    integral: Mapping[str, float] = field(default_factory=dict)
    structure: str = "full"
    derivative_feedforward: int = 0
    derivative_filter: float = 2 * math.pi * 40.0
    friction_feedforward: float = 0.0
    friction_commands: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        for name in ("maxima", "weights", "integral"):
            object.__setattr__(self, name, _ro(getattr(self, name)))


@dataclass(frozen=True, kw_only=True)
class ObserverSpec:
    """The state estimator of a design.

    Parameters
    ----------
    type : {"kalman", "poles"}
        Steady-state Kalman filter, or pole placement.
    form : {"current", "predictor"}
        ``current``: x̂[k|k] uses y[k] (filter); ``predictor``: x̂[k|k-1] (delayed estimator).
    process_noise : mapping of str to float
        Kalman: standard deviation of the noise on each named model input per sample [input unit].
    speed_factor : float or None
        Poles: observer poles are the regulator's with the s-plane distance scaled by this
        factor (z_obs = z_reg^factor).
    poles : tuple of complex or None
        Poles: explicit z-plane observer poles (one per estimated state).
    """

    type: str = "kalman"
    form: str = "current"
    process_noise: Mapping[str, float] = field(default_factory=dict)
    speed_factor: float | None = None
    poles: tuple[complex, ...] | None = None

    def __post_init__(self) -> None:
        object.__setattr__(self, "process_noise", _ro(self.process_noise))


@dataclass(frozen=True, kw_only=True, eq=False)  # holds a model (arrays): identity
class DesignSpec:
    """What a design file says, validated against its plant.

    Parameters
    ----------
    path : Path
        The design file.
    sha256 : str
        SHA-256 of the design file's bytes.
    name, description : str
        Design name and one-line description.
    plant : PlantSpec
        The plant file as read (before the ``[operating_point]`` changes).
    model : CompliantModel
        The plant model with the ``[operating_point]`` changes applied (what the design uses).
    plant_changes : tuple of PlantChange
        The changes ``[operating_point]`` makes to the plant file's parameters (one per gearbox
        for an operating torque), in the order applied (:mod:`compliantctl.plants.changes`); the
        gain file records them (with the tuned λ the designer appends).
    tune_decoupling_gain : bool
        ``decoupling_gain = "tuned"``: λ is still to be tuned on ``model`` (by
        :func:`compliantctl.designer.resolve_design`, which appends it to ``plant_changes`` as
        the number it is and clears this flag).
    sample_time : float
        Ts [s].
    delay_steps : int
        0, or 1 (one-sample computation delay).
    discretization : {"zoh", "tustin"}
        Discretisation method of the plant.
    references : tuple of str
        Tracked outputs (reference inputs ``ref_<name>`` of the controller).
    regulator : RegulatorSpec
    observer : ObserverSpec
    sensors : mapping of str to float
        Measured outputs → measurement noise standard deviation [output unit], in file order.
    output_path : Path or None
        Where the gain file goes (resolved against the design file's folder).
    output_format : str
        One of :data:`GAIN_FORMATS`.
    verify : VerifyTable or None
        The ``[verify]`` table (:func:`compliantctl.io.scenario_file.parse_verify_table`), None when absent.
    """

    path: Path
    sha256: str
    name: str
    description: str
    plant: PlantSpec = field(repr=False)
    model: CompliantModel = field(repr=False)
    plant_changes: tuple[PlantChange, ...]
    sample_time: float
    delay_steps: int
    discretization: str
    references: tuple[str, ...]
    regulator: RegulatorSpec
    observer: ObserverSpec
    sensors: Mapping[str, float]
    output_path: Path | None
    output_format: str
    verify: Any = None
    tune_decoupling_gain: bool = False

    def __repr__(self) -> str:
        return compact_repr(self)

    def __post_init__(self) -> None:
        object.__setattr__(self, "plant_changes", tuple(self.plant_changes))
        object.__setattr__(self, "sensors", _ro(self.sensors))

    @property
    def changed_parameters(self) -> Mapping[str, float]:
        """The parameters the ``[operating_point]`` changes name, by dotted path, with their
        values in the model (SI). Plant changes only: not the legs' static equilibrium
        (:class:`compliantctl.legs.operating_point.OperatingPoint`) nor the gain file's trim."""
        return _ro({c.dotted: walk(self.model.params, c.path) for c in self.plant_changes})


# ---------------------------------------------------------------------------- helpers
@dataclass(frozen=True)
class _SignalUnits:
    """The model's signals a design file may name, each with its SI unit, by role."""

    inputs: Mapping[str, str]  # every model input (process noise acts on them)
    outputs: Mapping[str, str]  # outputs (references, sensors, integral action)
    weighable: Mapping[str, str]  # outputs then commands (Bryson maxima, explicit weights)


def _signal_units(model: CompliantModel) -> _SignalUnits:
    units = model.signal_units()
    commands = {c: units[c] for c in model.command_names}
    outputs = {o: units[o] for o in model.output_names}
    return _SignalUnits(inputs={c: units[c] for c in model.input_names}, outputs=outputs,
                        weighable={**outputs, **commands})


def _check_name(t: Table, key: str, valid: Mapping[str, Any] | tuple[str, ...], what: str, model: CompliantModel,
                value: Any) -> None:
    if key not in valid:
        raise t.fail(key, f"{value!r}: {key!r} is not a {what} of plant {model.name!r}; expected one of {list(valid)}")


def _named_quantities(t: Table, valid: Mapping[str, str], what: str, model: CompliantModel, *,
                      unit_suffix: str = "", positive: bool = True) -> dict[str, float]:
    """Every key of ``t`` is a signal name; values are quantities in that signal's unit."""
    out: dict[str, float] = {}
    for key in list(t.keys()):
        raw = t.data[key]
        _check_name(t, key, valid, what, model, raw)
        unit = f"({valid[key]}){unit_suffix}" if unit_suffix else valid[key]
        out[key] = t.quantity(key, unit, positive=positive)
    t.finish()
    return out


def _weights(t: Table, valid: Mapping[str, str], model: CompliantModel) -> dict[str, float]:
    """Explicit weights: plain non-negative numbers [1/unit²] by signal name."""
    out: dict[str, float] = {}
    for key in list(t.keys()):
        raw = t.data[key]
        _check_name(t, key, valid, "state, output or command", model, raw)
        if isinstance(raw, bool) or not isinstance(raw, (int, float)):
            raise t.fail(key, f"expected a plain number (weight in 1/({valid[key]})^2), got {raw!r}")
        out[key] = t.quantity(key, "1", nonnegative=True)
    t.finish()
    return out


def _generic_value(t: Table, key: str) -> float:
    """A parameter override: a number (SI) or a quantity string converted to SI base units."""
    return to_si_base(t.raw(key), t.where(key), t.error, example="0.1 kg*m^2")


def _poles(t: Table, key: str) -> tuple[complex, ...]:
    raw = t.raw(key)
    if not isinstance(raw, list) or not raw:
        raise t.fail(key, f"expected a list of z-plane poles (numbers or [re, im] pairs), got {raw!r}")
    out = []
    for i, p in enumerate(raw):
        if isinstance(p, (int, float)) and not isinstance(p, bool):
            z = complex(p)
        elif (isinstance(p, list) and len(p) == 2
              and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in p)):
            z = complex(p[0], p[1])
        else:
            raise t.fail(f"{key}[{i}]", f"expected a number or an [re, im] pair, got {p!r}")
        if not abs(z) < 1:
            raise t.fail(f"{key}[{i}]", f"{p!r} has |z| = {abs(z):.4g}; observer poles must lie inside the unit "
                                        "circle (|z| < 1)")
        out.append(z)
    return tuple(out)


# ---------------------------------------------------------------------------- [operating_point]
def _gearbox_changes(t: Table, spec: PlantSpec) -> list[PlantChange]:
    """``operating_torque`` or ``stiffness_segment``: one change per catalog gearbox (none without either)."""
    if "operating_torque" in t and "stiffness_segment" in t:
        raise t.fail("stiffness_segment", "give either operating_torque or stiffness_segment, not both")
    if "operating_torque" not in t and "stiffness_segment" not in t:
        return []
    key = "operating_torque" if "operating_torque" in t else "stiffness_segment"
    gears = gear_stiffness_paths(spec.params)
    if not gears:
        raise t.fail(key, f"plant {spec.path} has no catalog gearbox with a stiffness curve; "
                          "set the stiffness with parameters = {{ ... gear_stiffness = ... }} instead")
    if key == "operating_torque":
        torque = t.quantity(key, "N*m")
        return [OperatingTorque(path, torque) for path in gears]
    n_seg = min(len(walk(spec.params, path[:-1] + ("gear_curve",)).stiffnesses) for path in gears)
    seg = t.integer(key, low=1, high=n_seg)
    return [StiffnessSegment(path, seg) for path in gears]


def _decoupling_gain_changes(t: Table, spec: PlantSpec) -> tuple[list[PlantChange], bool]:
    """``decoupling_gain``: a number (a change), or ``"tuned"`` (no change, tune it: True)."""
    if "decoupling_gain" not in t:
        return [], False
    raw = t.data["decoupling_gain"]
    if not hasattr(spec.params, "decoupling_gain"):
        raise t.fail("decoupling_gain", f"{raw!r}: plant {spec.path} (builder {spec.builder!r}) has no "
                                        "decoupling matrix; only waist_drive plants do")
    if raw == "tuned":
        t.raw("decoupling_gain")
        return [], True
    if isinstance(raw, str) and not any(ch.isdigit() for ch in raw):
        raise t.fail("decoupling_gain", f"{raw!r}: expected a number or 'tuned'")
    return [SetValue("decoupling_gain", t.quantity("decoupling_gain", "1"))], False


def _parameter_changes(p: Table, spec: PlantSpec) -> list[PlantChange]:
    """``parameters``: a new value for any numeric parameter, by dotted path."""
    changes: list[PlantChange] = []
    for key in list(p.keys()):
        try:
            current = walk(spec.params, key)
        except ParameterError as exc:
            raise p.fail(key, f"{p.data[key]!r}: {exc}") from None
        if isinstance(current, bool) or not isinstance(current, (int, float)):
            raise p.fail(key, f"{p.data[key]!r}: parameter {key!r} is a {type(current).__name__}, "
                              "not a number; only numeric parameters can be changed here")
        changes.append(SetValue(key, _generic_value(p, key)))
    p.finish()
    return changes


def _read_operating_point(t: Table, spec: PlantSpec) -> tuple[CompliantModel, tuple[PlantChange, ...], bool]:
    """The model with the table's plant changes, the changes (in order), and whether λ is to be tuned."""
    changes = _gearbox_changes(t, spec)
    decoupling, tune = _decoupling_gain_changes(t, spec)
    changes += decoupling
    if "parameters" in t:
        changes += _parameter_changes(t.table("parameters"), spec)
    t.finish()
    try:
        model = apply_changes(spec.build(), changes)
    except ParameterError as exc:
        raise DesignError(f"{t.source}: [{t.path}]: the plant at this operating point is not valid: {exc}") from None
    return model, tuple(changes), tune


# ---------------------------------------------------------------------------- the other sections
def _read_plant_file(top: Table, path: Path) -> PlantSpec:
    """``plant``: the plant file, relative to the design file's folder, read."""
    plant_rel = top.string("plant")
    plant_path = Path(os.path.normpath(path.parent / plant_rel))
    if not plant_path.is_file():
        raise top.fail("plant", f"{plant_rel!r}: plant file {plant_path} not found (the path is relative to the "
                                "design file's folder)")
    try:
        return read_plant(plant_path)
    except PlantFileError as exc:
        raise top.fail("plant", f"{plant_rel!r}: the plant file is not valid: {exc}") from None


def _read_sampling(top: Table) -> tuple[float, int, str]:
    """``sample_time`` [s], ``delay_steps`` and ``discretization``."""
    ts = top.quantity("sample_time", "s")
    if not 0 < ts <= MAX_SAMPLE_TIME:
        raise top.fail("sample_time", f"{top.data['sample_time']!r} = {ts!r} s; expected 0 < Ts <= "
                                      f"{MAX_SAMPLE_TIME} s (e.g. '1 ms')")
    delay = top.integer("delay_steps", 0, low=0, high=1)
    method = top.string("discretization", "zoh", choices=DISCRETIZATIONS)
    return ts, delay, method


def _read_regulator(r: Table, signals: _SignalUnits, model: CompliantModel) -> RegulatorSpec:
    """``[regulator]`` with its ``maxima``, ``weights`` and ``integral`` tables."""
    method = r.string("method", "dlqr", choices=REGULATOR_METHODS)
    structure = r.string("structure", "full", choices=REGULATOR_STRUCTURES)
    if structure == "per_joint" and not isinstance(model, LegsModel):
        raise r.fail("structure", f"'per_joint' needs a legs plant (builder = \"legs\"); {model.name!r} is not one")
    if structure == "per_joint" and method != "dlqr":
        raise r.fail("structure", f"'per_joint' is designed with method = \"dlqr\"; the file asks {method!r}")
    maxima = _named_quantities(r.table("maxima"), signals.weighable, "state, output or command", model)
    plant_limits = r.boolean("plant_limits", False)
    weights = _weights(r.table("weights", {}), signals.weighable, model)
    integral = _named_quantities(r.table("integral", {}), signals.outputs, "output", model, unit_suffix="*s")
    derivatives = r.integer("derivative_feedforward", 0, low=0, high=MAX_FEEDFORWARD_ORDER)
    derivative_filter = 2 * math.pi * r.quantity("derivative_filter", "Hz", 40.0, positive=True)
    friction = r.quantity("friction_feedforward", "1", 0.0, low=0.0, high=1.0)
    friction_commands = tuple(r.strings("friction_commands", []))
    for c in friction_commands:
        if c not in model.command_names:
            raise r.fail("friction_commands", f"{c!r} is not a command of plant {model.name!r}; expected some of "
                                              f"{list(model.command_names)}")
    r.finish()
    if not plant_limits and not any(c in maxima or c in weights for c in model.command_names):
        raise r.fail("maxima", f"no weight on any command; add the maximum of each of {list(model.command_names)} "
                               "(e.g. the supply voltage) so the LQR cost has R > 0")
    return RegulatorSpec(method=method, maxima=maxima, plant_limits=plant_limits, weights=weights, integral=integral,
                         structure=structure, derivative_feedforward=derivatives, derivative_filter=derivative_filter,
                         friction_feedforward=friction, friction_commands=friction_commands)


def _read_references(top: Table, regulator: RegulatorSpec, signals: _SignalUnits,
                     model: CompliantModel) -> tuple[str, ...]:
    """``references``: distinct outputs, at most one per command; default the integral-action outputs."""
    references = top.strings("references", list(regulator.integral))
    for i, ref in enumerate(references):
        if ref not in signals.outputs:
            raise top.fail("references", f"{ref!r} (item {i}) is not an output of plant {model.name!r}; expected one "
                                         f"of {list(signals.outputs)}")
    if len(set(references)) != len(references):
        raise top.fail("references", f"{references!r} names an output twice")
    missing_ref = [o for o in regulator.integral if o not in references]
    if missing_ref:
        raise top.fail("references", f"{references!r} lacks {missing_ref}: every output with integral action "
                                     "([regulator.integral]) must be a reference")
    if len(references) > len(model.command_names):
        raise top.fail("references", f"{references!r}: {len(references)} tracked outputs but only "
                                     f"{len(model.command_names)} command(s) {list(model.command_names)}")
    return tuple(references)


def _read_sensors(top: Table, signals: _SignalUnits, model: CompliantModel) -> dict[str, float]:
    """``[sensors]``: measured outputs → noise standard deviation (at least one)."""
    sensors = _named_quantities(top.table("sensors"), signals.outputs, "output", model, positive=True)
    if not sensors:
        raise top.fail("sensors", "empty; name at least one measured output and its noise standard deviation")
    return sensors


def _read_observer(o: Table, signals: _SignalUnits, model: CompliantModel) -> ObserverSpec:
    """``[observer]``: a Kalman filter with its ``process_noise``, or poles (``speed_factor`` or ``poles``)."""
    otype = o.string("type", choices=OBSERVER_TYPES)
    form = o.string("form", "current", choices=OBSERVER_FORMS)
    process_noise: dict[str, float] = {}
    speed = poles = None
    if otype == "kalman":
        process_noise = _named_quantities(o.table("process_noise"), signals.inputs, "input", model)
        if not process_noise:
            raise o.fail("process_noise", f"empty; give the noise of at least one input of {list(signals.inputs)}")
    else:
        if ("speed_factor" in o) == ("poles" in o):
            raise o.fail("speed_factor", "give exactly one of speed_factor (a number > 1) or poles (z-plane list)")
        if "speed_factor" in o:
            speed = o.quantity("speed_factor", "1", positive=True)
        else:
            poles = _poles(o, "poles")
    o.finish()
    return ObserverSpec(type=otype, form=form, process_noise=process_noise, speed_factor=speed, poles=poles)


def _read_output(out: Table, path: Path) -> tuple[Path | None, str]:
    """``[output]``: the gain file's path (normalised, None when absent) and format, which agree."""
    out_path = (path.parent / out.string("path")) if "path" in out else None
    implied = format_from_path(out_path, "") if out_path is not None else ""
    if out_path is not None and not implied:
        raise out.fail("path", f"{out.data['path']!r}: unknown gain file suffix {out_path.suffix!r}; expected one of "
                               ".json, .npz, .mat, .yaml, .yml")
    fmt = out.string("format", implied or "json", choices=GAIN_FORMATS)
    if implied and fmt != implied:
        raise out.fail("format", f"{fmt!r} contradicts the path's suffix {out_path.suffix!r} ({implied}); "
                                 "gain files are read by their suffix")
    out.finish()
    return (Path(os.path.normpath(out_path)) if out_path is not None else None), fmt


# ---------------------------------------------------------------------------- reader
def read_design(path: str | Path) -> DesignSpec:
    """Read and validate a design file (and its plant file).

    Parameters
    ----------
    path : str or Path
        The TOML design file.

    Returns
    -------
    DesignSpec
        The validated design, with the plant model with its ``[operating_point]`` changes.

    Raises
    ------
    DesignError
        Naming the file, the key path, the value and what was expected (also for a plant
        file that cannot be read).

    Examples
    --------
    >>> from compliantctl.io.design_file import read_design
    >>> spec = read_design("designs/ccub-knee-servo.toml")      # doctest: +SKIP
    >>> spec.sample_time, spec.delay_steps                        # doctest: +SKIP
    (0.001, 1)
    """
    path = Path(path)
    top = Table(read_toml(path, DesignError, "design file"), str(path), "", DesignError, schema=DESIGN_FILE)
    top.schema(DESIGN_SCHEMA)
    name = top.string("name", path.stem)
    description = top.string("description", "")
    top.raw("notes", None)  # free-form provenance notes, kept in the file only
    plant = _read_plant_file(top, path)
    model, changes, tune = _read_operating_point(top.table("operating_point", {}), plant)
    signals = _signal_units(model)
    sample_time, delay_steps, discretization = _read_sampling(top)
    regulator = _read_regulator(top.table("regulator"), signals, model)
    references = _read_references(top, regulator, signals, model)
    sensors = _read_sensors(top, signals, model)
    observer = _read_observer(top.table("observer"), signals, model)
    output_path, output_format = _read_output(top.table("output", {}), path)
    verify = parse_verify_table(top.raw("verify"), str(path)) if "verify" in top else None
    top.finish()
    return DesignSpec(
        path=path, sha256=file_sha256(path), name=name, description=description, plant=plant, model=model,
        plant_changes=changes, sample_time=sample_time, delay_steps=delay_steps, discretization=discretization,
        references=references, regulator=regulator, observer=observer, sensors=sensors, output_path=output_path,
        output_format=output_format, verify=verify, tune_decoupling_gain=tune,
    )
