"""The closing sole's planned ground wrench along a pattern: the reference of an internal-wrench loop.

In double support the joint-angle references fix the motion and so the total ground wrench,
but not how the two welded soles share it: six internal components (squeeze, shear, twist,
normal force traded for a moment) are left to the drives
(:mod:`compliantctl.legs.wrench_split`). A servo that also tracks the closing sole's wrench
outputs (``<sole>_fx`` … ``<sole>_mz`` of :mod:`compliantctl.legs.linearize`, measured by a
force/torque sensor) needs their reference; this module plans it from the pattern:

1. the motion the joint references play, θ(t) = θ₀ + θ_p(t) − θ_p(t₀) (the operating point's
   angles plus the pattern's motion from its first sample, as
   :mod:`~compliantctl.verify.scenarios.joint_trajectory` plays them), the chain closed exactly
   and the stance sole welded (:func:`~compliantctl.verify.checks.contact_zmp.welded_motion`:
   central differences for the rates);
2. its total ground wrench, the free-flyer inverse dynamics
   (:func:`~compliantctl.walking.multibody.contact_wrench`);
3. the closing sole's share by the lever rule about the ZMP
   (:func:`~compliantctl.legs.wrench_split.lever_split`: no squeeze, each centre of pressure
   within the ZMP's distance of the line of the soles' centres);
4. the ZMP's fore-aft offset from that line shared so that both soles resist the same tipping
   moment (:func:`equalise_tipping_capacity`): the lighter sole's centre of pressure aimed nearer
   its centre, the heavier given more of the moment (the total wrench is the lever split's;
   ``offset_sharing`` also offers the share by load, :func:`share_offset_by_load`, and the plain
   lever rule);
5. minus the operating point's closing wrench (``closing_wrench``: the model's outputs are
   deviations from it), blended in from zero over the first :data:`BLEND_TIME` of the pattern
   (a quintic smoothstep, while the pattern still stands: a step at t₀ would jolt the soles).

Why (docs/contact.md, "The whole pattern"): the loop's moment errors are internal moments,
about equal and opposite on the two soles (the motion fixes their sum), and a moment error e
moves a sole's centre of pressure by e/f_z; by the lever rule both centres of pressure share the
ZMP's offset D, so the lighter sole's margin is the first spent. A sole carrying f_i with its
centre of pressure x_i from its centre tips under a moment error of f_i (L − |x_i|), L its half
length; equal on both soles, the smaller of the two is the largest any split gives
(F (L − |D|)/2 each). On the dance at the fore-aft reversals (D = 30–37 mm, f_c = 59 N,
f_s = 96 N planned) that is 2.6–3.1 N m, the size of the loop's measured m_y jolts there (up
to 2.2 N m, with the normal force's); 65 ms after the reversal of 4.125 s (D = 30 mm) the left
sole is aimed 11.7 mm ahead of its centre, against 18.7 mm shared by load
(β_i = F f_i/(f_c² + f_s²), which equalises the margins M − o_i − e/f_i only for one error
e = D F f_c f_s/(f_c² + f_s²)) and the lever rule's 29.7 mm. On equal loads both are the lever
rule.

At rest this is the lever split of the standing weight: the least-‖τ‖ split of the operating
point (on the cCub double-support legs a 14.8 N lateral squeeze and ±21.5 N m of yaw) is what
the loop removes.
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..legs.linearize import WRENCH_COMPONENTS
from ..legs.support import welded_configuration
from ..legs.wrench_split import lever_split
from ..walking.multibody import contact_wrench
from ..walking.patterns import FootGeometry
from .checks.contact_zmp import welded_motion
from .scenarios.joint_trajectory import JointTrajectory

__all__ = ["closing_wrench_outputs", "equalise_tipping_capacity", "planned_closing_wrench", "share_offset_by_load",
           "with_planned_wrench", "BLEND_TIME", "OFFSET_SHARINGS"]

#: The ways :func:`planned_closing_wrench` shares the ZMP's fore-aft offset between the soles.
OFFSET_SHARINGS = ("capacity", "load", "lever")

#: How long the reference takes to go from the operating point's split to the lever split [s]
#: (the shipped dance stands for 1 s before it moves; 0.5 s is well inside the wrench loop's
#: reach, whose integrators act at about 1 Hz).
BLEND_TIME = 0.5


class _PlayedMotion(dict):
    """The played joint angles as the run-like mapping :func:`welded_motion` reads (``time`` and ``theta_<joint>``)."""

    def __init__(self, time: np.ndarray, columns: dict[str, np.ndarray]):
        super().__init__(columns)
        self.time = time


def closing_wrench_outputs(model: Any) -> tuple[str, ...]:
    """The closing sole's wrench outputs of a double-support legs model, or () otherwise.

    Parameters
    ----------
    model : CompliantModel
        Any plant model.

    Returns
    -------
    tuple of str
        ``<closing sole>_fx`` … ``<closing sole>_mz`` (forces [N], moments [N m]) for a
        double-support :class:`~compliantctl.legs.model.LegsModel`; empty for any other model.
    """
    support = getattr(getattr(model, "params", None), "support", None)
    closing = getattr(support, "closing_frame", None)
    return tuple(f"{closing}_{c}" for c in WRENCH_COMPONENTS) if closing else ()


def _checked_loads(split: np.ndarray, total_normal_force: np.ndarray, caller: str) -> tuple[np.ndarray, np.ndarray]:
    """The closing and stance soles' normal forces f_c, f_s = F − f_c [N], refusing a share outside [0, F]."""
    total = np.asarray(total_normal_force, dtype=float)
    fc = split[:, 2]
    bad = np.flatnonzero(~((fc >= 0) & (fc <= total * (1 + 1e-12))))
    if bad.size:
        k = int(bad[0])
        raise ParameterError(f"{caller}: at sample {k} the closing sole carries {fc[k]:.6g} N of a "
                             f"total normal force of {total[k]:.6g} N; expected 0 <= share <= total (the lever "
                             "split of a wrench that presses on the ground)")
    return fc, np.maximum(total - fc, 0.0)


