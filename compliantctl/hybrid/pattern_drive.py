"""What a walking pattern gives the hybrid simulator: its lift-off plan, its start and a joint PD.

A pattern (:class:`compliantctl.walking.two_stage.PatternTrajectory`, or any object with its
``time``, ``phase``, ``joint_names``, ``joint_angles``, ``joint_velocities``, ``motor_angles``,
``right_foot`` and ``left_foot``) plans the support phases: a sample labelled ``single_right``
after one labelled ``double`` is the left sole's planned lift-off, and the reverse. Touchdowns
are not planned here: the simulator finds them (the guard). :class:`PatternPD` is the demo's
joint-level controller: a PD on the motor angles towards the pattern's motor angles, with the
pattern's spring torques as feed-forward,

.. math::

    T_m = \\tau_s^{ref}(t) + K_p (\\theta_m^{ref}(t) - \\theta_m) + K_d (\\theta_m'^{ref}(t) - \\theta_m'),

K_p = J_m ω², K_d = 2 ζ J_m ω per drive (J_m the reflected rotor inertia: each motor loop has
the bandwidth ω on its own rotor), references linear between the pattern's samples
(θm'^ref the slope of that interpolation). A voltage drive gets V = (T_m + N² K_t K_b / R_m θm')
/ (N K_t / R_m): the back-EMF is compensated, the supply voltage is not a limit here.

:func:`with_drive_gaps` puts the gearbox backlash into a pattern's motor angles: the pattern
computes them from the gap-free spring law, θm = R θ + δ(τ_s), so behind a gap every loaded joint
would lag its motor by the half gap; with the gap, θm = R θ + z⁻¹(δ(τ_s))
(:meth:`compliantctl.legs.actuator_effects.ActuatorEffects.deflection`).
"""

from __future__ import annotations

import bisect
import math
from dataclasses import dataclass, replace

import numpy as np

from ..errors import ParameterError
from ..legs.actuators import transmission_matrix
from ..legs.nonlinear import LegsDynamics
from ..validation import check_scalar

__all__ = ["LiftOff", "planned_lift_offs", "pattern_state", "with_drive_gaps", "PatternPD"]

_SWING = {"single_right": "left", "single_left": "right"}


@dataclass(frozen=True)
class LiftOff:
    """A planned lift-off.

    Attributes
    ----------
    time : float
        When the sole leaves the ground [s] (the first single-support sample).
    side : str
        ``"right"`` or ``"left"``: the sole that lifts.
    """

    time: float
    side: str


def planned_lift_offs(time: np.ndarray, phase: np.ndarray) -> tuple[LiftOff, ...]:
    """The lift-offs a pattern's phase labels plan.

    Parameters
    ----------
    time : ndarray, shape (N,)
        Sample times [s].
    phase : ndarray of str, shape (N,)
        ``double``, ``single_right`` or ``single_left`` per sample.

    Returns
    -------
    tuple of LiftOff
        One per change from ``double`` to a single support, at the first single sample.
    """
    out = []
    for i in range(1, len(phase)):
        if str(phase[i - 1]) == "double" and str(phase[i]) in _SWING:
            out.append(LiftOff(float(time[i]), _SWING[str(phase[i])]))
    return tuple(out)


def sample_index(pattern, time: float) -> tuple[int, float]:
    """The sample interval holding ``time`` and the fraction into it (clipped to the samples).

    Parameters
    ----------
    pattern : object
        Anything with sample times ``time`` (N,) [s], N ≥ 2, increasing.
    time : float
        [s].

    Returns
    -------
    i : int
        time[i] ≤ time < time[i + 1] (0 before the first sample, N − 2 after the last).
    w : float
        (time − time[i]) / (time[i + 1] − time[i]) in [0, 1] [-].
    """
    t = np.asarray(pattern.time)
    i = int(np.clip(np.searchsorted(t, time, side="right") - 1, 0, len(t) - 2))
    return i, float(np.clip((time - t[i]) / (t[i + 1] - t[i]), 0.0, 1.0))


