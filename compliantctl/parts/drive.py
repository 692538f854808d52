"""A motor + gearbox unit reflected to the joint (gearbox output).

Reflection through the signed ratio N = θ_motor / θ_joint (seed, section 9):
J = N² (J_rotor + J_gear_input), c = N² c_m, torque constant N K_t, back-EMF N K_b,
voltage-drive damping N² K_t K_b / R_m.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from ..errors import ParameterError
from ..validation import check_scalar
from .gearbox import Gearbox
from .motor import Motor, Winding

__all__ = ["Drive", "reflect", "GEARBOX_FRICTIONS", "friction_torque"]

#: Which catalog torque of the gearbox sets its share of the drive's Coulomb (breakaway) friction:
#: ``"starting_torque"`` (input side, reflected with |N|: driving from the motor) or
#: ``"backdriving_torque"`` (output side, as it is: driving from the load, Table 2.3).
GEARBOX_FRICTIONS = ("starting_torque", "backdriving_torque")


@dataclass(frozen=True, kw_only=True)
class Drive:
    """Joint-side (reflected) parameters of one actuator, SI units.

    Parameters
    ----------
    name : str
        Short actuator name used in signal names (``"m"``, ``"m1"``...).
    rotor_inertia : float
        J_m, motor rotor plus gearbox input inertia reflected to the joint [kg m^2].
    viscous_damping : float
        B_mm, motor viscous damping reflected to the joint [N m s/rad].
    torque_constant : float
        N K_t, joint torque per ampere [N m/A] (signed with N).
    back_emf_constant : float
        N K_b, volts per joint rad/s [V s/rad] (signed with N).
    resistance : float
        R_m [ohm].
    inductance : float
        L_m [H].
    ratio : float
        Signed gear ratio N (1 for a direct drive).
    supply_voltage : float
        Amplifier supply, the voltage saturation [V] (inf if unknown).
    motor, gearbox : Motor, Gearbox or None
        Catalog parts, carried for the nonlinear verification (friction, cogging, backlash,
        limits); the linear builders ignore them.
    winding : str
        Winding letter of ``motor``.
    gearbox_friction : {"starting_torque", "backdriving_torque"}
        The gearbox torque that sets its share of the Coulomb friction (see :data:`GEARBOX_FRICTIONS`
        and :func:`friction_torque`); the linear
        builders ignore it.
    """

    name: str
    rotor_inertia: float
    viscous_damping: float = 0.0
    torque_constant: float = 1.0
    back_emf_constant: float = 1.0
    resistance: float = 1.0
    inductance: float = 0.0
    ratio: float = 1.0
    supply_voltage: float = float("inf")
    motor: Motor | None = None
    gearbox: Gearbox | None = None
    winding: str = ""
    gearbox_friction: str = "starting_torque"

    def __post_init__(self) -> None:
        w = f"drive {self.name!r}"
        if self.gearbox_friction not in GEARBOX_FRICTIONS:
            raise ParameterError(f"{w} gearbox_friction: expected one of {GEARBOX_FRICTIONS}, "
                                 f"got {self.gearbox_friction!r}")
        if self.gearbox_friction == "backdriving_torque" and self.gearbox is None:
            raise ParameterError(f"{w} gearbox_friction = 'backdriving_torque' needs a catalog gearbox "
                                 "(its no-load backdriving torque)")
        check_scalar(f"{w} rotor_inertia J_m", self.rotor_inertia, unit="kg*m^2", positive=True)
        check_scalar(f"{w} viscous_damping B_mm", self.viscous_damping, unit="N*m*s/rad", nonnegative=True)
        check_scalar(f"{w} torque_constant N*K_t", self.torque_constant, unit="N*m/A", nonzero=True)
        check_scalar(f"{w} back_emf_constant N*K_b", self.back_emf_constant, unit="V*s/rad", nonzero=True)
        check_scalar(f"{w} resistance R_m", self.resistance, unit="ohm", positive=True)
        check_scalar(f"{w} inductance L_m", self.inductance, unit="H", nonnegative=True)
        check_scalar(f"{w} ratio N", self.ratio, nonzero=True)
        if self.supply_voltage != float("inf"):
            check_scalar(f"{w} supply_voltage", self.supply_voltage, unit="V", positive=True)

    @property
    def back_emf_damping(self) -> float:
        """N² K_t K_b / R_m [N m s/rad]: damping added by a voltage drive with L_m ≈ 0 (2.4)."""
        return self.torque_constant * self.back_emf_constant / self.resistance

    @property
    def voltage_gain(self) -> float:
        """N K_t / R_m [N m/V]: stall torque per volt at the joint (2.4)."""
        return self.torque_constant / self.resistance

    @property
    def peak_torque(self) -> float:
        """Joint-side peak torque of the motor |N| T_peak [N m] (inf without catalog data)."""
        return abs(self.ratio) * self.motor.peak_torque if self.motor else float("inf")

    @property
    def peak_current(self) -> float:
        """Peak current of the winding [A] (inf without catalog data)."""
        return self.motor.winding(self.winding).peak_current if self.motor else float("inf")

    @property
    def continuous_current(self) -> tuple[float, str]:
        """Continuous current of the winding [A] and the catalog field it comes from.

        The winding's ``continuous_stall_current`` (the thermal limit at standstill) where the
        catalog gives it, else its ``rated_current`` (continuous at the rated point); ``(inf, "")``
        when the catalog gives neither or the drive has no catalog motor.

        Returns
        -------
        tuple of (float, str)
            The current [A] and ``"continuous_stall_current"``, ``"rated_current"`` or ``""``.
        """
        if self.motor is None:
            return float("inf"), ""
        w = self.motor.winding(self.winding)
        for name in ("continuous_stall_current", "rated_current"):
            if math.isfinite(getattr(w, name)):
                return float(getattr(w, name)), name
        return float("inf"), ""


def reflect(name: str, motor: Motor, winding: str, gearbox: Gearbox | None, ratio: float,
            *, supply_voltage: float = float("inf"), gearbox_friction: str = "starting_torque") -> Drive:
    """Reflect catalog parts to the joint through the signed ratio ``ratio`` (N).

    Parameters
    ----------
    name : str
        Actuator name for signal names.
    motor : Motor
        Catalog motor.
    winding : str
        Winding letter.
    gearbox : Gearbox or None
        Catalog gearbox (its input inertia adds to the rotor's); None for a direct drive.
    ratio : float
        Signed ratio N = θ_motor / θ_joint [-].
    supply_voltage : float, optional
        Amplifier supply [V] (inf: no voltage limit).
    gearbox_friction : {"starting_torque", "backdriving_torque"}, optional
        The gearbox torque that sets its share of the Coulomb friction (:data:`GEARBOX_FRICTIONS`).

    Returns
    -------
    Drive
        J_m = N² (J_rotor + J_gear_input) [kg m^2], B_mm = N² c_m [N m s/rad], N K_t [N m/A],
        N K_b [V s/rad], R_m [ohm] and L_m [H] of ``winding``, with the catalog parts attached.

    Raises
    ------
    CatalogError
        If ``motor`` has no winding ``winding``.
    ParameterError
        If ``gearbox_friction`` is not one of :data:`GEARBOX_FRICTIONS`, or is
        ``"backdriving_torque"`` without a gearbox.
    """
    w: Winding = motor.winding(winding)
    n = float(ratio)
    j_in = motor.rotor_inertia + (gearbox.input_inertia if gearbox else 0.0)
    return Drive(
        name=name,
        rotor_inertia=n * n * j_in,
        viscous_damping=n * n * motor.viscous_damping,
        torque_constant=n * w.torque_constant,
        back_emf_constant=n * w.back_emf_constant,
        resistance=w.resistance,
        inductance=w.inductance,
        ratio=n,
        supply_voltage=supply_voltage,
        motor=motor,
        gearbox=gearbox,
        winding=winding,
        gearbox_friction=gearbox_friction,
    )


def friction_torque(drive: Drive) -> float:
    """Joint-side Coulomb (breakaway) friction F_c of a drive [N m].

    .. math::

        F_c = |N| (T_{sf} + T_{st}) \\quad \\text{or} \\quad F_c = |N| T_{sf} + T_{bd}

    with T_sf the motor's static friction, T_st the gearbox's no-load starting torque (input
    side, reflected with |N|) and T_bd its no-load backdriving torque (output side, Table 2.3:
    the torque at the output that starts the gearbox turning from the load), as
    ``drive.gearbox_friction`` says (``"starting_torque"``, the default, or
    ``"backdriving_torque"``). One level for both directions of power flow: the friction law
    is a Coulomb law on the motor coordinate.

    Parameters
    ----------
    drive : Drive
        The drive with ratio N and its catalog motor and gearbox (either may be missing: 0).

    Returns
    -------
    float
        F_c [N m] on the joint side.
    """
    motor = drive.motor.static_friction if drive.motor else 0.0
    if drive.gearbox is not None and drive.gearbox_friction == "backdriving_torque":
        return abs(drive.ratio) * motor + drive.gearbox.backdriving_torque
    gear = drive.gearbox.starting_torque if drive.gearbox else 0.0
    return abs(drive.ratio) * (motor + gear)
