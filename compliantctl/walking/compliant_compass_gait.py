"""The compass gait with a series-elastic hip actuator: its own limit cycle in the extended state.

A motor at the hip drives, through its gearbox and a torsional spring K, the swing leg against
the stance leg. The motor side is reduced to the joint (the catalog's reflection, J_m = N²
(J_rotor + J_gear_input), B_m = N² c_m) and its coordinate :math:`\\theta_m` is measured like the
inter-leg angle :math:`\\theta_{sw} - \\theta_{st}`; the spring's torque on the swing leg is
:math:`\\tau_s = K(\\theta_m - (\\theta_{sw} - \\theta_{st}))`, its reaction on the stance leg.
As in the reduced flexible-joint model (Spong 1987), the rotor's kinetic energy is
:math:`\\tfrac12 J_m \\dot\\theta_m^2` (the stator's own rotation neglected against N):

.. math::

    M(\\theta)\\ddot\\theta + N\\dot\\theta + g(\\theta) = S\\,\\tau_s,\\qquad
    J_m\\ddot\\theta_m + B_m\\dot\\theta_m + \\tau_s = \\tau_m.

At heel strike the legs' velocities jump as the passive walker's; the motor's do not (the
spring transmits no impulse: this is why the compliance protects the gearbox). The exchange of
support relabels the motor like the legs: the inter-leg angle changes sign, so
:math:`(\\theta_m, \\dot\\theta_m)^+ = -(\\theta_m, \\dot\\theta_m)^-` with the motor physically
continuous. With no motor command (:math:`\\tau_m = 0`) the actuator is a passive absorber at
the hip; :meth:`SeriesElasticCompassGait.fixed_point` finds the gait of the 6-state walker.

Limits (tested): K = 0, a free spring, leaves the legs the passive walker's (same fixed point,
period and eigenvalues, plus the motor's); J_m → ∞, a locked rotor, makes the spring a hip
spring of rest angle 0 between the legs. K → ∞ is not a regular limit: the motor keeps its
velocity through the impact while the legs' jump, so a stiff spring is struck at every heel
strike and rings at :math:`\\sqrt{K/J}` instead of becoming the rigid-drive walker.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import WalkerParameterError
from ..parts import Drive
from ..validation import check_scalar
from .compass_gait import CompassGait
from .poincare import GaitFixedPoint, HybridStep, find_fixed_point, integrate_step

__all__ = ["SeriesElasticCompassGait", "SERIES_ELASTIC_COMPASS_STATES"]

#: The state of the series-elastic compass gait, in this order [rad, rad, rad, rad/s, rad/s, rad/s].
SERIES_ELASTIC_COMPASS_STATES = ("theta_stance", "theta_swing", "theta_motor",
                                 "theta_stance_dot", "theta_swing_dot", "theta_motor_dot")
_LEGS = [0, 1, 3, 4]


@dataclass(frozen=True)
class SeriesElasticCompassGait:
    """A compass-gait walker whose hip holds a series-elastic actuator, SI units.

    Parameters
    ----------
    walker : CompassGait
        The legs, the hip mass and the slope.
    spring_stiffness : float
        K, the series spring [N m/rad], >= 0 (0: the spring is free).
    rotor_inertia : float
        J_m, the motor side reflected to the joint [kg m^2], > 0.
    rotor_damping : float, optional
        B_m, the motor side's viscous damping reflected to the joint [N m s/rad], >= 0.

    Raises
    ------
    WalkerParameterError
        If a value is negative, not finite, or the rotor inertia is 0.

    Examples
    --------
    >>> legs = CompassGait(5.0, 10.0, 0.5, 0.5, math.radians(3.0))
    >>> sea = SeriesElasticCompassGait(legs, spring_stiffness=400.0, rotor_inertia=0.14, rotor_damping=0.2)
    >>> sea.state_names[2]
    'theta_motor'
    """

    walker: CompassGait
    spring_stiffness: float
    rotor_inertia: float
    rotor_damping: float = 0.0

    def __post_init__(self) -> None:
        if not isinstance(self.walker, CompassGait):
            raise WalkerParameterError(f"series-elastic compass gait: walker must be a CompassGait, got {self.walker!r}")
        err = WalkerParameterError
        object.__setattr__(self, "spring_stiffness", check_scalar(
            "series-elastic hip spring_stiffness K", self.spring_stiffness, unit="N*m/rad", nonnegative=True, error=err))
        object.__setattr__(self, "rotor_inertia", check_scalar(
            "series-elastic hip rotor_inertia J_m", self.rotor_inertia, unit="kg*m^2", positive=True, error=err))
        object.__setattr__(self, "rotor_damping", check_scalar(
            "series-elastic hip rotor_damping B_m", self.rotor_damping, unit="N*m*s/rad", nonnegative=True, error=err))

    @classmethod
    def from_drive(cls, walker: CompassGait, drive: Drive, spring_stiffness: float) -> "SeriesElasticCompassGait":
        """The walker with a catalog drive (reflected to the joint) and a series spring at the hip.

        Parameters
        ----------
        walker : CompassGait
            The legs and the slope.
        drive : Drive
            Joint-side parameters, e.g. from :func:`compliantctl.parts.reflect`: its
            ``rotor_inertia`` [kg m^2] and ``viscous_damping`` [N m s/rad] (a torque-controlled
            amplifier at zero current adds no back-EMF damping).
        spring_stiffness : float
            K [N m/rad].

        Returns
        -------
        SeriesElasticCompassGait
        """
        return cls(walker, spring_stiffness, drive.rotor_inertia, drive.viscous_damping)

    # ------------------------------------------------------------------ the walker protocol
    @property
    def state_names(self) -> tuple[str, ...]:
        """The names of the state (:data:`SERIES_ELASTIC_COMPASS_STATES`)."""
        return SERIES_ELASTIC_COMPASS_STATES

    @property
    def default_step_size(self) -> float:
        """The Runge–Kutta step used unless told [s]: 5 ms, small against the spring's period."""
        return 5e-3

    @property
    def slope(self) -> float:
        """φ [rad], the walker's."""
        return self.walker.slope

    def spring_torque(self, state):
        """The spring's torque on the swing leg, τ_s = K (θ_m − (θ_sw − θ_st)).

        Parameters
        ----------
        state : array_like, shape (..., 6)
            The state [rad, rad/s].

        Returns
        -------
        float or ndarray
            τ_s [N m].
        """
        x = np.asarray(state)
        return self.spring_stiffness * (x[..., 2] - (x[..., 1] - x[..., 0]))

    def vector_field(self, state, motor_torque=0.0):
        """dx/dt, shape (..., 6) [rad/s, rad/s^2].

        Parameters
        ----------
        state : array_like, shape (..., 6)
            (θ_st, θ_sw, θ_m, θ'_st, θ'_sw, θ'_m) [rad, rad/s]; may be complex.
        motor_torque : float or array_like, optional
            τ_m, the motor's torque reflected to the joint [N m].

        Returns
        -------
        ndarray, shape (..., 6)
            (θ', θ'') [rad/s, rad/s^2].
        """
        x = np.asarray(state)
        tau = self.spring_torque(x)
        legs = self.walker.accelerations(x[..., _LEGS], tau)
        motor = (motor_torque - tau - self.rotor_damping * x[..., 5]) / self.rotor_inertia
        return np.concatenate([x[..., 3:6], legs, motor[..., None]], -1)

    def vector_field_and_jacobian(self, state, motor_torque: float = 0.0) -> tuple[np.ndarray, np.ndarray]:
        """f(x, τ_m) and A = ∂f/∂x (6, 6), from the legs' closed form and the spring's chain rule.

        Parameters
        ----------
        state : array_like, shape (6,)
            The state [rad, rad/s].
        motor_torque : float, optional
            τ_m [N m].

        Returns
        -------
        f : ndarray, shape (6,)
            [rad/s, rad/s^2].
        A : ndarray, shape (6, 6)
            [1/s, 1/s^2].
        """
        x = np.asarray(state, dtype=float)
        tau = float(self.spring_torque(x))
        legs = x[_LEGS]
        f_legs, a_legs = self.walker.vector_field_and_jacobian(legs, tau)
        b_legs = self.walker.input_matrix(legs)  # ∂(legs' f)/∂τ_s
        k, j = self.spring_stiffness, self.rotor_inertia
        d_tau = np.array([k, -k, k, 0.0, 0.0, 0.0])  # ∂τ_s/∂x
        a = np.zeros((6, 6))
        a[np.ix_(_LEGS, _LEGS)] = a_legs
        a[[0, 1, 3, 4]] += np.outer(b_legs, d_tau)
        a[2, 5] = 1.0
        a[5] = -d_tau / j
        a[5, 5] -= self.rotor_damping / j
        f = np.array([x[3], x[4], x[5], f_legs[2], f_legs[3], (motor_torque - tau - self.rotor_damping * x[5]) / j])
        return f, a

    def input_matrix(self, state) -> np.ndarray:
        """The input matrix B = ∂f/∂τ_m: the motor torque acts on the motor side only.

        Parameters
        ----------
        state : array_like, shape (6,)
            The state [rad, rad/s].

        Returns
        -------
        ndarray, shape (6,)
            B [rad/s^2 per N m].
        """
        return np.array([0.0, 0.0, 0.0, 0.0, 0.0, 1.0 / self.rotor_inertia])

    def guard(self, state) -> float:
        """The legs' heel-strike guard θ_st + θ_sw + 2φ.

        Parameters
        ----------
        state : array_like, shape (..., 6)
            The state [rad, rad/s].

        Returns
        -------
        float or ndarray
            The guard [rad].
        """
        return self.walker.guard(np.asarray(state)[..., _LEGS])

    def guard_gradient(self, state) -> np.ndarray:
        """The gradient of :meth:`guard`.

        Parameters
        ----------
        state : array_like, shape (6,)
            The state [rad, rad/s].

        Returns
        -------
        ndarray, shape (6,)
            ∂(guard)/∂x [-].
        """
        return np.array([1.0, 1.0, 0.0, 0.0, 0.0, 0.0])

    def guard_armed(self, state) -> bool:
        """Whether a zero of the guard is a heel strike (the swing foot ahead, θ_sw > θ_st).

        Parameters
        ----------
        state : array_like, shape (6,)
            The state [rad, rad/s].

        Returns
        -------
        bool
        """
        return self.walker.guard_armed(np.asarray(state)[_LEGS])

    def fall_reason(self, state) -> str:
        """Why ``state`` is a fall (the legs'), or "" if it is not.

        Parameters
        ----------
        state : array_like, shape (6,)
            The state [rad, rad/s].

        Returns
        -------
        str
        """
        return self.walker.fall_reason(np.asarray(state)[_LEGS])

    def impact(self, state) -> np.ndarray:
        """The post-impact state: the legs as the passive walker's, the motor relabelled, not jumping.

        Parameters
        ----------
        state : array_like, shape (6,)
            The state at heel strike [rad, rad/s]; may be complex.

        Returns
        -------
        ndarray, shape (6,)
            The state just after the impact [rad, rad/s].
        """
        x = np.asarray(state)
        legs = self.walker.impact(x[..., _LEGS])
        return np.array([legs[0], legs[1], -x[2], legs[2], legs[3], -x[5]])

    def step_length(self, state) -> float:
        """The distance between the feet at heel strike (the legs' :meth:`CompassGait.step_length`).

        Parameters
        ----------
        state : array_like, shape (6,)
            A state with both feet on the ground [rad, rad/s].

        Returns
        -------
        float
            The step length [m].
        """
        return self.walker.step_length(np.asarray(state)[_LEGS])

    def points(self, state) -> dict[str, np.ndarray]:
        """The points of the legs (:meth:`CompassGait.points`).

        Parameters
        ----------
        state : array_like, shape (..., 6)
            The state [rad, rad/s].

        Returns
        -------
        dict of str to ndarray, shape (..., 2)
            Positions [m] from the stance foot.
        """
        return self.walker.points(np.asarray(state)[..., :2])

    def step(self, state, *, step_size: float = 5e-3, variational: bool = False) -> HybridStep:
        """One step from the post-impact ``state`` (shape (6,)) [rad, rad/s].

        Parameters
        ----------
        state : array_like, shape (6,)
            Post-impact state [rad, rad/s].
        step_size : float, optional
            Runge–Kutta step [s] (small against the spring's period 2π √(J_m/K)).
        variational : bool, optional
            Also integrate the variational equation.

        Returns
        -------
        HybridStep
        """
        return integrate_step(self, state, step_size=step_size, variational=variational)

    def default_guess(self) -> np.ndarray:
        """The passive walker's default guess with the motor at rest and the spring relaxed.

        Returns
        -------
        ndarray, shape (6,)
            A post-impact state [rad, rad/s].
        """
        legs = self.walker.default_guess()
        return np.array([legs[0], legs[1], legs[1] - legs[0], legs[2], legs[3], 0.0])

    def fixed_point(self, guess=None, *, step_size: float = 5e-3, tolerance: float = 1e-10,
                    max_iterations: int = 25) -> GaitFixedPoint:
        """The period-one gait of the 6-state walker (Newton on its Poincaré map).

        Parameters
        ----------
        guess : array_like, shape (6,), optional
            Post-impact state near the gait [rad, rad/s]; default :meth:`default_guess`.
        step_size : float, optional
            Runge–Kutta step [s].
        tolerance : float, optional
            ‖P(x) − x‖∞ below which Newton stops [rad, rad/s].
        max_iterations : int, optional
            Newton iterations before giving up.

        Returns
        -------
        GaitFixedPoint
            ``state`` in the order of :data:`SERIES_ELASTIC_COMPASS_STATES`, ``period`` [s],
            ``step_length`` [m], the 6 x 6 ``jacobian`` and its ``eigenvalues``; ``converged``
            False with a reason if there is no gait.
        """
        start = self.default_guess() if guess is None else np.asarray(guess, dtype=float)
        return find_fixed_point(self, start, step_size=step_size, tolerance=tolerance, max_iterations=max_iterations)

    @property
    def spring_frequency(self) -> float:
        """√(K/J_m) [rad/s], the motor side on the spring with the legs held."""
        return math.sqrt(self.spring_stiffness / self.rotor_inertia)


