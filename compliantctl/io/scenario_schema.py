"""The schema of scenario files (``compliantctl-verify/1``) and of ``[verify]`` tables, as data.

:mod:`compliantctl.io.scenario_file` and :mod:`compliantctl.io.sweep_file` read through tables
bound to these sections (:mod:`compliantctl.io.schema`); ``docs/reference/scenario-files.md`` is
generated from them. The engine's option tables (``nonlinear``, ``sensors``) and the spec are
the fields of :class:`~compliantctl.verify.scenarios.scenario.NonlinearOptions`,
:class:`~compliantctl.verify.scenarios.scenario.SensorOptions` and
:class:`~compliantctl.verify.scenarios.definition.VerifySpec`, whose docstrings give each
field's meaning: their sections are made from those classes, so a field added there is a key here.
"""

from __future__ import annotations

import inspect
import re
from dataclasses import MISSING as DATACLASS_MISSING, fields
from typing import Any, Mapping

from ..verify.scenarios.definition import AVERAGE_TORQUE_LIMITS, RAMP_SHAPES, TORQUE_LIMITS, VerifySpec
from ..verify.scenarios.scenario import FRICTION_MODELS, SIMULATORS, SPLITS, HybridOptions, NonlinearOptions, SensorOptions
from ..verify.scenarios.sweep_spec import DISTRIBUTIONS, SWEEP_METHODS
from .schema import COMPUTED, REQUIRED, Key, Section

__all__ = ["VERIFY_SCHEMA", "SCENARIO_FILE", "VERIFY", "SPEC", "NONLINEAR", "SENSORS", "SWEEP", "UNCERTAINTY",
           "SCENARIO", "field_docs"]

VERIFY_SCHEMA = "compliantctl-verify/1"


def field_docs(documented: type) -> dict[str, str]:
    """Each attribute's description from the numpydoc ``Attributes`` section of a class.

    Parameters
    ----------
    documented : type
        A class with a numpydoc docstring (``name : type`` lines, indented descriptions;
        ``a, b : type`` describes both).

    Returns
    -------
    dict
        Attribute name -> its description joined into one line.
    """
    doc = inspect.getdoc(documented) or ""
    match = re.search(r"^Attributes\n-+\n(.*?)(?:\n\S[^\n]*\n-+\n|\Z)", doc, flags=re.S | re.M)
    out: dict[str, str] = {}
    names: list[str] = []
    for line in (match.group(1) if match else "").splitlines():
        if line and not line.startswith(" "):
            names = [n.strip() for n in line.split(":")[0].split(",")]
            for n in names:
                out[n] = ""
        elif line.strip():
            for n in names:
                out[n] = (out[n] + " " + line.strip()).strip()
    return out


def _unit_in(doc: str) -> str:
    """The SI unit a description states in brackets (``[rad/s]``, ``[N m]``), else ``""``."""
    found = re.search(r"\[([^\]]+)\]", doc)
    if not found or found.group(1) == "-":
        return "1" if found else ""
    return found.group(1).replace(" ", "*")


def _default(f: Any) -> Any:
    if f.default is not DATACLASS_MISSING:
        return f.default
    return f.default_factory() if f.default_factory is not DATACLASS_MISSING else REQUIRED


def options_section(options_class: type, name: str, doc: str, *, extra: tuple[Key, ...] = (),
                    choices: Mapping[str, tuple[str, ...]] | None = None) -> Section:
    """The section of an engine option table: one key per field of the dataclass ``options_class``.

    Parameters
    ----------
    options_class : type
        :class:`NonlinearOptions` or :class:`SensorOptions`.
    name, doc : str
        The section's name and doc.
    extra : tuple of Key, optional
        Keys read beside the fields (``preset``).
    choices : mapping, optional
        Field name -> the strings it accepts.

    Returns
    -------
    Section
        Booleans, integers and strings as such; a mapping as a table of names; any other field
        a number or quantity string converted to SI (its unit from the field's doc).
    """
    docs = field_docs(options_class)
    keys = list(extra)
    for f in fields(options_class):
        default, text = _default(f), docs.get(f.name, "")
        if isinstance(default, bool):
            keys.append(Key(name=f.name, value="boolean", default=default, doc=text))
        elif isinstance(default, int):
            keys.append(Key(name=f.name, value="integer", default=default, doc=text))
        elif isinstance(default, str):
            keys.append(Key(name=f.name, value="string", default=default, doc=text,
                            choices=(choices or {}).get(f.name)))
        elif isinstance(default, Mapping):
            entry = Key(name="<name>", value="any", unit=_unit_in(text), value_doc="number or quantity",
                        doc="A number (integer counts) or quantity.")
            keys.append(Key(name=f.name, value="table", default={}, doc=text, section=Section(
                name=f"{name.rstrip(']')}.{f.name}]", doc=text, open_key=entry)))
        else:
            keys.append(Key(name=f.name, value="quantity", unit=_unit_in(text), default=default, doc=text,
                            check_default=False))
    return Section(name=name, doc=doc, keys=tuple(keys))


