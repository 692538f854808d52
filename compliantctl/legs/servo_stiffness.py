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

G_m is the controller's response to its measurements times their sensitivity S to the motor
angles with the links held (:func:`motor_sensitivity` for encoders, :func:`model_sensitivity` from
the linear legs model for any measurement: a sole's force/torque sensor feels the spring torques,
the joint encoders and the centre of mass nothing). The joint encoders' share of a turn — the links'
deflection, micro-radians against a 14-bit joint encoder's 3.8e-4 rad count — is left out.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..errors import ParameterError
from .actuators import transmission_matrix
from .closure_stiffness import closure_stiffness_matrix, joint_stiffness_matrix, motion_stiffness_of, shear_stiffness_of

__all__ = ["motor_side_impedance", "servo_joint_stiffness", "motor_sensitivity", "model_sensitivity",
           "twist_stiffness_series", "closure_stiffness_series", "DEFAULT_BAND"]

#: Frequencies over which a sole's turn takes the softest of the chain's stiffness [Hz].
DEFAULT_BAND = tuple(float(f) for f in np.geomspace(0.05, 200.0, 9))


def motor_side_impedance(controller, sensitivity, params, frequency: float, *, feedthrough=None) -> np.ndarray:
    """Z_m(jω) (module docstring): each drive's motor-side stiffness under the servo, the links held.

    Parameters
    ----------
    controller : DiscreteController
        Its first n_y inputs are its measurements; its outputs the drives' commands in the plant's
        joint order [V or N m].
    sensitivity : array_like, shape (n_y, n)
        S: each measurement's change per radian of each drive's motor angle with the links held
        [its unit per rad] — a motor encoder's row a unit vector, a joint encoder's or the centre
        of mass's zero, a sole's force/torque sensor's the spring torques' share
        (:func:`model_sensitivity`).
    params : compliantctl.legs.linearize.LegsParams
        The legs (their drives; ``electrical`` "torque" for torque commands).
    frequency : float
        f [Hz] (> 0).
    feedthrough : array_like, shape (n_y, n), optional
        D_y: each measurement's change per command [its unit per V or N m] (the sensor feels the
        command at once); the loop y = S θm + D_y u, u = G y is closed at ω.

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
    sens = np.asarray(sensitivity, dtype=float)
    ny = sens.shape[0] if sens.ndim == 2 else -1
    if c.shape[0] != n or sens.ndim != 2 or sens.shape[1] != n or ny > d.shape[1]:
        raise ParameterError(f"motor-side impedance: {c.shape[0]} controller outputs, a sensitivity of shape "
                             f"{sens.shape} and {d.shape[1]} controller inputs for {n} drives; expected {n} outputs "
                             f"and (n_y, {n}) with n_y at most the inputs")
    w = 2 * np.pi * float(frequency)
    ts = float(controller.Ts)
    z = np.exp(1j * w * ts)
    voltage = params.electrical != "torque"
    gain = np.array([dr.voltage_gain if voltage else 1.0 for dr in drives])
    damping = np.array([dr.viscous_damping + (dr.back_emf_damping if voltage else 0.0) for dr in drives])
    inertia = np.array([dr.rotor_inertia for dr in drives])
    # the controller's response to its measurements at ω, with its delay and half a sample of hold
    response = d[:, :ny].astype(complex)
    if a.size:
        response = response + c @ np.linalg.solve(z * np.eye(a.shape[0]) - a, b[:, :ny])
    response *= np.exp(-1j * w * ts * (int(controller.delay_steps) + 0.5))
    if feedthrough is None:
        g = response @ sens
    else:
        ff = np.asarray(feedthrough, dtype=float)
        if ff.shape != (ny, n):
            raise ParameterError(f"motor-side impedance: feedthrough of shape {ff.shape}; expected ({ny}, {n})")
        g = np.linalg.solve(np.eye(n) - response @ ff, response @ sens)
    s = 1j * w
    return np.diag(inertia * s ** 2 + damping * s) - gain[:, None] * g


def motor_sensitivity(motor_rows: Sequence[int], measurements: int) -> np.ndarray:
    """S for a servo that measures motor encoders (and joint encoders, which a held link leaves still).

    Parameters
    ----------
    motor_rows : sequence of int, length n
        Each drive's motor-angle measurement among the controller's inputs (−1: not measured) [-].
    measurements : int
        n_y [-].

    Returns
    -------
    ndarray, shape (n_y, n)
        [-]: ones where a measurement is a drive's motor angle.
    """
    sens = np.zeros((int(measurements), len(motor_rows)))
    for i, row in enumerate(motor_rows):
        if row >= 0:
            sens[row, i] = 1.0
    return sens


def model_sensitivity(model, measurements: Sequence[str]) -> tuple[np.ndarray, np.ndarray]:
    """S and D_y of a controller's measurements from the linear legs model's output rows (links held).

    Each measurement y = c·x + d·u of the model (:meth:`~compliantctl.plants.model.CompliantModel.signals`);
    with the links (the independent coordinates) held only its motor-angle columns ``theta_m_<joint>``
    move it, and its command columns are the feedthrough.

    Parameters
    ----------
    model : LegsModel
        The model the controller measures (its states ``theta_m_<joint>`` per drive).
    measurements : sequence of str
        The controller's measurements, in its input order.

    Returns
    -------
    sensitivity : ndarray, shape (n_y, n)
        [its unit per rad].
    feedthrough : ndarray, shape (n_y, n)
        [its unit per V or N m].
    """
    names = tuple(model.params.joint_names)
    states = list(model.state_names)
    missing = [j for j in names if f"theta_m_{j}" not in states]
    if missing:
        raise ParameterError(f"model sensitivity: the model has no motor-angle state for {missing}")
    cols = [states.index(f"theta_m_{j}") for j in names]
    rows = model.signals(tuple(measurements))
    ncmd = len(model.command_names)
    if ncmd != len(names):
        raise ParameterError(f"model sensitivity: {ncmd} commands for {len(names)} drives")
    sens = np.array([np.asarray(rows[m].c, float)[cols] for m in measurements])
    feed = np.array([np.asarray(rows[m].d, float)[:ncmd] for m in measurements])
    return sens, feed


def servo_joint_stiffness(controller, sensitivity, params, spring_torques, frequency: float, *,
                          feedthrough=None) -> np.ndarray:
    """K_j(jω) = Rᵀ (diag(1/k_s) + Z_m⁻¹)⁻¹ R: the joints' stiffness with the motors under the servo.

    Parameters
    ----------
    controller : DiscreteController
        As :func:`motor_side_impedance`.
    sensitivity : array_like, shape (n_y, n)
        S, as :func:`motor_side_impedance` [its unit per rad].
    params : compliantctl.legs.linearize.LegsParams
        As :func:`motor_side_impedance`.
    spring_torques : array_like, shape (n,)
        Each drive's spring torque [N m] (its gear's tangent stiffness there).
    frequency : float
        f [Hz] (> 0).
    feedthrough : array_like, shape (n_y, n), optional
        D_y, as :func:`motor_side_impedance` [its unit per V or N m].

    Returns
    -------
    ndarray of complex, shape (n, n)
        [N m/rad], joint space.
    """
    zm = motor_side_impedance(controller, sensitivity, params, frequency, feedthrough=feedthrough)
    return _in_series(_spring_compliance(params, spring_torques), np.linalg.inv(zm),
                      transmission_matrix(params.actuators, tuple(params.joint_names)))


def _spring_compliance(params, spring_torques) -> np.ndarray:
    """1/k_s of each drive's gear at its spring torque [rad/(N m)]."""
    tau = np.asarray(spring_torques, dtype=float)
    return np.array([1.0 / act.stiffness_at(float(t)) for act, t in zip(params.actuators, tau)])


