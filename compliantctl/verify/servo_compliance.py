"""How much the servos let the motors yield: the drives' stiffness with the motor side under the gain file's servo.

A drive's gear spring k_s (its tangent at the spring torque) sits between the link and the
motor, and the motor is held by the servo, not by the ground: under a change Δτ_s of the spring
torque the motor moves by Z_m⁻¹ Δτ_s, with the motor side's dynamic stiffness (drive space, the
links held)

.. math::

    Z_m(j\\omega) = \\mathrm{diag}\\big(J_m s^2 + (B_{mm} + N^2 K_t K_b / R_m)\\, s\\big)
      - \\mathrm{diag}(g_V)\\, G_m(e^{j\\omega T_s})\\, e^{-j\\omega T_s (d + 1/2)}, \\qquad s = j\\omega

(J_m, B_mm the rotor's reflected inertia and damping, the back-EMF's damping with a voltage drive,
g_V = N K_t / R_m the torque per volt — 1 with torque commands —, G_m the controller's transfer
from the motor-angle measurements to its commands, d its computation delay in samples and half a
sample for the hold). The drive is then the spring in series with it,
K_s,eff = (diag(1/k_s) + Z_m⁻¹)⁻¹, and the joints' stiffness K_j = Rᵀ K_s,eff R. The servo's
integrators make Z_m infinite at zero frequency (K_s,eff = k_s there: the motors held) and the
rotors' inertia makes it large at high frequency; in between the servo's proportional stiffness
is of the gear's order (on the cCub walk's per-joint servo: |K_s,eff| / k_s falls to 0.49–0.58
between 0.5 and 5 Hz for the harmonic drives, 0.96 for the series-elastic ankle pitches).

The joint encoders are left out of G_m: what the servos see of a sole's turn is the links'
deflection, micro-radians against a 14-bit joint encoder's 3.8e-4 rad count.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import ParameterError
from ..legs.actuators import transmission_matrix

__all__ = ["motor_side_impedance", "servo_joint_stiffness", "DEFAULT_BAND"]

#: Frequencies over which a sole's turn takes the softest of the chain's stiffness [Hz].
DEFAULT_BAND = tuple(float(f) for f in np.geomspace(0.05, 200.0, 9))


def motor_side_impedance(controller, motor_rows: Sequence[int], params, frequency: float) -> np.ndarray:
    """Z_m(jω) (module docstring): each drive's motor-side stiffness under the servo, the links held.

    Parameters
    ----------
    controller : DiscreteController
        Its first inputs are its measurements; ``motor_rows[i]`` is drive ``i``'s motor-angle
        measurement among them (or −1: not measured). Its outputs are the drives' commands in
        the plant's joint order [V or N m].
    motor_rows : sequence of int, length n
        As above.
    params : compliantctl.legs.linearize.LegsParams
        The legs (their drives; ``electrical`` "torque" for torque commands).
    frequency : float
        f [Hz] (> 0).

    Returns
    -------
    ndarray of complex, shape (n, n)
        [N m/rad] in drive space: the spring torque per radian of motor angle.
    """
    if not frequency > 0:
        raise ParameterError(f"motor-side impedance: frequency {frequency!r} Hz; expected > 0")
    drives = [a.drive for a in params.actuators]
    n = len(drives)
    a, b = np.asarray(controller.A, float), np.asarray(controller.B, float)
    c, d = np.asarray(controller.C, float), np.asarray(controller.D, float)
    if c.shape[0] != n or len(motor_rows) != n:
        raise ParameterError(f"motor-side impedance: {c.shape[0]} controller outputs and {len(motor_rows)} motor "
                             f"measurements for {n} drives")
    w = 2 * np.pi * float(frequency)
    ts = float(controller.Ts)
    z = np.exp(1j * w * ts)
    voltage = params.electrical != "torque"
    gain = np.array([dr.voltage_gain if voltage else 1.0 for dr in drives])
    damping = np.array([dr.viscous_damping + (dr.back_emf_damping if voltage else 0.0) for dr in drives])
    inertia = np.array([dr.rotor_inertia for dr in drives])
    cols = [r for r in motor_rows if r >= 0]
    g = np.zeros((n, n), dtype=complex)
    if cols:
        resolvent = np.linalg.solve(z * np.eye(a.shape[0]) - a, b[:, cols]) if a.size else np.zeros((0, len(cols)))
        block = (c @ resolvent if a.size else 0.0) + d[:, cols]
        g[:, [i for i, r in enumerate(motor_rows) if r >= 0]] = block
    g *= np.exp(-1j * w * ts * (int(controller.delay_steps) + 0.5))
    s = 1j * w
    return np.diag(inertia * s ** 2 + damping * s) - gain[:, None] * g


def servo_joint_stiffness(controller, motor_rows: Sequence[int], params, spring_torques,
                          frequency: float, *, impedance: np.ndarray | None = None) -> np.ndarray:
    """K_j(jω) = Rᵀ (diag(1/k_s) + Z_m⁻¹)⁻¹ R: the joints' stiffness with the motors under the servo.

    Parameters
    ----------
    controller : DiscreteController
        As :func:`motor_side_impedance`.
    motor_rows : sequence of int, length n
        As :func:`motor_side_impedance` [-].
    params : compliantctl.legs.linearize.LegsParams
        As :func:`motor_side_impedance`.
    spring_torques : array_like, shape (n,)
        Each drive's spring torque [N m] (its gear's tangent stiffness there).
    frequency : float
        f [Hz] (> 0).
    impedance : ndarray of complex, shape (n, n), optional
        Z_m(jω) already computed at ``frequency`` [N m/rad] (it does not depend on the torques).

    Returns
    -------
    ndarray of complex, shape (n, n)
        [N m/rad], joint space.
    """
    names = tuple(params.joint_names)
    tau = np.asarray(spring_torques, dtype=float)
    k = np.array([act.stiffness_at(float(t)) for act, t in zip(params.actuators, tau)])
    zm = motor_side_impedance(controller, motor_rows, params, frequency) if impedance is None else impedance
    drive = np.linalg.inv(np.diag(1.0 / k) + np.linalg.inv(zm))
    r = transmission_matrix(params.actuators, names)
    return r.T @ drive @ r
