"""ZMP references and foot trajectories of walking and quasi-dancing patterns.

Walking (seed section 7): footholds from the step length and width; the ZMP stands between the
feet, then for each step moves to the stance foot's centre in double support (``transfer``
shape) and stays there in single support while the swing foot lifts and lands flat; after the
last step it returns between the feet. Quasi-dancing: eqs. (3.1)–(3.2) with both feet on the
ground, entered and left by quintic splines (the deliverable's) or by the path under a septic
envelope (:class:`~compliantctl.walking.patterns.DancingSpec`). Every pattern is sampled at the preview
controller's sample time; the world frame has its origin on the ground midway between the
starting sole frames, x forward, z up.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._readonly import freeze_arrays
from ..errors import PatternError
from .patterns import DancingSpec, FootGeometry, WalkingSpec

__all__ = ["Footstep", "ZMPReference", "zmp_reference", "step_at", "smoothstep", "quintic_hermite", "swing_profile",
           "transfer_shape",
           "PHASES", "support_polygon", "inside_polygon", "check_dance_transitions"]

#: Support phases by sample: both feet, right foot only (left swinging), left foot only.
PHASES = ("double", "single_right", "single_left")


@dataclass(frozen=True, kw_only=True)
class Footstep:
    """One step of a walk.

    Attributes
    ----------
    index : int
        1 … steps.
    stance, swing : {"right", "left"}
    start, end : float
        Times of the step's double-support start and touch-down [s].
    lift_off : float
        End of the double support, when the swing foot leaves the ground [s].
    origin, target : ndarray, shape (2,)
        Swing sole frame's ground position before and after [m].
    """

    index: int
    stance: str
    swing: str
    start: float
    lift_off: float
    end: float
    origin: np.ndarray
    target: np.ndarray

    def __post_init__(self) -> None:
        freeze_arrays(self)


@dataclass(frozen=True, kw_only=True)
class ZMPReference:
    """A sampled ZMP reference with the feet that carry it.

    Attributes
    ----------
    time : ndarray, shape (n,)
        Sample times k T [s].
    zmp : ndarray, shape (n, 2)
        Reference ZMP (x, y) on the ground [m].
    phase : ndarray of str, shape (n,)
        One of :data:`PHASES` per sample.
    right_foot, left_foot : ndarray, shape (n, 3)
        Sole frame origins [m] (z > 0 while swinging; the soles stay flat).
    footsteps : tuple of Footstep
        Empty for quasi-dancing.
    foot : FootGeometry
    """

    time: np.ndarray
    zmp: np.ndarray
    phase: np.ndarray
    right_foot: np.ndarray
    left_foot: np.ndarray
    footsteps: tuple[Footstep, ...]
    foot: FootGeometry

    def __post_init__(self) -> None:
        freeze_arrays(self)

    @property
    def sample_time(self) -> float:
        """T [s]."""
        return float(self.time[1] - self.time[0]) if self.time.size > 1 else 0.0


def smoothstep(tau: np.ndarray, *, continuity: int = 2) -> np.ndarray:
    """Smoothstep of τ clipped to [0, 1]: from 0 to 1 with zero derivatives up to ``continuity`` at both ends.

    .. math::

        s_2(\\tau) = 10\\tau^3 - 15\\tau^4 + 6\\tau^5, \\qquad
        s_3(\\tau) = 35\\tau^4 - 84\\tau^5 + 70\\tau^6 - 20\\tau^7 .

    Both are monotone (s_2' = 30 τ²(1 − τ)², s_3' = 140 τ³(1 − τ)³), so a blend with them between
    two points never leaves them. s_2 (zero slope and curvature at the ends) moves the walking ZMP
    and the swing feet; s_3 (also zero third derivative) is the envelope of the dances' entries and
    exits, so a blend joins what is before and after it continuously up to the jerk.

    Parameters
    ----------
    tau : array_like
        τ, the normalised time (t − t_start) / duration [-]; values outside [0, 1] are clipped.
    continuity : {2, 3}, optional
        The highest derivative that vanishes at τ = 0 and 1: 2, the quintic; 3, the septic.

    Returns
    -------
    ndarray
        The blend s(τ) from 0 to 1 [-], same shape as ``tau``.
    """
    tau = np.clip(tau, 0.0, 1.0)
    if continuity == 2:
        return tau ** 3 * (10 - 15 * tau + 6 * tau * tau)
    if continuity == 3:
        return tau ** 4 * (35 - 84 * tau + 70 * tau ** 2 - 20 * tau ** 3)
    raise ValueError(f"smoothstep continuity: {continuity!r}; expected 2 (quintic) or 3 (septic)")


def quintic_hermite(t: np.ndarray, duration: float, start: tuple[float, float, float],
                    end: tuple[float, float, float]) -> np.ndarray:
    """The quintic polynomial on [0, duration] with given position, velocity and acceleration at both ends.

    Parameters
    ----------
    t : array
        Times in [0, duration] [s].
    duration : float
        [s].
    start, end : (p, v, a)
        [m, m/s, m/s^2].

    Returns
    -------
    ndarray
        Positions at ``t`` [m].
    """
    h = duration
    p0, v0, a0 = start
    p1, v1, a1 = end
    # p(s) = c0 + c1 s + c2 s² + c3 s³ + c4 s⁴ + c5 s⁵, conditions at s = 0 and s = h
    m = np.array([[h ** 3, h ** 4, h ** 5], [3 * h ** 2, 4 * h ** 3, 5 * h ** 4], [6 * h, 12 * h ** 2, 20 * h ** 3]])
    rhs = np.array([p1 - p0 - v0 * h - a0 * h * h / 2, v1 - v0 - a0 * h, a1 - a0])
    c3, c4, c5 = np.linalg.solve(m, rhs)
    s = np.asarray(t, dtype=float)
    return p0 + v0 * s + a0 / 2 * s * s + c3 * s ** 3 + c4 * s ** 4 + c5 * s ** 5


def transfer_shape(tau: np.ndarray, shape: str = "smooth", end_speed: float = 0.0) -> np.ndarray:
    """The walking ZMP's transfer from foot to foot, s(τ) from 0 to 1 (:class:`~compliantctl.walking.patterns.WalkingSpec`).

    .. math::

        s(\\tau) = (1 - \\lambda)\\,(10\\tau^3 - 15\\tau^4 + 6\\tau^5) + \\lambda \\tau

    for ``"smooth"`` (λ = ``end_speed``; λ = 0 is :func:`smoothstep` itself), τ for ``"linear"``.
    s'(0) = s'(1) = λ (the ZMP's speed at the ends over its mean speed) and s'' = 0 there; s is
    monotone for λ in [0, 1]. The leaving sole's share of the load, 1 − s, goes to zero at τ = 1
    as λ(1 − τ) + (1 − λ) s₂(1 − τ) (s₂ the quintic: 1 − s₂(τ) = s₂(1 − τ) ≈ 10(1 − τ)³ there).

    Parameters
    ----------
    tau : array_like
        τ, the normalised time of the transfer [-]; clipped to [0, 1] for ``"smooth"``, returned as
        it is for ``"linear"``.
    shape : {"smooth", "linear"}, optional
        :data:`~compliantctl.walking.patterns.TRANSFER_SHAPES`.
    end_speed : float, optional
        λ in [0, 1] [-] (``"smooth"`` only).

    Returns
    -------
    ndarray
        s(τ) [-], same shape as ``tau``.
    """
    if shape == "linear":
        return np.asarray(tau, dtype=float)
    tau = np.clip(tau, 0.0, 1.0)
    if not end_speed:
        return smoothstep(tau)
    return (1.0 - end_speed) * smoothstep(tau) + end_speed * tau


def swing_profile(tau: np.ndarray, lift: float) -> np.ndarray:
    """Swing sole height 64 h τ³(1 − τ)³: peak ``lift`` [m] at mid-swing, zero speed and acceleration at lift-off and touch-down.

    Parameters
    ----------
    tau : array_like
        τ, the normalised time of the single support, (t − t_lift_off) / single-support time
        [-]; values outside [0, 1] are clipped.
    lift : float
        h, the peak height of the swing sole at τ = 1/2 [m].

    Returns
    -------
    ndarray
        Height of the swing sole frame above the ground [m], same shape as ``tau``.
    """
    tau = np.clip(tau, 0.0, 1.0)
    return 64.0 * lift * tau ** 3 * (1 - tau) ** 3


def _samples(duration: float, sample_time: float) -> np.ndarray:
    n = int(np.floor(duration / sample_time + 1e-9)) + 1
    return np.arange(n) * sample_time


def zmp_reference(motion: WalkingSpec | DancingSpec, foot: FootGeometry, sample_time: float) -> ZMPReference:
    """The sampled ZMP reference and feet of a pattern (dispatch on the motion's type).

    Parameters
    ----------
    motion : WalkingSpec or DancingSpec
    foot : FootGeometry
    sample_time : float
        T [s].

    Returns
    -------
    ZMPReference

    Raises
    ------
    PatternError
        If a phase is shorter than one sample, or the reference leaves the support polygon.
    """
    if isinstance(motion, WalkingSpec):
        ref = _walking(motion, foot, sample_time)
    elif isinstance(motion, DancingSpec):
        ref = _dancing(motion, foot, sample_time)
    else:
        raise PatternError(f"zmp_reference: expected a WalkingSpec or a DancingSpec, got {type(motion).__name__}")
    _check_inside(ref)
    return ref


def _walking(spec: WalkingSpec, foot: FootGeometry, ts: float) -> ZMPReference:
    tds, tss = spec.double_support_time, spec.single_support_time
    if tds < ts or tss < ts:
        raise PatternError(f"walking: double support {tds:g} s and single support {tss:g} s must each last at least "
                           f"one sample ({ts:g} s); change double_support_fraction or step_time")
    t = _samples(spec.duration, ts)
    centre = np.array([foot.center_offset, 0.0])
    feet = {"right": np.array([0.0, -spec.step_width]), "left": np.array([0.0, spec.step_width])}
    right = np.zeros((t.size, 3))
    left = np.zeros((t.size, 3))
    right[:, :2], left[:, :2] = feet["right"], feet["left"]
    zmp = np.tile((feet["right"] + feet["left"]) / 2 + centre, (t.size, 1))
    phase = np.full(t.size, "double", dtype="<U12")
    previous_zmp = zmp[0].copy()
    stance = spec.first_support
    steps = []
    for i in range(1, spec.steps + 1):
        swing = "left" if stance == "right" else "right"
        start = spec.start_standing + (i - 1) * spec.step_time
        lift_off, end = start + tds, start + spec.step_time
        origin = feet[swing].copy()
        ahead = i if i < spec.steps else spec.steps - 1
        target = np.array([ahead * spec.step_length, feet[swing][1]])
        steps.append(Footstep(index=i, stance=stance, swing=swing, start=start, lift_off=lift_off, end=end,
                              origin=origin, target=target))
        stance_zmp = feet[stance] + centre
        _transfer(t, zmp, start, lift_off, previous_zmp, stance_zmp, spec)
        single = (t >= lift_off - 1e-9) & (t < end - 1e-9)
        zmp[t >= lift_off - 1e-9] = stance_zmp
        phase[single] = f"single_{stance}"
        tau = (t[single] - lift_off) / tss
        moving = right if swing == "right" else left
        moving[single, :2] = origin + (target - origin) * smoothstep(tau)[:, None]
        moving[single, 2] = swing_profile(tau, spec.foot_lift)
        moving[t >= end - 1e-9, :2] = target
        feet[swing] = target
        previous_zmp = stance_zmp
        stance = swing
    final_start = spec.start_standing + spec.steps * spec.step_time
    _transfer(t, zmp, final_start, final_start + tds, previous_zmp, (feet["right"] + feet["left"]) / 2 + centre,
              spec)
    zmp[t >= final_start + tds - 1e-9] = (feet["right"] + feet["left"]) / 2 + centre
    return ZMPReference(time=t, zmp=zmp, phase=phase, right_foot=right, left_foot=left, footsteps=tuple(steps),
                        foot=foot)


def _transfer(t, zmp, start, end, a, b, spec):
    """ZMP from a to b over [start, end) in place (the shape of ``spec``: a WalkingSpec), and b from ``end`` on."""
    window = (t >= start - 1e-9) & (t < end - 1e-9)
    tau = (t[window] - start) / (end - start)
    s = transfer_shape(tau, spec.transfer, spec.transfer_end_speed)
    zmp[window] = a + (b - a) * s[:, None]
    zmp[t >= end - 1e-9] = b


def _dancing(spec: DancingSpec, foot: FootGeometry, ts: float) -> ZMPReference:
    for key in ("entry_time", "exit_time"):
        if getattr(spec, key) < ts:
            raise PatternError(f"dancing {key}: {getattr(spec, key):g} s is shorter than one sample ({ts:g} s)")
    check_dance_transitions(spec, foot)
    t = _samples(spec.duration, ts)
    t_on = spec.start_standing + spec.entry_time
    t_off = t_on + spec.path_time
    zmp = np.zeros((t.size, 2))  # standing: the ZMP at 0
    on_path = (t >= t_on) & (t <= t_off)
    zmp[on_path] = _dance_path(spec, t[on_path] - t_on)
    entry = (t >= spec.start_standing) & (t < t_on)
    zmp[entry] = _transition(spec, "entry", t[entry] - spec.start_standing)
    leave = (t > t_off) & (t <= t_off + spec.exit_time)
    zmp[leave] = _transition(spec, "exit", t[leave] - t_off)
    right = np.zeros((t.size, 3))
    left = np.zeros((t.size, 3))
    right[:, 1], left[:, 1] = -spec.step_width, spec.step_width
    return ZMPReference(time=t, zmp=zmp, phase=np.full(t.size, "double", dtype="<U12"), right_foot=right,
                        left_foot=left, footsteps=(), foot=foot)


def _dance_path(spec: DancingSpec, s: np.ndarray) -> np.ndarray:
    """Eqs. (3.1)-(3.2) at the path's own time ``s`` [s] (0 where it starts): ZMP (x, y), shape (n, 2) [m]."""
    w = spec.omega
    return np.column_stack([spec.amplitude_x * np.sin(spec.k * w * s) + spec.offset,
                            spec.amplitude_y * np.sin(w * s) + spec.offset_y])


def _transition(spec: DancingSpec, which: str, s: np.ndarray) -> np.ndarray:
    """The ZMP (shape (n, 2) [m]) of the dance's ``"entry"`` or ``"exit"`` at ``s`` [s] from its start."""
    entry = which == "entry"
    shape, duration = (spec.entry_shape, spec.entry_time) if entry else (spec.exit_shape, spec.exit_time)
    standing = np.zeros(2)
    if shape == "envelope":
        # the path running on (its time from its start, negative before it) scaled about standing
        grow = smoothstep(s / duration if entry else 1.0 - s / duration, continuity=3)
        return standing + grow[:, None] * (_dance_path(spec, s - duration if entry else s + spec.path_time) - standing)
    # the path at its start (and, after whole cycles, at its end): position, velocity, acceleration
    joint_x = (spec.offset, spec.amplitude_x * spec.k * spec.omega, 0.0)
    joint_y = (spec.offset_y, spec.amplitude_y * spec.omega, 0.0)
    rest_x, rest_y = (standing[0], 0.0, 0.0), (standing[1], 0.0, 0.0)
    if entry:
        return np.column_stack([quintic_hermite(s, duration, rest_x, joint_x),
                                quintic_hermite(s, duration, rest_y, joint_y)])
    return np.column_stack([quintic_hermite(s, duration, joint_x, rest_x),
                            quintic_hermite(s, duration, joint_y, rest_y)])


def check_dance_transitions(spec: DancingSpec, foot: FootGeometry, *, points: int = 2001) -> None:
    """Refuse a dance whose spline entry or exit leaves the support polygon, naming its key.

    A quintic spline from standing onto the path (or back) overshoots the path, the more the
    longer it lasts (its velocity term v₀h); the ``"envelope"`` stays between standing and the
    path and is not checked here. The path itself is checked by :func:`zmp_reference`, sample by
    sample; here, if it stays on the soles, each spline is evaluated at ``points`` times over its
    duration (independent of the sample time, so a file can be checked when it is read).

    Parameters
    ----------
    spec : DancingSpec
        The dance (its feet ``step_width`` either side of the middle, flat, side by side).
    foot : FootGeometry
        The soles [m].
    points : int, optional
        Evaluations per spline and per lateral period of the path [-].

    Raises
    ------
    PatternError
        ``dancing entry_time`` or ``dancing exit_time``: its value, when and where the spline
        leaves the polygon and by how much, and what to change.
    """
    polygon = support_polygon(foot, [np.array([0.0, -spec.step_width]), np.array([0.0, spec.step_width])])
    with np.errstate(all="ignore"):
        margins = _margins(polygon, _dance_path(spec, np.linspace(0.0, 2 * np.pi / spec.omega, points)))
        if not np.all(margins >= -1e-9):
            return  # the path itself leaves the soles: zmp_reference names the first sample outside
        t_off = spec.start_standing + spec.entry_time + spec.path_time
        for which, key, duration, shape, origin in (
                ("entry", "entry_time", spec.entry_time, spec.entry_shape, spec.start_standing),
                ("exit", "exit_time", spec.exit_time, spec.exit_shape, t_off)):
            if shape != "spline":
                continue
            s = np.linspace(0.0, duration, points)
            try:
                zmp = _transition(spec, which, s)
            except (np.linalg.LinAlgError, OverflowError):  # a duration too long for the spline's equations
                zmp = np.full((points, 2), np.nan)
            margins = np.nan_to_num(_margins(polygon, zmp), nan=-np.inf)
            if np.min(margins) >= -1e-9:
                continue
            k = int(np.argmin(margins))
            raise PatternError(f"dancing {key}: {duration:g} s is longer than the soles allow: the spline "
                               f"{'onto' if which == 'entry' else 'off'} the path leaves the support polygon at "
                               f"t = {origin + s[k]:.3f} s: ZMP ({zmp[k, 0]:.4f}, {zmp[k, 1]:.4f}) m is "
                               f"{-margins[k] * 1000:.1f} mm outside; expected a shorter {key}, or "
                               f"{which}_shape = \"envelope\" (it stays between standing and the path)")


def step_at(reference: ZMPReference, t: float) -> str:
    """Which step of a pattern is under way at time ``t``, in words (for messages).

    Parameters
    ----------
    reference : ZMPReference
        The pattern's reference (its footsteps; none for a dance).
    t : float
        Time [s].

    Returns
    -------
    str
        ``"step i (right stance, left foot swinging)"`` during step i (its double- and
        single-support phases), else ``"standing"`` (before the first step, after the last one, and
        throughout a dance).
    """
    for step in reference.footsteps:
        if step.start - 1e-9 <= t < step.end - 1e-9:
            return f"step {step.index} ({step.stance} stance, {step.swing} foot swinging)"
    return "standing"


def support_polygon(foot: FootGeometry, soles: list[np.ndarray]) -> np.ndarray:
    """Convex hull (counter-clockwise vertices, shape (m, 2)) of the flat soles at ``soles`` (sole frame origins).

    Parameters
    ----------
    foot : FootGeometry
        The sole rectangle (length, width, centre offset ahead of the sole frame) [m].
    soles : list of array, each shape (2,) or (3,)
        Positions (x, y[, z]) of the sole frame origins [m]; only x and y
        are used (the soles are flat and face forward). One sole: single support; two: double.

    Returns
    -------
    ndarray, shape (m, 2)
        Vertices (x, y) of the support polygon [m], counter-clockwise, without repeating the
        first (Andrew's monotone chain over the soles' corners).
    """
    corners = []
    for p in soles:
        cx = p[0] + foot.center_offset
        for dx in (-foot.length / 2, foot.length / 2):
            for dy in (-foot.width / 2, foot.width / 2):
                corners.append((cx + dx, p[1] + dy))
    pts = sorted(set(corners))
    if len(pts) < 3:
        return np.array(pts)

    def cross(o, a, b):
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower, upper = [], []
    for p in pts:  # Andrew's monotone chain
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.array(lower[:-1] + upper[:-1])


def inside_polygon(polygon: np.ndarray, point: np.ndarray) -> float:
    """Signed distance margin of ``point`` inside the convex ``polygon`` [m] (> 0 inside: the distance to the nearest edge).

    Parameters
    ----------
    polygon : array, shape (m, 2)
        Vertices of a convex polygon, counter-clockwise, m >= 3 (:func:`support_polygon`) [m].
    point : array, shape (2,)
        The point (x, y), e.g. a ZMP [m].

    Returns
    -------
    float
        min over the edges of the distance from the edge's line, positive on the inner side
        [m]: inside, the distance to the boundary; on the boundary, 0; outside, negative: minus
        the largest distance beyond an edge's line, no larger than the distance to the polygon
        (equal to it where the nearest boundary point is not a vertex).
    """
    edges = np.roll(polygon, -1, axis=0) - polygon
    # counter-clockwise vertices: the outward normal of edge (ex, ey) is (ey, -ex)
    outward = np.column_stack([edges[:, 1], -edges[:, 0]]) / np.linalg.norm(edges, axis=1)[:, None]
    return float(np.min(-np.einsum("ij,ij->i", np.asarray(point, dtype=float) - polygon, outward)))


def _margins(polygon: np.ndarray, points: np.ndarray) -> np.ndarray:
    """:func:`inside_polygon` of each of ``points`` (shape (n, 2)) at once, shape (n,) [m]."""
    edges = np.roll(polygon, -1, axis=0) - polygon
    outward = np.column_stack([edges[:, 1], -edges[:, 0]]) / np.linalg.norm(edges, axis=1)[:, None]
    # min over the edges of the inner distance from the edge's line
    return np.min(-np.einsum("kij,ij->ki", np.asarray(points, dtype=float)[:, None, :] - polygon[None], outward),
                  axis=1, initial=np.inf)


def _check_inside(ref: ZMPReference) -> None:
    # the samples on the same soles share one polygon: margins of each group at once
    groups: dict[bytes, list[int]] = {}
    for k in range(ref.time.size):
        right, left = ref.phase[k] in ("double", "single_right"), ref.phase[k] in ("double", "single_left")
        key = np.concatenate([ref.right_foot[k, :2] if right else [np.nan] * 2,
                              ref.left_foot[k, :2] if left else [np.nan] * 2]).tobytes()
        groups.setdefault(key, []).append(k)
    worst = np.inf
    for samples in groups.values():
        k0 = samples[0]
        soles = [foot[k0] for foot, on in ((ref.right_foot, ref.phase[k0] in ("double", "single_right")),
                                           (ref.left_foot, ref.phase[k0] in ("double", "single_left"))) if on]
        worst = min(worst, float(np.min(_margins(support_polygon(ref.foot, soles), ref.zmp[samples]))))
    # outside somewhere: the first such sample, by inside_polygon itself
    first = None if worst >= -1e-9 else next((k for k in range(ref.time.size) if _margin_at(ref, k) < -1e-9), None)
    if first is not None:
        k, margin = first, _margin_at(ref, first)
        raise PatternError(f"the ZMP reference leaves the support polygon at t = {ref.time[k]:.3f} s "
                           f"({ref.phase[k]} support): ZMP ({ref.zmp[k][0]:.4f}, {ref.zmp[k][1]:.4f}) m is "
                           f"{-margin * 1000:.1f} mm outside; reduce the amplitudes or widen the stance")


def _margin_at(ref: ZMPReference, k: int) -> float:
    soles = []
    if ref.phase[k] in ("double", "single_right"):
        soles.append(ref.right_foot[k])
    if ref.phase[k] in ("double", "single_left"):
        soles.append(ref.left_foot[k])
    return inside_polygon(support_polygon(ref.foot, soles), ref.zmp[k])
