"""Rigid contact with complementarity, velocity-level time stepping (Stewart–Trinkle / Moreau–Jean).

Each fixed step h of a free rigid body (velocity ν = (v, ω), world axes) whose contact points
are the sole's vertices i (arms a_i = R r_i from the centre of mass, gaps g_i = z-heights) is

.. math::

    \\nu^+ = \\nu_{free} + M^{-1} \\sum_i J_i^T \\lambda_i, \\qquad
    \\nu_{free} = \\nu + h M^{-1} (f_{ext} - \\omega \\times I \\omega), \\qquad
    J_i = [\\,I_3 \\;\\; -[a_i]_\\times\\,],

with the impulses λ_i = (λ_t, λ_n) at the contact points solving, for every vertex,

.. math::

    0 \\le \\lambda_{n,i} \\;\\perp\\; g_i + h\\, u_{n,i}^+ \\ge 0, \\qquad
    \\|\\lambda_{t,i}\\| \\le \\mu \\lambda_{n,i}, \\qquad
    u_{t,i}^+ \\ne 0 \\Rightarrow \\lambda_{t,i} = -\\mu \\lambda_{n,i}\\, u_{t,i}^+ / \\|u_{t,i}^+\\|,

u_i^+ = J_i ν⁺ the contact point's velocity after the step: a contact point may not pass below
the ground by the end of the step (the gap term g_i/h lets a point above the ground land
exactly, and returns a point below it to the surface within one step), it pushes only, and it
sticks or slides on the circular Coulomb cone with maximal dissipation. The positions then
move with the new velocities (symplectic Euler; the rotation by the exact exponential
exp(h [ω⁺]×) R, so R stays a rotation). This is Stewart and Trinkle's (1996) time stepping with
the exact cone instead of a polyhedral one, solved as Moreau and Jean's nonsmooth contact
dynamics does: projected Gauss–Seidel over the contact points on the Delassus matrix
W = J M⁻¹ Jᵀ, the normal impulse projected on λ_n ≥ 0, the tangential one moved by −u_t/r_i
(r_i the largest eigenvalue of W_tt,ii) and projected on the disk of radius μ λ_n, whose fixed
point is exactly the law above (u_t antiparallel to λ_t when sliding). Warm-started with the
previous step's impulses, a first sweep that changes nothing ends the solve; else the active set
(which points are loaded, which stick, which slide and which way) is solved exactly as a linear
system — least squares, minimum norm: four points of one flat sole are statically indeterminate
— and kept only if it satisfies the whole law; else more sweeps, up to ``iterations``, all
deterministic (:func:`~compliantctl.contact.impulses.solve_contact_impulses`, which knows no
bodies and serves a multibody's J and M alike).

The scheme has no stiffness or regularisation parameter: a resting sole does not sink or
creep, sticking is exact (to the solver's tolerance), and the step is limited only by the
accuracy wanted, not by stability. Its error is first order in h at the transitions (impacts
are perfectly inelastic: the restitution is 0).

References: D. E. Stewart, J. C. Trinkle, "An implicit time-stepping scheme for rigid body
dynamics with inelastic collisions and Coulomb friction", Int. J. Numer. Meth. Eng. 39 (1996);
M. Jean, "The non-smooth contact dynamics method", Comput. Methods Appl. Mech. Eng. 177 (1999).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..validation import check_scalar
from .body import RigidBody, cross_rows, exponential_rotation
from .impulses import solve_contact_impulses
from .sole import check_friction_coefficient

__all__ = ["RigidContact", "StepResult"]


@dataclass(frozen=True, eq=False)  # arrays inside: compare by identity, not elementwise
class StepResult:
    """One step of a contact law (arrays in world axes).

    Attributes
    ----------
    position, rotation, velocity, angular_velocity : ndarray
        The body's state at the end of the step: (3,) [m], (3, 3) [-], (3,) [m/s], (3,) [rad/s].
    forces : ndarray, shape (m, 3)
        Mean ground force on each contact point over the step [N] (impulse / h).
    point_velocities : ndarray, shape (m, 3)
        The contact points' velocities the law used [m/s]: after the step, on the step's arms
        (rigid law), or at its start (compliant law).
    iterations : int
        Gauss–Seidel sweeps used (0 for an explicit law).
    """

    position: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray
    angular_velocity: np.ndarray
    forces: np.ndarray
    point_velocities: np.ndarray
    iterations: int


def _skew_stack(arms: np.ndarray) -> np.ndarray:
    """[a_i]× stacked, shape (3m, 3)."""
    m = arms.shape[0]
    out = np.zeros((m, 3, 3))
    out[:, 0, 1], out[:, 0, 2], out[:, 1, 2] = -arms[:, 2], arms[:, 1], -arms[:, 0]
    out[:, 1, 0], out[:, 2, 0], out[:, 2, 1] = arms[:, 2], -arms[:, 1], arms[:, 0]
    return out.reshape(3 * m, 3)


@dataclass(frozen=True, kw_only=True)
class RigidContact:
    """Rigid sole contact: complementarity and Coulomb friction by time stepping.

    Parameters
    ----------
    mu : float
        Coulomb friction coefficient [-] (≥ 0).
    iterations : int, optional
        Most Gauss–Seidel sweeps per step (≥ 1).
    tolerance : float, optional
        A sweep that changes no impulse by more than ``tolerance`` × m g h ends the solve [-].
    gap_tolerance : float, optional
        A contact point less than this above the ground, or carrying load, touches it (for
        the contact modes reported) [m].

    Raises
    ------
    FrictionCoefficientError
        μ < 0.
    ParameterError
        A non-positive iteration count, tolerance or gap tolerance.
    """

    mu: float
    iterations: int = 200
    tolerance: float = 1e-10
    gap_tolerance: float = 1e-5

    def __post_init__(self) -> None:
        object.__setattr__(self, "mu", check_friction_coefficient(self.mu))
        if isinstance(self.iterations, bool) or not isinstance(self.iterations, (int, np.integer)) or self.iterations < 1:
            raise ParameterError(f"rigid contact iterations: expected a whole number >= 1, got {self.iterations!r}")
        check_scalar("rigid contact tolerance", self.tolerance, positive=True)
        check_scalar("rigid contact gap_tolerance", self.gap_tolerance, unit="m", positive=True)

    def step(self, body: RigidBody, position: np.ndarray, rotation: np.ndarray, velocity: np.ndarray,
             angular_velocity: np.ndarray, force: np.ndarray, torque: np.ndarray, h: float,
             warm_start: np.ndarray | None = None) -> StepResult:
        """Advance the body by one step h.

        Parameters
        ----------
        body : RigidBody
            The body and its contact points.
        position, rotation, velocity, angular_velocity : ndarray
            State at the start of the step (world axes): [m], [-], [m/s], [rad/s].
        force, torque : ndarray, shape (3,)
            External force [N] (gravity included) and torque about the centre of mass [N m],
            world axes, constant over the step.
        h : float
            Step [s].
        warm_start : ndarray, shape (m, 3), optional
            Mean contact forces of the previous step [N] (the solver's first guess).

        Returns
        -------
        StepResult
            The state after the step and the mean contact forces over it.
        """
        arms = body.contact_points @ rotation.T
        gaps = position[2] + arms[:, 2]
        inertia_inv = rotation @ body.inertia_inverse @ rotation.T
        spin = angular_velocity @ rotation  # ω in body axes: the gyroscopic torque ω × Iω in body axes, rotated
        gyroscopic = rotation @ cross_rows(spin, body.inertia @ spin)
        v_free = velocity + h * force / body.mass
        w_free = angular_velocity + h * inertia_inv @ (torque - gyroscopic)
        skew = _skew_stack(arms)
        # Delassus matrix W = J M^-1 J^T, J_i = [I, -[a_i]x]: W_ij = I/m - [a_i]x I^-1 [a_j]x
        delassus = skew @ inertia_inv @ skew.T + body.translational_delassus
        u0 = (v_free + cross_rows(w_free, arms)).reshape(-1)  # contact-point velocities at zero impulse
        warm = None if warm_start is None else h * np.asarray(warm_start, dtype=float).reshape(-1)
        scale = body.mass * 9.81 * h  # the impulse of the weight over a step
        solved = solve_contact_impulses(delassus, u0, gaps / h, self.mu, warm_start=warm, limit=self.tolerance * scale,
                                        iterations=self.iterations)
        lam, sweeps = solved.impulses, solved.sweeps
        v_new = v_free + lam.sum(axis=0) / body.mass
        w_new = w_free + inertia_inv @ cross_rows(arms, lam).sum(axis=0)
        return StepResult(position=position + h * v_new, rotation=exponential_rotation(h * w_new) @ rotation,
                          velocity=v_new, angular_velocity=w_new, forces=lam / h,
                          point_velocities=v_new + cross_rows(w_new, arms), iterations=sweeps)

    def touching(self, gaps: np.ndarray, forces: np.ndarray, velocities: np.ndarray) -> np.ndarray:
        """Which contact points touch the ground.

        Loaded ones, and unloaded ones within ``gap_tolerance`` [m] of the ground that do not
        move away from it (faster than 1 µm/s): a point at rest on the ground with no share of
        a statically indeterminate load still touches.

        Parameters
        ----------
        gaps : ndarray, shape (m,)
            Heights of the points above the ground [m].
        forces : ndarray, shape (m, 3)
            Their ground forces [N].
        velocities : ndarray, shape (m, 3)
            Their velocities [m/s].

        Returns
        -------
        ndarray of bool, shape (m,)
            True where a point touches.
        """
        return (forces[:, 2] > 0) | ((gaps <= self.gap_tolerance) & (velocities[:, 2] <= 1e-6))
