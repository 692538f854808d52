"""The multibody ZMP of a motion of the legs (not the cart-table approximation).

The ground must supply the total wrench of the motion: with a free-floating base, the first six
entries of the inverse dynamics τ = RNEA(q, v, a) are the wrench [f; n] that acts on the base,
in its own axes at its origin (Pinocchio's free-flyer convention), and for a robot touching
the world only through its feet that is the total contact wrench, gravity and every body's
inertia included. In world axes its moment about the world origin is M_O = n_w + p_b × f_w, and
the zero-moment point on the ground z = 0 is where the horizontal moment vanishes:

.. math::

    p_x = -M_{O,y} / f_z, \\qquad p_y = M_{O,x} / f_z .

For a point mass this is p = c − c_z c''/(c_z'' + g), the cart-table ZMP when c_z is constant.
"""

from __future__ import annotations

import numpy as np

from ..errors import PatternError
from ..legs.engine import PinocchioEngine

__all__ = ["contact_wrench", "multibody_zmp", "multibody_zmps", "zmp_of_wrench", "configuration_rates"]


def contact_wrench(engine: PinocchioEngine, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Total ground wrench of a motion: force f [N] and moment about the world origin M_O [N m], world axes.

    The first six entries of the free-flyer inverse dynamics τ = RNEA(q, v, a) are the wrench
    [f; n] on the base, in base axes at its origin; rotated to world axes, f_w = R_b f and
    M_O = R_b n + p_b × f_w.

    Parameters
    ----------
    engine : PinocchioEngine
        The legs with a free-floating base (:func:`compliantctl.legs.engine.load_engine`).
    q : array (nq,)
        Configuration: base position p_b [m] and orientation quaternion (x, y, z, w) [-] in the
        world, then the joint angles [rad].
    v, a : array (nv,)
        Velocity [m/s, rad/s] and acceleration [m/s^2, rad/s^2] in the tangent space: base
        twist in base axes (Pinocchio's convention), then the joint rates.

    Returns
    -------
    force : ndarray, shape (3,)
        Total ground force f_w on the robot, world axes [N] (f_z = m g for a robot at rest).
    moment : ndarray, shape (3,)
        Its moment M_O about the world origin, world axes [N m].
    """
    tau = engine.rnea(q, v, a)
    rot = engine.pin.Quaternion(np.asarray(q[3:7], dtype=float)).toRotationMatrix()
    force = rot @ tau[:3]
    moment = rot @ tau[3:6] + np.cross(q[:3], force)
    return force, moment


def zmp_of_wrench(force: np.ndarray, moment: np.ndarray) -> np.ndarray:
    """The point (x, y) of the ground z = 0 about which ``moment`` (about the origin) has no horizontal part [m].

    .. math::

        p_x = -M_{O,y} / f_z, \\qquad p_y = M_{O,x} / f_z .

    Parameters
    ----------
    force : array, shape (3,)
        Total ground force f, world axes [N].
    moment : array, shape (3,)
        Its moment M_O about the world origin, world axes [N m].

    Returns
    -------
    ndarray, shape (2,)
        ZMP (p_x, p_y) on the ground [m].

    Raises
    ------
    PatternError
        If f_z <= 0 (the ground would have to pull): the ZMP is undefined.
    """
    if not force[2] > 0:
        raise PatternError(f"the motion needs a vertical ground force of {force[2]:.3g} N (pulling on the ground): "
                           "the ZMP is undefined; the pattern accelerates downwards faster than gravity")
    return np.array([-moment[1] / force[2], moment[0] / force[2]])


def multibody_zmp(engine: PinocchioEngine, q: np.ndarray, v: np.ndarray, a: np.ndarray) -> np.ndarray:
    """ZMP (x, y) [m] of the multibody motion (q, v, a) on flat ground at z = 0.

    :func:`zmp_of_wrench` of :func:`contact_wrench`.

    Parameters
    ----------
    engine : PinocchioEngine
        The legs with a free-floating base.
    q : array (nq,)
        Configuration: base position [m] and quaternion [-] in the world, joint angles [rad].
    v, a : array (nv,)
        Velocity [m/s, rad/s] and acceleration [m/s^2, rad/s^2] (base twist in base axes).

    Returns
    -------
    ndarray, shape (2,)
        ZMP (p_x, p_y) on the ground [m].

    Raises
    ------
    PatternError
        If the vertical ground force is not positive.
    """
    return zmp_of_wrench(*contact_wrench(engine, q, v, a))


def _rotations(quaternions: np.ndarray) -> np.ndarray:
    """Rotation matrices (n, 3, 3) of unit quaternions (n, 4) stored (x, y, z, w) (Pinocchio's order)."""
    x, y, z, w = quaternions.T
    return np.stack([np.stack([1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)], -1),
                     np.stack([2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)], -1),
                     np.stack([2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)], -1)], 1)


