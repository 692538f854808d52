"""Assembly of a :class:`DiscreteController` from a regulator and an observer.

See :mod:`compliantctl.synthesis.controller` for the equations. The controller's input
order is ``sensors`` then ``ref_<reference>``; its outputs are the controlled inputs of the
design model (the commands).
"""

from __future__ import annotations

from typing import Any

import control
import numpy as np

from ..errors import DesignError
from .controller import ESTIMATE_PREFIX, INTEGRAL_PREFIX, REFERENCE_PREFIX, DiscreteController
from .discretize import DELAY_STATE_PREFIX
from .lqr import LQRDesign, select_inputs
from .servo import ServoDesign, output_rows

__all__ = ["assemble_controller", "FORMS"]

#: Estimator forms: current x̂[k|k] (gain M) or predictor x̂[k|k-1] (gain L = A M).
FORMS = ("current", "predictor")


def assemble_controller(sys_d: control.StateSpace, regulator: LQRDesign | ServoDesign, observer: Any, *,
                        form: str | None = None, name: str = "controller") -> DiscreteController:
    """Complete output-feedback controller: measurements + references in, commands out.

    Parameters
    ----------
    sys_d : control.StateSpace
        Discrete design model (the one the regulator and the observer were designed on;
        with ``u_prev_*`` states when a computation delay was augmented).
    regulator : LQRDesign or ServoDesign
        State feedback (and integral gain and feedforward for a ServoDesign).
    observer : KalmanDesign or ObserverDesign
        Provides ``L`` (predictor gain, shape (n, p)), ``M`` (current/filter gain or None),
        ``sensors`` (p output names) and ``form``.
    form : {"current", "predictor"}, optional
        Estimator form; default the observer's own ``form``.
    name : str, optional
        Name of the controller system.

    Returns
    -------
    DiscreteController

    Examples
    --------
    >>> import compliantctl
    >>> from compliantctl.synthesis import discretize, kalman, servo_lqr
    >>> plant = discretize(compliantctl.load_plant("plants/ccub-knee.toml"), 1e-3, delay_steps=1)
    >>> servo = servo_lqr(plant, {"theta_L": 1e5, "theta_m": 10.0}, {"V_m": 1e-2}, inputs=["V_m"],
    ...                   references=["theta_L"], integral={"theta_L": 1e6})
    >>> kf = kalman(plant, sensors=["theta_m"], process_noise={"V_m": 0.01, "tau_L": 1.0},
    ...             measurement_noise={"theta_m": 1e-8})
    >>> ctrl = assemble_controller(plant, servo, kf)
    >>> ctrl.inputs, ctrl.outputs, ctrl.delay_steps
    (('theta_m', 'ref_theta_L'), ('V_m',), 1)
    """
    if isinstance(regulator, ServoDesign):
        k, ki, f = regulator.K, regulator.Ki, regulator.feedforward
        refs, integ, cmd_names = regulator.references, regulator.integral_outputs, regulator.inputs
    else:
        k = regulator.K
        cmd_names = regulator.inputs
        ki, f = np.zeros((k.shape[0], 0)), np.zeros((k.shape[0], 0))
        refs, integ = (), ()
    states = tuple(sys_d.state_labels)
    if tuple(regulator.states) != states:
        raise DesignError("regulator and design model disagree on the states: "
                          f"{list(regulator.states)} vs {list(states)}")
    sensors = tuple(observer.sensors)
    form = form or observer.form
    if form not in FORMS:
        raise DesignError(f"estimator form {form!r} unknown; expected one of {FORMS}")
    idx = select_inputs(sys_d, list(cmd_names), None)
    a = np.array(sys_d.A, dtype=float)
    bu = np.array(sys_d.B, dtype=float)[:, idx]
    cs, dsu = output_rows(sys_d, sensors, idx)
    n, m, p, nr, ni = a.shape[0], bu.shape[1], len(sensors), len(refs), len(integ)
    L = np.array(observer.L, dtype=float).reshape(n, p)
    ts = float(sys_d.dt)

    # integrator input: measured output if it is a sensor, else its estimate
    e_y = np.zeros((ni, p))
    c_est = np.zeros((ni, n))
    e_r = np.zeros((ni, nr))
    for j, o in enumerate(integ):
        e_r[j, refs.index(o)] = 1.0
        if o in sensors:
            e_y[j, sensors.index(o)] = 1.0
        else:
            c_row, d_row = output_rows(sys_d, [o], idx)
            if np.any(d_row != 0):
                raise DesignError(f"integral action on {o!r}: it is not measured and the commands feed through "
                                  f"to it; measure it (add it to the sensors) or integrate another output")
            c_est[j] = c_row[0]

    if form == "predictor":
        bl = bu - L @ dsu
        a_x = a - L @ cs - bl @ k
        ac = np.block([[a_x, -bl @ ki], [ts * c_est, np.eye(ni)]])
        bc = np.block([[L, bl @ f], [ts * e_y, -ts * e_r]])
        cc = np.hstack([-k, -ki])
        dc = np.hstack([np.zeros((m, p)), f])
    else:
        if observer.M is None:
            raise DesignError("the observer has no current-form gain M; use form='predictor'")
        if np.any(np.abs(dsu) > 0):
            bad = [s for s, row in zip(sensors, dsu) if np.any(row != 0)]
            raise DesignError(f"current-form estimator needs sensors without feedthrough from the commands; "
                              f"{bad} have it (use form='predictor' or a delay_steps=1 model)")
        M = np.array(observer.M, dtype=float).reshape(n, p)
        imc = np.eye(n) - M @ cs
        # x̂[k|k] = imc x̄ + M y ; u = -K x̂[k|k] - Ki xi + F r ; x̄+ = A x̄ + B u + L (y - C x̄)
        # (the last equals A x̂[k|k] + B u when L = A M, and keeps the correlated-noise term otherwise)
        a_x = a - L @ cs - bu @ k @ imc
        ac = np.block([[a_x, -bu @ ki], [ts * c_est @ imc, np.eye(ni)]])
        bc = np.block([[L - bu @ k @ M, bu @ f], [ts * (e_y + c_est @ M), -ts * e_r]])
        cc = np.hstack([-k @ imc, -ki])
        dc = np.hstack([-k @ M, f])
    delay = int(any(s.startswith(DELAY_STATE_PREFIX) for s in states))
    c_states = tuple(ESTIMATE_PREFIX + s for s in states) + tuple(INTEGRAL_PREFIX + o for o in integ)
    c_inputs = sensors + tuple(REFERENCE_PREFIX + r for r in refs)
    return DiscreteController(Ts=ts, A=ac, B=bc, C=cc, D=dc, states=c_states, inputs=c_inputs,
                              outputs=tuple(cmd_names), delay_steps=delay, form=form, name=name)