def _scaled_offset(split: np.ndarray, beta: np.ndarray, center_offset: float) -> np.ndarray:
    """``split`` with its centre of pressure moved to centre + β (lever CoP − centre); forces kept, twist kept."""
    fc = split[:, 2]
    safe = np.where(fc > 0, fc, 1.0)
    dx = (beta - 1.0) * (-split[:, 4] / safe - center_offset)
    dy = (beta - 1.0) * (split[:, 3] / safe)
    out = split.copy()
    out[:, 3] += fc * dy
    out[:, 4] -= fc * dx
    out[:, 5] += dx * split[:, 1] - dy * split[:, 0]
    return out


def share_offset_by_load(split: np.ndarray, total_normal_force: np.ndarray, center_offset: float) -> np.ndarray:
    """The closing sole's wrench with the ZMP's offset shared by load instead of equally (see the module).

    The lever rule puts both centres of pressure at the same offset from their soles' centres (the
    ZMP's offset from the line of the centres). Here the closing sole's offset is scaled by
    β_c = F f_c/(f_c² + f_s²), F the total normal force, f_c the closing sole's and f_s = F − f_c the
    stance sole's; the stance sole, carrying the rest of the same total, gets β_s = F f_s/(f_c² + f_s²).
    The forces are unchanged; the moments follow the moved centre of pressure.

    Parameters
    ----------
    split : ndarray, shape (n, 6)
        The closing sole's lever split [f; m] (:func:`~compliantctl.legs.wrench_split.lever_split`):
        force [N] and moment about its origin [N m] in its own axes, f_z > 0.
    total_normal_force : ndarray, shape (n,)
        The total ground normal force F [N] (0 <= f_z of ``split`` <= F). Where one sole carries it
        all the lever split is kept (β_c = 1 when f_s = 0; nothing to move when f_c = 0).
    center_offset : float
        How far the sole's centre lies ahead of its frame's origin [m].

    Returns
    -------
    ndarray, shape (n, 6)
        The closing sole's wrench [N, N m] with its centre of pressure at centre + β_c (lever CoP −
        centre), the same components as ``split``.

    Raises
    ------
    ParameterError
        A closing sole's normal force below 0 or above the total at some sample (naming it).

    Examples
    --------
    >>> import numpy as np
    >>> lever = np.array([[0.0, 0.0, 50.0, 0.0, -50.0 * 0.05, 0.0]])   # 50 N, CoP 30 mm ahead of the centre
    >>> round(float(share_offset_by_load(lever, np.array([150.0]), 0.02)[0, 4]), 9)   # beta_c = 0.6: 18 mm
    -1.9
    """
    split = np.asarray(split, dtype=float)
    fc, fs = _checked_loads(split, total_normal_force, "share_offset_by_load")
    loaded = fc > 0
    beta = np.ones_like(fc)  # where the closing sole carries nothing its wrench is zero and stays so
    beta[loaded] = (fc + fs)[loaded] * fc[loaded] / (fc[loaded] ** 2 + fs[loaded] ** 2)
    return _scaled_offset(split, beta, center_offset)


