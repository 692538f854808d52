"""How stiffly the closed chain of double support resists a turn of its closing sole about the vertical.

In double support the joint torques and the closing sole's wrench λ = [f; m] (its axes, about
its origin) are tied by a torque map T (n × 6): τ = T λ + τ₀ for the motion held
(:class:`compliantctl.hybrid.support_split.SolePlan`; in the legs room T = −J_2ᵀ, the closure
Jacobian of :func:`~compliantctl.legs.support.closure_jacobian`). By virtual work the same T maps
the joints' deflections δθ to the closing sole's displacement relative to the stance sole,
Δx = ±Tᵀ δθ, and with the motors held each joint deflects by its drive's compliance,
δθ = K_j⁻¹ Δτ (K_j = Rᵀ diag(k_s) R: each drive's tangent stiffness k_s at its torque, through
the transmission R). The sole's compliance is therefore

.. math::

    C = T^T K_j^{-1} T \\quad (6 \\times 6), \\qquad \\Delta x = C\\,\\Delta\\lambda ,

and a sole that turns by φ about its normal with the other five components of its motion held
(by friction and the ground) changes its wrench by Δλ = C⁻¹ e_z φ: its yaw moment by
K_yaw φ, K_yaw = (C⁻¹)_zz — at least 1 / C_zz (holding the other components stiffens).
The chain's weakest internal direction (T's smallest singular value, a lateral squeeze with an
opposite yaw: 0.06–0.13 m on the cCub walk) makes C small there and K_yaw large: 0.9–8.1e5 N m/rad
along the walk against 8400 N m/rad per harmonic drive.

With ``joint_stiffness`` the gears' alone the motors are held (exact at zero frequency, where a
servo's integrators hold them); a complex K_j(jω) puts the motors under their servo in series
(:mod:`compliantctl.legs.servo_stiffness`, which the walk's estimate uses). Neglected: gravity's stiffness on
the chain's free motions (m g h ≈ 2 % of the drives'), the links' and the soles' own compliance
(both would make K_yaw smaller). Used by :mod:`compliantctl.contact.spin_slip` to turn a welded
run's spins into the turn that would relieve them.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import ParameterError
from .actuators import JointActuator, transmission_matrix

__all__ = ["sole_compliance", "sole_twist_stiffness", "joint_stiffness_matrix"]

#: Torque maps whose smallest singular value is below this fraction of the largest are rank-deficient.
RANK_TOLERANCE = 1e-10


def joint_stiffness_matrix(actuators: Sequence[JointActuator], joint_names: Sequence[str],
                           spring_torques) -> np.ndarray:
    """K_j = Rᵀ diag(k_s(τ_s)) R: the joints' stiffness with the motors held, at the drives' torques.

    Parameters
    ----------
    actuators : sequence of JointActuator
        One per joint, in ``joint_names``' order.
    joint_names : sequence of str
        The joints (the transmission's columns).
    spring_torques : array_like, shape (n,)
        τ_s, each drive's spring torque [N m] (the tangent stiffness of a catalog gearbox's curve
        there; a linear drive's ``stiffness`` otherwise).

    Returns
    -------
    ndarray, shape (n, n)
        [N m/rad].
    """
    tau = np.asarray(spring_torques, dtype=float)
    if tau.shape != (len(actuators),):
        raise ParameterError(f"joint stiffness: {tau.shape} spring torques for {len(actuators)} drives")
    k = np.array([a.stiffness_at(float(t)) for a, t in zip(actuators, tau)])
    r = transmission_matrix(actuators, tuple(joint_names))
    return r.T @ (k[:, None] * r)


def sole_compliance(torque_map, joint_stiffness) -> np.ndarray:
    """C = Tᵀ K_j⁻¹ T: the closing sole's displacement per unit of its wrench (module docstring).

    Parameters
    ----------
    torque_map : array_like, shape (n, 6)
        T [N m per N, N m per N m]: joint torques per unit of the sole's [f; m].
    joint_stiffness : array_like, shape (n,) or (n, n)
        K_j: each joint's stiffness or the joint-space stiffness matrix [N m/rad] (positive
        definite; or complex, a dynamic stiffness K_j(jω)).

    Returns
    -------
    ndarray, shape (6, 6)
        [m/N, rad/N, rad/(N m)] — [Δp; Δφ] per [f; m] (complex for a complex K_j).
    """
    t = np.asarray(torque_map, dtype=float)
    k = np.asarray(joint_stiffness)
    k = k.astype(complex if np.iscomplexobj(k) else float)
    if t.ndim != 2 or t.shape[1] != 6:
        raise ParameterError(f"sole compliance: torque map of shape {t.shape}; expected (n, 6)")
    n = t.shape[0]
    if k.shape == (n,):
        if np.any(~(k > 0)) or not np.all(np.isfinite(k)):
            raise ParameterError(f"sole compliance: joint stiffnesses {k.tolist()} N m/rad; expected finite > 0")
        return t.T @ (t / k[:, None])
    if k.shape != (n, n) or not np.all(np.isfinite(k)):
        raise ParameterError(f"sole compliance: joint stiffness of shape {k.shape}; expected ({n},) or ({n}, {n}), "
                             "finite")
    if np.iscomplexobj(k):    # a dynamic stiffness K_j(jω): C(jω) = Tᵀ K_j⁻¹ T
        return t.T @ np.linalg.solve(k, t.astype(complex))
    try:
        factor = np.linalg.cholesky(0.5 * (k + k.T))
    except np.linalg.LinAlgError:
        raise ParameterError("sole compliance: the joint stiffness matrix is not positive definite") from None
    half = np.linalg.solve(factor, t)       # L⁻¹ T, so C = (L⁻¹T)ᵀ (L⁻¹T)
    return half.T @ half


def sole_twist_stiffness(torque_map, joint_stiffness) -> float:
    """K_yaw = (C⁻¹)_zz: the sole's yaw moment per radian of its turn, its other motion held (module docstring).

    Parameters
    ----------
    torque_map : array_like, shape (n, 6)
        T [N m per N, N m per N m].
    joint_stiffness : array_like, shape (n,) or (n, n)
        K_j [N m/rad] (complex: a dynamic stiffness, whose K_yaw's magnitude is returned).

    Returns
    -------
    float
        [N m/rad]; ``inf`` where T is rank-deficient (a direction of the sole's wrench no joint
        torque reaches: the chain is rigid there).

    Examples
    --------
    Six joints, each turning one component of the sole's wrench (T diagonal): the yaw joint's
    stiffness over its lever squared.

    >>> import numpy as np
    >>> round(sole_twist_stiffness(np.diag([1, 1, 1, 1, 1, 0.05]), np.full(6, 8400.0)))
    3360000
    """
    t = np.asarray(torque_map, dtype=float)
    s = np.linalg.svd(t, compute_uv=False) if t.ndim == 2 and t.shape[1] == 6 and t.shape[0] >= 6 else None
    if s is not None and s[-1] <= RANK_TOLERANCE * s[0]:
        return float("inf")
    c = sole_compliance(t, joint_stiffness)
    if s is None:   # fewer joints than six: C is singular
        return float("inf")
    return float(abs(np.linalg.solve(c, np.eye(6)[5])[5]))
