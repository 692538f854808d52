"""Evaluation of :math:`G(s) = C (sI - A)^{-1} B + D` at many complex points (private).

Two routes, both on the diagonally balanced :math:`A_b = T^{-1} A T`
(``scipy.linalg.matrix_balance``; powers of two, so exact):

* **modal** (default): one real eigendecomposition :math:`A_b V = V \\Lambda` in real block
  form (LAPACK ``dgeev``: a complex pair :math:`a \\pm jb` gives the columns ``x, y`` of
  :math:`v = x + jy` and the block ``[[a, b], [-b, a]]``). With :math:`\\tilde C = C_b V`,
  :math:`\\tilde B = V^{-1} B_b`, a real mode k and a pair p contribute

  .. math::

      \\frac{\\tilde c_k \\tilde b_k^T}{s - \\lambda_k}, \\qquad
      \\frac{(s - a)(\\tilde c_x \\tilde b_x^T + \\tilde c_y \\tilde b_y^T)
             + b (\\tilde c_x \\tilde b_y^T - \\tilde c_y \\tilde b_x^T)}{(s - a)^2 + b^2}

  so every point is one column of a single real matrix product
  ``P (ny*nu, n) @ Q (n, ns)`` with the complex ``Q`` viewed as real (the residue
  products ``P`` are real: half the work of a complex product). The pair form keeps
  ``s - a`` and ``b`` apart, so there is no cancellation near a lightly or heavily
  damped pole.
* **hessenberg** (fallback when the eigenvector basis is ill-conditioned, e.g. a defective
  A such as the double zero eigenvalue of an undamped free rigid-body mode):
  :math:`A_b = Q H Q^T` once, then for every point an LU factorisation of the upper
  Hessenberg :math:`sI - H` with adjacent-row partial pivoting (O(n²) per point, backward
  stable), vectorised over a chunk of points.

Outputs that are the derivative of a state (accelerations: :math:`c_i = A_k`,
:math:`d_i = B_k`) are evaluated as :math:`s` times the response of state k, which is the
same function without the cancellation of large terms at low frequency.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import hessenberg, lapack, matrix_balance

__all__ = ["evaluate_transfer", "TransferEvaluator", "MODAL_CONDITION_LIMIT", "balanced", "real_modal_form"]

#: Largest 1-norm condition number of the (column-normalised) eigenvector matrix for which
#: the modal route is used. Near a defective pair the residues grow like cond and cancel,
#: while the eigenvalues move by eps·cond: the modal sum then errs by about eps·cond^1.5
#: relative (measured on [[-1, 1], [0, -1-δ]]: 1e-9 at cond 2e4). 1e4 keeps it below ~4e-10;
#: the shipped plants are at 7 to 5e3.
MODAL_CONDITION_LIMIT = 1e4

#: Bytes of complex workspace the Hessenberg route may hold per chunk of points.
_CHUNK_BYTES = 1 << 25


def balanced(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T⁻¹ A T, T⁻¹ B, C T) with the diagonal power-of-two scaling T of ``matrix_balance``."""
    ab, (scale, _perm) = matrix_balance(a, permute=False, separate=True)
    return ab, b / scale[:, None], c * scale[None, :]


def evaluate_transfer(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, points: np.ndarray,
                      *, method: str = "auto") -> tuple[np.ndarray, str]:
    """G(s) for every s in ``points``: (array (ny, nu, ns), route). See :class:`TransferEvaluator`."""
    evaluator = TransferEvaluator(a, b, c, d, method=method)
    return evaluator(points), evaluator.route


