"""The gearbox backlash: a smoothed dead zone in the spring's deflection, and the spring law behind it.

``z(x) = ½[(x−h) + √((x−h)²+ε²)] + ½[(x+h) − √((x+h)²+ε²)]`` with h half the catalog backlash and
ε the corner radius: a C∞ dead zone whose slope z'(x) ∈ [0, 1] never exceeds 1, so contact adds no
stiffness beyond the spring's own and a fixed-step integrator crosses the gap smoothly (no impact
event). The spring behind the gap transmits T(z(x)) (the gearbox curve or the tangent line) and its
damping acts with the fraction in contact z'(x).

One formula for every engine (``numpy`` or ``casadi`` through ``sqrt``/``ops``): the verification
engine (:mod:`compliantctl.verify.engine.nonlinear_plant`, :mod:`~compliantctl.verify.engine.dynamics`)
and the hybrid simulator's drives (:mod:`compliantctl.legs.actuator_effects`) call these.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .stiffness import curve_torque

__all__ = ["dead_zone_and_slope", "dead_zone", "dead_zone_slope", "gap_curve_torque"]


def dead_zone_and_slope(x: Any, half_gap: Any, corner: Any, sqrt: Any) -> tuple[Any, Any]:
    """(z(x), dz/dx) of the smoothed dead zone (module docstring), sharing the roots (one set in generated code).

    Parameters
    ----------
    x : float, ndarray or casadi expression
        Total deflection x [rad].
    half_gap, corner : float or casadi expression
        Backlash half width h and corner radius ε [rad] (ε > 0).
    sqrt : callable
        Square root for the type of ``x`` (``numpy.sqrt`` or ``casadi.sqrt``).

    Returns
    -------
    z, slope
        The deflection the spring sees [rad] and dz/dx in [0, 1].
    """
    a, b = x - half_gap, x + half_gap
    e2 = corner * corner
    root_a, root_b = sqrt(a * a + e2), sqrt(b * b + e2)
    return 0.5 * (a + root_a) + 0.5 * (b - root_b), 0.5 * (1 + a / root_a) + 0.5 * (1 - b / root_b)


def dead_zone(x: Any, half_gap: float, corner: float, sqrt=np.sqrt) -> Any:
    """Smoothed dead zone z(x) of half width ``half_gap`` and corner radius ``corner`` (see module).

    z(x) = ½[(x−h) + √((x−h)²+ε²)] + ½[(x+h) − √((x+h)²+ε²)].

    Parameters
    ----------
    x : float, ndarray or casadi expression
        Total deflection x [rad].
    half_gap : float
        Backlash half width h [rad].
    corner : float
        Corner radius ε [rad] (> 0; the dead zone is sharp as ε → 0).
    sqrt : callable
        Square root for the type of ``x`` (``numpy.sqrt`` or ``casadi.sqrt``).

    Returns
    -------
    float, ndarray or casadi expression
        Deflection z [rad] the spring sees (≈ 0 inside the gap, ≈ x ∓ h outside).
    """
    return dead_zone_and_slope(x, half_gap, corner, sqrt)[0]


def dead_zone_slope(x: Any, half_gap: float, corner: float, sqrt=np.sqrt) -> Any:
    """dz/dx in [0, 1]: the fraction of the spring in contact.

    Parameters
    ----------
    x : float, ndarray or casadi expression
        Total deflection x [rad].
    half_gap : float
        Backlash half width h [rad].
    corner : float
        Corner radius ε [rad] (> 0).
    sqrt : callable
        Square root for the type of ``x`` (``numpy.sqrt`` or ``casadi.sqrt``).

    Returns
    -------
    float, ndarray or casadi expression
        Slope z'(x) [-]: about 0 inside the gap, about 1 in contact.
    """
    return dead_zone_and_slope(x, half_gap, corner, sqrt)[1]


def gap_curve_torque(x: Any, stiffnesses: Any, break_deflections: Any, gap: tuple[Any, Any] | None = None,
                     ops: Any = np) -> tuple[Any, Any]:
    """The spring law behind its backlash: (T(z(x)), z'(x)) for the total deflection x [rad].

    Parameters
    ----------
    x : float, ndarray or casadi expression
        Total deflection x [rad].
    stiffnesses, break_deflections : sequence of float or casadi symbols
        The curve (:func:`~compliantctl.parts.stiffness.curve_torque`): K₁..Kₙ [N m/rad],
        φ₁..φₙ₋₁ [rad].
    gap : (half_gap, corner) or None
        Backlash half width h and corner radius ε [rad] (numbers or symbols); None: no
        backlash (z = x, contact 1).
    ops : module, optional
        ``numpy`` or ``casadi`` (``fabs``, ``sign``, ``fmax``, ``sqrt``).

    Returns
    -------
    torque, contact
        T(z(x)) [N m] and the fraction in contact z'(x) in [0, 1].
    """
    if gap is None:
        return curve_torque(x, stiffnesses, break_deflections, ops), 1.0
    z, contact = dead_zone_and_slope(x, gap[0], gap[1], ops.sqrt)
    return curve_torque(z, stiffnesses, break_deflections, ops), contact
