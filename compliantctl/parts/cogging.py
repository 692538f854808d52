"""The motor's cogging torque, periodic in the shaft angle, and its mean over an integration step.

``τ_c = A sin(k q_m)`` on the joint side: A = N T_pp / 2 (T_pp the catalog peak-to-peak cogging
torque, N the ratio), k = p N (p cogging periods per shaft revolution; the shaft turns N q_m).
At speed the cogging frequency k q_m' exceeds what a fixed step h resolves, and sampling the sine
at the integrator's stages would alias it into a spurious slow torque; the mean over the step
along the current motion q_m + q_m' s, |s| ≤ h/2, is::

    τ̄_c = A sin(k q_m) sinc(k q_m' h / 2),   sinc(a) = sin(a) / a

exact at rest and at low speed (the detents), smoothly vanishing where the cogging averages out
anyway. One formula for every engine (``numpy`` or ``casadi``): the verification engine
(:mod:`compliantctl.verify.engine.dynamics`) and the hybrid simulator's drives
(:mod:`compliantctl.legs.actuator_effects`) call :func:`cogging_torque`.
"""

from __future__ import annotations

from typing import Any

import numpy as np

__all__ = ["cogging_torque"]


def cogging_torque(angle: Any, rate: Any, amplitude: Any, wavenumber: Any, step: Any = None, ops: Any = np) -> Any:
    """τ_c = A sin(k q_m), or its mean over a step of ``step`` (module docstring) [N m].

    Parameters
    ----------
    angle : float, ndarray or casadi expression
        Motor angle q_m, reflected to the joint side [rad].
    rate : float, ndarray or casadi expression
        Motor rate q_m' [rad/s] (read only with ``step``).
    amplitude : float, ndarray or casadi expression
        A = N T_pp / 2 [N m], joint side.
    wavenumber : float, ndarray or casadi expression
        k = p N [1/rad] (cogging periods per joint-side radian).
    step : float or casadi expression, optional
        The integration step h [s]: the mean over the step, A sin(k q_m) sinc(k q_m' h / 2);
        None (default): the instantaneous torque.
    ops : module, optional
        ``numpy`` (default) or ``casadi`` (``sin``, ``fabs``, and ``if_else`` for casadi).

    Returns
    -------
    float, ndarray or casadi expression
        The cogging torque on the motor coordinate [N m] (it opposes the motor as friction does:
        J_m q_m'' = T_m − τ_f − τ_c − …).
    """
    torque = amplitude * ops.sin(wavenumber * angle)
    if step is None:
        return torque
    arg = 0.5 * wavenumber * rate * step
    small = ops.fabs(arg) < 1e-4
    if ops is np:
        safe = np.where(small, 1.0, arg)
        return torque * np.where(small, 1 - arg * arg / 6, np.sin(safe) / safe)
    return torque * ops.if_else(small, 1 - arg * arg / 6, ops.sin(arg) / arg)
