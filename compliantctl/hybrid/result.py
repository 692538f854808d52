"""What a hybrid run of the legs returns: samples, phases, touchdowns, exchanges, contact events."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._readonly import freeze_arrays
from ..contact import ContactEvent, FallReport

__all__ = ["PhaseRecord", "TouchdownRecord", "ExchangeRecord", "HybridRun"]


@dataclass(frozen=True)
class PhaseRecord:
    """One support phase.

    Attributes
    ----------
    phase : str
        ``"single"`` or ``"double"``.
    stance : str
        The welded sole frame (in double support the one the model welds; the other closes
        the chain).
    start, end : float
        [s].
    """

    phase: str
    stance: str
    start: float
    end: float


@dataclass(frozen=True, kw_only=True)
class TouchdownRecord:
    """A touchdown: where it was located, the impact, the gearbox load after it.

    Attributes
    ----------
    time : float
        Located inside the step [s].
    sole : str
        The landing sole.
    step_start : float
        Start of the integration step it was found in [s].
    state_before, state_after : ndarray, shape (4n,) or (5n,)
        x⁻, x⁺ in the run's joint order (only θ' differs), with the winding currents [A] last
        when they are states.
    impact : compliantctl.legs.impact_map.ImpactResult
        The impact map's result (velocities in the stance model's joint order).
    tilt : float
        The landing sole's angle from level [rad].
    peak_spring_torque : ndarray, shape (n,)
        Largest |τ_s| per drive, signed, over [time, time + window] of the run [N m].
    peak_time : ndarray, shape (n,)
        When, after the touchdown [s].
    gearbox_peak_torque : ndarray, shape (n,)
        The catalog gearbox peak of each drive [N m] (inf without one).
    """

    time: float
    sole: str
    step_start: float
    state_before: np.ndarray
    state_after: np.ndarray
    impact: object
    tilt: float
    peak_spring_torque: np.ndarray
    peak_time: np.ndarray
    gearbox_peak_torque: np.ndarray

    @property
    def energy_loss(self) -> float:
        """½ Δvᵀ M Δv of the impact [J]."""
        return self.impact.energy_loss

    def over_gearbox_peak(self, joint_names: tuple[str, ...]) -> tuple[str, ...]:
        """The drives whose peak after this touchdown exceeds their gearbox's peak torque.

        Parameters
        ----------
        joint_names : tuple of str
            The run's joint order (:attr:`HybridRun.joint_names`).

        Returns
        -------
        tuple of str
            Those joints, in that order.
        """
        return tuple(j for j, peak, limit in zip(joint_names, self.peak_spring_torque, self.gearbox_peak_torque)
                     if abs(peak) > limit)


@dataclass(frozen=True, kw_only=True)
class ExchangeRecord:
    """An exchange of support (the old stance sole lifted, the landed one welded).

    Attributes
    ----------
    time : float
        [s].
    params_before, params_after : compliantctl.legs.linearize.LegsParams
        The single-support plants before and after.
    state_before, state_after : ndarray, shape (4n,) or (5n,)
        In each plant's own joint order (x^a = diag(P, P, P, P) x^b; with the winding currents
        last, diag(P, P, P, P, P)).
    world_before, world_after : tuple of (ndarray, ndarray)
        Each model's world (its stance sole) in the run's world: (R (3, 3), p (3,) [m]).
    closure_residual : float
        How far the closing sole had drifted from where it landed before the exchange
        (largest component of log6, [m or rad]); the acceleration-level closure is not stabilised.
    """

    time: float
    params_before: object
    params_after: object
    state_before: np.ndarray
    state_after: np.ndarray
    world_before: tuple
    world_after: tuple
    closure_residual: float


@dataclass(frozen=True, kw_only=True)
class HybridRun:
    """A multi-step hybrid run of the legs.

    Attributes
    ----------
    joint_names : tuple of str
        The order of every per-joint array (the initial plant's).
    time : ndarray, shape (N,)
        Sample times [s]; an event's instant appears twice (before and after it).
    phase : ndarray of str, shape (N,)
        ``single_right``, ``single_left`` or ``double`` per sample.
    theta, theta_m, theta_dot, theta_m_dot : ndarray, shape (N, n)
        Joint and motor angles [rad] and rates [rad/s].
    spring_torques : ndarray, shape (N, n)
        τ_s of every drive (the gearbox output's torque) [N m].
    commands : ndarray, shape (N, n)
        The controller's commands at the samples [N m or V].
    pelvis, right_sole, left_sole : ndarray, shape (N, 3)
        World positions [m] (the run's world: the first stance sole's place in the pattern).
    right_force, right_moment, left_force, left_moment : ndarray, shape (N, 3)
        The ground's wrench on each sole in its own axes [N, N m]; NaN when it is off the ground.
    phases : tuple of PhaseRecord
    touchdowns : tuple of TouchdownRecord
    exchanges : tuple of ExchangeRecord
    events : tuple of ContactEvent
        Where a holding sole's wrench left the admissible set (lift-off, rotation, slip).
    fall : FallReport or None
    step : float
        The RK4 step [s].
    currents : ndarray, shape (N, n), or None
        The winding currents [A] when they are states of the run (the drive effects' inductance;
        :mod:`compliantctl.hybrid.drive_law`), else None.
    """

    joint_names: tuple[str, ...]
    time: np.ndarray
    phase: np.ndarray
    theta: np.ndarray
    theta_m: np.ndarray
    theta_dot: np.ndarray
    theta_m_dot: np.ndarray
    spring_torques: np.ndarray
    commands: np.ndarray
    pelvis: np.ndarray
    right_sole: np.ndarray
    left_sole: np.ndarray
    right_force: np.ndarray
    right_moment: np.ndarray
    left_force: np.ndarray
    left_moment: np.ndarray
    phases: tuple[PhaseRecord, ...]
    touchdowns: tuple[TouchdownRecord, ...]
    exchanges: tuple[ExchangeRecord, ...]
    events: tuple[ContactEvent, ...]
    fall: FallReport | None
    step: float
    currents: np.ndarray | None = None

    def __post_init__(self) -> None:
        freeze_arrays(self)

    @property
    def fell(self) -> bool:
        """Whether the run ended in a fall."""
        return self.fall is not None
