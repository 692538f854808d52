"""The sole: a convex polygon in its sole frame, and the friction coefficient, both validated.

The sole frame has x forward, y left and z up out of the ground, its origin on the sole's plane
(the legs' ``r_sole`` / ``l_sole`` frames: under the ankle). A sole is a convex polygon of
non-zero area in that plane; its vertices are the contact points of the contact laws
(:mod:`compliantctl.contact.rigid_stepping`, :mod:`compliantctl.contact.compliant`). The
vertices are stored counter-clockwise (seen from above, +z), whatever order they came in, so
that the inward normal of edge i (from vertex i to vertex i + 1) is the edge turned by +90°.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from .._readonly import readonly
from ..errors import FrictionCoefficientError, SolePolygonError
from ..validation import check_scalar

__all__ = ["SolePolygon", "check_friction_coefficient"]

#: Relative tolerance of the convexity and area tests (of the polygon's size squared).
_RELATIVE_TOLERANCE = 1e-12


@dataclass(frozen=True, eq=False)  # arrays inside: compare by identity, not elementwise
class SolePolygon:
    """A convex sole polygon (x, y) in the sole frame [m], counter-clockwise.

    Parameters
    ----------
    vertices : array_like, shape (m, 2)
        The corners (x forward, y left) [m], m ≥ 3, in either orientation (stored
        counter-clockwise, starting from the given first vertex). A vertex on the line of its
        neighbours is allowed (it is one more contact point on an edge).
    name : str, optional
        The foot or body the sole belongs to, used in messages and contact reports.

    Raises
    ------
    SolePolygonError
        Fewer than three vertices, a non-finite coordinate, a repeated vertex, zero area, a
        reflex (non-convex) corner or a self-intersecting outline; the message names the
        vertex and says what to change.

    Examples
    --------
    >>> sole = SolePolygon.rectangle(0.14, 0.07, center_offset=0.02, name="r_sole")
    >>> round(sole.area, 6), sole.centroid.round(3).tolist()
    (0.0098, [0.02, 0.0])
    """

    vertices: np.ndarray
    name: str = "sole"
    area: float = field(init=False)
    centroid: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        try:
            pts = np.array(self.vertices, dtype=float)
        except (TypeError, ValueError):
            raise SolePolygonError(f"sole {self.name!r}: expected vertices as an (m, 2) array of numbers [m], got "
                                   f"{self.vertices!r}") from None
        if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 3:
            raise SolePolygonError(f"sole {self.name!r}: expected at least three (x, y) vertices [m], got shape "
                                   f"{pts.shape}")
        if not np.all(np.isfinite(pts)):
            raise SolePolygonError(f"sole {self.name!r}: expected finite vertex coordinates [m], got {pts.tolist()}")
        size = float(np.max(np.ptp(pts, axis=0)))
        edges = np.roll(pts, -1, axis=0) - pts
        lengths = np.linalg.norm(edges, axis=1)
        if size == 0 or np.any(lengths <= _RELATIVE_TOLERANCE * size):
            i = int(np.argmin(lengths))
            raise SolePolygonError(f"sole {self.name!r}: vertex {i} {pts[i].tolist()} m repeats vertex "
                                   f"{(i + 1) % len(pts)}; give each corner once")
        signed_area = 0.5 * float(np.sum(pts[:, 0] * np.roll(pts[:, 1], -1) - np.roll(pts[:, 0], -1) * pts[:, 1]))
        if abs(signed_area) <= _RELATIVE_TOLERANCE * size ** 2:
            raise SolePolygonError(f"sole {self.name!r}: the vertices {pts.tolist()} m enclose zero area (all on one "
                                   "line); expected a polygon of non-zero area")
        if signed_area < 0:  # clockwise: reverse, keeping the first vertex first
            pts = np.concatenate([pts[:1], pts[:0:-1]])
            edges = np.roll(pts, -1, axis=0) - pts
        turns = edges[:, 0] * np.roll(edges, -1, axis=0)[:, 1] - edges[:, 1] * np.roll(edges, -1, axis=0)[:, 0]
        reflex = np.flatnonzero(turns < -_RELATIVE_TOLERANCE * size ** 2)
        if reflex.size:
            i = int((reflex[0] + 1) % len(pts))
            raise SolePolygonError(f"sole {self.name!r}: the polygon is not convex: it turns inward at vertex {i} "
                                   f"{pts[i].tolist()} m; expected a convex sole (use its convex hull)")
        heading = np.arctan2(edges[:, 1], edges[:, 0])
        winding = float(np.sum(np.mod(np.diff(np.append(heading, heading[0])) + math.pi, 2 * math.pi) - math.pi))
        if winding > 3 * math.pi:  # a convex outline turns once (2π); a star polygon twice or more
            raise SolePolygonError(f"sole {self.name!r}: the outline {pts.tolist()} m crosses itself (it winds "
                                   f"{winding / (2 * math.pi):.0f} times); list the corners in order around the sole")
        centroid = np.zeros(2)
        nxt = np.roll(pts, -1, axis=0)
        cross = pts[:, 0] * nxt[:, 1] - nxt[:, 0] * pts[:, 1]
        centroid[:] = np.sum((pts + nxt) * cross[:, None], axis=0) / (6.0 * abs(signed_area))
        object.__setattr__(self, "vertices", readonly(pts))
        object.__setattr__(self, "area", abs(signed_area))
        object.__setattr__(self, "centroid", readonly(centroid))

    @classmethod
    def rectangle(cls, length: float, width: float, *, center_offset: float = 0.0, name: str = "sole") -> SolePolygon:
        """A rectangular sole aligned with the sole frame (the legs' and the pattern files' feet).

        Parameters
        ----------
        length, width : float
            Size along x and y [m] (> 0).
        center_offset : float, optional
            How far the rectangle's centre lies ahead (+x) of the sole frame's origin [m]
            (:class:`compliantctl.walking.patterns.FootGeometry`'s ``center_offset``).
        name : str, optional
            The foot's name.

        Returns
        -------
        SolePolygon
            Corners rear-right, front-right, front-left, rear-left (counter-clockwise).

        Raises
        ------
        SolePolygonError
            A length or width that is not a positive length.
        """
        a = check_scalar(f"sole {name!r} length", length, unit="m", positive=True, error=SolePolygonError)
        b = check_scalar(f"sole {name!r} width", width, unit="m", positive=True, error=SolePolygonError)
        c = check_scalar(f"sole {name!r} center_offset", center_offset, unit="m", error=SolePolygonError)
        return cls(vertices=[(c - a / 2, -b / 2), (c + a / 2, -b / 2), (c + a / 2, b / 2), (c - a / 2, b / 2)],
                   name=name)

    @property
    def edge_count(self) -> int:
        """Number of edges (= vertices)."""
        return int(self.vertices.shape[0])

    def edge_distances(self, point) -> np.ndarray:
        """Signed distance of ``point`` from each edge's line, positive on the inner side [m].

        Parameters
        ----------
        point : array_like, shape (2,) or (..., 2)
            (x, y) in the sole frame [m], e.g. a centre of pressure (or a series of them).

        Returns
        -------
        ndarray, shape (m,) or (..., m)
            Entry i: distance from the line through vertices i and i + 1 [m]; all ≥ 0 exactly
            when the point lies in the polygon, and the smallest is then its distance to the
            boundary.
        """
        pts = self.vertices
        edges = np.roll(pts, -1, axis=0) - pts
        inward = np.column_stack([-edges[:, 1], edges[:, 0]]) / np.linalg.norm(edges, axis=1)[:, None]
        return np.einsum("...ij,ij->...i", np.asarray(point, dtype=float)[..., None, :] - pts, inward)

    def describe_edge(self, i: int) -> str:
        """A readable name of an edge (for a rotation's report).

        Parameters
        ----------
        i : int
            The edge, from vertex i to vertex i + 1.

        Returns
        -------
        str
            ``"edge i (x, y)-(x, y) m"``: its end vertices [m].
        """
        a, b = self.vertices[i], self.vertices[(i + 1) % self.edge_count]
        return f"edge {i} ({a[0]:+.4g}, {a[1]:+.4g})-({b[0]:+.4g}, {b[1]:+.4g}) m"


def check_friction_coefficient(mu, *, name: str = "friction coefficient mu") -> float:
    """μ as a float, or a :class:`~compliantctl.errors.FrictionCoefficientError`.

    Parameters
    ----------
    mu : float
        Coulomb friction coefficient [-], ≥ 0 (0: frictionless).
    name : str, optional
        What to call it in the message (e.g. the scenario key).

    Returns
    -------
    float
        μ.

    Raises
    ------
    FrictionCoefficientError
        μ negative, not finite or not a number.
    """
    return check_scalar(name, mu, nonnegative=True, error=FrictionCoefficientError)
