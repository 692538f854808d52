"""Sampled closed-loop simulation: a discrete controller around the nonlinear plant.

At every sample t_k = k T_s the plant outputs are measured (sampled, quantised, noisy), the
controller runs once, and its command is held (zero-order hold) over [t_k, t_k+1) — or over
[t_k+1, t_k+2) with ``controller.delay_steps = 1``. Between samples the plant is integrated
with m fixed steps h = T_s/m of a **Lawson–RK4** exponential integrator (Hochbruck &
Ostermann, "Exponential integrators", Acta Numerica 2010, §2.3): the plant is split into its
tangent linear part ``A x + B [u; d]`` (the linear model, currents included) and the
nonlinear remainder g = f − A x − B [u; d]; the linear part is integrated exactly with the
matrix exponentials e^{Ah/2}, e^{Ah} and ∫e^{As}ds B (computed once per run), the remainder by
the four RK4 stages. With every effect off g = 0 and the scheme *is* the exact ZOH
discretisation, whatever h; with effects on its error is O(h⁴) in the remainder only, so the
fast but linear modes (winding currents, stiff springs) set no step bound.

The step is chosen from the remainder's fastest rate ρ (curve-segment spring modes, the
backlash spring mode at its stability bound, tanh friction slope, cogging stiffness, the
back-EMF a current limit removes): h ≤ ``accuracy``/ρ (:func:`choose_substeps`). After the
run the step is checked: when the cogging frequency the motor speeds reached is not
resolved (h·ω_cog > 1), or one stick-slip friction impulse exceeds 1 % of the peak motor
speed (breakaway timed coarsely), a ``"step_check"`` event says so and what would resolve
it. The step is fixed within a run: no variable-step solver is restarted at the samples.

Stiff contacts and switching effects are kept out of the smooth part: the backlash is a
smoothed dead zone (no impact events), Coulomb friction an implicit impulse (stick-slip,
see :mod:`compliantctl.verify.nonlinear_plant`), the current limit with winding inductance a
projection of the current state onto [−i_peak, i_peak] after every step. Commands are held
over the sample (ZOH); a load torque is held over each substep at its mean (16-point
midpoint rule), so a short impact keeps its impulse whatever the step.

The remainder is built from the nonlinear elements themselves (each spring's and drive's
torque minus its linear-model value, :func:`~compliantctl.verify.dynamics.actuator_split`): the
linear springs and dampers cancel by construction, not numerically. Terms that only need the
step's mean (the averaged cogging torque; the legs' configuration-dependent rigid-body terms)
are taken once per step at its mid-point prediction e^{Ah/2}x + Φ(h/2)c.

Speed (:mod:`compliantctl.verify.engine`): the whole run (sensors, controller, m integration
steps, logging) is one call into generated C (gcc, cached on disk by structure); plant values,
the step and the exponentials are inputs of that code, so parameter sweeps reuse it. Without
a C compiler CasADi's virtual machine evaluates the same arithmetic. A ``control.StateSpace``
plant runs linear (:mod:`compliantctl.verify.linear_loop`).
"""

from __future__ import annotations

import hashlib
import math
import time as _time
from typing import Any

import numpy as np

from ..errors import ScenarioError, SignalNameError
from ..plants.changes import apply_changes
from ..plants.model import CompliantModel
from .engine import _LOAD_POINTS, build_program
from .nonlinear_plant import NonlinearPlant, nonlinear_plant
from .scenario import NonlinearOptions, Scenario
from .sensors import draw_noise, sensor_model
from .trajectory import Event, Trajectory

__all__ = ["simulate", "choose_substeps", "BACKENDS", "DEFAULT_ACCURACY"]

BACKENDS = ("auto", "compiled", "casadi")
#: ρ h bound of the default step: RK4's local error (ρh)⁵/120 ≈ 1e-7 per step on the fastest mode.
DEFAULT_ACCURACY = 0.1
#: A stick-slip impulse larger than this share of the peak motor speed is reported.
_FRICTION_QUANTUM_SHARE = 0.01


