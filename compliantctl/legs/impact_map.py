"""Touchdown impact map of the legs: the constrained-momentum map θ'⁺ = Φ(θ'⁻) (seed 2.48).

A plastic impact over an instant: positions do not change, the velocities jump so that every
contact holding after the impact is at rest, and the contact impulses Λ are whatever it takes.
With the floating-base mass matrix M(q) (nv × nv) and the stacked Jacobian J (m × nv) of the
contacts holding after the impact,

.. math::

    M (v^+ - v^-) = J^\\top \\Lambda, \\qquad J v^+ = 0
    \\;\\Rightarrow\\;
    \\Lambda = -(J M^{-1} J^\\top)^{+} J v^-, \\quad v^+ = v^- + M^{-1} J^\\top \\Lambda,

the pseudo-inverse covering a redundant set of contact rows (an edge, or two flat feet at a
singular posture). v⁺ is the M-orthogonal projection of v⁻ onto the contacts' null space, so
the kinetic energy lost is ½ Δvᵀ M Δv ≥ 0.

Contacts (:class:`SoleContact`): a **flat** sole (6-D: the sole's twist, impulse a wrench
[N s; N m s] in the sole's axes), a **point** of the sole (3-D, its linear velocity) or an
**edge** (two points, rank 5: the foot may still turn about the edge). In the welded-stance
formulation (:func:`touchdown`) the stance sole either keeps holding (``stance_holds``, the
impact ends in double support: both soles are constraints) or is released (only the landing
contact, as the compass gait assumes; the joint rates after are then those of the landing
foot welded, to be used after the exchange of support).

Drives (the reason compliance protects the gearbox): through a compliant drive only the link
velocities jump, the motor angles and velocities do not (the spring transmits a finite torque,
no impulse), so the impacting inertia is the rigid bodies' M alone. With a *rigid* drive
(``rigid_drives=True``: the stiff harmonic-drive joints idealised as rigid, θm = R θ) the
rotors' reflected inertia Rᵀ J_m R (J_m = N² J_rotor, already reflected) is part of M's joint
block and the gearboxes carry the impulse p = J_m ∘ (R Δθ') [N m s] into the rotors.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np
import scipy.linalg

from ..errors import ParameterError
from .actuators import transmission_matrix
from .engine import PinocchioEngine
from .support import stance_basis, welded_configuration

__all__ = ["SoleContact", "ImpactResult", "contact_jacobian", "impact_map", "floating_impact", "touchdown",
           "touchdown_state", "rotor_inertia_matrix"]


@dataclass(frozen=True, kw_only=True)
class SoleContact:
    """A contact of one sole with the ground: flat (6-D), at a point (3-D) or along an edge.

    Parameters
    ----------
    frame : str
        The sole's frame in the URDF (e.g. ``"l_sole"``).
    points : tuple of (float, float, float)
        Contact points in the sole's frame [m]: none for a flat sole (the whole 6-D twist is
        stopped), one for a point contact, two for an edge.
    """

    frame: str
    points: tuple[tuple[float, float, float], ...] = ()

    def __post_init__(self) -> None:
        pts = tuple(tuple(float(c) for c in p) for p in self.points)
        if len(pts) > 2 or any(len(p) != 3 for p in pts):
            raise ParameterError(f"sole contact {self.frame!r}: points must be none (flat), one (point) or two "
                                 f"(edge) 3-vectors in the sole frame [m], got {self.points!r}")
        if len(pts) == 2 and np.allclose(pts[0], pts[1]):
            raise ParameterError(f"sole contact {self.frame!r}: an edge needs two distinct points, got {pts}")
        object.__setattr__(self, "points", pts)

    @property
    def kind(self) -> str:
        """``"flat"``, ``"point"`` or ``"edge"``."""
        return ("flat", "point", "edge")[len(self.points)]

    @property
    def size(self) -> int:
        """Rows of the contact's Jacobian (6 flat, 3 per point)."""
        return 6 if not self.points else 3 * len(self.points)


