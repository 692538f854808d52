"""The canonical numbers of a gain file: what makes its bytes the same on every machine.

A design's gains come from Riccati solves, eigendecompositions and matrix exponentials whose
last bits depend on the CPU and the BLAS kernels (on one machine, perturbing the inputs of
those LAPACK calls by 4e-16 moves the waist design's gains by up to 1.2e-11 relative, turns
structural zeros into ±1e-15 noise and the ankle's fourfold closed-loop pole at z = 0 into a
ring of radius 1.6e-6). A :class:`~compliantctl.io.gain_file.GainSet` therefore holds, and a
gain file writes, canonical numbers (``docs/gain-file-schema.md``, "Canonical numbers"):

* every float rounded to :data:`SIGNIFICANT_DIGITS` significant decimal digits
  (relative error at most ``0.5 · 10^(1 - SIGNIFICANT_DIGITS)``), ``-0.0`` written ``0.0``;
* entries below :data:`ROUNDING_NOISE_FLOOR` of their own scale (the rank-one scale
  ``r_i c_j / m`` of entry (i, j) from its row's and column's largest |entry| and the
  matrix's, so rows and columns in different units are judged apart) written 0: that is the
  rounding noise of a structural zero, which differs between CPUs; in the steady-state feedforward
  ``[N_x; N_u]`` (one linear solve, whose conditioning leaves ~1e-10 on its zeros) entries
  below :data:`FEEDFORWARD_ZERO_FLOOR` of their column's largest;
* margins rounded to :data:`MARGIN_DIGITS` significant digits (their grid's accuracy);
* closed-loop poles closer than :data:`POLE_CLUSTER` to each other (a defective eigenvalue,
  e.g. the deadbeat poles of the delay states, splits by ~ε^(1/m)) written as the cluster's
  mean (well conditioned: a trace), each part rounded to :data:`POLE_DECIMALS` decimal
  places (|z| ≤ 1 in a stable design), sorted by real then imaginary part.

Rounding cannot make every value immune: one whose platform variation straddles a rounding
boundary still flips its last digit. With variations ≤ 1e-11 relative the chance is about
1 in 10 for such a number and 1e-3 for a typical one (~1e-14), against certainty for the raw
float64 bits. All functions are idempotent.
"""

from __future__ import annotations

from dataclasses import is_dataclass, replace
from typing import Any

import numpy as np

__all__ = ["SIGNIFICANT_DIGITS", "MARGIN_DIGITS", "ROUNDING_NOISE_FLOOR", "FEEDFORWARD_ZERO_FLOOR", "POLE_CLUSTER", "POLE_DECIMALS",
           "canonical_float", "canonical_matrix", "canonical_table", "canonical_feedforward", "canonical_poles", "canonical_controller",
           "canonical_tree"]

#: Significant decimal digits kept of every float in a gain file (relative error ≤ 5e-12). Nine
#: digits moved the closed loop of the legs designs visibly (spectral radius by 8e-6, the DC
#: tracking gain by 4e-5: their poles are that sensitive to the gains); twelve move it by ~1e-8.
SIGNIFICANT_DIGITS = 12
#: Significant digits of the margins (gain, phase, modulus, disk margins and their
#: frequencies): they are interpolated between neighbours of the design's frequency grid
#: (0.4 % apart), so their accuracy is ~1e-5 and further digits only carry the amplified
#: rounding of the computation (a 1e-14 change of a waist input moved a crossover by 3e-12).
MARGIN_DIGITS = 6
#: Share of an entry's rank-one scale ``r_i c_j / m`` (row max × column max / matrix max)
#: below which it is written 0: 64 ε, a few roundings of the products that formed it. A
#: matrix-wide floor (1e-11 of the largest entry) zeroed genuine entries of the
#: double-support legs controller, whose rows and columns span many decades; judged against
#: its own row and column an entry that small is indistinguishable from rounding.
ROUNDING_NOISE_FLOOR = 64 * np.finfo(float).eps
#: Share of a reference column's largest |entry| of ``[N_x; N_u]`` below which it is 0 (the
#: shipped designs leave ≤ 2.6e-10 on their structural zeros, genuine entries are ≥ 0.5).
FEEDFORWARD_ZERO_FLOOR = 1e-8
#: Distance in the z-plane under which closed-loop poles are one cluster (single linkage).
POLE_CLUSTER = 1e-5
#: Decimal places of the written poles' real and imaginary parts (|z| ≤ 1): coarser than a
#: cluster mean's error (~eps ||A_cl||, 2e-12 for the knee's deadbeat pair).
POLE_DECIMALS = 9


