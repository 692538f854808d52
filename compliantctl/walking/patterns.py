"""What a walking or quasi-dancing pattern is made of: frozen, SI, checked on construction.

A pattern is a :class:`PatternSpec`: the motion (:class:`WalkingSpec` or :class:`DancingSpec`),
the feet (:class:`FootGeometry`), the preview controller's settings (:class:`PreviewSpec`) and
the height of the centre of mass. Pattern files (``designs/*-walk.toml``, ``*-dance.toml``) are
read into these by :mod:`compliantctl.io.pattern_file`; the reference text is chapter 3 of the
deliverable (seed section 7).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import PatternError
from ..validation import check_scalar

__all__ = ["FootGeometry", "WalkingSpec", "DancingSpec", "PreviewSpec", "PatternSpec", "TRANSFER_SHAPES", "SIDES",
           "DANCE_TRANSITIONS"]

#: How the ZMP moves from foot to foot in double support: at constant speed, or along the
#: quintic smoothstep 10τ³ − 15τ⁴ + 6τ⁵ (zero speed and acceleration at both ends).
TRANSFER_SHAPES = ("smooth", "linear")
#: How a dance enters its path from standing and leaves it: ``"spline"``, the deliverable's quintic
#: in position from the standing ZMP to the path's start (3.2.1; it overshoots the path), or
#: ``"envelope"``, the path itself scaled about the standing ZMP by a septic smoothstep from 0 to 1
#: (A_x, A_y, d and offset_y ramped together; it stays between standing and the path).
DANCE_TRANSITIONS = ("spline", "envelope")
#: The feet, by the prefix of their joints and sole frames.
SIDES = ("right", "left")


def _positive(owner: str, name: str, value: float, unit: str) -> float:
    return check_scalar(f"{owner} {name}", value, unit=unit, positive=True, error=PatternError)


@dataclass(frozen=True, kw_only=True)
class FootGeometry:
    """The sole of each foot, a rectangle in its sole frame (x forward, y left).

    Parameters
    ----------
    length, width : float
        Size of the sole [m].
    center_offset : float
        How far the sole's centre lies ahead of the sole frame's origin (under the ankle) [m].
    """

    length: float = 0.14
    width: float = 0.07
    center_offset: float = 0.02

    def __post_init__(self) -> None:
        _positive("foot", "length", self.length, "m")
        _positive("foot", "width", self.width, "m")
        check_scalar("foot center_offset", self.center_offset, unit="m", error=PatternError)
        if abs(self.center_offset) >= self.length / 2:
            raise PatternError(f"foot center_offset: {self.center_offset:g} m puts the centre off the sole "
                               f"(length {self.length:g} m); expected |offset| < {self.length / 2:g} m")


@dataclass(frozen=True, kw_only=True)
class WalkingSpec:
    """A straight walk: footsteps, timing, ZMP transfer and swing height.

    The feet start side by side; the first swing foot is the one opposite ``first_support``.
    Step i (1 … ``steps``) lands ``i * step_length`` ahead of the start, except the last, which
    brings the trailing foot beside the other, so the walk ends standing between the feet.

    Parameters
    ----------
    step_length : float
        Forward distance between successive footholds [m] (>= 0).
    step_time : float
        Duration of one step, double plus single support [s]; the gait cycle is two steps.
    step_width : float
        Lateral distance from the walking line to each sole's centre [m] (the deliverable's
        "step width 0.064 m": the ZMP's lateral swing; the feet are 2 × step_width apart).
    foot_lift : float
        Peak height of the swing sole [m].
    double_support_fraction : float
        Part of each step with both feet on the ground, in (0, 1) (the deliverable: 20 %).
    steps : int
        Number of steps (>= 2; the last one closes the feet).
    first_support : {"right", "left"}
        Stance foot of the first step.
    transfer : {"smooth", "linear"}
        ZMP path from foot to foot in double support (:data:`TRANSFER_SHAPES`).
    transfer_end_speed : float
        With ``"smooth"``: the ZMP's speed at both ends of its transfer over the transfer's mean
        speed, λ in [0, 1]: the blend s(τ) = (1 − λ) s₂(τ) + λ τ of the quintic smoothstep and
        the constant speed (0, the default: the quintic; 1: linear). The leaving sole's planned
        share of the load goes to zero at its lift-off with slope λ instead of cubically (the
        landing sole's starts with it), shortening the time a sole is planned at a few newtons.
    start_standing, stop_standing : float
        Time standing still, ZMP between the feet, before the first and after the last step [s].
    """

    step_length: float
    step_time: float
    step_width: float
    foot_lift: float
    double_support_fraction: float
    steps: int
    first_support: str = "right"
    transfer: str = "smooth"
    start_standing: float = 1.0
    stop_standing: float = 1.0
    transfer_end_speed: float = 0.0

    def __post_init__(self) -> None:
        check_scalar("walking step_length", self.step_length, unit="m", nonnegative=True, error=PatternError)
        _positive("walking", "step_time", self.step_time, "s")
        _positive("walking", "step_width", self.step_width, "m")
        check_scalar("walking foot_lift", self.foot_lift, unit="m", nonnegative=True, error=PatternError)
        f = check_scalar("walking double_support_fraction", self.double_support_fraction, error=PatternError)
        if not 0 < f < 1:
            raise PatternError(f"walking double_support_fraction: {f!r} is outside (0, 1); both feet are on the "
                               "ground for this fraction of each step (the deliverable: 0.2)")
        if isinstance(self.steps, bool) or not isinstance(self.steps, int) or self.steps < 2:
            raise PatternError(f"walking steps: {self.steps!r}; expected an integer >= 2 (the last step closes "
                               "the feet)")
        if self.first_support not in SIDES:
            raise PatternError(f"walking first_support: {self.first_support!r} is not one of {list(SIDES)}")
        if self.transfer not in TRANSFER_SHAPES:
            raise PatternError(f"walking transfer: {self.transfer!r} is not one of {list(TRANSFER_SHAPES)}")
        check_scalar("walking start_standing", self.start_standing, unit="s", nonnegative=True, error=PatternError)
        check_scalar("walking stop_standing", self.stop_standing, unit="s", nonnegative=True, error=PatternError)
        lam = check_scalar("walking transfer_end_speed", self.transfer_end_speed, nonnegative=True, error=PatternError)
        if lam > 1:
            raise PatternError(f"walking transfer_end_speed: {lam!r} is above 1; expected the ZMP's speed at the ends "
                               "of its transfer over the mean speed in [0, 1] (0: the quintic smoothstep, 1: linear)")
        if lam and self.transfer != "smooth":
            raise PatternError(f"walking transfer_end_speed: {lam!r} with transfer {self.transfer!r}; it blends the "
                               "\"smooth\" transfer towards linear, expected transfer = \"smooth\" (or leave it out)")

    @property
    def double_support_time(self) -> float:
        """Duration of each double-support phase [s]."""
        return self.double_support_fraction * self.step_time

    @property
    def single_support_time(self) -> float:
        """Duration of each single-support (swing) phase [s]."""
        return self.step_time - self.double_support_time

    @property
    def duration(self) -> float:
        """Whole pattern: standing, the steps, the final transfer, standing [s]."""
        return self.start_standing + self.steps * self.step_time + self.double_support_time + self.stop_standing


@dataclass(frozen=True, kw_only=True)
class DancingSpec:
    """Quasi-dancing: both feet on the ground, the ZMP on a closed path (deliverable eqs. 3.1–3.2).

    .. math::

        x_{zmp} = A_x \\sin(k \\omega t) + d, \\qquad y_{zmp} = A_y \\sin(\\omega t),

    entered from standing (ZMP at 0) and left again. The deliverable's entry (3.2.1, ``"spline"``)
    is a quintic in position that matches the path's position, velocity and acceleration; it
    overshoots the path (on ``designs/ccub-dance-double.toml`` with 1 s splines the entry dips to
    x = −0.034 m, the exit reaches 0.066 m, the path spans 0 … 0.04 m), the more the longer it lasts. ``"envelope"`` scales the path itself
    about the standing ZMP p_s,

    .. math::

        p(t) = p_s + e(\\tau) \\, (p_{path}(t) - p_s), \\qquad
        e(\\tau) = 35\\tau^4 - 84\\tau^5 + 70\\tau^6 - 20\\tau^7,

    τ from 0 to 1 over ``entry_time`` (and e(1 − τ) over ``exit_time``): a convex combination of
    the standing point and a point of the path, so the reference stays within their range and
    inside any convex polygon holding both; e has zero first to third derivatives at both ends,
    so position, velocity, acceleration and jerk are continuous at the joins.

    Parameters
    ----------
    amplitude_x, amplitude_y : float
        A_x, A_y [m].
    k : int
        Even ratio of the sagittal to the lateral frequency (2, 4, …), so the path closes.
    omega : float
        ω [rad/s] (the deliverable ran ω = 2π).
    offset : float
        d, from the sole frames' origin to the feet centres [m] (the deliverable: 0.02 m).
    offset_y : float
        Lateral centre of the path from the middle between the feet [m] (positive: towards the
        left foot; eq. 3.2 has 0): y = A_y sin(ωt) + offset_y.
    cycles : int
        Number of lateral periods 2π/ω on the path.
    entry_time : float
        Duration of the transition from standing onto the path [s].
    exit_time : float or None
        Duration of the transition from the path back to standing [s]; None: ``entry_time``
        (the deliverable describes one spline time; files without the key keep their reference).
    entry_shape, exit_shape : {"spline", "envelope"}
        The transitions (:data:`DANCE_TRANSITIONS`); default ``"spline"``, the deliverable's.
    step_width : float
        Lateral distance from the middle to each sole's centre [m].
    start_standing, stop_standing : float
        Standing time before and after [s].
    """

    amplitude_x: float
    amplitude_y: float
    k: int
    omega: float
    offset: float
    cycles: int
    entry_time: float
    step_width: float
    start_standing: float = 1.0
    stop_standing: float = 1.0
    offset_y: float = 0.0
    exit_time: float | None = None
    entry_shape: str = "spline"
    exit_shape: str = "spline"

    def __post_init__(self) -> None:
        if self.exit_time is None:
            object.__setattr__(self, "exit_time", self.entry_time)
        check_scalar("dancing amplitude_x", self.amplitude_x, unit="m", nonnegative=True, error=PatternError)
        check_scalar("dancing amplitude_y", self.amplitude_y, unit="m", nonnegative=True, error=PatternError)
        if isinstance(self.k, bool) or not isinstance(self.k, int) or self.k < 2 or self.k % 2:
            raise PatternError(f"dancing k: {self.k!r}; expected an even integer >= 2 (eq. 3.1: the path closes "
                               "only for even k)")
        _positive("dancing", "omega", self.omega, "rad/s")
        check_scalar("dancing offset", self.offset, unit="m", error=PatternError)
        check_scalar("dancing offset_y", self.offset_y, unit="m", error=PatternError)
        if isinstance(self.cycles, bool) or not isinstance(self.cycles, int) or self.cycles < 1:
            raise PatternError(f"dancing cycles: {self.cycles!r}; expected an integer >= 1")
        _positive("dancing", "entry_time", self.entry_time, "s")
        _positive("dancing", "exit_time", self.exit_time, "s")
        for key in ("entry_shape", "exit_shape"):
            if getattr(self, key) not in DANCE_TRANSITIONS:
                raise PatternError(f"dancing {key}: {getattr(self, key)!r}; expected one of {DANCE_TRANSITIONS}")
        _positive("dancing", "step_width", self.step_width, "m")
        check_scalar("dancing start_standing", self.start_standing, unit="s", nonnegative=True, error=PatternError)
        check_scalar("dancing stop_standing", self.stop_standing, unit="s", nonnegative=True, error=PatternError)

    @property
    def path_time(self) -> float:
        """Time on the closed path, ``cycles`` periods 2π/ω [s]."""
        return self.cycles * 2 * 3.141592653589793 / self.omega

    @property
    def duration(self) -> float:
        """Whole pattern [s]."""
        return self.start_standing + self.entry_time + self.path_time + self.exit_time + self.stop_standing


@dataclass(frozen=True, kw_only=True)
class PreviewSpec:
    """Settings of :func:`~compliantctl.walking.preview.preview_control` (SI).

    Parameters
    ----------
    sample_time : float
        T of the pattern and of the controller [s].
    preview_time : float
        Preview horizon [s].
    error_weight, state_weight, input_weight : float
        Q_e [1/m^2], Q_x, R [1/(m/s^3)^2].
    """

    sample_time: float = 0.005
    preview_time: float = 1.6
    error_weight: float = 1.0
    state_weight: float = 0.0
    input_weight: float = 1e-6

    def __post_init__(self) -> None:
        _positive("preview", "sample_time", self.sample_time, "s")
        _positive("preview", "preview_time", self.preview_time, "s")
        if self.preview_time < self.sample_time:
            raise PatternError(f"preview preview_time: {self.preview_time:g} s is shorter than one sample "
                               f"({self.sample_time:g} s)")
        _positive("preview", "error_weight", self.error_weight, "1/m^2")
        check_scalar("preview state_weight", self.state_weight, nonnegative=True, error=PatternError)
        _positive("preview", "input_weight", self.input_weight, "1/(m/s^3)^2")


@dataclass(frozen=True, kw_only=True)
class PatternSpec:
    """A whole pattern.

    Parameters
    ----------
    name : str
        Names the pattern in reports and trajectory files.
    motion : WalkingSpec or DancingSpec
        What the feet and the ZMP reference do.
    com_height : float
        z_c, height of the centre of mass above the ground, held constant [m].
    preview : PreviewSpec
        Sample time T [s] and preview settings.
    foot : FootGeometry
        The soles [m].
    plant : Path or None
        The legs plant file, if any. Every stage solves the whole-body IK and the multibody ZMP
        on legs (:func:`~compliantctl.walking.two_stage.generate_pattern` takes them);
        ``compliantctl pattern`` reads them from this file and refuses a pattern without one.
    stages : int
        1: cart-table plan only; 2: with the multibody correction (the deliverable's scheme).
    """

    name: str
    motion: WalkingSpec | DancingSpec
    com_height: float
    preview: PreviewSpec = PreviewSpec()
    foot: FootGeometry = FootGeometry()
    plant: Path | None = None
    stages: int = 2

    def __post_init__(self) -> None:
        if not isinstance(self.motion, (WalkingSpec, DancingSpec)):
            raise PatternError(f"pattern {self.name!r}: motion must be a WalkingSpec or a DancingSpec, got "
                               f"{type(self.motion).__name__}")
        _positive(f"pattern {self.name!r}", "com_height", self.com_height, "m")
        if self.stages not in (1, 2):
            raise PatternError(f"pattern {self.name!r} stages: {self.stages!r}; expected 1 (cart-table only) or 2 "
                               "(with the multibody correction)")
        if isinstance(self.motion, WalkingSpec) and self.preview.preview_time < self.motion.step_time:
            raise PatternError(f"pattern {self.name!r}: preview_time {self.preview.preview_time:g} s is shorter than "
                               f"the step time {self.motion.step_time:g} s; the preview must see the next foothold "
                               "(Kajita et al. 2003 preview 1.6 s for 0.8 s steps)")
        if self.motion.step_width <= self.foot.width / 2:
            raise PatternError(f"pattern {self.name!r}: step_width {self.motion.step_width:g} m would make the feet "
                               f"overlap (foot width {self.foot.width:g} m); expected more than {self.foot.width / 2:g} m "
                               "from the middle to each sole's centre")
