"""The drives' gearbox backlash and motor cogging on the legs' nonlinear dynamics (hybrid simulator).

:class:`~compliantctl.legs.nonlinear.LegsDynamics` and the hybrid simulator's compiled modes
(:mod:`compliantctl.hybrid.compiled_modes`) take an optional :class:`ActuatorEffects`, per drive in
the plant's joint order, and evaluate the verification engine's formulas
(:mod:`compliantctl.verify.engine.nonlinear_plant`), written once in
:mod:`compliantctl.parts.backlash` and :mod:`compliantctl.parts.cogging`:

- **backlash**: the spring sees the dead-zoned deflection, τ_s = T(z(δ)) + b z'(δ) δ' with
  δ = θm − R θ the total deflection, T the stiffness curve (or the tangent line k z), z the
  smoothed dead zone of half width h (half the gearbox's catalog backlash) and corner ε;
- **cogging**: J_m θm'' = T_m − τ_s − B_mm θm' − τ_c with τ_c = A sin(k θm) sinc(k θm' h_c / 2)
  (A = N T_pp / 2, k = p N; h_c the step it is averaged over, 0: not averaged). θm is the
  absolute motor angle (joint side): the detents' phase is not a catalog datum.

:func:`compliantctl.verify.hybrid_drives.drive_effects` builds one from the plant file and the
scenario's switches, as the engine's plant does.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from .._readonly import freeze_arrays
from ..errors import ParameterError
from ..parts.backlash import dead_zone_inverse, gap_curve_torque
from ..parts.cogging import cogging_torque

__all__ = ["ActuatorEffects"]


@dataclass(frozen=True, kw_only=True, eq=False)
class ActuatorEffects:
    """Backlash and cogging of each drive (module docstring), arrays in ``joint_names`` order.

    Attributes
    ----------
    joint_names : tuple of str
        The drives' joints (the order of every array).
    half_gap, corner : ndarray, shape (n,)
        Backlash half width h and corner radius ε [rad] (h = 0: no backlash).
    cogging_amplitude : ndarray, shape (n,)
        A = N T_pp / 2 [N m], joint side (0: no cogging).
    cogging_wavenumber : ndarray, shape (n,)
        k = p N [1/rad].
    cogging_step : float
        The step h_c the cogging torque is averaged over [s] (0: the instantaneous torque).
    """

    joint_names: tuple[str, ...]
    half_gap: np.ndarray
    corner: np.ndarray
    cogging_amplitude: np.ndarray
    cogging_wavenumber: np.ndarray
    cogging_step: float = 0.0

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        for name in ("half_gap", "corner", "cogging_amplitude", "cogging_wavenumber"):
            value = np.array(getattr(self, name), dtype=float)
            if value.shape != (n,) or not np.all(np.isfinite(value)):
                raise ParameterError(f"actuator effects: {name} must be {n} finite values (one per joint "
                                     f"{list(self.joint_names)}), got {getattr(self, name)!r}")
            object.__setattr__(self, name, value)
        if np.any(self.half_gap < 0) or np.any((self.half_gap > 0) & ~(self.corner > 0)):
            raise ParameterError(f"actuator effects: half_gap must be >= 0 rad with corner > 0 rad where it is "
                                 f"positive, got half_gap {self.half_gap.tolist()}, corner {self.corner.tolist()}")
        if not (np.isfinite(self.cogging_step) and self.cogging_step >= 0):
            raise ParameterError(f"actuator effects: cogging_step must be >= 0 s, got {self.cogging_step!r}")
        freeze_arrays(self)

    @property
    def active(self) -> bool:
        """True when some drive has backlash or cogging."""
        return bool(np.any(self.half_gap > 0) or np.any(self.cogging_amplitude != 0))

    def for_joints(self, joint_names) -> "ActuatorEffects":
        """The same effects in another joint order (a support's plant).

        Parameters
        ----------
        joint_names : sequence of str
            A permutation of :attr:`joint_names`.

        Returns
        -------
        ActuatorEffects
        """
        names = tuple(joint_names)
        if sorted(names) != sorted(self.joint_names):
            raise ParameterError(f"actuator effects: joints {list(names)} are not a permutation of "
                                 f"{list(self.joint_names)}")
        at = [self.joint_names.index(j) for j in names]
        return ActuatorEffects(joint_names=names, half_gap=self.half_gap[at], corner=self.corner[at],
                               cogging_amplitude=self.cogging_amplitude[at],
                               cogging_wavenumber=self.cogging_wavenumber[at], cogging_step=self.cogging_step)

    def spring_torque(self, j: int, actuator, deflection: Any, rate: Any, ops: Any = np) -> Any:
        """τ_s = T(z(δ)) + b z'(δ) δ' of drive ``j`` [N m] (module docstring).

        Parameters
        ----------
        j : int
            The drive's index in :attr:`joint_names`.
        actuator : compliantctl.legs.actuators.JointActuator
            Its actuator (the curve or tangent stiffness k, the damping b).
        deflection : float or casadi expression
            δ = θm − r·θ [rad].
        rate : float or casadi expression
            The damped deflection rate θm' − r̄·θ' [rad/s].
        ops : module, optional
            ``numpy`` or ``casadi``.

        Returns
        -------
        float or casadi expression
            τ_s [N m].
        """
        if actuator.tangent_at_equilibrium:
            segments, breaks = actuator.curve.stiffnesses, tuple(float(p) for p in actuator.curve.break_deflections)
        else:
            segments, breaks = (actuator.stiffness,), ()
        gap = (float(self.half_gap[j]), float(self.corner[j])) if self.half_gap[j] > 0 else None
        elastic, contact = gap_curve_torque(deflection, segments, breaks, gap, ops)
        return elastic + actuator.damping * contact * rate

    def deflection(self, j: int, actuator, spring_torque: Any) -> Any:
        """The static total deflection δ with T(z(δ)) = τ_s of drive ``j``: the inverse of :meth:`spring_torque` at rest.

        δ = z⁻¹(T⁻¹(τ_s)) (:func:`~compliantctl.parts.backlash.dead_zone_inverse` of the actuator's
        own :meth:`~compliantctl.legs.actuators.JointActuator.deflection_at`): beyond the corner
        the gap-free deflection plus the half gap h in the torque's direction; through zero torque
        it crosses the gap smoothly (steeply: dδ/dτ_s ≈ 2(h/ε)²/k there).

        Parameters
        ----------
        j : int
            The drive's index in :attr:`joint_names`.
        actuator : compliantctl.legs.actuators.JointActuator
            Its actuator (the curve or tangent stiffness k).
        spring_torque : float or ndarray
            τ_s [N m].

        Returns
        -------
        float or ndarray
            δ = θm − r·θ [rad], the shape of ``spring_torque``.
        """
        return dead_zone_inverse(actuator.deflection_at(spring_torque), float(self.half_gap[j]), float(self.corner[j]))

    def cogging(self, theta_m: Any, theta_m_dot: Any, ops: Any = np) -> Any:
        """τ_c (n,) of every drive on its motor [N m] (module docstring).

        Parameters
        ----------
        theta_m : ndarray or casadi expression, shape (n,)
            Motor angles θm, joint side [rad].
        theta_m_dot : ndarray or casadi expression, shape (n,)
            Motor rates θm' [rad/s].
        ops : module, optional
            ``numpy`` or ``casadi``.

        Returns
        -------
        ndarray or casadi expression, shape (n,)
            A sin(k θm), averaged over :attr:`cogging_step` when it is positive [N m].
        """
        amplitude, wavenumber = self.cogging_amplitude, self.cogging_wavenumber
        if ops is not np:  # casadi: constant columns (numpy's arrays would broadcast into object arrays)
            amplitude, wavenumber = ops.DM(amplitude), ops.DM(wavenumber)
        return cogging_torque(theta_m, theta_m_dot, amplitude, wavenumber,
                              self.cogging_step if self.cogging_step > 0 else None, ops)

    def key(self) -> tuple:
        """Every number of the effects (a generated code's cache key).

        Returns
        -------
        tuple
        """
        return (self.joint_names, self.half_gap.tolist(), self.corner.tolist(), self.cogging_amplitude.tolist(),
                self.cogging_wavenumber.tolist(), float(self.cogging_step))