def canonical_float(value: float, digits: int = SIGNIFICANT_DIGITS) -> float:
    """``value`` rounded to ``digits`` significant digits, ``-0.0`` → ``0.0``.

    Parameters
    ----------
    value : float
        Any float (unit unchanged); ``inf`` and ``nan`` are returned as they are.
    digits : int, optional
        Significant decimal digits kept: :data:`SIGNIFICANT_DIGITS` (default) or
        :data:`MARGIN_DIGITS` for the margins.

    Returns
    -------
    float
        The nearest float to the decimal rounding (round-half-even on the exact binary value).

    Examples
    --------
    >>> canonical_float(0.1 + 0.2), canonical_float(-0.0), canonical_float(-2245.5947441130174)
    (0.3, 0.0, -2245.59474411)
    """
    x = float(value)
    if not np.isfinite(x):
        return x
    return float(f"{x:.{digits - 1}e}") + 0.0


def _rounded(values: np.ndarray, digits: int = SIGNIFICANT_DIGITS) -> np.ndarray:
    flat = [canonical_float(v, digits) for v in values.ravel()]
    return np.array(flat, dtype=float).reshape(values.shape)


def canonical_matrix(values: Any) -> np.ndarray:
    """A gain or controller matrix with its structural zeros cleaned and every entry rounded.

    Parameters
    ----------
    values : array_like of float
        Any shape (the units are the matrix's own).

    Returns
    -------
    ndarray of float
        Same shape: entries with ``|x_ij| < ROUNDING_NOISE_FLOOR · r_i c_j / m`` set to 0
        (``r_i``, ``c_j``: largest |entry| of row i and column j; ``m``: of the matrix), the
        rest rounded by :func:`canonical_float`.
    """
    arr = np.array(values, dtype=float)
    if arr.size == 0:
        return arr
    if arr.ndim == 2:
        mag = np.abs(np.where(np.isfinite(arr), arr, 0.0))
        top = mag.max()
        if top > 0:
            scale = mag.max(axis=1, keepdims=True) * mag.max(axis=0, keepdims=True) / top
            arr[mag < ROUNDING_NOISE_FLOOR * scale] = 0.0
    return _rounded(arr)


def canonical_feedforward(nx: Any, nu: Any) -> tuple[np.ndarray, np.ndarray]:
    """``(N_x, N_u)`` cleaned per reference column of the stacked ``[N_x; N_u]``, then rounded.

    Parameters
    ----------
    nx : array_like, shape (n_states, n_references)
        Steady state per unit reference [state unit / reference unit].
    nu : array_like, shape (n_commands, n_references)
        Steady command per unit reference [command unit / reference unit].

    Returns
    -------
    (ndarray, ndarray)
        The two blocks, entries below ``FEEDFORWARD_ZERO_FLOOR`` of their column's largest
        set to 0, then as :func:`canonical_matrix`.
    """
    nx, nu = np.array(nx, dtype=float), np.array(nu, dtype=float)
    stacked = np.vstack([nx, nu]) if nx.size or nu.size else np.zeros((nx.shape[0] + nu.shape[0], 0))
    if stacked.size:
        column = np.max(np.abs(stacked), axis=0, keepdims=True)
        stacked[np.abs(stacked) < FEEDFORWARD_ZERO_FLOOR * column] = 0.0
    return canonical_matrix(stacked[:nx.shape[0]]), canonical_matrix(stacked[nx.shape[0]:])