def pattern_state(pattern, params, time: float) -> np.ndarray:
    """The legs' state [θ, θm, θ', θm'] the pattern plans at ``time`` (linear between samples).

    Parameters
    ----------
    pattern : PatternTrajectory
        The pattern (its joints those of ``params``, any order).
    params : compliantctl.legs.linearize.LegsParams
        The plant; the state is in its joint order.
    time : float
        Pattern time [s].

    Returns
    -------
    ndarray, shape (4n,)
        θ, θm of the pattern; θ' of the pattern; θm' = R θ' [rad, rad/s].
    """
    names = tuple(params.joint_names)
    missing = [j for j in names if j not in tuple(pattern.joint_names)]
    if missing:
        raise ParameterError(f"pattern state: the pattern has no joint(s) {missing}; its joints: "
                             f"{list(pattern.joint_names)}")
    cols = [tuple(pattern.joint_names).index(j) for j in names]
    i, s = sample_index(pattern, time)

    def at(a):
        a = np.asarray(a)[:, cols]
        return (1 - s) * a[i] + s * a[i + 1]

    thd = at(pattern.joint_velocities)
    return np.concatenate([at(pattern.joint_angles), at(pattern.motor_angles), thd,
                           transmission_matrix(params.actuators, names) @ thd])


def with_drive_gaps(pattern, params, effects):
    """The pattern with its motor angles through each drive's spring law behind its backlash (module docstring).

    Parameters
    ----------
    pattern : PatternTrajectory
        A walking pattern of ``params``' legs (its joints in ``params``' order; a frozen dataclass).
    params : compliantctl.legs.linearize.LegsParams
        The legs (their actuators and transmission R).
    effects : ActuatorEffects or None
        The drives' backlash (:class:`~compliantctl.legs.actuator_effects.ActuatorEffects`, any
        joint order); None or no gap: the pattern itself.

    Returns
    -------
    PatternTrajectory
        ``motor_angles`` = θ Rᵀ + δ with δ_j = ``effects.deflection(j, actuator_j, τ_s,j)`` [rad]
        and τ_s = R⁻ᵀ τ the pattern's gearbox torques; everything else the pattern's.

    Raises
    ------
    ParameterError
        The pattern's joints are not the plant's in order.
    """
    if effects is None or not np.any(effects.half_gap > 0):
        return pattern
    names = tuple(params.joint_names)
    if tuple(pattern.joint_names) != names:
        raise ParameterError(f"drive gaps: the pattern's joints {list(pattern.joint_names)} are not the plant's "
                             f"{list(names)} in order")
    r = transmission_matrix(params.actuators, names)
    spring = np.linalg.solve(r.T, np.asarray(pattern.joint_torques, dtype=float).T).T
    gaps = effects.for_joints([a.joint for a in params.actuators])
    deflections = np.column_stack([gaps.deflection(j, a, spring[:, j]) for j, a in enumerate(params.actuators)])
    return replace(pattern, motor_angles=np.asarray(pattern.joint_angles, dtype=float) @ r.T + deflections)


