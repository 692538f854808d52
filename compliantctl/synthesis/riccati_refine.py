"""Newton refinement of a stabilising DARE solution, and the estimate of its forward error.

For the discrete algebraic Riccati equation

.. math::

    \\mathrm{Ric}(S) = A^T S A - S - (A^T S B + N)(R + B^T S B)^{-1}(B^T S A + N^T) + Q = 0

and a stabilising ``S`` (``A_c = A − B K(S)`` Schur stable), Hewer's Newton step in
correction form solves the Stein equation

.. math::

    A_c^T \\Delta A_c - \\Delta + \\mathrm{Ric}(S) = 0, \\qquad S \\leftarrow S + \\Delta

(Hewer 1971; Kleinman's iteration for the discrete case). The correction is computed from the
small residual, so that its rounding errors are relative to Δ, not to S. To first order
``S − S_exact = −Δ``: ‖Δ‖ estimates the error of ``S`` and bounds the error of ``S + Δ`` once the
iteration converges quadratically. The residual itself is only known to within its rounding
error ``|E| <= u Σ`` elementwise, ``Σ = |Q| + |A|ᵀ|S||A| + |S| + |AᵀSB + N||K|`` (u the unit
roundoff), and so ``−D <= E <= D`` for the diagonal ``D = u diag(Σ 1)`` (Gershgorin). The inverse
Stein operator is a positive map, so the error this causes in S lies between ``−P`` and ``P``,
``A_cᵀ P A_c − P + D = 0``; ‖P‖ is a diagonally weighted sep⁻¹ of the closed loop, the
condition estimate of Sima, Petkov and Gahinet (weighted so that it follows the scaling of
the states). The estimate reported is

.. math::

    \\frac{\\|\\Delta\\|_F + \\|P\\|_F}{\\|S\\|_F} + u,

measured in the caller's coordinates (``S = T⁻¹ S̃ T⁻¹`` for a balanced problem with
``x = T x̃``); the last ``u`` is the rounding of S to double precision.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ._frozen import freeze_arrays
from .stein import SteinOperator

__all__ = ["Refinement", "refine_dare", "riccati_gain"]

_EPS = float(np.finfo(float).eps)

#: A relative Newton correction this small is the last one: once applied, the error is of its
#: square (quadratic convergence), below the rounding level; the estimate reported stays the
#: correction itself.
CONVERGED_CORRECTION = 1e-12


@dataclass(frozen=True)
class Refinement:
    """A refined stabilising DARE solution, in the coordinates of the problem solved.

    Attributes
    ----------
    S : ndarray, shape (n, n)
        Refined symmetric solution.
    K : ndarray, shape (m, n)
        Its gain ``(R + BᵀSB)⁻¹(BᵀSA + Nᵀ)``.
    poles : ndarray, shape (n,)
        Eigenvalues of ``A − B K`` (complex).
    forward_error_estimate : float
        Estimate of ‖S − S_exact‖_F / ‖S_exact‖_F in the caller's coordinates (dimensionless).
    condition_estimate : float
        ``‖P‖_F / (u ‖S‖_F)``: the error that the rounding of the residual causes in S, in
        units of roundoff (dimensionless).
    steps : int
        Newton steps applied.
    """

    S: np.ndarray
    K: np.ndarray
    poles: np.ndarray
    forward_error_estimate: float
    condition_estimate: float
    steps: int

    def __post_init__(self) -> None:
        freeze_arrays(self)


def riccati_gain(a: np.ndarray, b: np.ndarray, r: np.ndarray, n: np.ndarray, s: np.ndarray) -> np.ndarray:
    """The gain ``K = (R + BᵀSB)⁻¹(BᵀSA + Nᵀ)`` of a DARE solution ``S``.

    Parameters
    ----------
    a, b, r, n, s : ndarray
        Shapes (n, n), (n, m), (m, m), (n, m), (n, n); units as the caller's states and
        inputs (``K`` maps state units to input units).

    Returns
    -------
    ndarray, shape (m, n)
    """
    return np.linalg.solve(r + b.T @ s @ b, b.T @ s @ a + n.T)


def refine_dare(a: np.ndarray, b: np.ndarray, q: np.ndarray, r: np.ndarray, n: np.ndarray, s: np.ndarray, *,
                scale: np.ndarray, max_steps: int) -> Refinement | None:
    """Newton steps from a stabilising ``s`` until the correction reaches its rounding level.

    Parameters
    ----------
    a, b, q, r, n : ndarray
        The DARE, shapes (n, n), (n, m), (n, n), (m, m), (n, m); ``r`` well conditioned.
    s : ndarray, shape (n, n)
        Starting point (e.g. a Schur-method or doubling solution).
    scale : ndarray, shape (n,)
        Diagonal ``T`` of the state scaling ``x = T x̃`` under which ``a, b, q, n`` were
        balanced: errors are measured for ``T⁻¹ S T⁻¹`` (ones for an unscaled problem).
    max_steps : int
        Newton steps at most (>= 1); the iteration stops earlier when the correction is no
        larger than its rounding uncertainty, or when it stops halving.

    Returns
    -------
    Refinement or None
        None when ``s`` (or an iterate) is not stabilising, or the arithmetic breaks down.
    """
    tinv = 1.0 / np.asarray(scale, dtype=float)
    back = tinv[:, None] * tinv[None, :]
    s = (s + s.T) / 2
    best: tuple[float, float, int, np.ndarray] | None = None
    previous = np.inf
    with np.errstate(all="ignore"):
        for step in range(max_steps):
            try:
                asb = a.T @ s @ b + n
                k = np.linalg.solve(r + b.T @ s @ b, asb.T)
                if not np.all(np.isfinite(k)):
                    break
                stein = SteinOperator(a - b @ k)
                if not stein.spectral_radius < 1:
                    break
                term = asb @ k
                residual = a.T @ s @ a - s - term + q
                # elementwise rounding bound of the residual, |E| <= u Σ, and its diagonal
                # majorant: −D <= E <= D for D = u diag(Σ 1) (Gershgorin), so that the error
                # it causes lies between −P and P with Fᵀ P F − P + D = 0
                spread = (np.abs(q) + np.abs(a).T @ np.abs(s) @ np.abs(a) + np.abs(s)
                          + np.abs(asb) @ np.abs(k))
                delta, p = stein.solve((residual + residual.T) / 2, np.diag(_EPS * spread.sum(axis=1)))
            except (np.linalg.LinAlgError, ValueError):
                break
            denominator = max(float(np.linalg.norm(s * back)), np.finfo(float).tiny)
            floor = float(np.linalg.norm(p * back)) / denominator
            correction = float(np.linalg.norm(delta * back)) / denominator
            if not (np.isfinite(floor) and np.isfinite(correction)):
                break
            s_next = s + delta
            s_next = (s_next + s_next.T) / 2
            estimate = correction + floor + _EPS
            if best is None or estimate < best[0]:
                best = (estimate, floor / _EPS, step + 1, s_next)
            if correction <= max(floor, CONVERGED_CORRECTION) or correction > previous / 2:
                break
            previous = correction
            s = s_next
        if best is None:
            return None
        estimate, condition, steps, s = best
        try:
            k = riccati_gain(a, b, r, n, s)
            poles = np.linalg.eigvals(a - b @ k)
        except (np.linalg.LinAlgError, ValueError):
            return None
    if not (np.all(np.isfinite(k)) and np.max(np.abs(poles), initial=0.0) < 1):
        return None
    return Refinement(S=s, K=k, poles=poles, forward_error_estimate=estimate, condition_estimate=condition,
                      steps=steps)
