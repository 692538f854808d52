"""Nonlinear dynamics of the legs with their drives (Pinocchio path), the reference the linear
model is checked against and the fallback of the fast simulator.

Joint side, welded stance sole (seed 2.37 with λ of the stance foot eliminated by Pinocchio's
``constraintDynamics``)::

    M_1(θ) θ'' + n(θ, θ') = τ,   τ = Rᵀ τ_s + τ_L − b ∘ θ'
    τ_s,j = φ_j((θm − R θ)_j) + B_j (θm' − R θ')_j             (spring torque, 2.42–2.43)
    J_m θm'' + B_mm θm' + τ_s = T_m                               (2.44)
    T_m = u (torque) or T_m = (N K_t / R_m)(V − N K_b θm') (voltage, 2.45)

with φ_j the spring's torque at a deflection (linear, or the harmonic drive's curve). In double
support the closing foot's wrench is eliminated by the Lagrange-multiplier projection (2.46)–(2.47)
in joint space, with a pseudo-inverse where the closure is redundant:

    θ'' = a_f − M_1⁻¹ J_2ᵀ (J_2 M_1⁻¹ J_2ᵀ)⁺ (J_2 a_f + γ_2)

(a_f: the welded chain's acceleration without the closing foot).

With :class:`~compliantctl.legs.actuator_effects.ActuatorEffects` (``effects``) the springs see
the gearbox backlash, τ_s,j = T_j(z_j(δ_j)) + B_j z_j'(δ_j) δ_j', and the motors their cogging,
J_m θm'' + B_mm θm' + τ_s + τ_c = T_m (the hybrid simulator's drives).
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from .actuator_effects import ActuatorEffects
from .actuators import damping_transmission_matrix, transmission_matrix
from .linearize import LegsParams
from .operating_point import OperatingPoint
from .support import Support, closure_jacobian, second_foot_drift, stance_basis, \
    welded_configuration

__all__ = ["LegsDynamics"]


class LegsDynamics:
    """Nonlinear joint + motor dynamics of a legs plant (Pinocchio).

    Parameters
    ----------
    params : LegsParams
    effects : ActuatorEffects, optional
        The drives' backlash and cogging (module docstring), any joint order; default none.
    """

    def __init__(self, params: LegsParams, *, effects: ActuatorEffects | None = None):
        if params.electrical == "voltage_inductance":
            raise ParameterError("LegsDynamics: the winding-current model is not covered; use torque or voltage")
        self.params = params
        self.engine = params.engine()
        self.support: Support = params.support
        self.actuators = params.actuators
        self.n = self.engine.n_joints
        self.transmission = transmission_matrix(params.actuators, params.joint_names)  # R
        self.damping_transmission = damping_transmission_matrix(params.actuators, params.joint_names)  # R̄
        drives = [a.drive for a in params.actuators]
        self._stiffness = np.array([a.stiffness for a in params.actuators])
        self._damping = np.array([a.damping for a in params.actuators])
        self._curved = [j for j, a in enumerate(params.actuators) if a.tangent_at_equilibrium]
        self._joint_damping = np.array([a.joint_damping for a in params.actuators])
        self._rotor_inertia = np.array([d.rotor_inertia for d in drives])
        self._viscous = np.array([d.viscous_damping for d in drives])
        self._voltage_gain = np.array([d.voltage_gain for d in drives])
        self._back_emf = np.array([d.back_emf_damping for d in drives])
        self.effects = effects.for_joints(params.joint_names) if effects is not None and effects.active else None

    # ------------------------------------------------------------------ parts
    def spring_torques(self, theta, theta_m, theta_dot, theta_m_dot) -> np.ndarray:
        """τ_s (n,) [N m] of every drive's spring.

        τ_s = φ(δ) + B (θm' − R̄ θ') with δ = θm − R θ (seed 2.42–2.43): φ linear, or the harmonic
        drive's stiffness curve where the actuator uses it, behind the gearbox backlash with effects
        (module docstring); R̄ = R unless a drive has a
        ``damping_coupling`` row (:func:`~compliantctl.legs.actuators.damping_transmission_matrix`).

        Parameters
        ----------
        theta : ndarray, shape (n,)
            Joint angles θ [rad], in the plant's joint order.
        theta_m : ndarray, shape (n,)
            Motor angles θm, reflected to the gearbox output [rad].
        theta_dot : ndarray, shape (n,)
            Joint velocities θ' [rad/s].
        theta_m_dot : ndarray, shape (n,)
            Motor velocities θm' [rad/s].

        Returns
        -------
        ndarray, shape (n,)
            Spring torques τ_s [N m], one per drive.
        """
        delta = theta_m - self.transmission @ theta
        rate = theta_m_dot - self.damping_transmission @ theta_dot
        if self.effects is not None:
            return np.array([self.effects.spring_torque(j, a, delta[j], rate[j]) for j, a in enumerate(self.actuators)])
        elastic = self._stiffness * delta
        for j in self._curved:
            elastic[j] = self.actuators[j].spring_torque(delta[j])
        return elastic + self._damping * rate

    def motor_torques(self, command: np.ndarray, theta_m_dot: np.ndarray) -> np.ndarray:
        """T_m (n,) [N m] from the commands (torques [N m] or voltages [V]).

        Parameters
        ----------
        command : ndarray, shape (n,)
            Motor torques T_m [N m] (``electrical = "torque"``) or drive voltages V [V].
        theta_m_dot : ndarray, shape (n,)
            Motor velocities θm' [rad/s] (the back-EMF of a voltage drive).

        Returns
        -------
        ndarray, shape (n,)
            T_m [N m]: the command itself, or (N K_t / R_m) V − (N² K_t K_b / R_m) θm' (2.45).
        """
        if self.params.electrical == "torque":
            return np.asarray(command, dtype=float)
        return self._voltage_gain * command - self._back_emf * theta_m_dot

    def holding_commands(self, op: OperatingPoint) -> np.ndarray:
        """The constant commands that hold the operating point (u_0 of the linear model).

        Parameters
        ----------
        op : OperatingPoint
            A static equilibrium of this plant (motors at rest).

        Returns
        -------
        ndarray, shape (n,)
            u_0: the motor torques that balance the springs [N m], or the voltages
            T_m R_m / (N K_t) [V] of a voltage drive (no back-EMF at rest).
        """
        if self.params.electrical == "torque":
            return np.array(op.motor_torques)
        return np.array(op.motor_torques) / np.array([a.drive.voltage_gain for a in self.actuators])

    # ------------------------------------------------------------------ dynamics
    def joint_accelerations(self, theta: np.ndarray, theta_dot: np.ndarray, tau: np.ndarray) -> np.ndarray:
        """θ'' (n,) for joint torques τ (n,) [N m] in the plant's support mode.

        Single support: the welded chain's forward dynamics; double support: the closing foot's
        wrench eliminated by the projection of the module docstring (2.46)–(2.47).

        Parameters
        ----------
        theta : ndarray, shape (n,)
            Joint angles θ [rad].
        theta_dot : ndarray, shape (n,)
            Joint velocities θ' [rad/s].
        tau : ndarray, shape (n,)
            Joint torques τ [N m] (springs, joint damping and loads together).

        Returns
        -------
        ndarray, shape (n,)
            Joint accelerations θ'' [rad/s^2].
        """
        eng, sup = self.engine, self.support
        q = welded_configuration(eng, theta, sup.stance_frame)
        n1 = stance_basis(eng, q, sup.stance_frame)
        acc = eng.welded_dynamics(q, n1 @ theta_dot, tau, sup.stance_frame)
        a_f = acc[eng.idx_v]
        if sup.closing_frame is None:
            return a_f
        m1 = n1.T @ eng.mass_matrix(q) @ n1
        j2 = closure_jacobian(eng, q, sup, n1)
        # drift of the closing foot including the welded base's acceleration at θ'' = 0
        gamma = second_foot_drift(eng, q, sup, n1, theta_dot)
        minv_j2t = np.linalg.solve(m1, j2.T)
        lam = np.linalg.pinv(j2 @ minv_j2t, rcond=1e-10) @ (j2 @ a_f + gamma)
        return a_f - minv_j2t @ lam

    def accelerations(self, theta, theta_m, theta_dot, theta_m_dot, command, load_torque=None):
        """(θ'', θm'') of the joints and motors (each (n,)).

        The equations of the module docstring: τ = Rᵀ τ_s − b ∘ θ' + τ_L on the joints,
        J_m θm'' = T_m − τ_s − B_mm θm' on the motors.

        Parameters
        ----------
        theta : ndarray, shape (n,)
            Joint angles θ [rad], in the plant's joint order.
        theta_m : ndarray, shape (n,)
            Motor angles θm, reflected to the gearbox output [rad].
        theta_dot : ndarray, shape (n,)
            Joint velocities θ' [rad/s].
        theta_m_dot : ndarray, shape (n,)
            Motor velocities θm' [rad/s].
        command : ndarray, shape (n,)
            Motor torques [N m] or drive voltages [V] (:meth:`motor_torques`), absolute.
        load_torque : ndarray, shape (n,), optional
            External joint torques τ_L [N m]; default none.

        Returns
        -------
        theta_ddot : ndarray, shape (n,)
            Joint accelerations θ'' [rad/s^2].
        theta_m_ddot : ndarray, shape (n,)
            Motor accelerations θm'' [rad/s^2].
        """
        spring = self.spring_torques(theta, theta_m, theta_dot, theta_m_dot)
        tau = self.transmission.T @ spring - self._joint_damping * theta_dot
        if load_torque is not None:
            tau = tau + load_torque
        theta_ddot = self.joint_accelerations(theta, theta_dot, tau)
        tm = self.motor_torques(command, theta_m_dot)
        if self.effects is not None:
            tm = tm - self.effects.cogging(theta_m, theta_m_dot)
        theta_m_ddot = (tm - spring - self._viscous * theta_m_dot) / self._rotor_inertia
        return theta_ddot, theta_m_ddot

    # ------------------------------------------------------------------ closure (double support)
    def close_chain(self, theta_guess: np.ndarray, independent: tuple[int, ...], target: tuple[np.ndarray, np.ndarray],
                    *, tol: float = 1e-13, max_iter: int = 30) -> np.ndarray:
        """Joint angles with the independent ones kept and the others closing the chain.

        Newton–Raphson (least squares where the closure is redundant) on the closing sole's
        placement error log(target⁻¹ · placement) (6,), so the result lies on the constraint manifold.

        Parameters
        ----------
        theta_guess : array (n,)
            Start [rad]; its ``independent`` entries are kept.
        independent : tuple of int
            Indices of the joints held fixed.
        target : (R, p)
            Placement of the closing sole in the stance-sole frame: rotation (3, 3) [-] and
            position (3,) [m].
        tol : float, optional
            Stop when the largest Newton step is under ``tol`` [rad].
        max_iter : int, optional
            Newton steps at most.

        Returns
        -------
        ndarray, shape (n,)
            Joint angles [rad]: ``theta_guess`` with the dependent joints moved. Not checked:
            after ``max_iter`` steps the last iterate is returned as it is.
        """
        eng, sup = self.engine, self.support
        pin = eng.pin
        theta = np.array(theta_guess, dtype=float)
        goal = pin.SE3(*target)
        dep = [i for i in range(self.n) if i not in independent]
        for _ in range(max_iter):
            q = welded_configuration(eng, theta, sup.stance_frame)
            err = pin.log6(goal.inverse() * pin.SE3(*eng.frame_placement(q, sup.closing_frame))).vector
            j2 = closure_jacobian(eng, q, sup, stance_basis(eng, q, sup.stance_frame))
            step = np.linalg.lstsq(j2[:, dep], -err, rcond=1e-10)[0]
            theta[dep] += step
            if np.max(np.abs(step)) < tol:
                break
        return theta