_PRESET = Key(name="preset", value="string", default="all", choices=("all", "none"),
              doc="Start from every effect on (`all`) or off (`none`); the keys below override it.")
#: A ``nonlinear`` table: the effects of the nonlinear plant, each switchable.
NONLINEAR = options_section(NonlinearOptions, "[verify.nonlinear]", "The effects the nonlinear plant adds "
                            "(`nonlinear = \"all\"` or `\"none\"`, or this table).", extra=(_PRESET,),
                            choices={"friction_model": FRICTION_MODELS})
#: A ``hybrid`` table: walking a pattern on the hybrid simulator (contact, impacts, exchanges).
HYBRID = options_section(HybridOptions, "[verify.hybrid]", "Walking scenarios on the hybrid simulator of the legs "
                         "(`simulator = \"hybrid\"`: the pattern file named as `trajectory` walked with contact, "
                         "touchdown impacts and exchanges of support).", choices={"simulator": SIMULATORS,
                                                                              "double_support_split": SPLITS})
#: A ``sensors`` table: how the controller's measurements are made.
SENSORS = options_section(SensorOptions, "[verify.sensors]", "How the controller's measurements are sampled, "
                          "quantised and made noisy.")

# ---------------------------------------------------------------------------- spec
_FRACTIONS = ("max_overshoot", "settling_band", "max_torque_fraction", "max_current_fraction",
              "max_rms_current_fraction", "max_average_torque_fraction", "max_linear_deviation",
              "max_touchdown_torque_fraction")
_TIMES = ("max_rise_time", "max_settling_time", "max_saturation_time")
_OUTPUT_UNIT = ("max_rms_error", "max_peak_error", "max_final_error", "max_residual_oscillation")


def _spec_section() -> Section:
    docs = field_docs(VerifySpec)
    keys = []
    for f in fields(VerifySpec):
        text, default = docs.get(f.name, ""), f.default
        shown = "off" if default is None else ("" if isinstance(default, (bool, str)) else f"{default:g}")
        off = " `false` switches it off." if default is None or f.name in ("max_torque_fraction", "max_current_fraction",
                                                                          "max_rms_current_fraction",
                                                                          "max_average_torque_fraction") else ""
        if f.name == "stable":
            keys.append(Key(name=f.name, value="boolean", default=default, doc=text))
        elif f.name in ("torque_limit", "average_torque_limit"):
            keys.append(Key(name=f.name, value="string", default=default, doc=text,
                            choices=TORQUE_LIMITS if f.name == "torque_limit" else AVERAGE_TORQUE_LIMITS))
        elif f.name in _FRACTIONS:
            keys.append(Key(name=f.name, value="quantity", unit="1", default=default, default_doc=shown,
                            constraint=">= 0" + ("; < 1" if f.name == "settling_band" else ""),
                            doc=text + " A fraction: `0.15` or `\"15 %\"`." + off))
        elif f.name in _TIMES:
            keys.append(Key(name=f.name, value="quantity", unit="s", default=default, default_doc=shown,
                            constraint=">= 0", doc=text + off))
        elif f.name == "stable_floor_counts":
            keys.append(Key(name=f.name, value="quantity", unit="1", default=default, default_doc=shown,
                            constraint=">= 0", doc=text + " `false` or `0` switches the floor off."))
        elif f.name == "min_zmp_margin":
            keys.append(Key(name=f.name, value="quantity", unit="m", default=default, default_doc=shown,
                            doc=text + off))
        elif f.name in ("max_spin_slip", "max_sole_slip", "max_sole_lift"):
            keys.append(Key(name=f.name, value="quantity", unit="m", default=default, default_doc="0 m",
                            constraint=">= 0", doc=text))
        elif f.name == "friction_coefficient":
            keys.append(Key(name=f.name, value="quantity", unit="1", default=default, default_doc=shown,
                            constraint=">= 0", doc=text.replace("``None`` leaves", "`false` leaves")))
        else:  # _OUTPUT_UNIT, and any other field: the reader takes it in the tracked output's unit
            per_output = Key(name="<output>", value="any", value_doc="number or quantity", constraint=">= 0",
                             doc="The limit of that tracked output, in its unit (`\"1 deg\"` for a joint angle, "
                                 "`\"5 N\"`, `\"0.5 N*m\"` for a sole's wrench; a bare number is SI).")
            keys.append(Key(name=f.name, value="any", default=default, default_doc=shown, constraint=">= 0",
                            value_doc="number, quantity or table",
                            doc=text + " A value in the tracked output's unit (`\"0.2 deg\"`; a bare number "
                                       "is SI) or the table `[verify.spec." + f.name + "]`, checked against the "
                                       "model; a tracked output the table does not name is not checked." + off,
                            section=Section(name=f"[verify.spec.{f.name}]", doc="A limit per tracked output.",
                                            open_key=per_output)))
    return Section(name="[verify.spec]", doc="Pass/fail thresholds of every scenario (each key optional; a "
                   "scenario's `spec` overrides them). A check against a catalog limit the catalog does not give "
                   "is skipped and reported, not passed.", keys=tuple(keys))


