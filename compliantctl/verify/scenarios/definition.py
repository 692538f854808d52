"""A verification table as the toolbox holds it: scenarios, pass/fail specs and the sweep (SI units).

Read from ``[verify]`` tables of design and scenario files by :mod:`compliantctl.io.scenario_file`;
run by :mod:`compliantctl.verify.runner`, judged by :mod:`compliantctl.verify.checks.metrics`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Mapping

import numpy as np

from ..._summary import compact_repr
from ...errors import ScenarioError
from ...plants.changes import PlantChange
from .joint_trajectory import JointTrajectory
from .sweep_spec import SweepSpec

__all__ = ["StepReference", "SineReference", "RampReference", "RAMP_SHAPES", "LoadPulse", "VerifySpec", "OutputLimits",
           "error_limit", "ScenarioDefinition", "VerifyTable",
           "default_verify_table", "TORQUE_LIMITS",
           "AVERAGE_TORQUE_LIMITS"]

#: Gearbox torque limits a spec may compare the transmitted torque against (catalog fields).
TORQUE_LIMITS = ("peak", "periodic_peak", "average", "rated")

#: Gearbox limits a spec may compare the time-averaged transmitted torque against (catalog fields).
AVERAGE_TORQUE_LIMITS = ("average", "rated")

#: Shapes of a ramp reference's transition (:class:`RampReference`).
RAMP_SHAPES = ("linear", "cosine", "quintic")


def _frozen_map(d: Mapping[str, Any]) -> Mapping[str, Any]:
    return MappingProxyType(dict(d))


def same_field_value(a: Any, b: Any) -> bool:
    """True when two values of a definition's field are the same object or equal frozen maps.

    ``dataclasses.replace`` keeps a definition's other fields' objects but freezes its maps
    (options, offsets) afresh; two maps are the same setting when their keys, values and the
    values' types are (1 and 1.0 and True are not mixed).

    Parameters
    ----------
    a, b : object
        Values of one field of two definitions.

    Returns
    -------
    bool
        Whether anything read from ``a`` is what would be read from ``b``.
    """
    if a is b:
        return True
    return type(a) is MappingProxyType and type(b) is MappingProxyType and a == b \
        and all(type(v) is type(b[k]) for k, v in a.items())


@dataclass(frozen=True, kw_only=True)
class StepReference:
    """A step of ``amplitude`` (SI unit of ``output``) on the reference of ``output`` at ``time`` [s]."""

    output: str
    amplitude: float
    time: float = 0.0

    def __call__(self, t: np.ndarray) -> np.ndarray:
        return np.where(np.asarray(t) >= self.time, self.amplitude, 0.0)


@dataclass(frozen=True, kw_only=True)
class SineReference:
    """``amplitude sin(2π f (t − start) + phase)`` for t ≥ start, zero before.

    ``frequency`` in Hz, ``phase`` in rad, ``start`` and ``stop`` in s (stop = inf: never).
    """

    output: str
    amplitude: float
    frequency: float
    phase: float = 0.0
    start: float = 0.0
    stop: float = math.inf

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        on = (t >= self.start) & (t < self.stop)
        return np.where(on, self.amplitude * np.sin(2 * np.pi * self.frequency * (t - self.start) + self.phase), 0.0)


@dataclass(frozen=True, kw_only=True)
class RampReference:
    """A transition of ``amplitude`` on the reference of ``output`` from ``start`` over ``duration`` [s].

    With the normalised time :math:`s = \\min(\\max((t - t_0)/T, 0), 1)` (``start`` :math:`t_0`,
    ``duration`` :math:`T`) the reference is :math:`A\\,\\sigma(s)`: zero before the start, the
    amplitude :math:`A` (SI unit of ``output``) after the end, and in between

    .. math::

        \\sigma_\\text{linear}(s) = s, \\qquad
        \\sigma_\\text{cosine}(s) = \\tfrac12 (1 - \\cos \\pi s), \\qquad
        \\sigma_\\text{quintic}(s) = 10 s^3 - 15 s^4 + 6 s^5 .

    ``linear`` has a constant rate A/T (its velocity steps at both ends); ``cosine`` (a raised
    cosine) starts and ends at rest, its peak rate π A / (2T), its acceleration stepping to
    ±π² A / (2T²) at the ends; ``quintic``, the minimum-jerk profile (Flash and Hogan, *J.
    Neurosci.* 5(7), 1985), starts and ends at rest with zero acceleration, its peak rate
    15 A / (8T) and peak acceleration 10 A / (√3 T²). A weight shift commanded to a standing
    robot is such a transition, not a step.
    """

    output: str
    amplitude: float
    start: float = 0.0
    duration: float
    shape: str = "linear"

    def __post_init__(self) -> None:
        if self.shape not in RAMP_SHAPES:
            raise ScenarioError(f"ramp on {self.output!r}: shape {self.shape!r}; expected one of {list(RAMP_SHAPES)}")
        if not (math.isfinite(self.duration) and self.duration > 0):
            raise ScenarioError(f"ramp on {self.output!r}: duration {self.duration!r} s; expected a finite time > 0 "
                                "(a step is a `step` entry)")
        if not (math.isfinite(self.start) and self.start >= 0):
            raise ScenarioError(f"ramp on {self.output!r}: start {self.start!r} s; expected a finite time >= 0")

    @property
    def end(self) -> float:
        """When the transition ends [s]: ``start + duration``."""
        return self.start + self.duration

    def __call__(self, t: np.ndarray) -> np.ndarray:
        s = np.clip((np.asarray(t, dtype=float) - self.start) / self.duration, 0.0, 1.0)
        if self.shape == "linear":
            sigma = s
        elif self.shape == "cosine":
            sigma = 0.5 * (1.0 - np.cos(np.pi * s))
        else:  # quintic, in Horner form
            sigma = s * s * s * (10.0 + s * (-15.0 + 6.0 * s))
        return self.amplitude * sigma


@dataclass(frozen=True, kw_only=True)
class LoadPulse:
    """A rectangular load-torque pulse (an impact) on the disturbance input ``disturbance``.

    ``amplitude`` [N m] from ``start`` for ``width`` seconds.
    """

    disturbance: str
    amplitude: float
    start: float
    width: float

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return np.where((t >= self.start) & (t < self.start + self.width), self.amplitude, 0.0)


@dataclass(frozen=True)
class OutputLimits:
    """Tracking-error limits per output, each in the SI unit of its output.

    The form a ``[verify.spec]`` error threshold takes as a table (``[verify.spec.max_rms_error]``
    with ``theta_r_knee = "1 deg"``, ``l_sole_fy = "5 N"``): outputs of different units (joint angles
    and the soles' wrenches) each get their own limit. A tracked output the table does not name
    is not checked by that threshold.

    Attributes
    ----------
    limits : tuple of (str, float)
        (output name, limit in the output's SI unit: rad, N, N m, ...), in file order.
    """

    limits: tuple[tuple[str, float], ...]

    def get(self, output: str) -> float | None:
        """The limit of ``output`` (its SI unit), or None when the table does not name it.

        Parameters
        ----------
        output : str
            A tracked output's name.

        Returns
        -------
        float or None
            The limit, SI.
        """
        return dict(self.limits).get(output)

    @property
    def outputs(self) -> tuple[str, ...]:
        """The outputs the table names, in file order."""
        return tuple(name for name, _ in self.limits)


def error_limit(limit: "float | OutputLimits | None", output: str) -> float | None:
    """The tracking-error limit a spec threshold sets for one output (its SI unit), or None.

    Parameters
    ----------
    limit : float, OutputLimits or None
        A threshold of :class:`VerifySpec` (``max_rms_error``, ``max_peak_error``,
        ``max_final_error``, ``max_residual_oscillation``): one value for every tracked output, a
        table per output, or off.
    output : str
        The tracked output.

    Returns
    -------
    float or None
        The limit of ``output`` [SI unit of the output]; None: not checked.
    """
    return limit.get(output) if isinstance(limit, OutputLimits) else limit


@dataclass(frozen=True, kw_only=True)
class VerifySpec:
    """Pass/fail thresholds; ``None`` means "not checked". SI units, fractions as ratios.

    Attributes
    ----------
    stable : bool
        Require a bounded, decaying response.
    stable_floor_counts : float or None
        Absolute floor of the decay test [encoder counts]: an angle coordinate of the plant
        whose late deviation from its final mean is at most this many quanta of the encoder
        that reads it (the scenario's ``[verify.sensors]``: the motor encoder through the
        ratio for a motor angle, the joint encoder otherwise) counts as settled. Default 2: a
        limit cycle of ±1 count, which quantisation and stick–slip friction make and the
        controller cannot resolve, keeps the true angle within 1.5 quanta of its centre.
        Without quantisation there is no such floor.
    max_overshoot : float or None
        Overshoot of each step response, fraction of the step (an output's lone ramp counts
        as a step of its amplitude at its start).
    max_rise_time, max_settling_time : float or None
        10–90 % rise time and settling time into ``settling_band`` [s] (of a ramp: from its
        start, its own duration included).
    settling_band : float
        Settling band, fraction of the step (default 2 %).
    max_rms_error, max_peak_error : float, OutputLimits or None
        RMS and peak tracking error of each referenced output (SI unit of the output): one
        value for every output, or an :class:`OutputLimits` table with a limit per output (in
        its own unit: joint angles in rad, the soles' wrench in N and N m).
    max_final_error, max_residual_oscillation : float, OutputLimits or None
        Steady-state offset (mean error over the last 10 % of the run) and limit cycle
        (peak-to-peak error there) of each referenced output without a sine (SI unit; one
        value or a table per output, as above).
    max_torque_fraction : float or None
        Peak transmitted gearbox torque over the catalog ``torque_limit``.
    torque_limit : str
        One of :data:`TORQUE_LIMITS`.
    max_current_fraction : float or None
        Peak winding current over the motor's peak current.
    max_rms_current_fraction : float or None
        RMS winding current over the run (the gravity-holding current included) over the
        drive's continuous current: the winding's ``continuous_stall_current`` in the catalog,
        else its ``rated_current``. Checked only where the catalog gives one; a drive without
        is listed in the verdict's ``skipped``.
    max_average_torque_fraction : float or None
        Time average of |τ| of each gearbox spring over the run over the gearbox's
        ``average_torque_limit``; skipped (and listed) where the catalog gives no such value.
    average_torque_limit : str
        ``"average"`` (the catalog's limit for average torque, default) or ``"rated"`` (its
        rated torque, continuous at 2000 rpm input: stricter).
    max_saturation_time : float or None
        Time [s] each drive's limiter may be active, checked per drive and per limiter
        (command clipped at the supply voltage, current held at the peak current).
    max_linear_deviation : float or None
        Peak |y − y_linear| of each referenced output (without references: each coordinate
        that is not a drive's) over the largest linear excursion max |y_linear − y_linear(0)|
        of those outputs of the same unit.
    min_zmp_margin : float or None
        Smallest distance [m] the multibody ZMP of the run (from its contact wrench) must keep
        inside the support polygon (legs plants only,
        :mod:`~compliantctl.verify.checks.contact_zmp`).
    max_touchdown_torque_fraction : float or None
        Hybrid walking runs: the peak gearbox torque of each drive over the window after each
        touchdown (:class:`~compliantctl.hybrid.TouchdownRecord`) over the catalog gearbox's
        peak torque.
    friction_coefficient : float or None
        Coulomb friction coefficient μ [-] of the soles on the floor, against which every legs
        run's welded soles are judged (:mod:`~compliantctl.verify.checks.foot_contact`): each
        sole's ground wrench must keep f_z ≥ 0, its centre of pressure inside the sole, its
        tangential force within μ f_z and its yaw moment within what friction over the sole holds
        (:mod:`compliantctl.contact.wrench_cone`), else the run fails with the time, foot and cause
        (lift, rotation about an edge, slip, spin). Default 0.8: rubber on dry concrete, whose kinetic
        coefficient is 0.8 and static 1.0 (Serway and Beichner, *Physics for Scientists and
        Engineers*, 5th ed., table 5.2; 0.6–0.85 dry in the Engineering ToolBox's table), the
        kinetic value so that a sole judged to hold does not rely on the static peak. ``None``
        leaves the feet unjudged. Plants without legs ignore it.
    max_spin_slip : float
        Legs runs: how far [m] a sole's rim may slide over the run turning about its normal where
        the welded run reports it spinning in double support — the turn that would relieve the
        closed chain's excess twist, estimated quasi-statically through the chain's twist
        stiffness (:mod:`compliantctl.contact.spin_slip`; a walk's: :mod:`compliantctl.verify.walk_sole_relief`).
        Within it ``foot_spin`` passes and a walk's ``foot_contact`` lists those spins as accepted
        micro-slips instead of counting them. Default 0: every spin fails. A spin in single
        support always counts.
    max_sole_slip : float
        Walks: how far [m] a sole may slide over the run where the welded run reports it slipping
        in double support — the slide that would relieve the chain's excess tangential force,
        estimated quasi-statically through the chain's shear stiffness (the play operator on the
        friction disk, :mod:`compliantctl.contact.slide_tilt`, :mod:`compliantctl.verify.walk_sole_relief`).
        Within it ``foot_contact`` lists those slips as accepted micro-motions. Default 0: every
        slip counts. A slip in single support always counts.
    max_sole_lift : float
        Walks: how high [m] a sole's rim may rise where the welded run reports its centre of
        pressure beyond an edge in double support (``rotation``) — the tilt about that edge that
        would bring it back, estimated through the chain's stiffness against the tilt (elastic:
        the sole lands back). Within it ``foot_contact`` lists those rotations as accepted
        micro-motions. Default 0: every rotation counts; in single support it always does.
    """

    stable: bool = True
    stable_floor_counts: float | None = 2.0
    max_overshoot: float | None = None
    max_rise_time: float | None = None
    max_settling_time: float | None = None
    settling_band: float = 0.02
    max_rms_error: float | OutputLimits | None = None
    max_peak_error: float | OutputLimits | None = None
    max_final_error: float | OutputLimits | None = None
    max_residual_oscillation: float | OutputLimits | None = None
    max_torque_fraction: float | None = 1.0
    torque_limit: str = "peak"
    max_current_fraction: float | None = 1.0
    max_rms_current_fraction: float | None = 1.0
    max_average_torque_fraction: float | None = 1.0
    average_torque_limit: str = "average"
    max_saturation_time: float | None = None
    max_linear_deviation: float | None = None
    min_zmp_margin: float | None = None
    max_touchdown_torque_fraction: float | None = None
    friction_coefficient: float | None = 0.8
    max_spin_slip: float = 0.0
    max_sole_slip: float = 0.0
    max_sole_lift: float = 0.0


@dataclass(frozen=True, kw_only=True)
class ScenarioDefinition:
    """One verification scenario as written in a file (SI units).

    Attributes
    ----------
    name : str
        Scenario name (unique in its table).
    duration : float
        Simulated time [s].
    steps, sines, ramps : tuple
        Reference signals by output name (summed per output): :class:`StepReference`,
        :class:`SineReference`, :class:`RampReference`.
    pulses : tuple of LoadPulse
        Load-torque pulses by disturbance name.
    initial_offsets : mapping
        State name → offset at t = 0 (SI).
    parameter_changes : tuple of PlantChange (:mod:`compliantctl.plants.changes`)
        Plant parameters changed for this scenario (the controller stays the nominal one).
    nonlinear : mapping
        Nonlinearity switches: ``{"preset": "all"|"none"}`` and/or engine option fields.
    sensors : mapping
        Sensor option fields (engine ``SensorOptions``).
    seed : int
        Seed of the sensor noise.
    spec : VerifySpec
        Thresholds for this scenario.
    description : str
        Free text.
    source : str
        File it came from (for messages).
    trajectory : JointTrajectory or None
        A pattern trajectory whose joint angles (and velocities) are references
        (:mod:`~compliantctl.verify.scenarios.joint_trajectory`).
    trajectory_outputs : tuple of str
        The outputs played from ``trajectory`` (``theta_<joint>``, ``theta_<joint>_dot``);
        empty: those the controller tracks (resolved by :func:`compliantctl.verifier.load_target`).
    trajectory_pattern : tuple (str, PatternSpec) or None
        A pattern file (its path and its parsed content) named instead of a trajectory file;
        the verification step generates ``trajectory`` from it.
    hybrid : mapping
        Hybrid-simulator option fields (``HybridOptions``); ``simulator = "hybrid"`` walks
        ``trajectory_pattern`` on the hybrid simulator instead of playing joint references.
    walking_pattern : PatternTrajectory or None
        For a hybrid scenario: the pattern generated from ``trajectory_pattern`` (by
        :func:`compliantctl.verifier.load_target`).
    """

    name: str
    duration: float
    steps: tuple[StepReference, ...] = ()
    sines: tuple[SineReference, ...] = ()
    ramps: tuple[RampReference, ...] = ()
    pulses: tuple[LoadPulse, ...] = ()
    initial_offsets: Mapping[str, float] = field(default_factory=dict)
    parameter_changes: tuple[PlantChange, ...] = ()
    nonlinear: Mapping[str, Any] = field(default_factory=dict)
    sensors: Mapping[str, Any] = field(default_factory=dict)
    seed: int = 0
    spec: VerifySpec = field(default_factory=VerifySpec)
    description: str = ""
    source: str = ""
    given: tuple[tuple[str, str, Any], ...] = field(default=(), compare=False, repr=False)
    trajectory: JointTrajectory | None = field(default=None, compare=False, repr=False)
    trajectory_outputs: tuple[str, ...] = ()
    trajectory_pattern: Any = field(default=None, compare=False, repr=False)
    hybrid: Mapping[str, Any] = field(default_factory=dict)
    walking_pattern: Any = field(default=None, compare=False, repr=False)

    def __repr__(self) -> str:
        return compact_repr(self)

    def __post_init__(self) -> None:
        for attr in ("initial_offsets", "nonlinear", "sensors", "hybrid"):
            object.__setattr__(self, attr, _frozen_map(getattr(self, attr)))

    @property
    def reference_outputs(self) -> tuple[str, ...]:
        """Output names with a reference in this scenario (file order, then the trajectory's; no repeats)."""
        return tuple(dict.fromkeys(tuple(s.output for s in self._signals) + tuple(self.trajectory_outputs)))

    @property
    def _signals(self) -> tuple[Any, ...]:
        """The steps, sines and ramps, in that order."""
        return self.steps + self.sines + self.ramps

    @property
    def disturbance_inputs(self) -> tuple[str, ...]:
        """Disturbance input names with a load pulse in this scenario (file order, no repeats)."""
        return tuple(dict.fromkeys(p.disturbance for p in self.pulses))

    def reference(self, output: str, t: np.ndarray | float) -> np.ndarray:
        """Reference of ``output`` at times ``t`` [s] (sum of its steps, sines and ramps), shape of ``t``.

        Parameters
        ----------
        output : str
            Output name; an output without a reference gives zeros.
        t : float or ndarray
            Times [s].

        Returns
        -------
        ndarray
            The reference (SI unit of ``output``), shape of ``t``; plus the trajectory's
            signal when ``output`` is one of :attr:`trajectory_outputs`.
        """
        t = np.asarray(t, dtype=float)
        out = np.zeros_like(t)
        for sig in self.reference_signals(output):
            out = out + sig(t)
        return out

    def reference_signals(self, output: str) -> tuple[Any, ...]:
        """The signals summed into the reference of ``output``: its steps, sines and ramps, then the trajectory's.

        Parameters
        ----------
        output : str
            Output name.

        Returns
        -------
        tuple of callables
            Each maps times [s] to the reference's share (SI unit of ``output``).
        """
        sigs = tuple(sig for sig in self._signals if sig.output == output)
        if self.trajectory is not None and output in self.trajectory_outputs:
            sigs += (self.trajectory.signal(output),)
        return sigs

    def disturbance(self, name: str, t: np.ndarray | float) -> np.ndarray:
        """Load torque on disturbance input ``name`` at times ``t`` (sum of its pulses).

        Parameters
        ----------
        name : str
            Disturbance input name; an input without a pulse gives zeros.
        t : float or ndarray
            Times [s].

        Returns
        -------
        ndarray
            Load torque [N m] (the disturbance input's SI unit), shape of ``t``.
        """
        t = np.asarray(t, dtype=float)
        out = np.zeros_like(t)
        for p in self.pulses:
            if p.disturbance == name:
                out = out + p(t)
        return out

    def step_of(self, output: str) -> StepReference | RampReference | None:
        """The single step or ramp on ``output`` when it is that output's only signal (for step metrics).

        A ramp's step figures (rise, settling time, overshoot) are measured from its start, so
        its rise and settling times include the ramp's own duration.

        Parameters
        ----------
        output : str
            Output name.

        Returns
        -------
        StepReference, RampReference or None
            The step or ramp, or None when ``output`` has none, several, or a sine.
        """
        mine = [s for s in self._signals if s.output == output]
        return mine[0] if len(mine) == 1 and isinstance(mine[0], (StepReference, RampReference)) else None

    def transition_start(self, output: str) -> float | None:
        """When the step or ramp of :meth:`step_of` begins [s] (None without one).

        Parameters
        ----------
        output : str
            Output name.

        Returns
        -------
        float or None
            The step's ``time`` or the ramp's ``start`` [s].
        """
        step = self.step_of(output)
        if step is None:
            return None
        return step.time if isinstance(step, StepReference) else step.start


@dataclass(frozen=True, kw_only=True)
class VerifyTable:
    """A parsed ``[verify]`` table: scenarios with their specs, and an optional sweep.

    ``design`` is the design file a scenario file names (its ``design`` key, resolved against
    the scenario file's folder), or None.
    """

    scenarios: tuple[ScenarioDefinition, ...]
    source: str = ""
    sweep: SweepSpec | None = None
    design: Path | None = None

    def __repr__(self) -> str:
        return compact_repr(self)

    def scenario(self, name: str) -> ScenarioDefinition:
        """The scenario called ``name``.

        Parameters
        ----------
        name : str
            Scenario name.

        Returns
        -------
        ScenarioDefinition
            The first scenario of :attr:`scenarios` with that name.

        Raises
        ------
        ScenarioError
            When the table has no such scenario (the message lists the names).
        """
        for s in self.scenarios:
            if s.name == name:
                return s
        raise ScenarioError(f"{self.source}: no scenario {name!r}; scenarios: {[s.name for s in self.scenarios]}")


def default_verify_table(references: tuple[str, ...], units: Mapping[str, str], source: str = "default") -> VerifyTable:
    """A scenario for a design without one: a small step on each tracked output, limits checked.

    The step is 0.05 of the output's SI unit (0.05 rad ≈ 2.9°, 0.05 N m), applied at 0.05 s,
    1 s long, with every nonlinearity on; only stability and the torque/current limits are checked.

    Parameters
    ----------
    references : tuple of str
        The tracked outputs, one step each.
    units : mapping of str to str
        SI unit of each output. Not read: the step is 0.05 whatever the unit.
    source : str
        Name for messages (the table's and the scenario's ``source``).

    Returns
    -------
    VerifyTable
        One scenario, ``"default-step"``, with the default :class:`VerifySpec`.
    """
    steps = tuple(StepReference(output=r, amplitude=0.05, time=0.05) for r in references)
    return VerifyTable(scenarios=(ScenarioDefinition(name="default-step", duration=1.0, steps=steps,
                                                     nonlinear={"preset": "all"}, source=source,
                                                     description="default: 0.05 SI step on each reference"),),
                       source=source)
