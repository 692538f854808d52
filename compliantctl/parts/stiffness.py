"""Piecewise-linear torque–deflection curve of a harmonic drive (Table 2.3).

The catalog gives the output stiffness in segments of the transmitted torque T:
K1 for |T| < T1, K2 for T1 <= |T| <= T2, K3 for |T| > T2. The curve is odd and continuous:

.. math::

    \\phi(T) = \\frac{T}{K_1}, \\quad |T| < T_1;\\qquad
    \\phi(T) = \\frac{T_1}{K_1} + \\frac{T - T_1}{K_2}, \\quad T_1 \\le T \\le T_2;\\ \\dots
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError
from ..validation import check_scalar

__all__ = ["StiffnessCurve"]


@dataclass(frozen=True, kw_only=True)
class StiffnessCurve:
    """Odd, continuous, piecewise-linear torque–deflection curve.

    Parameters
    ----------
    stiffnesses : tuple of float
        Segment stiffnesses K1..Kn [N m/rad], from small to large torque.
    break_torques : tuple of float
        Torques T1..T(n-1) where the segments meet [N m], increasing, positive.
    """

    stiffnesses: tuple[float, ...]
    break_torques: tuple[float, ...]

    def __post_init__(self) -> None:
        ks = tuple(check_scalar(f"stiffness segment K{i + 1}", k, unit="N*m/rad", positive=True)
                   for i, k in enumerate(self.stiffnesses))
        ts = tuple(check_scalar(f"stiffness break torque T{i + 1}", t, unit="N*m", positive=True)
                   for i, t in enumerate(self.break_torques))
        if len(ks) != len(ts) + 1:
            raise ParameterError(
                f"stiffness curve: {len(ks)} stiffness segments need {len(ks) - 1} break torques, got {len(ts)}"
            )
        if any(b <= a for a, b in zip(ts, ts[1:])):
            raise ParameterError(f"stiffness curve: break torques must increase, got {ts} N*m")
        object.__setattr__(self, "stiffnesses", ks)
        object.__setattr__(self, "break_torques", ts)

    @property
    def break_deflections(self) -> np.ndarray:
        """Deflections [rad] at the break torques."""
        ts = np.array(self.break_torques)
        steps = np.diff(np.concatenate(([0.0], ts))) / np.array(self.stiffnesses[:-1])
        return np.cumsum(steps)

    def segment(self, torque: float) -> int:
        """Index (0-based) of the segment that holds the transmitted torque [N m]."""
        return int(np.searchsorted(self.break_torques, abs(torque), side="right"))

    def tangent_stiffness(self, torque: float) -> float:
        """Tangent stiffness dT/dφ [N m/rad] at the operating torque ``torque`` [N m].

        At a break torque the upper segment is used (Table 2.3: K2 holds for T1 <= T <= T2).
        """
        return self.stiffnesses[self.segment(torque)]

    def deflection(self, torque: np.ndarray | float) -> np.ndarray | float:
        """Deflection φ(T) [rad] for the transmitted torque T [N m] (vectorised)."""
        t = np.asarray(torque, dtype=float)
        ts = np.concatenate(([0.0], self.break_torques))
        phis = np.concatenate(([0.0], self.break_deflections))
        a = np.abs(t)
        idx = np.searchsorted(ts, a, side="right") - 1
        out = np.sign(t) * (phis[idx] + (a - ts[idx]) / np.array(self.stiffnesses)[idx])
        return float(out) if np.ndim(torque) == 0 else out

    def torque(self, deflection: np.ndarray | float) -> np.ndarray | float:
        """Transmitted torque T(φ) [N m] for the deflection φ [rad] (inverse of :meth:`deflection`)."""
        p = np.asarray(deflection, dtype=float)
        ts = np.concatenate(([0.0], self.break_torques))
        phis = np.concatenate(([0.0], self.break_deflections))
        a = np.abs(p)
        idx = np.searchsorted(phis, a, side="right") - 1
        out = np.sign(p) * (ts[idx] + (a - phis[idx]) * np.array(self.stiffnesses)[idx])
        return float(out) if np.ndim(deflection) == 0 else out

    def torque_slope(self, deflection: np.ndarray | float) -> np.ndarray | float:
        """dT/dφ [N m/rad] at the deflection φ [rad] (vectorised)."""
        p = np.abs(np.asarray(deflection, dtype=float))
        idx = np.searchsorted(self.break_deflections, p, side="right")
        out = np.array(self.stiffnesses)[idx]
        return float(out) if np.ndim(deflection) == 0 else out