#: ``[verify.spec]`` (and a scenario's ``spec``): the pass/fail thresholds.
SPEC = _spec_section()

# ---------------------------------------------------------------------------- scenarios
_STEP = Section(name="step entry", doc="A step of a reference (`step = [{ ... }]`).", keys=(
    Key(name="output", value="string", doc="The output whose reference steps (an output the controller tracks)."),
    Key(name="amplitude", value="any", value_doc="number or quantity",
        doc="The step, in the output's unit (`\"0.1 rad\"`, `\"2 deg\"`)."),
    Key(name="time", value="quantity", unit="s", default=0.0, constraint=">= 0", doc="When it steps.")))
_SINE = Section(name="sine entry", doc="A sinusoidal reference (`sine = [{ ... }]`).", keys=(
    Key(name="output", value="string", doc="The output whose reference it is."),
    Key(name="amplitude", value="any", value_doc="number or quantity", doc="In the output's unit."),
    Key(name="frequency", value="quantity", unit="Hz", constraint="> 0", doc="Its frequency."),
    Key(name="phase", value="quantity", unit="rad", default=0.0, doc="Its phase at `start`."),
    Key(name="start", value="quantity", unit="s", default=0.0, constraint=">= 0", doc="When it starts."),
    Key(name="stop", value="quantity", unit="s", default=float("inf"), default_doc="inf (the end)", constraint="> 0",
        doc="When it stops.")))
_RAMP = Section(name="ramp entry", doc="A transition of a reference from 0 to `amplitude` over `duration` "
                "(`ramp = [{ ... }]`): `linear` s, `cosine` (1 - cos pi s)/2 or `quintic` 10 s^3 - 15 s^4 + 6 s^5 "
                "(minimum jerk: zero rate and acceleration at both ends) of s = (t - start)/duration.", keys=(
    Key(name="output", value="string", doc="The output whose reference moves (an output the controller tracks)."),
    Key(name="amplitude", value="any", value_doc="number or quantity",
        doc="The change, in the output's unit (`\"2 mm\"`, `\"5 deg\"`)."),
    Key(name="start", value="quantity", unit="s", default=0.0, constraint=">= 0", doc="When it starts."),
    Key(name="duration", value="quantity", unit="s", constraint="> 0",
        doc="How long the transition takes; it must end inside the run."),
    Key(name="shape", value="string", default="linear", choices=RAMP_SHAPES,
        doc="The transition's shape.")))
_IMPACT = Section(name="impact entry", doc="A rectangular load-torque pulse (`impact = [{ ... }]`).", keys=(
    Key(name="disturbance", value="string", doc="The disturbance input (`tau_L`, `tau_La` ...)."),
    Key(name="amplitude", value="quantity", unit="N*m", doc="The pulse's torque."),
    Key(name="start", value="quantity", unit="s", constraint=">= 0", doc="When it starts (inside the duration)."),
    Key(name="width", value="quantity", unit="s", constraint="> 0", doc="How long it lasts.")))
_CHANGE = Section(name="parameter change", doc="`{ value = ... }` (SI number or quantity), `{ scale = ... }` "
                  "(times the nominal) or, for a gear stiffness, `{ segment = k }`: exactly one.", keys=(
    Key(name="value", value="any", default=None, default_doc="one of the three", value_doc="number or quantity",
        doc="The new value (SI number or quantity of the parameter's unit)."),
    Key(name="scale", value="quantity", unit="1", default=None, default_doc="one of the three", constraint="> 0",
        doc="A factor of the nominal value."),
    Key(name="segment", value="integer", default=None, default_doc="one of the three", constraint=">= 1",
        doc="The k-th segment of the gearbox's stiffness curve; its operating torque moves into it.")))
