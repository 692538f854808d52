"""The gearbox backlash: a smoothed dead zone in the spring's deflection, and the spring law behind it.

``z(x) = ½[(x−h) + √((x−h)²+ε²)] + ½[(x+h) − √((x+h)²+ε²)]`` with h half the catalog backlash and
ε the corner radius: a C∞ dead zone whose slope z'(x) ∈ [0, 1] never exceeds 1, so contact adds no
stiffness beyond the spring's own and a fixed-step integrator crosses the gap smoothly (no impact
event). The spring behind the gap transmits T(z(x)) (the gearbox curve or the tangent line) and its
damping acts with the fraction in contact z'(x).

The inverse, :func:`dead_zone_inverse` (x from z: the total deflection a spring deflection needs,
so a controller can put the gap into its motor references), exists because ε > 0 makes z strictly
increasing: z'(x) ≥ z'(0) = 1 − h/√(h²+ε²) > 0. Beyond the corner (|x| − h ≫ ε) it is z ± h, the
analytic half-gap shift; inside the gap it is steep (dx/dz = 1/z'(0), about 2(h/ε)² for ε ≪ h):
a reference passing through zero torque crosses the whole gap, 2h, within |z| ≲ ε, and how sharply
follows from the corner, which is a model's regularisation, not a catalog datum.

One formula for every engine (``numpy`` or ``casadi`` through ``sqrt``/``ops``): the verification
engine (:mod:`compliantctl.verify.engine.nonlinear_plant`, :mod:`~compliantctl.verify.engine.dynamics`)
and the hybrid simulator's drives (:mod:`compliantctl.legs.actuator_effects`) call these.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from ..errors import ParameterError
from .stiffness import curve_torque

__all__ = ["dead_zone_and_slope", "dead_zone", "dead_zone_slope", "dead_zone_inverse", "gap_curve_torque"]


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


def dead_zone_inverse(z: Any, half_gap: float, corner: float, *, tolerance: float = 1e-15,
                      max_iterations: int = 100) -> Any:
    """The total deflection x with z(x) = ``z``: the inverse of :func:`dead_zone` (module docstring; numpy).

    z is odd and, for x > 0, increasing and convex (z'' > 0), so Newton's method from
    x₀ = |z| + h, where z(x₀) ≥ |z| (z(x) ≥ x − h for x ≥ 0), falls monotonically onto the root.

    Parameters
    ----------
    z : float or ndarray
        The deflection the spring sees [rad].
    half_gap : float
        Backlash half width h [rad] (0: no backlash, x = z).
    corner : float
        Corner radius ε [rad] (> 0 where h > 0).
    tolerance : float, optional
        Stop when every Newton step is below this [rad] (default 1e-15).
    max_iterations : int, optional
        Newton steps at most (default 100; from the right of the root each step at least halves
        the distance to it once z' exceeds half its value at the root).

    Returns
    -------
    float or ndarray
        x [rad], the shape of ``z``: z ± h beyond the corner, steep inside the gap.
    """
    z = np.asarray(z, dtype=float)
    if half_gap <= 0:
        return z if z.ndim else float(z)
    if not corner > 0:
        raise ParameterError(f"dead_zone_inverse: corner must be > 0 rad with half_gap {half_gap:g} rad, got {corner!r}")
    target = np.abs(z)
    x = target + half_gap
    for _ in range(max_iterations):
        value, slope = dead_zone_and_slope(x, half_gap, corner, np.sqrt)
        step = (value - target) / slope
        x = np.maximum(x - step, 0.0)
        if np.all(np.abs(step) <= tolerance):
            break
    x = np.sign(z) * x
    return x if x.ndim else float(x)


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
