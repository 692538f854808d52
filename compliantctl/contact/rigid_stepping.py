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
point is exactly the law above (u_t antiparallel to λ_t when sliding). It is warm-started with
the previous step's impulses and stops when a sweep changes no impulse by more than
``tolerance`` × m g h, or after ``iterations`` sweeps — both deterministic.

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

from ..validation import check_scalar
from .body import RigidBody, cross_rows, exponential_rotation
from .sole import check_friction_coefficient

__all__ = ["RigidContact", "StepResult"]


@dataclass(frozen=True)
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


#: Gauss–Seidel sweeps before the active-set solve is tried.
_SWEEPS_BEFORE_POLISH = 8
#: Most updates of the sliding directions in the active-set solve.
_DIRECTION_UPDATES = 12


def _gauss_seidel(delassus: np.ndarray, u0: np.ndarray, impulse: np.ndarray, bias: np.ndarray, mu: float,
                  sweeps: int, limit: float) -> tuple[np.ndarray, int, bool]:
    """Projected Gauss–Seidel sweeps over the contact points: (impulses, sweeps used, converged).

    The sweeps run on Python floats: for a dozen unknowns numpy's per-call cost dominates.
    """
    m = bias.size
    u = (u0 + delassus @ impulse).tolist()
    lam = impulse.tolist()
    columns = delassus.T.tolist()
    bias = bias.tolist()
    diag_n = delassus.diagonal()[2::3].tolist()
    step_t = []
    for i in range(m):  # 1 / the largest eigenvalue of the tangential 2 x 2 block
        a, b, c = columns[3 * i][3 * i], columns[3 * i + 1][3 * i], columns[3 * i + 1][3 * i + 1]
        step_t.append(1.0 / (0.5 * (a + c) + ((0.5 * (a - c)) ** 2 + b * b) ** 0.5))
    rows = range(3 * m)
    used = 0
    largest = np.inf
    for used in range(1, sweeps + 1):
        largest = 0.0
        for i in range(m):
            k = 3 * i
            lx, ly, lz = lam[k], lam[k + 1], lam[k + 2]
            ln = lz - (u[k + 2] + bias[i]) / diag_n[i]
            if ln < 0.0:
                ln = 0.0
            dn = ln - lz
            if dn:
                col = columns[k + 2]
                for r in rows:
                    u[r] += col[r] * dn
                lam[k + 2] = ln
            tx = lx - u[k] * step_t[i]
            ty = ly - u[k + 1] * step_t[i]
            norm = (tx * tx + ty * ty) ** 0.5
            cap = mu * ln
            if norm > cap:
                shrink = cap / norm
                tx, ty = tx * shrink, ty * shrink
            dx, dy = tx - lx, ty - ly
            if dx or dy:
                cx, cy = columns[k], columns[k + 1]
                for r in rows:
                    u[r] += cx[r] * dx + cy[r] * dy
                lam[k], lam[k + 1] = tx, ty
            largest = max(largest, abs(dn), abs(dx), abs(dy))
        if largest <= limit:
            break
    return np.array(lam), used, largest <= limit


