"""From a validated design file to a controller, its gains and a report (no file I/O here).

The pipeline, each step named in the design file (:mod:`compliantctl.io.design_file`):

0. what the file leaves to be computed is resolved (:func:`resolve_design`): λ = "tuned" is
   tuned on the plant at its operating point (:func:`compliantctl.analysis.decoupling.tune_decoupling`)
   and recorded as the number it is; ``plant_limits = true`` completes the Bryson maxima from
   the plant (:func:`compliantctl.synthesis.default_limits`);
1. the plant with the design file's ``[operating_point]`` changes is sampled at ``Ts`` (ZOH or Tustin) with the optional
   one-sample computation delay augmented (:func:`compliantctl.synthesis.discretize`);
2. the LQR weights are built by name: Bryson maxima ``1/max²`` and explicit weights on
   states, outputs (``Q += cᵀ w c``, ``N += cᵀ w d``, ``R += dᵀ w d`` for ``y = c x + d u``)
   and commands; integral action on named outputs; ``lqrd`` turns a continuous cost into
   its exact sampled equivalent first (:func:`compliantctl.synthesis.sample_cost`);
3. the observer: a steady-state Kalman filter from per-input process noise and per-sensor
   noise (noise on a delayed command enters the plant where the applied command does),
   or pole placement;
4. the controller is assembled (:func:`compliantctl.synthesis.assemble_controller`; with
   ``[regulator] derivative_feedforward`` the references' derivatives are fed forward through the
   design model's inverse, :func:`compliantctl.synthesis.with_derivative_feedforward`), the
   loop is closed with the discrete plant (with its delay) and checked
   (:func:`compliantctl.synthesis.check_design`, on the plant sampled with a zero-order hold
   whatever the design's discretisation): closed-loop poles (z, and ωn, ζ of
   ``s = ln z / Ts``), spectral radius < 1, margins of the loop broken at each command (plus
   the symmetric disk margin), weakest controllable/observable modes, tracking bandwidth
   against the plant's resonances.

Examples
--------
>>> from compliantctl.io.design_file import read_design
>>> from compliantctl.designer import design
>>> result = design(read_design("designs/ccub-knee-servo.toml"))     # doctest: +SKIP
>>> result.report.spectral_radius < 1                                # doctest: +SKIP
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, is_dataclass, replace
from pathlib import Path
from typing import Any, Mapping

import control
import numpy as np

from ._summary import compact_repr
from . import __version__
from .analysis import achievable_bandwidth
from .analysis.decoupling import tune_decoupling
from .errors import DesignError, ParameterError
from .io.design_file import DesignSpec
from .io.gain_file import GainSet
from .io.gain_numbers import canonical_controller, canonical_float
from .legs.model import LegsModel
from .plants.changes import SetValue, apply_changes
from .plants.trim import Trim, static_trim
from .parts.drive import friction_torque
from .synthesis import FRICTION_REFERENCE_PREFIX, with_friction_feedforward
from .synthesis import (DELAY_STATE_PREFIX, assemble_controller, with_derivative_feedforward, build_weights, bryson, check_design, default_limits,
                        discretize, kalman, place_observer, sample_cost, servo_lqr)
from .synthesis import ClosedLoopChecks, KalmanDesign, ServoDesign
from .synthesis.block_diagonal import block_diagonal_kalman, block_diagonal_model, block_diagonal_servo
from .legs.joint_drive import joint_drive_model, welded_inertias
from .synthesis.controller import ESTIMATE_PREFIX, INTEGRAL_PREFIX, REFERENCE_PREFIX, DiscreteController

__all__ = ["design", "resolve_design", "DesignResult", "DesignReport", "design_weights", "flatten_parameters",
           "design_trim"]

#: Log-spaced frequency points from 10⁻³/Ts to Nyquist for the margins and bandwidths
#: (≈ 600 per decade: crossovers are interpolated between neighbours 0.4 % apart).
GRID_POINTS = 2000
#: Weight on the new command, relative to the sampled input weight, when a continuous cost is
#: moved onto the delayed command state (``lqrd`` with ``delay_steps = 1``): R must be > 0.
#: 1 % adds 1 % to the input cost (ankle design: gain margin 3.38 against 3.37 with 1e-6)
#: while keeping R within two decades of the u_prev weight, so the Riccati problem and the
#: solver's scaled stabilisability tests stay well conditioned.
_LQRD_DELAY_R = 1e-2


@dataclass(frozen=True, eq=False)
class DesignReport:
    """The checks of a design, for the summary and the gain file.

    Attributes
    ----------
    checks : compliantctl.synthesis.ClosedLoopChecks
        Closed-loop poles (z, s = ln z / Ts, ωn, ζ), spectral radius, margins at each
        command (gain, phase, modulus and symmetric disk margins), reference bandwidths,
        weakest controllable and observable modes (:func:`compliantctl.synthesis.check_design`
        on the plant with its delay).
    resonances : ndarray
        The plant's undamped natural frequencies [rad/s], rigid modes removed.
    bandwidth_guide : compliantctl.analysis.BandwidthGuide or None
        Lowest load resonance peak over the commands and the source's guide for simple
        controllers (about half of it); None when the model has no compliant transmission.
    nyquist : float
        π / Ts [rad/s].
    regulator_poles, observer_poles : ndarray
        Poles of the state-feedback loop (with integrators) and of the estimator, z-plane.
    regulator_residual, observer_residual : float
        Relative Riccati residuals (nan for pole placement).
    """

    checks: ClosedLoopChecks
    resonances: np.ndarray
    bandwidth_guide: Any
    nyquist: float
    regulator_poles: np.ndarray
    observer_poles: np.ndarray
    regulator_residual: float
    observer_residual: float

    def __repr__(self) -> str:
        return compact_repr(self)

    @property
    def spectral_radius(self) -> float:
        """max |z| of the closed-loop poles [-] (< 1: :func:`design` refuses an unstable loop).
        """
        return self.checks.spectral_radius

    @property
    def margins(self):
        """:class:`compliantctl.synthesis.LoopMargins` per command."""
        return self.checks.margins

    @property
    def bandwidth(self) -> Mapping[str, float]:
        """-3 dB frequency [rad/s] of each reference → tracked output."""
        return self.checks.bandwidths


@dataclass(frozen=True, eq=False)
class DesignResult:
    """A finished design.

    Attributes
    ----------
    spec : DesignSpec
        What the design file asked for.
    plant : control.StateSpace
        The discrete design model (with ``u_prev_*`` states when delayed).
    controller : DiscreteController
        The controller as the gain file holds it (``gains.controller``: canonical numbers).
    regulator : ServoDesign
    observer : KalmanDesign or the pole-placement design
    gains : GainSet
        What the gain file holds.
    report : DesignReport
    """

    spec: DesignSpec
    plant: control.StateSpace
    controller: DiscreteController
    regulator: Any
    observer: Any
    gains: GainSet
    report: DesignReport

    def __repr__(self) -> str:
        return compact_repr(self)


# ---------------------------------------------------------------------------- weights
def design_weights(spec: DesignSpec, sys_d: control.StateSpace) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(Q, R, N) on the design model's states and commands from the named maxima and weights.

    Bryson maxima give ``1/max²`` and add to explicit weights of the same name; a command
    weighs R, any other name is an output ``y = c x + d u`` (states included) that adds
    ``w cᵀc`` to Q, ``w cᵀd`` to N and ``w dᵀd`` to R
    (:func:`compliantctl.synthesis.build_weights`).

    Parameters
    ----------
    spec : DesignSpec
        The design; its ``regulator.maxima`` and ``regulator.weights`` name the weighted signals,
        and ``model.command_names`` tells commands from outputs.
    sys_d : control.StateSpace
        The model the weights act on (the discrete design model, or the continuous one for
        ``lqrd``), whose inputs include the commands and whose outputs or states carry the other
        names.

    Returns
    -------
    Q : ndarray (n, n)
        State weight, n = the states of ``sys_d``.
    R : ndarray (m, m)
        Command weight, m = the commands, in ``model.command_names`` order.
    N : ndarray (n, m)
        Cross weight.
    """
    commands = list(spec.model.command_names)
    total: dict[str, float] = {}
    for name, w in list(bryson(spec.regulator.maxima).items()) + list(spec.regulator.weights.items()):
        total[name] = total.get(name, 0.0) + float(w)
    weights = build_weights(sys_d, inputs=commands,
                            outputs={k: v for k, v in total.items() if k not in commands},
                            input_weights={k: v for k, v in total.items() if k in commands})
    return weights.Q, weights.R, weights.N


