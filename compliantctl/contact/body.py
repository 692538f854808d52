"""A rigid body standing on its sole (a foot, a block), its state and the pushes acting on it.

The body frame has its origin at the centre of mass; the sole frame is fixed in the body with
the same axes, at ``sole_origin`` (so a flat sole means an upright body). The contact points of
the contact laws are the sole's vertices, ``contact_points`` in the body frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._readonly import readonly
from ..errors import ParameterError
from ..validation import check_matrix, check_scalar
from .sole import SolePolygon

__all__ = ["RigidBody", "BodyState", "Push", "rotation_about", "tilt_angle", "exponential_rotation", "cross_rows"]


@dataclass(frozen=True, kw_only=True, eq=False)  # arrays inside: compare by identity, not elementwise
class RigidBody:
    """A rigid body with a flat sole.

    Parameters
    ----------
    name : str
        The body (foot) name used in contact reports.
    mass : float
        m [kg] (> 0).
    inertia : array_like, shape (3, 3)
        Inertia about the centre of mass in body axes [kg m^2], symmetric positive definite.
    sole : SolePolygon
        The sole polygon in the sole frame [m].
    sole_origin : array_like, shape (3,)
        The sole frame's origin in the body frame [m] (e.g. (0, 0, −h/2) for a box of height h).

    Attributes
    ----------
    contact_points : ndarray, shape (m, 3)
        The sole's vertices in the body frame [m].
    inertia_inverse : ndarray, shape (3, 3)
        The inverse of ``inertia`` [1/(kg m^2)].
    translational_delassus : ndarray, shape (3m, 3m)
        The contact points' velocity per impulse of the translation alone, blocks I/m [1/kg].
    """

    name: str
    mass: float
    inertia: np.ndarray
    sole: SolePolygon
    sole_origin: np.ndarray
    contact_points: np.ndarray = field(init=False)
    inertia_inverse: np.ndarray = field(init=False, repr=False)
    translational_delassus: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        check_scalar(f"body {self.name!r} mass", self.mass, unit="kg", positive=True)
        inertia = check_matrix(f"body {self.name!r} inertia", self.inertia, (3, 3))
        if not np.allclose(inertia, inertia.T, rtol=1e-12, atol=0) or np.min(np.linalg.eigvalsh(inertia)) <= 0:
            raise ParameterError(f"body {self.name!r} inertia: expected a symmetric positive definite matrix "
                                 f"[kg m^2], got {inertia.tolist()}")
        origin = check_matrix(f"body {self.name!r} sole_origin", self.sole_origin, (3,))
        points = np.column_stack([self.sole.vertices, np.zeros(self.sole.edge_count)]) + origin
        object.__setattr__(self, "mass", float(self.mass))
        object.__setattr__(self, "inertia", readonly(inertia))
        object.__setattr__(self, "sole_origin", readonly(origin))
        object.__setattr__(self, "contact_points", readonly(points))
        object.__setattr__(self, "inertia_inverse", readonly(np.linalg.inv(inertia)))
        m = points.shape[0]
        object.__setattr__(self, "translational_delassus", readonly(np.kron(np.ones((m, m)), np.eye(3)) / self.mass))

    @classmethod
    def box(cls, name: str, mass: float, length: float, width: float, height: float) -> RigidBody:
        """A homogeneous box standing on its bottom face (the sole: length × width, centred).

        Parameters
        ----------
        name : str
            Body name.
        mass : float
            m [kg].
        length, width, height : float
            Edges along x, y, z [m].

        Returns
        -------
        RigidBody
            Inertia m/12 diag(w² + h², l² + h², l² + w²), sole 0.5 h below the centre.
        """
        sole = SolePolygon.rectangle(length, width, name=name)
        h = check_scalar(f"body {name!r} height", height, unit="m", positive=True)
        a, b = float(length), float(width)
        inertia = mass / 12.0 * np.diag([b * b + h * h, a * a + h * h, a * a + b * b])
        return cls(name=name, mass=mass, inertia=inertia, sole=sole, sole_origin=np.array([0.0, 0.0, -h / 2]))


@dataclass(frozen=True, kw_only=True, eq=False)  # arrays inside: compare by identity, not elementwise
class BodyState:
    """Where a body is and how it moves, in world axes (z up, the ground at z = 0).

    Parameters
    ----------
    position : array_like, shape (3,)
        Centre of mass [m].
    rotation : array_like, shape (3, 3)
        Body-to-world rotation [-].
    velocity : array_like, shape (3,)
        Centre-of-mass velocity [m/s].
    angular_velocity : array_like, shape (3,)
        [rad/s], world axes.
    """

    position: np.ndarray
    rotation: np.ndarray
    velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))
    angular_velocity: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        rot = check_matrix("body rotation", self.rotation, (3, 3))
        if not np.allclose(rot.T @ rot, np.eye(3), atol=1e-9) or np.linalg.det(rot) < 0:
            raise ParameterError(f"body rotation: expected a rotation matrix (orthonormal, det +1), got {rot.tolist()}")
        object.__setattr__(self, "rotation", readonly(rot))
        for key in ("position", "velocity", "angular_velocity"):
            object.__setattr__(self, key, readonly(check_matrix(f"body {key}", getattr(self, key), (3,))))

    @classmethod
    def resting(cls, body: RigidBody, *, rotation=None, pivot: int | None = None) -> BodyState:
        """The body with its lowest contact point on the ground, at rest.

        Parameters
        ----------
        body : RigidBody
            The body.
        rotation : array_like, shape (3, 3), optional
            Its orientation (default upright: the sole flat).
        pivot : int, optional
            The contact point placed on the ground (default the lowest).

        Returns
        -------
        BodyState
            COM above the world origin, the chosen contact point at z = 0.
        """
        rot = np.eye(3) if rotation is None else np.asarray(rotation, dtype=float)
        heights = (body.contact_points @ rot.T)[:, 2]
        k = int(np.argmin(heights)) if pivot is None else int(pivot)
        return cls(position=np.array([0.0, 0.0, -heights[k]]), rotation=rot)


@dataclass(frozen=True, kw_only=True, eq=False)  # arrays inside: compare by identity, not elementwise
class Push:
    """A force on the body during a time window, constant or ramped: F(t) = force + rate (t − start).

    Parameters
    ----------
    force : array_like, shape (3,)
        World axes [N], at ``start``.
    point : array_like, shape (3,)
        Where it acts, body frame [m] (default the centre of mass).
    start, stop : float
        It acts for start ≤ t < stop [s] (default: always).
    rate : array_like, shape (3,)
        dF/dt, world axes [N/s] (default 0: constant).
    """

    force: np.ndarray
    point: np.ndarray = field(default_factory=lambda: np.zeros(3))
    start: float = 0.0
    stop: float = math.inf
    rate: np.ndarray = field(default_factory=lambda: np.zeros(3))

    def __post_init__(self) -> None:
        object.__setattr__(self, "force", readonly(check_matrix("push force", self.force, (3,))))
        object.__setattr__(self, "point", readonly(check_matrix("push point", self.point, (3,))))
        object.__setattr__(self, "rate", readonly(check_matrix("push rate", self.rate, (3,))))
        check_scalar("push start", self.start, unit="s")
        if not self.stop > self.start:
            raise ParameterError(f"push: expected stop > start, got start {self.start} s, stop {self.stop} s")

    def at(self, t: float) -> np.ndarray | None:
        """The force at a time, or None outside the window.

        Parameters
        ----------
        t : float
            Time [s].

        Returns
        -------
        ndarray, shape (3,), or None
            The force, world axes [N].
        """
        if not self.start <= t < self.stop:
            return None
        return self.force + self.rate * (t - self.start)


def rotation_about(axis, angle: float) -> np.ndarray:
    """The rotation by an angle about an axis.

    Parameters
    ----------
    axis : array_like, shape (3,)
        The axis (any length, normalised here) [-].
    angle : float
        [rad], right-handed about ``axis``.

    Returns
    -------
    ndarray, shape (3, 3)
        The rotation matrix [-].
    """
    k = np.asarray(axis, dtype=float)
    return exponential_rotation(k / np.linalg.norm(k) * angle)


def exponential_rotation(rotation_vector: np.ndarray) -> np.ndarray:
    """exp([φ]×): the rotation by a rotation vector (Rodrigues' formula).

    Parameters
    ----------
    rotation_vector : ndarray, shape (3,)
        φ: the axis times the angle [rad].

    Returns
    -------
    ndarray, shape (3, 3)
        The rotation matrix [-].
    """
    angle = float(np.linalg.norm(rotation_vector))
    if angle < 1e-300:
        return np.eye(3)
    k = rotation_vector / angle
    kx = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * kx + (1.0 - np.cos(angle)) * (kx @ kx)


def cross_rows(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a × b row by row, without :func:`numpy.cross`'s overhead.

    Parameters
    ----------
    a, b : ndarray, shape (3,) or (m, 3)
        Vectors (any units), broadcast against each other.

    Returns
    -------
    ndarray, shape (3,) or (m, 3)
        The cross products (the product of the units).
    """
    a = np.asarray(a)
    b = np.asarray(b)
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1], a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def tilt_angle(rotation):
    """Angle between the body's z axis and the world's vertical [rad] (0: the sole flat).

    Parameters
    ----------
    rotation : array_like, shape (3, 3) or (N, 3, 3)
        Body-to-world rotation(s) [-].

    Returns
    -------
    float or ndarray, shape (N,)
        arccos R_zz [rad].
    """
    r = np.asarray(rotation, dtype=float)
    tilt = np.arccos(np.clip(r[..., 2, 2], -1.0, 1.0))
    return float(tilt) if tilt.ndim == 0 else tilt
