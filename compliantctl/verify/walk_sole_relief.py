"""How far the soles of a walk would turn, slide or tilt where its welded run reports them spinning, slipping or rolling in double support.

The hybrid simulator holds a sole rigidly and reports a ``spin``, ``slip`` or ``rotation`` where
its wrench leaves what friction and the sole's outline hold (:mod:`compliantctl.contact.wrench_cone`).
In double support the excess is the closed chain's internal wrench, which a real sole relieves
by moving: this module estimates each sole's turn about its normal (the play operator of
:mod:`compliantctl.contact.spin_slip`), its slide in its plane (the play operator on the friction
disk) and its tilt about an edge (elastic: :mod:`compliantctl.contact.slide_tilt`) along the run,
through the chain's stiffness against that motion with the other components held
(:func:`compliantctl.legs.closure_stiffness.sole_motion_stiffness`,
:func:`~compliantctl.legs.closure_stiffness.sole_shear_stiffness`). The chain's compliance is
C = Tᵀ K_j⁻¹ T from the sole plan's torque map T at the pattern's phase τ(t) (the left sole's
wrench, the right sole welded) and the drives' tangent stiffness at the pattern's spring torques in
series with their motors under the walk's servo (:mod:`compliantctl.legs.servo_stiffness`), the
softest over 0.05 … 200 Hz: a motion relieved through the servo's yielding motors needs that much
more, and the integrators' later return of the motors only relieves the sole further.

The motion of either sole relative to the ground is a motion of the left sole relative to the
right one: the left sole's own turn is the screw e_z at its origin, the right sole's turn the
rotation about the vertical through the right sole's origin, each edge's tilt the rotation about
that edge's line (the planned offset of the soles; the soles' axes parallel, a straight walk), a
slide a translation (the same for both). The relief one sole's motion brings the other sole is not
credited (each estimate is the larger). A sole's contact starts afresh at each double support
(single support: no estimate; a stance sole's spin, slip or roll there is a real one, and its
samples reset the estimate).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..contact import (EdgeTilt, SolePolygon, SoleSlide, YawSlip, contact_wrench_cone, slide_of_wrenches,
                       spin_slip_of_wrenches, tilt_of_wrenches)
from ..hybrid.support_split import SolePlan
from ..legs.closure_stiffness import rotation_screw
from ..legs.servo_stiffness import DEFAULT_BAND, closure_stiffness_series

__all__ = ["ClosureStiffnessAlong", "closure_stiffness_along", "SoleRelief", "walk_sole_reliefs"]


@dataclass(frozen=True, eq=False)
class ClosureStiffnessAlong:
    """The chain's stiffness against each sole's motions at the sole plan's samples (module docstring).

    Attributes
    ----------
    time : ndarray, shape (N,)
        The plan's sample times [s].
    shear : ndarray, shape (N,)
        K_t, against a slide of either sole [N/m].
    twist : ndarray, shape (N, 2)
        Against the right and the left sole's turn about its normal [N m/rad].
    tilt : ndarray, shape (N, 2, E)
        Against the right and the left sole's rotation about each of its edges [N m/rad].
    """

    time: np.ndarray
    shear: np.ndarray
    twist: np.ndarray
    tilt: np.ndarray


def _sole_screws(sole: SolePolygon, origins: np.ndarray) -> np.ndarray:
    """(N, 1 + E, 6): the turn about the normal and the rotation about each edge of a sole whose origin is
    ``origins`` (N, 3) from the left sole's."""
    pts = np.asarray(sole.vertices, dtype=float)
    sides = np.roll(pts, -1, axis=0) - pts
    axes = np.vstack([[0.0, 0.0, 1.0], np.column_stack([sides, np.zeros(len(sides))])])
    points = np.vstack([np.zeros(3), np.column_stack([pts, np.zeros(len(pts))])])      # the sole's own frame
    return rotation_screw(origins[:, None, :] + points[None, :, :], axes[None, :, :])