def contact_jacobian(engine: PinocchioEngine, q: np.ndarray, contact: SoleContact) -> np.ndarray:
    """J of one contact, shape (contact.size, nv), in the sole's own axes.

    Flat: the sole's 6-D Jacobian [linear; angular] (Pinocchio LOCAL). Points: the linear
    velocity of each point p, v_p = v_o + ω × p = (J_lin − [p]× J_ang) v.

    Parameters
    ----------
    engine : PinocchioEngine
        The legs' rigid-body engine.
    q : ndarray, shape (nq,)
        Configuration: base position [m], base quaternion, joint angles [rad].
    contact : SoleContact
        The contact.

    Returns
    -------
    ndarray, shape (contact.size, nv)
        [m/s, rad/s] of the contact per generalised velocity.
    """
    j6 = engine.frame_jacobian(q, contact.frame)
    if not contact.points:
        return j6
    rows = []
    for p in contact.points:
        px = np.array([[0.0, -p[2], p[1]], [p[2], 0.0, -p[0]], [-p[1], p[0], 0.0]])
        rows.append(j6[:3] - px @ j6[3:])
    return np.vstack(rows)


def rotor_inertia_matrix(params, engine: PinocchioEngine) -> np.ndarray:
    """Sᵀ Rᵀ diag(J_m) R S, shape (nv, nv): the drives' rotors reflected onto the joints [kg m^2].

    What a rigid drive (θm = R θ) adds to the mass matrix: J_m is each drive's rotor plus gearbox
    input inertia already reflected through N² (:func:`compliantctl.parts.drive.reflect`), R the
    transmission matrix (:func:`~compliantctl.legs.actuators.transmission_matrix`).

    Parameters
    ----------
    params : compliantctl.legs.linearize.LegsParams
        The legs (actuators in joint order).
    engine : PinocchioEngine
        Its engine (for the velocity indices).

    Returns
    -------
    ndarray, shape (nv, nv)
        Zero on the base rows and columns; Rᵀ diag(J_m) R on the joint block.
    """
    r = transmission_matrix(params.actuators, params.joint_names)
    jm = np.array([a.drive.rotor_inertia for a in params.actuators])
    out = np.zeros((engine.nv, engine.nv))
    out[np.ix_(engine.idx_v, engine.idx_v)] = r.T @ np.diag(jm) @ r
    return out


@dataclass(frozen=True, kw_only=True)
class ImpactResult:
    """A plastic impact: velocities before and after, the impulses and the energy.

    Attributes
    ----------
    contacts : tuple of SoleContact
        The contacts holding after the impact, in the order of ``impulses``.
    velocity_before, velocity_after : ndarray, shape (nv,)
        v⁻, v⁺: base twist in the base frame [m/s, rad/s] and joint rates [rad/s].
    joint_rates_before, joint_rates_after : ndarray, shape (n_joints,)
        θ'⁻, θ'⁺ [rad/s], in the engine's joint order.
    impulses : tuple of ndarray
        Λ per contact, in the sole's axes: a flat sole's [N s (3); N m s (3)], a point's or
        each edge point's [N s (3)].
    kinetic_energy_before, kinetic_energy_after : float
        ½ vᵀ M v before and after [J] (M including the rotors when the drives are rigid).
    gearbox_impulses : ndarray, shape (n_joints,)
        Impulse each drive's gearbox carries into its rotor, J_m ∘ (R Δθ') [N m s]; zero
        through compliant drives (the spring transmits no impulse).
    rigid_drives : bool
        Whether the rotors' reflected inertia took part in the impact.
    """

    contacts: tuple[SoleContact, ...]
    velocity_before: np.ndarray
    velocity_after: np.ndarray
    joint_rates_before: np.ndarray
    joint_rates_after: np.ndarray
    impulses: tuple[np.ndarray, ...]
    kinetic_energy_before: float
    kinetic_energy_after: float
    gearbox_impulses: np.ndarray
    rigid_drives: bool = False

    @property
    def energy_loss(self) -> float:
        """Kinetic energy dissipated by the impact [J] (≥ 0)."""
        return self.kinetic_energy_before - self.kinetic_energy_after

    def impulse(self, frame: str) -> np.ndarray:
        """The impulse on the contact of ``frame`` (see ``impulses``) [N s, N m s].

        Parameters
        ----------
        frame : str
            A sole frame among :attr:`contacts`.

        Returns
        -------
        ndarray
            Its impulse, in the sole's axes.
        """
        for c, lam in zip(self.contacts, self.impulses):
            if c.frame == frame:
                return lam
        raise ParameterError(f"impact: no contact at {frame!r}; contacts: {[c.frame for c in self.contacts]}")