class PatternPD:
    """The demo controller: motor-angle PD towards the pattern (module docstring).

    Parameters
    ----------
    pattern : PatternTrajectory
        The references.
    params : compliantctl.legs.linearize.LegsParams
        The plant; the controller's state and commands are in its joint order.
    bandwidth : float, optional
        ω of every motor loop [rad/s] (default 2π · 20 Hz).
    damping_ratio : float, optional
        ζ [-] (default 0.7).

    Notes
    -----
    Call as ``controller(time, state)`` with state [θ, θm, θ', θm'] (4n,) in ``params``'
    joint order [rad, rad/s]; returns the n commands (torques [N m] or voltages [V]).
    """

    def __init__(self, pattern, params, *, bandwidth: float = 2 * np.pi * 20.0, damping_ratio: float = 0.7):
        check_scalar("PD bandwidth", bandwidth, unit="rad/s", positive=True)
        check_scalar("PD damping_ratio", damping_ratio, positive=True)
        names = tuple(params.joint_names)
        cols = [tuple(pattern.joint_names).index(j) for j in names]
        self.time = np.asarray(pattern.time, dtype=float)
        self.motor_angles = np.asarray(pattern.motor_angles)[:, cols]
        self.motor_rates = np.diff(self.motor_angles, axis=0) / np.diff(self.time)[:, None]
        dyn = LegsDynamics(params)
        th = np.asarray(pattern.joint_angles)[:, cols]
        thd = np.asarray(pattern.joint_velocities)[:, cols]
        r = dyn.transmission
        self.spring_torques = np.array([dyn.spring_torques(a, m, b, r @ b)
                                        for a, m, b in zip(th, self.motor_angles, thd)])
        jm = np.array([a.drive.rotor_inertia for a in params.actuators])
        self.kp, self.kd = jm * bandwidth ** 2, 2 * damping_ratio * jm * bandwidth
        self.voltage = params.electrical != "torque"
        self.gain = np.array([a.drive.voltage_gain for a in params.actuators])
        self.back_emf = np.array([a.drive.back_emf_damping for a in params.actuators])
        self.n = len(names)
        n = self.n
        gain = np.zeros((n, 4 * n))
        scale = self.gain if self.voltage else np.ones(n)
        gain[:, n:2 * n] = np.diag(-self.kp / scale)
        gain[:, 3 * n:] = np.diag((self.back_emf - self.kd if self.voltage else -self.kd) / scale)
        gain.flags.writeable = False
        self._state_gain = gain
        # the law's offset on segment i: start[i] + s * change[i] (s the fraction of the segment)
        scale = scale[None, :]
        start = self.spring_torques + self.kp * self.motor_angles
        self._offset_start = (start[:-1] + self.kd * self.motor_rates) / scale
        self._offset_change = np.diff(start, axis=0) / scale
        self._knots = self.time.tolist()

    def __call__(self, time: float, state: np.ndarray) -> np.ndarray:
        """Motor commands at ``time`` for ``state`` (see the class notes)."""
        n = self.n
        i = int(np.clip(np.searchsorted(self.time, time, side="right") - 1, 0, len(self.time) - 2))
        s = min(max((time - self.time[i]) / (self.time[i + 1] - self.time[i]), 0.0), 1.0)
        ref = (1 - s) * self.motor_angles[i] + s * self.motor_angles[i + 1]
        tau = (1 - s) * self.spring_torques[i] + s * self.spring_torques[i + 1]
        thm, thmd = state[n:2 * n], state[3 * n:]
        torque = tau + self.kp * (ref - thm) + self.kd * (self.motor_rates[i] - thmd)
        return (torque + self.back_emf * thmd) / self.gain if self.voltage else torque

    def affine_segment(self, time: float):
        """The command law on the pattern segment holding ``time``: affine in the state, linear in time.

        For τ from ``time`` until ``valid_until``, ``self(τ, x) = a(τ) + K x`` with
        a(τ) = a_lo + s (a_hi − a_lo), s = (τ − seg_start) / (seg_end − seg_start) clipped to
        [0, 1] (equal up to rounding). The simulator's compiled chunks evaluate it inside their
        RK4 stages.

        Parameters
        ----------
        time : float
            Pattern time [s].

        Returns
        -------
        valid_until : float
            The next pattern sample after ``time`` [s] (inf after the last one).
        seg_start, seg_end : float
            The segment's samples [s].
        a_lo, a_hi : ndarray, shape (n,)
            The command at the zero state at seg_start and seg_end [N m or V].
        K : ndarray, shape (n, 4n)
            The gain on [θ, θm, θ', θm'] [N m or V per rad, per rad/s]; the same read-only array
            at every time.
        """
        knots = self._knots
        i = min(max(bisect.bisect_right(knots, time) - 1, 0), len(knots) - 2)  # as __call__'s searchsorted
        until = knots[i + 1] if i < len(knots) - 2 else math.inf
        start = self._offset_start[i]
        return until, knots[i], knots[i + 1], start, start + self._offset_change[i], self._state_gain