def equalise_tipping_capacity(split: np.ndarray, total_normal_force: np.ndarray, center_offset: float,
                              half_length: float) -> np.ndarray:
    """The closing sole's wrench with the ZMP's fore-aft offset shared so both soles resist the same tipping moment.

    A moment error e on a sole carrying f moves its centre of pressure by e/f, so the moment that tips sole i
    over the edge its centre of pressure lies towards is its capacity c_i = f_i (L − |x_i|), L the half length
    and x_i the centre of pressure's fore-aft offset from the sole's centre. The two offsets must give the
    total's moment, f_c x_c + f_s x_s = F D (D the ZMP's offset from the line of the centres: the lever rule's
    common offset). With both offsets on D's side c_c + c_s = F (L − |D|) whatever the split, so the largest
    smaller capacity is the equal one, c = F (L − |D|)/2: the lighter sole l gets
    |x_l| = L − (L − |D|) F/(2 f_l), clipped to [0, |D|] (0: it sits at its centre, the heavier carries all
    of F D; |D|: the lever rule, on equal loads or where the ZMP lies past the edges), and the heavier the
    rest. The whole offset vector (its small lateral part too) is scaled by β = x/D; the forces and the twist
    about the centre of pressure are the lever split's.

    Parameters
    ----------
    split : ndarray, shape (n, 6)
        The closing sole's lever split [f; m] (:func:`~compliantctl.legs.wrench_split.lever_split`):
        force [N] and moment about its origin [N m] in its own axes.
    total_normal_force : ndarray, shape (n,)
        The total ground normal force F [N] (0 <= f_z of ``split`` <= F). Where one sole carries it
        all the lever split is kept.
    center_offset : float
        How far the sole's centre lies ahead of its frame's origin [m].
    half_length : float
        L, the distance from the sole's centre to its toe and heel [m] (half the sole's length).

    Returns
    -------
    ndarray, shape (n, 6)
        The closing sole's wrench [N, N m], the same components as ``split``.

    Raises
    ------
    ParameterError
        A closing sole's normal force below 0 or above the total at some sample (naming it), or
        ``half_length`` not positive.

    Examples
    --------
    >>> import numpy as np
    >>> lever = np.array([[0.0, 0.0, 50.0, 0.0, -50.0 * 0.05, 0.0]])   # 50 N, CoP 30 mm ahead of the centre
    >>> cap = equalise_tipping_capacity(lever, np.array([150.0]), 0.02, 0.07)   # c = 150 (0.04)/2 = 3 N m
    >>> round(float(-cap[0, 4] / cap[0, 2] - 0.02), 9)   # 0.07 - 3/50: 10 mm ahead of its centre
    0.01
    """
    if not half_length > 0:
        raise ParameterError(f"equalise_tipping_capacity: half_length {half_length!r} m; expected > 0 "
                             "(half the sole's length)")
    split = np.asarray(split, dtype=float)
    fc, fs = _checked_loads(split, total_normal_force, "equalise_tipping_capacity")
    total = fc + fs
    safe = np.where(fc > 0, fc, 1.0)
    reach = np.abs(-split[:, 4] / safe - center_offset)  # |D|, the lever rule's common fore-aft offset
    beta = np.ones_like(fc)
    both = (fc > 0) & (fs > 0) & (reach > 0)
    light = np.minimum(fc, fs)
    x_light = np.clip(half_length - (half_length - reach) * total / (2.0 * np.where(both, light, 1.0)), 0.0, reach)
    beta_light = np.where(both, x_light / np.where(both, reach, 1.0), 1.0)
    beta_heavy = (total - light * beta_light) / np.where(both, total - light, 1.0)
    beta[both] = np.where(fc <= fs, beta_light, beta_heavy)[both]
    return _scaled_offset(split, beta, center_offset)


