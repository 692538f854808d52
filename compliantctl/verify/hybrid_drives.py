"""The verification engine's drive effects for the hybrid simulator: supply, current limit, motor friction.

The hybrid simulator's :class:`~compliantctl.legs.nonlinear.LegsDynamics` has each drive's
spring (with the harmonic drive's stiffness curve), the motor with back-EMF and viscous
friction, and the voltage (or torque) command. The engine's other drive effects that a walk
must be honest about are added here as a map of the commands, from the engine's own per-drive
data (:func:`~compliantctl.verify.engine.nonlinear_plant.nonlinear_plant`'s
:class:`~compliantctl.verify.engine.nonlinear_plant.DriveLaw`: supply voltage, peak current,
Coulomb friction F_c = |N| (motor static friction + gearbox starting torque) and the tanh
regularisation velocity the engine chooses for the step) and the engine's formulas
(:mod:`compliantctl.verify.engine.dynamics`, voltage model without inductance)::

    V_a = clip(V, −V_sup, V_sup)                       (voltage saturation)
    i   = clip((V_a − N K_b θm') / R_m, −i_pk, i_pk)   (current limit)
    T_m = N K_t i − F_c tanh(θm' / v_s)                 (motor torque, Coulomb friction)

returned as the voltage V_eq = (T_m + N² K_t K_b / R_m θm') / (N K_t / R_m) that gives the same
T_m through ``LegsDynamics``' voltage drive (a torque drive: T_m itself, the current limit on
T_m / N K_t). Viscous motor friction is already in ``LegsDynamics`` (B_mm). The law is
:mod:`compliantctl.hybrid.drive_law` (the compiled hybrid chunks evaluate it in C with
:attr:`DriveEffects.law_parameters`).

The gearbox backlash (the smoothed dead zone in each spring's deflection) and the motor cogging
(averaged over the step with ``cogging_average``) act in the springs and on the motors
(:attr:`DriveEffects.actuator_effects`, :mod:`compliantctl.legs.actuator_effects`, from the
engine's own :class:`~compliantctl.verify.engine.nonlinear_plant.SpringLaw` half gaps and corners
and :class:`~compliantctl.verify.engine.nonlinear_plant.DriveLaw` cogging amplitudes and wave
numbers): the hybrid simulator passes them to every support mode.

The winding inductance (the engine's ``inductance`` switch, on by default): each voltage drive's
winding current is a state of the hybrid run, L i' = V_a − R_m i − N K_b θm', with T_m =
N K_t clip(i, ±i_pk) − F_c tanh(θm'/v_s) and the current projected onto ±i_pk after each step,
as the engine's ``voltage_inductance`` model (:func:`~compliantctl.hybrid.drive_law.winding_commands`;
:attr:`DriveEffects.windings`, :attr:`DriveEffects.inductance`); the simulator integrates its
linear part exactly (:mod:`compliantctl.hybrid.exponential_rk4`). Switched off, the current is
quasi-static, i = (V − N K_b θm')/R_m, as above.

Not included (listed by :attr:`DriveEffects.left_out`): the stick–slip friction model (the tanh law
is used instead).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..hybrid.drive_law import DRIVE_LAW_ROWS, equivalent_commands, motor_torques
from ..legs.actuator_effects import ActuatorEffects
from ..legs.model import LegsModel
from .engine.nonlinear_plant import nonlinear_plant
from .scenarios.scenario import NonlinearOptions

__all__ = ["DriveEffects", "drive_effects"]


@dataclass(frozen=True, eq=False)
class DriveEffects:
    """The commands the drives' equations see for given commands (module docstring), per drive in joint order.

    Attributes
    ----------
    joint_names : tuple of str
        The drives' joints (the order of every array).
    electrical : {"voltage", "torque"}
    supply_voltage, peak_current : ndarray, shape (n,)
        [V], [A] (inf: no limit).
    torque_constant, back_emf_constant, resistance : ndarray, shape (n,)
        N K_t [N m/A], N K_b [V s/rad], R_m [Ω], joint side.
    coulomb_torque, friction_velocity : ndarray, shape (n,)
        F_c [N m] and v_s [rad/s] of the tanh friction law.
    included, left_out : tuple of str
        The effects applied and the engine's effects not in the hybrid run.
    actuator_effects : ActuatorEffects or None
        The gearbox backlash and the motor cogging the springs and motors see (None: neither).
    inductance : ndarray, shape (n,)
        L of each winding [H] (0: the quasi-static current; default all 0).
    """

    joint_names: tuple[str, ...]
    electrical: str
    supply_voltage: np.ndarray
    peak_current: np.ndarray
    torque_constant: np.ndarray
    back_emf_constant: np.ndarray
    resistance: np.ndarray
    coulomb_torque: np.ndarray
    friction_velocity: np.ndarray
    included: tuple[str, ...]
    left_out: tuple[str, ...]
    actuator_effects: ActuatorEffects | None = None
    inductance: np.ndarray | None = None

    @property
    def windings(self) -> bool:
        """True when the winding currents are states of the run (a voltage drive, every L > 0)."""
        return self.electrical == "voltage" and bool(np.all(self.inductance > 0))

    def currents(self, commands: np.ndarray, theta_m_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The quasi-static winding currents, and where the supply and the current limit clip.

        With :attr:`windings` the run's currents are its states (``HybridRun.currents``); the
        flags here are still the commands' (the supply) and these currents' (the limit).

        Parameters
        ----------
        commands : ndarray, shape (..., n)
            Voltages [V] (or motor torques [N m] for a torque drive), absolute.
        theta_m_dot : ndarray, shape (..., n)
            Motor rates θm' (reflected to the joint) [rad/s].

        Returns
        -------
        current : ndarray, shape (..., n)
            i [A], within ± the peak current.
        voltage_saturated, current_limited : ndarray of bool, shape (..., n)
            Where the command exceeds the supply, and where the current reaches the limit
            (dimensionless flags).
        """
        u = np.asarray(commands, dtype=float)
        w = np.asarray(theta_m_dot, dtype=float)
        if self.electrical == "torque":
            saturated = np.zeros(u.shape, dtype=bool)
            current = u / self.torque_constant
        else:
            saturated = np.abs(u) > self.supply_voltage
            volts = np.clip(u, -self.supply_voltage, self.supply_voltage)
            current = (volts - self.back_emf_constant * w) / self.resistance
        limited = np.abs(current) >= self.peak_current
        return np.clip(current, -self.peak_current, self.peak_current), saturated, limited

    @property
    def law_parameters(self) -> np.ndarray:
        """The drive law's parameters (8, n), rows :data:`compliantctl.hybrid.drive_law.DRIVE_LAW_ROWS`.

        Returns
        -------
        ndarray, shape (8, n)
            V_sup [V], i_pk [A], N K_t [N m/A], N K_b [V s/rad], R_m [Ω], F_c [N m], v_s [rad/s], L [H]
            (what the compiled hybrid chunks evaluate the same law with).
        """
        return np.vstack([getattr(self, row) for row in DRIVE_LAW_ROWS])

    def motor_torques(self, commands: np.ndarray, theta_m_dot: np.ndarray) -> np.ndarray:
        """T_m = N K_t i − F_c tanh(θm' / v_s) with every effect [N m], joint side.

        Parameters
        ----------
        commands : ndarray, shape (..., n)
            Voltages [V] (or motor torques [N m] for a torque drive), absolute.
        theta_m_dot : ndarray, shape (..., n)
            Motor rates θm' [rad/s].

        Returns
        -------
        ndarray, shape (..., n)
        """
        return motor_torques(np.asarray(commands, dtype=float), np.asarray(theta_m_dot, dtype=float),
                             self.law_parameters, torque_drive=self.electrical == "torque")

    def __call__(self, commands: np.ndarray, theta_m_dot: np.ndarray) -> np.ndarray:
        """The commands that give, through ``LegsDynamics``, the motor torques of :meth:`motor_torques`.

        Parameters
        ----------
        commands : ndarray, shape (n,)
            Voltages [V] or torques [N m], joint order.
        theta_m_dot : ndarray, shape (n,)
            Motor rates [rad/s].

        Returns
        -------
        ndarray, shape (n,)
            Equivalent voltages [V] (or torques [N m]).
        """
        return equivalent_commands(np.asarray(commands, dtype=float), np.asarray(theta_m_dot, dtype=float),
                                   self._law, torque_drive=self.electrical == "torque")

    def __post_init__(self) -> None:
        if self.inductance is None:
            object.__setattr__(self, "inductance", np.zeros(len(self.joint_names)))
        object.__setattr__(self, "_law", self.law_parameters)


