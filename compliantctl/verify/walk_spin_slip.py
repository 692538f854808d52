"""How far the soles of a walk would turn where its welded run reports them spinning in double support.

The hybrid simulator holds a sole rigidly and reports a ``spin`` where its yaw moment leaves what
friction over it holds (:mod:`compliantctl.contact.wrench_cone`). In double support that moment
is the closed chain's internal twist, which a real sole relieves by turning: this module
estimates the turn along the run with the play operator of :mod:`compliantctl.contact.spin_slip`,
through the chain's twist stiffness K_yaw (:func:`compliantctl.legs.closure_stiffness.sole_twist_stiffness`)
from the sole plan's torque map T at the pattern's phase τ(t) and the drives' tangent stiffness
at the pattern's spring torques in series with their motors under the walk's servo
(:mod:`compliantctl.legs.servo_stiffness`), the softest over 0.05 … 200 Hz: a turn relieved
through the servo's yielding motors needs that much more, and the integrators' later return of
the motors only relieves the sole further. Both soles turn relative to each other through
the same chain, so each is estimated with the same K and its own limits; the relief one sole's
turn brings the other is not credited (each estimate is the larger). A sole's contact starts
afresh at each double support (single support: no estimate; a stance sole's spin there is a
real one, and its samples reset the estimate).
"""

from __future__ import annotations

import numpy as np

from ..contact import SolePolygon, YawSlip, contact_wrench_cone, spin_slip_of_wrenches
from ..hybrid.support_split import SolePlan
from ..legs.servo_stiffness import DEFAULT_BAND, twist_stiffness_series

__all__ = ["twist_stiffness_along", "walk_spin_slips"]


def twist_stiffness_along(plan: SolePlan, pattern, params, *, servo=None, band=DEFAULT_BAND,
                          stride: int = 4) -> np.ndarray:
    """K_yaw at each of the plan's samples (module docstring) [N m/rad].

    Parameters
    ----------
    plan : SolePlan
        Its ``torque_map`` T (N, n, 6) at the pattern's samples.
    pattern : PatternTrajectory
        Its ``gearbox_torques`` (N, n) [N m] (the drives' stiffness there), the plant's joint order.
    params : compliantctl.legs.linearize.LegsParams
        The legs (their actuators).
    servo : tuple (DiscreteController, ndarray, ndarray or None), optional
        (SI) The servo, its measurements' sensitivity to the motor angles and their feedthrough
        (:func:`compliantctl.legs.servo_stiffness.twist_stiffness_series`); without it the
        motors are held (the gears alone).
    band : sequence of float, optional
        Frequencies [Hz] (default 0.05 … 200 Hz, 9 points).
    stride : int, optional
        With a servo, K_yaw is computed every ``stride`` samples (default 4: 20 ms of a 5 ms
        pattern) and interpolated between [-].

    Returns
    -------
    ndarray, shape (N,)
        [N m/rad] (``inf`` where T is rank-deficient).
    """
    names = tuple(params.joint_names)
    cols = [tuple(pattern.joint_names).index(j) for j in names]
    torques = np.asarray(pattern.gearbox_torques, dtype=float)[:, cols]
    return twist_stiffness_series(plan.torque_map, torques, params, servo=servo, band=band, stride=stride)


def walk_spin_slips(run, plan: SolePlan, stiffness: np.ndarray, pattern_time: np.ndarray, sole: SolePolygon,
                    mu: float) -> tuple[YawSlip, YawSlip]:
    """The right and the left sole's quasi-static turn over a hybrid walk's double supports (module docstring).

    Parameters
    ----------
    run : HybridRun
        Its ``time``, ``right_force`` / ``right_moment`` / ``left_force`` / ``left_moment`` (each
        sole's axes, about its origin; NaN off the ground).
    plan : SolePlan
        The sole plan (its ``time``, the pattern's samples).
    stiffness : ndarray, shape (len(plan.time),)
        K_yaw at the plan's samples [N m/rad] (:func:`twist_stiffness_along`).
    pattern_time : ndarray, shape (len(run.time),)
        τ(t) at the run's samples [s].
    sole : SolePolygon
        Both soles' polygon [m].
    mu : float
        Friction coefficient [-].

    Returns
    -------
    tuple of YawSlip
        Right, left: the turn [rad], the relieved moment [N m], the path and the largest turn.
    """
    rf, lf = np.asarray(run.right_force, float), np.asarray(run.left_force, float)
    with np.errstate(invalid="ignore"):
        double = np.isfinite(rf[:, 2]) & np.isfinite(lf[:, 2]) & (rf[:, 2] > 0) & (lf[:, 2] > 0)
    k = np.interp(np.asarray(pattern_time, float), np.asarray(plan.time, float), np.asarray(stiffness, float))
    k = np.where(np.isnan(k), np.inf, k)   # interp between an inf and a finite K: rigid there
    cone = contact_wrench_cone(sole, mu)
    return tuple(spin_slip_of_wrenches(run.time, force, moment, cone, k, held=double)
                 for force, moment in ((run.right_force, run.right_moment), (run.left_force, run.left_moment)))
