"""Assembling J, B, K from inertias, grounded dampers and springs.

K = Σ k_s c_s c_sᵀ over the springs (δ_s = c_s · q), which is symmetric positive semi-definite
by construction; B = diag(grounded dampers) + Σ b_s c_s c_sᵀ + α K (seed: diag(...) + αK).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Sequence

import numpy as np

from .model import Spring

__all__ = ["spring_matrix", "assemble", "coefficients"]


def coefficients(coordinates: Sequence[str], **weights: float) -> np.ndarray:
    """Deflection coefficients c over ``coordinates`` from ``name=weight`` pairs."""
    c = np.zeros(len(coordinates))
    for name, w in weights.items():
        c[list(coordinates).index(name)] = w
    return c


def spring_matrix(springs: Sequence[Spring], n: int, attr: str = "stiffness") -> np.ndarray:
    """Σ v_s c_s c_sᵀ with v_s the spring's ``attr`` (stiffness or damping)."""
    m = np.zeros((n, n))
    for s in springs:
        m += getattr(s, attr) * np.outer(s.coefficients, s.coefficients)
    return m


def assemble(springs: Sequence[Spring], grounded_damping: Sequence[float], alpha: float,
             stiffness_correction: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray, tuple[Spring, ...]]:
    """K, B and the springs with their Rayleigh damping share α k_s added.

    Parameters
    ----------
    springs : sequence of Spring
        Elements with their parallel damping (without αk).
    grounded_damping : sequence of float
        Diagonal damping to ground per coordinate [N m s/rad].
    alpha : float
        Rayleigh factor α [s].
    stiffness_correction : array, optional
        Added to K (the seed waist's asymmetric term); αK uses the corrected K.
    """
    n = len(grounded_damping)
    k = spring_matrix(springs, n)
    if stiffness_correction is not None:
        k = k + stiffness_correction
    b = np.diag(np.asarray(grounded_damping, dtype=float)) + spring_matrix(springs, n, "damping") + alpha * k
    out = tuple(replace(s, damping=s.damping + alpha * s.stiffness) for s in springs)
    return k, b, out