# ---------------------------------------------------------------------- step choice
def choose_substeps(model: CompliantModel, options: NonlinearOptions, sample_time: float, *,
                    accuracy: float = DEFAULT_ACCURACY) -> int:
    """Number m of integration steps per sample so that ρ h ≤ ``accuracy`` (h = T_s/m).

    ρ is the largest rate of the nonlinear remainder
    (:meth:`~compliantctl.verify.nonlinear_plant.NonlinearPlant.remainder_rate`); the linear
    part is integrated exactly and sets no bound. Friction: ``tanh`` with the automatic
    friction velocity derives v_s from h (h F_c/(J_m v_s) = 1/2), a given v_s adds its rate
    F_c/(J_m v_s); ``stick_slip`` with a given ``friction_velocity`` v keeps the velocity
    quantum of one friction impulse h F_c/J_m ≤ v (breakaway and stops timed to that
    resolution; the error of the default, unbounded step is reported by the benchmark).
    """
    plant = nonlinear_plant(model, options, step=sample_time)
    rho = plant.remainder_rate(friction=options.friction_velocity > 0)  # tanh model only
    m = max(1, int(math.ceil(sample_time * rho / accuracy - 1e-9)))
    if options.friction and options.friction_model == "stick_slip" and options.friction_velocity > 0:
        # the stick-slip impulse changes a velocity by at most h F_c / J_m per step: keep that
        # quantum below the requested friction velocity (it sets how well breakaway is timed)
        for d in plant.drives:
            if d.coulomb_torque > 0:
                quantum = sample_time * d.coulomb_torque * plant.inertia_inv[d.coordinate, d.coordinate]
                m = max(m, int(math.ceil(quantum / options.friction_velocity - 1e-9)))
    return m


# ---------------------------------------------------------------------- run
def _initial_state(plant: NonlinearPlant, scenario: Scenario) -> np.ndarray:
    x0 = np.zeros(len(plant.state_names))
    for name, value in scenario.initial_offsets.items():
        if name not in plant.state_names:
            raise ScenarioError(f"scenario {scenario.name!r}: initial offset of {name!r}, which is not a state of "
                                f"plant {plant.model.name!r}; states: {list(plant.state_names)}")
        x0[plant.state_names.index(name)] = value
    return x0


def _apply_changes(model: CompliantModel, scenario: Scenario) -> CompliantModel:
    if not scenario.parameter_changes:
        return model
    try:
        return apply_changes(model, scenario.parameter_changes)
    except ValueError as exc:
        raise ScenarioError(f"scenario {scenario.name!r}: parameter changes "
                            f"{[c.describe() for c in scenario.parameter_changes]} "
                            f"cannot be applied to plant {model.name!r}: {exc}") from None


def _scenario_model(plant: CompliantModel, controller: Any, scenario: Scenario) -> CompliantModel:
    """The plant with the scenario's parameter changes, checked against the controller's commands."""
    model = _apply_changes(plant, scenario)
    if tuple(controller.outputs) != tuple(model.command_names):
        raise SignalNameError(f"controller outputs {list(controller.outputs)} are not the commands of plant "
                              f"{model.name!r} {list(model.command_names)}")
    return model


def _intervals(t: np.ndarray, flag: np.ndarray, ts: float) -> list[tuple[float, float]]:
    on = np.asarray(flag) > 0.5
    if not on.any():
        return []
    edges = np.diff(np.concatenate(([0], on.astype(int), [0])))
    starts, ends = np.nonzero(edges == 1)[0], np.nonzero(edges == -1)[0]
    return [(float(t[s]), float((e - s) * ts)) for s, e in zip(starts, ends)]