def _in_series(spring_compliance, motor_compliance, transmission) -> np.ndarray:
    """K_j = Rᵀ (diag(1/k_s) + Z_m⁻¹)⁻¹ R [N m/rad] from the two compliances in drive space (Z_m⁻¹ one or a stack)."""
    return transmission.T @ np.linalg.inv(np.diag(spring_compliance) + motor_compliance) @ transmission


def closure_stiffness_series(torque_maps, spring_torques, params, screws, *, servo=None, band=DEFAULT_BAND,
                             stride: int = 4) -> tuple[np.ndarray, np.ndarray]:
    """The closing sole's shear stiffness and its stiffness against given motions along a run.

    (:func:`compliantctl.legs.closure_stiffness.sole_shear_stiffness`,
    :func:`~compliantctl.legs.closure_stiffness.sole_motion_stiffness`.) With a servo each is the
    least magnitude over ``band``, taken for each quantity alone.

    Parameters
    ----------
    torque_maps : array_like, shape (N, n, 6)
        T at each sample [N m per N, N m per N m].
    spring_torques : array_like, shape (N, n)
        Each drive's spring torque there [N m] (its gear's tangent stiffness).
    params : compliantctl.legs.linearize.LegsParams
        The legs (their actuators, drives, electrical model).
    screws : array_like, shape (m, 6) or (N, m, 6)
        Unit motions [v; ω] of the closing sole [m per unit, rad per unit] (the same at every
        sample, or one set per sample).
    servo : tuple (DiscreteController, ndarray, ndarray or None), optional
        (SI) The servo, its measurements' sensitivity S to the motor angles and their feedthrough D_y
        (:func:`motor_side_impedance`): the motors then yield under it; without it the motors are
        held (the gears alone).
    band : sequence of float, optional
        Frequencies [Hz] (default 0.05 … 200 Hz, 9 points).
    stride : int, optional
        With a servo, the stiffness is computed every ``stride`` samples and interpolated between [-].

    Returns
    -------
    shear : ndarray, shape (N,)
        K_t [N/m] (``inf`` where T is rank-deficient).
    motion : ndarray, shape (N, m)
        K_s per screw [N/m, N m/rad] (``inf`` there too).
    """
    maps = np.asarray(torque_maps, dtype=float)
    torques = np.asarray(spring_torques, dtype=float)
    names = tuple(params.joint_names)
    n = maps.shape[0]
    if torques.shape[0] != n:
        raise ParameterError(f"closure stiffness: {n} torque maps and {torques.shape[0]} rows of spring torques")
    motions = np.asarray(screws, dtype=float)
    if motions.ndim == 2:
        motions = np.broadcast_to(motions, (n,) + motions.shape)
    if motions.ndim != 3 or motions.shape[0] != n or motions.shape[2] != 6:
        raise ParameterError(f"closure stiffness: screws of shape {np.shape(screws)}; expected (m, 6) or ({n}, m, 6)")
    if servo is None:
        picked = np.arange(n)
        joints = (joint_stiffness_matrix(params.actuators, names, torques[k]) for k in picked)
    else:
        controller, sens, feed = servo
        picked = np.unique(np.append(np.arange(0, n, max(int(stride), 1)), n - 1))
        # Z_m⁻¹ does not depend on the torques: once per frequency; the gears' compliance once per sample
        motor = np.array([np.linalg.inv(motor_side_impedance(controller, sens, params, f, feedthrough=feed))
                          for f in band])
        r = transmission_matrix(params.actuators, names)
        joints = (_in_series(_spring_compliance(params, torques[k]), motor, r) for k in picked)
    shear = np.empty(len(picked))
    motion = np.empty((len(picked), motions.shape[1]))
    for i, (k, kj) in enumerate(zip(picked, joints)):
        stiff = closure_stiffness_matrix(maps[k], kj)     # C⁻¹ once per sample, every frequency at once
        shear[i] = shear_stiffness_of(stiff)
        motion[i] = motion_stiffness_of(stiff, motions[k])
    if servo is None:
        return shear, motion
    return _between(picked, shear, n), np.column_stack([_between(picked, col, n) for col in motion.T]) \
        if motion.shape[1] else np.zeros((n, 0))


