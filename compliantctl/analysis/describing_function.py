"""Describing functions of the drives' hard nonlinearities and the limit cycles they predict.

A static odd nonlinearity y = f(x) driven by x = A sin ωt is replaced by the gain of its
fundamental, N(A) = b₁/A with b₁ = (2/π)∫₀^π f(A sin φ) sin φ dφ (Gelb & Vander Velde,
*Multiple-Input Describing Functions and Nonlinear System Design*, McGraw-Hill 1968, ch. 2):

- **Coulomb friction** (an ideal relay of level F_c acting on a velocity):
  N(A) = 4 F_c / (π A), A the velocity amplitude [rad/s];
- **dead zone** (a spring behind a backlash gap of half width h, z = x ∓ h outside the gap):
  N(A) = 1 − (2/π)[asin(h/A) + (h/A)√(1 − (h/A)²)] for A > h, 0 inside the gap.

A loop whose linear part from the nonlinearity's output (a torque that opposes the motion)
to its input (the motion) is H(jω) oscillates where H(jω) N(A) = −1 (harmonic balance): for
one relay channel where H crosses the negative real axis, at the frequency of the crossing
and the amplitude A = 4 F_c |H| / π. For several friction channels coupled through the loop
(:func:`friction_limit_cycle`), each channel's friction fundamental is (4 F_c,i/π) e^{jφ_i},
in phase with its own velocity A_i e^{jφ_i}, and the balance v = −H(jω) f is solved for ω,
the amplitudes and the relative phases.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
from scipy.integrate import quad
from scipy.optimize import least_squares, minimize_scalar
from scipy.special import ellipe, ellipk

from .._readonly import freeze_arrays
from ..errors import ParameterError

__all__ = ["relay_describing_function", "dead_zone_describing_function", "FrictionLimitCycle",
           "friction_limit_cycle", "relay_dither_describing_function", "dither_removing_relay_cycle"]


def relay_describing_function(amplitude: float | np.ndarray, level: float) -> float | np.ndarray:
    """Describing function 4D/(πA) of an ideal relay of level D (Coulomb friction).

    Parameters
    ----------
    amplitude : float or ndarray
        Amplitude A of the sinusoidal input (> 0) [the input's unit: rad/s for friction].
    level : float
        Relay level D (≥ 0) [the output's unit: N m for friction].

    Returns
    -------
    float or ndarray
        N(A) [output unit / input unit], real (no phase shift).

    Examples
    --------
    >>> round(relay_describing_function(2.0, 3.6), 6)   # 4 * 3.6 / (2 pi)
    2.291831
    """
    a = np.asarray(amplitude, dtype=float)
    if np.any(~np.isfinite(a)) or np.any(a <= 0) or not math.isfinite(level) or level < 0:
        raise ParameterError(f"relay describing function: expected amplitude > 0 and level >= 0, "
                             f"got amplitude {amplitude!r}, level {level!r}")
    n = 4.0 * level / (math.pi * a)
    return float(n) if n.ndim == 0 else n


def dead_zone_describing_function(amplitude: float | np.ndarray, half_width: float) -> float | np.ndarray:
    """Describing function of a unit-slope dead zone of half width h (a spring behind its backlash).

    .. math::

        N(A) = 1 - \\frac{2}{\\pi}\\left[\\arcsin\\frac{h}{A} + \\frac{h}{A}\\sqrt{1 - \\frac{h^2}{A^2}}\\right],
        \\quad A > h; \\qquad N(A) = 0,\\quad A \\le h

    (Gelb & Vander Velde 1968, table of describing functions, "dead zone").

    Parameters
    ----------
    amplitude : float or ndarray
        Deflection amplitude A [rad] (> 0).
    half_width : float
        Half gap h [rad] (≥ 0).

    Returns
    -------
    float or ndarray
        N(A) in [0, 1) [-]: the fraction of the spring's stiffness the fundamental sees.

    Examples
    --------
    >>> round(dead_zone_describing_function(2.0, 1.0), 6)   # 1 - (2/pi)(pi/6 + sqrt(3)/4)
    0.391002
    """
    a = np.asarray(amplitude, dtype=float)
    if np.any(~np.isfinite(a)) or np.any(a <= 0) or not math.isfinite(half_width) or half_width < 0:
        raise ParameterError(f"dead-zone describing function: expected amplitude > 0 and half_width >= 0, "
                             f"got amplitude {amplitude!r}, half_width {half_width!r}")
    r = np.minimum(half_width / a, 1.0)
    n = 1.0 - (2.0 / math.pi) * (np.arcsin(r) + r * np.sqrt(1.0 - r * r))
    return float(n) if n.ndim == 0 else n


def relay_dither_describing_function(amplitude: float | np.ndarray, level: float,
                                     dither_amplitude: float) -> float | np.ndarray:
    r"""Describing function of an ideal relay whose input carries a fast sinusoidal dither.

    A dither D sin Ω t much faster than the loop (Ω ≫ ω) averages the relay F sign(x) into the
    smooth n(x) = (2F/π) asin(x/D) for |x| ≤ D, F sign(x) beyond (Gelb & Vander Velde 1968,
    ch. 6, dual-input describing functions). For a slow x = A sin ωt the fundamental of n gives,
    with k = A/D ≤ 1 (∫₀^π asin(k sin φ) sin φ dφ = 2[E(k) − (1 − k²)K(k)]/k),

    .. math::

        N(A) = \frac{8 F D}{\pi^2 A^2}\left[E(k) - (1 - k^2) K(k)\right],

    K and E the complete elliptic integrals of modulus k: 2F/(πD) at A → 0 (the slope of n at 0:
    the dither turns the relay into a damper there), 8F/(π²D) at A = D. For A > D,
    N(A) = (4/(πA))[(2F/π)∫₀^{φ₀} asin((A/D) sin φ) sin φ dφ + F cos φ₀], φ₀ = asin(D/A), by
    adaptive quadrature; it peaks at 0.8550 F/D (A = 1.100 D) and falls to the relay's 4F/(πA).

    Parameters
    ----------
    amplitude : float or ndarray
        Amplitude A of the slow input (> 0), the input's unit (rad/s for friction).
    level : float
        Relay level F (≥ 0) [the output's unit: N·m for friction].
    dither_amplitude : float
        D (> 0), the dither's amplitude at the relay's input, the input's unit.

    Returns
    -------
    float or ndarray
        N(A) [output unit / input unit], real.

    Raises
    ------
    ParameterError
        For an amplitude that is not positive, a negative level or a dither amplitude that is not positive.

    Examples
    --------
    >>> round(relay_dither_describing_function(1e-9, 3.6, 0.2), 4)   # 2 F / (pi D)
    11.4592
    """
    a = np.asarray(amplitude, dtype=float)
    if not (math.isfinite(dither_amplitude) and dither_amplitude > 0) or not math.isfinite(level) or level < 0 \
            or np.any(~np.isfinite(a)) or np.any(a <= 0):
        raise ParameterError(f"relay-with-dither describing function: expected amplitude > 0, level >= 0 and "
                             f"dither_amplitude > 0, got amplitude {amplitude!r}, level {level!r}, "
                             f"dither_amplitude {dither_amplitude!r}")
    out = np.empty(a.shape)
    for i, amp in np.ndenumerate(a):
        rho = amp / dither_amplitude
        if rho <= 1.0:
            m = rho * rho   # scipy's parameter m = k^2
            # E - (1 - m) K = (pi/4) m (1 + m/8 + ...): the series where the difference cancels
            bracket = math.pi / 4 * m * (1 + m / 8) if m < 1e-6 else ellipe(m) - ((1 - m) * ellipk(m) if m < 1 else 0.0)
            out[i] = 8 * level * dither_amplitude / (math.pi ** 2 * amp * amp) * bracket
        else:
            p0 = math.asin(1.0 / rho)
            inner = quad(lambda p: math.asin(min(1.0, rho * math.sin(p))) * math.sin(p), 0.0, p0, epsabs=0, epsrel=1e-12)[0]
            out[i] = 4 / (math.pi * amp) * (2 * level / math.pi * inner + level * math.cos(p0))
    return float(out) if out.ndim == 0 else out


def dither_removing_relay_cycle(level: float, crossing_gain: float) -> float:
    r"""The smallest dither amplitude at a relay's input for which a relay cycle has no harmonic balance.

    A loop H around a relay of level F balances H(jω) N(A) = −1 where H crosses the negative real
    axis, |H| = g there. The relay's N = 4F/(πA) takes every value, so the undithered relay always
    finds an amplitude (A = 4Fg/π). With a dither D, N(A) ≤ c F/D, c = max over A/D of
    N D/F = 0.8550 (at A = 1.100 D, :func:`relay_dither_describing_function`), so no amplitude
    balances once g c F/D < 1:

    .. math::

        D > D_{min} = c F g,

    0.67 × the undithered cycle's amplitude 4Fg/π.

    Parameters
    ----------
    level : float
        Relay level F (≥ 0) [N·m for friction].
    crossing_gain : float
        g = |H(jω₁₈₀)| at the negative-real crossing (≥ 0) [input unit per output unit: rad/s per N·m].

    Returns
    -------
    float
        D_min [the relay input's unit: rad/s for friction].

    Examples
    --------
    >>> round(dither_removing_relay_cycle(3.6, 0.0511), 3)
    0.157
    """
    if not (math.isfinite(level) and level >= 0 and math.isfinite(crossing_gain) and crossing_gain >= 0):
        raise ParameterError(f"dither amplitude: expected level >= 0 and crossing_gain >= 0, got {level!r}, "
                             f"{crossing_gain!r}")
    peak = -minimize_scalar(lambda r: -relay_dither_describing_function(r, 1.0, 1.0), bounds=(1.0, 2.0),
                            method="bounded", options={"xatol": 1e-9}).fun
    return peak * level * crossing_gain


@dataclass(frozen=True, eq=False)
class FrictionLimitCycle:
    """A limit cycle of Coulomb friction channels predicted by harmonic balance.

    Attributes
    ----------
    frequency : float
        ω [rad/s].
    amplitudes : ndarray, shape (m,)
        Velocity amplitude A_i of each channel's fundamental [rad/s].
    phases : ndarray, shape (m,)
        Phase φ_i of each channel's velocity [rad], the first channel's 0.
    residual : float
        ‖v − (−H(jω) f)‖ / ‖v‖ at the solution [-] (0 at an exact balance).
    """

    frequency: float
    amplitudes: np.ndarray
    phases: np.ndarray
    residual: float

    def __post_init__(self) -> None:
        freeze_arrays(self)

    @property
    def frequency_hz(self) -> float:
        """ω / 2π [Hz]."""
        return self.frequency / (2 * math.pi)


def friction_limit_cycle(response: Callable[[float], np.ndarray], coulomb_torques: Sequence[float], *,
                         frequency_guess: float, amplitude_guess: Sequence[float] | None = None,
                         phase_guess: Sequence[float] | None = None) -> FrictionLimitCycle | None:
    """Harmonic balance of m Coulomb friction channels closed through a linear loop.

    Solves v = −H(jω) f with v_i = A_i e^{jφ_i}, f_i = (4 F_c,i/π) e^{jφ_i} (each friction's
    fundamental in phase with its own velocity, opposing it through the minus sign), φ_1 = 0,
    for ω, A (> 0) and φ_2 … φ_m: 2m real equations in 2m unknowns, by least squares.

    Parameters
    ----------
    response : callable
        ω [rad/s] ↦ H(jω), complex array of shape (m, m): velocity [rad/s] of channel i per
        torque [N·m] acting on channel j in the sense of its motion, the loop closed.
    coulomb_torques : sequence of float
        F_c,i [N·m] (> 0), shape (m,).
    frequency_guess : float
        Starting ω [rad/s] (> 0), e.g. where the common mode of H crosses the negative real axis.
    amplitude_guess, phase_guess : sequence of float, optional
        Starting A [rad/s] (default 4 F_c |H_ii|/π) and φ [rad] (default 0).

    Returns
    -------
    FrictionLimitCycle or None
        The balance found (residual below 1e-6), or None when the iteration does not reach one.

    Examples
    --------
    One channel, H = 1/(J s + c) + a pure lag: see tests/test_describing_function.py.
    """
    fc = np.asarray(coulomb_torques, dtype=float).reshape(-1)
    m = fc.size
    if m == 0 or np.any(~np.isfinite(fc)) or np.any(fc <= 0):
        raise ParameterError(f"friction limit cycle: expected positive Coulomb torques, got {coulomb_torques!r}")
    if not (math.isfinite(frequency_guess) and frequency_guess > 0):
        raise ParameterError(f"friction limit cycle: expected frequency_guess > 0 rad/s, got {frequency_guess!r}")
    h0 = np.asarray(response(frequency_guess), dtype=complex)
    if h0.shape != (m, m):
        raise ParameterError(f"friction limit cycle: the response must be ({m}, {m}) for {m} channels, got {h0.shape}")
    a0 = (np.asarray(amplitude_guess, dtype=float) if amplitude_guess is not None
          else 4 * fc * np.abs(np.diag(h0)) / math.pi)
    p0 = np.zeros(m) if phase_guess is None else np.asarray(phase_guess, dtype=float)
    scale = 4 * fc / math.pi

    def unpack(x):
        w, loga, ph = math.exp(x[0]), x[1:1 + m], np.r_[0.0, x[1 + m:]]
        return w, np.exp(loga), ph

    def equations(x):
        w, a, ph = unpack(x)
        e = np.exp(1j * ph)
        r = a * e + np.asarray(response(w), dtype=complex) @ (scale * e)
        r = r / np.linalg.norm(a)
        return np.r_[r.real, r.imag]

    x0 = np.r_[math.log(frequency_guess), np.log(np.maximum(a0, 1e-12)), p0[1:]]
    sol = least_squares(equations, x0, xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=2000)
    w, a, ph = unpack(sol.x)
    residual = float(np.linalg.norm(equations(sol.x)))
    if not (residual < 1e-6):
        return None
    return FrictionLimitCycle(frequency=w, amplitudes=a, phases=np.angle(np.exp(1j * ph)), residual=residual)
