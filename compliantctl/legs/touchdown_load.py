"""The load on each drive's gearbox at touchdown: the deliverable's concern (D2.2 ch. 4).

At the impact (:mod:`compliantctl.legs.impact_map`) the link rates jump by Δθ' and the rotors
keep theirs, so the rate across each spring jumps by −R Δθ'. The gearbox torque (the spring's,
τ_s = φ(δ) + b δ') therefore

- jumps by −b (R Δθ')_j at the impact through the damper in parallel (finite, no impulse), then
- rises over about a quarter period of the drive's rotor-against-spring mode as the rotor,
  still running at its old speed, winds the spring up. A single rotor J_m against a held link
  reaches |τ_s⁻| + |(R Δθ')_j| √(k_j J_m,j) (undamped; :attr:`TouchdownLoad.single_drive_estimate`).

:func:`touchdown_gearbox_load` simulates that transient on the nonlinear legs (every spring's
curve, the motors, the back-EMF, both soles on the ground after the impact: the closed chain
of :class:`~compliantctl.legs.nonlinear.LegsDynamics`) with fixed-step RK4 and returns the peak
spring torque of every drive, to be held against the gearbox's peak torque.

A rigid drive instead (θm = R θ, the stiff-joint idealisation) takes the rotor into the impact:
its gearbox carries the impulse J_m (R Δθ') [N m s] — an unbounded torque for an instant — which
is what :attr:`TouchdownLoad.rigid_gearbox_impulse` reports; without the rotors' reflected
inertia in the impacting inertia the impulse through the gearbox would be zero and the load
invisible.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import ParameterError
from .actuators import transmission_matrix
from .impact_map import ImpactResult, SoleContact, touchdown, touchdown_state
from .nonlinear import LegsDynamics
from .support import Support

__all__ = ["TouchdownLoad", "touchdown_gearbox_load", "drive_periods"]


def drive_periods(params) -> np.ndarray:
    """2π √(J_m / k) of every drive's rotor against its spring, the link held [s].

    Parameters
    ----------
    params : compliantctl.legs.linearize.LegsParams
        The legs.

    Returns
    -------
    ndarray, shape (n,)
        Periods [s] with the tangent stiffness k of each actuator (its ``stiffness``).
    """
    return np.array([2 * np.pi * np.sqrt(a.drive.rotor_inertia / a.stiffness) for a in params.actuators])


@dataclass(frozen=True, kw_only=True)
class TouchdownLoad:
    """Gearbox (spring) torques of every drive through a touchdown.

    Attributes
    ----------
    joint_names : tuple of str
        The drives, by joint, in the plant's order.
    impact : ImpactResult
        The impact (compliant drives, the stance sole holding).
    spring_torque_before, spring_torque_after : ndarray, shape (n,)
        τ_s just before and just after the impact [N m] (they differ by the damper's −b R Δθ').
    peak_spring_torque : ndarray, shape (n,)
        The spring torque of largest magnitude over the transient, signed [N m].
    peak_time : ndarray, shape (n,)
        When it occurs, after the impact [s].
    single_drive_estimate : ndarray, shape (n,)
        |τ_s⁻| + |(R Δθ')_j| √(k_j J_m,j): one rotor winding its spring against a held link [N m].
    rigid_gearbox_impulse : ndarray, shape (n,)
        The impulse a rigid drive's gearbox would carry, J_m (R Δθ'_rigid) [N m s]
        (:func:`~compliantctl.legs.impact_map.touchdown` with ``rigid_drives=True``).
    times : ndarray, shape (k,)
        Sample times after the impact [s].
    spring_torques : ndarray, shape (k, n)
        τ_s at those times [N m].
    gearbox_peak_torque : ndarray, shape (n,)
        Each drive's catalog gearbox peak torque [N m] (inf without a catalog gearbox): what
        |peak_spring_torque| is held against (the spring torque is the gearbox output's).
    """

    joint_names: tuple[str, ...]
    impact: ImpactResult
    spring_torque_before: np.ndarray
    spring_torque_after: np.ndarray
    peak_spring_torque: np.ndarray
    peak_time: np.ndarray
    single_drive_estimate: np.ndarray
    rigid_gearbox_impulse: np.ndarray
    times: np.ndarray
    spring_torques: np.ndarray
    gearbox_peak_torque: np.ndarray

    @property
    def over_gearbox_peak(self) -> tuple[str, ...]:
        """The drives whose transient exceeds their gearbox's peak torque."""
        return tuple(j for j, peak, limit in zip(self.joint_names, self.peak_spring_torque, self.gearbox_peak_torque)
                     if abs(peak) > limit)

    def peak(self, joint: str) -> float:
        """|peak spring torque| of one drive [N m].

        Parameters
        ----------
        joint : str
            A joint among :attr:`joint_names`.

        Returns
        -------
        float
            |τ_s| at its peak [N m].
        """
        if joint not in self.joint_names:
            raise ParameterError(f"touchdown load: unknown joint {joint!r}; joints: {list(self.joint_names)}")
        return float(abs(self.peak_spring_torque[self.joint_names.index(joint)]))


def touchdown_gearbox_load(params, state_before: np.ndarray, command: np.ndarray, *, duration: float | None = None,
                           step: float = 1e-4, landing: SoleContact | None = None) -> TouchdownLoad:
    """The peak torque through every drive at a touchdown from a pre-impact state.

    The impact map (compliant drives, stance sole holding), then the closed chain (both soles
    on the ground) with the commands held, by fixed-step RK4.

    Parameters
    ----------
    params : compliantctl.legs.linearize.LegsParams
        The legs in single support, just before the swing foot lands.
    state_before : ndarray, shape (4n,)
        x⁻ = [θ, θm, θ', θm'] at the touchdown [rad, rad/s].
    command : ndarray, shape (n,)
        Motor commands held over the transient, in the plant's convention (torques [N m] or
        voltages [V], absolute).
    duration : float, optional
        Length of the transient [s]; default half the longest :func:`drive_periods` (past the
        quarter period where a drive's spring peaks).
    step : float, optional
        RK4 step [s] (default 0.1 ms: ~60 steps per period of the stiffest link-side drive mode
        of the cCub legs).
    landing : SoleContact, optional
        The landing contact for the impact (default the swing sole flat); the transient has
        both soles flat on the ground.

    Returns
    -------
    TouchdownLoad

    Raises
    ------
    ParameterError
        The plant is not in single support, the state or command has the wrong size, or
        ``duration``/``step`` is not positive.
    """
    n = len(params.joint_names)
    u = np.asarray(command, dtype=float)
    if u.shape != (n,):
        raise ParameterError(f"touchdown load: command must have shape ({n},) (one per drive), got {u.shape}")
    if duration is None:
        duration = 0.5 * float(np.max(drive_periods(params)))
    if not (duration > 0 and step > 0):
        raise ParameterError(f"touchdown load: duration and step must be > 0 s, got {duration} and {step}")
    x_plus, impact = touchdown_state(params, state_before, landing=landing)
    rigid = touchdown(params, state_before[:n], state_before[2 * n:3 * n], landing=landing, rigid_drives=True)
    closed = LegsDynamics(replace(params, support=Support(mode="double", right_sole=params.support.right_sole,
                                                          left_sole=params.support.left_sole),
                                  independent=None, saved_operating_point=None))
    x_minus = np.asarray(state_before, dtype=float)
    tau_before = closed.spring_torques(*np.split(x_minus, 4))

    def rate(x):
        thdd, thmdd = closed.accelerations(x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:], u)
        return np.concatenate([x[2 * n:], thdd, thmdd])

    steps = int(np.ceil(duration / step))
    times = np.arange(steps + 1) * step
    torques = np.empty((steps + 1, n))
    x = x_plus
    torques[0] = closed.spring_torques(*np.split(x, 4))
    for k in range(steps):
        k1 = rate(x)
        k2 = rate(x + step / 2 * k1)
        k3 = rate(x + step / 2 * k2)
        k4 = rate(x + step * k3)
        x = x + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        torques[k + 1] = closed.spring_torques(*np.split(x, 4))
    at = np.argmax(np.abs(torques), axis=0)
    r = transmission_matrix(params.actuators, params.joint_names)
    jump = r @ (impact.joint_rates_after - impact.joint_rates_before)
    k_jm = np.array([a.stiffness * a.drive.rotor_inertia for a in params.actuators])
    return TouchdownLoad(joint_names=tuple(params.joint_names), impact=impact, spring_torque_before=tau_before,
                         spring_torque_after=torques[0].copy(), peak_spring_torque=torques[at, np.arange(n)],
                         peak_time=times[at], single_drive_estimate=np.abs(tau_before) + np.abs(jump) * np.sqrt(k_jm),
                         rigid_gearbox_impulse=rigid.gearbox_impulses, times=times, spring_torques=torques,
                         gearbox_peak_torque=np.array([a.drive.gearbox.peak_torque if a.drive.gearbox is not None
                                                       else np.inf for a in params.actuators]))