def _events(plant: NonlinearPlant, tr: dict, t: np.ndarray, ts: float) -> list[Event]:
    events: list[Event] = []
    for dr in plant.drives:
        for kind, key in (("voltage_saturation", f"sat_voltage_{dr.name}"), ("current_limit", f"sat_current_{dr.name}")):
            if key in tr:
                for start, dur in _intervals(t, tr[key], ts):
                    events.append(Event(start, kind, dr.name, dur, f"{kind.replace('_', ' ')} of drive "
                                                                   f"{dr.name!r} for {dur:.4g} s"))
        if dr.cogging_amplitude != 0:
            speed = np.abs(tr[plant.model.coordinates[dr.coordinate] + "_dot"])
            worst = float(np.max(speed) * abs(dr.cogging_wavenumber) * plant.step) if speed.size else 0.0
            if worst > 1.0:
                k = int(np.argmax(speed))
                how = ("its torque was averaged over each step (cogging_average)" if plant.options.cogging_average
                       else "the sampled cogging torque aliases")
                events.append(Event(float(t[k]), "step_check", dr.name, 0.0,
                                    f"integration step {plant.step:.3g} s does not resolve the cogging of drive "
                                    f"{dr.name!r} at {speed[k]:.3g} rad/s (h*omega_cog = {worst:.2f} > 1): {how}; "
                                    f"substeps={int(math.ceil(worst * round(ts / plant.step)))} would resolve it"))
    for dr in plant.drives:
        if dr.coulomb_torque > 0 and plant.options.friction_model == "stick_slip":
            ci = dr.coordinate
            speed = np.abs(tr[plant.model.coordinates[ci] + "_dot"])
            quantum = plant.step * dr.coulomb_torque * plant.inertia_inv[ci, ci]
            peak = float(np.max(speed)) if speed.size else 0.0
            # measured on the waist: a quantum of 3 % of the peak speed left ~1 % error in the
            # angles over 1 s (vs 128 substeps), 0.8 % left ~0.1 %: flag above 1 %
            if peak > 0 and quantum > _FRICTION_QUANTUM_SHARE * peak:
                events.append(Event(0.0, "step_check", dr.name, 0.0,
                                    f"stick-slip friction of drive {dr.name!r}: one step changes the velocity by "
                                    f"{quantum:.3g} rad/s, more than {_FRICTION_QUANTUM_SHARE:.0%} of the peak speed "
                                    f"{peak:.3g} rad/s, so breakaway and stops are timed coarsely; "
                                    f"friction_velocity={_FRICTION_QUANTUM_SHARE * peak:.2g} bounds the step to "
                                    f"resolve them"))
    return sorted(events, key=lambda e: e.time)


def simulate(plant: Any, controller: Any, scenario: Scenario, *, substeps: int | None = None,
             accuracy: float = DEFAULT_ACCURACY, backend: str = "auto") -> Trajectory:
    """Run ``controller`` around the nonlinear ``plant`` through ``scenario``.

    Parameters
    ----------
    plant : CompliantModel or control.StateSpace
        The linear model; the scenario's parameter changes and nonlinearities are applied to it.
        A continuous ``control.StateSpace`` runs linear (exact ZOH loop, see
        :mod:`compliantctl.verify.linear_loop`): it has no catalog parts to make it nonlinear.
    controller : DiscreteController
        Runs at its ``Ts``; inputs are measurement names (plant outputs) then ``ref_<output>``;
        outputs the plant's commands; ``delay_steps`` applied here.
    scenario : Scenario
        Duration, references, loads, offsets, options, seed.
    substeps : int, optional
        Integration steps per sample (default: :func:`choose_substeps`).
    accuracy : float, optional
        ρ h bound of the default step.
    backend : {"auto", "compiled", "casadi"}
        ``compiled``: C code by gcc (cached); ``casadi``: CasADi's VM; ``auto``: compiled when a
        compiler exists.

    Returns
    -------
    Trajectory
        Samples t_k = k T_s, k = 0..round(duration/T_s).
    """
    if backend not in BACKENDS:
        raise ScenarioError(f"simulate backend: expected one of {BACKENDS}, got {backend!r}")
    import control
    if isinstance(plant, control.StateSpace):  # python-control systems: linear, exact ZOH loop
        from .linear_loop import simulate_statespace
        if not isinstance(scenario, Scenario):
            raise ScenarioError(f"simulate: scenario must be a compliantctl.verify.Scenario, got "
                                f"{type(scenario).__name__}")
        return simulate_statespace(plant, controller, scenario)
    if not isinstance(scenario, Scenario):
        raise ScenarioError(f"simulate: scenario must be a compliantctl.verify.Scenario, got {type(scenario).__name__}"
                            " (convert a file scenario with Scenario.from_definition)")
    if isinstance(plant, CompliantModel) and plant.info.get("builder") == "legs":  # multibody legs
        from .legs_simulation import simulate_legs
        return simulate_legs(plant, controller, scenario, substeps=substeps, accuracy=accuracy, backend=backend)
    wall0 = _time.perf_counter()
    model = _scenario_model(plant, controller, scenario)
    options = scenario.nonlinearities
    ts = float(controller.Ts)
    if substeps:
        m = int(substeps)
    else:
        skey = _fingerprint(model, options, ts, accuracy)
        m = _SUBSTEPS.get(skey) or _SUBSTEPS.setdefault(skey, choose_substeps(model, options, ts, accuracy=accuracy))
    if m < 1:
        raise ScenarioError(f"simulate: substeps must be >= 1, got {substeps!r}")
    tr = _run(model, controller, scenario, m, backend)
    info = dict(tr.info, wall_time=_time.perf_counter() - wall0)
    return Trajectory(**{**{f: getattr(tr, f) for f in tr.__dataclass_fields__}, "info": info})


