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

__all__ = ["sole_compliance", "sole_twist_stiffness", "sole_motion_stiffness", "sole_shear_stiffness",
           "rotation_screw", "closure_stiffness_matrix", "motion_stiffness_of", "shear_stiffness_of",
           "joint_stiffness_matrix"]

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
    joint_stiffness : array_like, shape (n,), (n, n) or (F, n, n)
        K_j: each joint's stiffness or the joint-space stiffness matrix [N m/rad] (positive
        definite; or complex, a dynamic stiffness K_j(jω); or a stack of them, e.g. over a band).

    Returns
    -------
    ndarray, shape (6, 6) or (F, 6, 6)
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
    if k.ndim == 3 and k.shape[1:] == (n, n) and np.all(np.isfinite(k)):   # a stack: C_f = Tᵀ K_f⁻¹ T each
        return t.T @ np.linalg.solve(k, np.broadcast_to(t.astype(k.dtype), (k.shape[0],) + t.shape))
    if k.shape != (n, n) or not np.all(np.isfinite(k)):
        raise ParameterError(f"sole compliance: joint stiffness of shape {k.shape}; expected ({n},), ({n}, {n}) or "
                             f"(F, {n}, {n}), "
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
    return float(sole_motion_stiffness(torque_map, joint_stiffness, np.eye(6)[5:])[0])


def rotation_screw(point, axis) -> np.ndarray:
    """The unit motion [v; ω] of the closing sole's frame in a rotation about the line through ``point`` along ``axis``.

    ω = e (unit), and the frame's origin moves with v = ω × (0 − p) = p × e: the coordinates of
    :func:`sole_compliance`'s [Δp; Δφ].

    Parameters
    ----------
    point : array_like, shape (3,) or (..., 3)
        A point of the line, in the closing sole's axes relative to its origin [m] (or many lines').
    axis : array_like, shape (3,) or (..., 3)
        Its direction [-] (normalised here; broadcast against ``point``).

    Returns
    -------
    ndarray, shape (6,) or (..., 6)
        [m/rad, -]: the origin's displacement and the rotation per radian.

    Raises
    ------
    ParameterError
        Not 3-vectors, a value not finite, or an axis of zero length.

    Examples
    --------
    A turn about the vertical through a point 0.1 m to the left moves the origin 0.1 m forward
    per radian (the point stays, the origin swings about it):

    >>> print(rotation_screw([0.0, 0.1, 0.0], [0.0, 0.0, 1.0]).tolist())
    [0.1, 0.0, 0.0, 0.0, 0.0, 1.0]
    """
    p = np.asarray(point, dtype=float)
    e = np.asarray(axis, dtype=float)
    if p.shape[-1:] != (3,) or e.shape[-1:] != (3,) or not (np.all(np.isfinite(p)) and np.all(np.isfinite(e))):
        raise ParameterError(f"rotation screw: point {p.tolist()} m and axis {e.tolist()}; expected finite 3-vectors, "
                             "the axis not zero")
    size = np.linalg.norm(e, axis=-1, keepdims=True)
    if not np.all(size > 0):
        raise ParameterError(f"rotation screw: axis {e.tolist()}; expected finite 3-vectors, the axis not zero")
    e = np.broadcast_to(e / size, np.broadcast_shapes(p.shape, e.shape))
    return np.concatenate([np.cross(p, e), e], axis=-1)


def closure_stiffness_matrix(torque_map, joint_stiffness) -> np.ndarray | None:
    """C⁻¹: the closing sole's wrench per unit of its motion [v; ω], or None where the chain is rigid.

    Parameters
    ----------
    torque_map : array_like, shape (n, 6)
        T [N m per N, N m per N m].
    joint_stiffness : array_like, shape (n,), (n, n) or (F, n, n)
        K_j [N m/rad] (complex: a dynamic stiffness; a stack: one C⁻¹ each).

    Returns
    -------
    ndarray, shape (6, 6) or (F, 6, 6), or None
        [N/m, N/rad; N m/m, N m/rad]; None where T is rank-deficient (fewer than six joints, or a
        direction of the sole's wrench no joint torque reaches: the chain is rigid there).
    """
    t = np.asarray(torque_map, dtype=float)
    if t.ndim != 2 or t.shape[1] != 6:
        raise ParameterError(f"sole stiffness: torque map of shape {t.shape}; expected (n, 6)")
    if t.shape[0] < 6:
        return None
    s = np.linalg.svd(t, compute_uv=False)
    if s[-1] <= RANK_TOLERANCE * s[0]:
        return None
    return np.linalg.inv(sole_compliance(t, joint_stiffness))


def sole_motion_stiffness(torque_map, joint_stiffness, screws) -> np.ndarray:
    """K_s = |sᵀ C⁻¹ s|: the chain's stiffness against each one-degree motion s of the closing sole, the rest held.

    The sole moving by q s (q its amount, every other component of its motion held by the ground)
    changes its wrench by C⁻¹ s q, whose work-conjugate part sᵀ C⁻¹ s q opposes the motion: a
    rotation about an edge (:func:`rotation_screw`) gives the moment about that edge per radian;
    e_z, K_yaw (:func:`sole_twist_stiffness`). A motion of the *other* sole relative to the ground
    is the opposite motion of this one relative to it, the same K_s.

    Parameters
    ----------
    torque_map : array_like, shape (n, 6)
        T [N m per N, N m per N m].
    joint_stiffness : array_like, shape (n,) or (n, n)
        K_j [N m/rad] (complex: a dynamic stiffness; the magnitude is returned).
    screws : array_like, shape (m, 6)
        Unit motions [v; ω] [m per unit, rad per unit].

    Returns
    -------
    ndarray, shape (m,)
        [N/m for a translation, N m/rad for a rotation]; ``inf`` where T is rank-deficient.

    Examples
    --------
    The yaw screw gives K_yaw:

    >>> import numpy as np
    >>> t, k = np.diag([1, 1, 1, 1, 1, 0.05]), np.full(6, 8400.0)
    >>> print(np.round(sole_motion_stiffness(t, k, [[0, 0, 0, 0, 0, 1]])).tolist())
    [3360000.0]
    """
    s = np.atleast_2d(np.asarray(screws, dtype=float))
    if s.shape[1] != 6:
        raise ParameterError(f"sole motion stiffness: screws of shape {s.shape}; expected (m, 6)")
    return motion_stiffness_of(closure_stiffness_matrix(torque_map, joint_stiffness), s)


def sole_shear_stiffness(torque_map, joint_stiffness) -> float:
    """K_t: the softest the chain resists a slide of the closing sole in its plane, its other four motions held.

    The smallest singular value of the tangential block (C⁻¹)_xy,xy: a slide δ in any direction
    changes the sole's tangential force by at least K_t |δ|.

    Parameters
    ----------
    torque_map : array_like, shape (n, 6)
        T [N m per N, N m per N m].
    joint_stiffness : array_like, shape (n,) or (n, n)
        K_j [N m/rad] (complex: a dynamic stiffness).

    Returns
    -------
    float
        [N/m]; ``inf`` where T is rank-deficient.

    Examples
    --------
    Six joints each turning one component through 0.5 m of lever: 8400 / 0.25 N/m.

    >>> import numpy as np
    >>> round(sole_shear_stiffness(np.diag([0.5, 0.5, 1, 1, 1, 1]), np.full(6, 8400.0)))
    33600
    """
    return shear_stiffness_of(closure_stiffness_matrix(torque_map, joint_stiffness))


def motion_stiffness_of(stiffness, screws) -> np.ndarray:
    """|sᵀ K s| per screw of a closure stiffness matrix (:func:`sole_motion_stiffness`).

    Parameters
    ----------
    stiffness : ndarray, shape (6, 6) or (F, 6, 6), or None
        C⁻¹ (:func:`closure_stiffness_matrix`) [N/m, N/rad; N m/m, N m/rad]; a stack: the least
        magnitude over it; None: rigid.
    screws : array_like, shape (m, 6)
        Unit motions [v; ω] [m per unit, rad per unit].

    Returns
    -------
    ndarray, shape (m,)
        [N/m, N m/rad] (``inf`` for a rigid chain).
    """
    s = np.atleast_2d(np.asarray(screws, dtype=float))
    if stiffness is None:
        return np.full(s.shape[0], np.inf)
    k = np.asarray(stiffness)
    return np.min(np.abs(np.einsum("mi,...ij,mj->...m", s, k, s)).reshape(-1, s.shape[0]), axis=0)


def shear_stiffness_of(stiffness) -> float:
    """σ_min of the tangential block of a closure stiffness matrix (:func:`sole_shear_stiffness`).

    Parameters
    ----------
    stiffness : ndarray, shape (6, 6) or (F, 6, 6), or None
        C⁻¹ [N/m, N/rad; N m/m, N m/rad]; a stack: the least over it; None: rigid.

    Returns
    -------
    float
        [N/m] (``inf`` for a rigid chain).
    """
    if stiffness is None:
        return float("inf")
    return float(np.min(np.linalg.svd(np.asarray(stiffness)[..., :2, :2], compute_uv=False)[..., -1]))