def _polish(delassus: np.ndarray, u0: np.ndarray, impulse: np.ndarray, bias: np.ndarray, mu: float,
            limit: float) -> np.ndarray | None:
    """The exact impulses for the active set the sweeps found, or None if that set is not the solution's.

    Loaded points that stick get u = (0, 0, −g/h), loaded points that slide u_n = −g/h with
    λ_t = −μ λ_n û_t (the sliding direction û_t refined until it settles), the others λ = 0; the
    (possibly rank-deficient: four points of one rigid sole) linear system is solved in the
    least-squares, minimum-norm sense, and the result is accepted only if it satisfies the
    whole law: λ_n ≥ 0, |λ_t| ≤ μ λ_n, free points not below the ground, sliding opposite to
    the friction.
    """
    m = bias.size
    lam = impulse.reshape(m, 3)
    loaded = lam[:, 2] > limit
    if not np.any(loaded):
        return None
    tangential = np.hypot(lam[:, 0], lam[:, 1])
    sliding = loaded & (tangential >= mu * lam[:, 2] * (1.0 - 1e-6)) & (mu > 0)
    direction = np.zeros((m, 2))
    direction[sliding] = lam[sliding, :2] / np.maximum(tangential[sliding], 1e-300)[:, None]
    target = np.zeros(3 * m)
    target[2::3] = -bias
    u_tol = 1e-9 + limit * float(np.max(np.abs(np.diagonal(delassus))))
    refresh = True
    for _ in range(_DIRECTION_UPDATES):
        rows = []
        for i in np.flatnonzero(loaded):  # one unknown (λ_n, λ_t = −μ λ_n û; zero without friction) or three
            rows.extend([3 * i + 2] if sliding[i] or mu == 0 else [3 * i, 3 * i + 1, 3 * i + 2])
        basis = np.zeros((3 * m, len(rows)))
        basis[rows, np.arange(len(rows))] = 1.0
        for j, r in enumerate(rows):
            i = r // 3
            if r % 3 == 2 and (sliding[i] or mu == 0):
                basis[r - 2:r, j] = mu * direction[i]
        x = np.linalg.lstsq(delassus[rows] @ basis, target[rows] - u0[rows], rcond=1e-12)[0]
        new = basis @ x
        u = (u0 + delassus @ new).reshape(m, 3)
        lam = new.reshape(m, 3)
        refresh = False
        for i in np.flatnonzero(sliding):
            ut = u[i, :2]
            speed = float(np.hypot(*ut))
            if speed > u_tol:
                d = -ut / speed
                if np.max(np.abs(d - direction[i])) > 1e-12:
                    direction[i] = d
                    refresh = True
        if not refresh:
            break
    if refresh:  # the sliding directions did not settle
        return None
    if np.any(lam[:, 2] < -limit):
        return None
    if np.any(np.hypot(lam[:, 0], lam[:, 1]) > mu * lam[:, 2] + limit):
        return None
    if np.any(u[:, 2] + bias < -u_tol):  # no point ends below the ground
        return None
    for i in np.flatnonzero(sliding):  # sliding against the friction (or stopped)
        along = float(u[i, :2] @ direction[i])
        across = float(u[i, 0] * direction[i, 1] - u[i, 1] * direction[i, 0])
        if along > u_tol or abs(across) > u_tol:
            return None
    for i in np.flatnonzero(loaded & ~sliding):
        if mu == 0:
            if abs(float(u[i, 2] + bias[i])) > u_tol:
                return None
            continue
        if abs(float(u[i, 2] + bias[i])) > u_tol or float(np.hypot(u[i, 0], u[i, 1])) > u_tol:
            return None
    return new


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
        check_scalar("rigid contact iterations", self.iterations, low=1)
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
        points = body.contact_points
        m = points.shape[0]
        arms = points @ rotation.T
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
        impulse = np.zeros(3 * m) if warm_start is None else h * np.asarray(warm_start, dtype=float).reshape(-1)
        bias = gaps / h
        scale = body.mass * 9.81 * h  # the impulse of the weight over a step
        impulse, sweeps = self._impulses(delassus, u0, impulse, bias, self.tolerance * scale, warm_start is not None)
        lam = impulse.reshape(m, 3)
        v_new = v_free + lam.sum(axis=0) / body.mass
        w_new = w_free + inertia_inv @ cross_rows(arms, lam).sum(axis=0)
        return StepResult(position=position + h * v_new, rotation=exponential_rotation(h * w_new) @ rotation,
                          velocity=v_new, angular_velocity=w_new, forces=lam / h,
                          point_velocities=v_new + cross_rows(w_new, arms), iterations=sweeps)

    def _impulses(self, delassus: np.ndarray, u0: np.ndarray, impulse: np.ndarray, bias: np.ndarray, limit: float,
                  warm: bool) -> tuple[np.ndarray, int]:
        """The step's contact impulses (3m,) and the sweeps used."""
        impulse, sweeps, converged = _gauss_seidel(delassus, u0, impulse, bias, self.mu, 1, limit)
        if converged:  # a first sweep that changes nothing: the (warm) start was the solution
            return impulse, sweeps
        if warm:  # in steady contact the previous step's active set still holds: solve it exactly
            polished = _polish(delassus, u0, impulse, bias, self.mu, limit)
            if polished is not None:
                return polished, sweeps
        first = min(self.iterations, _SWEEPS_BEFORE_POLISH)
        impulse, more, converged = _gauss_seidel(delassus, u0, impulse, bias, self.mu, first - 1, limit)
        sweeps += more
        # small changes of the sweeps do not prove convergence (Gauss–Seidel creeps on redundant
        # contacts); the active-set solve does
        polished = _polish(delassus, u0, impulse, bias, self.mu, limit)
        if polished is not None or self.iterations == first:
            return (impulse if polished is None else polished), sweeps
        impulse, more, _ = _gauss_seidel(delassus, u0, impulse, bias, self.mu, self.iterations - first, limit)
        polished = _polish(delassus, u0, impulse, bias, self.mu, limit)
        return (impulse if polished is None else polished), sweeps + more

    def touching(self, gaps: np.ndarray, forces: np.ndarray, velocities: np.ndarray) -> np.ndarray:
        """Which contact points touch the ground (bool (m,)).

        Loaded ones, and unloaded ones within ``gap_tolerance`` [m] of the ground that do not
        move away from it (faster than 1 µm/s): a point at rest on the ground with no share of
        a statically indeterminate load still touches.
        """
        return (forces[:, 2] > 0) | ((gaps <= self.gap_tolerance) & (velocities[:, 2] <= 1e-6))