class TransferEvaluator:
    """G(s) = C (sI - A)^{-1} B + D prepared once (balancing, eigen- or Hessenberg form),
    then evaluated at any complex points.

    Parameters
    ----------
    a, b, c, d : ndarray
        Real state-space matrices, shapes (n, n), (n, nu), (ny, n), (ny, nu).
    method : {"auto", "modal", "hessenberg"}
        ``auto``: modal unless the eigenvector basis is ill-conditioned
        (condition number above :data:`MODAL_CONDITION_LIMIT`).

    Attributes
    ----------
    route : str
        ``"modal"``, ``"hessenberg"`` or ``"static"`` (no states).

    Notes
    -----
    Points exactly on an undamped pole give infinite entries (``inf`` or ``complex(inf, nan)``).
    """

    def __init__(self, a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, *, method: str = "auto"):
        if method not in ("auto", "modal", "hessenberg"):
            raise ValueError(f"method must be 'auto', 'modal' or 'hessenberg', got {method!r}")
        a, b, c, d = (np.asarray(x, dtype=float) for x in (a, b, c, d))
        self.shape = (c.shape[0], b.shape[1])
        self.d = d
        self.derivative = derivative_outputs(a, b, c, d) if a.shape[0] else {}
        if self.derivative:
            c, self.d = c.copy(), d.copy()
            for i, k in self.derivative.items():
                c[i], self.d[i] = 0.0, 0.0
                c[i, k] = 1.0
        self._modal: _ModalForm | None = None
        self._hess: tuple[np.ndarray, np.ndarray, np.ndarray, bool] | None = None
        if a.shape[0] == 0 or 0 in self.shape:
            self.route = "static"
            return
        ab, bb, cb = balanced(a, b, c)
        if method != "hessenberg":
            self._modal = _ModalForm.build(ab, bb, cb, force=method == "modal")
        if self._modal is not None:
            self.route = "modal"
            return
        self.route = "hessenberg"
        # solve for the smaller side: G^T = B^T (sI - A^T)^{-1} C^T
        transposed = cb.shape[0] < bb.shape[1]
        if transposed:
            ab, bb, cb = ab.T.copy(), cb.T.copy(), bb.T.copy()
        h, z = hessenberg(ab, calc_q=True, check_finite=False)
        self._hess = (h, z.T @ bb, cb @ z, transposed)

    def __call__(self, points: np.ndarray) -> np.ndarray:
        """G at every point, shape (ny, nu, ns)."""
        points = np.asarray(points, dtype=complex).ravel()
        ny, nu = self.shape
        if self.route == "static":
            g = np.zeros((ny, nu, points.size), dtype=complex)
        elif self._modal is not None:
            g = self._modal.evaluate(points, ny, nu)
        else:
            g = _hessenberg(*self._hess, points)
        if np.any(self.d):
            g += self.d[:, :, None]
        for i in self.derivative:
            g[i] *= points[None, :]
        return g

    def pointwise(self, points: np.ndarray, rows: np.ndarray, cols: np.ndarray) -> np.ndarray:
        """G[rows[f], cols[f]] at points[f] for every f, shape (nf,)."""
        points = np.asarray(points, dtype=complex).ravel()
        rows, cols = np.asarray(rows, dtype=int), np.asarray(cols, dtype=int)
        if self._modal is None:
            return self(points)[rows, cols, np.arange(points.size)]
        g = self._modal.pointwise(points, rows * self.shape[1] + cols) + self.d[rows, cols]
        deriv = np.array([i in self.derivative for i in rows], dtype=bool)
        g[deriv] *= points[deriv]
        return g


