"""Evaluation of C (sI - A)^{-1} B + D at many complex points (private)."""

from __future__ import annotations

import numpy as np

__all__ = ["evaluate_transfer"]


def evaluate_transfer(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray,
                      points: np.ndarray) -> tuple[np.ndarray, str]:
    """G(s) for every s in ``points``: array (ny, nu, ns) and the route used."""
    n = a.shape[0]
    ny, nu = c.shape[0], b.shape[1]
    g = np.empty((ny, nu, points.size), dtype=complex)
    if n == 0:
        g[:] = d[:, :, None]
        return g, "static"
    eye = np.eye(n)
    with np.errstate(divide="ignore", invalid="ignore"):
        for k, s in enumerate(points):
            g[:, :, k] = c @ np.linalg.solve(s * eye - a, b) + d
    return g, "direct"
