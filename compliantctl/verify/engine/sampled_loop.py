"""The sampled closed loop's core: step choice, the scenario's model and one prepared run.

Shared by :func:`compliantctl.verify.simulate.simulate` and
:func:`compliantctl.verify.legs.simulation.simulate_legs` (the method is described in
:mod:`compliantctl.verify.simulate`).
"""


from __future__ import annotations

import contextlib
import contextvars
import hashlib
import math
import time as _time
from typing import Any, Iterator

import numpy as np

from ...errors import ScenarioError, SignalNameError
from ...plants.model import CompliantModel
from ..scenarios.against_model import apply_parameter_changes
from ..scenarios.scenario import NonlinearOptions, Scenario
from .compiled_run import LOAD_POINTS, build_program
from .nonlinear_plant import NonlinearPlant, nonlinear_plant
from .sensors import draw_noise, sensor_model
from .trajectory import Event, Trajectory

__all__ = ["choose_substeps", "substeps_and_plant", "model_digest", "scenario_model", "run_sampled", "BACKENDS",
           "DEFAULT_ACCURACY", "plants_of_their_own", "remembers_runs"]

BACKENDS = ("auto", "compiled", "casadi")
#: ρ h bound of the default step: RK4's local error (ρh)⁵/120 ≈ 1e-7 per step on the fastest mode.
DEFAULT_ACCURACY = 0.1
#: A stick-slip impulse larger than this share of the peak motor speed is reported.
_FRICTION_QUANTUM_SHARE = 0.01


# ---------------------------------------------------------------------- step choice
def choose_substeps(model: CompliantModel, options: NonlinearOptions, sample_time: float, *,
                    accuracy: float = DEFAULT_ACCURACY, plant: NonlinearPlant | None = None) -> int:
    """Number m of integration steps per sample so that ρ h ≤ ``accuracy`` (h = T_s/m).

    ρ is the largest rate of the nonlinear remainder
    (:meth:`~compliantctl.verify.engine.nonlinear_plant.NonlinearPlant.remainder_rate`); the linear
    part is integrated exactly and sets no bound. Friction: ``tanh`` with the automatic
    friction velocity derives v_s from h (h F_c/(J_m v_s) = 1/2), a given v_s adds its rate
    F_c/(J_m v_s); ``stick_slip`` with a given ``friction_velocity`` v keeps the velocity
    quantum of one friction impulse h F_c/J_m ≤ v (breakaway and stops timed to that
    resolution; the error of the default, unbounded step is reported by the benchmark).

    Parameters
    ----------
    model : CompliantModel
        The plant with the scenario's changes applied.
    options : NonlinearOptions
        The scenario's nonlinear effects.
    sample_time : float
        The controller's sample time T_s [s].
    accuracy : float
        Bound on ρ h [-].
    plant : NonlinearPlant, optional
        ``nonlinear_plant(model, options, step=sample_time)`` when the caller has it (built here
        otherwise).

    Returns
    -------
    int
        Integration steps m ≥ 1 per sample.
    """
    if plant is None:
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


def scenario_model(plant: CompliantModel, controller: Any, scenario: Scenario) -> CompliantModel:
    """The plant with the scenario's parameter changes, checked against the controller's commands.

    Parameters
    ----------
    plant : CompliantModel
        The linear model.
    controller : DiscreteController
        Its outputs must be the plant's commands, in order.
    scenario : Scenario
        Its ``parameter_changes`` are applied.

    Returns
    -------
    CompliantModel
        A new model (the original is unchanged).

    Raises
    ------
    ScenarioError
        When a change does not apply to the plant.
    SignalNameError
        When the controller's outputs are not the plant's commands.
    """
    model = apply_parameter_changes(plant, scenario.parameter_changes, where=f"scenario {scenario.name!r}")
    if tuple(controller.outputs) != tuple(model.command_names):
        raise SignalNameError(f"controller outputs {list(controller.outputs)} are not the commands of plant "
                              f"{model.name!r} {list(model.command_names)}")
    return model