_PARAMETERS = Section(name="parameters", doc="Plant changes for this scenario, by the path of the builder's "
                      "parameter (`\"load.inertia\"`, `actuator1.gear_stiffness`; the legs: "
                      "`\"actuators[r_knee].stiffness\"`, a URDF link's mass `\"links[pelvis].mass\"`, whose "
                      "inertia about its centre of mass scales with it: uniform density).",
                      open_key=Key(name="<path>", value="any", section=_CHANGE, value_doc="number, quantity or table",
                                   doc="A value (SI number or quantity), or a change table."))
_INITIAL = Section(name="initial", doc="Offsets of named states at t = 0 (offset a load and its motor together to "
                   "start with the spring undeflected).",
                   open_key=Key(name="<state>", value="any", value_doc="number or quantity",
                                doc="The offset, in the state's unit."))


def _common(scenario: bool) -> tuple[Key, ...]:
    """The keys [verify] gives as defaults and each scenario may override (``scenario``: the scenario's)."""
    return (
        Key(name="duration", value="quantity", unit="s", default=REQUIRED, constraint="> 0", check_default=False,
            default_doc="[verify] duration" if scenario else "none: each scenario gives its own",
            doc="The length of the run."),
        Key(name="seed", value="integer", default=COMPUTED if scenario else 0, constraint=">= 0",
            default_doc="[verify] seed" if scenario else "", doc="The noise seed."),
        Key(name="trajectory", value="string", default=None, default_doc="[verify] trajectory" if scenario else "none",
            doc="A pattern's joint angles as references: an `.npz` trajectory or a pattern file (`.toml`), "
                "relative to this file."),
        Key(name="trajectory_outputs", value="strings", default=None,
            default_doc="[verify] trajectory_outputs" if scenario else "the tracked outputs",
            doc="The outputs the trajectory drives."),
        Key(name="nonlinear", value="any", section=NONLINEAR, default=None,
            default_doc="[verify] nonlinear" if scenario else '"all"', choices=("all", "none"),
            value_doc="string or table", doc='`"all"`, `"none"`, or a table of effects.'),
        Key(name="sensors", value="table", section=SENSORS, default=None,
            default_doc="[verify] sensors" if scenario else "the engine's defaults", doc=SENSORS.doc),
        Key(name="hybrid", value="table", section=HYBRID, default=None,
            default_doc="[verify] hybrid" if scenario else "the welded engine", doc=HYBRID.doc),
        Key(name="spec", value="table", section=SPEC, default=None,
            default_doc="[verify] spec" if scenario else "the defaults of [verify.spec]", doc=SPEC.doc),
    )


#: One ``[[verify.scenario]]``.
SCENARIO = Section(name="[[verify.scenario]]", doc="One scenario (at least one): references, impacts, initial "
                   "offsets and plant changes; `nonlinear`, `sensors` and `spec` override the [verify] ones.",
                   keys=(Key(name="name", value="string", doc="Letters, digits, `-`, `_`, `.` (it names report files)."),
                         Key(name="description", value="string", default="", doc="One line for the report."),
                         Key(name="step", value="tables", section=_STEP, default=None, default_doc="none",
                             doc=_STEP.doc),
                         Key(name="sine", value="tables", section=_SINE, default=None, default_doc="none",
                             doc=_SINE.doc),
                         Key(name="ramp", value="tables", section=_RAMP, default=None, default_doc="none",
                             doc=_RAMP.doc),
                         Key(name="impact", value="tables", section=_IMPACT, default=None, default_doc="none",
                             doc=_IMPACT.doc),
                         Key(name="initial", value="table", section=_INITIAL, default=None, default_doc="none",
                             doc=_INITIAL.doc),
                         Key(name="parameters", value="table", section=_PARAMETERS, default=None, default_doc="none",
                             doc=_PARAMETERS.doc))
                   + _common(scenario=True))

