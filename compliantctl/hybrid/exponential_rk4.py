"""One step of classical RK4 on the mechanics with the winding currents' equation integrated exponentially.

The state is split x = [y; i]: y (the first ``m`` entries, the mechanics) by classical RK4, and i
(the winding currents) whose equation is linear in i with a forcing of y alone,
i' = N(y) − Λ i, Λ = diag(λ) > 0 (N = (V_a − N K_b θm')/L, λ = R_m/L: the voltage and the back-EMF
force the current, :func:`compliantctl.hybrid.drive_law.winding_forcing`). Its exact solution is
i(t₀ + τ) = e^{−Λτ} i₀ + ∫₀^τ e^{−Λ(τ−s)} N(y(t₀ + s)) ds, and every current value of the step is
that integral with N sampled at RK4's own mechanical stages (exponential quadrature; Hochbruck and
Ostermann 2010, "Exponential integrators", Acta Numerica 19). With z = λh, φ₁(x) = (e^x − 1)/x,
φ₂(x) = (e^x − 1 − x)/x², φ₃(x) = (e^x − 1 − x − x²/2)/x³, N_s = N(y_s)::

    y₂ = y₀ + h/2 f(x₀),  y₃ = y₀ + h/2 f(x₂),  y₄ = y₀ + h f(x₃)
    y₁ = y₀ + h/6 (f(x₀) + 2 f(x₂) + 2 f(x₃) + f(x₄))
    i_s = ĩ_s + w (î_s − ĩ_s),     i₁ = ĩ₁ + w h c (N(y₁) − N₄),     w = (1 − e^{−z/2})²

ĩ_s are the stages of Cox and Matthews' ETD-RK4 (2002, "Exponential time differencing for stiff
systems", J. Comput. Phys. 176, eq. 26: ĩ₂ = e^{−z/2} i₀ + h/2 φ₁(−z/2) N₀, ĩ₃ the same with N₂,
ĩ₄ = e^{−z/2} ĩ₂ + h/2 φ₁(−z/2)(2N₃ − N₀), ĩ₁ = e^{−z} i₀ + h (a N₀ + 2b (N₂ + N₃) + c N₄), a = φ₁ − 3φ₂
+ 4φ₃, b = φ₂ − 2φ₃, c = 4φ₃ − φ₂ at −z): fourth order, and classical RK4 as z → 0 — but each stage's
current comes from the previous stage's forcing, which as L → 0 lags the quasi-static current by
a stage (measured: a floor of 4e-6 s in a drop's touchdown time at 0.5 ms, docs/hybrid.md).
î_s take each stage's own forcing, N linear from N₀ to N_s over the stage
(î₂ = e^{−z/2} i₀ + h/2 [φ₁ N₀ + φ₂ (N₂ − N₀)](−z/2), î₃ with N₃, î₄ = e^{−z} i₀ + h [φ₁ N₀ + φ₂ (N₄ − N₀)](−z),
and the end's N at y₁): as z → ∞ each tends to N_s/λ = (V_a − N K_b θm')/R_m, the quasi-static
current of its own stage, so the step becomes classical RK4 on the quasi-static model. The weight
w = O(z²) keeps Cox and Matthews' order as z → 0 (the blend changes a stage by O(h⁴)) and tends to 1
as z → ∞. Measured on cCub's hip winding (z = 1.05 at 0.5 ms) with its back-EMF coupling, one step's
error is 3.4e-5 of the state against 1.4e-4 for ĩ alone, 1.0e-3 for î alone and 1.8e-2 for classical
RK4 on the current (tests/test_hybrid_winding_currents.py). Every current value is exact for the
current's own decay under a constant forcing whatever z. RK4 resolves the rest: the back-EMF
coupling (rate √(N² K_t K_b / (J_m L)), 612 rad/s on the hip motors: 0.31 of a 0.5 ms step) and
the mechanics. The φ-functions come from their Taylor series for z ≤ 0.5 (16 terms, Horner) and
their closed forms beyond.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["exponential_rk4", "etd_coefficients"]

_SERIES_TERMS = 16
#: Below this |x| the φ-functions come from their series (the closed forms cancel there).
_SERIES_BELOW = 0.5


def _phis(x, ops):
    """e^x, φ₁(x), φ₂(x), φ₃(x) for x = −z ≤ 0 (module docstring): the series (Horner, 16 terms: below
    1e-19 for |x| ≤ 0.5) or the closed forms φ_{k+1} = (φ_k − 1/k!)/x with φ₀ = e^x (beyond |x| = 0.5
    their cancellation costs at most eps/|x|³ ≈ 2e-15)."""
    exp = ops.exp(x)
    closed = [exp]
    for k in range(3):
        closed.append((closed[-1] - 1.0 / math.factorial(k)) / x)
    out = [exp]
    for k in (1, 2, 3):
        series = 1.0 / math.factorial(_SERIES_TERMS - 1 + k)
        for j in range(_SERIES_TERMS - 2, -1, -1):
            series = series * x + 1.0 / math.factorial(j + k)
        small = (np.abs(x) <= _SERIES_BELOW) if ops is np else (ops.fabs(x) <= _SERIES_BELOW)
        out.append(np.where(small, series, closed[k]) if ops is np else ops.if_else(small, series, closed[k]))
    return out


def etd_coefficients(z, ops=np):
    """The step's coefficients for z = λh > 0 (module docstring) [dimensionless].

    Parameters
    ----------
    z : ndarray or casadi expression
        λh of each exponential entry [-].
    ops : module, optional
        ``numpy`` or ``casadi``.

    Returns
    -------
    tuple
        (e^{−z/2}, φ₁(−z/2), φ₂(−z/2), e^{−z}, φ₁(−z), φ₂(−z), a, b, c), each the shape of ``z``:
        Cox and Matthews' a = φ₁ − 3φ₂ + 4φ₃, b = φ₂ − 2φ₃, c = 4φ₃ − φ₂ at −z.
    """
    if ops is np:
        z = np.asarray(z, dtype=float)
    half, phi1_half, phi2_half, _ = _phis(-z / 2, ops)
    full, phi1, phi2, phi3 = _phis(-z, ops)
    return half, phi1_half, phi2_half, full, phi1, phi2, phi1 - 3 * phi2 + 4 * phi3, phi2 - 2 * phi3, \
        4 * phi3 - phi2


def exponential_rk4(x0, f0, h, mid_rate, end_rate, decay, m: int, mid_forcing, end_forcing, ops=np):
    """One step from x0 with its full rate f0 known: RK4 on x[:m], exponential on x[m:] (module docstring).

    Parameters
    ----------
    x0, f0 : ndarray or casadi expression, shape (m + k,)
        The state at the step's start and its rate x' there (SI).
    h : float or casadi expression
        The step [s].
    mid_rate, end_rate : callable
        ``rate(x) -> x'`` (m + k,) at the step's middle (stages 2, 3) and end (stage 4), each with
        the command of that instant.
    decay : ndarray or casadi expression, shape (k,)
        λ > 0 of each exponential entry [1/s].
    m : int
        How many leading entries are integrated by classical RK4.
    mid_forcing, end_forcing : callable
        ``forcing(y) -> N`` (k,) from the leading entries y alone, at the middle and at the end
        (N = x'[m:] + λ x[m:] does not depend on x[m:]) [the exponential entries' unit per s].
    ops : module, optional
        ``numpy`` or ``casadi`` (``exp``, ``vertcat``, ``if_else``).

    Returns
    -------
    ndarray or casadi expression, shape (m + k,)
        x(t₀ + h).
    """
    half, phi1_half, phi2_half, full, phi1, phi2, a, b, c = etd_coefficients(decay * h, ops)
    p = phi1_half / 2
    weight = (1 - half) ** 2  # 0 as z → 0 (Cox and Matthews' stages), 1 as z → ∞ (each stage's own forcing)
    join = np.concatenate if ops is np else (lambda parts: ops.vertcat(*parts))
    y0, i0 = x0[:m], x0[m:]
    n0 = f0[m:] + decay * i0
    y2 = y0 + h / 2 * f0[:m]
    n2 = mid_forcing(y2)
    lagged2 = half * i0 + h * p * n0
    i2 = lagged2 + weight * (h / 2 * phi2_half * (n2 - n0))
    f2 = mid_rate(join([y2, i2]))
    y3 = y0 + h / 2 * f2[:m]
    n3 = mid_forcing(y3)
    lagged3 = half * i0 + h * p * n2
    own3 = half * i0 + h / 2 * (phi1_half * n0 + phi2_half * (n3 - n0))
    f3 = mid_rate(join([y3, lagged3 + weight * (own3 - lagged3)]))
    y4 = y0 + h * f3[:m]
    n4 = end_forcing(y4)
    lagged4 = half * lagged2 + h * p * (2 * n3 - n0)
    own4 = full * i0 + h * (phi1 * n0 + phi2 * (n4 - n0))
    f4 = end_rate(join([y4, lagged4 + weight * (own4 - lagged4)]))
    y1 = y0 + h / 6 * (f0[:m] + 2 * f2[:m] + 2 * f3[:m] + f4[:m])
    i1 = full * i0 + h * (a * n0 + 2 * b * (n2 + n3) + c * n4) + weight * (h * c * (end_forcing(y1) - n4))
    return join([y1, i1])