def impact_map(mass_matrix: np.ndarray, jacobian: np.ndarray, velocity_before: np.ndarray,
               *, rcond: float = 1e-10) -> tuple[np.ndarray, np.ndarray]:
    """(v⁺, Λ) of a plastic impact: M (v⁺ − v⁻) = Jᵀ Λ, J v⁺ = 0 (the module's formula).

    Parameters
    ----------
    mass_matrix : ndarray, shape (nv, nv)
        M, symmetric positive definite [kg, kg m, kg m^2].
    jacobian : ndarray, shape (m, nv)
        Stacked Jacobian of the contacts holding after the impact.
    velocity_before : ndarray, shape (nv,)
        v⁻ [m/s, rad/s].
    rcond : float, optional
        Relative cut-off of the pseudo-inverse of the Delassus matrix J M⁻¹ Jᵀ (redundant rows).

    Returns
    -------
    velocity_after : ndarray, shape (nv,)
        v⁺ [m/s, rad/s], with J v⁺ = 0.
    impulse : ndarray, shape (m,)
        Λ [N s, N m s] (the minimum-norm one where the rows are redundant).

    Examples
    --------
    A unit point mass moving down at 1 m/s hits the ground plastically:

    >>> v, lam = impact_map(np.eye(2), np.array([[0.0, 1.0]]), np.array([0.5, -1.0]))
    >>> v.round(12).tolist(), lam.round(12).tolist()
    ([0.5, 0.0], [1.0])
    """
    m = np.asarray(mass_matrix, dtype=float)
    j = np.atleast_2d(np.asarray(jacobian, dtype=float))
    v = np.asarray(velocity_before, dtype=float)
    chol = scipy.linalg.cho_factor(m)
    minv_jt = scipy.linalg.cho_solve(chol, j.T)
    delassus = j @ minv_jt
    lam = -np.linalg.pinv(0.5 * (delassus + delassus.T), rcond=rcond) @ (j @ v)
    return v + minv_jt @ lam, lam


def touchdown(params, theta: np.ndarray, theta_dot: np.ndarray, *, landing: SoleContact | None = None,
              stance_holds: bool = True, rigid_drives: bool = False) -> ImpactResult:
    """The touchdown impact of the swing foot in the welded-stance formulation.

    The welded state (θ, θ') gives q (stance sole at the world origin,
    :func:`~compliantctl.legs.support.welded_configuration`) and v⁻ = N_1 θ'⁻
    (:func:`~compliantctl.legs.support.stance_basis`); :func:`impact_map` with the landing
    contact, and the stance sole's 6-D contact if it holds.

    Parameters
    ----------
    params : compliantctl.legs.linearize.LegsParams
        The legs in single support (``single_right`` or ``single_left``).
    theta : ndarray, shape (n,)
        Joint angles at touchdown [rad], the plant's joint order.
    theta_dot : ndarray, shape (n,)
        Joint rates just before [rad/s].
    landing : SoleContact, optional
        The landing contact (default: the swing sole flat).
    stance_holds : bool, optional
        Keep the stance sole welded through the impact (default; ends in double support). If
        False only the landing contact holds; the joint rates after are those with the landing
        foot welded (valid after the exchange of support, not in the old welded formulation).
    rigid_drives : bool, optional
        Idealise the drives as rigid: the rotors' reflected inertia (:func:`rotor_inertia_matrix`)
        joins the impact and the gearboxes carry impulses (default False: compliant drives).

    Returns
    -------
    ImpactResult

    Raises
    ------
    ParameterError
        The plant is in double support, or the landing contact is the stance sole.
    """
    sup = params.support
    if sup.swing_frame is None:
        raise ParameterError(f"touchdown: the plant {params.name!r} is in {sup.mode!r}; a touchdown needs single "
                             "support (a swing foot to land)")
    landing = landing or SoleContact(frame=sup.swing_frame)
    if landing.frame == sup.stance_frame:
        raise ParameterError(f"touchdown: the landing contact {landing.frame!r} is the stance sole; "
                             f"expected the swing sole {sup.swing_frame!r}")
    eng = params.engine()
    theta = np.asarray(theta, dtype=float)
    q = welded_configuration(eng, theta, sup.stance_frame)
    v_minus = stance_basis(eng, q, sup.stance_frame) @ np.asarray(theta_dot, dtype=float)
    contacts: Sequence[SoleContact] = ((SoleContact(frame=sup.stance_frame),) if stance_holds else ()) + (landing,)
    return floating_impact(params, eng, q, v_minus, tuple(contacts), rigid_drives=rigid_drives)