# ---------------------------------------------------------------------------- sweep
#: One ``[verify.sweep.parameters]`` entry.
UNCERTAINTY = Section(name='[verify.sweep.parameters] "<path>"', doc="One swept parameter. With `relative = true` "
                      "(the default) the numbers are scale factors of the nominal value (`0.8`, `\"80 %\"`; a unit "
                      "is an error); with `relative = false` they are absolute (quantities with units, or SI "
                      "numbers). A grid takes `factors` (scale factors) or `values` (absolute, with units; bare "
                      "numbers only with `relative = false`), or `low`, `high` and `points`.", keys=(
    Key(name="distribution", value="string", default=COMPUTED, choices=DISTRIBUTIONS,
        default_doc="`grid` with factors/values, `normal` with std, else `uniform`",
        doc="`uniform` in [low, high], `normal` (mean, std, clipped at `truncate` sigma) or `grid`."),
    Key(name="relative", value="boolean", default=True, check_default=False,
        default_doc="true (`values`: absolute)", doc="Scale factors of the nominal value (true) or absolute values."),
    Key(name="low", value="any", value_doc="number or quantity", default=None, default_doc="required (uniform, grid without a list)",
        doc="Lower bound (factor, or absolute)."),
    Key(name="high", value="any", value_doc="number or quantity", default=None, default_doc="required (uniform, grid without a list)",
        doc="Upper bound, > low."),
    Key(name="mean", value="any", value_doc="number or quantity", default=None, default_doc="1 (relative); required (absolute)",
        doc="Normal: the mean."),
    Key(name="std", value="any", value_doc="number or quantity", default=None, default_doc="required (normal)", doc="Normal: the standard deviation, > 0."),
    Key(name="truncate", value="quantity", unit="1", default=3.0, constraint="> 0",
        doc="Normal: draws are clipped at mean ± truncate std."),
    Key(name="points", value="integer", default=3, constraint=">= 2", doc="Grid over [low, high]: its points."),
    Key(name="factors", value="any", value_doc="list", default=None, default_doc="none",
        doc="Grid: a list of scale factors of the nominal value (`[0.7, 1.0, 1.3]`)."),
    Key(name="values", value="any", value_doc="list", default=None, default_doc="none",
        doc="Grid: a list of absolute values with units (`[\"8400 N*m/rad\", \"13000 N*m/rad\"]`)."),
))
_SWEEP_PARAMETERS = Section(name="[verify.sweep.parameters]", doc="The swept parameters (at least one), by the "
                            "path of the builder's parameter.",
                            open_key=Key(name="<path>", value="table", section=UNCERTAINTY, doc=UNCERTAINTY.doc))
#: ``[verify.sweep]``: the robustness sweep of ``compliantctl verify --sweep``.
SWEEP = Section(name="[verify.sweep]", doc="The robustness sweep (`compliantctl verify --sweep [N]`): Monte Carlo "
                "draws or a grid (the Cartesian product of the parameters' grids).", keys=(
    Key(name="method", value="string", default="monte_carlo", choices=SWEEP_METHODS, doc="How plants are drawn."),
    Key(name="runs", value="integer", default=100, constraint=">= 1", doc="Monte Carlo draws (`--sweep N` sets it)."),
    Key(name="seed", value="integer", default=0, constraint=">= 0", doc="The draws' seed."),
    Key(name="scenarios", value="strings", default=[], default_doc="every scenario",
        doc="The scenarios each plant runs."),
    Key(name="min_pass_rate", value="quantity", unit="1", default=1.0, constraint="0 .. 1",
        doc="The share of plants that must pass (`\"95 %\"`)."),
    Key(name="parameters", value="table", section=_SWEEP_PARAMETERS, doc=_SWEEP_PARAMETERS.doc),
))

# ---------------------------------------------------------------------------- [verify] and the file
#: A ``[verify]`` table (in a scenario file, or inline in a design file).
VERIFY = Section(name="[verify]", doc="The scenarios and their defaults.", keys=_common(scenario=False) + (
    Key(name="scenario", value="tables", section=SCENARIO, doc=SCENARIO.doc),
    Key(name="sweep", value="table", section=SWEEP, default=None, default_doc="none", doc=SWEEP.doc),
))
#: The top level of a scenario file.
SCENARIO_FILE = Section(name="top level", doc="A scenario file (`designs/<design>-verify.toml` beside its design).",
                        keys=(Key(name="schema", value="string", default=VERIFY_SCHEMA, doc="The format and its version."),
                              Key(name="design", value="string", default="", default_doc="none",
                                  doc="The design these scenarios are for (relative to this file); `verify` refuses "
                                      "a gain file made from another design."),
                              Key(name="description", value="string", default="", doc="One line."),
                              Key(name="notes", value="any", default=None, default_doc="none",
                                  doc="Free-form provenance notes."),
                              Key(name="verify", value="table", section=VERIFY, doc=VERIFY.doc)))
