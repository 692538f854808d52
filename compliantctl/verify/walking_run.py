"""Verified walking: a pattern walked by the gain file's joint servo on the hybrid simulator, and judged.

A scenario with ``hybrid.simulator = "hybrid"`` (:class:`~compliantctl.verify.scenarios.scenario.HybridOptions`)
names a walking pattern file as its trajectory. The verification step generates the pattern
(``ScenarioDefinition.walking_pattern``); this module runs it:

1. **the plant** — the gain file's legs plant with the scenario's parameter changes, on the
   hybrid simulator (:func:`compliantctl.hybrid.simulate_hybrid`): single support with the stance
   sole welded, touchdowns located inside the step with the impact map, double support as a
   closed chain, lift-off and exchange of support; every holding sole's ground wrench solved at
   every step and judged (normal force, centre of pressure, friction cone μ = the spec's
   ``friction_coefficient``);
2. **the drives** — the spring with the gearbox's stiffness curve, back-EMF and viscous friction
   (``LegsDynamics``), plus the engine's voltage saturation, current limit and motor Coulomb
   friction (:mod:`compliantctl.verify.hybrid_drives`; what is left out is listed in the report);
3. **the controller** — the gain file's :class:`~compliantctl.synthesis.DiscreteController`
   sampled at its T_s with a zero-order hold and its computation delay
   (:class:`JointServo`, the hybrid simulator's sampled-controller protocol), its measurements
   made by the scenario's sensor model (quantisation and noise,
   :mod:`compliantctl.verify.engine.sensors`), run on the **errors from the pattern**: each
   measurement minus the pattern's value at the sample, references zero. The drives get the
   pattern's motor feed-forward on top, V_ff = (τ_s^ref + (B_mm + N² K_t K_b / R_m) θm'^ref +
   J_m θm''^ref) / (N K_t / R_m) (the motor's equation solved for the pattern's motor motion
   and spring torques), so that for the servo's linear per-joint model the error dynamics are
   the model itself, driven by what the model leaves out (the multibody's loads). References
   and feed-forward are cubic splines through the pattern's samples. In double support the
   references' torques (and so the motor angles) are by default re-split so that each sole's
   wrench is admissible (:func:`compliantctl.hybrid.support_split.admissible_split`, with the
   share ``split_friction`` of μ; the pattern's own least-‖τ‖ split ignores the soles:
   ``double_support_split = "pattern"``), and
   the motor angles are taken through each drive's spring law behind its gearbox backlash
   (:func:`compliantctl.hybrid.pattern_drive.with_drive_gaps`; ``backlash_compensation``). The
   servo is linear between its quantised measurements (:meth:`JointServo.linear_servo`), so on the
   compiled path its updates run inside the generated C chunks with the drive effects
   (:mod:`compliantctl.hybrid.compiled_servo`; the same walk as the Python path). With
   ``touchdown_adaptation`` the split of the load between the soles follows the pattern's phase
   across each touchdown the simulator reports (:mod:`compliantctl.verify.touchdown_timing`);
4. **the checks** (:func:`judge_walk`): no fall; no contact event of a holding sole other than
   a planned lift-off (no unplanned lift, rotation about an edge, slip or spin; in double support,
   where the closed chain's internal wrench is what overloads a sole, a spin, slip or rotation is
   listed as an accepted micro-motion when its sole's estimated motion over the walk stays within
   the spec — the turn's slide at the rim within ``max_spin_slip``, the slide within
   ``max_sole_slip``, the tilt's lift of the rim within ``max_sole_lift``:
   :mod:`compliantctl.verify.walk_sole_relief`); the multibody ZMP
   (from the simulated soles' wrenches) at least ``min_zmp_margin`` inside the support polygon
   of the holding soles; RMS and peak joint-angle errors from the pattern per joint; the peak
   gearbox torque after each touchdown against the catalog peak
   (``max_touchdown_torque_fraction``) and over the whole walk (``max_torque_fraction``); the
   peak winding current (``max_current_fraction``); the time at the supply voltage
   (``max_saturation_time``).
"""

from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass
from typing import Any

import numpy as np
from scipy.interpolate import CubicSpline

from ..errors import ParameterError, ScenarioError
from ..hybrid.compiled_servo import LinearServo
from ..hybrid.pattern_drive import with_drive_gaps
from ..contact import YawSlip
from ..contact.events import ROTATION, SLIP, SPIN
from ..hybrid.support_split import SolePlan, split_with_sole_plan
from ..legs.actuators import transmission_matrix
from ..hybrid import HybridRun, HybridSettings, pattern_state, planned_lift_offs, simulate_hybrid
from ..legs.model import LegsModel
from ..walking.multibody import zmp_of_wrench
from ..walking.reference import inside_polygon, support_polygon
from .checks.contact_zmp import ZMPMetrics, scenario_foot
from .checks.metrics import Check, Verdict
from .engine.sensors import draw_noise, quantize, sensor_model
from .engine.trajectory import Event
from .hybrid_drives import DriveEffects, drive_effects
from .scenarios.against_model import apply_parameter_changes
from .scenarios.definition import ScenarioDefinition, error_limit
from .scenarios.scenario import HybridOptions, NonlinearOptions, SensorOptions, sample_count
from .touchdown_timing import PhaseClock
from ..legs.servo_stiffness import motor_sensitivity
from .walk_sole_relief import ClosureStiffnessAlong, SoleRelief, closure_stiffness_along, walk_sole_reliefs

__all__ = ["JointServo", "WalkingTrajectory", "WalkingMetrics", "TouchdownLoad", "run_walking", "walking_metrics",
           "judge_walk", "is_walking", "planned_transition", "planned_touchdowns", "TRANSITION_LOAD", "WRENCH_FADE"]


def _moved(wrench: np.ndarray, offset: np.ndarray) -> np.ndarray:
    """A wrench [f; m] about a point A, taken about B with ``offset`` = A − B [m] (axes parallel): [f; m + offset × f]."""
    return np.concatenate([wrench[:3], wrench[3:] + np.cross(offset, wrench[:3])])


def _on_sole(change: np.ndarray, sole: int, offset: np.ndarray) -> np.ndarray:
    """A change of the left sole's wrench as the change of sole ``sole``'s (0 right, 1 left) with the total fixed.

    The right sole's about its origin, ``offset`` = its origin − the left's [m]: [−Δf; −Δm + offset × Δf].
    """
    return np.array(change, dtype=float) if sole == 1 else -_moved(change, -offset)


def _from_sole(change: np.ndarray, sole: int, offset: np.ndarray) -> np.ndarray:
    """The inverse of :func:`_on_sole`: [−Δf_r; −Δm_r − offset × Δf_r] for the right sole."""
    return np.array(change, dtype=float) if sole == 1 else -_moved(change, offset)


#: The double-support wrench loop fades out while a sole's planned share of the normal force is below this
#: fraction (it leaks to zero towards each planned lift-off and grows from zero after each touchdown) [-].
WRENCH_FADE = 0.2


def is_walking(definition: Any) -> bool:
    """Whether a scenario runs on the hybrid simulator (``hybrid.simulator = "hybrid"``).

    Parameters
    ----------
    definition : ScenarioDefinition

    Returns
    -------
    bool
    """
    return dict(getattr(definition, "hybrid", {}) or {}).get("simulator") == "hybrid"


