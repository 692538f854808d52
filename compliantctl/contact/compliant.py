"""Compliant contact: a spring–damper at each sole vertex with regularised Coulomb friction.

At each contact point i with penetration δ_i = −g_i > 0 (g_i its height) and velocity u_i,

.. math::

    f_{n,i} = \\max(0,\\; k\\,\\delta_i - c\\, u_{n,i}), \\qquad
    f_{t,i} = -\\mu f_{n,i} \\frac{u_{t,i}}{\\sqrt{\\|u_{t,i}\\|^2 + v_s^2}},

and the body moves by symplectic Euler: ν⁺ = ν + h M⁻¹(f_ext − ω × Iω + Σ J_iᵀ f_i) with the
forces at the start of the step, then the positions with ν⁺ (the rotation by its exponential).
Explicit, hence cheap per step, but the step is bounded by the contact's stiffness (stable for
h √(k n / m) well below 2, n the loaded points) and by the friction's slope μ f_n / v_s (its
damping must stay inside the explicit step's stability, v_s ≳ h μ g); a resting sole sinks by
m g /(n k), and a tangential load f < μ f_n creeps at v_s f / √((μ f_n)² − f²) instead of
sticking. Kept to measure the rigid law against (docs/contact.md), not as the default.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..validation import check_scalar
from .body import RigidBody, cross_rows, exponential_rotation
from .rigid_stepping import StepResult
from .sole import check_friction_coefficient

__all__ = ["CompliantContact"]


@dataclass(frozen=True, kw_only=True)
class CompliantContact:
    """Compliant sole contact: spring–damper per vertex, regularised friction, explicit steps.

    Parameters
    ----------
    mu : float
        Coulomb friction coefficient [-] (≥ 0).
    stiffness : float
        k per contact point [N/m] (> 0).
    damping : float
        c per contact point [N s/m] (≥ 0).
    slip_velocity : float
        v_s, the friction's regularisation [m/s] (> 0).

    Raises
    ------
    FrictionCoefficientError
        μ < 0.
    ParameterError
        A non-positive stiffness or slip velocity, a negative damping.
    """

    mu: float
    stiffness: float
    damping: float
    slip_velocity: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "mu", check_friction_coefficient(self.mu))
        check_scalar("compliant contact stiffness", self.stiffness, unit="N/m", positive=True)
        check_scalar("compliant contact damping", self.damping, unit="N*s/m", nonnegative=True)
        check_scalar("compliant contact slip_velocity", self.slip_velocity, unit="m/s", positive=True)

    def step(self, body: RigidBody, position: np.ndarray, rotation: np.ndarray, velocity: np.ndarray,
             angular_velocity: np.ndarray, force: np.ndarray, torque: np.ndarray, h: float,
             warm_start: np.ndarray | None = None) -> StepResult:
        """Advance the body by one step h (same signature as :meth:`RigidContact.step`).

        Parameters
        ----------
        body : RigidBody
            The body and its contact points.
        position, rotation, velocity, angular_velocity : ndarray
            State at the start of the step (world axes): [m], [-], [m/s], [rad/s].
        force, torque : ndarray, shape (3,)
            External force [N] (gravity included) and torque about the centre of mass [N m].
        h : float
            Step [s].
        warm_start : None
            Unused (the law is explicit).

        Returns
        -------
        StepResult
            The state after the step and the contact forces at its start [N].
        """
        arms = body.contact_points @ rotation.T
        gaps = position[2] + arms[:, 2]
        u = velocity + cross_rows(angular_velocity, arms)
        normal = np.where(gaps < 0, np.maximum(0.0, -self.stiffness * gaps - self.damping * u[:, 2]), 0.0)
        slip = np.sqrt(u[:, 0] ** 2 + u[:, 1] ** 2 + self.slip_velocity ** 2)
        forces = np.column_stack([-self.mu * normal * u[:, 0] / slip, -self.mu * normal * u[:, 1] / slip, normal])
        inertia = rotation @ body.inertia @ rotation.T
        total_torque = (torque + cross_rows(arms, forces).sum(axis=0)
                        - cross_rows(angular_velocity, inertia @ angular_velocity))
        v_new = velocity + h * (force + forces.sum(axis=0)) / body.mass
        w_new = angular_velocity + h * np.linalg.solve(inertia, total_torque)
        return StepResult(position=position + h * v_new, rotation=exponential_rotation(h * w_new) @ rotation,
                          velocity=v_new, angular_velocity=w_new, forces=forces, point_velocities=u,
                          iterations=0)

    def touching(self, gaps: np.ndarray, forces: np.ndarray, velocities: np.ndarray) -> np.ndarray:
        """Which contact points touch the ground: those on or below its surface.

        Parameters
        ----------
        gaps : ndarray, shape (m,)
            Heights of the points above the ground [m].
        forces : ndarray, shape (m, 3)
            Their ground forces [N] (unused: the gap decides).
        velocities : ndarray, shape (m, 3)
            Their velocities [m/s] (unused).

        Returns
        -------
        ndarray of bool, shape (m,)
            True where a point touches.
        """
        return gaps <= 0
