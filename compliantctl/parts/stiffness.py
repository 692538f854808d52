"""Piecewise-linear torque–deflection curve of a harmonic drive (Table 2.3).

The catalog gives the output stiffness in segments of the transmitted torque T:
K1 for |T| < T1, K2 for T1 <= |T| <= T2, K3 for |T| > T2. The curve is odd and continuous:

.. math::

    \\phi(T) = \\frac{T}{K_1}, \\quad |T| < T_1;\\qquad
    \\phi(T) = \\frac{T_1}{K_1} + \\frac{T - T_1}{K_2}, \\quad T_1 \\le T \\le T_2;\\ \\dots

This module is the one implementation of the curve: :func:`curve_torque` writes T(φ) once
for numpy values and CasADi expressions (the simulators' generated code), and
:class:`StiffnessCurve` evaluates it, its inverse, its slope and its segments.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..errors import ParameterError
from ..validation import check_scalar

__all__ = ["StiffnessCurve", "curve_torque"]


def curve_torque(deflection: Any, stiffnesses: Any, break_deflections: Any, ops: Any = np) -> Any:
    """Transmitted torque T(φ) [N m] of an odd, continuous, piecewise-linear curve.

    .. math::

        T(\\phi) = K_1 \\phi + \\operatorname{sign}\\phi \\sum_i (K_{i+1} - K_i)\\,\\max(|\\phi| - \\phi_i, 0)

    The one formula of the curve for every engine: ``ops`` supplies ``fabs``, ``sign`` and
    ``fmax`` — ``numpy`` (the default) for values, ``casadi`` for SX/MX expressions, whose
    generated C code is on the simulators' hot path (6 operations per break, plus ``fabs``
    and ``sign`` once; a single segment is the line K₁φ). The linear term outside the sum
    keeps dT/dφ = K₁ at φ = 0 for automatic differentiation.

    Parameters
    ----------
    deflection : float, ndarray or casadi expression
        Deflection φ [rad].
    stiffnesses : sequence of float or casadi symbols
        Segment stiffnesses K₁..Kₙ [N m/rad].
    break_deflections : sequence of float or casadi symbols
        Deflections φ₁..φₙ₋₁ [rad] where the segments meet (increasing, positive).
    ops : module, optional
        ``numpy`` or ``casadi``.

    Returns
    -------
    float, ndarray or casadi expression
        T(φ) [N m], of the type ``ops`` computes.

    Examples
    --------
    >>> float(curve_torque(0.002, (1000.0, 3000.0), (0.001,)))
    4.0
    """
    out = stiffnesses[0] * deflection
    if len(break_deflections) == 0:
        return out
    magnitude, sign = ops.fabs(deflection), ops.sign(deflection)
    for i, phi in enumerate(break_deflections):
        out = out + sign * ((stiffnesses[i + 1] - stiffnesses[i]) * ops.fmax(magnitude - phi, 0.0))
    return out


def _break_deflections(stiffnesses: tuple[float, ...], break_torques: tuple[float, ...]) -> tuple[float, ...]:
    """φᵢ = φᵢ₋₁ + (Tᵢ − Tᵢ₋₁)/Kᵢ [rad] at the break torques Tᵢ [N m] (computed once per curve)."""
    out, phi, previous = [], 0.0, 0.0
    for k, t in zip(stiffnesses, break_torques):
        phi += (t - previous) / k
        previous = t
        out.append(phi)
    return tuple(out)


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
        object.__setattr__(self, "_break_deflections", _break_deflections(ks, ts))

    def in_series(self, stiffness: float) -> "StiffnessCurve":
        """This curve in series with a linear spring of ``stiffness`` [N m/rad].

        One torque goes through both, so the deflections add at every torque: the breaks stay
        at the same torques and each segment becomes K_i k / (K_i + k).

        Parameters
        ----------
        stiffness : float
            k, the linear spring's stiffness [N m/rad].

        Returns
        -------
        StiffnessCurve
            The pair's curve: φ(T) = φ_self(T) + T / k.
        """
        k = check_scalar("series spring stiffness", stiffness, unit="N*m/rad", positive=True)
        series = tuple(ki * k / (ki + k) for ki in self.stiffnesses)
        if not all(0.0 < ki < math.inf for ki in series):  # (an overflow): the checks name the segment
            return StiffnessCurve(stiffnesses=series, break_torques=self.break_torques)
        # the breaks are this curve's (checked) and the segments positive: nothing to check again
        # (a sweep run draws a cable and builds its series curves)
        curve = object.__new__(StiffnessCurve)
        object.__setattr__(curve, "stiffnesses", series)
        object.__setattr__(curve, "break_torques", self.break_torques)
        object.__setattr__(curve, "_break_deflections", _break_deflections(series, self.break_torques))
        return curve

    @property
    def break_deflections(self) -> np.ndarray:
        """Deflections [rad] at the break torques."""
        return np.array(self._break_deflections)

    def segment(self, torque: float) -> int:
        """Index (0-based) of the segment that holds the transmitted torque [N m].

        At a break torque the upper segment (Table 2.3: K2 holds for T1 <= T <= T2).

        Parameters
        ----------
        torque : float
            Transmitted torque T [N m]; its sign does not matter (the curve is odd).

        Returns
        -------
        int
            0 for K1 (|T| < T1), 1 for K2, ...
        """
        return int(np.searchsorted(self.break_torques, abs(torque), side="right"))

    def tangent_stiffness(self, torque: float) -> float:
        """Tangent stiffness dT/dφ [N m/rad] at the operating torque ``torque`` [N m].

        At a break torque the upper segment is used (Table 2.3: K2 holds for T1 <= T <= T2).

        Parameters
        ----------
        torque : float
            Operating torque T transmitted by the gearbox [N m].

        Returns
        -------
        float
            The stiffness K_i of the segment holding ``torque`` [N m/rad].
        """
        return self.stiffnesses[self.segment(torque)]

    def deflection(self, torque: np.ndarray | float) -> np.ndarray | float:
        """Deflection φ(T) [rad] for the transmitted torque T [N m] (vectorised).

        The inverse of an odd piecewise-linear curve is one too, with the compliances 1/Kᵢ as
        segment slopes and the break torques as breaks: :func:`curve_torque` evaluates it.

        Parameters
        ----------
        torque : float or ndarray
            Transmitted torque T [N m].

        Returns
        -------
        float or ndarray
            φ(T) [rad], a float for a scalar ``torque``, else an array of its shape.
        """
        compliances = tuple(1.0 / k for k in self.stiffnesses)
        out = curve_torque(np.asarray(torque, dtype=float), compliances, self.break_torques)
        return float(out) if np.ndim(torque) == 0 else out

    def torque(self, deflection: Any, ops: Any = np) -> Any:
        """Transmitted torque T(φ) [N m] for the deflection φ [rad] (inverse of :meth:`deflection`).

        Parameters
        ----------
        deflection : float, ndarray or casadi expression
            φ [rad].
        ops : module, optional
            ``numpy`` (default, vectorised; a float for a scalar) or ``casadi`` (an
            expression); see :func:`curve_torque`.

        Returns
        -------
        float, ndarray or casadi expression
            T(φ) [N m]: a float for a scalar numpy ``deflection``, an array of its shape, or
            an expression of ``ops``.
        """
        if ops is not np:
            return curve_torque(deflection, self.stiffnesses, self._break_deflections, ops)
        out = curve_torque(np.asarray(deflection, dtype=float), self.stiffnesses, self._break_deflections)
        return float(out) if np.ndim(deflection) == 0 else out

    def torque_slope(self, deflection: np.ndarray | float) -> np.ndarray | float:
        """dT/dφ [N m/rad] at the deflection φ [rad] (vectorised; the upper segment at a break).

        Parameters
        ----------
        deflection : float or ndarray
            Deflection φ [rad].

        Returns
        -------
        float or ndarray
            The slope K_i of the segment holding φ [N m/rad], a float for a scalar ``deflection``.
        """
        p = np.abs(np.asarray(deflection, dtype=float))
        idx = np.searchsorted(self._break_deflections, p, side="right")
        out = np.array(self.stiffnesses)[idx]
        return float(out) if np.ndim(deflection) == 0 else out