def _intervals(t: np.ndarray, on: np.ndarray, ts: float) -> list[list[tuple[float, float]]]:
    """(start [s], duration [s]) of each run of True samples, for each row of ``on`` (boolean, shape (k, n))."""
    padded = np.zeros((on.shape[0], on.shape[1] + 2), dtype=np.int8)
    padded[:, 1:-1] = on
    edges = np.diff(padded, axis=1)
    # row by row, in time order: the k-th start pairs with the k-th end (flat indices: a 2-D nonzero costs 6x)
    rows, starts = np.divmod(np.flatnonzero(edges == 1), edges.shape[1])
    ends = np.flatnonzero(edges == -1) % edges.shape[1]
    out: list[list[tuple[float, float]]] = [[] for _ in range(on.shape[0])]
    for row, s, e in zip(rows.tolist(), starts.tolist(), ends.tolist()):
        out[row].append((float(t[s]), float((e - s) * ts)))
    return out


def _signal_columns(blocks: list[np.ndarray]) -> np.ndarray:
    """The blocks (each (N, k_i)) side by side, read-only, each column contiguous (Fortran order).

    A trajectory's signal is a column: stored signal by signal, as the compiled run logs them,
    every signal a metric or an event reads is one contiguous array (the blocks are copied
    signal by signal; those from the log already lie that way).
    """
    rows = np.concatenate([b.T for b in blocks], axis=0)  # (Σ k_i, N), C order
    rows.setflags(write=False)  # the trajectory shares it (no copy)
    return rows.T


def _events(plant: NonlinearPlant, tr: dict, t: np.ndarray, ts: float) -> list[Event]:
    # every limiter flag compared in one array, and the peak speed of each checked drive found
    # once (the cogging and the friction checks both read it): an array operation per kind of
    # check, not per signal; maxima are exact, so the events are those signal by signal
    kinds = (("voltage_saturation", "sat_voltage_"), ("current_limit", "sat_current_"))
    limiters = [f"{prefix}{dr.name}" for dr in plant.drives for _, prefix in kinds if f"{prefix}{dr.name}" in tr]
    on = np.array([tr[key] for key in limiters], dtype=float).reshape(len(limiters), len(t)) > 0.5
    intervals = dict(zip(limiters, _intervals(t, on, ts) if on.any() else [[]] * len(limiters)))
    stick_slip = plant.options.friction_model == "stick_slip"
    checked = [dr.name for dr in plant.drives if dr.cogging_amplitude != 0 or (dr.coulomb_torque > 0 and stick_slip)]
    speeds = np.abs(np.array([tr[plant.model.coordinates[dr.coordinate] + "_dot"] for dr in plant.drives
                              if dr.name in checked], dtype=float).reshape(len(checked), len(t)))
    sampled = speeds.shape[1] > 0
    peaks = dict(zip(checked, np.max(speeds, axis=1).tolist() if sampled else [0.0] * len(checked)))
    fastest = dict(zip(checked, np.argmax(speeds, axis=1).tolist() if sampled else [0] * len(checked)))
    events: list[Event] = []
    for dr in plant.drives:
        for kind, prefix in kinds:
            if f"{prefix}{dr.name}" in intervals:
                for start, dur in intervals[f"{prefix}{dr.name}"]:
                    events.append(Event(start, kind, dr.name, dur, f"{kind.replace('_', ' ')} of drive "
                                                                   f"{dr.name!r} for {dur:.4g} s"))
        if dr.cogging_amplitude != 0:
            worst = float(peaks[dr.name] * abs(dr.cogging_wavenumber) * plant.step)
            if worst > 1.0:
                k = fastest[dr.name]
                how = ("its torque was averaged over each step (cogging_average)" if plant.options.cogging_average
                       else "the sampled cogging torque aliases")
                events.append(Event(float(t[k]), "step_check", dr.name, 0.0,
                                    f"integration step {plant.step:.3g} s does not resolve the cogging of drive "
                                    f"{dr.name!r} at {peaks[dr.name]:.3g} rad/s (h*omega_cog = {worst:.2f} > 1): "
                                    f"{how}; substeps={int(math.ceil(worst * round(ts / plant.step)))} would "
                                    "resolve it"))
    for dr in plant.drives:
        if dr.coulomb_torque > 0 and stick_slip:
            ci = dr.coordinate
            quantum = plant.step * dr.coulomb_torque * plant.inertia_inv[ci, ci]
            peak = peaks[dr.name]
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
#: False inside :func:`plants_of_their_own`: every run has a plant no earlier run had.
_REMEMBER = contextvars.ContextVar("compliantctl_remember_runs", default=True)