def multibody_zmps(engine: PinocchioEngine, configs: np.ndarray, velocities: np.ndarray,
                   accelerations: np.ndarray) -> np.ndarray:
    """:func:`multibody_zmp` of every sample of a motion, shape (n, 2) [m] (one RNEA call per sample).

    The same wrench as :func:`contact_wrench` (the free-flyer rows of RNEA rotated to world axes,
    moment about the origin), with the rotations and cross products done for all samples at once.

    Parameters
    ----------
    engine : PinocchioEngine
        The legs with a free-floating base.
    configs : array, shape (n, nq)
        Configurations: base position [m] and quaternion [-] in the world, joint angles [rad].
    velocities, accelerations : array, shape (n, nv)
        [m/s, rad/s] and [m/s^2, rad/s^2] (base twist in base axes).

    Returns
    -------
    ndarray, shape (n, 2)
        ZMP (p_x, p_y) of each sample on the ground [m].

    Raises
    ------
    PatternError
        If the vertical ground force is not positive at a sample (naming the first one).
    """
    base = np.array([engine.rnea(q, v, a)[:6] for q, v, a in zip(configs, velocities, accelerations)])
    rot = _rotations(np.asarray(configs)[:, 3:7])
    force = np.einsum("kij,kj->ki", rot, base[:, :3])
    moment = np.einsum("kij,kj->ki", rot, base[:, 3:]) + np.cross(np.asarray(configs)[:, :3], force)
    pulling = np.flatnonzero(~(force[:, 2] > 0))
    if pulling.size:
        zmp_of_wrench(force[pulling[0]], moment[pulling[0]])  # raises, saying why
    return np.column_stack([-moment[:, 1] / force[:, 2], moment[:, 0] / force[:, 2]])


def configuration_rates(engine: PinocchioEngine, configs: np.ndarray, ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Tangent velocities and accelerations of equally spaced configurations, by central differences.

    v_k = (Δ_{k-1} + Δ_k) / 2 and a_k = (Δ_k − Δ_{k-1}) / T_s with Δ_k = difference(q_k, q_{k+1}) / T_s
    (Pinocchio's ``difference``: the base twist in base axes); at the two ends the one-sided
    speed and zero acceleration (the patterns start and end standing).

    Parameters
    ----------
    engine : PinocchioEngine
        The legs with a free-floating base.
    configs : array, shape (n, nq)
        Configurations at t_k = k T_s: base position [m], quaternion [-], joint angles [rad].
    ts : float
        Sample time T_s [s].

    Returns
    -------
    velocities : ndarray, shape (n, nv)
        [m/s, rad/s].
    accelerations : ndarray, shape (n, nv)
        [m/s^2, rad/s^2].
    """
    pin, model = engine.pin, engine.model
    n = len(configs)
    vel = np.zeros((n, engine.nv))
    acc = np.zeros((n, engine.nv))
    if n < 2:
        return vel, acc
    steps = np.array([pin.difference(model, configs[k], configs[k + 1]) for k in range(n - 1)]) / ts
    if n > 2:
        vel[1:-1] = (steps[:-1] + steps[1:]) / 2
        acc[1:-1] = (steps[1:] - steps[:-1]) / ts
    vel[0], vel[-1] = steps[0], steps[-1]
    return vel, acc
