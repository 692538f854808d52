"""What a closed-loop verification run simulates: references, loads, offsets, options.

These frozen dataclasses are the engine's input (:func:`compliantctl.verify.simulate`).
Scenario *files* are parsed by :mod:`compliantctl.io.scenario_file` into
``ScenarioDefinition`` objects; :meth:`Scenario.from_definition` turns one of those into a
:class:`Scenario` for a given plant (it resolves ``scale``/``segment`` parameter changes).

Every signal is a callable of time ``t`` [s] (array in, array of the same shape out) in SI
units of the signal it drives, so file-side signal classes can be used directly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from types import MappingProxyType
from typing import Any, Callable, Mapping, Sequence

import numpy as np

from ...errors import ParameterError, ScenarioError
from ...plants.changes import PlantChange, SetValue
from .against_model import check_parameter_changes

__all__ = ["MAX_SAMPLES_PER_RUN", "sample_count", "ReferenceSignal", "DisturbanceSignal", "NonlinearOptions", "SensorOptions",
           "HybridOptions", "SIMULATORS", "SPLITS", "Scenario",
           "REFERENCE_KINDS", "DISTURBANCE_KINDS", "FRICTION_MODELS"]

REFERENCE_KINDS = ("constant", "step", "sine", "ramp")
FRICTION_MODELS = ("stick_slip", "tanh")
#: How a legs scenario's contact is simulated: feet welded (the engine), or the hybrid simulator.
SIMULATORS = ("welded", "hybrid")
#: The double-support torque split of a walk's references.
SPLITS = ("admissible", "pattern")
DISTURBANCE_KINDS = ("pulse", "step", "half_sine")

TimeSignal = Callable[[np.ndarray], np.ndarray]


def _ro_map(m: Mapping[str, Any] | None) -> Mapping[str, Any]:
    return MappingProxyType(dict(m or {}))


#: Most controller samples one run may hold (1000 s at 1 kHz): the trajectory, the noise and the
#: load sequences grow linearly with it.
MAX_SAMPLES_PER_RUN = 10**6


def sample_count(duration: float, ts: float, where: str) -> int:
    """Samples of a run t_k = k T_s, k = 0..round(duration / T_s), bounded by :data:`MAX_SAMPLES_PER_RUN`.

    Parameters
    ----------
    duration : float
        Simulated time [s].
    ts : float
        Controller sample time [s].
    where : str
        The scenario (file and key) for the message.

    Returns
    -------
    int
        ``round(duration / ts) + 1``.

    Raises
    ------
    ScenarioError
        When the run would hold more than :data:`MAX_SAMPLES_PER_RUN` samples.
    """
    steps = duration / ts
    if not steps < MAX_SAMPLES_PER_RUN:  # also catches inf and nan
        raise ScenarioError(f"{where}: duration = {duration:g} s at T_s = {ts:g} s is {steps:.4g} samples; a run "
                            f"holds at most {MAX_SAMPLES_PER_RUN} samples ({MAX_SAMPLES_PER_RUN * ts:g} s at this "
                            "T_s): shorten the scenario or split it")
    return int(round(steps)) + 1


def _check_number(where: str, value: Any, *, positive: bool = False, nonnegative: bool = False) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise ScenarioError(f"{where}: expected a number, got {value!r}")
    x = float(value)
    if math.isnan(x) or (positive and not x > 0) or (nonnegative and not x >= 0):
        kind = "> 0" if positive else (">= 0" if nonnegative else "a number")
        raise ScenarioError(f"{where}: expected {kind}, got {value!r}")
    return x


@dataclass(frozen=True, kw_only=True)
class ReferenceSignal:
    """A reference r(t) for one tracked output (SI unit of that output).

    Parameters
    ----------
    kind : {"constant", "step", "sine", "ramp"}
        ``constant``: ``offset``; ``step``: ``offset + amplitude·1(t ≥ start)``;
        ``sine``: ``offset + amplitude·sin(2π·frequency·(t − start) + phase)`` for
        ``start ≤ t < stop``; ``ramp``: ``offset + rate·(min(t, stop) − start)`` for t ≥ start.
    amplitude : float
        Step height or sine amplitude.
    start, stop : float
        Start and end time [s] (``stop = inf``: never ends; a ramp holds its value after).
    frequency : float
        Sine frequency [Hz].
    phase : float
        Sine phase [rad].
    rate : float
        Ramp slope [unit/s].
    offset : float
        Constant added to the signal.
    """

    kind: str = "step"
    amplitude: float = 0.0
    start: float = 0.0
    stop: float = math.inf
    frequency: float = 0.0
    phase: float = 0.0
    rate: float = 0.0
    offset: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in REFERENCE_KINDS:
            raise ScenarioError(f"reference kind: expected one of {REFERENCE_KINDS}, got {self.kind!r}")
        for name in ("amplitude", "frequency", "phase", "rate", "offset"):
            _check_number(f"{self.kind} reference {name}", getattr(self, name))
        _check_number(f"{self.kind} reference start [s]", self.start, nonnegative=True)
        if not self.stop > self.start:
            raise ScenarioError(f"{self.kind} reference: stop ({self.stop} s) must be after start ({self.start} s)")
        if self.kind == "sine" and not self.frequency > 0:
            raise ScenarioError(f"sine reference frequency: expected > 0 Hz, got {self.frequency!r}")

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        if self.kind == "constant":
            return np.full_like(t, self.offset)
        on = t >= self.start
        if self.kind == "step":
            return self.offset + np.where(on, self.amplitude, 0.0)
        if self.kind == "sine":
            on = on & (t < self.stop)
            return self.offset + np.where(
                on, self.amplitude * np.sin(2 * np.pi * self.frequency * (t - self.start) + self.phase), 0.0)
        return self.offset + np.where(on, self.rate * (np.minimum(t, self.stop) - self.start), 0.0)


@dataclass(frozen=True, kw_only=True)
class DisturbanceSignal:
    """A load torque d(t) on one disturbance input [N m] (an impact or a held load).

    Parameters
    ----------
    kind : {"pulse", "step", "half_sine"}
        ``pulse``: ``amplitude`` for ``start ≤ t < start + width``; ``step``: ``amplitude``
        from ``start`` on; ``half_sine``: ``amplitude·sin(π (t − start)/width)`` over the width
        (a smooth impact).
    amplitude : float
        Torque [N m].
    start : float
        Start time [s].
    width : float
        Duration [s] (pulse and half-sine).
    """

    kind: str = "pulse"
    amplitude: float = 0.0
    start: float = 0.0
    width: float = math.inf

    def __post_init__(self) -> None:
        if self.kind not in DISTURBANCE_KINDS:
            raise ScenarioError(f"disturbance kind: expected one of {DISTURBANCE_KINDS}, got {self.kind!r}")
        _check_number("disturbance amplitude [N*m]", self.amplitude)
        _check_number("disturbance start [s]", self.start, nonnegative=True)
        _check_number("disturbance width [s]", self.width, positive=True)
        if self.kind == "half_sine" and not math.isfinite(self.width):
            raise ScenarioError("half_sine disturbance: expected a finite width [s]")

    def __call__(self, t: np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        if self.kind == "step":
            return np.where(t >= self.start, self.amplitude, 0.0)
        on = (t >= self.start) & (t < self.start + self.width)
        if self.kind == "pulse":
            return np.where(on, self.amplitude, 0.0)
        return np.where(on, self.amplitude * np.sin(np.pi * (t - self.start) / self.width), 0.0)


@dataclass(frozen=True, kw_only=True)
class NonlinearOptions:
    """Which effects the nonlinear plant adds to the linear model, each switchable.

    Parameter values come from the catalog parts of ``model.drives[i]`` (motor, gearbox);
    an effect without catalog data is absent. See :mod:`compliantctl.verify.engine.nonlinear_plant`
    for the equations.

    Attributes
    ----------
    stiffness_curve : bool
        Piecewise torque–deflection curve of the harmonic drive (Table 2.3) instead of the
        tangent stiffness, about the operating point.
    friction : bool
        Coulomb friction of the motor (max static friction) and of the gearbox (no-load
        starting torque). Viscous friction is always in the linear part.
    friction_model : {"stick_slip", "tanh"}
        ``stick_slip`` (default): set-valued Coulomb law integrated implicitly (a friction
        impulse after each step, Moreau's time stepping): true sticking, no creep, stable for
        any step. ``tanh``: smooth ``F_c tanh(ω/v_s)`` inside the RK4 remainder (creeps under
        a held load; its slope bounds the step).
    cogging : bool
        Cogging torque, periodic in the motor shaft angle.
    backlash : bool
        Regularised dead zone of the gearbox backlash.
    inductance : bool
        Winding current states ``L di/dt = V − R i − K_b ω`` for a ``voltage`` plant (a
        ``voltage_inductance`` plant has them anyway).
    current_limit : bool
        Amplifier current limit at the winding's peak current.
    voltage_saturation : bool
        Command clipped at the drive's supply voltage.
    multibody : bool
        Legs plants: the full nonlinear multibody dynamics (single support with the stance
        sole welded, double support with the chain closed exactly; see
        :mod:`compliantctl.verify.legs.simulation`) instead of their linearisation at the
        operating point. No effect on the drive plants.
    friction_velocity : float
        Velocity resolution of the friction model at the joint side [rad/s]. ``tanh``: its
        scale v_s (0: chosen from the integration step, the smallest value the fixed step
        resolves). ``stick_slip``: the largest velocity change one friction impulse may make,
        h F_c/J_m ≤ v, which bounds the step (0: no bound; breakaway is then timed to the
        step the other effects need).
    backlash_smoothing : float
        Width of the smoothed dead-zone corners as a fraction of the half gap [-].
    cogging_average : bool
        Average the cogging torque over each integration step (anti-aliasing, see
        :mod:`compliantctl.verify.engine.nonlinear_plant`).
    cogging_periods_per_revolution : int
        Cogging periods per motor shaft revolution (LCM of slots and poles; the catalog
        gives neither: 36 is a 12-pole, 18-slot frameless motor).
    operating_torques : mapping
        Spring name → transmitted torque [N m] at the operating point; springs not named
        take the middle of the curve segment whose stiffness the linear model uses.
    """

    stiffness_curve: bool = True
    friction: bool = True
    cogging: bool = True
    backlash: bool = True
    inductance: bool = True
    current_limit: bool = True
    voltage_saturation: bool = True
    multibody: bool = True
    friction_model: str = "stick_slip"
    friction_velocity: float = 0.0
    backlash_smoothing: float = 0.1
    cogging_average: bool = True
    cogging_periods_per_revolution: int = 36
    operating_torques: Mapping[str, float] = field(default_factory=dict)

    SWITCHES = ("stiffness_curve", "friction", "cogging", "backlash", "inductance", "current_limit",
                "voltage_saturation", "multibody")

    def __post_init__(self) -> None:
        for name in self.SWITCHES + ("cogging_average",):
            if not isinstance(getattr(self, name), bool):
                raise ScenarioError(f"nonlinear option {name}: expected true or false, got {getattr(self, name)!r}")
        if self.friction_model not in FRICTION_MODELS:
            raise ScenarioError(f"nonlinear option friction_model: expected one of {FRICTION_MODELS}, "
                                f"got {self.friction_model!r}")
        _check_number("nonlinear option friction_velocity [rad/s]", self.friction_velocity, nonnegative=True)
        _check_number("nonlinear option backlash_smoothing [-]", self.backlash_smoothing, positive=True)
        if self.backlash_smoothing >= 1:
            raise ScenarioError(f"nonlinear option backlash_smoothing: expected a fraction in (0, 1), "
                                f"got {self.backlash_smoothing!r}")
        if isinstance(self.cogging_periods_per_revolution, bool) or \
                not isinstance(self.cogging_periods_per_revolution, (int, np.integer)) or \
                self.cogging_periods_per_revolution < 1:
            raise ScenarioError(f"nonlinear option cogging_periods_per_revolution: expected an integer >= 1, "
                                f"got {self.cogging_periods_per_revolution!r}")
        object.__setattr__(self, "operating_torques",
                           _ro_map({k: _check_number(f"operating torque of spring {k!r} [N*m]", v)
                                    for k, v in dict(self.operating_torques).items()}))

    @classmethod
    def all(cls, **overrides: Any) -> "NonlinearOptions":
        """Every effect on (the default).

        Parameters
        ----------
        **overrides
            Fields to set otherwise (e.g. ``friction=False``, ``friction_velocity=1e-3``).

        Returns
        -------
        NonlinearOptions
            The default options with ``overrides`` applied.
        """
        return cls(**overrides)

    @classmethod
    def none(cls, **overrides: Any) -> "NonlinearOptions":
        """Every effect off: the plant is the linear model.

        Parameters
        ----------
        **overrides
            Fields to set otherwise (e.g. ``backlash=True`` for backlash alone).

        Returns
        -------
        NonlinearOptions
            Every switch of :attr:`SWITCHES` False, then ``overrides`` applied.
        """
        return cls(**{**{s: False for s in cls.SWITCHES}, **overrides})

    @property
    def any(self) -> bool:
        """True when at least one effect is on."""
        return any(getattr(self, s) for s in self.SWITCHES)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None, where: str = "nonlinear") -> "NonlinearOptions":
        """From ``{"preset": "all"|"none", <field>: value, ...}`` (as the scenario files give).

        Parameters
        ----------
        values : mapping or None
            ``preset`` (default ``"all"``) and field values (SI) overriding it; None: the default.
        where : str
            File and key, for messages.

        Returns
        -------
        NonlinearOptions
            :meth:`all` or :meth:`none` with the given fields.

        Raises
        ------
        ScenarioError
            For another preset or an unknown field (the message lists the valid ones).
        """
        values = dict(values or {})
        preset = values.pop("preset", "all")
        if preset not in ("all", "none"):
            raise ScenarioError(f"{where}: preset must be 'all' or 'none', got {preset!r}")
        _check_fields(cls, values, where)
        return cls.all(**values) if preset == "all" else cls.none(**values)


@dataclass(frozen=True, kw_only=True)
class SensorOptions:
    """How the controller's measurements are made: sampling, quantisation, noise.

    Measurements are sampled at the controller's sample instants. An angle measured by an
    encoder is quantised to the nearest whole count (q·⌊y/q + ½⌋, error within ±q/2,
    :func:`~compliantctl.verify.engine.sensors.quantize`); noise is added before quantisation. Noise is Gaussian, drawn from
    ``np.random.default_rng(seed)`` (the scenario seed when ``seed`` < 0).

    Attributes
    ----------
    quantization : bool
        Quantise encoder angles.
    motor_encoder_counts : int
        Counts per revolution of a motor-shaft encoder; it measures the motor coordinates
        (``theta_m*``), so the joint-side quantum is 2π/(counts·|N|). 0 = not quantised.
    joint_encoder_counts : int
        Counts per revolution of an encoder on any other angle (load, wheel). 0 = not quantised.
    counts_per_revolution : mapping
        Measurement name → counts per revolution of its own angle, overriding the two above.
    angle_noise_std : float
        Noise on measured angles [rad].
    velocity_noise_std : float
        Noise on measured velocities [rad/s].
    torque_noise_std : float
        Noise on measured torques [N m] (and forces [N]).
    current_noise_std : float
        Noise on measured currents [A].
    seed : int
        Noise seed; < 0 uses the scenario's seed.
    """

    quantization: bool = True
    motor_encoder_counts: int = 4096
    joint_encoder_counts: int = 16384
    counts_per_revolution: Mapping[str, int] = field(default_factory=dict)
    angle_noise_std: float = 0.0
    velocity_noise_std: float = 0.0
    torque_noise_std: float = 0.0
    current_noise_std: float = 0.0
    seed: int = -1

    def __post_init__(self) -> None:
        if not isinstance(self.quantization, bool):
            raise ScenarioError(f"sensor option quantization: expected true or false, got {self.quantization!r}")
        for name in ("motor_encoder_counts", "joint_encoder_counts", "seed"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or (name != "seed" and v < 0):
                raise ScenarioError(f"sensor option {name}: expected an integer{'' if name == 'seed' else ' >= 0'}, "
                                    f"got {v!r}")
        for name in ("angle_noise_std", "velocity_noise_std", "torque_noise_std", "current_noise_std"):
            _check_number(f"sensor option {name}", getattr(self, name), nonnegative=True)
        counts = {}
        for k, v in dict(self.counts_per_revolution).items():
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise ScenarioError(f"sensor option counts_per_revolution[{k!r}]: expected an integer >= 0, got {v!r}")
            counts[k] = int(v)
        object.__setattr__(self, "counts_per_revolution", _ro_map(counts))

    def encoder_quantum(self, name: str, *, motor_ratio: float | None = None) -> float:
        """Quantum [rad] of the encoder reading the angle ``name`` (0: not quantised).

        Parameters
        ----------
        name : str
            The angle (a measurement or a coordinate of the plant).
        motor_ratio : float, optional
            The drive's ratio N [-] when ``name`` is a motor coordinate (reflected to the
            joint), read by the motor-shaft encoder; None for any other angle.

        Returns
        -------
        float
            2π/c for ``counts_per_revolution[name]`` = c; else 2π/(c·|N|) with the motor
            encoder's c for a motor coordinate, 2π/c with the joint encoder's c otherwise;
            0 when ``quantization`` is off or the counts are 0.
        """
        if not self.quantization:
            return 0.0
        counts = self.counts_per_revolution.get(name)
        if counts is None and motor_ratio is not None:
            counts = self.motor_encoder_counts
            return 2 * math.pi / (counts * abs(motor_ratio)) if counts else 0.0
        counts = self.joint_encoder_counts if counts is None else counts
        return 2 * math.pi / counts if counts else 0.0

    @classmethod
    def ideal(cls) -> "SensorOptions":
        """Exact measurements (no quantisation, no noise).

        Returns
        -------
        SensorOptions
            Quantisation off; the noise fields at their defaults.
        """
        return cls(quantization=False)

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None, where: str = "sensors") -> "SensorOptions":
        """From a mapping of field values (as the scenario files give).

        Parameters
        ----------
        values : mapping or None
            Field name → value (counts, noise standard deviations in SI); None: the defaults.
        where : str
            File and key, for messages.

        Returns
        -------
        SensorOptions
            The defaults with the given fields.

        Raises
        ------
        ScenarioError
            For an unknown field (the message lists the valid ones).
        """
        values = dict(values or {})
        _check_fields(cls, values, where)
        return cls(**values)


def _check_fields(cls: type, values: Mapping[str, Any], where: str) -> None:
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise ScenarioError(f"{where}: unknown option(s) {unknown}; valid options: {sorted(known)}")


def _as_signals(where: str, value: Any) -> tuple[TimeSignal, ...]:
    items = tuple(value) if isinstance(value, (tuple, list)) else (value,)
    for s in items:
        if not callable(s):
            raise ScenarioError(f"{where}: expected a signal (ReferenceSignal, DisturbanceSignal or a callable "
                                f"of time), got {s!r}")
    return items


@dataclass(frozen=True, kw_only=True)
class HybridOptions:
    """How a walking scenario runs on the hybrid simulator of the legs (:mod:`compliantctl.verify.walking_run`).

    Attributes
    ----------
    simulator : str
        ``welded`` (the verification engine, feet welded) or ``hybrid``: the pattern file named
        as the scenario's trajectory walked on the nonlinear legs with contact that is judged
        at every sample, touchdown impacts and exchanges of support (:mod:`compliantctl.hybrid`).
    step : float
        The hybrid simulator's fixed RK4 step [s]; it must divide the controller's sample time.
    start : float
        The pattern time the run starts at, in its first double support [s]; the run lasts the
        scenario's duration from there.
    steps : int
        The number of steps of the pattern to walk (0: the pattern file's own).
    min_pelvis_height : float
        A fall: the pelvis below this height [m].
    double_support_split : str
        The references' joint torques (and motor angles) in double support: ``admissible`` (each
        sole's wrench inside its sole by ``split_margin``, its normal force shared by the
        pattern's ZMP: :func:`compliantctl.hybrid.support_split.admissible_split`) or
        ``pattern`` (the pattern's least-‖τ‖ split, which ignores the soles).
    split_margin : float
        How far inside each sole the admissible split keeps its centre of pressure [m].
    split_friction : float
        The share of the friction coefficient μ the admissible split plans with [-] (0 < s ≤ 1):
        each sole's tangential force within the pyramid of s μ / √2 and its yaw moment within
        s μ (W/2) f_z. At 1 the least-‖τ‖ split puts a lightly loaded sole's tangential force on
        the cone itself (the pyramid's corners touch it), so any deviation of the real wrench is a
        slip; below 1 it leaves friction in reserve.
    wrench_bandwidth : float
        The double-support wrench loop's crossover [Hz]: the left sole's measured wrench driven
        to the split's by the joint references (:class:`compliantctl.verify.walking_run.JointServo`);
        0 turns it off.
    wrench_period : float
        The wrench loop's period [s], a whole number of the controller's sample times.
    light_sole_wrench_bandwidth : float
        The wrench loop's crossover on the lighter sole while its planned share of the normal force
        is under 20 % in double support (unloading towards its lift-off, loading after its
        touchdown) [Hz]: there the loop runs every ``light_sole_wrench_period`` without the fade on
        that sole's tangential force and moments, and its correction is taken out over
        ``wrench_release`` after the lift-off (:class:`compliantctl.verify.walking_run.JointServo`);
        0 turns it off (the loop fades out there).
    light_sole_wrench_period : float
        The light-sole loop's period [s], a whole number of the controller's sample times that
        divides ``wrench_period``.
    wrench_release : float
        After a lift-off out of the light-sole loop, the time its correction is ramped out over [s].
    backlash_compensation : bool
        Put the gearbox backlash into the servo's motor references (the pattern's and the
        split's motor angles through each drive's spring law behind its gap:
        :func:`compliantctl.hybrid.pattern_drive.with_drive_gaps`); false: the gap-free law.
    touchdown_adaptation : bool
        Re-time the servo's split of the load between the soles (its sole plan and wrench loop) at
        each touchdown the landing sole's contact switch reports, so that the planned double
        support starts at the actual touchdown (the shift blended back to the clock before the next
        lift-off; a late sole's phase slowed until it lands: :mod:`compliantctl.verify.touchdown_timing`,
        :class:`compliantctl.verify.walking_run.JointServo`); false: the clock.
    """

    simulator: str = "welded"
    step: float = 5e-4
    start: float = 0.5
    steps: int = 0
    min_pelvis_height: float = 0.15
    double_support_split: str = "admissible"
    split_margin: float = 0.01
    split_friction: float = 1.0
    wrench_bandwidth: float = 0.0
    wrench_period: float = 0.01
    light_sole_wrench_bandwidth: float = 0.0
    light_sole_wrench_period: float = 0.008
    wrench_release: float = 0.032
    backlash_compensation: bool = True
    touchdown_adaptation: bool = False

    def __post_init__(self) -> None:
        if self.simulator not in SIMULATORS:
            raise ScenarioError(f"hybrid option simulator: expected one of {SIMULATORS}, got {self.simulator!r}")
        _check_number("hybrid option step", self.step, positive=True)
        _check_number("hybrid option start", self.start, nonnegative=True)
        _check_number("hybrid option min_pelvis_height", self.min_pelvis_height)
        _check_number("hybrid option split_margin", self.split_margin, nonnegative=True)
        _check_number("hybrid option split_friction", self.split_friction, positive=True)
        if self.split_friction > 1:
            raise ScenarioError(f"hybrid option split_friction: {self.split_friction!r}; expected a share of the "
                                "friction coefficient in (0, 1]")
        _check_number("hybrid option wrench_bandwidth", self.wrench_bandwidth, nonnegative=True)
        _check_number("hybrid option wrench_period", self.wrench_period, positive=True)
        _check_number("hybrid option light_sole_wrench_bandwidth", self.light_sole_wrench_bandwidth, nonnegative=True)
        _check_number("hybrid option light_sole_wrench_period", self.light_sole_wrench_period, positive=True)
        _check_number("hybrid option wrench_release", self.wrench_release, nonnegative=True)
        if not isinstance(self.backlash_compensation, (bool, np.bool_)):
            raise ScenarioError(f"hybrid option backlash_compensation: expected true or false, got "
                                f"{self.backlash_compensation!r}")
        if not isinstance(self.touchdown_adaptation, (bool, np.bool_)):
            raise ScenarioError(f"hybrid option touchdown_adaptation: expected true or false, got "
                                f"{self.touchdown_adaptation!r}")
        if self.double_support_split not in SPLITS:
            raise ScenarioError(f"hybrid option double_support_split: expected one of {SPLITS}, got "
                                f"{self.double_support_split!r}")
        if isinstance(self.steps, bool) or not isinstance(self.steps, (int, np.integer)) or self.steps < 0:
            raise ScenarioError(f"hybrid option steps: expected an integer >= 0, got {self.steps!r}")

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any] | None, where: str = "hybrid") -> "HybridOptions":
        """From a mapping of field values (as the scenario files give).

        Parameters
        ----------
        values : mapping or None
            Field name → value (SI); None: the defaults.
        where : str
            File and key, for messages.

        Returns
        -------
        HybridOptions
            The defaults with the given fields.

        Raises
        ------
        ScenarioError
            For an unknown field (the message lists the valid ones) or a bad value.
        """
        values = dict(values or {})
        _check_fields(cls, values, where)
        return cls(**values)


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One closed-loop run: what the references and loads do, and which effects are on.

    Parameters
    ----------
    duration : float
        Simulated time [s].
    references : mapping
        Tracked output name (``theta_L``) → signal, or tuple of signals summed. Outputs the
        controller tracks but the scenario does not name get r = 0.
    disturbances : mapping
        Disturbance input name (``tau_L``) → signal or tuple of signals summed [N m].
    initial_offsets : mapping
        Plant state name → value at t = 0 (SI); other states start at 0 (the operating point).
    parameter_changes : sequence of PlantChange, or mapping
        Plant changes (:mod:`compliantctl.plants.changes`) applied in order to the plant; a
        mapping ``{"load.inertia": 0.2}`` (dotted path → SI value) stands for ``set`` changes.
        The controller stays the one given (designed on the nominal plant).
    nonlinearities : NonlinearOptions
        Effects of the nonlinear plant (default: all on).
    sensors : SensorOptions
        Quantisation and noise of the measurements.
    seed : int
        Seed of every random draw of the run.
    name, description : str
        For reports.
    """

    duration: float
    references: Mapping[str, Any] = field(default_factory=dict)
    disturbances: Mapping[str, Any] = field(default_factory=dict)
    initial_offsets: Mapping[str, float] = field(default_factory=dict)
    parameter_changes: Any = ()
    nonlinearities: NonlinearOptions = field(default_factory=NonlinearOptions)
    sensors: SensorOptions = field(default_factory=SensorOptions)
    seed: int = 0
    name: str = "scenario"
    description: str = ""

    def __post_init__(self) -> None:
        _check_number("scenario duration [s]", self.duration, positive=True)
        if not math.isfinite(self.duration):
            raise ScenarioError(f"scenario duration: expected a finite time [s], got {self.duration!r}")
        refs = {str(k): _as_signals(f"scenario reference {k!r}", v) for k, v in dict(self.references).items()}
        dist = {str(k): _as_signals(f"scenario disturbance {k!r}", v) for k, v in dict(self.disturbances).items()}
        offs = {str(k): _check_number(f"scenario initial offset {k!r}", v) for k, v in dict(self.initial_offsets).items()}
        pars = _plant_changes(self.parameter_changes)
        object.__setattr__(self, "references", _ro_map(refs))
        object.__setattr__(self, "disturbances", _ro_map(dist))
        object.__setattr__(self, "initial_offsets", _ro_map(offs))
        object.__setattr__(self, "parameter_changes", pars)
        if not isinstance(self.nonlinearities, NonlinearOptions):
            raise ScenarioError(f"scenario nonlinearities: expected NonlinearOptions, got {self.nonlinearities!r}")
        if not isinstance(self.sensors, SensorOptions):
            raise ScenarioError(f"scenario sensors: expected SensorOptions, got {self.sensors!r}")
        if isinstance(self.seed, bool) or not isinstance(self.seed, (int, np.integer)) or self.seed < 0:
            raise ScenarioError(f"scenario seed: expected an integer >= 0, got {self.seed!r}")

    def reference(self, output: str, t: np.ndarray) -> np.ndarray:
        """r(t) of ``output`` (0 when the scenario gives none), shape of ``t``.

        Parameters
        ----------
        output : str
            Output name.
        t : ndarray
            Times [s].

        Returns
        -------
        ndarray
            Sum of the output's reference signals (SI unit of the output), shape of ``t``.
        """
        t = np.asarray(t, dtype=float)
        out = np.zeros_like(t)
        for s in self.references.get(output, ()):
            out = out + np.asarray(s(t), dtype=float)
        return out

    def disturbance(self, name: str, t: np.ndarray) -> np.ndarray:
        """d(t) of disturbance input ``name`` (0 when the scenario gives none).

        Parameters
        ----------
        name : str
            Disturbance input name.
        t : ndarray
            Times [s].

        Returns
        -------
        ndarray
            Sum of the input's disturbance signals: load torque [N m] (the input's SI unit),
            shape of ``t``.
        """
        t = np.asarray(t, dtype=float)
        out = np.zeros_like(t)
        for s in self.disturbances.get(name, ()):
            out = out + np.asarray(s(t), dtype=float)
        return out

    def sample_count(self, ts: float) -> int:
        """Samples of this run at controller sample time ``ts`` [s] (see :func:`sample_count`).

        Parameters
        ----------
        ts : float
            Controller sample time T_s [s].

        Returns
        -------
        int
            ``round(duration / ts) + 1``.

        Raises
        ------
        ScenarioError
            When the run would hold more than :data:`MAX_SAMPLES_PER_RUN` samples.
        """
        return sample_count(self.duration, ts, f"scenario {self.name!r}")

    @property
    def noise_seed(self) -> int:
        """Seed of the sensor noise (the sensor option's, else the scenario's)."""
        return int(self.sensors.seed) if self.sensors.seed >= 0 else int(self.seed)

    @classmethod
    def from_definition(cls, definition: Any, model: Any = None) -> "Scenario":
        """A :class:`Scenario` from a parsed file scenario (:class:`~compliantctl.verify.scenarios.definition.ScenarioDefinition`).

        Parameters
        ----------
        definition : ScenarioDefinition
            As parsed by :func:`compliantctl.io.scenario_file.parse_verify_table`.
        model : CompliantModel, optional
            When given, the definition's parameter changes are checked against its parameter
            object (no plant is built), so that a bad change fails now with the scenario's
            name; the scenario keeps the changes, not a changed plant.

        Returns
        -------
        Scenario
            References and disturbances grouped by signal name, the options parsed.

        Raises
        ------
        ScenarioError
            For a change that does not apply to ``model``, or an unknown nonlinear or sensor option.
        """
        refs = {out: list(definition.reference_signals(out)) for out in definition.reference_outputs}
        dist: dict[str, list] = {}
        for p in definition.pulses:
            dist.setdefault(p.disturbance, []).append(p)
        changes = tuple(definition.parameter_changes)
        if changes and model is not None:
            check_parameter_changes(model, changes, where=f"scenario {definition.name!r}")  # named errors now
        where = f"{getattr(definition, 'source', '')}: scenario {definition.name!r}"
        return cls(duration=definition.duration, references={k: tuple(v) for k, v in refs.items()},
                   disturbances={k: tuple(v) for k, v in dist.items()},
                   initial_offsets=dict(definition.initial_offsets), parameter_changes=changes,
                   nonlinearities=NonlinearOptions.from_mapping(definition.nonlinear, f"{where} nonlinear"),
                   sensors=SensorOptions.from_mapping(definition.sensors, f"{where} sensors"),
                   seed=int(definition.seed), name=definition.name, description=definition.description)


def _plant_changes(value: Any) -> tuple[Any, ...]:
    """A scenario's parameter changes as a tuple of PlantChange (a mapping: ``set`` changes)."""
    try:
        if isinstance(value, Mapping):
            return tuple(SetValue(str(k), _check_number(f"scenario parameter change {k!r}", v))
                         for k, v in value.items())
        changes = tuple(value)
    except ParameterError as exc:
        raise ScenarioError(f"scenario parameter changes: {exc}") from None
    bad = [c for c in changes if not isinstance(c, PlantChange)]
    if bad:
        raise ScenarioError(f"scenario parameter changes: expected PlantChange objects or a mapping of "
                            f"dotted path to SI value, got {bad!r}")
    return changes


def signal_names(mapping: Mapping[str, Sequence[Any]]) -> tuple[str, ...]:
    """Names of a references/disturbances mapping, in insertion order.

    Parameters
    ----------
    mapping : mapping of str to sequence
        Signal name → its signals.

    Returns
    -------
    tuple of str
        The keys.
    """
    return tuple(mapping)
