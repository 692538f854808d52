"""The contact wrench cone of a flat sole: the yaw moment friction over the sole can hold.

A flat rigid sole pressed on flat ground with Coulomb friction μ transmits exactly the wrenches
that forces f_i at its vertices v_i, each inside its friction cone ‖(f_ix, f_iy)‖ ≤ μ f_iz, can
make: f = Σ f_i, m = Σ v_i × f_i (about the sole frame's origin). Pressure and friction at any
point of a convex sole are a convex combination of the vertices' (the point is one of them, and
the wrench of a force at a point is linear in the point), so the vertices' cones generate the
whole set: the contact wrench cone (CWC; Caron, Pham and Nakamura, "Stability of surface
contacts for humanoid robots: closed-form formulae of the contact wrench cone for rectangular
support areas", ICRA 2015).

Its projection on (f, m_x, m_y) is the three conditions of
:func:`~compliantctl.contact.wrench.admissibility` — f_z ≥ 0, the centre of pressure inside the
sole, ‖f_t‖ ≤ μ f_z. What the cone adds is the yaw moment m_z (torsional friction): given the
other five components the sole holds m_z only within an interval [τ_min, τ_max], narrower the
more of the friction the tangential force already takes and the nearer the centre of pressure
is to an edge. With f_t = 0 and the centre of pressure at the centre of a rectangle of half
sizes X, Y it is ±μ f_z √(X² + Y²) (all the friction at the corners, tangent to the circle
through them).

The cone is built as a polyhedral *outer* approximation: each vertex's circular cone replaced
by the circumscribed pyramid of ``sides`` faces (its cross-section a regular polygon around the
circle of radius μ, one face normal along +x), which is at most 1/cos(π/sides) − 1 wider
(16 sides: 2.0 %). So a yaw moment outside the interval is certainly more than the sole can
hold (the test never fails a wrench a real sole holds), and with ``sides = 4`` the pyramid is
the axis-aligned |f_x|, |f_y| ≤ μ f_z of Caron et al., whose closed form the tests compare
with. The cone's faces come from the convex hull (Qhull, through :class:`scipy.spatial.ConvexHull`)
of the generators' cross-section at f_z = 1, built once per sole and μ.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import ConvexHull

from .._readonly import readonly
from ..errors import ParameterError
from .sole import SolePolygon, check_friction_coefficient

__all__ = ["ContactWrenchCone", "contact_wrench_cone", "DEFAULT_SIDES"]

#: Faces of the pyramid that replaces each vertex's friction cone (the cone at most 2.0 % wider).
DEFAULT_SIDES = 16


@dataclass(frozen=True, eq=False)
class ContactWrenchCone:
    """The wrenches a flat sole can hold, as half-spaces through the origin (module docstring).

    Attributes
    ----------
    sole : SolePolygon
        The sole [m].
    mu : float
        Coulomb friction coefficient μ [-].
    sides : int
        Faces of the pyramid around each vertex's friction cone.
    faces : ndarray, shape (F, 6)
        Rows a with a · w ≤ 0 for every wrench w = (f_x, f_y, f_z, m_x, m_y, m_z) of the cone
        (the ground's force [N] and moment about the sole frame's origin [N m], sole frame), each
        row of unit norm in the scaled coordinates the hull was taken in; f_z ≥ 0 is not among
        them. Empty when μ = 0 (the cone then holds no tangential force and no yaw moment).
    """

    sole: SolePolygon
    mu: float
    sides: int
    faces: np.ndarray

    def __post_init__(self) -> None:
        # the faces split once by the sign of their m_z coefficient: m_z <= upper . w' on those with a
        # positive one, m_z >= lower . w' on those with a negative one (w' the other five components),
        # and the rest bounding w' alone
        a = np.asarray(self.faces, dtype=float)
        yaw = a[:, 5]
        flat = np.abs(yaw) <= 1e-12 * np.max(np.abs(a), axis=1, initial=0.0)
        up, down = (yaw > 0) & ~flat, (yaw < 0) & ~flat
        object.__setattr__(self, "_upper", readonly(-a[up, :5] / yaw[up, None]))
        object.__setattr__(self, "_lower", readonly(-a[down, :5] / yaw[down, None]))
        object.__setattr__(self, "_projection", readonly(a[flat, :5]))
        object.__setattr__(self, "_length", _length(self.sole.vertices))

    def yaw_limits(self, force, moment) -> tuple[np.ndarray, np.ndarray]:
        """[τ_min, τ_max]: the yaw moments the sole holds with the other five components given.

        Parameters
        ----------
        force : array_like, shape (3,) or (N, 3)
            (f_x, f_y, f_z) [N], sole frame.
        moment : array_like, shape (3,) or (N, 3)
            About the sole frame's origin [N m]; its m_z is not used.

        Returns
        -------
        tau_min, tau_max : ndarray, shape () or (N,)
            About the sole frame's origin [N m]. NaN where f_z ≤ 0 or where the force, m_x and
            m_y alone are outside the cone's projection (no yaw moment makes the wrench
            admissible: the centre of pressure or the friction cone fails first).
        """
        f = np.asarray(force, dtype=float)
        m = np.asarray(moment, dtype=float)
        fz = f[..., 2]
        if self.mu == 0.0:
            # no friction: a yaw moment about the origin needs a tangential force; with none, only zero
            lo = np.where((fz > 0) & (f[..., 0] == 0) & (f[..., 1] == 0), 0.0, np.nan)
            return lo, lo.copy()
        rest = np.concatenate([f, m[..., :2]], axis=-1)                 # (..., 5): w without m_z
        scale = np.abs(f).sum(axis=-1) + np.abs(m[..., :2]).sum(axis=-1) / self._length
        hi = np.min(rest @ self._upper.T, axis=-1, initial=np.inf)
        lo = np.max(rest @ self._lower.T, axis=-1, initial=-np.inf)
        inside = np.all(rest @ self._projection.T <= 1e-9 * scale[..., None], axis=-1)
        ok = (fz > 0) & inside & (lo <= hi + 1e-9 * scale * self._length)
        return np.where(ok, lo, np.nan), np.where(ok, hi, np.nan)

    def yaw_margin(self, force, moment, *, limits=None) -> np.ndarray:
        """min(τ_max − m_z, m_z − τ_min): how far the yaw moment lies inside its limits.

        Parameters
        ----------
        force, moment : array_like, shape (3,) or (N, 3)
            [N], about the sole frame's origin [N m].
        limits : tuple of array_like, optional
            (τ_min, τ_max) of these wrenches already computed by :meth:`yaw_limits` [N m].

        Returns
        -------
        ndarray, shape () or (N,)
            [N m]; negative outside the limits, NaN where they do not exist (:meth:`yaw_limits`).
        """
        lo, hi = self.yaw_limits(force, moment) if limits is None else limits
        mz = np.asarray(moment, dtype=float)[..., 2]
        with np.errstate(invalid="ignore"):
            return np.minimum(hi - mz, mz - lo)

    def contains(self, force, moment) -> np.ndarray:
        """Whether each wrench lies in the cone (f_z ≥ 0 and every face), up to rounding.

        Parameters
        ----------
        force, moment : array_like, shape (3,) or (N, 3)
            [N], about the sole frame's origin [N m].

        Returns
        -------
        ndarray of bool, shape () or (N,)
        """
        lo, hi = self.yaw_limits(force, moment)
        mz = np.asarray(moment, dtype=float)[..., 2]
        tol = 1e-9 * (np.abs(lo) + np.abs(hi) + 1e-12)
        return np.isfinite(lo) & (mz >= lo - tol) & (mz <= hi + tol)


def _length(vertices) -> float:
    """The sole's size: its farthest vertex from the frame's origin [m] (the moments' scale)."""
    return float(np.max(np.linalg.norm(np.asarray(vertices, dtype=float), axis=1)))


def contact_wrench_cone(sole: SolePolygon, mu: float, *, sides: int = DEFAULT_SIDES) -> ContactWrenchCone:
    """The contact wrench cone of ``sole`` with friction ``mu`` (module docstring), built once per sole and μ.

    Parameters
    ----------
    sole : SolePolygon
        The sole [m] (its vertices are the contact points).
    mu : float
        Coulomb friction coefficient μ [-] (≥ 0).
    sides : int, optional
        Faces of the pyramid circumscribing each vertex's friction cone (≥ 3; default 16: the
        cone at most 1/cos(π/16) − 1 = 2.0 % wider than Coulomb's; 4: the axis-aligned pyramid
        |f_x|, |f_y| ≤ μ f_z of Caron et al. 2015).

    Returns
    -------
    ContactWrenchCone

    Raises
    ------
    FrictionCoefficientError
        μ < 0 or not finite.
    ParameterError
        ``sides`` not an integer ≥ 3.

    Examples
    --------
    >>> sole = SolePolygon.rectangle(0.14, 0.07)          # half sizes X = 0.07, Y = 0.035 m
    >>> cone = contact_wrench_cone(sole, 0.5)
    >>> lo, hi = cone.yaw_limits([0.0, 0.0, 100.0], [0.0, 0.0, 0.0])
    >>> round(float(hi), 2), round(0.5 * 100 * (0.07 ** 2 + 0.035 ** 2) ** 0.5, 2)   # 2 % above Coulomb's
    (3.96, 3.91)
    """
    mu = check_friction_coefficient(mu)
    if isinstance(sides, bool) or not isinstance(sides, (int, np.integer)) or sides < 3:
        raise ParameterError(f"contact wrench cone: sides must be an integer >= 3 (the faces of each vertex's "
                             f"friction pyramid), got {sides!r}")
    vertices = tuple(tuple(float(c) for c in v) for v in np.asarray(sole.vertices, dtype=float))
    return ContactWrenchCone(sole=sole, mu=mu, sides=int(sides), faces=_faces(vertices, mu, int(sides)))


@functools.lru_cache(maxsize=64)
def _faces(vertices: tuple, mu: float, sides: int) -> np.ndarray:
    """The cone's faces (F, 6) for the sole's vertices (hashable), μ and the pyramid's sides."""
    if mu == 0.0:
        return readonly(np.zeros((0, 6)))
    v = np.array(vertices)
    length = _length(v)
    # the circumscribed regular polygon of the circle of radius mu: corners at radius mu / cos(pi / sides),
    # half a side off the x axis, so that one face's normal is +x (sides = 4: |f_x|, |f_y| <= mu f_z)
    angle = math.pi / sides + 2 * math.pi * np.arange(sides) / sides
    radius = mu / math.cos(math.pi / sides)
    gx, gy = radius * np.cos(angle), radius * np.sin(angle)
    points = []
    for x, y in v:
        # the generator (g_x, g_y, 1) at (x, y, 0): its moment about the origin (y, -x, x g_y - y g_x);
        # scaled coordinates (f / mu, m / length, m_z / (mu length)) for a well-conditioned hull
        points.append(np.column_stack([gx / mu, gy / mu, np.full(sides, y / length), np.full(sides, -x / length),
                                       (x * gy - y * gx) / (mu * length)]))
    hull = ConvexHull(np.vstack(points))
    normal, offset = hull.equations[:, :5], hull.equations[:, 5]
    # n · s + c ≤ 0 with s the scaled wrench per unit f_z: homogeneous in w = (f_x, f_y, f_z, m_x, m_y, m_z)
    faces = np.column_stack([normal[:, 0] / mu, normal[:, 1] / mu, offset, normal[:, 2] / length,
                             normal[:, 3] / length, normal[:, 4] / (mu * length)])
    return readonly(faces)
