"""Coulomb-friction feedforward from a drive's reference velocity, as a motor voltage.

A drive with Coulomb friction F_c (joint side, :func:`compliantctl.verify.engine.nonlinear_plant.friction_torque`)
sticks where its reference reverses: the loop's error must build up the torque F_c before the
motor breaks away, and the release jolts the load. A friction feedforward adds the torque the
friction law takes at the reference's velocity, before the loop sees an error:

.. math::

    \\tau_{ff} = \\alpha F_c \\tanh(v_r / v_s), \\qquad V_{ff} = \\frac{R}{K_t} \\tau_{ff}

with v_r the REFERENCE motor velocity (known from the trajectory: no measured velocity is fed
back, so the term cannot chatter about zero), v_s the velocity scale over which it passes
through zero (the ``tanh`` friction law of the verify plant, ``τ_f = F_c tanh(q'_m/v_s)``), α ≤ 1
the fraction compensated (under-compensation keeps the drive's own damping), and R/K_t the
voltage of a steady current that makes the torque (R the winding's resistance, K_t the torque
constant referred to the joint, K_t,motor |N|). The back-EMF term K_t v_r is linear in the
velocity and belongs to the design model's inverse (:mod:`.trajectory_feedforward`), not here.
At rest (v_r = 0) the term is zero: it does not act on a cycle the friction makes with the loop
about a held posture (for that see the describing function of a relay with dither,
:func:`compliantctl.analysis.relay_dither_describing_function`).
"""

from __future__ import annotations

import math

import control
import numpy as np

from ..errors import DesignError
from .controller import ESTIMATE_PREFIX, REFERENCE_PREFIX, DiscreteController

__all__ = ["coulomb_friction_feedforward", "with_friction_feedforward", "FRICTION_REFERENCE_PREFIX",
           "FRICTION_VELOCITY_SCALE"]


def coulomb_friction_feedforward(reference_velocity: float | np.ndarray, coulomb_torque: float, *,
                                 velocity_scale: float, resistance: float, torque_constant: float,
                                 fraction: float = 1.0) -> float | np.ndarray:
    """The voltage that makes a fraction of the friction torque at the reference velocity (see the module).

    Parameters
    ----------
    reference_velocity : float or ndarray
        v_r, the drive's reference motor velocity referred to the joint [rad/s].
    coulomb_torque : float
        F_c, joint-side Coulomb friction [N m] (>= 0).
    velocity_scale : float
        v_s [rad/s] (> 0): the term is α F_c tanh(v_r/v_s), 76 % of α F_c at v_r = v_s.
    resistance : float
        R, the winding's terminal resistance [ohm] (> 0).
    torque_constant : float
        K_t referred to the joint, K_t,motor |N| [N m/A] (> 0).
    fraction : float
        α in [0, 1], the share of F_c compensated [-].

    Returns
    -------
    float or ndarray
        V_ff = (R/K_t) α F_c tanh(v_r/v_s) [V], the shape of ``reference_velocity``; its sign that of
        the velocity (the torque that moves the motor along the reference, in the direction the
        friction opposes).

    Raises
    ------
    DesignError
        For a negative or non-finite torque, a velocity scale, resistance or torque constant that is
        not positive and finite, a fraction outside [0, 1], or a velocity that is not finite.

    Examples
    --------
    >>> round(coulomb_friction_feedforward(1.0, 3.6, velocity_scale=1e-2, resistance=1.38, torque_constant=3.28), 4)
    1.5146
    """
    checks = (("coulomb_torque", coulomb_torque, coulomb_torque >= 0), ("velocity_scale", velocity_scale, velocity_scale > 0),
              ("resistance", resistance, resistance > 0), ("torque_constant", torque_constant, torque_constant > 0),
              ("fraction", fraction, 0.0 <= fraction <= 1.0))
    for name, value, ok in checks:
        if isinstance(value, bool) or not math.isfinite(value) or not ok:
            raise DesignError(f"friction feedforward: {name} = {value!r} is not valid; expected F_c >= 0 [N*m], "
                              "v_s, R, K_t > 0 and finite [rad/s, ohm, N*m/A], fraction in [0, 1]")
    v = np.asarray(reference_velocity, dtype=float)
    if not np.all(np.isfinite(v)):
        raise DesignError("friction feedforward: the reference velocity holds a value that is not finite [rad/s]")
    volts = resistance / torque_constant * fraction * coulomb_torque * np.tanh(v / velocity_scale)
    return float(volts) if volts.ndim == 0 else volts


