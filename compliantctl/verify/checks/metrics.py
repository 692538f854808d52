"""Closed-loop metrics of a simulated scenario and the verdict against its spec.

The array-level functions (:func:`step_metrics`, :func:`tracking_metrics`,
:func:`stability_metrics`, ...) take sampled signals and know nothing of files or models; they
are checked against closed forms in the tests. :func:`scenario_metrics` applies them to a
trajectory of :func:`compliantctl.verify.simulate` and the plant it ran on;
:func:`judge` compares the result with a :class:`~compliantctl.verify.scenarios.definition.VerifySpec`.

Definitions (t_s: time of the step, A: its amplitude, r: the reference, y: the output):

- rise time: from the first crossing of y0 + 0.1 A to the first crossing of y0 + 0.9 A;
- settling time: from t_s to the last instant |y − r| > band·|A| (linear interpolation);
- overshoot: max over t ≥ t_s of sign(A)(y − r_final) / |A|, clipped at 0;
- RMS / peak tracking error: of e = y − r over the whole run; final error and residual: mean
  and peak-to-peak of e over the last 10 % of the run (steady-state offset, limit cycle);
- stable: every signal finite, and after the last input event the deviation of every
  plant state from its final mean shrinks, or stays below a floor: 2 % of the run's
  excursion, or (an angle coordinate) ``stable_floor_counts`` quanta of the encoder that
  reads it (see :func:`stability_metrics`, :func:`encoder_floors`); for a trajectory
  reference the last event is its last sample, so a run that goes on past it (the reference
  holding that sample) is judged on that tail, and a run that ends first fails the check as
  not judgeable instead of passing on an empty window;
- transmitted torque: peak |τ| of each gearbox spring over the catalog limit;
- current: peak |i| of each winding over the motor's peak current (both skipped, and listed
  with the reason, where the catalog gives no such limit, like the continuous checks below);
- RMS current: sqrt of the time average of i² over the run (trapezoidal rule) of each winding
  over its continuous current (catalog ``continuous_stall_current``, else ``rated_current``);
- average torque: time average of |τ| over the run of each gearbox spring over the gearbox's
  limit for average torque (or its rated torque, as the spec says). A catalog that gives no
  continuous current or average limit leaves the check out and the verdict lists it as
  skipped, with the reason;
- saturation: total time a command clips at the supply voltage;
- linear deviation: max |y − y_lin| over max |y_lin − y_lin(0)| of the tracked outputs, with
  y_lin the same scenario with every nonlinearity off;
- feet (legs plants): each welded sole's ground wrench against the sole and μ
  (:mod:`~compliantctl.verify.checks.foot_contact`): smallest normal force [N] ≥ 0, smallest
  centre-of-pressure margin [m] ≥ 0, peak tangential/normal force ratio ≤ μ, with every lift,
  rotation about an edge and slip it would have made (time, foot, cause).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields, is_dataclass, replace
from typing import Any, Mapping, Sequence

import numpy as np

from ...synthesis.friction_compensation import FRICTION_REFERENCE_PREFIX
from ..._readonly import field_names
from ..._summary import compact_repr
from ...contact.events import LIFT_OFF, ROTATION, SLIP, SPIN
from ...errors import ScenarioError
from ...legs.model import LegsModel
from ..scenarios.definition import ScenarioDefinition, VerifySpec, error_limit, same_field_value
from ..scenarios.scenario import SensorOptions
from .contact_zmp import BalanceSeries, ZMPMetrics, balance_series, scenario_foot, welded_motion
from .foot_contact import FootContactMetrics, foot_contact_metrics

__all__ = ["StepMetrics", "TrackingMetrics", "StabilityMetrics", "TorqueMetrics", "CurrentMetrics",
           "SaturationMetrics", "LinearDeviation", "RmsCurrentMetrics", "AverageTorqueMetrics", "rms_value",
           "mean_absolute_value", "metric_values", "sample_holds", "ScenarioMetrics", "Check", "Verdict", "step_metrics",
           "tracking_metrics", "stability_metrics", "encoder_floors", "saturation_time", "linear_deviation",
           "gearbox_springs", "scenario_metrics", "judge", "foot_contact_checks", "to_jsonable"]

#: The stability check's thresholds, shared by :func:`stability_metrics` (its defaults) and
#: :func:`judge` (its messages): late/early deviation ratio [-], settled floor as a fraction of
#: the excursion [-], bound on any signal's magnitude [SI].
STABILITY_RATIO = 0.5
STABILITY_FLOOR = 0.02
STABILITY_BOUND = 1e6


# ---------------------------------------------------------------------- result objects
@dataclass(frozen=True)
class StepMetrics:
    """Step-response figures of one output (times in s, overshoot as a fraction of |A|).

    ``nan`` where a figure is not reached within the run (e.g. never rises to 90 %).
    """

    output: str
    step_time: float
    amplitude: float
    rise_time: float
    settling_time: float
    overshoot: float
    final_error: float


@dataclass(frozen=True)
class TrackingMetrics:
    """The tracking error e = y − r (SI unit of the output).

    ``rms_error`` and ``peak_error`` over the run; ``final_error``: mean of e over the final
    window (the last 10 % of the run), a steady-state offset; ``residual``: peak-to-peak of e
    over that window, a limit cycle (nan for an output with a sine reference, whose error
    oscillates by design).
    """

    output: str
    rms_error: float
    peak_error: float
    final_error: float = math.nan
    residual: float = math.nan


@dataclass(frozen=True)
class StabilityMetrics:
    """Boundedness and decay of the plant states after the last input event.

    Attributes
    ----------
    bounded : bool
        Every sample of every signal is finite and below ``bound`` in magnitude.
    decaying : bool
        For every state, the peak deviation from its final mean in the last window is at
        most ``ratio`` times the peak in the first window after the last event, or below
        ``floor`` times the state's excursion over the whole run, or below its absolute
        floor (an angle: a few encoder quanta).
    worst_state : str
        State with the largest late/early deviation ratio.
    worst_ratio : float
        That ratio (< 1 decays).
    unjudged : str
        Why the decay could not be judged ("" when it was), e.g. a trajectory reference that
        moves until the end of the run; ``decaying`` is then False.
    floored : tuple of str
        States whose late/early ratio exceeds ``ratio`` but whose late deviation is within
        their absolute floor: settled at the sensor's resolution, not decaying by the ratio.
    """

    bounded: bool
    decaying: bool
    worst_state: str
    worst_ratio: float
    unjudged: str = ""
    floored: tuple[str, ...] = ()


@dataclass(frozen=True)
class TorqueMetrics:
    """Peak transmitted gearbox torque [N m] of one spring against the catalog limit.

    ``fraction`` is peak / limit, nan when the catalog gives no such limit (``limit`` inf).
    """

    spring: str
    drive: str
    peak: float
    limit: float
    limit_name: str
    fraction: float


@dataclass(frozen=True)
class CurrentMetrics:
    """Peak winding current [A] against the motor's peak current.

    ``fraction`` is peak / limit, nan when no peak current is known (``limit`` inf).
    """

    drive: str
    peak: float
    limit: float
    fraction: float


@dataclass(frozen=True)
class RmsCurrentMetrics:
    """RMS winding current [A] over the run against the drive's continuous current.

    ``limit_name`` is the catalog field of ``limit`` (``"continuous_stall_current"`` or
    ``"rated_current"``), ``""`` with ``limit`` inf when the catalog gives neither.
    """

    drive: str
    rms: float
    limit: float
    limit_name: str
    fraction: float


@dataclass(frozen=True)
class AverageTorqueMetrics:
    """Time average of |τ| [N m] of one gearbox spring over the run against a catalog limit.

    ``limit_name`` is ``"average"`` (limit for average torque) or ``"rated"``; ``limit`` is inf
    when the catalog does not give it.
    """

    spring: str
    drive: str
    average: float
    limit: float
    limit_name: str
    fraction: float


@dataclass(frozen=True)
class SaturationMetrics:
    """Time [s] a limiter of drive ``signal`` is active, and as a fraction of the run.

    ``kind`` is ``"voltage"`` (command clipped at the supply) or ``"current"`` (amplifier
    current limit at the motor's peak current).
    """

    signal: str
    kind: str
    time: float
    fraction: float


@dataclass(frozen=True)
class LinearDeviation:
    """Nonlinear vs linear closed loop on one output: peak difference (SI) and relative."""

    output: str
    peak_difference: float
    relative: float


@dataclass(frozen=True)
class ScenarioMetrics:
    """Every metric of one simulated scenario."""

    scenario: str
    duration: float
    stability: StabilityMetrics
    steps: tuple[StepMetrics, ...] = ()
    tracking: tuple[TrackingMetrics, ...] = ()
    torques: tuple[TorqueMetrics, ...] = ()
    currents: tuple[CurrentMetrics, ...] = ()
    saturation: tuple[SaturationMetrics, ...] = ()
    linear: tuple[LinearDeviation, ...] = ()
    zmp: ZMPMetrics | None = None
    rms_currents: tuple[RmsCurrentMetrics, ...] = ()
    average_torques: tuple[AverageTorqueMetrics, ...] = ()
    foot_contact: FootContactMetrics | None = None
    #: Why the contact checks (ZMP margin, feet) could not be evaluated (an unbounded or diverged run:
    #: no motion to rebuild), else None.
    contact_unjudged: str | None = None
    #: The ZMP check's samples (kept for the report's plots; not a metric: not in metrics.json).
    balance: BalanceSeries | None = field(default=None, repr=False, compare=False, metadata={"report": False})

    def __repr__(self) -> str:
        return compact_repr(self)


@dataclass(frozen=True)
class Check:
    """One pass/fail check: the measured value against the threshold, with the reason."""

    name: str
    passed: bool
    value: float
    threshold: float
    reason: str


@dataclass(frozen=True)
class Verdict:
    """Result of one scenario against its spec.

    ``skipped``: checks the spec asks for that the catalog cannot support (no peak torque or
    current, no continuous current, no average torque limit), each with ``passed`` True, value
    nan and the reason; they do not enter :attr:`passed`.
    """

    scenario: str
    checks: tuple[Check, ...]
    skipped: tuple[Check, ...] = ()

    def __repr__(self) -> str:
        return compact_repr(self, f"Verdict {self.scenario!r}: {'pass' if self.passed else 'FAIL'}, {len(self.checks)} checks, {len(self.failures)} failed, {len(self.skipped)} skipped")

    @property
    def passed(self) -> bool:
        """True when every check passed (also for a verdict without checks)."""
        return all(c.passed for c in self.checks)

    @property
    def failures(self) -> tuple[Check, ...]:
        """The checks that failed, in the order of :attr:`checks`."""
        return tuple(c for c in self.checks if not c.passed)


# ---------------------------------------------------------------------- array-level metrics
def _crossing(t: np.ndarray, y: np.ndarray, level: float, start: int) -> float:
    """First time at or after index ``start`` that ``y`` reaches ``level`` (rising), interpolated."""
    above = np.nonzero(y[start:] >= level)[0]
    if above.size == 0:
        return math.nan
    k = start + int(above[0])
    if k == start or y[k] == y[k - 1]:
        return float(t[k])
    return float(t[k - 1] + (level - y[k - 1]) * (t[k] - t[k - 1]) / (y[k] - y[k - 1]))


def step_metrics(t: np.ndarray, y: np.ndarray, *, step_time: float, amplitude: float, initial: float | None = None,
                 target: float | None = None, band: float = 0.02, output: str = "y") -> StepMetrics:
    """Rise time, settling time and overshoot of a step response.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times [s], increasing.
    y : ndarray, shape (n,)
        Response (any SI unit).
    step_time : float
        Instant of the step [s].
    amplitude : float
        Step size A (same unit as ``y``), non-zero.
    initial : float, optional
        Output before the step (default: ``y`` at the step).
    target : float, optional
        Final reference (default ``initial + amplitude``).
    band : float
        Settling band as a fraction of |A|.
    output : str
        Name for the result.

    Returns
    -------
    StepMetrics
    """
    t, y = np.asarray(t, float), np.asarray(y, float)
    if amplitude == 0:
        raise ScenarioError(f"step on {output!r}: amplitude 0 has no step response; expected a non-zero step")
    k0 = int(np.searchsorted(t, step_time, side="left"))
    y0 = float(y[min(k0, len(y) - 1)]) if initial is None else float(initial)
    r = y0 + amplitude if target is None else float(target)
    s = math.copysign(1.0, amplitude)
    # normalised response: 0 before, 1 at the target, rising for either sign of the step
    z = s * (y - y0) / abs(amplitude)
    rise = _crossing(t, z, 0.9, k0) - _crossing(t, z, 0.1, k0)
    err = np.abs(y - r) / abs(amplitude)
    outside = k0 + np.flatnonzero(err[k0:] > band)  # the samples at or after the step outside the band
    if outside.size == 0:
        settling = 0.0
    elif outside[-1] == len(t) - 1:
        settling = math.nan  # still outside the band at the end of the run
    else:
        k = int(outside[-1])
        # interpolate where the error re-enters the band between samples k and k+1
        frac = (err[k] - band) / (err[k] - err[k + 1]) if err[k] != err[k + 1] else 0.0
        settling = float(t[k] + frac * (t[k + 1] - t[k]) - step_time)
    overshoot = max(0.0, float(np.max(s * (y[k0:] - r))) / abs(amplitude)) if k0 < len(y) else math.nan
    return StepMetrics(output=output, step_time=float(step_time), amplitude=float(amplitude), rise_time=float(rise),
                       settling_time=settling, overshoot=overshoot, final_error=float(y[-1] - r))


def tracking_metrics(y: np.ndarray, r: np.ndarray, *, output: str = "y", final_fraction: float = 0.1,
                     oscillating: bool = False) -> TrackingMetrics:
    """RMS and peak of e = y − r over equally spaced samples; offset and residual at the end.

    Parameters
    ----------
    y, r : ndarray, shape (n,)
        Output and reference (same SI unit), at equally spaced times.
    output : str
        Name for the result.
    final_fraction : float
        Final window as a fraction of the samples [-] (at least one sample).
    oscillating : bool
        The reference oscillates (sine): neither the final error nor the residual is
        computed (both nan).

    Returns
    -------
    TrackingMetrics
        RMS and peak of |e| over all samples; mean and peak-to-peak of e over the final window.
    """
    e = np.asarray(y, float) - np.asarray(r, float)
    return _tracking_of_rows(e.reshape(1, -1), (output,), (oscillating,), final_fraction)[0]


def _tracking_of_rows(errors: np.ndarray, outputs: Sequence[str], oscillating: Sequence[bool],
                      final_fraction: float = 0.1) -> list[TrackingMetrics]:
    """:func:`tracking_metrics` of each row of ``errors`` (e = y − r, shape (k, n)) in one pass.

    Every row is reduced along its own contiguous axis (summed pairwise as a 1-D array is):
    the figures are those of the output-by-output computation bit for bit.
    """
    errors = np.ascontiguousarray(errors, dtype=float)
    if len(errors) == 0:
        return []
    tail = np.ascontiguousarray(errors[:, -max(1, int(round(final_fraction * errors.shape[1]))):])
    rms = np.sqrt(np.mean(errors ** 2, axis=1)).tolist()
    peak = np.max(np.abs(errors), axis=1).tolist()
    final, residual = np.mean(tail, axis=1).tolist(), (np.max(tail, axis=1) - np.min(tail, axis=1)).tolist()  # (ptp)
    return [TrackingMetrics(output=out, rms_error=rms[k], peak_error=peak[k],
                            final_error=math.nan if osc else final[k], residual=math.nan if osc else residual[k])
            for k, (out, osc) in enumerate(zip(outputs, oscillating))]


def stability_metrics(t: np.ndarray, states: Mapping[str, np.ndarray], *, last_event: float = 0.0,
                      ratio: float = STABILITY_RATIO, floor: float = STABILITY_FLOOR, bound: float = STABILITY_BOUND,
                      units: Mapping[str, str] | None = None,
                      absolute_floor: Mapping[str, float] | None = None) -> StabilityMetrics:
    """Bounded and decaying response of the plant states after the last input event.

    The interval after ``last_event`` is split: the first window is its first half, the last
    window its final quarter. A state decays when its peak deviation from the mean of the last
    window is, in the last window, at most ``ratio`` times that in the first window, or at most
    ``floor`` times the largest excursion over the run of the states of its unit (angles
    against angles, velocities against velocities): what is left is below the resolution that
    matters (quantisation, friction creep, a state the scenario hardly moves), or at most its
    ``absolute_floor``: a residual the sensors cannot resolve (:func:`encoder_floors`), which a
    relative floor misses when the scenario hardly moves anything. A growing oscillation fails
    all three once it outgrows the floors.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Times [s].
    states : mapping of name to ndarray, shape (n,)
        Plant states (SI).
    last_event : float
        Time [s] after which the inputs are constant (end of the last step, pulse or sine).
    ratio, floor : float
        Decay ratio and noise floor, see above.
    bound : float
        Magnitude above which a signal counts as unbounded (SI).
    units : mapping, optional
        Unit of each state (groups for the floor); default: each state on its own.
    absolute_floor : mapping, optional
        State name -> deviation [the state's unit] at or below which it counts as settled
        whatever its ratio; states not named (or 0) have none.

    Returns
    -------
    StabilityMetrics
        ``worst_state``/``worst_ratio``: the state above the floors with the largest late/early
        ratio ("" and 0 when every state settled below a floor); ``floored``: the states that
        pass on the absolute floor only.
    """
    names = list(states)
    if not names:
        return StabilityMetrics(bounded=True, decaying=True, worst_state="", worst_ratio=0.0)
    # one row per state (C order: each row contiguous, so its mean sums as a 1-D array's does);
    # maxima and absolute values are exact, so the figures equal the state-by-state ones
    data = np.array([np.asarray(states[name], float) for name in names])
    return _stability_of_rows(np.asarray(t, float), names, data, last_event=last_event, ratio=ratio, floor=floor,
                              bound=bound, units=units, absolute_floor=absolute_floor)


def _stability_of_rows(t: np.ndarray, names: Sequence[str], data: np.ndarray, *, last_event: float, ratio: float,
                       floor: float, bound: float, units: Mapping[str, str] | None,
                       absolute_floor: Mapping[str, float] | None) -> StabilityMetrics:
    """:func:`stability_metrics` of the states ``names`` given as the C-contiguous rows of ``data`` (shape (k, n))."""
    t_end = float(t[-1])
    start = min(last_event, t_end)
    first = (t >= start) & (t <= start + 0.5 * (t_end - start))
    last = t >= t_end - 0.25 * (t_end - start)
    # max |x| = max(max x, −min x) exactly: the row maxima and minima serve the peaks and the excursions
    highest, lowest = np.max(data, axis=1), np.min(data, axis=1)
    peaks = np.maximum(highest, -lowest)  # nan where a state has a nan (max propagates it), inf where an inf
    unbounded = np.flatnonzero(~np.isfinite(peaks) | (peaks > bound))
    if unbounded.size:  # the first state (in the mapping's order) that is not finite or exceeds the bound
        return StabilityMetrics(bounded=False, decaying=False, worst_state=names[int(unbounded[0])],
                                worst_ratio=math.inf)
    # max |x − c| over a window is max(max x − c, c − min x) exactly (rounding is monotone and
    # symmetric): two reductions per window instead of a difference array
    group = [(units or {}).get(name, name) for name in names]
    scale: dict[str, float] = {}  # the largest excursion of each unit's states
    first_values = data[:, 0]
    excursions = np.maximum(highest - first_values, first_values - lowest)  # (_largest_deviations from the row extrema)
    for g, excursion in zip(group, excursions.tolist()):
        scale[g] = max(scale.get(g, excursion), excursion)
    first_rows, last_rows = _window(data, first), _window(data, last)
    centres = np.mean(data[:, last], axis=1)  # (as it was: the boolean index's layout sets the summation order)
    earlies = _largest_deviations(first_rows, centres).tolist()
    lates = _largest_deviations(last_rows, centres).tolist()
    absolute = dict(absolute_floor or {})
    decaying, worst, worst_ratio, floored = True, "", 0.0, []
    for name, g, early, late in zip(names, group, earlies, lates):
        if late <= floor * scale[g]:
            continue  # settled below the resolution that matters
        r = late / early if early > 0 else math.inf
        if r > ratio and late <= absolute.get(name, 0.0):
            floored.append(name)  # settled at the sensor's resolution
            continue
        decaying &= r <= ratio
        if r > worst_ratio or not worst:
            worst, worst_ratio = name, r
    return StabilityMetrics(bounded=True, decaying=decaying, worst_state=worst, worst_ratio=float(worst_ratio),
                            floored=tuple(floored))


def _window(data: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """The columns of ``data`` where ``mask`` holds: a view when they are one run of samples (increasing times)."""
    where = np.flatnonzero(mask)
    if where.size and where[-1] - where[0] + 1 == where.size:
        return data[:, where[0]:where[-1] + 1]
    return data[:, mask]


def _largest_deviations(rows: np.ndarray, centres: np.ndarray) -> np.ndarray:
    """max over each row k of |rows[k] − centres[k]| (finite rows), bit for bit, from the row's maximum and minimum."""
    return np.maximum(np.max(rows, axis=1) - centres, centres - np.min(rows, axis=1))


def _signal_rows(signals: Any, names: Sequence[str], n: int) -> np.ndarray:
    """The signals ``names`` of a run as the C-contiguous rows of one float array, shape (len(names), n).

    A :class:`~compliantctl.verify.engine.trajectory.Trajectory` gathers them block by block
    (:meth:`~compliantctl.verify.engine.trajectory.Trajectory.signal_rows`); other runs signal
    by signal. The values are copied as they are (no arithmetic).
    """
    gather = getattr(signals, "signal_rows", None)
    if gather is not None:
        return gather(names)
    return np.array([np.asarray(signals[name], float) for name in names]).reshape(len(names), n)


#: The last sensor options parsed for the metrics: (the scenario's sensor mapping, its name, the options).
_LAST_SENSORS: list[tuple[Any, str, SensorOptions]] = []


def _sensor_options(scenario: Any) -> SensorOptions:
    """The scenario's sensor options; kept while the scenario's mapping is the same (a sweep's runs)."""
    mapping, name = scenario.sensors, scenario.name
    last = next(iter(_LAST_SENSORS), None)  # one read: another thread may replace the entry
    if last is not None and same_field_value(last[0], mapping) and last[1] == name:
        return last[2]
    options = SensorOptions.from_mapping(mapping, f"scenario {name!r} sensors")
    _LAST_SENSORS[:] = [(mapping, name, options)]
    return options


def encoder_floors(model: Any, sensors: SensorOptions, counts: float | None) -> dict[str, float]:
    """The absolute floor of :func:`stability_metrics` for each angle coordinate of ``model``.

    An angle the encoders cannot resolve is not a motion the controller can remove: with
    quantisation a reading toggles between neighbouring counts while the true angle wanders
    within them, and against stick–slip friction a loop settles into a limit cycle of ±1
    count, the true angle then within 1.5 quanta of its centre.

    Parameters
    ----------
    model : CompliantModel
        Its ``coordinates`` (the angle states), ``drive_coordinates`` and drive ratios.
    sensors : SensorOptions
        The scenario's encoders (:meth:`SensorOptions.encoder_quantum`).
    counts : float or None
        The floor in encoder counts (:attr:`VerifySpec.stable_floor_counts`); None or 0: none.

    Returns
    -------
    dict
        Coordinate name -> ``counts`` × its encoder's quantum [rad] (the motor encoder through
        the ratio for a motor coordinate, the joint encoder for the others); empty without
        ``counts`` or without quantisation.
    """
    if not counts:
        return {}
    motor_ratio = {model.coordinates[c]: model.drives[j].ratio for j, c in enumerate(model.drive_coordinates)}
    units = model.signal_units()
    floors = {name: counts * sensors.encoder_quantum(name, motor_ratio=motor_ratio.get(name))
              for name in model.coordinates if units.get(name) == "rad"}
    return {name: q for name, q in floors.items() if q > 0}


def saturation_time(t: np.ndarray, flag: np.ndarray, *, signal: str = "u", kind: str = "voltage",
                    holds: np.ndarray | None = None) -> SaturationMetrics:
    """Time [s] a limiter is active: ``flag`` is 1 (> 0.5) over the sample intervals it clips.

    Samples are held (zero-order hold); the last one holds for the median sample interval.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times [s], increasing.
    flag : ndarray, shape (n,)
        Limiter flag per sample [-]: active where > 0.5.
    signal : str
        Name of the limited drive, for the result.
    kind : {"voltage", "current"}
        Which limiter the flag belongs to, for the result.
    holds : ndarray, shape (n,), optional
        :func:`sample_holds` of ``t`` when the caller has it (several flags over one run).

    Returns
    -------
    SaturationMetrics
        ``time``: total active time [s]; ``fraction``: that time over the run's span
        (t[-1] − t[0] plus the last sample's hold) [-].
    """
    t = np.asarray(t, float)
    dt = sample_holds(t) if holds is None else holds
    return _saturation_of_rows(t, np.asarray(flag, float).reshape(1, -1), [(signal, kind)], dt)[0]


def _saturation_of_rows(t: np.ndarray, flags: np.ndarray, labels: Sequence[tuple[str, str]],
                        holds: np.ndarray) -> list[SaturationMetrics]:
    """:func:`saturation_time` of each row of ``flags`` (shape (k, n)); ``labels``: (signal, kind) per row.

    A flag that is never active sums nothing (0 s, as the sum of no holds is); an active one
    sums its holds as :func:`saturation_time` does.
    """
    on = flags > 0.5
    active = on.any(axis=1).tolist()
    span = float(t[-1] - t[0] + holds[-1]) or 1.0
    out = []
    for k, (signal, kind) in enumerate(labels):
        total = float(np.sum(holds[on[k]])) if active[k] else 0.0
        out.append(SaturationMetrics(signal=signal, kind=kind, time=total, fraction=total / span))
    return out


def sample_holds(t: np.ndarray) -> np.ndarray:
    """How long each sample holds (zero-order hold) [s]: the next sample's time minus its own.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times [s], increasing.

    Returns
    -------
    ndarray, shape (n,)
        t[k+1] − t[k]; the last sample holds for the median interval (0 for one sample).
    """
    t = np.asarray(t, float)
    if len(t) < 2:
        return np.diff(t, append=t[-1] + 0.0)
    steps = np.diff(t)  # (the last hold as np.diff(t, append=t[-1] + median) forms it, rounding included)
    return np.append(steps, (t[-1] + _median(steps)) - t[-1])


def _median(values: np.ndarray) -> float:
    """``np.median`` of a 1-D array (the middle value, or half the two middle values' sum), at a quarter of its cost.

    The same number: only the sign of a zero median may differ (which zero of several comes
    out of the partition), and t + (−0.0) = t + 0.0.
    """
    if not np.all(np.isfinite(values)):
        return float(np.median(values))
    h = values.size // 2
    if values.size % 2:
        return float(np.partition(values, h)[h])
    part = np.partition(values, (h - 1, h))
    return float((part[h - 1] + part[h]) / 2)


def _time_average(t: np.ndarray, values: np.ndarray) -> float:
    """Time average of ``values`` over [t[0], t[-1]] (trapezoidal rule; the sample itself for one)."""
    t, values = np.asarray(t, float), np.asarray(values, float)
    if len(t) < 2 or t[-1] == t[0]:
        return float(np.mean(values))
    return float(np.sum(0.5 * (values[1:] + values[:-1]) * np.diff(t)) / (t[-1] - t[0]))


def _time_averages(t: np.ndarray, rows: np.ndarray, steps: np.ndarray | None = None) -> list[float]:
    """:func:`_time_average` of each row of ``rows`` (shape (k, n)), bit for bit: one pass over the rows.

    The trapezoids are formed element by element as there; each row is summed on its own
    (a C-contiguous row reduced along its axis is summed pairwise as a 1-D array is).
    ``steps``: ``np.diff(t)`` when the caller has it.
    """
    t = np.asarray(t, float)
    if len(t) < 2 or t[-1] == t[0] or len(rows) == 0:
        return [_time_average(t, r) for r in rows]
    trapezoids = np.ascontiguousarray(0.5 * (rows[:, 1:] + rows[:, :-1]) * (np.diff(t) if steps is None else steps))
    return (np.sum(trapezoids, axis=1) / (t[-1] - t[0])).tolist()


def rms_value(t: np.ndarray, x: np.ndarray) -> float:
    """Root mean square of ``x`` over the run, sqrt((1/T) ∫ x² dt), by the trapezoidal rule.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times [s], increasing.
    x : ndarray, shape (n,)
        Signal (any SI unit, e.g. a winding current [A]).

    Returns
    -------
    float
        The RMS value (unit of ``x``); A/√2 for ``A sin(ωt)`` over whole periods.
    """
    return math.sqrt(_time_average(t, np.asarray(x, float) ** 2))


def mean_absolute_value(t: np.ndarray, x: np.ndarray) -> float:
    """Time average of |x| over the run, (1/T) ∫ |x| dt, by the trapezoidal rule.

    Parameters
    ----------
    t : ndarray, shape (n,)
        Sample times [s], increasing.
    x : ndarray, shape (n,)
        Signal (any SI unit, e.g. a transmitted torque [N m]).

    Returns
    -------
    float
        The mean of |x| (unit of ``x``); 2A/π for ``A sin(ωt)`` over whole periods.
    """
    return _time_average(t, np.abs(np.asarray(x, float)))


def linear_deviation(y: np.ndarray, y_linear: np.ndarray, *, output: str = "y",
                     scale: float | None = None) -> LinearDeviation:
    """max |y − y_lin| and its ratio to ``scale`` (default max |y_lin − y_lin(0)|; inf when 0).

    For an output the scenario hardly moves (held axes of a coupled drive) pass the largest
    linear excursion of the scenario's outputs of the same unit as ``scale``.

    Parameters
    ----------
    y, y_linear : ndarray, shape (n,)
        Output of the nonlinear and of the linear closed loop (same SI unit), same samples.
    output : str
        Name for the result.
    scale : float, optional
        Reference excursion (unit of ``y``); default max |y_lin − y_lin(0)|.

    Returns
    -------
    LinearDeviation
        ``peak_difference`` (unit of ``y``) and ``relative`` = peak / scale [-] (0 when both
        are 0, inf when only the scale is 0).
    """
    y, yl = np.asarray(y, float), np.asarray(y_linear, float)
    peak = float(np.max(np.abs(y - yl)))
    if scale is None:
        scale = float(np.max(np.abs(yl - yl[0])))
    rel = peak / scale if scale > 0 else (0.0 if peak == 0 else math.inf)
    return LinearDeviation(output=output, peak_difference=peak, relative=rel)


def gearbox_springs(model: Any) -> list[tuple[Any, Any]]:
    """(spring, drive) pairs whose torque passes a catalog gearbox.

    For each drive with a gearbox, the first torsional (not linear) spring of the model whose
    coefficient on the drive's motor coordinate is non-zero.

    Parameters
    ----------
    model : CompliantModel
        The plant: its ``drives``, ``drive_coordinates`` and ``springs``.

    Returns
    -------
    list of (Spring, Drive)
        At most one pair per drive, in the order of ``model.drives``; drives without a
        gearbox are left out.
    """
    pairs = []
    for drive, coord in zip(model.drives, model.drive_coordinates):
        if drive.gearbox is None:
            continue
        for sp in model.springs:
            if not sp.linear and sp.coefficients[coord] != 0:
                pairs.append((sp, drive))
                break
    return pairs


# ---------------------------------------------------------------------- from a trajectory
def _last_event(scenario: ScenarioDefinition) -> float:
    """Time after which the scenario's inputs are constant [s] (a sine never ends: its stop or the run's end)."""
    times = [0.0]
    times += [s.time for s in scenario.steps]
    times += [p.start + p.width for p in scenario.pulses]
    times += [min(s.stop, scenario.duration) for s in scenario.sines]
    times += [r.end for r in scenario.ramps]
    if scenario.trajectory is not None and scenario.trajectory_outputs:
        times.append(min(scenario.trajectory.end_time, scenario.duration))
    return max(times)


def divergence_time(signals: Any, model: Any) -> float | None:
    """The first time a legs run's joint angles stop being finite, or None for a run that stays finite.

    The contact checks rebuild the run's multibody motion from its joint angles; a diverged run
    has none to rebuild, so they are reported as not judged (failed) rather than raising.

    Parameters
    ----------
    signals : Trajectory
        The run (``time`` [s] and ``theta_<joint>`` [rad] signals).
    model : LegsModel
        The legs plant the run used (its ``joint_names``).

    Returns
    -------
    float or None
        Time of the first non-finite joint angle [s].
    """
    t = np.asarray(signals.time, dtype=float)
    firsts = [int(np.flatnonzero(~np.isfinite(a))[0])
              for a in (np.asarray(signals[f"theta_{j}"], dtype=float) for j in getattr(model, "joint_names", ())
                        if f"theta_{j}" in signals)
              if not np.all(np.isfinite(a))]
    return float(t[min(firsts)]) if firsts else None


def scenario_metrics(signals: Any, model: Any, scenario: ScenarioDefinition, *, torque_limit: str = "peak",
                     linear: Any = None, tracked: Sequence[str] = (), spring_laws: Sequence[Any] = (),
                     servo: Any = None) -> ScenarioMetrics:
    """Every metric of one run.

    Parameters
    ----------
    signals : Trajectory
        The run (:class:`compliantctl.verify.Trajectory`): ``time`` and ``signals[name]`` for
        the plant states, outputs (``tau_<spring>_total`` with the operating torque,
        ``i_<drive>_total`` with the holding current)
        and limiter flags (``sat_voltage_<drive>``, ``sat_current_<drive>``).
    model : CompliantModel
        The plant the run used (after the scenario's parameter changes): drive limits and springs.
    scenario : ScenarioDefinition
        References, events and the spec's settling band.
    torque_limit : {"peak", "periodic_peak", "average", "rated"}
        Catalog gearbox limit to compare the transmitted torque with.
    linear : Trajectory, optional
        The same scenario with every nonlinearity off, for the linear deviation.
    tracked : sequence of str
        Outputs the controller tracks: their tracking error (reference 0 where the scenario
        gives none, i.e. holding position against an impact) is measured too.
    spring_laws : sequence of SpringLaw
        The nonlinear springs of the plant the run integrated (``NonlinearPlant.springs``): the
        foot-contact check of a double-support legs run evaluates its spring torques on them
        (:func:`~compliantctl.verify.checks.foot_contact.run_joint_torques`); without them the
        springs count as linear.
    servo : tuple (DiscreteController, ndarray, ndarray), optional
        (SI) The run's controller, its measurements' sensitivity to the motor angles and feedthrough, for
        the double-support soles' spin estimate with the motors under it
        (:func:`~compliantctl.verify.checks.foot_contact.foot_contact_metrics`).

    Returns
    -------
    ScenarioMetrics
        Stability of the plant states; step and tracking figures of the referenced and
        tracked outputs; peak gearbox torque [N m] and winding current [A] against their
        limits; limiter times [s]; and, with ``linear``, the deviation from the linear loop.
    """
    t = np.asarray(signals.time, float)
    n = len(t)
    units = model.signal_units()
    floors = encoder_floors(model, _sensor_options(scenario), scenario.spec.stable_floor_counts)
    names = tuple(dict.fromkeys(model.state_names))
    stability = _stability_of_rows(t, names, _signal_rows(signals, names, n), last_event=_last_event(scenario),
                                   ratio=STABILITY_RATIO, floor=STABILITY_FLOOR, bound=STABILITY_BOUND, units=units,
                                   absolute_floor=floors) if names else \
        StabilityMetrics(bounded=True, decaying=True, worst_state="", worst_ratio=0.0)
    played = scenario.trajectory if scenario.trajectory is not None and scenario.trajectory_outputs else None
    if played is not None and stability.bounded and played.end_time >= float(t[-1]):
        # no time after the last input event: the windows would hold one sample and pass vacuously
        stability = replace(stability, decaying=False, worst_ratio=math.nan, unjudged=(
            f"cannot be judged: the trajectory reference moves until the end of the run (its last sample at "
            f"{played.end_time:g} s, the run ends at {float(t[-1]):g} s); run past its end (duration > "
            f"{played.end_time:g} s: the reference holds its last sample and the decay is judged on that tail) "
            "or set stable = false"))
    steps, deviations = [], []
    referenced = tuple(dict.fromkeys(o for o in tuple(scenario.reference_outputs) + tuple(tracked)
                                     if not o.startswith(FRICTION_REFERENCE_PREFIX)))   # (a feedforward's input, no output)
    # the referenced outputs and their tracking errors as rows of one array each, reduced together
    outputs = _signal_rows(signals, referenced, n)
    errors = outputs - np.array([np.asarray(scenario.reference(out, t), float)
                                 for out in referenced]).reshape(len(referenced), n)
    tracking = _tracking_of_rows(errors, referenced, [
        any(sn.output == out for sn in scenario.sines) or out in scenario.trajectory_outputs for out in referenced])
    for out, y in zip(referenced, outputs):
        step, start = scenario.step_of(out), scenario.transition_start(out)
        if step is not None:  # a step, or a ramp measured from its start
            k0 = int(np.searchsorted(t, start, side="left"))
            y0 = float(y[max(k0 - 1, 0)]) if k0 > 0 else float(y[0])
            steps.append(step_metrics(t, y, step_time=start, amplitude=step.amplitude, initial=y0,
                                      target=step.amplitude, band=scenario.spec.settling_band, output=out))
    compared = referenced or tuple(
        model.coordinates[i] for i in range(model.n_coordinates) if i not in model.drive_coordinates)
    if linear is not None:
        excursion = {out: float(np.max(np.abs(linear[out] - linear[out][0]))) for out in compared}
        for out in compared:
            scale = max(excursion[o] for o in compared if units.get(o) == units.get(out))
            deviations.append(linear_deviation(signals[out], linear[out], output=out, scale=scale))
    # the drives' gearbox torques and winding currents, each signal read once into one array
    # (the gearbox carries the operating torque, the winding the holding current: gravity)
    pairs = gearbox_springs(model)
    torque_names = [f"{sp.output_name}_total" if f"{sp.output_name}_total" in signals else sp.output_name
                    for sp, _ in pairs]
    current_names = [f"i_{d.name}_total" if f"i_{d.name}_total" in signals else f"i_{d.name}" for d in model.drives]
    logged = [k for k, name in enumerate(current_names) if name in signals]
    torque_rows = np.abs(_signal_rows(signals, torque_names, n))
    current_rows = _signal_rows(signals, [current_names[k] for k in logged], n)
    torque_peaks = np.max(torque_rows, axis=1).tolist() if pairs else []
    current_peaks = dict(zip(logged, np.max(np.abs(current_rows), axis=1).tolist())) if logged else {}
    torques = []
    for (sp, drive), peak in zip(pairs, torque_peaks):
        limit = float(getattr(drive.gearbox, f"{torque_limit}_torque"))
        torques.append(TorqueMetrics(spring=sp.name, drive=drive.name, peak=peak, limit=limit, limit_name=torque_limit,
                                     fraction=peak / limit if math.isfinite(limit) else math.nan))
    currents = []
    for k, drive in enumerate(model.drives):
        # (a drive whose current is not logged raises its KeyError here, as it did)
        peak = current_peaks[k] if k in current_peaks else float(np.max(np.abs(signals[current_names[k]])))
        limit = float(drive.peak_current)
        currents.append(CurrentMetrics(drive=drive.name, peak=peak, limit=limit,
                                       fraction=peak / limit if math.isfinite(limit) else math.nan))
    holds = sample_holds(t)  # one run: one sample grid for the time averages and every limiter's flag
    rms_currents = []
    for k, mean_square in zip(logged, _time_averages(t, current_rows ** 2, holds[:-1])):
        drive = model.drives[k]
        rms = math.sqrt(mean_square)
        limit, limit_name = drive.continuous_current
        rms_currents.append(RmsCurrentMetrics(drive=drive.name, rms=rms, limit=limit, limit_name=limit_name,
                                              fraction=rms / limit if math.isfinite(limit) else math.nan))
    average_torques = []
    average_limit = scenario.spec.average_torque_limit
    for (sp, drive), average in zip(pairs, _time_averages(t, torque_rows, holds[:-1])):
        limit = float(getattr(drive.gearbox, f"{average_limit}_torque"))
        average_torques.append(AverageTorqueMetrics(spring=sp.name, drive=drive.name, average=average, limit=limit,
                                                    limit_name=average_limit,
                                                    fraction=average / limit if math.isfinite(limit) else math.nan))
    limiters = [(drive.name, kind) for drive in model.drives for kind in ("voltage", "current")
                if f"sat_{kind}_{drive.name}" in signals]
    flags = _signal_rows(signals, [f"sat_{kind}_{name}" for name, kind in limiters], n)
    saturation = _saturation_of_rows(t, flags, limiters, holds) if limiters else []
    spec = scenario.spec
    zmp = feet = balance = unjudged = None
    wants_contact = isinstance(model, LegsModel) and (spec.min_zmp_margin is not None
                                                      or spec.friction_coefficient is not None)
    if wants_contact:  # a diverged run's angles leave the closure: no motion to rebuild (`stable` fails it too)
        diverged = divergence_time(signals, model)
        if diverged is not None:
            unjudged = f"the run diverged (joint angles not finite from t = {diverged:.4f} s)"
        elif not stability.bounded:
            unjudged = f"the run is unbounded ({stability.worst_state})"
        wants_contact = unjudged is None
    if wants_contact:
        motion, foot = welded_motion(signals, model), scenario_foot(scenario)
        if spec.min_zmp_margin is not None:
            balance = balance_series(signals, model, foot=foot, motion=motion)
            zmp = balance.zmp_metrics()
        if spec.friction_coefficient is not None:
            laws = {law.name: law for law in spring_laws}
            feet = foot_contact_metrics(signals, model, mu=spec.friction_coefficient, foot=foot, motion=motion,
                                        spring_laws=laws, servo=servo)
    return ScenarioMetrics(scenario=scenario.name, duration=float(scenario.duration), stability=stability,
                           steps=tuple(steps), tracking=tuple(tracking), torques=tuple(torques),
                           currents=tuple(currents), saturation=tuple(saturation), linear=tuple(deviations),
                           zmp=zmp, rms_currents=tuple(rms_currents),
                           average_torques=tuple(average_torques), foot_contact=feet, balance=balance,
                           contact_unjudged=unjudged)


# ---------------------------------------------------------------------- verdict
def _limit_check(name: str, value: float, threshold: float | None, what: str, unit: str) -> Check | None:
    if threshold is None:
        return None
    if math.isnan(value):
        return Check(name, False, value, threshold, f"{what} not reached within the run (limit {threshold:.4g}{unit})")
    ok = value <= threshold * (1 + 1e-9)  # a limiter holding a signal exactly at its limit passes
    word = "within" if ok else "exceeds"
    return Check(name, ok, value, threshold, f"{what} {value:.4g}{unit} {word} the limit {threshold:.4g}{unit}")


def judge(metrics: ScenarioMetrics, spec: VerifySpec) -> Verdict:
    """Compare the metrics of one run with its spec; one :class:`Check` per threshold and signal.

    A threshold the spec leaves unset (None) gives no check; a figure not reached within the
    run (nan, e.g. never settles) fails its check. A value at its limit passes (relative
    tolerance 1e-9).

    Parameters
    ----------
    metrics : ScenarioMetrics
        Metrics of the run (:func:`scenario_metrics`).
    spec : VerifySpec
        Thresholds: overshoot [-], rise and settling time [s], tracking errors (unit of the
        output), torque and current fractions (peak, RMS, average) [-], saturation time [s],
        linear deviation [-].

    Returns
    -------
    Verdict
        One :class:`Check` per set threshold and signal, each with its reason; a check against
        a catalog limit (peak or average torque, peak or RMS current) whose limit is missing
        (infinite) goes to ``skipped`` instead, with the reason.
    """
    checks: list[Check | None] = []
    st = metrics.stability
    if spec.stable:
        if not st.bounded:
            reason = f"unbounded: {st.worst_state} is not finite or exceeds {STABILITY_BOUND:g} (SI)"
        elif st.unjudged:
            reason = st.unjudged
        elif not st.decaying:
            reason = (f"not decaying: {st.worst_state} deviates {st.worst_ratio:.3g} x as much at the end as "
                      f"right after the last input event (limit {STABILITY_RATIO:g})")
        elif st.worst_state:
            reason = f"bounded and decaying (worst late/early ratio {st.worst_ratio:.3g}, {st.worst_state})"
        else:
            reason = f"bounded and decaying (every state settled within {100 * STABILITY_FLOOR:g} % of its excursion)"
        if st.bounded and not st.unjudged and st.floored:
            reason += (f"; settled within {spec.stable_floor_counts:g} encoder counts, not decaying by the ratio: "
                       f"{', '.join(st.floored)}")
        checks.append(Check("stable", st.bounded and st.decaying, float(st.worst_ratio), STABILITY_RATIO, reason))
    for s in metrics.steps:
        checks.append(_limit_check(f"overshoot[{s.output}]", s.overshoot, spec.max_overshoot,
                                   f"overshoot of {s.output}", ""))
        checks.append(_limit_check(f"rise_time[{s.output}]", s.rise_time, spec.max_rise_time,
                                   f"10-90 % rise time of {s.output}", " s"))
        checks.append(_limit_check(f"settling_time[{s.output}]", s.settling_time, spec.max_settling_time,
                                   f"{spec.settling_band:.0%} settling time of {s.output}", " s"))
    for tr in metrics.tracking:
        out = tr.output
        checks.append(_limit_check(f"rms_error[{out}]", tr.rms_error, error_limit(spec.max_rms_error, out),
                                   f"RMS tracking error of {out}", ""))
        checks.append(_limit_check(f"peak_error[{out}]", tr.peak_error, error_limit(spec.max_peak_error, out),
                                   f"peak tracking error of {out}", ""))
        if not math.isnan(tr.residual):  # outputs without a sine reference
            checks.append(_limit_check(f"final_error[{out}]", abs(tr.final_error),
                                       error_limit(spec.max_final_error, out),
                                       f"steady-state error (mean over the last 10 %) of {out}", ""))
            checks.append(_limit_check(f"residual[{out}]", tr.residual,
                                       error_limit(spec.max_residual_oscillation, out),
                                       f"residual oscillation (peak-to-peak, last 10 %) of {out}", ""))
    # every check against a catalog limit: (name, fraction, limit, threshold, what, why skipped); the
    # two texts are formed only for a check the spec asks for, and only the one it uses
    limited = [(f"torque[{tq.spring}]", tq.fraction, tq.limit, spec.max_torque_fraction,
                lambda tq=tq: f"peak torque {tq.peak:.4g} N*m of {tq.spring} over the gearbox {tq.limit_name} limit "
                              f"{tq.limit:.4g} N*m:",
                lambda tq=tq: f"the catalog gives no {tq.limit_name}_torque for the gearbox of drive {tq.drive} "
                              f"(peak |torque| {tq.peak:.4g} N*m)") for tq in metrics.torques]
    limited += [(f"current[{c.drive}]", c.fraction, c.limit, spec.max_current_fraction,
                 lambda c=c: f"peak current {c.peak:.4g} A of drive {c.drive} over its peak current {c.limit:.4g} A:",
                 lambda c=c: f"no peak current is known for drive {c.drive}: its catalog winding gives no peak_current, "
                             f"or the drive is given by explicit values (peak current {c.peak:.4g} A)")
                for c in metrics.currents]
    continuous = [(f"rms_current[{c.drive}]", c.fraction, c.limit, spec.max_rms_current_fraction,
                   lambda c=c: f"RMS current {c.rms:.4g} A of drive {c.drive} over its continuous current "
                               f"{c.limit:.4g} A ({c.limit_name}):",
                   lambda c=c: f"the catalog gives no continuous current (continuous_stall_current or rated_current) "
                               f"for the winding of drive {c.drive} (RMS current {c.rms:.4g} A)")
                  for c in metrics.rms_currents]
    continuous += [(f"average_torque[{a.spring}]", a.fraction, a.limit, spec.max_average_torque_fraction,
                    lambda a=a: f"average |torque| {a.average:.4g} N*m of {a.spring} over the gearbox {a.limit_name} "
                                f"limit {a.limit:.4g} N*m:",
                    lambda a=a: f"the catalog gives no {a.limit_name}_torque for the gearbox of drive {a.drive} "
                                f"(average |torque| {a.average:.4g} N*m)") for a in metrics.average_torques]
    skipped = []
    for name, fraction, limit, threshold, what, missing in limited + continuous:
        if threshold is None:
            continue
        if math.isfinite(limit):
            checks.append(_limit_check(name, fraction, threshold, what(), ""))
        else:  # the catalog cannot support this check: listed, not judged
            skipped.append(Check(name, True, math.nan, threshold, f"skipped: {missing()}"))
    for s in metrics.saturation:
        what = "supply voltage" if s.kind == "voltage" else "current limit"
        checks.append(_limit_check(f"saturation_{s.kind}[{s.signal}]", s.time, spec.max_saturation_time,
                                   f"time drive {s.signal} spends at its {what}", " s"))
    for d in metrics.linear:
        checks.append(_limit_check(f"linear_deviation[{d.output}]", d.relative, spec.max_linear_deviation,
                                   f"deviation of {d.output} from the linear closed loop (relative)", ""))
    if spec.min_zmp_margin is not None and metrics.zmp is not None:
        z = metrics.zmp
        ok = z.min_margin >= spec.min_zmp_margin
        where = "inside" if z.min_margin >= 0 else "outside"
        checks.append(Check("zmp_margin", ok, z.min_margin, spec.min_zmp_margin,
                            f"multibody ZMP ({z.zmp[0]:.4g}, {z.zmp[1]:.4g}) m at t = {z.time:.3f} s is "
                            f"{abs(z.min_margin):.4g} m {where} the support polygon's edge ("
                            f"{'at least' if ok else 'less than'} the margin {spec.min_zmp_margin:.4g} m)"))
    if spec.friction_coefficient is not None and metrics.foot_contact is not None:
        checks.extend(foot_contact_checks(metrics.foot_contact, max_spin_slip=spec.max_spin_slip))
    if metrics.contact_unjudged is not None:  # a legs run the contact checks could not judge fails them
        for wanted, name in ((spec.min_zmp_margin, "zmp_margin"), (spec.friction_coefficient, "foot_contact")):
            if wanted is not None:
                checks.append(Check(name, False, math.nan, float(wanted),
                                    f"not judged: {metrics.contact_unjudged}; its contact cannot be judged"))
    return Verdict(scenario=metrics.scenario, checks=tuple(c for c in checks if c is not None),
                   skipped=tuple(skipped))


def metric_values(metrics: ScenarioMetrics) -> dict[str, float]:
    """Every number of ``metrics`` by a flat name (a sweep table's metric columns).

    A field holding one result object gives ``<field>.<number>`` (``stability.worst_ratio``,
    ``zmp.min_margin``); a tuple of them one name per item and number,
    ``<field>.<item>.<number>`` where ``<item>`` joins the item's names (output, spring, drive,
    signal and kind) with ``/`` (``steps.theta_La.overshoot``, ``torques.series1/m1.peak``,
    ``saturation.V1/voltage.fraction``). Booleans count as 0/1; strings and coordinates are
    left out.

    Parameters
    ----------
    metrics : ScenarioMetrics
        One run's metrics.

    Returns
    -------
    dict of str to float
        Name → value in the metric's SI unit (or [-]), in field order; nan where a figure was
        not reached.
    """
    out: dict[str, float] = {}

    def numbers(prefix: str, obj: Any) -> None:
        for name in field_names(type(obj)):
            v = getattr(obj, name)
            if isinstance(v, _NUMBERS):
                out[f"{prefix}.{name}"] = float(v)

    for name in field_names(type(metrics)):
        value = getattr(metrics, name)
        if is_dataclass(value) and not isinstance(value, type):
            numbers(name, value)
        elif isinstance(value, tuple):
            for item in value:
                label = "/".join(str(getattr(item, g)) for g in field_names(type(item))
                                 if g != "limit_name" and isinstance(getattr(item, g), str))
                numbers(f"{name}.{label}", item)
    return out


_NUMBERS = (bool, np.bool_, int, float, np.integer, np.floating)


def _listed(events: Sequence[Any], limit: int = 3) -> str:
    shown = "; ".join(str(e) for e in events[:limit])
    return shown + (f"; and {len(events) - limit} more" if len(events) > limit else "")


def foot_contact_checks(feet: FootContactMetrics, *, max_spin_slip: float = 0.0) -> tuple[Check, ...]:
    """Four checks per welded sole: no lift, no rotation about an edge, no slip, no spin.

    Parameters
    ----------
    feet : FootContactMetrics
        The run's soles (:func:`~compliantctl.verify.checks.foot_contact.foot_contact_metrics`).
    max_spin_slip : float, optional
        How far [m] a sole's rim may slide over the run turning about its normal in double
        support, estimated from its spins (:attr:`FootContact.spin_slip`); within it ``foot_spin``
        passes and lists its spins as accepted. Default 0: every spin fails.

    Returns
    -------
    tuple of Check
        Per foot ``foot_lift[<foot>]`` (value: smallest normal force [N], threshold 0),
        ``foot_rotation[<foot>]`` (smallest centre-of-pressure margin inside the sole [m],
        threshold 0), ``foot_slip[<foot>]`` (peak tangential/normal ratio [-], threshold μ) and
        ``foot_spin[<foot>]`` (smallest margin of the yaw moment inside what friction over the sole
        holds [N m], threshold 0: :mod:`compliantctl.contact.wrench_cone`); each fails when the sole
        would have come loose that way, its reason listing the events (time, foot, cause and amount).
    """
    mu = feet.friction_coefficient
    checks = []
    for f in feet.feet:
        kinds = {kind: [e for e in f.events if e.kind == kind] for kind in (LIFT_OFF, ROTATION, SLIP, SPIN)}
        lifts, rotations, slips, spins = kinds[LIFT_OFF], kinds[ROTATION], kinds[SLIP], kinds[SPIN]
        checks.append(Check(
            f"foot_lift[{f.foot}]", not lifts, f.min_normal_force, 0.0,
            (f"{f.foot} would lift: {_listed(lifts)} (smallest normal force {f.min_normal_force:.4g} N at "
             f"t = {f.min_normal_force_time:.4f} s)") if lifts else
            f"{f.foot} stays pressed on the ground (smallest normal force {f.min_normal_force:.4g} N at "
            f"t = {f.min_normal_force_time:.4f} s)"))
        cop = (f"smallest centre-of-pressure margin {f.min_cop_margin * 1000:.3g} mm at t = "
               f"{f.min_cop_margin_time:.4f} s" if math.isfinite(f.min_cop_margin) else "never pressed")
        checks.append(Check(
            f"foot_rotation[{f.foot}]", not rotations, f.min_cop_margin, 0.0,
            f"{f.foot} would rotate: {_listed(rotations)} ({cop})" if rotations else
            f"the centre of pressure stays inside {f.foot} ({cop})"))
        ratio = (f"peak tangential/normal force {f.peak_friction_ratio:.3g} at t = {f.peak_friction_ratio_time:.4f} s"
                 if math.isfinite(f.peak_friction_ratio) else "never pressed")
        checks.append(Check(
            f"foot_slip[{f.foot}]", not slips, f.peak_friction_ratio, mu,
            f"{f.foot} would slide: {_listed(slips)} ({ratio}, mu = {mu:g})" if slips else
            f"{f.foot} sticks ({ratio} within mu = {mu:g})"))
        yaw = (f"smallest yaw margin {f.min_yaw_margin:.3g} N m at t = {f.min_yaw_margin_time:.4f} s"
               if math.isfinite(f.min_yaw_margin) else "never pressed")
        slip = f.spin_slip
        turned = "" if slip is None or not slip.slipping else (
            f"; the turn that would relieve them slides its rim {slip.rim_path * 1e6:.3g} um over the run "
            f"(largest turn {slip.max_angle * 1e6:.3g} urad), max_spin_slip {(max_spin_slip or 0.0) * 1e6:.3g} um")
        accepted = bool(spins) and slip is not None and (max_spin_slip or 0.0) > 0 and slip.rim_path <= max_spin_slip
        checks.append(Check(
            f"foot_spin[{f.foot}]", not spins or accepted, f.min_yaw_margin, 0.0,
            (f"{f.foot} turns about its normal by micro-slips the spec accepts: {len(spins)} spin(s), "
             f"{_listed(spins)} ({yaw}, mu = {mu:g}{turned})") if accepted else
            f"{f.foot} would turn about its normal: {_listed(spins)} ({yaw}, mu = {mu:g}{turned})" if spins else
            f"friction over {f.foot} holds its yaw moment ({yaw}, mu = {mu:g})"))
    return tuple(checks)


def to_jsonable(obj: Any) -> Any:
    """Result objects as plain JSON values (dataclasses to dicts, nan/inf to strings).

    Parameters
    ----------
    obj : object
        A dataclass instance, list, tuple, mapping, or scalar (numpy scalars included); other
        values are returned unchanged.

    Returns
    -------
    object
        Dicts (a :class:`Verdict` gains its ``passed``; fields marked ``metadata={"report": False}``,
        like :attr:`ScenarioMetrics.balance`, are left out), lists, bool, int, float or str;
        non-finite floats become ``"nan"``, ``"inf"``, ``"-inf"``.
    """
    if is_dataclass(obj) and not isinstance(obj, type):
        out = {f.name: to_jsonable(getattr(obj, f.name)) for f in fields(obj) if f.metadata.get("report", True)}
        if isinstance(obj, Verdict):
            out["passed"] = obj.passed
        return out
    if isinstance(obj, (list, tuple)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, Mapping):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (bool, np.bool_)):
        return bool(obj)
    if isinstance(obj, (int, np.integer)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        x = float(obj)
        return x if math.isfinite(x) else str(x)
    return obj