@contextlib.contextmanager
def plants_of_their_own() -> Iterator[None]:
    """Runs inside this block each have a plant of their own (a sweep's): nothing is remembered by plant.

    The prepared-run and substep caches are keyed by a digest of the whole plant (≈ 0.5 ms
    per run on the waist); a sweep draws a new plant for every run, so they would never hit.
    Inside the block the digests are not computed and the caches neither read nor filled;
    the run is the same bit for bit (the caches only skip work). The compiled program is
    still reused: it is keyed by the plant's structure, not its values.

    Yields
    ------
    None
    """
    token = _REMEMBER.set(False)
    try:
        yield
    finally:
        _REMEMBER.reset(token)


def remembers_runs() -> bool:
    """False inside :func:`plants_of_their_own` (the caches by plant digest are skipped there).

    Returns
    -------
    bool
        True outside the block: the prepared-run and substep caches are used.
    """
    return _REMEMBER.get()


def substeps_and_plant(model: CompliantModel, options: NonlinearOptions, sample_time: float, *,
                       accuracy: float = DEFAULT_ACCURACY,
                       model_key: str | None = None) -> tuple[int, NonlinearPlant | None]:
    """:func:`choose_substeps`, remembered per (model, options, T_s, accuracy), and the run's nonlinear plant.

    The step is chosen on the plant at h = T_s; the plant the run needs (returned when the
    step was chosen now) differs from it only
    where h enters (:meth:`NonlinearPlant.at_step`), so it is not built a second time.

    Parameters
    ----------
    model : CompliantModel
        The plant with the scenario's changes applied.
    options : NonlinearOptions
        The scenario's nonlinear effects.
    sample_time : float
        The controller's sample time T_s [s].
    accuracy : float, optional
        ρ h bound of the step (dimensionless).
    model_key : str, optional
        :func:`model_digest` of ``model`` when the caller has it (not needed inside
        :func:`plants_of_their_own`).

    Returns
    -------
    m : int
        Integration steps per sample.
    plant : NonlinearPlant or None
        The nonlinear plant at h = T_s/m [s]; None when m was remembered (nothing was built).
    """
    remember = remembers_runs()
    key = _fingerprint(model_key or model_digest(model), options, sample_time, accuracy) if remember else ""
    m = _SUBSTEPS.get(key) if remember else None
    if m is not None:
        return m, None
    plant = nonlinear_plant(model, options, step=sample_time)
    m = choose_substeps(model, options, sample_time, accuracy=accuracy, plant=plant)
    if remember:
        m = _SUBSTEPS.setdefault(key, m)
    return m, plant.at_step(sample_time / m)


def model_digest(model: CompliantModel) -> str:
    """SHA-256 of everything of ``model`` a prepared run depends on (its matrices, springs, drives, names).

    Parameters
    ----------
    model : CompliantModel
        The plant.

    Returns
    -------
    str
        Hex digest; equal models give equal digests.
    """
    return _fingerprint(model)


#: The last few runs' inputs by (references, loads, sample time, substeps, samples): a sweep's runs
#: of one scenario share them (only the plant changes). Oldest first; bounded.
_INPUTS: dict[tuple, tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]] = {}


