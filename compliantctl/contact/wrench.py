"""Whether a sole can transmit a contact wrench: normal force, centre of pressure, friction cone.

A flat sole on flat ground holds (stays welded) only while the ground wrench it needs is
admissible (Wieber's and Vukobratović's contact stability conditions):

.. math::

    f_z \\ge 0, \\qquad p = \\Big(-\\frac{m_y}{f_z}, \\frac{m_x}{f_z}\\Big) \\in \\text{sole}, \\qquad
    \\sqrt{f_x^2 + f_y^2} \\le \\mu f_z ,

with f the ground's force on the foot and m its moment about the sole frame's origin, both in
the sole frame (z up), and the yaw moment (torsional friction) within what friction over the
sole holds beside that force: τ_min ≤ m_z ≤ τ_max, the slice of the sole's contact wrench cone
(:mod:`compliantctl.contact.wrench_cone`; Caron, Pham and Nakamura 2015). The first three are
that cone's projection; the fourth is what it adds. (Before 2026-12-18 m_z was not tested, on the
belief that it matters only for turning on the spot; the closed chain of two stiff legs in double
support twists its soles by more than their friction holds: docs/contact.md, "The yaw moment".)
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..validation import check_matrix
from .sole import SolePolygon, check_friction_coefficient
from .wrench_cone import ContactWrenchCone, contact_wrench_cone

__all__ = ["ContactWrench", "Violation", "Admissibility", "admissibility", "NORMAL_FORCE", "CENTRE_OF_PRESSURE",
           "FRICTION_CONE", "YAW_FRICTION"]

NORMAL_FORCE = "normal_force"
CENTRE_OF_PRESSURE = "centre_of_pressure"
FRICTION_CONE = "friction_cone"
YAW_FRICTION = "yaw_friction"


@dataclass(frozen=True, kw_only=True)
class ContactWrench:
    """The ground's wrench on a foot, in the sole frame.

    Parameters
    ----------
    force : array_like, shape (3,)
        (f_x, f_y, f_z) [N]; f_z > 0 pushes the foot up.
    moment : array_like, shape (3,)
        About the sole frame's origin [N m].
    """

    force: tuple[float, float, float]
    moment: tuple[float, float, float]

    def __post_init__(self) -> None:
        f = check_matrix("contact force", self.force, (3,))
        m = check_matrix("contact moment", self.moment, (3,))
        object.__setattr__(self, "force", tuple(float(x) for x in f))
        object.__setattr__(self, "moment", tuple(float(x) for x in m))

    @property
    def normal_force(self) -> float:
        """f_z [N]."""
        return self.force[2]

    @property
    def tangential_force(self) -> float:
        """√(f_x² + f_y²) [N]."""
        return float(np.hypot(self.force[0], self.force[1]))

    @property
    def centre_of_pressure(self) -> tuple[float, float] | None:
        """(−m_y/f_z, m_x/f_z) in the sole frame [m]; None when f_z ≤ 0 (no pressure)."""
        fz = self.normal_force
        if not fz > 0:
            return None
        return (-self.moment[1] / fz, self.moment[0] / fz)


@dataclass(frozen=True)
class Violation:
    """One contact condition that fails, and by how much.

    Attributes
    ----------
    condition : str
        ``"normal_force"``, ``"centre_of_pressure"``, ``"friction_cone"`` or ``"yaw_friction"``.
    amount : float
        How far beyond the limit, in ``unit`` (> 0): the tensile normal force [N], the distance
        of the centre of pressure outside the sole [m], the tangential force above μ f_z [N], the
        yaw moment beyond [τ_min, τ_max] [N m].
    unit : str
        ``"N"``, ``"m"`` or ``"N m"``.
    detail : str
        A sentence for a report (which edge, the forces).
    """

    condition: str
    amount: float
    unit: str
    detail: str


@dataclass(frozen=True)
class Admissibility:
    """The four contact conditions of one wrench on one sole.

    Attributes
    ----------
    normal_force : float
        f_z [N] (≥ 0 required).
    centre_of_pressure : tuple of float or None
        (x, y) [m]; None without pressure.
    cop_margin : float
        Smallest distance of the centre of pressure inside the sole [m] (negative: outside;
        −inf without pressure).
    nearest_edge : int
        The sole edge that distance is to (the edge a foot would rotate about); −1 without pressure.
    friction_margin : float
        μ f_z − √(f_x² + f_y²) [N] (≥ 0 required).
    violations : tuple of Violation
        The failing conditions, in the order normal force, centre of pressure, friction, yaw.
    yaw_limits : tuple of float or None
        [τ_min, τ_max]: the yaw moments about the sole frame's origin the sole holds with this
        force and centre of pressure [N m]; None without pressure or when the force or the centre
        of pressure already fails (:meth:`ContactWrenchCone.yaw_limits`).
    yaw_margin : float
        min(τ_max − m_z, m_z − τ_min) [N m] (≥ 0 required; NaN without limits).
    """

    normal_force: float
    centre_of_pressure: tuple[float, float] | None
    cop_margin: float
    nearest_edge: int
    friction_margin: float
    violations: tuple[Violation, ...]
    yaw_limits: tuple[float, float] | None = None
    yaw_margin: float = float("nan")

    @property
    def admissible(self) -> bool:
        """True when the sole can hold the wrench (no violation)."""
        return not self.violations


def admissibility(wrench: ContactWrench, sole: SolePolygon, mu: float, *,
                  cone: ContactWrenchCone | None = None) -> Admissibility:
    """Test a contact wrench against the sole, the friction cone and the sole's yaw friction.

    Parameters
    ----------
    wrench : ContactWrench
        The ground's wrench on the foot, sole frame [N, N m].
    sole : SolePolygon
        The sole [m].
    mu : float
        Coulomb friction coefficient [-] (≥ 0).
    cone : ContactWrenchCone, optional
        The sole's contact wrench cone for ``mu`` (default :func:`contact_wrench_cone` of the
        sole and μ, built once and kept).

    Returns
    -------
    Admissibility
        The margins and the violated conditions with their amounts. A wrench with f_z ≤ 0
        fails the normal-force condition (and, without pressure, the centre of pressure is
        undefined: the foot lifts, it does not rotate); at f_z = 0 exactly, a tangential force
        fails the friction cone and a tilting moment the centre of pressure (amount inf), and
        a zero wrench is admissible (a foot resting without load).

    Raises
    ------
    FrictionCoefficientError
        μ < 0 or not finite.

    Examples
    --------
    >>> sole = SolePolygon.rectangle(0.2, 0.1)
    >>> w = ContactWrench(force=(3.0, 0.0, 10.0), moment=(0.0, -1.2, 0.0))  # CoP 0.12 m ahead
    >>> [(v.condition, round(v.amount, 3)) for v in admissibility(w, sole, 0.5).violations]
    [('centre_of_pressure', 0.02)]
    """
    mu = check_friction_coefficient(mu)
    fz = wrench.normal_force
    ft = wrench.tangential_force
    violations = []
    if fz < 0:
        violations.append(Violation(NORMAL_FORCE, -fz, "N", f"the sole would have to pull the ground with {-fz:.4g} N"))
    cop = wrench.centre_of_pressure
    if cop is None:
        margin, edge = -np.inf, -1
        if fz == 0 and (wrench.moment[0] or wrench.moment[1]):
            violations.append(Violation(CENTRE_OF_PRESSURE, np.inf, "m",
                                        f"a tilting moment ({wrench.moment[0]:.4g}, {wrench.moment[1]:.4g}) N m "
                                        "without normal force (the centre of pressure is at infinity)"))
    else:
        distances = sole.edge_distances(cop)
        edge = int(np.argmin(distances))
        margin = float(distances[edge])
        if margin < 0:
            violations.append(Violation(
                CENTRE_OF_PRESSURE, -margin, "m",
                f"centre of pressure ({cop[0]:+.4g}, {cop[1]:+.4g}) m is {-margin * 1000:.3g} mm beyond "
                f"{sole.describe_edge(edge)} of {sole.name}"))
    friction_margin = mu * max(fz, 0.0) - ft
    if friction_margin < 0 and fz >= 0 and ft > 0:
        violations.append(Violation(FRICTION_CONE, -friction_margin, "N",
                                    f"tangential force {ft:.4g} N exceeds mu f_z = {mu:g} x {fz:.4g} N = "
                                    f"{mu * fz:.4g} N"))
    yaw_limits, yaw_margin = None, float("nan")
    if fz > 0:
        if cone is None or cone.sole is not sole or cone.mu != mu:
            cone = contact_wrench_cone(sole, mu)
        lo, hi = (float(v) for v in cone.yaw_limits(wrench.force, wrench.moment))
        if np.isfinite(lo) and np.isfinite(hi):
            mz = wrench.moment[2]
            yaw_limits, yaw_margin = (lo, hi), float(cone.yaw_margin(wrench.force, wrench.moment, limits=(lo, hi)))
            if yaw_margin < 0:
                violations.append(Violation(
                    YAW_FRICTION, -yaw_margin, "N m",
                    f"yaw moment {mz:.4g} N m outside the [{lo:.4g}, {hi:.4g}] N m that friction over "
                    f"{sole.name} holds beside this force and centre of pressure (the sole would spin)"))
    return Admissibility(normal_force=fz, centre_of_pressure=cop, cop_margin=margin, nearest_edge=edge,
                         friction_margin=float(friction_margin), violations=tuple(violations),
                         yaw_limits=yaw_limits, yaw_margin=yaw_margin)