def canonical_poles(poles: Any) -> np.ndarray:
    """Closed-loop z-plane poles with clusters merged to their mean, rounded and sorted.

    Parameters
    ----------
    poles : array_like of complex
        z-plane poles (dimensionless).

    Returns
    -------
    ndarray of complex
        One entry per pole (a cluster's members all become its mean), real and imaginary
        parts rounded to :data:`POLE_DECIMALS` decimal places, sorted by real then
        imaginary part.
    """
    z = np.array(poles, dtype=complex).ravel()
    if z.size == 0:
        return z
    # single-linkage clusters: union of every pair closer than POLE_CLUSTER
    label = np.arange(z.size)
    close = np.abs(z[:, None] - z[None, :]) < POLE_CLUSTER
    for i, j in zip(*np.nonzero(np.triu(close, 1))):
        a, b = label[i], label[j]
        if a != b:
            label[label == max(a, b)] = min(a, b)
    merged = np.array([z[label == label[i]].mean() for i in range(z.size)])
    re = np.round(merged.real, POLE_DECIMALS) + 0.0
    im = np.round(merged.imag, POLE_DECIMALS) + 0.0
    order = np.lexsort((im, re))
    return re[order] + 1j * im[order]


def canonical_tree(value: Any, digits: int = SIGNIFICANT_DIGITS) -> Any:
    """Every float of a nested table (dicts, lists, tuples, arrays) through :func:`canonical_float`.

    Parameters
    ----------
    value : Any
        Plant parameters, operating point, margins…; strings, ints and bools pass unchanged.
    digits : int, optional
        Significant digits kept (see :func:`canonical_float`).

    Returns
    -------
    Any
        The same structure (a mapping becomes a dict, a tuple a tuple) with canonical floats.
    """
    if isinstance(value, dict) or hasattr(value, "items"):
        return {k: canonical_tree(v, digits) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return type(value)(canonical_tree(v, digits) for v in value)
    if isinstance(value, np.ndarray) and value.dtype.kind == "f":
        return _rounded(value, digits)
    if isinstance(value, (float, np.floating)):
        return canonical_float(value, digits)
    return value


def canonical_table(values: Any) -> dict:
    """A table of one quantity by name (a trim's commands, currents…) with its rounding noise cleaned.

    Parameters
    ----------
    values : mapping of str to float
        SI values by name (the table's own units).

    Returns
    -------
    dict
        Entries below :data:`ROUNDING_NOISE_FLOOR` of the table's largest |value| set to 0 (the
        noise a solve leaves where the value is 0, e.g. the waist's holding V2, 6e-17 V against
        0.42 V), the rest rounded by :func:`canonical_float`.
    """
    table = {k: float(v) for k, v in values.items()}
    finite = [abs(v) for v in table.values() if np.isfinite(v)]
    top = max(finite, default=0.0)
    return {k: 0.0 if abs(v) < ROUNDING_NOISE_FLOOR * top else canonical_float(v) for k, v in table.items()}


def canonical_controller(controller: Any) -> Any:
    """The controller rebuilt with canonical ``Ts`` [s] and ``A``, ``B``, ``C``, ``D`` matrices.

    Parameters
    ----------
    controller : DiscreteController
        Any frozen dataclass with those fields; another object is returned unchanged.

    Returns
    -------
    DiscreteController
        A new controller (``dataclasses.replace``, so its own checks run again).
    """
    if not is_dataclass(controller):
        return controller
    c = controller
    return replace(c, Ts=canonical_float(c.Ts), A=canonical_matrix(c.A), B=canonical_matrix(c.B),
                   C=canonical_matrix(c.C), D=canonical_matrix(c.D))