def planned_closing_wrench(trajectory: JointTrajectory, model: Any, *, foot: FootGeometry | None = None,
                           offset_sharing: str = "capacity") -> np.ndarray:
    """The closing sole's wrench the pattern plans, minus the operating point's (see the module).

    Parameters
    ----------
    trajectory : JointTrajectory
        The pattern's joint angles [rad] at equally spaced samples (every joint of ``model``).
    model : LegsModel
        A double-support legs plant: engine, operating point, stance and closing soles.
    foot : FootGeometry, optional
        The sole rectangle; its ``center_offset`` [m] places each sole's centre for the lever
        rule (default :class:`~compliantctl.walking.patterns.FootGeometry`'s 0.02 m).
    offset_sharing : {"capacity", "load", "lever"}, optional
        How the ZMP's fore-aft offset from the line of the soles' centres is shared:
        ``"capacity"`` (the default) so both soles resist the same tipping moment
        (:func:`equalise_tipping_capacity`, the sole's half length from ``foot``); ``"load"`` in
        proportion to the loads (:func:`share_offset_by_load`); ``"lever"`` the plain lever rule,
        both centres of pressure at the ZMP's offset.

    Returns
    -------
    ndarray, shape (n, 6)
        b(t) (λ(t) − λ₀) per sample, b the blend from 0 to 1 over :data:`BLEND_TIME`:
        force [N] and moment about the closing sole's origin [N m], in the closing sole's axes
        (the order of :func:`closing_wrench_outputs`).
    """
    if offset_sharing not in OFFSET_SHARINGS:
        raise ParameterError(f"planned_closing_wrench: offset_sharing {offset_sharing!r}; expected one of "
                             f"{', '.join(OFFSET_SHARINGS)}")
    foot = foot or FootGeometry()
    joints = tuple(model.joint_names)
    angles = np.asarray(trajectory.angles, dtype=float)
    column = {j: k for k, j in enumerate(trajectory.joint_names)}
    played = _PlayedMotion(np.asarray(trajectory.time, dtype=float),
                           {f"theta_{j}": angles[:, column[j]] - angles[0, column[j]] for j in joints})
    motion = welded_motion(played, model)
    engine = model.params.engine()
    wrench = [contact_wrench(engine, q, v, a) for q, v, a in
              zip(motion.configurations, motion.velocities, motion.accelerations)]
    force = np.array([f for f, _ in wrench])
    moment = np.array([m for _, m in wrench])
    support = model.params.support
    q0 = welded_configuration(engine, np.asarray(model.operating_point.joint_angles, dtype=float),
                              support.stance_frame)
    rot, pos = engine.frame_placement(q0, support.closing_frame)
    planned = lever_split(force, moment, rot, pos, center_offset=foot.center_offset)
    if offset_sharing == "capacity":
        planned = equalise_tipping_capacity(planned, force[:, 2], foot.center_offset, foot.length / 2)
    elif offset_sharing == "load":
        planned = share_offset_by_load(planned, force[:, 2], foot.center_offset)
    s = np.clip((motion.time - motion.time[0]) / BLEND_TIME, 0.0, 1.0)
    blend = s ** 3 * (10.0 - 15.0 * s + 6.0 * s ** 2)
    return blend[:, None] * (planned - np.asarray(model.operating_point.closing_wrench, dtype=float))


def with_planned_wrench(trajectory: JointTrajectory, model: Any, outputs: tuple[str, ...], *,
                        foot: FootGeometry | None = None, offset_sharing: str = "capacity") -> JointTrajectory:
    """``trajectory`` with the planned closing-sole wrench as reference columns for ``outputs``.

    Parameters
    ----------
    trajectory : JointTrajectory
        The pattern's joint trajectory.
    model : LegsModel
        The double-support legs plant the scenario runs on.
    outputs : tuple of str
        The wrench outputs the controller tracks (a subset of :func:`closing_wrench_outputs`);
        none: ``trajectory`` is returned unchanged.
    foot : FootGeometry, optional
        The sole rectangle (see :func:`planned_closing_wrench`).
    offset_sharing : {"capacity", "load", "lever"}, optional
        How the ZMP's offset is shared (see :func:`planned_closing_wrench`).

    Returns
    -------
    JointTrajectory
        The same samples with ``wrench_outputs = outputs`` and their planned deviations [N, N m].
    """
    names = closing_wrench_outputs(model)
    wanted = tuple(o for o in outputs if o in names and o not in trajectory.wrench_outputs)
    if not wanted:
        return trajectory
    planned = planned_closing_wrench(trajectory, model, foot=foot, offset_sharing=offset_sharing)
    return replace(trajectory, wrench_outputs=wanted, wrenches=planned[:, [names.index(o) for o in wanted]])
