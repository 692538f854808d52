"""Joint drives of the legs: every joint has a compliant actuator (seed 2.41–2.45).

Two kinds, both with one motor coordinate θm per joint (reflected to the gearbox output):

- ``harmonic``: stiff harmonic-drive joint (2.5)–(2.6): τ = K_m (θm − θ) + B_m (θm' − θ'),
  transmission ratio n = 1;
- ``series_elastic``: reduced cable drive (2.12)–(2.14), J_c ≈ 0: the gearbox stiffness K_m
  in series with the cable K_c r_c², transmission n = R_L / r_c from the cable wheel to the joint:
  τ = n [K_me (θm − n θ) + B (θm' − n θ')].

In both, δ = θm − n θ is the spring deflection [rad] and the joint torque is τ = n τ_s with
τ_s = k δ + b δ' the spring torque. The motor side obeys (2.44): J_m θm'' + B_mm θm' + τ_s = T_m.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import ParameterError
from ..parts.drive import Drive
from ..parts.stiffness import StiffnessCurve
from ..validation import check_scalar

__all__ = ["JointActuator", "ACTUATOR_KINDS"]

ACTUATOR_KINDS = ("harmonic", "series_elastic")


@dataclass(frozen=True, kw_only=True)
class JointActuator:
    """The drive of one joint.

    Parameters
    ----------
    joint : str
        Joint name (URDF).
    kind : {"harmonic", "series_elastic"}
        See the module docstring.
    drive : Drive
        Motor + gearbox reflected to the gearbox output (J_m, B_mm, N K_t, R_m, L_m ...).
    stiffness : float
        k: K_m (harmonic) or K_me (series elastic) [N m/rad], the tangent stiffness used when
        ``tangent_at_equilibrium`` is False.
    damping : float
        b, damping in parallel with the spring [N m s/rad].
    transmission : float
        n = R_L / r_c (series elastic) or 1 (harmonic) [-].
    curve : StiffnessCurve or None
        Nonlinear torque–deflection curve of the harmonic drive.
    tangent_at_equilibrium : bool
        If True (needs ``curve``), the operating point solves the deflection on the curve and
        the linear model takes the curve's tangent stiffness at the equilibrium torque.
    joint_damping : float
        Viscous damping of the joint bearing to the previous link [N m s/rad].
    """

    joint: str
    kind: str
    drive: Drive = field(repr=False)
    stiffness: float
    damping: float = 0.0
    transmission: float = 1.0
    curve: StiffnessCurve | None = field(default=None, repr=False)
    tangent_at_equilibrium: bool = False
    joint_damping: float = 0.0

    def __post_init__(self) -> None:
        w = f"joint {self.joint!r} actuator"
        if self.kind not in ACTUATOR_KINDS:
            raise ParameterError(f"{w}: kind must be one of {ACTUATOR_KINDS}, got {self.kind!r}")
        check_scalar(f"{w} stiffness k", self.stiffness, unit="N*m/rad", positive=True)
        check_scalar(f"{w} spring damping b", self.damping, unit="N*m*s/rad", nonnegative=True)
        check_scalar(f"{w} transmission n", self.transmission, positive=True)
        check_scalar(f"{w} joint damping", self.joint_damping, unit="N*m*s/rad", nonnegative=True)
        if self.kind == "harmonic" and self.transmission != 1.0:
            raise ParameterError(f"{w}: a harmonic-drive joint has transmission 1, got {self.transmission}")
        if self.tangent_at_equilibrium and self.curve is None:
            raise ParameterError(f"{w}: tangent_at_equilibrium needs a gearbox stiffness curve (a catalog gearbox)")

    def spring_torque_at(self, joint_torque: float) -> float:
        """τ_s = τ / n [N m]: spring torque that transmits the joint torque τ."""
        return joint_torque / self.transmission

    def deflection_at(self, joint_torque: float) -> float:
        """Static deflection δ [rad] transmitting the joint torque τ [N m] (on the curve if used)."""
        ts = self.spring_torque_at(joint_torque)
        if self.tangent_at_equilibrium:
            return float(self.curve.deflection(ts))
        return ts / self.stiffness

    def stiffness_at(self, joint_torque: float) -> float:
        """Tangent stiffness k [N m/rad] at the operating joint torque τ [N m]."""
        if self.tangent_at_equilibrium:
            return self.curve.tangent_stiffness(self.spring_torque_at(joint_torque))
        return self.stiffness