def _lqrd_weights(spec: DesignSpec, sys_d: control.StateSpace) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Weights of method ``lqrd``: the continuous Bryson cost sampled exactly
    (:func:`compliantctl.synthesis.sample_cost`), moved onto ``u_prev`` with a delay."""
    model = spec.model
    sys_c = model.ss(list(model.output_names))
    commands = list(model.command_names)
    cmd_idx = [list(sys_c.input_labels).index(c) for c in commands]
    qc, rc, nc = design_weights(spec, sys_c)  # names are read off the continuous model the same way
    a, b = np.array(sys_c.A, dtype=float), np.array(sys_c.B, dtype=float)[:, cmd_idx]
    cost = sample_cost(a, b, qc, rc, nc, spec.sample_time)
    qd, rd, nd = cost.Q, cost.R, cost.N
    if spec.delay_steps == 0:
        return qd, rd, nd
    # the applied command is u_prev: the sampled cost weighs [x; u_prev]; u[k] = u_prev[k+1]
    nx, m = qd.shape[0], rd.shape[0]
    q = np.block([[qd, nd], [nd.T, rd]])
    return q, _LQRD_DELAY_R * rd, np.zeros((nx + m, m))


# ---------------------------------------------------------------------------- observer
def _noise_model(process_noise: Mapping[str, float],
                 sys_d: control.StateSpace) -> tuple[control.StateSpace, dict[str, float]]:
    """The design model with noise inputs where a delayed command enters the plant.

    With a computation delay the command input only loads ``u_prev``, a state the controller
    knows exactly; noise on the applied command enters the plant states through the column
    of ``u_prev`` in A instead. Returns the model and the variances by noise input name
    (``process_noise``: standard deviations by input name).
    """
    states = list(sys_d.state_labels)
    inputs = list(sys_d.input_labels)
    a, b = np.array(sys_d.A, dtype=float), np.array(sys_d.B, dtype=float)
    extra_cols, extra_names, variances = [], [], {}
    for name, std in process_noise.items():
        delayed = DELAY_STATE_PREFIX + name
        if delayed in states:
            col = a[:, states.index(delayed)].copy()
            col[states.index(delayed)] = 0.0
            extra_cols.append(col)
            extra_names.append(f"noise_{name}")
            variances[f"noise_{name}"] = std ** 2
        else:
            variances[name] = std ** 2
    if not extra_cols:
        return sys_d, variances
    b2 = np.hstack([b, np.array(extra_cols).T])
    d2 = np.hstack([np.array(sys_d.D, dtype=float), np.zeros((sys_d.noutputs, len(extra_cols)))])
    sys_n = control.ss(a, b2, np.array(sys_d.C, dtype=float), d2, dt=sys_d.dt, states=states,
                       inputs=inputs + extra_names, outputs=list(sys_d.output_labels), name=f"{sys_d.name}_noise")
    return sys_n, variances


def _observer(spec: DesignSpec, sys_d: control.StateSpace, regulator_poles: np.ndarray) -> Any:
    sensors = list(spec.sensors)
    if spec.observer.type == "kalman":
        sys_n, variances = _noise_model(spec.observer.process_noise, sys_d)
        return kalman(sys_n, sensors=sensors, process_noise=variances,
                      measurement_noise={s: v ** 2 for s, v in spec.sensors.items()}, form=spec.observer.form)
    poles = np.array(spec.observer.poles, dtype=complex) if spec.observer.poles is not None else None
    return place_observer(sys_d, sensors=sensors, poles=poles, speed_factor=spec.observer.speed_factor,
                          regulator_poles=regulator_poles, form=spec.observer.form)


# ---------------------------------------------------------------------------- per-joint servo
def _per_joint_parts(spec: DesignSpec) -> tuple[control.StateSpace, ServoDesign, KalmanDesign]:
    """The design model, servo and Kalman filter of ``structure = "per_joint"``, joined block-diagonally.

    Per joint of the legs: its drive against the link inertia it sees, the lighter of the
    welded chain's mass-matrix diagonals with either sole welded at the plant's posture (why the
    lighter: :mod:`compliantctl.legs.joint_drive`; :func:`~compliantctl.legs.joint_drive.joint_drive_model`,
    :func:`~compliantctl.legs.joint_drive.welded_inertias`), sampled as the design asks;
    a servo LQR with the file's weights, references and integral action on that joint's signals;
    a Kalman filter from that joint's process noise and sensors. The parts are joined by
    :mod:`compliantctl.synthesis.block_diagonal`: the controller is block-diagonal and does not
    depend on the support.
    """
    if spec.observer.type != "kalman":
        raise DesignError(f"[observer] type = {spec.observer.type!r}: structure = \"per_joint\" designs one Kalman "
                          "filter per joint; use type = \"kalman\"")
    model = spec.model
    params = model.params
    inertias = welded_inertias(params, np.array(model.operating_point.joint_angles)).min(axis=0)
    total: dict[str, float] = {}
    for name, w in list(bryson(spec.regulator.maxima).items()) + list(spec.regulator.weights.items()):
        total[name] = total.get(name, 0.0) + float(w)
    named = set(total) | set(spec.regulator.integral) | set(spec.references) | set(spec.sensors) \
        | set(spec.observer.process_noise)
    models, servos, filters, used = [], [], [], set()
    for joint, inertia in zip(params.joint_names, inertias):
        sys_c = joint_drive_model(params, joint, float(inertia))
        command = sys_c.input_labels[0]
        mine = set(sys_c.state_labels) | set(sys_c.input_labels) | set(sys_c.output_labels)
        used |= mine & named
        sys_d = discretize(sys_c, spec.sample_time, method=spec.discretization, delay_steps=spec.delay_steps,
                           commands=[command])
        if command not in total:
            raise DesignError(f"[regulator] maxima: per_joint needs a weight on each joint's command; {command!r} has "
                              "none")
        weights = build_weights(sys_d, inputs=[command],
                                outputs={k: v for k, v in total.items() if k in mine and k != command},
                                input_weights={command: total[command]})
        servo = servo_lqr(sys_d, weights.Q, weights.R, inputs=[command],
                          references=[r for r in spec.references if r in mine],
                          integral={o: 1.0 / v ** 2 for o, v in spec.regulator.integral.items() if o in mine},
                          N=weights.N)
        sensors = [s for s in spec.sensors if s in mine]
        sys_n, variances = _noise_model({k: v for k, v in spec.observer.process_noise.items() if k in mine}, sys_d)
        filters.append(kalman(sys_n, sensors=sensors, process_noise=variances,
                              measurement_noise={s: spec.sensors[s] ** 2 for s in sensors}, form=spec.observer.form))
        models.append(sys_d)
        servos.append(servo)
    stray = sorted(named - used)
    if stray:
        raise DesignError(f"structure = \"per_joint\": {stray} belong to no joint's drive model (each joint's "
                          "servo weighs, tracks and measures only its own theta, theta_m, rates, command and tau_L)")
    return (block_diagonal_model(models, name=f"{model.name}_per_joint_d"), block_diagonal_servo(servos),
            block_diagonal_kalman(filters))


# ---------------------------------------------------------------------------- checks
def _friction_feedforward_volts(model: Any, fraction: float,
                                commands: tuple[str, ...] = ()) -> dict[str, tuple[str, float]]:
    """Command → (its friction reference ``friction_<joint>``, α F_c / G [V]) for each drive with friction.

    G is the design model's torque on the drive's coordinate per unit of its command (K_t/R [N m/V]
    for a voltage command, signed: the polarity), F_c the catalog's Coulomb friction
    (:func:`compliantctl.parts.drive.friction_torque`); the reference input carries tanh(v_r/v_s).
    """
    if model.electrical == "voltage_inductance":
        raise DesignError("needs a design model whose commands act on the torques directly (electrical = "
                          "\"voltage\" or \"torque\"); this one has winding currents")
    g = np.asarray(model.second_order().G, dtype=float)
    out: dict[str, tuple[str, float]] = {}
    for i, drive in enumerate(model.drives):
        fc = friction_torque(drive)
        if fc <= 0:
            continue
        coord = model.drive_coordinates[i]
        cols = np.flatnonzero(np.asarray(model.command_map)[i])
        if cols.size != 1 or g[coord, cols[0]] == 0:
            raise DesignError(f"drive {i} (coordinate {model.coordinates[coord]!r}) is not driven by exactly one "
                              "command; the friction feedforward compensates one drive per command")
        if commands and model.command_names[cols[0]] not in commands:
            continue
        name = model.coordinates[coord]
        joint = name[len("theta_m_"):] if name.startswith("theta_m_") else name
        out[model.command_names[cols[0]]] = (FRICTION_REFERENCE_PREFIX + joint, fraction * fc / float(g[coord, cols[0]]))
    if not out:
        raise DesignError("no drive of the plant has Coulomb friction to compensate")
    return out


def _bandwidth_guide(model: Any) -> Any:
    """:func:`compliantctl.analysis.achievable_bandwidth`, or None for a model it does not cover."""
    try:
        return achievable_bandwidth(model)
    except ParameterError:
        return None


# ---------------------------------------------------------------------------- gain set
def flatten_parameters(params: Any, prefix: str = "") -> tuple[dict[str, Any], dict[str, str]]:
    """SI parameters of a frozen parameter object by dotted name, and its text labels.

    Numbers (finite) and tuples of numbers go to the first dict; strings (names, winding,
    electrical model), booleans and catalog part names to the second. Catalog part data (motor,
    gearbox) are identified by name only: the plant file and its SHA-256 pin them. Non-finite
    numbers and other values are left out.

    Parameters
    ----------
    params : object
        A parameter dataclass (nested dataclasses are flattened with dotted names); anything
        else gives two empty dicts.
    prefix : str, optional
        Prepended to every key (the parent's dotted name and ``"."`` when recursing).

    Returns
    -------
    values : dict of str to float or list of float
        The numeric parameters, SI.
    labels : dict of str to str
        The text parameters and part names.
    """
    values: dict[str, Any] = {}
    labels: dict[str, str] = {}
    if not is_dataclass(params):
        return values, labels
    for f in fields(params):
        v = getattr(params, f.name)
        key = f"{prefix}{f.name}"
        if f.name in ("motor", "gearbox") and v is not None and hasattr(v, "name"):
            labels[key] = str(v.name)
        elif is_dataclass(v):
            sub_v, sub_l = flatten_parameters(v, key + ".")
            values.update(sub_v)
            labels.update(sub_l)
        elif isinstance(v, bool):
            labels[key] = str(v)
        elif isinstance(v, (int, float)):
            if math.isfinite(float(v)):
                values[key] = float(v)
        elif isinstance(v, str):
            labels[key] = v
        elif isinstance(v, tuple) and v and all(isinstance(x, (int, float)) for x in v):
            values[key] = [float(x) for x in v]
    return values, labels


def _units(spec: DesignSpec, sys_d: control.StateSpace, controller: DiscreteController) -> dict[str, str]:
    base = spec.model.signal_units()
    units: dict[str, str] = {}
    for s in sys_d.state_labels:
        units[s] = base.get(s[len(DELAY_STATE_PREFIX):], "") if s.startswith(DELAY_STATE_PREFIX) else base[s]
    for name in list(spec.model.command_names) + list(spec.sensors) + list(spec.references):
        units[name] = base[name]
    for r in spec.references:
        units[REFERENCE_PREFIX + r] = base[r]
    for s in controller.states:
        if s.startswith(ESTIMATE_PREFIX):
            units[s] = units[s[len(ESTIMATE_PREFIX):]]
        elif s.startswith(INTEGRAL_PREFIX):
            units[s] = f"{base[s[len(INTEGRAL_PREFIX):]]}*s"
    return units


def _margin_table(report: DesignReport) -> dict[str, dict[str, float]]:
    return {m.actuator: {"gain_margin": m.gain_margin, "gain_reduction_margin": m.gain_reduction_margin,
                         "phase_margin": m.phase_margin, "gain_crossover_frequency": m.gain_crossover,
                         "phase_crossover_frequency": m.phase_crossover, "modulus_margin": m.modulus_margin,
                         "disk_margin": m.disk_margin} for m in report.margins}


def design_trim(model: Any, sensors: tuple[str, ...], references: tuple[str, ...]) -> Trim:
    """The trim the gain file records: the model's static equilibrium, y₀ of the sensors and references.

    The legs' operating point (their static equilibrium, ``model.operating_point`` of a
    :class:`compliantctl.legs.model.LegsModel`) gives the posture: joint and
    motor angles of the model's coordinates and the centre of mass ``com_x|y|z``
    (:func:`compliantctl.plants.trim.static_trim` for the rest). y₀ is kept for the signals
    the controller reads (sensors and tracked outputs) that the trim fixes; an output only
    known as a deviation (a frame position) has none.

    Parameters
    ----------
    model : CompliantModel or LegsModel
        The plant with the design file's ``[operating_point]`` changes.
    sensors, references : tuple of str
        The controller's measured and tracked outputs (y₀ is recorded for these).

    Returns
    -------
    Trim
        x₀ [rad, rad/s, A], u₀ [V or N m], y₀ (SI), holding currents, spring torques and
        deflections, posture and each command's polarity.
    """
    posture, posture_outputs = {}, {}
    if isinstance(model, LegsModel):
        op = model.operating_point
        angles = {f"theta_{j}": float(a) for j, a in zip(op.joint_names, op.joint_angles)}
        angles.update({f"theta_m_{j}": float(a) for j, a in zip(op.joint_names, op.motor_angles)})
        posture = {c: angles[c] for c in model.coordinates if c in angles}
        posture_outputs = {**{k: v for k, v in angles.items() if k not in posture},
                           **{f"com_{ax}": float(v) for ax, v in zip("xyz", op.com)}}
    trim = static_trim(model, posture=posture, posture_outputs=posture_outputs)
    read = dict.fromkeys(tuple(sensors) + tuple(references))
    return replace(trim, outputs={k: trim.outputs[k] for k in read if k in trim.outputs})


def _gain_set(spec: DesignSpec, sys_d: control.StateSpace, servo: Any, observer: Any,
              controller: DiscreteController, report: DesignReport) -> GainSet:
    states = tuple(sys_d.state_labels)
    commands = tuple(servo.inputs)
    integ = tuple(INTEGRAL_PREFIX + o for o in servo.integral_outputs)
    sensors = tuple(observer.sensors)
    refs = tuple(servo.references)
    obs_gain = observer.M if controller.form == "current" else observer.L
    labels = {"K": (commands, states), "Ki": (commands, integ), "L": (states, sensors), "Nx": (states, refs),
              "Nu": (commands, refs)}
    values, text = flatten_parameters(spec.model.params)
    metadata = {
        "toolbox_version": __version__,
        "name": spec.name,
        "plant": {"name": spec.model.name, "builder": spec.plant.builder, "electrical": spec.model.electrical,
                  "parameters": values, "labels": text},
        "design": {"regulator": spec.regulator.method, "structure": spec.regulator.structure,
                   "observer": spec.observer.type,
                   "observer_form": controller.form, "discretization": spec.discretization},
        "units": _units(spec, sys_d, controller),
    }
    return GainSet(controller=controller, plant_file=Path(spec.plant.path).resolve(), plant_sha256=spec.plant.sha256,
                   design_file=Path(spec.path).resolve(), design_sha256=spec.sha256, sensors=sensors,
                   references=refs, K=servo.K, Ki=servo.Ki, L=obs_gain, Nx=servo.Nx, Nu=servo.Nu,
                   closed_loop_poles=report.checks.poles, margins=_margin_table(report), labels=labels,
                   metadata=metadata, plant_changes=spec.plant_changes, trim=design_trim(spec.model, sensors, refs))


# ---------------------------------------------------------------------------- resolving
def resolve_design(spec: DesignSpec) -> DesignSpec:
    """The design with what its file leaves to be computed filled in.

    - ``decoupling_gain = "tuned"``: the waist's λ minimising the yaw coupling θLc'/V2 at low
      frequency on the plant at its operating point
      (:func:`compliantctl.analysis.decoupling.tune_decoupling`), appended to the plant
      changes as the canonical number the gain file holds (design and verification use the
      same λ, and a verification does not tune again);
    - ``plant_limits = true``: the Bryson maxima completed from the plant
      (:func:`compliantctl.synthesis.default_limits`: supply voltage or peak torque of the
      commands, peak gearbox torque), the file's own maxima kept.

    Parameters
    ----------
    spec : DesignSpec
        From :func:`compliantctl.io.design_file.read_design`.

    Returns
    -------
    DesignSpec
        Resolved (``tune_decoupling_gain`` False); resolving it again changes nothing.

    Raises
    ------
    DesignError
        The plant with the tuned λ is not valid, or no command has a weight (the LQR cost
        needs R > 0), naming the design file.
    """
    model, changes = spec.model, spec.plant_changes
    if spec.tune_decoupling_gain:
        tuned = SetValue("decoupling_gain", canonical_float(float(tune_decoupling(model).decoupling_gain)))
        try:
            model = apply_changes(model, [tuned])
        except ParameterError as exc:
            raise DesignError(f"{spec.path}: [operating_point] decoupling_gain: the plant with the tuned lambda "
                              f"{tuned.value!r} is not valid: {exc}") from None
        changes = changes + (tuned,)
    maxima = dict(spec.regulator.maxima)
    if spec.regulator.plant_limits:
        for key, value in default_limits(model).items():
            maxima.setdefault(key, value)
    if not any(c in maxima or c in spec.regulator.weights for c in model.command_names):
        raise DesignError(f"{spec.path}: [regulator] maxima: no weight on any command; add the maximum of each of "
                          f"{list(model.command_names)} (e.g. the supply voltage) so the LQR cost has R > 0")
    return replace(spec, model=model, plant_changes=changes, tune_decoupling_gain=False,
                   regulator=replace(spec.regulator, maxima=maxima))


# ---------------------------------------------------------------------------- pipeline
def _whole_model_parts(spec: DesignSpec, commands: list[str]) -> tuple[control.StateSpace, ServoDesign, Any]:
    """The design model, servo and observer of one LQR on the whole model (``structure = "full"``)."""
    model = spec.model
    sys_d = discretize(model, spec.sample_time, method=spec.discretization, delay_steps=spec.delay_steps)
    if spec.regulator.method == "lqrd":
        q, r, nn = _lqrd_weights(spec, sys_d)
    else:
        q, r, nn = design_weights(spec, sys_d)
    integral = {o: 1.0 / v ** 2 for o, v in spec.regulator.integral.items()}
    if spec.regulator.method == "lqrd":
        # a continuous cost weighs the integrator state over each sample: Ts w (rectangle rule,
        # the integrator state is itself piecewise constant), consistent with the sampled Q, R
        integral = {o: w * spec.sample_time for o, w in integral.items()}
    servo = servo_lqr(sys_d, q, r, inputs=commands, references=list(spec.references), integral=integral, N=nn)
    return sys_d, servo, _observer(spec, sys_d, servo.poles)

def design(spec: DesignSpec) -> DesignResult:
    """Design the controller a design file describes.

    Parameters
    ----------
    spec : DesignSpec
        From :func:`compliantctl.io.design_file.read_design` (resolved here first:
        :func:`resolve_design`).

    Returns
    -------
    DesignResult
        Controller, gain set and report (``spec`` the resolved design).

    Raises
    ------
    DesignError
        Uncontrollable or undetectable modes (named), unholdable references, or an unstable
        closed loop (with the offending poles).
    """
    spec = resolve_design(spec)
    model = spec.model
    commands = list(model.command_names)
    try:
        if spec.regulator.structure == "per_joint":
            sys_d, servo, observer = _per_joint_parts(spec)
        else:
            sys_d, servo, observer = _whole_model_parts(spec, commands)
        # the controller as the gain file holds it (canonical numbers): the checks judge that one
        controller = assemble_controller(sys_d, servo, observer, form=spec.observer.form, name=spec.name)
        if spec.regulator.derivative_feedforward:
            controller = with_derivative_feedforward(controller, sys_d, servo.K,
                                                     order=spec.regulator.derivative_feedforward,
                                                     frequency=spec.regulator.derivative_filter)
        controller = canonical_controller(controller)
    except DesignError as exc:  # say which design file the control-theoretic problem belongs to
        raise DesignError(f"{spec.path}: {exc}") from None
    try:
        # checked on the plant sampled with a zero-order hold (what the amplifier does) and the
        # delay inserted, whatever the design's discretisation: a Tustin design is judged on the
        # sampled plant, not on its own approximation (identical to sys_d for zoh designs)
        checks = check_design(model, controller, n_frequencies=GRID_POINTS)
    except DesignError as exc:
        raise DesignError(f"{spec.path}: {exc}") from None
    if not checks.stable:
        bad = [complex(round(p.real, 6), round(p.imag, 6)) for p in checks.poles if abs(p) >= 1.0]
        raise DesignError(f"{spec.path}: the closed loop is unstable (spectral radius {checks.spectral_radius:.6g}); "
                          f"poles on or outside the unit circle: {bad}. Check the observer form against delay_steps "
                          "and the sensor choice")
    if spec.regulator.friction_feedforward > 0:  # after the checks: its inputs are a reference the loop never sees
        try:
            controller = canonical_controller(with_friction_feedforward(
                controller, sys_d, _friction_feedforward_volts(model, spec.regulator.friction_feedforward,
                                                         spec.regulator.friction_commands)))
        except DesignError as exc:
            raise DesignError(f"{spec.path}: [regulator] friction_feedforward: {exc}") from None
    freqs = model.natural_frequencies()
    report = DesignReport(
        checks=checks,
        resonances=freqs[freqs > 1e-6 * max(float(freqs.max()), 1.0)], bandwidth_guide=_bandwidth_guide(model),
        nyquist=math.pi / spec.sample_time,
        regulator_poles=np.asarray(servo.poles), observer_poles=np.asarray(observer.poles),
        regulator_residual=float(servo.regulator.residual),
        observer_residual=float(getattr(observer, "residual", math.nan)),
    )
    gains = _gain_set(spec, sys_d, servo, observer, controller, report)
    return DesignResult(spec=spec, plant=sys_d, controller=gains.controller, regulator=servo, observer=observer,
                        gains=gains, report=report)