def floating_impact(params, engine: PinocchioEngine, q: np.ndarray, velocity_before: np.ndarray,
                    contacts: tuple[SoleContact, ...], *, rigid_drives: bool = False) -> ImpactResult:
    """:func:`impact_map` of the floating-base legs at (q, v⁻) with ``contacts`` holding after.

    Parameters
    ----------
    params : compliantctl.legs.linearize.LegsParams
        The legs (their drives, for ``rigid_drives`` and the gearbox impulses).
    engine : PinocchioEngine
        Its engine.
    q : ndarray, shape (nq,)
        Configuration: base position [m], base quaternion, joint angles [rad].
    velocity_before : ndarray, shape (nv,)
        v⁻: base twist in the base frame [m/s, rad/s], joint rates [rad/s].
    contacts : tuple of SoleContact
        The contacts holding after the impact.
    rigid_drives : bool, optional
        Rotors' reflected inertia in M (see :func:`touchdown`).

    Returns
    -------
    ImpactResult
    """
    m = engine.mass_matrix(q)
    if rigid_drives:
        m = m + rotor_inertia_matrix(params, engine)
    jac = np.vstack([contact_jacobian(engine, q, c) for c in contacts])
    v_minus = np.asarray(velocity_before, dtype=float)
    v_plus, lam = impact_map(m, jac, v_minus)
    splits = np.cumsum([c.size for c in contacts])[:-1]
    idx = engine.idx_v
    if rigid_drives:
        r = transmission_matrix(params.actuators, params.joint_names)
        jm = np.array([a.drive.rotor_inertia for a in params.actuators])
        gear = jm * (r @ (v_plus[idx] - v_minus[idx]))
    else:
        gear = np.zeros(len(idx))
    return ImpactResult(contacts=tuple(contacts), velocity_before=v_minus, velocity_after=v_plus,
                        joint_rates_before=v_minus[idx].copy(), joint_rates_after=v_plus[idx].copy(),
                        impulses=tuple(np.split(lam, splits)),
                        kinetic_energy_before=float(0.5 * v_minus @ m @ v_minus),
                        kinetic_energy_after=float(0.5 * v_plus @ m @ v_plus), gearbox_impulses=gear,
                        rigid_drives=rigid_drives)


def touchdown_state(params, state: np.ndarray, *, landing: SoleContact | None = None,
                    stance_holds: bool = True) -> tuple[np.ndarray, ImpactResult]:
    """The legs' full state across a touchdown through compliant drives.

    Only the joint rates jump (:func:`touchdown`); joint angles, motor angles and motor rates
    are kept: a compliant drive passes no impulse to its rotor.

    Parameters
    ----------
    params : compliantctl.legs.linearize.LegsParams
        The legs in single support.
    state : ndarray, shape (4n,)
        x⁻ = [θ, θm, θ', θm'] [rad, rad/s] (the layout of
        :func:`compliantctl.legs.fast_dynamics.casadi_legs_dynamics`).
    landing : SoleContact, optional
        See :func:`touchdown`.
    stance_holds : bool, optional
        See :func:`touchdown`.

    Returns
    -------
    state_after : ndarray, shape (4n,)
        x⁺ = [θ, θm, θ'⁺, θm'].
    impact : ImpactResult
        The impact (compliant drives).

    Raises
    ------
    ParameterError
        ``state`` does not have 4 n entries.
    """
    n = len(params.joint_names)
    x = np.asarray(state, dtype=float)
    if x.shape != (4 * n,):
        raise ParameterError(f"touchdown state: expected [theta, theta_m, theta_dot, theta_m_dot] of shape "
                             f"({4 * n},), got shape {x.shape}")
    result = touchdown(params, x[:n], x[2 * n:3 * n], landing=landing, stance_holds=stance_holds)
    after = x.copy()
    after[2 * n:3 * n] = result.joint_rates_after
    return after, result