def drive_effects(model: LegsModel, options: NonlinearOptions, step: float) -> DriveEffects:
    """The drive effects of ``model`` the scenario's ``options`` switch on, for the RK4 step ``step``.

    Parameters
    ----------
    model : LegsModel
        The legs (their drives' catalog data).
    options : NonlinearOptions
        The scenario's effects (voltage saturation, current limit, friction, backlash, cogging,
        inductance: their switches).
    step : float
        The hybrid simulator's step h [s] (the tanh friction velocity v_s = 2 h F_c / J_m, the
        engine's rule; the step the cogging torque is averaged over with ``cogging_average``).

    Returns
    -------
    DriveEffects
    """
    # the engine's friction data with its tanh regularisation for this step (the hybrid simulator's law)
    plant = nonlinear_plant(model, replace(options, friction_model="tanh"), step=step)
    laws = plant.drives
    arr = lambda attr: np.array([float(getattr(d, attr)) for d in laws])  # noqa: E731
    included, left_out = [], []
    for name, on in (("voltage saturation", options.voltage_saturation and model.electrical != "torque"),
                     ("current limit", options.current_limit), ("motor Coulomb friction (tanh)", options.friction)):
        (included if on else left_out).append(name if on else f"{name} (switched off)")
    included += ["gearbox stiffness curve (LegsDynamics)", "motor viscous friction and back-EMF (LegsDynamics)"]
    names = tuple(model.joint_names)
    gaps = {law.name: (law.half_gap, law.corner) for law in plant.springs}
    cogging = {d.name: (d.cogging_amplitude, d.cogging_wavenumber) for d in laws}
    effects = ActuatorEffects(
        joint_names=names, half_gap=[gaps.get(j, (0.0, 0.0))[0] for j in names],
        corner=[gaps.get(j, (0.0, 0.0))[1] for j in names],
        cogging_amplitude=[cogging[j][0] for j in names], cogging_wavenumber=[cogging[j][1] for j in names],
        cogging_step=step if options.cogging_average else 0.0)
    for name, on, present in (("gearbox backlash (smoothed dead zone)", options.backlash, np.any(effects.half_gap > 0)),
                              ("motor cogging" + (" (averaged over the step)" if options.cogging_average else ""),
                               options.cogging, np.any(effects.cogging_amplitude != 0))):
        if on and present:
            included.append(name)
        elif not on:
            left_out.append(f"{name} (switched off)")
    inductance = np.zeros(len(laws))
    if options.inductance and model.electrical == "voltage" and all(d.inductance > 0 for d in laws):
        inductance = arr("inductance")
        included.append("winding inductance (current states, exponential RK4)")
    elif not options.inductance and model.electrical == "voltage":
        left_out.append("winding inductance (switched off: quasi-static current)")
    if options.friction and options.friction_model == "stick_slip":
        left_out.append("stick-slip friction (the tanh law is used)")
    return DriveEffects(joint_names=tuple(model.joint_names), electrical=model.electrical if model.electrical == "torque"
                        else "voltage", supply_voltage=arr("supply_voltage"), peak_current=arr("peak_current"),
                        torque_constant=arr("torque_constant"), back_emf_constant=arr("back_emf_constant"),
                        resistance=arr("resistance"), coulomb_torque=arr("coulomb_torque"),
                        friction_velocity=arr("friction_velocity"), included=tuple(included),
                        left_out=tuple(left_out), actuator_effects=effects if effects.active else None,
                        inductance=inductance)
