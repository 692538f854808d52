"""Model-to-robot sign conventions (seed 2.50–2.51).

The multibody model measures every joint angle with the right-hand rule in the standard
(upright) configuration; on the robot the swing leg's encoders count the other way:

.. math::

    \\theta_R = W \\theta_{robot}, \\qquad W = \\begin{bmatrix} I_5 & 0 \\\\ 0 & -I_5 \\end{bmatrix}

(stance leg first). W is its own inverse, so θ_robot = W θ_R. Actuator polarities p_j = ±1 do
the same for the motor side: a positive robot command (and motor encoder count) turns the motor
p_j times the model's positive direction. :func:`robot_ss` applies both to a linear model so
its signals match the robot's sensors and actuators.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Mapping, Sequence

import numpy as np

from ..errors import ParameterError

__all__ = ["SignConvention", "swing_reversed", "robot_ss"]


@dataclass(frozen=True, kw_only=True)
class SignConvention:
    """Per-joint signs between the model and the robot.

    Parameters
    ----------
    joint_names : tuple of str
        Joints, in the model's order.
    joint_signs : tuple of float
        W's diagonal: θ_model = w_j θ_robot (±1).
    motor_polarities : tuple of float
        p_j: motor angle and command, θm_model = w_j p_j θm_robot (±1); the joint sign applies
        to the motor too since θm is reflected to the joint.
    """

    joint_names: tuple[str, ...]
    joint_signs: tuple[float, ...]
    motor_polarities: tuple[float, ...]

    def __post_init__(self) -> None:
        n = len(self.joint_names)
        for attr in ("joint_signs", "motor_polarities"):
            vals = tuple(float(v) for v in getattr(self, attr))
            if len(vals) != n or any(v not in (1.0, -1.0) for v in vals):
                raise ParameterError(f"sign convention {attr}: expected {n} values of +1 or -1, got {vals}")
            object.__setattr__(self, attr, vals)

    @property
    def w(self) -> np.ndarray:
        """W (n, n): θ_model = W θ_robot (and θ_robot = W θ_model)."""
        return np.diag(self.joint_signs)

    def joint_to_model(self, theta_robot: np.ndarray) -> np.ndarray:
        """θ_model = W θ_robot (2.50).

        Parameters
        ----------
        theta_robot : array_like, shape (n,)
            Joint angles as the robot's encoders count them [rad] (or their rates [rad/s]).

        Returns
        -------
        ndarray, shape (n,)
            The same in model signs [rad] (or [rad/s]).
        """
        return self.w @ np.asarray(theta_robot, dtype=float)

    def joint_to_robot(self, theta_model: np.ndarray) -> np.ndarray:
        """θ_robot = W θ_model (W⁻¹ = W).

        Parameters
        ----------
        theta_model : array_like, shape (n,)
            Joint angles in model signs [rad] (or their rates [rad/s]).

        Returns
        -------
        ndarray, shape (n,)
            The same as the robot's encoders count them [rad] (or [rad/s]).
        """
        return self.w @ np.asarray(theta_model, dtype=float)

    def motor_to_model(self, theta_m_robot: np.ndarray) -> np.ndarray:
        """θm_model = W P θm_robot.

        Parameters
        ----------
        theta_m_robot : array_like, shape (n,)
            Motor angles as the robot's motor encoders count them, reflected to the joint [rad].

        Returns
        -------
        ndarray, shape (n,)
            The same in model signs [rad].
        """
        return np.diag(self.joint_signs) @ np.diag(self.motor_polarities) @ np.asarray(theta_m_robot, dtype=float)

    def motor_to_robot(self, theta_m_model: np.ndarray) -> np.ndarray:
        """θm_robot = P W θm_model (both diagonal ±1: their own inverses).

        Parameters
        ----------
        theta_m_model : array_like, shape (n,)
            Motor angles in model signs, reflected to the joint [rad].

        Returns
        -------
        ndarray, shape (n,)
            The same as the robot's motor encoders count them [rad].
        """
        return np.diag(self.motor_polarities) @ np.diag(self.joint_signs) @ np.asarray(theta_m_model, dtype=float)

    def signal_sign(self, name: str) -> float:
        """Robot/model sign of a named signal of a legs model (1 for frame, COM and ZMP signals).

        Parameters
        ----------
        name : str
            A signal name: ``theta_<joint>``, ``theta_m_<joint>`` (and their ``_dot``/``_ddot``),
            ``tau_m_<joint>``, ``V_<joint>``, ``i_<joint>``, ``tau_L_<joint>``, ``tau_<joint>``,
            ``delta_<joint>``, or any other (frames, COM, ZMP).

        Returns
        -------
        float
            ±1 [-]: w_j p_j for the motor side (motor angles, commands, currents), w_j for the
            joint side (joint angles, load and joint torques, deflections), 1 otherwise.
        """
        for j, joint in enumerate(self.joint_names):
            w, p = self.joint_signs[j], self.motor_polarities[j]
            if name in (f"theta_m_{joint}", f"theta_m_{joint}_dot", f"theta_m_{joint}_ddot", f"tau_m_{joint}",
                        f"V_{joint}", f"i_{joint}"):
                return w * p
            if name in (f"theta_{joint}", f"theta_{joint}_dot", f"theta_{joint}_ddot", f"tau_L_{joint}",
                        f"tau_{joint}", f"delta_{joint}"):
                return w
        return 1.0


def swing_reversed(joint_names: Sequence[str], swing_joints: Sequence[str],
                   motor_polarities: Mapping[str, float] | None = None) -> SignConvention:
    """The deliverable's W: swing-leg joints reversed, stance joints as modelled (2.51).

    Parameters
    ----------
    joint_names : sequence of str
        Joints, in the model's order.
    swing_joints : sequence of str
        The joints whose robot encoders count the other way (w_j = −1).
    motor_polarities : mapping of str to float, optional
        p_j = ±1 by joint (default +1 for every joint).

    Returns
    -------
    SignConvention

    Raises
    ------
    ParameterError
        A swing joint or polarity names an unknown joint, or a polarity is not ±1.
    """
    unknown = [j for j in list(swing_joints) + list(motor_polarities or {}) if j not in joint_names]
    if unknown:
        raise ParameterError(f"sign convention: unknown joint(s) {unknown}; joints are {list(joint_names)}")
    pol = motor_polarities or {}
    return SignConvention(joint_names=tuple(joint_names),
                          joint_signs=tuple(-1.0 if j in swing_joints else 1.0 for j in joint_names),
                          motor_polarities=tuple(float(pol.get(j, 1.0)) for j in joint_names))


def robot_ss(system: control.StateSpace, signs: SignConvention) -> control.StateSpace:
    """The model in robot signs: y_robot = S_y y_model, u_model = S_u u_robot (states unchanged).

    Parameters
    ----------
    system : control.StateSpace
        A named legs model (``model.ss(outputs=...)``).
    signs : SignConvention

    Returns
    -------
    control.StateSpace
        Same names; every joint-related input and output multiplied by its sign.
    """
    import control  # python-control on first use: reading a legs plant file (compliantctl plants) stays light
    su = np.diag([signs.signal_sign(u) for u in system.input_labels])
    sy = np.diag([signs.signal_sign(y) for y in system.output_labels])
    return control.ss(system.A, system.B @ su, sy @ system.C, sy @ system.D @ su, states=system.state_labels,
                      inputs=system.input_labels, outputs=system.output_labels, name=system.name, dt=system.dt)
