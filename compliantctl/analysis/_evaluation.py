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
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import hessenberg, lapack, matrix_balance

__all__ = ["evaluate_transfer", "MODAL_CONDITION_LIMIT", "balanced"]

#: Largest 1-norm condition number of the (column-normalised) eigenvector matrix for which
#: the modal route is used. The modal sum loses about log10(cond) digits against the
#: Hessenberg route; 1e5 keeps its relative error near 1e-11 and well inside 1e-9.
MODAL_CONDITION_LIMIT = 1e5

#: Bytes of complex workspace the Hessenberg route may hold per chunk of points.
_CHUNK_BYTES = 1 << 25


def balanced(a: np.ndarray, b: np.ndarray, c: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(T⁻¹ A T, T⁻¹ B, C T) with the diagonal power-of-two scaling T of ``matrix_balance``."""
    ab, (scale, _perm) = matrix_balance(a, permute=False, separate=True)
    return ab, b / scale[:, None], c * scale[None, :]


def evaluate_transfer(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray, points: np.ndarray,
                      *, method: str = "auto") -> tuple[np.ndarray, str]:
    """G(s) for every s in ``points``.

    Parameters
    ----------
    a, b, c, d : ndarray
        Real state-space matrices, shapes (n, n), (n, nu), (ny, n), (ny, nu).
    points : ndarray, shape (ns,)
        Complex evaluation points (s = jω, or z = e^{jωT}).
    method : {"auto", "modal", "hessenberg"}
        ``auto``: modal unless the eigenvector basis is ill-conditioned.

    Returns
    -------
    (ndarray, str)
        The response, shape (ny, nu, ns), and the route used. Points on an undamped pole
        give infinite entries (``inf`` or ``complex(inf, nan)``).
    """
    n = a.shape[0]
    ny, nu = c.shape[0], b.shape[1]
    points = np.asarray(points, dtype=complex).ravel()
    if n == 0 or ny == 0 or nu == 0:
        return np.broadcast_to(d[:, :, None], (ny, nu, points.size)).astype(complex), "static"
    if method not in ("auto", "modal", "hessenberg"):
        raise ValueError(f"method must be 'auto', 'modal' or 'hessenberg', got {method!r}")
    derivative = derivative_outputs(a, b, c, d)
    if derivative:
        c, d = c.copy(), d.copy()
        for i, k in derivative.items():
            c[i], d[i] = 0.0, 0.0
            c[i, k] = 1.0
    ab, bb, cb = balanced(a, b, c)
    g = _modal(ab, bb, cb, points, force=method == "modal") if method != "hessenberg" else None
    route = "modal" if g is not None else "hessenberg"
    if g is None:
        g = _hessenberg(ab, bb, cb, points)
    g = _add_feedthrough(g, d)
    for i in derivative:
        g[i] *= points[None, :]
    return g, route


def derivative_outputs(a: np.ndarray, b: np.ndarray, c: np.ndarray, d: np.ndarray) -> dict[int, int]:
    """Outputs that are the derivative of a state: {output row i: state k} with c_i = A_k, d_i = B_k.

    Such an output (an acceleration, seed outputs ``<q>_ddot``) is evaluated as
    :math:`s\,e_k (sI - A)^{-1} B`, which equals :math:`A_k (sI - A)^{-1} B + B_k` exactly:
    the direct form cancels large terms at low frequency (stiff springs) and loses digits.
    Rows that already read one state without feedthrough are left alone.
    """
    found: dict[int, int] = {}
    for i in range(c.shape[0]):
        if np.count_nonzero(c[i]) <= 1 and not np.any(d[i]):
            continue
        match = np.flatnonzero((a == c[i]).all(axis=1) & (b == d[i]).all(axis=1))
        if match.size:
            found[i] = int(match[0])
    return found


def _add_feedthrough(g: np.ndarray, d: np.ndarray) -> np.ndarray:
    if np.any(d):
        g += d[:, :, None]
    return g


def real_modal_form(a: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """(wr, wi, V) of LAPACK ``dgeev`` in real block form, or None if it failed."""
    wr, wi, _vl, vr, info = lapack.dgeev(a, compute_vl=0, compute_vr=1)
    if info != 0 or not (np.all(np.isfinite(wr)) and np.all(np.isfinite(vr))):
        return None
    return wr, wi, vr


def _modal(a: np.ndarray, b: np.ndarray, c: np.ndarray, points: np.ndarray, *, force: bool) -> np.ndarray | None:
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
    # P (ny*nu, n) real residue products, Q (n, ns) complex weights, same order of rows.
    p = np.empty((ny * nu, n))
    q = np.empty((n, points.size), dtype=complex)
    nr, npair = real.size, first.size
    p[:, :nr] = (ct[:, real].T[:, :, None] * bt[real][:, None, :]).reshape(nr, ny * nu).T
    cx, cy = ct[:, first].T[:, :, None], ct[:, second].T[:, :, None]
    bx, by = bt[first][:, None, :], bt[second][:, None, :]
    p[:, nr:nr + npair] = (cx * bx + cy * by).reshape(npair, ny * nu).T
    p[:, nr + npair:] = (cx * by - cy * bx).reshape(npair, ny * nu).T
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        q[:nr] = 1.0 / (points[None, :] - wr[real][:, None])
        _pair_weights(points, wr[first][:, None], wi[first][:, None], q[nr:nr + npair], q[nr + npair:])
    # Real P times complex Q as one real product on the interleaved (re, im) view of Q.
    g = (p @ q.view(float)).view(complex).reshape(ny, nu, points.size)
    if not np.isfinite(q.view(float).sum()):  # a point exactly on a pole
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


def _hessenberg(a: np.ndarray, b: np.ndarray, c: np.ndarray, points: np.ndarray) -> np.ndarray:
    ny, nu = c.shape[0], b.shape[1]
    if ny < nu:  # solve for the smaller side: G^T = B^T (sI - A^T)^{-1} C^T
        return _hessenberg(a.T.copy(), c.T.copy(), b.T.copy(), points).transpose(1, 0, 2)
    h, z = hessenberg(a, calc_q=True, check_finite=False)
    bh, ch = z.T @ b, c @ z
    n = a.shape[0]
    chunk = max(1, _CHUNK_BYTES // (16 * n * (n + nu)))
    g = np.empty((ny, nu, points.size), dtype=complex)
    with np.errstate(divide="ignore", invalid="ignore"):
        for start in range(0, points.size, chunk):
            s = points[start:start + chunk]
            x = _hessenberg_solve(h, bh, s)
            g[:, :, start:start + chunk] = np.matmul(ch, x).transpose(1, 2, 0)
    _mark_poles(g)
    return g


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
