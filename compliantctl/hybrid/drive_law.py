"""The drives' supply, current limit and Coulomb friction as the command the legs' equations see.

One law, written once for numpy and for CasADi (``ops``), so the Python path
(:class:`compliantctl.verify.hybrid_drives.DriveEffects`) and the compiled chunks
(:mod:`compliantctl.hybrid.compiled_modes`) evaluate the same formulas (the verification
engine's voltage model without inductance, :mod:`compliantctl.verify.engine.dynamics`)::

    V_a = clip(V, −V_sup, V_sup)                       (voltage saturation)
    i   = clip((V_a − N K_b θm') / R_m, −i_pk, i_pk)   (current limit)
    T_m = N K_t i − F_c tanh(θm' / v_s)                 (motor torque, Coulomb friction)
    V_eq = (T_m + (N K_t / R_m) N K_b θm') / (N K_t / R_m)

V_eq gives T_m through :class:`~compliantctl.legs.nonlinear.LegsDynamics`' voltage drive; a
torque drive takes T_m itself (i = u / N K_t, limited). The parameters V_sup = i_pk = ∞,
F_c = 0, N K_t = R_m = v_s = 1, N K_b = 0 make the law the identity (exactly, in floating point).

**Winding currents as states** (:func:`winding_commands`, the engine's ``voltage_inductance``
model): with the inductance L > 0 the current i is a state, L i' = V_a − R_m i − N K_b θm', and
the motor torque is T_m = N K_t clip(i, −i_pk, i_pk) − F_c tanh(θm' / v_s), returned as the same
V_eq; the current state itself is projected onto [−i_pk, i_pk] after every step (the amplifier's
current regulator holds it at the limit, as the engine does). The equation's linear part
−(R_m/L) i (:func:`winding_decay`) is integrated exactly by :func:`compliantctl.hybrid.exponential_rk4.exponential_rk4`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["DRIVE_LAW_ROWS", "motor_torques", "equivalent_commands", "identity_parameters", "winding_commands",
           "winding_forcing", "winding_decay", "quasi_static_currents", "limited_currents"]

#: The rows of a drive-law parameter array (8, n), each per drive in joint order, joint side
#: (``inductance`` [H]: used only when the currents are states).
DRIVE_LAW_ROWS = ("supply_voltage", "peak_current", "torque_constant", "back_emf_constant", "resistance",
                  "coulomb_torque", "friction_velocity", "inductance")


def identity_parameters(n: int) -> np.ndarray:
    """Parameters (8, n) for which :func:`equivalent_commands` returns the commands unchanged.

    Parameters
    ----------
    n : int
        Number of drives.

    Returns
    -------
    ndarray, shape (8, n)
        Rows :data:`DRIVE_LAW_ROWS`: V_sup = i_pk = inf, N K_t = 1, N K_b = 0, R_m = 1, F_c = 0, v_s = 1,
        L = 0.
    """
    return np.array([[np.inf] * n, [np.inf] * n, [1.0] * n, [0.0] * n, [1.0] * n, [0.0] * n, [1.0] * n, [0.0] * n])


def motor_torques(commands, theta_m_dot, parameters, *, torque_drive: bool, ops=np):
    """T_m = N K_t i − F_c tanh(θm' / v_s) with the supply and the current limit (module docstring) [N m].

    Parameters
    ----------
    commands : ndarray or casadi expression, shape (n,)
        Voltages [V] (torque drive: motor torques [N m]).
    theta_m_dot : ndarray or casadi expression, shape (n,)
        Motor rates reflected to the joint [rad/s].
    parameters : sequence of 7 or 8 arrays or expressions, each (n,)
        :data:`DRIVE_LAW_ROWS`: V_sup [V], i_pk [A], N K_t [N m/A], N K_b [V s/rad], R_m [Ω],
        F_c [N m], v_s [rad/s] (L [H] unused here).
    torque_drive : bool
        The command is a motor torque (no supply, no back-EMF).
    ops : module
        ``numpy`` or ``casadi`` (``fmin``, ``fmax``, ``tanh``).

    Returns
    -------
    ndarray or casadi expression, shape (n,)
        Motor torques, joint side [N m].
    """
    v_sup, i_pk, kt, kb, r, fc, vs, *_ = parameters
    if torque_drive:
        current = commands / kt
    else:
        volts = _supplied(commands, v_sup, ops)
        current = (volts - kb * theta_m_dot) / r
    current = ops.fmin(ops.fmax(current, -i_pk), i_pk)
    return kt * current - fc * ops.tanh(theta_m_dot / vs)


def equivalent_commands(commands, theta_m_dot, parameters, *, torque_drive: bool, ops=np):
    """The commands that give :func:`motor_torques` through ``LegsDynamics`` (module docstring).

    Parameters
    ----------
    commands : ndarray or casadi expression, shape (n,)
        Voltages [V] (torque drive: motor torques [N m]), as :func:`motor_torques`.
    theta_m_dot : ndarray or casadi expression, shape (n,)
        Motor rates reflected to the joint [rad/s].
    parameters : sequence of 7 or 8 arrays or expressions, each (n,)
        :data:`DRIVE_LAW_ROWS` [V, A, N m/A, V s/rad, Ω, N m, rad/s, H], as :func:`motor_torques`.
    torque_drive : bool
        The command is a motor torque.
    ops : module
        ``numpy`` or ``casadi``.

    Returns
    -------
    ndarray or casadi expression, shape (n,)
        Equivalent voltages V_eq [V] (torque drive: the motor torques [N m]).
    """
    torque = motor_torques(commands, theta_m_dot, parameters, torque_drive=torque_drive, ops=ops)
    if torque_drive:
        return torque
    _, _, kt, kb, r, *_ = parameters
    gain = kt / r
    return (torque + gain * kb * theta_m_dot) / gain


def winding_commands(commands, theta_m_dot, current, parameters, ops=np):
    """V_eq and the current's rate i' with the winding current a state (module docstring).

    .. math::

        L i' = \\mathrm{clip}(V, \\pm V_{sup}) - R_m i - N K_b \\theta_m', \\qquad
        T_m = N K_t\\, \\mathrm{clip}(i, \\pm i_{pk}) - F_c \\tanh(\\theta_m' / v_s)

    Parameters
    ----------
    commands : ndarray or casadi expression, shape (n,)
        Voltages V [V] (a voltage drive only).
    theta_m_dot : ndarray or casadi expression, shape (n,)
        Motor rates reflected to the joint [rad/s].
    current : ndarray or casadi expression, shape (n,)
        The winding currents i [A] (joint side: the current that makes N K_t i).
    parameters : sequence of 8 arrays or expressions, each (n,)
        :data:`DRIVE_LAW_ROWS` [V, A, N m/A, V s/rad, Ω, N m, rad/s, H]; L > 0.
    ops : module
        ``numpy`` or ``casadi``.

    Returns
    -------
    commands_seen : ndarray or casadi expression, shape (n,)
        The voltages V_eq [V] that give T_m through ``LegsDynamics``' voltage drive.
    current_rate : ndarray or casadi expression, shape (n,)
        i' [A/s].
    """
    v_sup, i_pk, kt, kb, r, fc, vs, inductance = parameters
    volts = _supplied(commands, v_sup, ops)
    torque = kt * ops.fmin(ops.fmax(current, -i_pk), i_pk) - fc * ops.tanh(theta_m_dot / vs)
    gain = kt / r
    return (torque + gain * kb * theta_m_dot) / gain, (volts - r * current - kb * theta_m_dot) / inductance


def winding_forcing(commands, theta_m_dot, parameters, ops=np):
    """N = (clip(V, ±V_sup) − N K_b θm') / L [A/s]: the current's rate without its decay, i' = N − (R_m/L) i.

    Parameters
    ----------
    commands : ndarray or casadi expression, shape (n,)
        Voltages [V].
    theta_m_dot : ndarray or casadi expression, shape (n,)
        Motor rates reflected to the joint [rad/s].
    parameters : sequence of 8 arrays or expressions, each (n,)
        :data:`DRIVE_LAW_ROWS`.
    ops : module
        ``numpy`` or ``casadi``.

    Returns
    -------
    ndarray or casadi expression, shape (n,)
        [A/s].
    """
    v_sup, kb, inductance = parameters[0], parameters[3], parameters[7]
    return (_supplied(commands, v_sup, ops) - kb * theta_m_dot) / inductance


def winding_decay(parameters):
    """R_m / L of each winding [1/s]: the exact part of the current's equation.

    Parameters
    ----------
    parameters : sequence of 8 arrays or expressions, each (n,)
        :data:`DRIVE_LAW_ROWS`.

    Returns
    -------
    ndarray or casadi expression, shape (n,)
        [1/s].
    """
    return parameters[4] / parameters[7]


def quasi_static_currents(commands, theta_m_dot, parameters):
    """i = clip((clip(V, ±V_sup) − N K_b θm') / R_m, ±i_pk): the current with L → 0 [A] (a run's first current).

    Parameters
    ----------
    commands : ndarray, shape (n,)
        Voltages [V].
    theta_m_dot : ndarray, shape (n,)
        Motor rates [rad/s].
    parameters : ndarray, shape (8, n)
        :data:`DRIVE_LAW_ROWS`.

    Returns
    -------
    ndarray, shape (n,)
        [A].
    """
    kb, r = parameters[3], parameters[4]
    return limited_currents((_supplied(commands, parameters[0], np) - kb * theta_m_dot) / r, parameters)


def limited_currents(current, parameters, ops=np):
    """The current states projected onto [−i_pk, i_pk] (after each step: the amplifier's current regulator) [A].

    Parameters
    ----------
    current : ndarray or casadi expression, shape (n,)
        [A].
    parameters : sequence of 8 arrays or expressions, each (n,)
        :data:`DRIVE_LAW_ROWS`.
    ops : module
        ``numpy`` or ``casadi``.

    Returns
    -------
    ndarray or casadi expression, shape (n,)
        [A].
    """
    i_pk = parameters[1]
    return ops.fmin(ops.fmax(current, -i_pk), i_pk)


def _supplied(commands, v_sup, ops):
    """The commanded voltages inside the supply, clip(V, ±V_sup) [V]."""
    return ops.fmin(ops.fmax(commands, -v_sup), v_sup)
