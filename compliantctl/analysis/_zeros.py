"""Zeros of one SISO channel of a state-space model (private).

The zeros of :math:`g(s) = c (sI - A)^{-1} b + d` are the finite generalised eigenvalues of
the Rosenbrock pencil

.. math::

    \\begin{bmatrix} A & b \\\\ c & d \\end{bmatrix} - s
    \\begin{bmatrix} I & 0 \\\\ 0 & 0 \\end{bmatrix}

(QZ, ``scipy.linalg.eig``), with A diagonally balanced first. The pencil's infinite
eigenvalues (one per unit of relative degree, plus one) come out of QZ with a tiny
``beta``: eigenvalues beyond :data:`FINITE_LIMIT` times the scale of A are dropped.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import eig

from ._evaluation import balanced

__all__ = ["siso_zeros", "FINITE_LIMIT"]

#: A generalised eigenvalue larger than this times ‖A_b‖ (balanced) is taken as infinite.
FINITE_LIMIT = 1e8


def siso_zeros(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: float) -> np.ndarray:
    """Finite zeros [rad/s] of one channel, sorted by magnitude.

    Parameters
    ----------
    a : ndarray, shape (n, n)
    b : ndarray, shape (n,)
    c : ndarray, shape (n,)
    d : float

    Returns
    -------
    ndarray of complex
        Empty for a channel that is identically zero or has no finite zero.
    """
    n = a.shape[0]
    if n == 0:
        return np.zeros(0, dtype=complex)
    ab, bb, cb = balanced(np.asarray(a, dtype=float), np.asarray(b, dtype=float).reshape(n, 1),
                          np.asarray(c, dtype=float).reshape(1, n))
    if not np.any(bb) or (not np.any(cb) and d == 0):
        return np.zeros(0, dtype=complex)
    pencil = np.block([[ab, bb], [cb, np.array([[float(d)]])]])
    mass = np.zeros((n + 1, n + 1))
    mass[:n, :n] = np.eye(n)
    alpha, beta = eig(pencil, mass, right=False, homogeneous_eigvals=True, check_finite=False)
    scale = max(np.abs(ab).max(), np.finfo(float).tiny)
    finite = np.abs(alpha) < FINITE_LIMIT * scale * np.abs(beta)
    zeros = alpha[finite] / beta[finite]
    return zeros[np.argsort(np.abs(zeros), kind="stable")]