def _fingerprint(*objs: Any) -> str:
    """Digest of models, controllers, options and arrays (what a prepared run depends on)."""
    digest = hashlib.sha256()

    def feed(o: Any) -> None:
        if isinstance(o, np.ndarray):
            digest.update(str(o.shape).encode())
            digest.update(np.ascontiguousarray(o, dtype=float).tobytes())
        elif isinstance(o, CompliantModel):
            for arr in (o.inertia, o.damping, o.stiffness, o.command_map, o.disturbance_matrix):
                feed(arr)
            for sp in o.springs:  # field by field: numpy's repr of the coefficients is slow
                feed(sp.coefficients)
                digest.update(repr((sp.name, sp.stiffness, sp.damping, sp.linear, sp.curve, sp.backlash,
                                    sp.operating_torque)).encode())
            for sig in o.extra_signals:
                feed(np.asarray(sig.c))
                feed(np.asarray(sig.d))
            digest.update(repr((o.name, o.coordinates, o.command_names, o.disturbance_names, o.electrical,
                                o.drives, o.drive_coordinates)).encode())
        elif hasattr(o, "A") and hasattr(o, "Ts") and hasattr(o, "inputs"):  # a DiscreteController
            for arr in (o.A, o.B, o.C, o.D):
                feed(arr)
            digest.update(repr((o.Ts, o.inputs, o.outputs, o.states, o.delay_steps)).encode())
        else:
            digest.update(repr(o).encode())

    for o in objs:
        feed(o)
    return digest.hexdigest()


#: Prepared runs (nonlinear plant, program, parameter values) by fingerprint; bounded.
_PREPARED: dict[str, tuple[Any, Any, np.ndarray]] = {}
_SUBSTEPS: dict[str, int] = {}


