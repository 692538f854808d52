"""The ground's wrench on each sole that holds, from the multibody's equations of motion.

With the accelerations a (nv,) of the welded or closed chain known, the free-floating equations
M a + h = Sᵀ τ + Σ J_cᵀ λ_c give the contact wrenches λ_c: with one sole welded the six base
rows alone (J_b is 6 × 6 and invertible), with two soles the whole system in least squares
(minimum norm where the closure is redundant):

.. math::

    \\sum_c J_c^T \\lambda_c = \\mathrm{RNEA}(q, v, a) - S^T \\tau .

λ_c = [f; m] is in the sole's own axes (Pinocchio LOCAL), m about the sole frame's origin —
the convention of :class:`compliantctl.contact.ContactWrench`.
"""

from __future__ import annotations

import numpy as np

from ..contact import ContactWrench
from ..legs.support import stance_basis

__all__ = ["full_acceleration", "sole_wrenches"]


def full_acceleration(engine, q: np.ndarray, theta_dot: np.ndarray, theta_ddot: np.ndarray,
                      stance_frame: str) -> tuple[np.ndarray, np.ndarray]:
    """The floating-base velocity and acceleration of the chain welded at ``stance_frame``.

    Parameters
    ----------
    engine : compliantctl.legs.engine.PinocchioEngine
        The legs' rigid bodies.
    q : ndarray, shape (nq,)
        A welded configuration (stance sole at the origin).
    theta_dot, theta_ddot : ndarray, shape (n,)
        Joint rates [rad/s] and accelerations [rad/s^2].
    stance_frame : str
        The welded sole.

    Returns
    -------
    v : ndarray, shape (nv,)
        N₁ θ' [m/s, rad/s].
    a : ndarray, shape (nv,)
        N₁ θ'' plus the base acceleration that keeps the sole's spatial acceleration zero
        [m/s^2, rad/s^2].
    """
    n1 = stance_basis(engine, q, stance_frame)
    v = n1 @ theta_dot
    drift = engine.frame_acceleration(q, v, np.zeros(engine.nv), stance_frame)
    jb = engine.frame_jacobian(q, stance_frame)[:, :6]
    a = n1 @ theta_ddot
    a[:6] -= np.linalg.solve(jb, drift)
    return v, a


def sole_wrenches(engine, q: np.ndarray, v: np.ndarray, a: np.ndarray, joint_torques: np.ndarray,
                  soles: tuple[str, ...]) -> tuple[ContactWrench, ...]:
    """The ground's wrench on each holding sole (module docstring).

    Parameters
    ----------
    engine : compliantctl.legs.engine.PinocchioEngine
        The legs' rigid bodies.
    q : ndarray, shape (nq,)
        Configuration.
    v : ndarray, shape (nv,)
        Velocity [m/s, rad/s] (:func:`full_acceleration`).
    a : ndarray, shape (nv,)
        Acceleration [m/s^2, rad/s^2].
    joint_torques : ndarray, shape (n,)
        τ on the joints [N m] (springs, joint damping, loads), the engine's joint order.
    soles : tuple of str
        The holding soles (one or two frames).

    Returns
    -------
    tuple of ContactWrench
        One per sole, force [N] and moment about its origin [N m] in its own axes.
    """
    rhs = engine.rnea(q, v, a)
    rhs[engine.idx_v] -= joint_torques
    jacobians = [engine.frame_jacobian(q, s) for s in soles]
    if len(soles) == 1:
        lam = np.linalg.solve(jacobians[0][:, :6].T, rhs[:6])
    else:
        lam = np.linalg.lstsq(np.vstack(jacobians).T, rhs, rcond=1e-10)[0]
    return tuple(ContactWrench(force=tuple(lam[6 * i:6 * i + 3]), moment=tuple(lam[6 * i + 3:6 * i + 6]))
                 for i in range(len(soles)))