# ---------------------------------------------------------------------- the sampled servo
class JointServo:
    """The gain file's controller on the walk: sampled, delayed, measured, on errors from the pattern.

    Follows :class:`compliantctl.hybrid.SampledController`: :meth:`update` at each sample t_k
    gets x(t_k) and returns the commands held over [t_k, t_{k+1}).

    Parameters
    ----------
    controller : DiscreteController
        Its measurements are legs outputs ``theta_<joint>`` or ``theta_m_<joint>``; its
        references (any) are given zero (the servo runs on errors from the pattern).
    model : LegsModel
        The nominal plant the controller was designed on (its operating point, drives and
        electrical model: what the robot's controller knows; the feed-forward uses it).
    pattern : PatternTrajectory
        The walk (joint and motor angles, gearbox torques).
    sensors : SensorOptions
        Quantisation and noise of the measurements.
    seed : int
        The noise seed.
    samples : int
        How many samples the run takes (noise is drawn for them once).
    sole_plan : SolePlan, optional
        The left sole's planned wrench and the joint torques that trade it
        (:func:`~compliantctl.hybrid.support_split.split_with_sole_plan`): the double-support
        wrench loop's reference (with ``wrench_bandwidth`` > 0).
    wrench_bandwidth : float, optional
        The wrench loop's crossover [Hz] (0, the default: no loop).
    wrench_period : float, optional
        Its period [s], a whole number of sample times (default 10 ms).
    light_sole_bandwidth : float, optional
        The light-sole loop's crossover f_u [Hz] (class Notes; 0, the default: the loop fades out there;
        a part of the wrench loop: nothing without ``wrench_bandwidth``).
    light_sole_period : float, optional
        Its period T_u [s]: a whole number of sample times that divides ``wrench_period`` (default 8 ms).
    wrench_release : float, optional
        The time over which the light-sole loop's correction is ramped out after a lift-off [s]
        (default 32 ms).
    phase : PhaseClock, optional
        Touchdown-time adaptation (:mod:`compliantctl.verify.touchdown_timing`; class Notes): the
        left sole's planned wrench (the split between the soles) read at the pattern's phase τ(t),
        re-timed at each touchdown the simulator's contact switch reports
        (:meth:`observe_touchdown`); it needs ``sole_plan``. Default none: the clock, τ = t.

    Attributes
    ----------
    sample_time : float
        T_s [s].
    wrench_sample_time : float or None
        The wrench loop's period [s] (None: no loop); the hybrid simulator then calls
        :meth:`observe_wrenches` at its multiples.

    Notes
    -----
    **The double-support wrench loop.** Position servos on stiff gears cannot hold the closed
    chain's internal wrench: 1 N m of squeeze is 0.12 mrad of a harmonic drive's deflection, and
    the sole's twist about the vertical, which no joint of the cCub legs turns, is traded against
    torques the pattern's references fix only to the encoders' resolution. With a wrench loop, at
    each multiple t_w of ``wrench_period`` in double support the left sole's measured wrench
    λ_l (its ankle's force/torque sensor: the simulated sole wrench) is compared with the plan,
    and an integrator of gain g = 2π f_w T_w (f_w = ``wrench_bandwidth``) moves the wrench
    the servo asks for::

        c ← β (c + g (λ_l^ref − λ_l)),   Δτ = T(t_w) c,   Δτ_s = R⁻ᵀ Δτ
        λ_l^ref = λ_l^plan + α (W − W^plan)

    (W the two soles' measured wrench taken about the left sole's origin, W^plan the plan's, α the
    left sole's planned share of the normal force: the left sole takes its share of what the total
    differs by — a heavier robot, the motion's errors — so the loop moves only the internal wrench;
    β fades the loop out while either sole's planned share is under :data:`WRENCH_FADE`: a
    correction still acting at a lift-off would kick the lifting leg), with T the torque map of :class:`~compliantctl.hybrid.support_split.SolePlan` (Δτ trades the soles'
    wrenches and leaves the motion alone). The servo gets Δτ_s as feed-forward (ΔV = Δτ_s /
    (N K_t / R_m)) and the motor angles' references move by each drive's deflection under it,
    Δθm = Δτ_s / k(τ_s^ref) (the tangent law also behind a backlash: through the gap's steep
    inverse the loop's corrections crossed it and the walk lost ZMP margin, docs/hybrid.md), so
    that its own loop does not fight the change; both ramp linearly
    from their value at t_w to the new one at t_w + T_w (the servo's signals stay known over
    the period: the compiled chunks run up to t_w). In single support c is zero (the same ramp
    takes the correction out after a lift-off). The loop is static to first order (Δτ moves λ_l
    by c through the stiff chain), so it converges as (1 − g)^k: crossover f_w.

    **The light-sole loop** (``light_sole_bandwidth`` > 0). While the lighter sole's planned share
    of the normal force is under :data:`WRENCH_FADE` in double support — the sole unloading towards
    its lift-off, or loading after its touchdown — the loop runs at every ``light_sole_period``
    (the simulator's ``wrench_sample_time`` is then that period, and :meth:`next_wrench_instant`
    asks for it only there and at the ordinary steps, every ``wrench_period`` /
    ``light_sole_period``-th multiple) and is not faded on that sole's tangential force and
    moments: in the sole's own axes (the right sole's Δλ_r = [−Δf; −Δm + d × Δf] of the left's
    Δλ_l, d the right origin minus the left's, the total fixed)
    c_s ← c_s + g_u (λ_s^ref − λ_s) on f_x, f_y, m_x, m_y, m_z, with g_u = 2π f_u T_u, and
    c_s,z ← β c_s,z (the normal force's correction leaks as the ordinary loop's). The reference tends
    to the plan, whose light sole's wrench goes to zero at its lift-off and starts from zero at its
    touchdown; after the lift-off the correction is ramped out over ``wrench_release`` instead of
    one period. A sole carrying a few newtons holds a few newtons of squeeze at most, and the
    stiff chain's squeeze changes within tens of milliseconds there (docs/hybrid.md, "The light
    sole"), which the ordinary loop's 2.5 Hz every 32 ms does not follow.

    **Touchdown-time adaptation** (``phase``). The joint motion, the spring torques and the motor
    angles stay the clock's (re-timing the motion jumps or races the whole body: measured,
    docs/hybrid.md); what follows the pattern's phase τ is the split of the load between the soles:
    the servo adds Δτ = T(t) (λ_l^plan(τ) − λ_l^plan(t)), taken to the springs and the references
    as the wrench loop's corrections are (Δτ_s = R⁻ᵀ Δτ, Δθm = Δτ_s / k, ΔV = Δτ_s / (N K_t/R_m)),
    and the wrench loop's reference and fade read the plan's left wrench and shares at τ. Where
    τ = t nothing changes.
    """

    def __init__(self, controller: Any, model: LegsModel, pattern: Any, sensors: SensorOptions, seed: int,
                 samples: int, *, sole_plan: SolePlan | None = None, wrench_bandwidth: float = 0.0,
                 wrench_period: float = 0.01, phase: PhaseClock | None = None, light_sole_bandwidth: float = 0.0,
                 light_sole_period: float = 0.008, wrench_release: float = 0.032):
        self.controller = controller
        self.phase = phase
        self.sample_time = float(controller.Ts)
        params = model.params
        names = tuple(params.joint_names)
        self.n = n = len(names)
        op = model.operating_point
        self._op = np.concatenate([np.array(op.joint_angles), np.array(op.motor_angles)])
        index = {f"theta_{j}": i for i, j in enumerate(names)}
        index.update({f"theta_m_{j}": n + i for i, j in enumerate(names)})
        unknown = [m for m in controller.measurements if m not in index]
        if unknown:
            raise ScenarioError(f"walking run: the controller measures {unknown}; a walk's servo may measure only "
                                "joint angles theta_<joint> and motor angles theta_m_<joint>")
        self._rows = np.array([index[m] for m in controller.measurements])
        model_sensors = sensor_model(model, tuple(controller.measurements), sensors)
        self._quanta = model_sensors.quanta
        self._noise = draw_noise(model_sensors, samples + 2, seed)
        self._n_refs = len(controller.references)
        cols = [tuple(pattern.joint_names).index(j) for j in names]
        self.pattern, self.params = pattern, params
        t = np.asarray(pattern.time, dtype=float)
        # cubic splines through the pattern's samples: references and feed-forward smooth between
        # them (linear interpolation would step the feed-forward's rates and accelerations at every
        # pattern sample and ring the soles' forces at the pattern's rate, 200 Hz for 5 ms samples)
        self._angles = CubicSpline(t, np.column_stack([np.asarray(pattern.joint_angles)[:, cols],
                                                       np.asarray(pattern.motor_angles)[:, cols]]), axis=0)
        self._torque = CubicSpline(t, np.asarray(pattern.gearbox_torques)[:, cols], axis=0)
        self._motor_rate = self._angles.derivative(1)
        self._motor_accel = self._angles.derivative(2)
        drives = [a.drive for a in params.actuators]
        self._jm = np.array([d.rotor_inertia for d in drives])
        self._viscous = np.array([d.viscous_damping for d in drives])
        self._voltage = params.electrical != "torque"
        self._gain = np.array([d.voltage_gain for d in drives])
        self._emf = np.array([d.back_emf_damping for d in drives])
        self._time = t
        self._state = controller.initial_state()
        self._pending = np.zeros(len(controller.outputs))
        self._k = 0
        self._start = None
        self._spring_names = names
        self.wrench_sample_time = None
        if wrench_bandwidth > 0:
            if sole_plan is None:
                raise ScenarioError("walking run: a wrench loop needs the sole plan (split_with_sole_plan)")
            ratio = wrench_period / self.sample_time
            if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
                raise ScenarioError(f"walking run: the wrench loop's period {wrench_period:g} s is not a whole number "
                                    f"of the controller's sample time {self.sample_time:g} s")
            self.wrench_sample_time = float(wrench_period)
        self._every = 1            # the multiples of wrench_sample_time per ordinary step of the loop
        self._light_gain = 0.0
        if light_sole_bandwidth > 0 and self.wrench_sample_time is not None:   # a part of the wrench loop
            period = float(light_sole_period)
            ratio = period / self.sample_time
            every = wrench_period / period
            if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1 or abs(every - round(every)) > 1e-9 * every \
                    or round(every) < 1:
                raise ScenarioError(f"walking run: the light-sole wrench loop's period {period:g} s must be a whole "
                                    f"number of the controller's sample time {self.sample_time:g} s and divide the "
                                    f"wrench loop's period {wrench_period:g} s a whole number of times")
            self.wrench_sample_time, self._every = period, int(round(every))
            self._light_gain = 2 * np.pi * light_sole_bandwidth * period
        if wrench_release < 0:
            raise ScenarioError(f"walking run: the wrench loop's release time {wrench_release!r} s must be >= 0")
        self._release = float(wrench_release)
        self._light = False        # the last step was the light-sole loop's
        self._double = True        # both soles held at the last observation (or since a touchdown)
        if phase is not None and sole_plan is None:
            raise ScenarioError("walking run: touchdown adaptation re-times the sole plan; it needs one "
                                "(split_with_sole_plan)")
        self._plan = sole_plan
        self._wrench_gain = 2 * np.pi * wrench_bandwidth * wrench_period
        self._transmission = transmission_matrix(params.actuators, names)
        self._wrench_state = np.zeros(6)
        # the correction's ramp: (t_a, [Δθ, Δθm] and Δff at t_a, the same at t_a + its duration, the duration)
        self._ramp = (-np.inf, np.zeros(2 * n), np.zeros(n), np.zeros(2 * n), np.zeros(n), 1.0)

    def reference(self, time: float) -> np.ndarray:
        """The pattern's joint and motor angles [θ, θm] at ``time`` (cubic spline, the plant's joint order).

        Parameters
        ----------
        time : float
            Pattern time [s] (clipped to the pattern).

        Returns
        -------
        ndarray, shape (2n,)
            θ then θm [rad].
        """
        return self._angles(np.clip(time, self._time[0], self._time[-1]))

    def feedforward(self, time: float) -> np.ndarray:
        """V_ff (or T_m,ff) at ``time`` (module docstring; the splines' value and derivatives).

        Parameters
        ----------
        time : float or ndarray, shape (N,)
            Pattern time [s] (clipped to the pattern).

        Returns
        -------
        ndarray, shape (n,) or (N, n)
            The feed-forward commands [V] (voltage drives) or motor torques [N m].
        """
        t = np.clip(time, self._time[0], self._time[-1])
        n = self.n
        return self._drive_command(self._torque(t), self._motor_rate(t)[..., n:], self._motor_accel(t)[..., n:])

    def _drive_command(self, torque, rate, accel):
        """The motor's equation solved for the command: (τ_s + B θm' + J_m θm'' (+ N²K_tK_b/R_m θm')) / gain."""
        torque = torque + self._viscous * rate + self._jm * accel
        return (torque + self._emf * rate) / self._gain if self._voltage else torque

    def pattern_time(self, time):
        """The pattern's phase τ at the clock ``time`` [s]: ``time`` itself without touchdown adaptation.

        Parameters
        ----------
        time : float or ndarray, shape (N,)
            Clock [s].

        Returns
        -------
        float or ndarray, shape (N,)
            Pattern time [s].
        """
        return time if self.phase is None else self.phase.phase(time)

    def touchdown_shift(self, time):
        """The load-share re-timing's reference offsets and feed-forward at the clock ``time`` (class Notes).

        Zero without touchdown adaptation and wherever the phase is the clock.

        Parameters
        ----------
        time : float or ndarray, shape (N,)
            Clock [s].

        Returns
        -------
        offset : ndarray, shape (2n,) or (N, 2n)
            Added to the references [θ, θm] [rad] (zero on θ).
        feedforward : ndarray, shape (n,) or (N, n)
            Added to the commands [V or N m].
        """
        times = np.atleast_1d(np.asarray(time, dtype=float))
        n = self.n
        offset, ff = np.zeros((len(times), 2 * n)), np.zeros((len(times), n))
        if self.phase is not None:
            tau = np.atleast_1d(self.phase.phase(times))
            for i in np.flatnonzero(np.abs(tau - times) > 1e-12):
                planned_now, torque_map = self._plan.at(times[i])[:2]
                spring = np.linalg.solve(self._transmission.T, torque_map @ (self._plan.at(tau[i])[0] - planned_now))
                offset[i, n:], ff[i] = self._drive_shift(spring, times[i])
        if np.ndim(time) == 0:
            return offset[0], ff[0]
        return offset, ff

    def _drive_shift(self, spring: np.ndarray, time: float) -> tuple[np.ndarray, np.ndarray]:
        """A change Δτ_s of the spring torques as the drives' motor-angle shift Δτ_s / k(τ_s^ref) [rad] and command."""
        reference = self._torque(np.clip(time, self._time[0], self._time[-1]))
        stiffness = np.array([a.stiffness_at(float(tau)) for a, tau in zip(self.params.actuators, reference)])
        return spring / stiffness, (spring / self._gain if self._voltage else spring)

    def observe_touchdown(self, time: float, sole: str) -> None:
        """The contact switch of ``sole`` closed at ``time`` (the hybrid simulator's touchdown): re-time the pattern.

        Parameters
        ----------
        time : float
            The touchdown [s].
        sole : str
            The sole's frame (the plant's ``support.right_sole`` or ``left_sole``).
        """
        self._double = True
        if self.phase is not None:
            self.phase.observe_touchdown(time, "right" if sole == self.params.support.right_sole else "left")

    def update(self, time: float, state: np.ndarray) -> np.ndarray:
        """Measure x(t_k), step the controller, return the commands held from t_k [V or N m].

        Parameters
        ----------
        time : float
            The sample instant t_k [s].
        state : ndarray, shape (4n,)
            x(t_k) [θ, θm, θ', θm'] in the plant's joint order [rad, rad/s].

        Returns
        -------
        ndarray, shape (n,)
            V_ff at mid-sample plus the feedback computed at t_k (no delay) or at t_{k−1}
            (``delay_steps = 1``; zero at the first sample) [V or N m].
        """
        n = self.n
        if self._start is None:
            self._start = time
        k = int(round((time - self._start) / self.sample_time))
        measured = np.asarray(state[:2 * n])[self._rows] - self._op[self._rows] + self._noise[min(k, len(self._noise) - 1)]
        if np.any(self._quanta > 0):
            q = np.where(self._quanta > 0, self._quanta, 1.0)
            measured = np.where(self._quanta > 0, quantize(measured, q), measured)
        offset, ff_offset = (a + b for a, b in zip(self.wrench_correction(time), self.touchdown_shift(time)))
        planned = (self.reference(time) + offset)[self._rows] - self._op[self._rows]
        v = np.concatenate([measured - planned, np.zeros(self._n_refs)])
        self._state, u = self.controller.step(self._state, v)
        if self.controller.delay_steps:
            applied, self._pending = self._pending, u
        else:
            applied = u
        return self.feedforward(time + 0.5 * self.sample_time) + ff_offset + applied

    def wrench_correction(self, time):
        """The wrench loop's reference offsets and feed-forward at ``time`` (class Notes; zero without a loop).

        Parameters
        ----------
        time : float or ndarray, shape (N,)
            Sample instants [s].

        Returns
        -------
        offset : ndarray, shape (2n,) or (N, 2n)
            Added to the references [θ, θm] [rad] (zero on θ).
        feedforward : ndarray, shape (n,) or (N, n)
            Added to the commands [V or N m].
        """
        t_a, ref_a, ff_a, ref_b, ff_b, duration = self._ramp
        w = np.clip((np.asarray(time, dtype=float) - t_a) / duration, 0.0, 1.0)[..., None]
        return (1 - w) * ref_a + w * ref_b, ((1 - w) * ff_a + w * ff_b)

    def observe_wrenches(self, time: float, double: bool, right_wrench: np.ndarray, left_wrench: np.ndarray) -> None:
        """One step of the double-support wrench loop at t_w (class Notes), after the servo's update there.

        Parameters
        ----------
        time : float
            t_w [s].
        double : bool
            Whether both soles hold.
        right_wrench, left_wrench : ndarray, shape (6,)
            The ground's force [N] and moment [N m] on each sole in its axes about its origin
            (NaN off the ground).
        """
        ref_now, ff_now = self.wrench_correction(time)
        n = self.n
        ordinary = self._every == 1 or int(round((time - (self._start or 0.0)) / self.wrench_sample_time)) % self._every == 0
        if double and np.all(np.isfinite(left_wrench)) and np.all(np.isfinite(right_wrench)):
            planned, torque_map, normals, planned_right, offset = self._plan.at(time)
            # the plan's split of the ground wrench the soles measure: the left sole takes its planned share
            # of what the total differs by (a heavier robot, the motion's errors), so the loop moves only the
            # internal wrench (the total is the motion's); both soles flat and facing along x, as the walk's
            total = (np.asarray(left_wrench, float) + _moved(np.asarray(right_wrench, float), offset)
                     - planned - _moved(planned_right, offset))
            plan_time = time if self.phase is None else self.phase.phase(time)
            if self.phase is not None:  # the left sole's wrench and the shares at the pattern's phase
                planned, _, normals, _, _ = self._plan.at(plan_time)
            planned = planned + normals[1] / max(np.sum(normals), 1e-9) * total
            light = int(np.argmin(normals))
            share = float(normals[light] / max(np.sum(normals), 1e-9))
            light_step = self._light_gain > 0 and share < WRENCH_FADE
            self._double = True
            if not (light_step or ordinary):
                return
            if light_step:
                # the light-sole loop (class Notes): unfaded and faster on the light sole's tangential force and
                # moments, in its own axes; its normal force's correction fades as the ordinary loop's does
                error = _on_sole(planned - np.asarray(left_wrench, float), light, offset)
                state = _on_sole(self._wrench_state, light, offset) + self._light_gain * error
                state[2] = float(np.clip(share / WRENCH_FADE, 0.0, 1.0)) * (state[2] - self._light_gain * error[2])
                self._wrench_state = _from_sole(state, light, offset)
            else:
                # faded out while either sole's planned load is under WRENCH_FADE of the total (anti-windup: the
                # integrator leaks to zero): nothing to take out at a lift-off, nothing stored before a touchdown
                fade = float(np.clip(np.min(normals) / (WRENCH_FADE * max(np.sum(normals), 1e-9)), 0.0, 1.0))
                self._wrench_state = fade * (self._wrench_state + self._wrench_gain * (planned - np.asarray(left_wrench, float)))
            self._light = light_step
            spring = np.linalg.solve(self._transmission.T, torque_map @ self._wrench_state)
            shift, command = self._drive_shift(spring, time)
            ref_new = np.concatenate([np.zeros(n), shift])
            ff_new = command
            duration = self.wrench_sample_time * (1 if light_step else self._every)
        else:
            self._wrench_state = np.zeros(6)
            self._double = False
            t_a, duration = self._ramp[0], self._ramp[5]
            if self._light and self._release > 0:
                # a lift-off out of the light-sole loop: its correction taken out over the release time
                self._light = False
                self._ramp = (float(time), ref_now, ff_now, np.zeros(2 * n), np.zeros(n), self._release)
                return
            if time < t_a + duration - 1e-9 or not ordinary:   # a release under way (or between the ordinary steps)
                return
            ref_new, ff_new, duration = np.zeros(2 * n), np.zeros(n), self.wrench_sample_time * self._every
        self._ramp = (float(time), ref_now, ff_now, ref_new, ff_new, duration)

    def next_wrench_instant(self, time: float) -> float:
        """The next instant after ``time`` the loop wants :meth:`observe_wrenches` called at [s].

        The ordinary steps' multiples of ``wrench_period``; with the light-sole loop, also every
        multiple of its period in double support where the plan's lighter share is under
        :data:`WRENCH_FADE` (the simulator stops its compiled chunks only there).

        Parameters
        ----------
        time : float
            [s].

        Returns
        -------
        float
            A multiple of :attr:`wrench_sample_time` from the first update [s].
        """
        period, start = self.wrench_sample_time, (self._start or 0.0)
        index = int(math.floor((time - start) / period + 1e-9)) + 1
        if self._every == 1:
            return start + index * period
        while index % self._every != 0:
            if self._double:
                at = start + index * period
                normals = self._plan.at(at if self.phase is None else self.phase.phase(at))[2]
                if np.min(normals) < WRENCH_FADE * max(np.sum(normals), 1e-9):
                    break
            index += 1
        return start + index * period

    def motor_measurements(self) -> list[int]:
        """Each drive's motor-angle measurement among the controller's inputs (−1: not measured).

        Returns
        -------
        list of int, length n
            Input indices [-], the plant's joint order.
        """
        rows = [int(r) for r in self._rows]
        return [rows.index(self.n + i) if self.n + i in rows else -1 for i in range(self.n)]

    def linear_servo(self) -> LinearServo:
        """The update as a :class:`~compliantctl.hybrid.compiled_servo.LinearServo` (the compiled chunks run it).

        Returns
        -------
        LinearServo
            The controller's A, C and its measurement columns of B and D (the references are zero),
            the measured entries of the state, the operating point, the quanta, the delay.
        """
        c, ny = self.controller, len(self._rows)
        return LinearServo(A=np.asarray(c.A, float), B=np.asarray(c.B, float)[:, :ny], C=np.asarray(c.C, float),
                           D=np.asarray(c.D, float)[:, :ny], rows=self._rows, offset=self._op[self._rows],
                           quanta=np.asarray(self._quanta, float), delay_steps=1 if c.delay_steps else 0)

    def servo_signals(self, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The noise, the references and the feed-forward of the updates at ``times`` (as :meth:`update`).

        Parameters
        ----------
        times : ndarray, shape (N,)
            Sample instants after the first update [s].

        Returns
        -------
        noise, references : ndarray, shape (N, n_y)
            n_k and the pattern's measured angles minus the operating point [rad].
        feedforward : ndarray, shape (N, n)
            V_ff at mid-sample [V or N m].
        """
        times = np.asarray(times, dtype=float)
        k = np.rint((times - self._start) / self.sample_time).astype(int)
        noise = self._noise[np.minimum(k, len(self._noise) - 1)]
        offset, ff_offset = (a + b for a, b in zip(self.wrench_correction(times), self.touchdown_shift(times)))
        refs = (self.reference(times) + offset)[:, self._rows] - self._op[self._rows]
        return noise, refs, self.feedforward(times + 0.5 * self.sample_time) + ff_offset

    def servo_state(self) -> tuple[np.ndarray, np.ndarray]:
        """The controller's state and the command computed but not yet applied (delay).

        Returns
        -------
        state : ndarray, shape (n_c,)
        pending : ndarray, shape (n,)
            [V or N m].
        """
        return self._state, self._pending

    def set_servo_state(self, state: np.ndarray, pending: np.ndarray) -> None:
        """Continue from ``state`` and ``pending`` (after a compiled chunk's updates).

        Parameters
        ----------
        state : ndarray, shape (n_c,)
        pending : ndarray, shape (n,)
            [V or N m].
        """
        self._state, self._pending = np.array(state, dtype=float), np.array(pending, dtype=float)


# ---------------------------------------------------------------------- results
@dataclass(frozen=True, eq=False)
class WalkingTrajectory:
    """A hybrid walking run with what its checks and plots read.

    Attributes
    ----------
    hybrid : HybridRun
        The run (samples, phases, touchdowns, exchanges, contact events, fall).
    reference : ndarray, shape (N, 4n)
        The pattern's state at each sample [rad, rad/s] (at the servo's phase τ(t) with touchdown
        adaptation; the tracking checks read its angles).
    zmp : ndarray, shape (N, 2)
        The multibody ZMP from the simulated soles' wrenches, world (x, y) [m] (NaN where the
        soles carry no weight).
    zmp_margin : ndarray, shape (N,)
        Its signed distance inside the holding soles' support polygon [m].
    sample_time, step : float
        The controller's T_s and the RK4 step [s].
    drives : DriveEffects
        The drive effects applied (and those left out).
    events : tuple of Event
        The contact events (and the fall) as report events.
    wall_time, cpu_time : float
        The simulation's wall-clock and process CPU time [s].
    pattern_time : ndarray, shape (N,)
        The pattern's phase τ the servo's load plan followed at each sample [s]: the sample times
        themselves without touchdown adaptation (:mod:`compliantctl.verify.touchdown_timing`).
    reliefs : tuple of SoleRelief
        The right and the left sole's turn about its normal [rad], slide [m] and tilt [rad] that
        would relieve its spins, slips and rolls in double support
        (:mod:`compliantctl.verify.walk_sole_relief`; quasi-static, through the chain's stiffness).
    closure_stiffness : ClosureStiffnessAlong or None
        The chain's stiffness against each sole's turn, slide and tilts at the pattern's samples
        that those estimates used [N/m, N m/rad].
    """

    hybrid: HybridRun
    reference: np.ndarray
    zmp: np.ndarray
    zmp_margin: np.ndarray
    sample_time: float
    step: float
    drives: DriveEffects
    events: tuple[Event, ...]
    wall_time: float
    cpu_time: float
    pattern_time: np.ndarray
    reliefs: tuple[SoleRelief, ...] = ()
    closure_stiffness: ClosureStiffnessAlong | None = None

    @property
    def spin_slip(self) -> tuple[YawSlip, ...]:
        """The right and the left sole's estimated turn about its normal (``reliefs``' spins) [rad]."""
        return tuple(r.spin for r in self.reliefs)


@dataclass(frozen=True)
class TouchdownLoad:
    """The gearbox load after one touchdown.

    Attributes
    ----------
    time : float
        The located touchdown [s].
    sole : str
    energy_loss : float
        The impact's ½ Δvᵀ M Δv [J].
    drive : str
        The drive with the largest fraction.
    peak_torque : float
        Its peak |τ_s| over the load window [N m].
    fraction : float
        That over its gearbox's catalog peak torque.
    """

    time: float
    sole: str
    energy_loss: float
    drive: str
    peak_torque: float
    fraction: float


@dataclass(frozen=True)
class WalkingMetrics:
    """What a walking run measured (SI).

    Attributes
    ----------
    fall : str
        The fall's cause, "" without one.
    fall_time : float
        When [s] (nan without one).
    contact_events : tuple of str
        Every unplanned contact event of a holding sole: time, sole, kind and cause.
    accepted_events : tuple of str
        The spins, slips and rolls (``rotation``) in double support the spec accepts as
        micro-motions, as ``contact_events``: a spin where its sole's estimated turn slides its
        rim no farther over the run than ``max_spin_slip``, a slip where its sole's estimated
        slide is no longer than ``max_sole_slip``, a rotation where its sole's estimated tilt
        lifts its rim no higher than ``max_sole_lift`` (:mod:`compliantctl.verify.walk_sole_relief`).
    spin_slip : dict of str to (float, float)
        Per sole: the distance its rim slides turning about its normal over the run [m] and its
        largest turn [rad], estimated from its spins in double support.
    sole_slide : dict of str to (float, float)
        Per sole: the path of its estimated slide over the run [m] and its largest slide [m].
    sole_tilt : dict of str to (float, float)
        Per sole: the largest lift of its rim by its estimated tilt [m] and its largest tilt [rad].
    zmp : ZMPMetrics or None
        The ZMP's smallest margin inside the support polygon (world frame).
    rms_error, peak_error : dict of str to float
        Per joint ``theta_<joint>``: the RMS and peak error from the pattern [rad].
    touchdowns : tuple of TouchdownLoad
    torque_fraction : dict of str to float
        Per drive: peak |τ_s| over the walk over the gearbox's catalog peak.
    current_fraction : dict of str to float
        Per drive: peak |i| over the winding's peak current.
    saturation_time : dict of str to float
        Per drive: time at the supply voltage [s].
    phases : tuple of str
        The support phases in order with their start times.
    included, left_out : tuple of str
        The drive effects in the run, and the engine's effects not in it.
    wall_time : float
        [s].
    """

    fall: str
    fall_time: float
    contact_events: tuple[str, ...]
    accepted_events: tuple[str, ...]
    spin_slip: dict
    sole_slide: dict
    sole_tilt: dict
    zmp: ZMPMetrics | None
    rms_error: dict
    peak_error: dict
    touchdowns: tuple[TouchdownLoad, ...]
    torque_fraction: dict
    current_fraction: dict
    saturation_time: dict
    phases: tuple[str, ...]
    included: tuple[str, ...]
    left_out: tuple[str, ...]
    wall_time: float


# ---------------------------------------------------------------------- the run
def _options(definition: ScenarioDefinition) -> HybridOptions:
    return HybridOptions.from_mapping(definition.hybrid, f"{definition.source}: scenario {definition.name!r}: hybrid")


def run_walking(model: LegsModel, controller: Any, definition: ScenarioDefinition, *,
                dynamics: str = "auto") -> tuple[Any, WalkingTrajectory]:
    """Walk the scenario's pattern on the changed plant with ``controller`` (module docstring).

    Parameters
    ----------
    model : LegsModel
        The nominal plant (the gain file's, single support).
    controller : DiscreteController
    definition : ScenarioDefinition
        With ``walking_pattern`` (generated by the verification step) and ``hybrid`` options.
    dynamics : {"auto", "compiled", "python"}, optional
        :attr:`compliantctl.hybrid.HybridSettings.dynamics` (the same walk either way; the
        compiled path runs each controller sample as one held chunk in C).

    Returns
    -------
    changed : LegsModel
        The plant with the scenario's parameter changes.
    trajectory : WalkingTrajectory

    Raises
    ------
    ScenarioError
        No pattern, a plant that is not a single-support legs plant, a step that does not
        divide the sample time, or a start outside the pattern.
    """
    where = f"{definition.source}: scenario {definition.name!r}"
    pattern = getattr(definition, "walking_pattern", None)
    if pattern is None:
        raise ScenarioError(f"{where}: hybrid walking needs a pattern file as its trajectory (none was generated)")
    if not isinstance(model, LegsModel) or model.params.support.swing_frame is None:
        raise ScenarioError(f"{where}: hybrid walking needs a single-support legs plant; {model.name!r} is not one")
    opts = _options(definition)
    ratio = controller.Ts / opts.step
    if abs(ratio - round(ratio)) > 1e-9 * ratio or round(ratio) < 1:
        raise ScenarioError(f"{where}: hybrid step {opts.step:g} s does not divide the controller's sample time "
                            f"{controller.Ts:g} s")
    start, end = opts.start, opts.start + definition.duration
    t = np.asarray(pattern.time)
    if not (t[0] <= start < t[-1]) or str(pattern.phase[int(np.searchsorted(t, start))]) != "double":
        raise ScenarioError(f"{where}: hybrid start {start:g} s must lie in the pattern's first double support "
                            f"(the pattern runs {t[0]:g} .. {t[-1]:g} s)")
    changed = apply_parameter_changes(model, definition.parameter_changes, where=where)
    nonlinear = NonlinearOptions.from_mapping(definition.nonlinear, f"{where}: nonlinear")
    sensors = SensorOptions.from_mapping(definition.sensors, f"{where}: sensors")
    seed = sensors.seed if sensors.seed >= 0 else definition.seed
    samples = sample_count(definition.duration, controller.Ts, where)
    mu = definition.spec.friction_coefficient if definition.spec.friction_coefficient is not None else 0.8
    effects = drive_effects(changed, nonlinear, opts.step)
    foot = scenario_foot(definition)
    plan = None
    if opts.double_support_split == "admissible" or opts.wrench_bandwidth > 0:
        try:
            pattern, plan = split_with_sole_plan(pattern, model.params, foot, mu=mu * opts.split_friction,
                                                 margin=opts.split_margin,
                                                 admissible=opts.double_support_split == "admissible")
        except ParameterError as exc:
            raise ScenarioError(f"{where}: {exc}") from None
    if opts.backlash_compensation:
        # the servo's motor references behind the gearbox gaps the controller knows (the nominal plant's)
        pattern = with_drive_gaps(pattern, model.params, drive_effects(model, nonlinear, opts.step).actuator_effects)
    lift_offs = planned_lift_offs(pattern.time, pattern.phase)
    # touchdown-time adaptation: the servo follows the pattern's phase across each touchdown
    phase = PhaseClock(planned_touchdowns(pattern.time, pattern.phase), [lo.time for lo in lift_offs]) \
        if opts.touchdown_adaptation else None
    servo = JointServo(controller, model, pattern, sensors, seed, samples, sole_plan=plan,
                       wrench_bandwidth=opts.wrench_bandwidth, wrench_period=opts.wrench_period, phase=phase,
                       light_sole_bandwidth=opts.light_sole_wrench_bandwidth,
                       light_sole_period=opts.light_sole_wrench_period, wrench_release=opts.wrench_release)
    params = changed.params
    i0 = int(np.searchsorted(t, start))
    settings = HybridSettings(step=opts.step, mu=mu, min_pelvis_height=opts.min_pelvis_height, dynamics=dynamics)
    began, cpu = _time.perf_counter(), _time.process_time()
    run = simulate_hybrid(params, pattern_state(pattern, params, start), servo, start_time=start, end_time=end,
                          lift_offs=lift_offs,
                          world_from_stance=(np.eye(3), np.asarray(pattern.right_foot[i0])), settings=settings,
                          drive_effects=effects)
    wall, cpu = _time.perf_counter() - began, _time.process_time() - cpu
    reference = np.array([pattern_state(pattern, params, s) for s in run.time])
    zmp, margin = _zmp_track(run, foot)
    events = tuple(Event(time=e.time, kind=f"contact_{e.kind}", signal=e.body, detail=e.cause) for e in run.events)
    pattern_time = np.array(np.atleast_1d(servo.pattern_time(run.time)), dtype=float)
    if plan is None:     # the torque map alone (the pattern's own split): the chain's twist stiffness
        plan = split_with_sole_plan(pattern, model.params, foot, mu=mu, margin=opts.split_margin, admissible=False)[1]
    sensitivity = motor_sensitivity(servo.motor_measurements(), len(controller.measurements))
    stiffness = closure_stiffness_along(plan, pattern, params, settings.sole, servo=(controller, sensitivity, None))
    reliefs = walk_sole_reliefs(run, stiffness, pattern_time, settings.sole, mu)
    if run.fall is not None:
        events += (Event(time=run.fall.time, kind="fall", signal=run.fall.body, detail=run.fall.cause),)
    return changed, WalkingTrajectory(hybrid=run, reference=reference, zmp=zmp, zmp_margin=margin,
                                      sample_time=float(controller.Ts), step=opts.step, drives=effects,
                                      events=events, wall_time=wall, cpu_time=cpu, pattern_time=pattern_time,
                                      reliefs=reliefs, closure_stiffness=stiffness)


def _zmp_track(run: HybridRun, foot: Any) -> tuple[np.ndarray, np.ndarray]:
    """The multibody ZMP of the soles' wrenches and its margin in the holding soles' polygon, per sample.

    Each sole's wrench is in its own axes about its origin; the soles are flat and face along the
    world x axis (a straight walk), so its world moment about the origin is m + p × f.
    """
    zmp = np.full((len(run.time), 2), np.nan)
    margin = np.full(len(run.time), np.nan)
    cache: dict = {}
    for i in range(len(run.time)):
        force, moment, soles = np.zeros(3), np.zeros(3), []
        for f, m, p in ((run.right_force[i], run.right_moment[i], run.right_sole[i]),
                        (run.left_force[i], run.left_moment[i], run.left_sole[i])):
            if np.isfinite(f[2]):
                force += f
                moment += m + np.cross(p, f)
                soles.append(p)
        if not soles or not force[2] > 0:
            continue
        zmp[i] = zmp_of_wrench(force, moment)
        key = tuple(np.round(np.concatenate(soles), 6))
        if key not in cache:
            cache[key] = support_polygon(foot, soles)
        margin[i] = inside_polygon(cache[key], zmp[i])
    return zmp, margin


# ---------------------------------------------------------------------- metrics and checks
#: A holding sole's contact event is its planned transition, not a failure, when the sole carries less
#: than this fraction of the soles' total normal force at the event and the event lies in the
#: transition's window (:func:`planned_transition`) [-].
TRANSITION_LOAD = 0.05


def planned_touchdowns(time: np.ndarray, phase: np.ndarray) -> tuple[tuple[str, float], ...]:
    """The touchdowns a pattern's phase labels plan: (side, time of the first double-support sample).

    Parameters
    ----------
    time : ndarray, shape (N,)
        Sample times [s].
    phase : ndarray of str, shape (N,)
        ``double``, ``single_right`` or ``single_left`` per sample.

    Returns
    -------
    tuple of (str, float)
        ``("left", t)`` after ``single_right`` (the left foot lands), ``("right", t)`` after ``single_left`` [s].
    """
    swing = {"single_right": "left", "single_left": "right"}
    return tuple((swing[str(phase[i - 1])], float(time[i])) for i in range(1, len(phase))
                 if str(phase[i - 1]) in swing and str(phase[i]) == "double")


def planned_transition(time: float, kind: str, side: str, load_fraction: float, lift_offs: tuple,
                       touchdowns: tuple, planned: tuple, window: float) -> bool:
    """Whether a sole's contact event belongs to its planned unloading or loading (the ``foot_contact`` rule).

    The pattern takes a sole's load to zero at its lift-off and puts it on from zero after its
    touchdown; near zero load the centre of pressure and the friction ratio are undefined, and a
    real foot leaves or meets the ground by rolling over an edge or sliding its last newtons. Such
    an event is part of the plan when, both:

    - it lies in the transition's window: within ``window`` before the sole's planned lift-off (the
      early lift-off the simulator grants), or after its touchdown up to ``window`` past the later of
      the actual and the planned touchdown (a foot that lands early is in its planned swing until
      the plan lands it);
    - the sole carries less than :data:`TRANSITION_LOAD` of the soles' total normal force
      (a ``lift_off`` event inside the lift-off window is planned at any load, as before).

    Any other event — a loaded sole rotating or sliding, or one outside the windows — fails the check.

    Parameters
    ----------
    time : float
        The event [s].
    kind : str
        ``lift_off``, ``rotation`` or ``slip``.
    side : str
        ``right`` or ``left``.
    load_fraction : float
        The sole's normal force over both soles' at the event [-].
    lift_offs : tuple of LiftOff
        The planned lift-offs.
    touchdowns : tuple of (str, float)
        The run's touchdowns (side, time) [s].
    planned : tuple of (str, float)
        The planned touchdowns (:func:`planned_touchdowns`) [s].
    window : float
        [s].

    Returns
    -------
    bool
    """
    eps = 1e-9
    lifting = any(lo.side == side and lo.time - window - eps <= time <= lo.time + eps for lo in lift_offs)
    if lifting and kind == "lift_off":
        return True
    if not load_fraction < TRANSITION_LOAD:
        return False
    landing = False
    for s, landed in touchdowns:
        if s != side or time < landed - eps:
            continue
        plan = [p for q, p in planned if q == side]
        nearest = min(plan, key=lambda p: abs(p - landed)) if plan else landed
        landing |= time <= max(landed, nearest) + window + eps
    return lifting or landing


def _load_fraction(run: HybridRun, time: float, side: str) -> float:
    """The sole's share of the soles' normal force at the first sample at or after ``time`` (its later sample)."""
    k = min(int(np.searchsorted(run.time, time - 1e-12)), len(run.time) - 1)
    while k + 1 < len(run.time) and run.time[k + 1] == run.time[k]:
        k += 1
    right, left = (np.nan_to_num(f[k, 2]) for f in (run.right_force, run.left_force))
    total = right + left
    own = right if side == "right" else left
    return float(own / total) if total > 0 else 0.0


def walking_metrics(trajectory: WalkingTrajectory, model: LegsModel, definition: ScenarioDefinition) -> WalkingMetrics:
    """The metrics of a walking run (module docstring, step 4).

    Parameters
    ----------
    trajectory : WalkingTrajectory
    model : LegsModel
        The changed plant (its catalog gearboxes and windings).
    definition : ScenarioDefinition

    Returns
    -------
    WalkingMetrics
    """
    run = trajectory.hybrid
    params = model.params
    names = run.joint_names
    n = len(names)
    keep = np.append(np.diff(run.time) > 0, True)  # an instant sampled twice: the later sample
    time = run.time[keep]
    dt = np.diff(np.append(time, time[-1]))
    err = run.theta[keep] - trajectory.reference[keep][:, :n]
    rms = {f"theta_{j}": float(np.sqrt(np.mean(err[:, i] ** 2))) for i, j in enumerate(names)}
    peak = {f"theta_{j}": float(np.max(np.abs(err[:, i]))) for i, j in enumerate(names)}
    sup = params.support
    sides = {sup.right_sole: "right", sup.left_sole: "left"}
    pattern = definition.walking_pattern
    lift_offs = planned_lift_offs(pattern.time, pattern.phase)
    window = HybridSettings().early_lift_off
    landed = tuple((sides[td.sole], float(td.time)) for td in run.touchdowns)
    planned = planned_touchdowns(pattern.time, pattern.phase)
    unplanned = tuple(e for e in run.events
                      if not planned_transition(e.time, e.kind, sides[e.body], _load_fraction(run, e.time, sides[e.body]),
                                                lift_offs, landed, planned, window))
    # a spin, slip or roll in double support whose sole's estimated motion over the run stays within
    # the spec's micro-motion is one the scenario accepts (module docstring, step 4)
    reliefs = dict(zip((sup.right_sole, sup.left_sole), trajectory.reliefs))
    spec = definition.spec
    sizes = {SPIN: (spec.max_spin_slip, lambda r: r.spin.rim_path),
             SLIP: (spec.max_sole_slip, lambda r: r.slide.path),
             ROTATION: (spec.max_sole_lift, lambda r: r.tilt.max_lift)}
    both = np.isfinite(run.right_force[:, 2]) & np.isfinite(run.left_force[:, 2])

    def tolerated(e) -> bool:
        limit, size = sizes.get(e.kind, (0.0, None))
        if size is None or not (limit or 0.0) > 0 or e.body not in reliefs:
            return False
        i = min(int(np.searchsorted(run.time, e.time)), len(run.time) - 1)
        return bool(both[i]) and size(reliefs[e.body]) <= limit
    accepted = tuple(f"{e.time:.4f} s {e.body} {e.kind}: {e.cause}" for e in unplanned if tolerated(e))
    unplanned = tuple(f"{e.time:.4f} s {e.body} {e.kind}: {e.cause}" for e in unplanned if not tolerated(e))
    finite = np.isfinite(trajectory.zmp_margin)
    zmp = None
    if np.any(finite):
        i = int(np.flatnonzero(finite)[np.argmin(trajectory.zmp_margin[finite])])
        zmp = ZMPMetrics(min_margin=float(trajectory.zmp_margin[i]), time=float(run.time[i]),
                         zmp=(float(trajectory.zmp[i, 0]), float(trajectory.zmp[i, 1])), polygon=())
    drives = [a.drive for a in params.actuators]
    gear_peak = np.array([d.gearbox.peak_torque if d.gearbox is not None else np.inf for d in drives])
    loads = []
    for td in run.touchdowns:
        frac = np.abs(td.peak_spring_torque) / td.gearbox_peak_torque
        j = int(np.argmax(frac))
        loads.append(TouchdownLoad(time=float(td.time), sole=td.sole, energy_loss=float(td.energy_loss),
                                   drive=names[j], peak_torque=float(abs(td.peak_spring_torque[j])),
                                   fraction=float(frac[j])))
    torque = {j: float(np.max(np.abs(run.spring_torques[:, i])) / gear_peak[i]) for i, j in enumerate(names)}
    eff = trajectory.drives
    current, saturated, _ = eff.currents(run.commands[keep], run.theta_m_dot[keep])
    if run.currents is not None:  # the winding currents are states of the run (the inductance)
        current = run.currents[keep]
    current = np.abs(current)
    cur = {j: float(np.max(current[:, i]) / eff.peak_current[i]) if np.isfinite(eff.peak_current[i]) else 0.0
           for i, j in enumerate(names)}
    sat = {j: float(np.sum(dt[saturated[:, i]])) for i, j in enumerate(names)}
    return WalkingMetrics(fall="" if run.fall is None else run.fall.cause,
                          fall_time=float("nan") if run.fall is None else float(run.fall.time),
                          contact_events=unplanned, accepted_events=accepted,
                          spin_slip={name: (r.spin.rim_path, r.spin.max_angle) for name, r in reliefs.items()},
                          sole_slide={name: (r.slide.path, r.slide.max_displacement) for name, r in reliefs.items()},
                          sole_tilt={name: (r.tilt.max_lift, r.tilt.max_angle) for name, r in reliefs.items()},
                          zmp=zmp, rms_error=rms, peak_error=peak, touchdowns=tuple(loads),
                          torque_fraction=torque, current_fraction=cur, saturation_time=sat,
                          phases=tuple(f"{p.phase} from {p.start:.4f} s" for p in run.phases),
                          included=eff.included, left_out=eff.left_out, wall_time=trajectory.wall_time)


def _worst(values: dict) -> tuple[str, float]:
    name = max(values, key=lambda k: values[k])
    return name, values[name]


def _by_kind(events: tuple[str, ...]) -> str:
    """"12 spin, 3 slip": the events ("<time> s <sole> <kind>: <cause>") counted by kind, most first."""
    kinds: dict[str, int] = {}
    for e in events:
        kind = e.split()[3].rstrip(":")
        kinds[kind] = kinds.get(kind, 0) + 1
    return ", ".join(f"{count} {kind}" for kind, count in sorted(kinds.items(), key=lambda kc: -kc[1]))


def _micro_motions(metrics: WalkingMetrics, spec) -> str:
    """The accepted events and the soles' estimated turn, slide and lift against the spec's limits, for a reason."""
    um = lambda x: f"{x * 1e6:.3g} um"
    parts = []
    for label, sizes, key, limit in (("turn at the rim", {s: v[0] for s, v in metrics.spin_slip.items()},
                                      "max_spin_slip", spec.max_spin_slip),
                                     ("slide", {s: v[0] for s, v in metrics.sole_slide.items()}, "max_sole_slip",
                                      spec.max_sole_slip),
                                     ("lift", {s: v[0] for s, v in metrics.sole_tilt.items()}, "max_sole_lift",
                                      spec.max_sole_lift)):
        moved = ", ".join(f"{sole} {um(v)}" for sole, v in sizes.items() if v > 0)
        if moved:
            parts.append(f"{label} {moved} ({key} {um(limit or 0.0)})")
    text = ""
    if metrics.accepted_events:
        text += f"; {len(metrics.accepted_events)} in double support accepted ({_by_kind(metrics.accepted_events)})"
    if parts:
        text += f"; estimated over the run: {'; '.join(parts)}"
    return text


def judge_walk(metrics: WalkingMetrics, definition: ScenarioDefinition) -> Verdict:
    """The verdict of a walking run against the scenario's spec (module docstring).

    Parameters
    ----------
    metrics : WalkingMetrics
    definition : ScenarioDefinition
        Its ``spec`` thresholds (``None``: not checked; the fall always is).

    Returns
    -------
    Verdict
    """
    spec = definition.spec
    checks = [Check("no_fall", not metrics.fall, 0.0 if not metrics.fall else metrics.fall_time, 0.0,
                    "no fall" if not metrics.fall else f"fell at {metrics.fall_time:.4f} s: {metrics.fall}")]
    if spec.friction_coefficient is not None:
        ev = metrics.contact_events
        micro = _micro_motions(metrics, spec)
        checks.append(Check("foot_contact", not ev, float(len(ev)), 0.0,
                            f"no unplanned lift, rotation, slip or spin of a holding sole (mu {spec.friction_coefficient:g})"
                            f"{micro}" if not ev else f"{len(ev)} unplanned contact event(s) ({_by_kind(ev)}); first: "
                                                      f"{ev[0]}{micro}"))
    if spec.min_zmp_margin is not None:
        z = metrics.zmp
        ok = z is not None and z.min_margin >= spec.min_zmp_margin
        checks.append(Check("zmp_margin", ok, float("nan") if z is None else z.min_margin, spec.min_zmp_margin,
                            "no ZMP (the soles carry no weight)" if z is None else
                            f"multibody ZMP {z.min_margin * 1e3:.2f} mm inside the support polygon at {z.time:.4f} s "
                            f"({'at least' if ok else 'less than'} {spec.min_zmp_margin * 1e3:.3g} mm)"))
    for key, values, label in (("max_rms_error", metrics.rms_error, "rms"), ("max_peak_error", metrics.peak_error,
                                                                             "peak")):
        # one limit for every joint, or a table per joint output: the worst excess over its own limit
        limits = {o: error_limit(getattr(spec, key), o) for o in values}
        judged = {o: v for o, v in values.items() if limits[o] is not None}
        if not judged:
            continue
        name = max(judged, key=lambda o: judged[o] - limits[o])
        worst, limit = judged[name], limits[name]
        checks.append(Check(f"tracking_{label}", worst <= limit, worst, limit,
                            f"largest {label} joint error from the pattern {worst:.4g} rad ({name}); limit {limit:.4g} rad"))
    if spec.max_touchdown_torque_fraction is not None:
        limit = spec.max_touchdown_torque_fraction
        if metrics.touchdowns:
            worst = max(metrics.touchdowns, key=lambda d: d.fraction)
            checks.append(Check("touchdown_torque", worst.fraction <= limit, worst.fraction, limit,
                                f"{len(metrics.touchdowns)} touchdown(s); largest gearbox torque after one "
                                f"{worst.peak_torque:.3g} N*m = {worst.fraction:.3g} of {worst.drive}'s catalog peak "
                                f"({worst.sole} at {worst.time:.4f} s); limit {limit:g}"))
        else:
            checks.append(Check("touchdown_torque", False, float("nan"), limit, "the walk has no touchdown"))
    for key, values, what in (("max_torque_fraction", metrics.torque_fraction, "peak gearbox torque over the catalog peak"),
                              ("max_current_fraction", metrics.current_fraction, "peak current over the peak current")):
        limit = getattr(spec, key)
        if limit is None:
            continue
        name, worst = _worst(values)
        checks.append(Check(key.replace("max_", ""), worst <= limit, worst, limit,
                            f"{what}: {worst:.3g} ({name}); limit {limit:g}"))
    if spec.max_saturation_time is not None:
        name, worst = _worst(metrics.saturation_time)
        checks.append(Check("saturation_time", worst <= spec.max_saturation_time, worst, spec.max_saturation_time,
                            f"longest at the supply voltage {worst:.4g} s ({name}); limit {spec.max_saturation_time:g} s"))
    return Verdict(scenario=definition.name, checks=tuple(checks))
