"""The Stein (discrete Lyapunov) equation of a closed loop, solved on its Schur form.

Solves, for a square ``F`` and symmetric right-hand sides ``C``,

.. math::

    F^T X F - X + C = 0, \\qquad X = \\sum_{k \\ge 0} (F^T)^k C F^k \\quad (\\rho(F) < 1)

with one complex Schur decomposition ``F = Z T Zᴴ`` shared by every right-hand side: the
Newton correction of a Riccati solution and the bound on its rounding error both solve this
equation with the same ``F`` (Bartels and Stewart 1972, in the column-by-column form of
Kitagawa 1977 for the discrete equation).
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as sla

__all__ = ["SteinOperator"]

#: |eigenvalue| below which a column is solved without dividing by it (1 / t_jj would overflow).
_TINY_EIGENVALUE = 1e-150


class SteinOperator:
    """``X ↦ Fᵀ X F − X`` for one ``F``, with its inverse on symmetric matrices.

    Parameters
    ----------
    f : ndarray, shape (n, n)
        Real closed-loop matrix (e.g. ``A − B K``).

    Attributes
    ----------
    eigenvalues : ndarray, shape (n,)
        Eigenvalues of ``F`` (complex), from the Schur form.
    spectral_radius : float
        max |eigenvalue|; the inverse exists when it is below 1 (dimensionless).
    """

    def __init__(self, f: np.ndarray) -> None:
        self._t, self._z = sla.schur(np.asarray(f, dtype=float), output="complex")
        self.eigenvalues = np.diag(self._t).copy()
        self.spectral_radius = float(np.max(np.abs(self.eigenvalues), initial=0.0))

    def solve(self, *rhs: np.ndarray) -> np.ndarray | tuple[np.ndarray, ...]:
        """Symmetric ``X`` with ``Fᵀ X F − X + C = 0``, for one or several ``C`` at once.

        Parameters
        ----------
        *rhs : ndarray, shape (n, n)
            Symmetric right-hand sides ``C``.

        Returns
        -------
        ndarray, shape (n, n), or tuple of them
            Real symmetric solutions, one per right-hand side (a single array for one).
        """
        t, z = self._t, self._z
        n, k = t.shape[0], len(rhs)
        zh = z.conj().T
        f = np.stack([zh @ c @ z for c in rhs])  # (k, n, n)
        th = t.conj().T
        diag = np.diag(th).copy()
        work = th.copy()
        idx = np.arange(n)
        y = np.zeros((k, n, n), dtype=complex)
        # column j of Tᴴ Y T − Y + F = 0 for upper triangular T:
        #   (t_jj Tᴴ − I) y_j = −f_j − Tᴴ Σ_{l<j} y_l t_lj,
        # a lower triangular system, solved as (Tᴴ − I / t_jj) y_j = rhs / t_jj when t_jj ≠ 0
        # (only the diagonal of the work matrix changes from column to column)
        for j in range(n):
            col = -f[:, :, j].T  # (n, k)
            if j:
                col = col - th @ (y[:, :, :j] @ t[:j, j]).T
            lam = t[j, j]
            if abs(lam) < _TINY_EIGENVALUE:
                # a deadbeat mode (t_jj = 0 or nearly): 1 / t_jj would overflow
                y[:, :, j] = sla.solve_triangular(lam * th - np.eye(n), col, lower=True, check_finite=False).T
                continue
            work[idx, idx] = diag - 1 / lam
            y[:, :, j] = sla.solve_triangular(work, col / lam, lower=True, check_finite=False).T
        out = []
        for yi in y:
            x = (z @ yi @ zh).real
            out.append((x + x.T) / 2)
        return out[0] if k == 1 else tuple(out)
