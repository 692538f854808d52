"""The schema of design files (``compliantctl-design/1``), as data.

:func:`compliantctl.io.design_file.read_design` reads through tables bound to these sections
(:mod:`compliantctl.io.schema`); ``docs/reference/design-files.md`` is generated from them. The
tables keyed by signal name (``[regulator.maxima]``, ``[regulator.integral]``,
``[observer.process_noise]``, ``[sensors]``) take each value in the unit of the signal it names
(:data:`~compliantctl.io.schema.SIGNAL_UNIT`); which names a plant has is what
``compliantctl show PLANT`` prints.
"""

from __future__ import annotations

from .gain_file import GAIN_FORMATS
from .schema import COMPUTED, REQUIRED, SIGNAL_UNIT, Key, Section

__all__ = ["DESIGN_SCHEMA", "DISCRETIZATIONS", "REGULATOR_METHODS", "REGULATOR_STRUCTURES", "OBSERVER_TYPES",
           "OBSERVER_FORMS",
           "DESIGN_FILE", "OPERATING_POINT", "REGULATOR", "OBSERVER", "OUTPUT"]

DESIGN_SCHEMA = "compliantctl-design/1"
DISCRETIZATIONS = ("zoh", "tustin")
REGULATOR_METHODS = ("dlqr", "lqrd")
#: Regulator structures: one LQR on the whole model, or one servo per joint of a legs plant.
REGULATOR_STRUCTURES = ("full", "per_joint")
OBSERVER_TYPES = ("kalman", "poles")
OBSERVER_FORMS = ("current", "predictor")


def _by_signal(name: str, doc: str, entry_doc: str, *, unit: str = SIGNAL_UNIT, default=REQUIRED,
               default_doc: str = "", constraint: str = "> 0", what: str = "signal", value_doc: str = "") -> Key:
    """A table whose keys are the model's signal names, each a quantity in that signal's unit."""
    section = Section(name=f"[{name}]", doc=doc, open_key=Key(
        name=f"<{what}>", value="quantity", unit=unit, constraint=constraint, doc=entry_doc, value_doc=value_doc))
    return Key(name=name.rsplit(".", 1)[-1], value="table", section=section, default=default,
               default_doc=default_doc, doc=doc.split(". ")[0].rstrip(".") + ".")


_PARAMETERS = Section(
    name="[operating_point.parameters]",
    doc="New values for any numeric parameter of the plant, by dotted path (the paths `compliantctl show PLANT` "
        "lists under parameters, e.g. `\"load.inertia\"`, `\"drive.gear_stiffness\"`).",
    open_key=Key(name="<path>", value="any", value_doc="number or quantity",
                 doc="The parameter's new value: an SI number, or a quantity string converted to SI base units."))

#: ``[operating_point]``: the plant at the design point.
OPERATING_POINT = Section(
    name="[operating_point]",
    doc="The plant at the design point: changes applied to the plant file's parameters before the design, in "
        "this order (gearboxes, decoupling gain, parameters) and recorded in the gain file. Optional.",
    keys=(
        Key(name="operating_torque", value="quantity", unit="N*m", default=None, default_doc="none",
            doc="The torque whose tangent stiffness every catalog gearbox with a stiffness curve takes "
                "(not with `stiffness_segment`)."),
        Key(name="stiffness_segment", value="integer", default=None, default_doc="none",
            constraint="1 .. segments",
            doc="The segment of the catalog gearboxes' piecewise stiffness curve to use (not with "
                "`operating_torque`)."),
        Key(name="decoupling_gain", value="any", unit="1", default=None, default_doc="none",
            value_doc='number or "tuned"',
            doc="Waist plants only: λ of the decoupling matrix G_dec, a number, or `\"tuned\"` (the designer "
                "tunes it, `compliantctl.analysis.decoupling.tune_decoupling`, and records the number)."),
        Key(name="parameters", value="table", section=_PARAMETERS, default={},
            doc=_PARAMETERS.doc.split(" (")[0] + "."),
    ))