def closure_stiffness_along(plan: SolePlan, pattern, params, sole: SolePolygon, *, servo=None, band=DEFAULT_BAND,
                            stride: int = 4) -> ClosureStiffnessAlong:
    """The chain's stiffness against each sole's turn, slide and tilts at each of the plan's samples (module docstring).

    Parameters
    ----------
    plan : SolePlan
        Its ``torque_map`` T (N, n, 6) and ``sole_offset`` (the right sole's origin minus the
        left's) at the pattern's samples.
    pattern : PatternTrajectory
        Its ``gearbox_torques`` (N, n) [N m] (the drives' stiffness there), the plant's joint order.
    params : compliantctl.legs.linearize.LegsParams
        The legs (their actuators).
    sole : SolePolygon
        Both soles' outline [m].
    servo : tuple (DiscreteController, ndarray, ndarray or None), optional
        (SI) The servo, its measurements' sensitivity to the motor angles and their feedthrough
        (:func:`compliantctl.legs.servo_stiffness.closure_stiffness_series`); without it the
        motors are held (the gears alone).
    band : sequence of float, optional
        Frequencies [Hz] (default 0.05 … 200 Hz, 9 points).
    stride : int, optional
        With a servo, the stiffness is computed every ``stride`` samples (default 4: 20 ms of a
        5 ms pattern) and interpolated between [-].

    Returns
    -------
    ClosureStiffnessAlong
        [N/m, N m/rad] (``inf`` where T is rank-deficient).
    """
    names = tuple(params.joint_names)
    cols = [tuple(pattern.joint_names).index(j) for j in names]
    torques = np.asarray(pattern.gearbox_torques, dtype=float)[:, cols]
    offsets = np.asarray(plan.sole_offset, dtype=float)
    edges = sole.edge_count
    screws = np.concatenate([_sole_screws(sole, offsets), _sole_screws(sole, np.zeros_like(offsets))], axis=1)
    shear, motion = closure_stiffness_series(plan.torque_map, torques, params, screws, servo=servo, band=band,
                                             stride=stride)
    right, left = motion[:, :1 + edges], motion[:, 1 + edges:]
    return ClosureStiffnessAlong(time=np.asarray(plan.time, dtype=float), shear=shear,
                                 twist=np.column_stack([right[:, 0], left[:, 0]]),
                                 tilt=np.stack([right[:, 1:], left[:, 1:]], axis=1))


@dataclass(frozen=True, eq=False)
class SoleRelief:
    """One sole's estimated motion over a walk's double supports (module docstring).

    Attributes
    ----------
    spin : YawSlip
        The turn about its normal [rad] (:mod:`compliantctl.contact.spin_slip`).
    slide : SoleSlide
        The slide in its plane [m] (:mod:`compliantctl.contact.slide_tilt`).
    tilt : EdgeTilt
        The tilt about its edges [rad] and the lift of its rim [m].
    """

    spin: YawSlip
    slide: SoleSlide
    tilt: EdgeTilt


def walk_sole_reliefs(run, stiffness: ClosureStiffnessAlong, pattern_time: np.ndarray, sole: SolePolygon,
                      mu: float) -> tuple[SoleRelief, SoleRelief]:
    """The right and the left sole's quasi-static turn, slide and tilt over a hybrid walk's double supports.

    Parameters
    ----------
    run : HybridRun
        Its ``time``, ``right_force`` / ``right_moment`` / ``left_force`` / ``left_moment`` (each
        sole's axes, about its origin; NaN off the ground).
    stiffness : ClosureStiffnessAlong
        At the plan's samples (:func:`closure_stiffness_along`).
    pattern_time : ndarray, shape (len(run.time),)
        τ(t) at the run's samples [s].
    sole : SolePolygon
        Both soles' polygon [m].
    mu : float
        Friction coefficient [-].

    Returns
    -------
    tuple of SoleRelief
        Right, left.
    """
    rf, lf = np.asarray(run.right_force, float), np.asarray(run.left_force, float)
    with np.errstate(invalid="ignore"):
        double = np.isfinite(rf[:, 2]) & np.isfinite(lf[:, 2]) & (rf[:, 2] > 0) & (lf[:, 2] > 0)
    tau = np.asarray(pattern_time, float)

    def at_run(values: np.ndarray) -> np.ndarray:
        k = np.interp(tau, stiffness.time, values)
        return np.where(np.isnan(k), np.inf, k)   # between an inf and a finite K: rigid there
    cone = contact_wrench_cone(sole, mu)
    shear = at_run(stiffness.shear)
    out = []
    for side, (force, moment) in enumerate(((run.right_force, run.right_moment), (run.left_force, run.left_moment))):
        spin = spin_slip_of_wrenches(run.time, force, moment, cone, at_run(stiffness.twist[:, side]), held=double)
        slide = slide_of_wrenches(run.time, force, mu, shear, held=double)
        tilt_k = np.column_stack([at_run(col) for col in stiffness.tilt[:, side].T])
        tilt = tilt_of_wrenches(run.time, force, moment, sole, tilt_k, held=double)
        out.append(SoleRelief(spin=spin, slide=slide, tilt=tilt))
    return tuple(out)