def _between(picked: np.ndarray, values: np.ndarray, n: int) -> np.ndarray:
    """Values at the picked samples, linear between (inf where a picked value is: rigid there)."""
    finite = np.isfinite(values)
    out = np.interp(np.arange(n), picked[finite], values[finite]) if np.any(finite) else np.full(n, np.inf)
    out[picked[~finite]] = np.inf
    return out


def twist_stiffness_series(torque_maps, spring_torques, params, *, servo=None, band=DEFAULT_BAND,
                           stride: int = 4) -> np.ndarray:
    """K_yaw of the closing sole along a run (:func:`compliantctl.legs.closure_stiffness.sole_twist_stiffness`).

    Parameters
    ----------
    torque_maps : array_like, shape (N, n, 6)
        T at each sample [N m per N, N m per N m].
    spring_torques : array_like, shape (N, n)
        Each drive's spring torque there [N m] (its gear's tangent stiffness).
    params : compliantctl.legs.linearize.LegsParams
        The legs (their actuators, drives, electrical model).
    servo : tuple (DiscreteController, ndarray, ndarray or None), optional
        (SI) The servo, its measurements' sensitivity S to the motor angles and their feedthrough D_y
        (:func:`motor_side_impedance`): the motors then yield under it and K_yaw is the least
        magnitude over ``band``; without it the motors are held (the gears alone).
    band : sequence of float, optional
        Frequencies [Hz] (default 0.05 … 200 Hz, 9 points).
    stride : int, optional
        With a servo, K_yaw is computed every ``stride`` samples and interpolated between [-].

    Returns
    -------
    ndarray, shape (N,)
        [N m/rad] (``inf`` where T is rank-deficient).
    """
    return closure_stiffness_series(torque_maps, spring_torques, params, np.eye(6)[5:], servo=servo, band=band,
                                    stride=stride)[1][:, 0]