#: Prefix of a friction feedforward's reference input: ``friction_r_ankle_pitch`` carries
#: tanh(v_r/v_s) of that joint's reference velocity (:data:`FRICTION_VELOCITY_SCALE`).
FRICTION_REFERENCE_PREFIX = "friction_"

#: v_s [rad/s] of the friction feedforward's smooth sign tanh(v_r/v_s): a pattern's reference velocity
#: passes it within a few milliseconds of a reversal (the dance's 0.2-0.5 rad/s^2 at its reversals: 20-50 ms).
FRICTION_VELOCITY_SCALE = 0.01


def with_friction_feedforward(controller: DiscreteController, sys_d: control.StateSpace,
                              volts: dict[str, tuple[str, float]]) -> DiscreteController:
    """``controller`` with a reference input per compensated drive that adds its friction voltage.

    The controller is linear; the friction law's nonlinearity lives in the reference it is given:
    the input ``friction_<joint>`` is s = tanh(v_r/v_s) of the joint's REFERENCE velocity (the scenario
    forms it from its trajectory, :data:`FRICTION_VELOCITY_SCALE`), and the command ``V_<joint>`` gets
    V_ff = g s with g = α F_c R/K_t (signed: the voltage that turns the motor along +v), i.e.
    :func:`coulomb_friction_feedforward`. The estimator is NOT told the added command: on the plant it
    goes into the friction the design model leaves out (model + V_ff − friction ≈ model), so the
    estimator's prediction x̄[k+1] = A x̂ + B u keeps the loop's own command.

    Parameters
    ----------
    controller : DiscreteController
        Assembled on ``sys_d`` (its first states the estimates of ``sys_d``'s states).
    sys_d : control.StateSpace
        The discrete design model.
    volts : dict of str to (str, float)
        Command name → (its reference input's name, g [V]).

    Returns
    -------
    DiscreteController
        Same states and outputs; inputs those of ``controller`` then the friction references.

    Raises
    ------
    DesignError
        For a command the controller does not output, or an estimator not assembled on ``sys_d``.
    """
    states = tuple(sys_d.state_labels)
    n = len(states)
    if tuple(controller.states[:n]) != tuple(ESTIMATE_PREFIX + s for s in states):
        raise DesignError("the friction feedforward needs the controller assembled on the design model "
                          "(its first states the estimates of the model's states)")
    cmds = list(controller.outputs)
    unknown = [c for c in volts if c not in cmds]
    if unknown:
        raise DesignError(f"the friction feedforward names commands {unknown} the controller does not output ({cmds})")
    names = tuple(REFERENCE_PREFIX + ref for ref, _ in volts.values())
    du = np.zeros((len(cmds), len(names)))
    for k, (cmd, (_, gain)) in enumerate(volts.items()):
        du[cmds.index(cmd), k] = gain
    bu = np.zeros((len(controller.states), len(names)))
    return DiscreteController(Ts=controller.Ts, A=np.asarray(controller.A), B=np.hstack([np.asarray(controller.B), bu]),
                              C=np.asarray(controller.C), D=np.hstack([np.asarray(controller.D), du]),
                              states=tuple(controller.states), inputs=tuple(controller.inputs) + names,
                              outputs=controller.outputs, delay_steps=controller.delay_steps, form=controller.form,
                              name=controller.name)