def run_inputs(scenario: Scenario, refs: tuple[str, ...], disturbance_names: tuple[str, ...], ts: float, m: int,
               n_samples: int, n_pad: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The sample times, references and loads of a run, computed once per scenario, step and length.

    Each substep holds the mean load over it (midpoint rule on :data:`LOAD_POINTS` points), so
    a pulse edge inside a substep shifts the applied impulse by at most h/(2 LOAD_POINTS), not
    h. The arrays depend on the scenario's signals, T_s, m and the sample counts only, not on
    the plant: they are kept for the last few keys (a sweep's runs of one scenario share them)
    and handed out read-only.

    Parameters
    ----------
    scenario : Scenario
        Its references and disturbances (the rest of it is not read).
    refs : tuple of str
        The tracked outputs, in the controller's order.
    disturbance_names : tuple of str
        The plant's disturbance inputs, in its order.
    ts : float
        Controller sample time T_s [s].
    m : int
        Integration steps per sample.
    n_samples : int
        Samples of the run.
    n_pad : int
        Samples the program runs (``n_samples`` rounded up to whole chunks).

    Returns
    -------
    t : ndarray, shape (n_samples,)
        Sample times k T_s [s].
    r_seq : ndarray, shape (len(refs), n_pad)
        References at the (padded) samples, SI; the transpose of a C-ordered array.
    d_seq : ndarray, shape (len(disturbance_names) * m, n_pad)
        Substep-mean loads, rows substep-major ([d(t_k); d(t_k + h); ...]), SI; the transpose
        of a C-ordered array.
    dist : ndarray, shape (n_samples, len(disturbance_names))
        Loads at the samples, SI.
    """
    applied = tuple((name, scenario.disturbances.get(name, ())) for name in disturbance_names)
    key = (tuple((name, scenario.references.get(name, ())) for name in refs), applied, float(ts), int(m),
           int(n_samples), int(n_pad))
    try:
        known = _INPUTS.get(key)
    except TypeError:  # a signal that does not hash (e.g. one holding an array): computed every run
        key, known = None, None
    if known is not None:
        return known
    nd = len(disturbance_names)
    t = np.arange(n_samples) * ts
    tp = np.arange(n_pad) * ts
    r_seq = np.ascontiguousarray(np.array([scenario.reference(name, tp) for name in refs]).reshape(len(refs), n_pad).T).T
    offsets = (np.arange(m)[:, None] + (np.arange(LOAD_POINTS)[None, :] + 0.5) / LOAD_POINTS) * (ts / m)
    tsub = (tp[:, None] + offsets.ravel()[None, :]).ravel()
    d_all = np.zeros((nd, n_pad, m))
    for i, (name, signals) in enumerate(applied):  # only the loads the scenario applies
        if signals:
            d_all[i] = scenario.disturbance(name, tsub).reshape(n_pad, m, LOAD_POINTS).mean(axis=2)
    d_seq = np.concatenate([d_all[:, :, j] for j in range(m)], axis=0) if nd else np.zeros((0, n_pad))
    d_seq = np.ascontiguousarray(d_seq.T).T
    dist = np.zeros((n_samples, nd))
    for i, (name, signals) in enumerate(applied):
        if signals:
            dist[:, i] = scenario.disturbance(name, t)
    known = (t, r_seq, d_seq, dist)
    for a in known:
        a.setflags(write=False)
    if key is not None:
        if len(_INPUTS) >= 8:
            _INPUTS.pop(next(iter(_INPUTS)))
        _INPUTS[key] = known
    return known


def run_sampled(model: CompliantModel, controller: Any, scenario: Scenario, m: int, backend: str,
                dynamics: Any = None, *, plant: NonlinearPlant | None = None,
                model_key: str | None = None, started: float | None = None) -> Trajectory:
    """One sampled closed-loop run with ``m`` fixed integration steps per sample.

    The core of :func:`compliantctl.verify.simulate.simulate` (and of the legs' run): the
    nonlinear plant and the generated program are prepared once per fingerprint and reused.

    Parameters
    ----------
    model : CompliantModel
        The plant with the scenario's changes applied (:func:`scenario_model`).
    controller : DiscreteController
        Runs at its ``Ts`` (s), ``delay_steps`` applied.
    scenario : Scenario
        References, loads, offsets, sensors, options.
    m : int
        Integration steps per sample (h = T_s/m).
    backend : {"auto", "compiled", "casadi"}
        Where the run's arithmetic is evaluated.
    dynamics : callable, optional
        A replacement split of the plant's dynamics (the legs' multibody terms).
    plant : NonlinearPlant, optional
        ``nonlinear_plant(model, scenario.nonlinearities, step=T_s/m)`` when the caller has it
        (:func:`substeps_and_plant`); built here otherwise.
    model_key : str, optional
        :func:`model_digest` of ``model`` when the caller has it (not needed inside
        :func:`plants_of_their_own`).
    started : float, optional
        ``time.perf_counter()`` [s] when the caller's simulation began (its step choice
        included): the wall time is counted from there; default the call of this function.

    Returns
    -------
    Trajectory
        Samples t_k = k T_s; ``info`` holds the substeps, backend and wall time (s).
    """
    wall0 = _time.perf_counter() if started is None else float(started)
    options = scenario.nonlinearities
    ts = float(controller.Ts)
    meas_names = tuple(controller.measurements)
    remember = remembers_runs()
    key = _fingerprint(model_key or model_digest(model), controller, options, m, scenario.sensors, backend,
                       dynamics) if remember else ""
    prepared = _PREPARED.get(key) if remember else None
    if prepared is None:
        sensors = sensor_model(model, meas_names, scenario.sensors)
        nl = plant if plant is not None else nonlinear_plant(model, options, step=ts / m)
        program, values, linear_rows = build_program(nl, controller, m, meas_names, sensors.quanta, backend, dynamics)
        prepared = (nl, program, values, sensors, linear_rows)
        if remember:
            if len(_PREPARED) > 256:
                _PREPARED.clear()
            _PREPARED[key] = prepared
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
    chunk = program.chunk if program.backend == "casadi" else n_samples
    n_pad = -(-n_samples // chunk) * chunk
    nd = len(model.disturbance_names)
    t, r_seq, d_seq, dist = run_inputs(scenario, refs, tuple(model.disturbance_names), ts, m, n_samples, n_pad)
    noise = draw_noise(sensors, n_pad, scenario.noise_seed).T
    x = _initial_state(nl, scenario)
    xc = np.zeros(len(controller.states))
    up = np.zeros(len(model.command_names))
    if program.backend == "compiled":  # (r_seq, d_seq are transposes of C-ordered arrays: no copy)
        log, done = program.function(x, xc, up, values, r_seq.T, noise.T, d_seq.T)
        log = log[:, :done]  # (signals, samples), each signal contiguous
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
    log = log[:, :n_samples].T  # (samples, signals), each signal's column contiguous
    # frozen with the array that owns it: the trajectory then shares its state columns, no copy
    (log if log.base is None else log.base).setflags(write=False)
    names = program.log_names
    nx = len(nl.state_names)
    states = log[:, :nx]
    commands = log[:, nx:nx + len(model.command_names)]
    by_name = {nm: log[:, i] for i, nm in enumerate(names)}
    # frames, COM, ZMP...: linear rows of the model, one product over the run, with the loads
    # the first substep held (as the logged nonlinear signals)
    applied = np.hstack([commands, d_seq[:nd, :n_samples].T])
    # outputs: the logged block (nonlinear signals, measurements, computed commands) as it
    # lies in the log, then the linear rows, then the references: whole blocks, no gathers
    first = nx + len(model.command_names)
    out_names = list(names[first:]) + list(linear_rows.names) + ["ref_" + r for r in refs]
    outputs = _signal_columns([log[:, first:], linear_rows.evaluate(states, applied), r_seq[:, :n_samples].T])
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
    inputs = _signal_columns([commands, dist])
    return Trajectory(time=t, state_names=nl.state_names, states=states,
                      input_names=tuple(model.command_names) + tuple(model.disturbance_names),
                      inputs=inputs, output_names=tuple(out_names), outputs=outputs,
                      events=tuple(events), sample_time=ts, step=ts / m, plant_name=model.name,
                      command_names=tuple(model.command_names), operating_torques=nl.operating_torques(),
                      info=info)
