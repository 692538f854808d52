"""Would the welded feet of a legs run have held? Each sole's ground wrench against its sole and μ.

Verification welds the stance sole (and, in double support, closes the chain at the other sole),
so a run never falls, whatever its controller does. This check asks what the welds carried: at
every sample it rebuilds the multibody motion (q, v, a) of the run
(:func:`~compliantctl.verify.checks.contact_zmp.welded_motion`, the same motion the ZMP check
uses) and splits the ground wrench between the feet, then judges each sole's wrench with the
contact room's conditions (:func:`~compliantctl.contact.welded.welded_contact_events`: normal
force ≥ 0, centre of pressure inside the sole, tangential force inside the friction cone μ f_z).
Each break is reported with its time (located between the samples), the foot and the cause:
the foot would have lifted, rotated about an edge or slid.

**The split.** The free-flyer inverse dynamics f = RNEA(q, v, a) is what the joints and the
ground supply together, f = Sᵀτ + J_sᵀλ_s + J_cᵀλ_c (λ the soles' wrenches in their own axes,
about their origins; J their LOCAL Jacobians). Projected on the welded chain's tangent space
(N_1 of :func:`~compliantctl.legs.support.stance_basis`, J_s N_1 = 0) it leaves

.. math::

    N_1^T f - \\tau = J_2^T \\lambda_c, \\qquad J_2 = J_c N_1 ,

- **single support**: no closing foot; the stance sole carries the whole ground wrench, the
  first six rows of f (:func:`~compliantctl.walking.multibody.contact_wrench`; the welded
  stance sole is the world frame);
- **double support**: with the total alone the split between two welded feet is statically
  indeterminate (six internal components: the feet squeezing or twisting against each other),
  but the run knows its joint torques, τ = Rᵀτ_s − b∘θ' + τ_L (the spring torques, the
  bearings' damping, the load torques ``tau_L_<joint>``), and with them the closing foot's
  wrench is the constraint force of the closed chain: the least-squares solution of the n
  equations above (6 unknowns; exact for a consistent motion — the residual is reported as
  ``split_residual``). The simulation logs its dependent joints and spring torques on the
  linear closure; the motion is rebuilt on the exact closure and the spring torques evaluated
  again there on the run's own spring laws (:func:`run_joint_torques`), which brings the
  residual of the dance of ``designs/ccub-dance-tracking.toml`` from 8.9 N m (logged signals)
  to a median of 0.004 N m (at the run's two ends the rates are one-sided, the acceleration
  zero, and the residual larger). The split is most sensitive to torque errors in the direction of
  the closure Jacobian's smallest singular value (at the cCub double-support posture 0.033 m,
  mostly the feet's lateral squeeze and opposite yaw), so a residual r there bounds that
  component only to about r / 0.033 m. The stance foot carries the rest of the total. This is
  the split the simulation itself makes (:mod:`compliantctl.verify.legs.double_support`
  eliminates the same multiplier), and at rest it is the operating point's ``closing_wrench``.
  Where the closure is redundant (rank 5, a symmetric posture without hip yaw) the component
  no joint torque determines is set to zero (minimum norm).

The yaw moment m_z is judged against what friction over the sole holds beside its force and
centre of pressure (the sole's contact wrench cone, :mod:`compliantctl.contact.wrench_cone`: a
``spin``); in double support each sole's spins also come with the turn about its normal that
would relieve them through the closed chain's twist stiffness (:mod:`compliantctl.contact.spin_slip`,
:mod:`compliantctl.legs.closure_stiffness`), which the spec's ``max_spin_slip`` may accept.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping

import numpy as np

from ...contact.events import ContactEvent
from ...contact.sole import SolePolygon, check_friction_coefficient
from ...contact.welded import welded_contact_events
from ...contact.spin_slip import YawSlip, spin_slip_of_wrenches
from ...contact.wrench_cone import contact_wrench_cone
from ...errors import ScenarioError
from ...legs.actuators import transmission_matrix
from ...legs.servo_stiffness import twist_stiffness_series
from ...legs.support import closure_jacobian, stance_basis
from ...walking.multibody import contact_wrench
from ...walking.patterns import FootGeometry
from .contact_zmp import WeldedMotion, welded_motion

__all__ = ["SoleWrenches", "sole_wrenches", "run_joint_torques", "FootContact", "foot_contact", "FootContactMetrics",
           "foot_contact_metrics"]


@dataclass(frozen=True)
class SoleWrenches:
    """The ground wrench on each welded sole at one instant, in that sole's frame.

    Attributes
    ----------
    stance : tuple of ndarray
        (force [N], moment about the sole frame's origin [N m]) of the stance sole, shapes (3,).
    closing : tuple of ndarray or None
        The same for the closing sole in double support; None in single support.
    residual : float
        Largest |J_2ᵀ λ_c − (N_1ᵀ f − τ)| [N m] of the split (0 in single support).
    closure_jacobian : ndarray, shape (6, n_joints), or None
        J_2, the closing sole's twist per joint rate (None in single support): τ = … − J_2ᵀ λ_c,
        so −J_2ᵀ is the torque map of :mod:`compliantctl.legs.closure_stiffness`.
    """

    stance: tuple[np.ndarray, np.ndarray]
    closing: tuple[np.ndarray, np.ndarray] | None
    residual: float
    closure_jacobian: np.ndarray | None = None


def sole_wrenches(engine, q, v, a, support, *, joint_torques=None) -> SoleWrenches:
    """Split the ground wrench of one instant of a welded motion between the soles (see the module).

    Parameters
    ----------
    engine : PinocchioEngine
        The legs with a free-floating base.
    q : ndarray, shape (nq,)
        A welded configuration (the stance sole at the world origin, world axes).
    v, a : ndarray, shape (nv,)
        Its velocity and acceleration (base twist in base axes, joint rates) [m/s, rad/s; m/s^2, rad/s^2].
    support : Support
        The support mode (:class:`~compliantctl.legs.support.Support`): its stance sole, and in
        double support the sole closing the chain.
    joint_torques : ndarray, shape (n_joints,), optional
        τ [N m] acting on the joints (required in double support).

    Returns
    -------
    SoleWrenches
        Each sole's force [N] and moment [N m] in its own frame, and the split's residual [N m].

    Raises
    ------
    ScenarioError
        A closing sole without joint torques.
    """
    force, moment = contact_wrench(engine, q, v, a)  # world axes = the stance sole's frame
    closing_frame = support.closing_frame
    if closing_frame is None:
        return SoleWrenches(stance=(force, moment), closing=None, residual=0.0)
    if joint_torques is None:
        raise ScenarioError("the foot-contact split of double support needs the joint torques")
    n1 = stance_basis(engine, q, support.stance_frame)
    j2 = closure_jacobian(engine, q, support, n1)
    rhs = n1.T @ engine.rnea(q, v, a) - np.asarray(joint_torques, dtype=float)
    lam = np.linalg.lstsq(j2.T, rhs, rcond=1e-10)[0]
    residual = float(np.max(np.abs(j2.T @ lam - rhs)))
    rot, pos = engine.frame_placement(q, closing_frame)
    f_world = rot @ lam[:3]
    m_world = rot @ lam[3:] + np.cross(pos, f_world)
    return SoleWrenches(stance=(force - f_world, moment - m_world), closing=(lam[:3].copy(), lam[3:].copy()),
                        residual=residual, closure_jacobian=j2)


def run_joint_torques(signals, model, motion: WeldedMotion, *, spring_laws: Mapping[str, Any] | None = None
                      ) -> np.ndarray:
    """τ (N, n_joints) [N m] on the joints of a legs run: Rᵀ τ_s − b ∘ θ' + τ_L.

    In double support the simulation logs its spring torques at the deflections of the linear
    closure, δ_lin = c·q; its dynamics use the exact closure's, δ = δ_lin − (R Δθ)_j with Δθ the
    motion's ``closure_correction``. The spring torques are therefore evaluated again at δ: on
    the run's own spring law where it has one (``spring_laws``: the gearbox curve and backlash,
    :meth:`~compliantctl.verify.engine.nonlinear_plant.SpringLaw.torque`, with δ' from the
    logged ``delta_<joint>`` by central differences), else as the linear spring k δ + b δ'
    of the model.

    Parameters
    ----------
    signals : Trajectory
        The run: ``tau_<joint>_total`` (each drive's spring torque with the operating point's
        share [N m]), ``delta_<joint>`` (its deflection [rad]) and, where logged, the load
        torques ``tau_L_<joint>`` [N m].
    model : LegsModel
        The legs plant (its actuators: transmission R and bearing damping b [N m s/rad]).
    motion : WeldedMotion
        The run's motion (θ' from its velocities [rad/s]).
    spring_laws : mapping of str to SpringLaw, optional
        The nonlinear springs of the plant the run integrated, by spring name
        (``NonlinearPlant.springs``); a spring without one is linear.

    Returns
    -------
    ndarray, shape (N, n_joints)
        The joint torques at every sample [N m].

    Raises
    ------
    ScenarioError
        A spring torque or deflection the run does not log.
    """
    params = model.params
    names = tuple(params.joint_names)
    n = motion.time.size
    laws = dict(spring_laws or {})
    springs = {sp.name: sp for sp in model.springs}
    r_mat = transmission_matrix(params.actuators, names)
    moved = motion.closure_correction @ r_mat.T  # R Δθ, per spring
    ts = float(motion.time[1] - motion.time[0]) if n > 1 else 1.0

    def rate(x: np.ndarray) -> np.ndarray:
        return np.gradient(x, ts) if n > 1 else np.zeros_like(x)

    spring = []
    for j, act in enumerate(params.actuators):
        sp = springs[act.joint]
        total = f"{sp.output_name}_total"
        needed = [total] + ([f"delta_{sp.name}"] if np.any(moved[:, j]) else [])
        if total in signals:
            logged = np.asarray(signals[total], dtype=float)
        elif sp.output_name in signals and sp.operating_torque is not None:
            # a run on the linear plant (nonlinear = "none") logs the spring torque as a deviation
            # from the operating point: the total adds the operating torque back
            logged = np.asarray(signals[sp.output_name], dtype=float) + sp.operating_torque
            needed = needed[1:]
        missing = [k for k in needed if k not in signals]
        if missing:
            raise ScenarioError(f"the foot-contact check needs the signals {missing} of the run")
        if np.any(moved[:, j]):
            delta = np.asarray(signals[f"delta_{sp.name}"], dtype=float)
            shift, shift_rate = -moved[:, j], -rate(moved[:, j])
            law = laws.get(sp.name)
            if law is not None:
                delta_rate = rate(delta)
                logged = logged + (law.torque(delta + shift, delta_rate + shift_rate)
                                   - law.torque(delta, delta_rate))
            else:
                logged = logged + sp.stiffness * shift + sp.damping * shift_rate
        spring.append(logged)
    engine = params.engine()
    theta_dot = motion.velocities[:, engine.idx_v]
    damping = np.array([act.joint_damping for act in params.actuators])
    load = np.column_stack([np.asarray(signals[f"tau_L_{j}"], dtype=float) if f"tau_L_{j}" in signals
                            else np.zeros(n) for j in names])
    return np.column_stack(spring) @ r_mat - damping * theta_dot + load


@dataclass(frozen=True)
class FootContact:
    """One welded sole over a run: its margins and the moments it would have come loose.

    Attributes
    ----------
    foot : str
        The sole frame (``r_sole``, ``l_sole``).
    min_normal_force, min_normal_force_time : float
        Smallest f_z [N] (≥ 0 required) and when [s].
    min_cop_margin, min_cop_margin_time : float
        Smallest distance of the centre of pressure inside the sole [m] (negative: outside;
        over the samples with f_z > 0, nan without any) and when [s].
    peak_friction_ratio, peak_friction_ratio_time : float
        Largest √(f_x² + f_y²) / f_z [-] (≤ μ required; over the samples with f_z > 0) and when [s].
    peak_yaw_moment : float
        Largest |m_z| about the sole frame's origin [N m].
    events : tuple of ContactEvent
        Each start of a lift, rotation, slip or spin (:func:`~compliantctl.contact.welded.welded_contact_events`).
    min_yaw_margin, min_yaw_margin_time : float
        Smallest distance of m_z inside the yaw moments friction over the sole holds beside its
        force and centre of pressure [N m] (≥ 0 required; :meth:`~compliantctl.contact.ContactWrenchCone.yaw_limits`;
        over the samples where those limits exist, nan without any) and when [s].
    spin_slip : YawSlip or None
        In double support: the sole's turn about its normal that would relieve its spins through
        the closed chain's twist stiffness (:mod:`compliantctl.contact.spin_slip`) [rad]; None in
        single support (a stance sole's spin there is a real one). Not in the report; its summary is:
    spin_slip_rim_path, spin_slip_max_angle : float
        The distance that turn slides the sole's rim over the run [m] and its largest turn [rad]
        (nan in single support).
    """

    foot: str
    min_normal_force: float
    min_normal_force_time: float
    min_cop_margin: float
    min_cop_margin_time: float
    peak_friction_ratio: float
    peak_friction_ratio_time: float
    peak_yaw_moment: float
    events: tuple[ContactEvent, ...]
    min_yaw_margin: float = float("nan")
    min_yaw_margin_time: float = float("nan")
    spin_slip: YawSlip | None = field(default=None, metadata={"report": False})
    spin_slip_rim_path: float = float("nan")
    spin_slip_max_angle: float = float("nan")


@dataclass(frozen=True)
class FootContactMetrics:
    """The feet of a legs run against their soles and the friction cone.

    Attributes
    ----------
    friction_coefficient : float
        μ [-] of the scenario.
    split : str
        How the ground wrench was split between the feet (the module's two cases).
    split_residual : float
        Largest residual of the double-support split [N m] (0 in single support).
    feet : tuple of FootContact
        Stance sole first.
    sole : tuple of tuple of float
        The sole polygon's vertices (x, y) in the sole frame [m].
    """

    friction_coefficient: float
    split: str
    split_residual: float
    feet: tuple[FootContact, ...]
    sole: tuple[tuple[float, float], ...]

    @property
    def events(self) -> tuple[ContactEvent, ...]:
        """Every foot's events, in time order."""
        return tuple(sorted((e for f in self.feet for e in f.events), key=lambda e: e.time))


def foot_contact(name: str, time, force, moment, sole: SolePolygon, mu: float, *,
                 twist_stiffness=None) -> FootContact:
    """One sole's ground-wrench series judged: margins, their times, and the events.

    Parameters
    ----------
    name : str
        The foot (sole frame) in the result and its events.
    time : array_like, shape (N,)
        Sample times [s], increasing.
    force, moment : array_like, shape (N, 3)
        The ground's force [N] on the foot and its moment about the sole frame's origin [N m],
        in the sole frame.
    sole : SolePolygon
        The sole [m].
    mu : float
        Friction coefficient [-] (≥ 0).
    twist_stiffness : array_like, shape (N,), optional
        In double support: the closed chain's twist stiffness at the sole per sample [N m/rad]
        (:func:`compliantctl.legs.closure_stiffness.sole_twist_stiffness`), for the turn that would
        relieve its spins; none in single support.

    Returns
    -------
    FootContact
        Smallest normal force [N], smallest centre-of-pressure margin [m], peak friction ratio
        [-] with their times [s], peak |m_z| [N m], smallest yaw margin [N m] and its time [s],
        the lift, rotation, slip and spin events, and the turn (with ``twist_stiffness``).
    """
    time = np.asarray(time, dtype=float)
    force, moment = np.asarray(force, dtype=float), np.asarray(moment, dtype=float)
    events = welded_contact_events(time, force, moment, sole, mu, body=name)  # validates the shapes and μ
    fz = force[:, 2]
    k = int(np.argmin(fz))
    pressed = fz > 0
    cop_margin, cop_time = np.nan, np.nan
    ratio, ratio_time = np.nan, np.nan
    yaw_margin, yaw_time = np.nan, np.nan
    cone = contact_wrench_cone(sole, mu)
    if np.any(pressed):
        idx = np.flatnonzero(pressed)
        cop = np.column_stack([-moment[idx, 1] / fz[idx], moment[idx, 0] / fz[idx]])
        margins = np.array([np.min(sole.edge_distances(p)) for p in cop])
        j = int(np.argmin(margins))
        cop_margin, cop_time = float(margins[j]), float(time[idx[j]])
        ratios = np.hypot(force[idx, 0], force[idx, 1]) / fz[idx]
        j = int(np.argmax(ratios))
        ratio, ratio_time = float(ratios[j]), float(time[idx[j]])
        yaw = cone.yaw_margin(force[idx], moment[idx])
        if np.any(np.isfinite(yaw)):
            j = int(np.nanargmin(yaw))
            yaw_margin, yaw_time = float(yaw[j]), float(time[idx[j]])
    slip = None if twist_stiffness is None else spin_slip_of_wrenches(time, force, moment, cone, twist_stiffness)
    return FootContact(foot=name, min_normal_force=float(fz[k]), min_normal_force_time=float(time[k]),
                       min_cop_margin=cop_margin, min_cop_margin_time=cop_time, peak_friction_ratio=ratio,
                       peak_friction_ratio_time=ratio_time, peak_yaw_moment=float(np.max(np.abs(moment[:, 2]))),
                       events=events, min_yaw_margin=yaw_margin, min_yaw_margin_time=yaw_time,
                       spin_slip=slip, spin_slip_rim_path=np.nan if slip is None else slip.rim_path,
                       spin_slip_max_angle=np.nan if slip is None else slip.max_angle)


def foot_contact_metrics(signals, model, *, mu: float, foot: FootGeometry | None = None,
                         motion: WeldedMotion | None = None,
                         spring_laws: Mapping[str, Any] | None = None, servo=None) -> FootContactMetrics:
    """Each welded sole's ground wrench over a legs run, judged against its sole and μ.

    Parameters
    ----------
    signals : Trajectory
        The run (:class:`compliantctl.verify.Trajectory`) at equally spaced samples: the angle
        ``theta_<joint>`` of every joint [rad] and, in double support, the spring torques
        ``tau_<joint>_total`` [N m] (and the load torques ``tau_L_<joint>`` [N m] if any).
    model : LegsModel
        The legs plant the run used (single or double support).
    mu : float
        Coulomb friction coefficient of the soles on the floor [-] (≥ 0).
    foot : FootGeometry, optional
        The sole rectangle [m] of both feet (default :class:`~compliantctl.walking.patterns.FootGeometry`'s
        cCub sole, as the ZMP check).
    motion : WeldedMotion, optional
        The run's motion if already rebuilt (:func:`~compliantctl.verify.checks.contact_zmp.welded_motion`).
    spring_laws : mapping of str to SpringLaw, optional
        The run's nonlinear springs by name, for the double-support torques (:func:`run_joint_torques`).
    servo : tuple (DiscreteController, ndarray, ndarray), optional
        (SI) The run's controller with its measurements' sensitivity to the motor angles and their
        feedthrough (:func:`compliantctl.legs.servo_stiffness.model_sensitivity`): in double support the
        turn that would relieve a sole's spins is then estimated with the motors yielding under it
        (:func:`~compliantctl.legs.servo_stiffness.twist_stiffness_series`); without it they are held.

    Returns
    -------
    FootContactMetrics
        Per foot the smallest normal force [N], centre-of-pressure margin [m], the peak friction
        ratio [-] with their times [s], and the events (lift, rotation about an edge, slip).

    Raises
    ------
    FrictionCoefficientError
        μ negative or not finite.
    ScenarioError
        A run without a joint's angle or, in double support, a spring torque.
    """
    mu = check_friction_coefficient(mu, name="friction_coefficient")
    motion = motion or welded_motion(signals, model)
    foot = foot or FootGeometry()
    engine = model.params.engine()
    support = model.params.support
    stance, closing = model.stance_frame, support.closing_frame
    tau = run_joint_torques(signals, model, motion, spring_laws=spring_laws) if closing is not None else None
    n = motion.time.size
    forces = {stance: np.zeros((n, 3))}
    moments = {stance: np.zeros((n, 3))}
    if closing is not None:
        forces[closing], moments[closing] = np.zeros((n, 3)), np.zeros((n, 3))
    residual = 0.0
    actuators, names = model.params.actuators, tuple(model.params.joint_names)
    transmission = transmission_matrix(actuators, names)
    maps, springs = [], []
    for k in range(n):
        w = sole_wrenches(engine, motion.configurations[k], motion.velocities[k], motion.accelerations[k], support,
                          joint_torques=None if tau is None else tau[k])
        forces[stance][k], moments[stance][k] = w.stance
        if closing is not None:
            forces[closing][k], moments[closing][k] = w.closing
            # the torque map −J_2ᵀ and the drives' spring torques τ_s = R⁻ᵀ τ (the bearings' damping and the
            # loads neglected there) for the chain's twist stiffness at the closing sole
            maps.append(-w.closure_jacobian.T)
            springs.append(np.linalg.solve(transmission.T, tau[k]))
        residual = max(residual, w.residual)
    # with the servo the motors yield under it (legs.servo_stiffness: the softest chain over its band),
    # without it they are held
    # (every 20 ms of the run, interpolated between: the posture moves slowly)
    every = max(1, int(round(0.02 / float(np.median(np.diff(motion.time)))))) if n > 1 else 1
    twist = None if closing is None else twist_stiffness_series(np.array(maps), np.array(springs), model.params,
                                                                servo=servo, stride=every)
    feet = []
    for name in forces:
        sole = SolePolygon.rectangle(foot.length, foot.width, center_offset=foot.center_offset, name=name)
        feet.append(foot_contact(name, motion.time, forces[name], moments[name], sole, mu, twist_stiffness=twist))
    split = ("single support: the stance sole carries the whole ground wrench" if closing is None else
             "double support: the closing sole's wrench is the closed chain's constraint force from the joint "
             "torques, the stance sole carries the rest")
    rect = SolePolygon.rectangle(foot.length, foot.width, center_offset=foot.center_offset)
    return FootContactMetrics(friction_coefficient=mu, split=split, split_residual=residual, feet=tuple(feet),
                              sole=tuple((float(x), float(y)) for x, y in rect.vertices))