#: ``[regulator]``: the state feedback (LQR with Bryson weights).
REGULATOR = Section(
    name="[regulator]",
    doc="The state feedback: an LQR whose weights come from Bryson maxima (weight 1/max²), explicit weights "
        "and integral action.",
    keys=(
        Key(name="method", value="string", default="dlqr", choices=REGULATOR_METHODS,
            doc="`dlqr`: the cost is a sum over samples; `lqrd`: a continuous cost ∫ xᵀQx + uᵀRu dt discretised "
                "exactly."),
        Key(name="structure", value="string", default="full", choices=REGULATOR_STRUCTURES,
            doc="`full`: one LQR on the whole model; `per_joint` (legs plants, `dlqr`): one servo per joint on "
                "that joint's drive and link inertia, joined block-diagonally into one controller that serves "
                "every support."),
        _by_signal("regulator.maxima", "Bryson maxima by state, output or command name (weight 1/max²). "
                   "At least one command needs a maximum or a weight unless `plant_limits = true`.",
                   "The largest acceptable value of that signal, in its unit (`\"0.5 deg\"`, `\"24 V\"`)."),
        Key(name="plant_limits", value="boolean", default=False,
            doc="Complete the maxima from the plant: supply voltage (or peak torque) of the commands, peak "
                "gearbox torque of `tau_gear` (the designer does it)."),
        _by_signal("regulator.weights", "Explicit weights by state, output or command name, added to the Bryson "
                   "ones.", "The weight in 1/(unit of the signal)², a plain number.", unit="1",
                   default={}, constraint=">= 0", value_doc="number"),
        _by_signal("regulator.integral", "Integral action: output name → maximum integrated error (weight 1/max²). "
                   "Every output named here must be a reference.",
                   "The largest acceptable integrated error, in the output's unit times seconds (`\"0.01 rad*s\"`).",
                   unit=f"({SIGNAL_UNIT})*s", default={}, what="output"),
        Key(name="derivative_feedforward", value="integer", default=0, constraint="0 .. 4",
            doc="Feed the references' derivatives 1 … q forward through the design model's inverse (the state "
                "and command of the motion, `compliantctl.synthesis.trajectory_feedforward`), for references "
                "that move (a pattern trajectory); 0: the static reference map only. Needs as many references "
                "as commands."),
        Key(name="derivative_filter", value="quantity", unit="Hz", default=40.0, constraint="> 0",
            doc="The corner of the critically damped filter that forms those derivatives (its lag, "
                "(q + 1)/corner, delays the derivative terms)."),
        Key(name="friction_feedforward", value="quantity", unit="1", default=0.0, constraint="0 .. 1",
            doc="Coulomb-friction feedforward: each drive's command gets the fraction α of its catalog friction "
                "F_c as the voltage α F_c R/K_t tanh(v_r/v_s), v_r the joint's REFERENCE velocity (the "
                "controller's reference input `friction_<joint>` = tanh(v_r/v_s), v_s = 0.01 rad/s, which "
                "verify forms from the trajectory; `compliantctl.synthesis.friction_compensation`); 0: none."),
        Key(name="friction_commands", value="strings", default=[], default_doc="every drive with Coulomb friction",
            doc="The commands whose drives get the friction feedforward."),
    ))

