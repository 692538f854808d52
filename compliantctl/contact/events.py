"""What a sole does on the ground: its support mode, the transitions between modes, and falls.

A sole's support mode follows from which of its vertices touch the ground: all of them (flat),
those of one edge (rotating about that edge), one vertex (rotating about it), two opposite ones
(rotating about the line through them) or none (lifted). A change of mode, or a sliding contact
starting or stopping, is a :class:`ContactEvent` with the time, the body and the cause; a
:class:`FallReport` says when and why a run fell (:class:`FallCriterion`). These are the
records the verification's checks read.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..validation import check_scalar
from .sole import SolePolygon
from .wrench import Violation

__all__ = ["SupportMode", "ContactEvent", "FallCriterion", "FallReport", "support_mode", "FLAT", "EDGE", "VERTEX",
           "LINE", "LIFTED", "LIFT_OFF", "ROTATION", "TOUCHDOWN", "FLAT_AGAIN", "SLIP", "STICK", "SPIN"]

# support modes
FLAT = "flat"
EDGE = "edge"
VERTEX = "vertex"
LINE = "line"
LIFTED = "lifted"
# event kinds
LIFT_OFF = "lift_off"
ROTATION = "rotation"
TOUCHDOWN = "touchdown"
FLAT_AGAIN = "flat"
SLIP = "slip"
STICK = "stick"
SPIN = "spin"          # a yaw moment beyond what friction over the sole holds: it would turn about its normal


@dataclass(frozen=True)
class SupportMode:
    """How a sole rests: ``kind`` and the vertices (or the edge) it rests on.

    Attributes
    ----------
    kind : str
        ``"flat"``, ``"edge"``, ``"vertex"``, ``"line"`` or ``"lifted"``.
    vertices : tuple of int
        The touching vertices (all for flat, none for lifted).
    edge : int
        For ``"edge"``: the sole edge (from vertex ``edge`` to the next); else −1.
    """

    kind: str
    vertices: tuple[int, ...]
    edge: int = -1

    def describe(self, sole: SolePolygon) -> str:
        """The mode in words.

        Parameters
        ----------
        sole : SolePolygon
            The sole the vertex and edge numbers refer to.

        Returns
        -------
        str
            E.g. ``"about edge 1 (+0.05, -0.05)-(+0.05, +0.05) m"``.
        """
        if self.kind == EDGE:
            return "about " + sole.describe_edge(self.edge)
        if self.kind == VERTEX:
            x, y = sole.vertices[self.vertices[0]]
            return f"about vertex {self.vertices[0]} ({x:+.4g}, {y:+.4g}) m"
        if self.kind == LINE:
            return f"about the line through vertices {', '.join(str(i) for i in self.vertices)}"
        return self.kind


def support_mode(sole: SolePolygon, touching: np.ndarray) -> SupportMode:
    """The support mode of a sole from which of its vertices touch the ground.

    Parameters
    ----------
    sole : SolePolygon
        The sole [m].
    touching : array of bool, shape (m,)
        Whether each vertex touches.

    Returns
    -------
    SupportMode
        Flat when every vertex touches or three not on one line do (a plane through them is
        the ground); lifted when none; else the edge, vertex or line the touching ones lie on.
    """
    idx = tuple(int(i) for i in np.flatnonzero(touching))
    m = sole.edge_count
    if len(idx) == m:
        return SupportMode(FLAT, idx)
    if not idx:
        return SupportMode(LIFTED, ())
    if len(idx) == 1:
        return SupportMode(VERTEX, idx)
    size = float(np.max(np.ptp(sole.vertices, axis=0)))
    pts = sole.vertices[list(idx)]
    distances = np.array([sole.edge_distances(p) for p in pts])  # (touching, edges)
    on_line = np.flatnonzero(np.all(np.abs(distances) <= 1e-9 * size, axis=0))
    if on_line.size:
        return SupportMode(EDGE, idx, int(on_line[0]))
    d = pts[-1] - pts[0]
    rel = pts - pts[0]
    if np.all(np.abs(rel[:, 0] * d[1] - rel[:, 1] * d[0]) <= 1e-9 * size * float(np.linalg.norm(d))):
        return SupportMode(LINE, idx)
    return SupportMode(FLAT, idx)


@dataclass(frozen=True)
class ContactEvent:
    """A transition of a body's contact.

    Attributes
    ----------
    time : float
        End of the step in which it happened [s] (the time resolution is the step).
    body : str
        The body (foot).
    kind : str
        ``"lift_off"``, ``"rotation"``, ``"touchdown"``, ``"flat"``, ``"slip"`` or ``"stick"``.
    detail : str
        The new mode in words (``"about edge 1 ..."``), or the sliding speed.
    cause : str
        Why: the contact condition the load needed to keep the sole flat and stuck broke (with
        the amount), or the motion the body already had.
    violations : tuple of Violation
        The broken conditions behind the cause (empty when the motion caused it).
    """

    time: float
    body: str
    kind: str
    detail: str
    cause: str
    violations: tuple[Violation, ...] = ()

    def __str__(self) -> str:
        return f"t = {self.time:.4f} s: {self.body} {self.kind} {self.detail} ({self.cause})"


@dataclass(frozen=True, kw_only=True)
class FallCriterion:
    """When a run has fallen.

    Parameters
    ----------
    max_tilt : float, optional
        The body (a foot) rotated farther than this from flat [rad].
    min_height : float, optional
        Its centre of mass (a pelvis) lower than this above the ground [m].
    """

    max_tilt: float | None = None
    min_height: float | None = None

    def __post_init__(self) -> None:
        if self.max_tilt is not None:
            check_scalar("fall max_tilt", self.max_tilt, unit="rad", positive=True, high=math.pi)
        if self.min_height is not None:
            check_scalar("fall min_height", self.min_height, unit="m")

    def check(self, time: float, body: str, tilt: float, height: float) -> FallReport | None:
        """A :class:`FallReport` if a sample is past a limit, else None.

        Parameters
        ----------
        time : float
            The sample's time [s].
        body : str
            The body the tilt and height belong to.
        tilt : float
            Its tilt from flat [rad].
        height : float
            Its height above the ground [m].

        Returns
        -------
        FallReport or None
            The fall (tilt first), or None.
        """
        if self.max_tilt is not None and tilt > self.max_tilt:
            return FallReport(time=time, body=body, quantity="tilt", value=tilt, limit=self.max_tilt,
                              cause=f"{body} tilted {tilt:.3g} rad ({math.degrees(tilt):.1f} deg), past the limit "
                                    f"{self.max_tilt:.3g} rad")
        if self.min_height is not None and height < self.min_height:
            return FallReport(time=time, body=body, quantity="height", value=height, limit=self.min_height,
                              cause=f"{body} at {height:.4g} m, below the limit {self.min_height:.4g} m")
        return None


@dataclass(frozen=True, kw_only=True)
class FallReport:
    """A fall: when, which body, why.

    Attributes
    ----------
    time : float
        First sample past the limit [s].
    body : str
        The body that fell.
    quantity : str
        ``"tilt"`` [rad] or ``"height"`` [m].
    value, limit : float
        The quantity then and its limit.
    cause : str
        A sentence for the report.
    """

    time: float
    body: str
    quantity: str
    value: float
    limit: float
    cause: str