def derivative_outputs(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> dict[int, int]:
    """Outputs that are the derivative of a state: {output row i: state k} with c_i = A_k, d_i = B_k.

    Such an output (an acceleration, seed outputs ``<q>_ddot``) is evaluated as
    :math:`s \\, e_k (sI - A)^{-1} B`, which equals :math:`A_k (sI - A)^{-1} B + B_k` exactly:
    the direct form cancels large terms at low frequency (stiff springs) and loses digits.
    Rows that already read one state without feedthrough are left alone.
    """
    candidates = np.flatnonzero((np.count_nonzero(c, axis=1) > 1) | np.any(d, axis=1))
    if candidates.size == 0:
        return {}
    # one broadcast comparison (ny, n, n); a row can only match if its first entry does
    first = np.flatnonzero((c[candidates, None, 0] == a[None, :, 0]).any(axis=1))
    candidates = candidates[first]
    if candidates.size == 0:
        return {}
    match = ((c[candidates, None, :] == a[None, :, :]).all(axis=2)
             & (d[candidates, None, :] == b[None, :, :]).all(axis=2))
    return {int(i): int(np.argmax(row)) for i, row in zip(candidates, match) if row.any()}


def real_modal_form(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(wr, wi, V) of LAPACK ``dgeev`` in real block form, or None if it failed."""
    wr, wi, _vl, vr, info = lapack.dgeev(a, compute_vl=0, compute_vr=1)
    if info != 0 or not (np.all(np.isfinite(wr)) and np.all(np.isfinite(vr))):
        return None
    return wr, wi, vr


class _ModalForm:
    """Residue products P (ny*nu, n) and the poles, in the row order of the weights Q."""

    def __init__(self, p: np.ndarray, real_poles: np.ndarray, pair_re: np.ndarray, pair_im: np.ndarray):
        self.p = p
        self.real_poles = real_poles[:, None]
        self.pair_re = pair_re[:, None]
        self.pair_im = pair_im[:, None]

    @classmethod
    def build(cls, a: np.ndarray, b: np.ndarray, c: np.ndarray, *, force: bool) -> "_ModalForm | None":
        n = a.shape[0]
        ny, nu = c.shape[0], b.shape[1]
        form = real_modal_form(a)
        if form is None:
            return None
        wr, wi, v = form
        lu, piv, info = lapack.dgetrf(v)
        if info != 0:
            return None
        rcond, _ = lapack.dgecon(lu, np.abs(v).sum(axis=0).max(), norm="1")
        if not force and (not np.isfinite(rcond) or rcond * MODAL_CONDITION_LIMIT < 1.0):
            return None
        bt, _ = lapack.dgetrs(lu, piv, b)
        ct = c @ v
        real = np.flatnonzero(wi == 0)
        first = np.flatnonzero(wi > 0)          # dgeev: column j = x, j + 1 = y of v = x + jy
        second = first + 1
        nr, npair = real.size, first.size
        p = np.empty((ny * nu, n))
        p[:, :nr] = (ct[:, real].T[:, :, None] * bt[real][:, None, :]).reshape(nr, ny * nu).T
        cx, cy = ct[:, first].T[:, :, None], ct[:, second].T[:, :, None]
        bx, by = bt[first][:, None, :], bt[second][:, None, :]
        p[:, nr:nr + npair] = (cx * bx + cy * by).reshape(npair, ny * nu).T
        p[:, nr + npair:] = (cx * by - cy * bx).reshape(npair, ny * nu).T
        return cls(p, wr[real], wr[first], wi[first])

    def weights(self, points: np.ndarray) -> np.ndarray:
        """Q (n, ns): 1/(s - λ) for real poles, (s - a) q and b q for pairs."""
        nr, npair = self.real_poles.shape[0], self.pair_re.shape[0]
        q = np.empty((nr + 2 * npair, points.size), dtype=complex)
        with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
            np.subtract(points[None, :], self.real_poles, out=q[:nr])
            np.reciprocal(q[:nr], out=q[:nr])
            _pair_weights(points, self.pair_re, self.pair_im, q[nr:nr + npair], q[nr + npair:])
        return q

    def evaluate(self, points: np.ndarray, ny: int, nu: int) -> np.ndarray:
        q = self.weights(points)
        # Real P times complex Q as one real product on the interleaved (re, im) view of Q.
        g = (self.p @ q.view(float)).view(complex).reshape(ny, nu, points.size)
        if not np.isfinite(q.view(float).sum()):  # a point exactly on a pole
            _mark_poles(g)
        return g

    def pointwise(self, points: np.ndarray, channels: np.ndarray) -> np.ndarray:
        q = self.weights(points)
        with np.errstate(invalid="ignore"):
            g = np.einsum("fk,kf->f", self.p[channels], q)
        _mark_poles(g)
        return g


def _pair_weights(s: np.ndarray, a: np.ndarray, b: np.ndarray, shifted_out: np.ndarray,
                  imag_out: np.ndarray) -> None:
    """(s - a) q and b q with q = 1 / ((s - a)² + b²), written into the two outputs.

    In place on two arrays: this elementwise part costs as much as the matrix product.
    """
    np.subtract(s[None, :], a, out=shifted_out)
    np.multiply(shifted_out, shifted_out, out=imag_out)
    imag_out += b * b
    np.reciprocal(imag_out, out=imag_out)
    shifted_out *= imag_out
    imag_out *= b


def _mark_poles(g: np.ndarray) -> None:
    # 0 * inf in the product gives nan at a point exactly on a pole: report it as infinite
    bad = np.isnan(g)
    if bad.any():
        g[bad] = complex(np.inf, np.nan)


def _hessenberg(h: np.ndarray, bh: np.ndarray, ch: np.ndarray, transposed: bool, points: np.ndarray) -> np.ndarray:
    n, m = bh.shape
    ny = ch.shape[0]
    chunk = max(1, _CHUNK_BYTES // (16 * n * (n + m)))
    g = np.empty((ny, m, points.size), dtype=complex)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for start in range(0, points.size, chunk):
            x = _hessenberg_solve(h, bh, points[start:start + chunk])
            g[:, :, start:start + chunk] = np.matmul(ch, x).transpose(1, 2, 0)
    _mark_poles(g)
    return g.transpose(1, 0, 2).copy() if transposed else g


def _hessenberg_solve(h: np.ndarray, b: np.ndarray, s: np.ndarray) -> np.ndarray:
    """X[k] = (s_k I - H)^{-1} B for upper Hessenberg H, shape (ns, n, nu).

    Gaussian elimination on the augmented rows ``[s_k I - H | B]`` of all points at once:
    rows k and k+1 are the only ones with an entry in column k, so partial pivoting is a
    swap of the two; then one triangular solve (LAPACK ``ztrtrs``) per point.
    """
    n, nu = b.shape
    ns = s.size
    aug = np.empty((ns, n, n + nu), dtype=complex)
    aug[:, :, :n] = -h[None, :, :]
    aug[:, :, n:] = b[None, :, :]
    diag = np.arange(n)
    aug[:, diag, diag] += s[:, None]
    for k in range(n - 1):
        cur = aug[:, k, k:]
        nxt = aug[:, k + 1, k:]
        swap = np.abs(nxt[:, 0]) > np.abs(cur[:, 0])
        if swap.any():
            tmp = cur[swap]
            cur[swap] = nxt[swap]
            nxt[swap] = tmp
        nxt -= (nxt[:, 0] / cur[:, 0])[:, None] * cur
    x = np.empty((ns, n, nu), dtype=complex)
    for k in range(ns):
        u = aug[k, :, :n]
        if np.all(np.diagonal(u) != 0):
            x[k], _info = lapack.ztrtrs(u, aug[k, :, n:], lower=0)
        else:  # the point is an eigenvalue of A
            x[k] = np.inf
    return x