#: ``[observer]``: the state estimator.
OBSERVER = Section(
    name="[observer]",
    doc="The state estimator: a steady-state Kalman filter (with `process_noise`), or pole placement (with "
        "`speed_factor` or `poles`).",
    keys=(
        Key(name="type", value="string", choices=OBSERVER_TYPES, doc="`kalman` or `poles`."),
        Key(name="form", value="string", default="current", choices=OBSERVER_FORMS,
            doc="`current`: x̂[k|k] uses y[k] (a filter); `predictor`: x̂[k|k-1] (a delayed estimator)."),
        _by_signal("observer.process_noise", "Kalman only: the standard deviation of the noise on each named model "
                   "input per sample (at least one).", "The noise's standard deviation, in the input's unit.",
                   what="input", default_doc="required with type = \"kalman\""),
        Key(name="speed_factor", value="quantity", unit="1", default=None, default_doc="none", constraint="> 0",
            doc="Poles only: the observer poles are the regulator's with the s-plane distance scaled by this "
                "factor (z_obs = z_reg^factor); give it or `poles`."),
        Key(name="poles", value="any", default=None, default_doc="none",
            value_doc="list of numbers or [re, im] pairs", constraint="|z| < 1",
            doc="Poles only: explicit z-plane observer poles, one per estimated state; give them or "
                "`speed_factor`."),
    ))

#: ``[output]``: where the gain file goes.
OUTPUT = Section(
    name="[output]",
    doc="Where `compliantctl design` writes the gain file (`-o` on the command line overrides it). Optional.",
    keys=(
        Key(name="path", value="string", default=None, default_doc="none",
            doc="The gain file, relative to the design file's folder; its suffix (.json, .npz, .mat, .yaml, .yml) "
                "gives the format."),
        Key(name="format", value="string", default=COMPUTED, default_doc="the path's suffix, else json",
            choices=GAIN_FORMATS, doc="The gain file's format; it must agree with the path's suffix."),
    ))

_SENSORS = _by_signal("sensors", "The measured outputs → the standard deviation of their measurement noise "
                      "(at least one).", "The noise's standard deviation, in the output's unit (`\"2e-5 rad\"`).",
                      what="output")

#: The top level of a design file.
DESIGN_FILE = Section(
    name="top level",
    doc="A controller design for one plant file: sampling, the references, the regulator, the observer and the "
        "sensors, read and checked against the plant's signal names before anything is computed "
        "(`compliantctl design DESIGN.toml`).",
    keys=(
        Key(name="schema", value="string", default=DESIGN_SCHEMA, doc="The format and its version."),
        Key(name="name", value="string", default=COMPUTED, default_doc="the file's name without .toml",
            doc="The design's name (in the gain file and the reports)."),
        Key(name="description", value="string", default="", doc="One line saying what the design is."),
        Key(name="notes", value="any", default=None, default_doc="none", value_doc="any",
            doc="Free-form provenance notes, kept in the file only."),
        Key(name="plant", value="string", doc="The plant file, relative to the design file's folder."),
        Key(name="operating_point", value="table", section=OPERATING_POINT, default={},
            doc="The plant changes at the design point."),
        Key(name="sample_time", value="quantity", unit="s", constraint="0 < Ts <= 1 s",
            doc="The controller's sample time Ts (`\"1 ms\"`)."),
        Key(name="delay_steps", value="integer", default=0, constraint="0 or 1",
            doc="0, or 1: u[k] is applied from sample k+1 (a one-sample computation delay)."),
        Key(name="discretization", value="string", default="zoh", choices=DISCRETIZATIONS,
            doc="How the plant is discretised."),
        Key(name="regulator", value="table", section=REGULATOR, doc="The state feedback."),
        Key(name="references", value="strings", default=COMPUTED,
            default_doc="the outputs of [regulator.integral]",
            doc="The tracked outputs (the controller's inputs `ref_<name>`): distinct, at most one per command, "
                "including every output with integral action."),
        _SENSORS,
        Key(name="observer", value="table", section=OBSERVER, doc="The state estimator."),
        Key(name="output", value="table", section=OUTPUT, default={}, doc="Where the gain file goes."),
        Key(name="verify", value="any", default=None, default_doc="none", value_doc="table",
            doc="Verification scenarios inline, as the `[verify]` table of a scenario file "
                "([scenario-files.md](scenario-files.md)); usually they are in `<design>-verify.toml` beside "
                "the design."),
    ))