def _run(model: CompliantModel, controller: Any, scenario: Scenario, m: int, backend: str,
         dynamics: Any = None) -> Trajectory:
    wall0 = _time.perf_counter()
    options = scenario.nonlinearities
    ts = float(controller.Ts)
    meas_names = tuple(controller.measurements)
    key = _fingerprint(model, controller, options, m, scenario.sensors, backend, dynamics)
    prepared = _PREPARED.get(key)
    if prepared is None:
        sensors = sensor_model(model, meas_names, scenario.sensors)
        nl = nonlinear_plant(model, options, step=ts / m)
        program, values, linear_rows = build_program(nl, controller, m, meas_names, sensors.quanta, backend, dynamics)
        if len(_PREPARED) > 256:
            _PREPARED.clear()
        _PREPARED[key] = prepared = (nl, program, values, sensors, linear_rows)
    nl, program, values, sensors, linear_rows = prepared
    refs = tuple(controller.references)
    unknown = sorted(set(scenario.references) - set(refs))
    if unknown:
        raise ScenarioError(f"scenario {scenario.name!r}: references {unknown} are not tracked by the controller; "
                            f"it tracks {list(refs)}")
    unknown = sorted(set(scenario.disturbances) - set(model.disturbance_names))
    if unknown:
        raise ScenarioError(f"scenario {scenario.name!r}: disturbances {unknown} are not inputs of plant "
                            f"{model.name!r}; disturbances: {list(model.disturbance_names)}")

    n_samples = scenario.sample_count(ts)
    t = np.arange(n_samples) * ts
    chunk = program.chunk if program.backend == "casadi" else n_samples
    n_pad = -(-n_samples // chunk) * chunk
    tp = np.arange(n_pad) * ts
    r_seq = np.array([scenario.reference(name, tp) for name in refs]).reshape(len(refs), n_pad)
    noise = draw_noise(sensors, n_pad, scenario.noise_seed).T
    nd = len(model.disturbance_names)
    # each substep holds the MEAN load over it (midpoint rule on _LOAD_POINTS points): a pulse edge
    # inside a substep then shifts the applied impulse by at most h/(2 _LOAD_POINTS), not h
    offsets = (np.arange(m)[:, None] + (np.arange(_LOAD_POINTS)[None, :] + 0.5) / _LOAD_POINTS) * (ts / m)
    tsub = (tp[:, None] + offsets.ravel()[None, :]).ravel()
    d_all = np.zeros((nd, n_pad, m))
    for i, name in enumerate(model.disturbance_names):  # only the loads the scenario applies
        if scenario.disturbances.get(name):
            d_all[i] = scenario.disturbance(name, tsub).reshape(n_pad, m, _LOAD_POINTS).mean(axis=2)
    # rows substep-major: [d(t_k); d(t_k + h); ...], each of length nd
    d_seq = np.concatenate([d_all[:, :, j] for j in range(m)], axis=0) if nd else np.zeros((0, n_pad))
    x = _initial_state(nl, scenario)
    xc = np.zeros(len(controller.states))
    up = np.zeros(len(model.command_names))
    if program.backend == "compiled":
        log, done = program.function(x, xc, up, values, r_seq.T, noise.T, d_seq.T)
        log = log.T[:, :done]
    else:
        logs = []
        for c0 in range(0, n_pad, chunk):
            sl = slice(c0, c0 + chunk)
            xs, xcs, ups, log = program.function(x, xc, up, values, r_seq[:, sl], noise[:, sl], d_seq[:, sl])
            x, xc, up = (np.asarray(a)[:, -1] for a in (xs, xcs, ups))
            logs.append(np.asarray(log))
            if not np.all(np.isfinite(x)):
                break
        log = np.concatenate(logs, axis=1)
    if log.shape[1] < n_samples:  # diverged: pad with NaN so the metrics see it
        log = np.concatenate([log, np.full((log.shape[0], n_samples - log.shape[1]), np.nan)], axis=1)
    log = log[:, :n_samples].T
    names = program.log_names
    nx = len(nl.state_names)
    states = log[:, :nx]
    commands = log[:, nx:nx + len(model.command_names)]
    dist = np.zeros((n_samples, nd))
    for i, name in enumerate(model.disturbance_names):
        if scenario.disturbances.get(name):
            dist[:, i] = scenario.disturbance(name, t)
    by_name = {nm: log[:, i] for i, nm in enumerate(names)}
    # frames, COM, ZMP...: linear rows of the model, one product over the run, with the loads
    # the first substep held (as the logged nonlinear signals)
    applied = np.hstack([commands, d_seq[:nd, :n_samples].T])
    # outputs: the logged block (nonlinear signals, measurements, computed commands) as it
    # lies in the log, then the linear rows, then the references: whole blocks, no gathers
    first = nx + len(model.command_names)
    out_names = list(names[first:]) + list(linear_rows.names) + ["ref_" + r for r in refs]
    outputs = np.hstack([log[:, first:], linear_rows.evaluate(states, applied), r_seq[:, :n_samples].T])
    outputs.setflags(write=False)  # handed to the trajectory without another copy
    events = _events(nl, by_name, t, ts)
    info = {"substeps": m, "backend": program.backend, "wall_time": _time.perf_counter() - wall0,
            "electrical": nl.electrical, "scenario": scenario.name, "friction_model": options.friction_model,
            "friction_velocity": {d.name: d.friction_velocity for d in nl.drives
                                  if d.coulomb_torque > 0 and options.friction_model == "tanh"},
            "delay_steps": int(controller.delay_steps),
            # the trim the run starts at: currents and voltages of the holding effort (totals = these + deviations)
            "holding_currents": {d.name: d.holding_current for d in nl.drives},
            "holding_voltages": {d.name: d.holding_current * d.resistance for d in nl.drives
                                 if nl.electrical != "torque"}}
    return Trajectory(time=t, state_names=nl.state_names, states=states,
                      input_names=tuple(model.command_names) + tuple(model.disturbance_names),
                      inputs=np.hstack([commands, dist]), output_names=tuple(out_names), outputs=outputs,
                      events=tuple(events), sample_time=ts, step=ts / m, plant_name=model.name,
                      command_names=tuple(model.command_names), operating_torques=nl.operating_torques(),
                      info=info)
