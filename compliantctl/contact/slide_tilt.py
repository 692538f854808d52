"""How far a welded sole would slide or tilt where its wrench leaves the friction cone or its edge, quasi-statically.

The companion of :mod:`compliantctl.contact.spin_slip` for the other two ways a welded sole's
wrench fails while the sole still presses (f_z > 0). A welded run holds each sole rigidly; in
double support the closed chain's internal wrench is what overloads a lightly loaded sole, and
a real sole relieves it by moving — as far as brings its wrench back to the limit, through the
chain's stiffness against that motion (:func:`compliantctl.legs.closure_stiffness.sole_motion_stiffness`):

- **slide** (tangential force f_t above μ f_z): the sole translates by δ in its plane, its other
  four motions held, and the chain's tangential stiffness K_t relieves K_t δ. Friction is
  dissipative, so δ follows the play operator on the plane (the stop on the disk of radius
  μ f_z):

  .. math::

      g_k = f_{t,k} - K_k\\,\\delta_{k-1}, \\qquad
      \\delta_k = \\delta_{k-1} + \\frac{\\max(0, |g_k| - \\mu f_{z,k})}{K_k}\\,\\frac{g_k}{|g_k|}

  (radial return, exact for an isotropic K; K is the softest the chain resists a slide in any
  direction — the smallest singular value of its tangential block — so the estimate is the
  larger). The result is the slide's path ∫|dδ| and its largest |δ|.

- **tilt** (centre of pressure beyond edge i by d_i): the wrench's moment about that edge line,
  M_i = f_z d_i, pulls the sole's far side down; freed, the sole rotates about the edge by
  φ_i = M_i / K_i (K_i the chain's stiffness against that rotation, its other five motions held)
  and lifts its far rim by h_i = φ_i ℓ_i (ℓ_i the sole's largest distance from the edge's line).
  A tilt dissipates nothing: the sole lands back when the moment falls (no memory), and the
  result is the largest lift h.

A sole that leaves the ground (``held`` false, or f_z ≤ 0) starts its next contact afresh. First
order, as the spin's estimate: small motions that leave the welded run's motion and the other
wrench components unchanged; a chain quasi-static at the motion's time scale; the relief one
sole's motion brings the other sole (which must carry it) not credited; slide and spin, and tilts
about two edges at a corner, each estimated alone. In single support no chain relieves a stance
sole's wrench (the motion sets it): there a slide or tilt is real, and the caller gives no
``held`` samples.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .._readonly import freeze_arrays
from ..errors import ParameterError
from ._series import check_nondecreasing, check_positive_stiffness, pressed_samples
from .sole import SolePolygon

__all__ = ["SoleSlide", "sole_slide", "EdgeTilt", "edge_tilt", "slide_of_wrenches", "tilt_of_wrenches", "sole_levers"]


@dataclass(frozen=True, eq=False)
class SoleSlide:
    """The quasi-static slide of one sole along a run (module docstring).

    Attributes
    ----------
    time : ndarray, shape (N,)
        Sample times [s].
    displacement : ndarray, shape (N, 2)
        δ, the sole's slide in its plane since its contact began [m] (0 off the ground).
    relieved_force : ndarray, shape (N, 2)
        f_t − K δ, the tangential force the sliding sole carries [N] (nan off the ground).
    path : float
        ∫|dδ| over the run [m].
    max_displacement : float
        Largest |δ| [m].
    """

    time: np.ndarray
    displacement: np.ndarray
    relieved_force: np.ndarray
    path: float
    max_displacement: float

    def __post_init__(self) -> None:
        freeze_arrays(self)


@dataclass(frozen=True, eq=False)
class EdgeTilt:
    """The quasi-static tilt of one sole about its edges along a run (module docstring).

    Attributes
    ----------
    time : ndarray, shape (N,)
        Sample times [s].
    angle : ndarray, shape (N,)
        φ, the sole's tilt about the edge it tilts most about [rad] (0 flat or off the ground).
    edge : ndarray of int, shape (N,)
        That edge (−1 where the sole lies flat or is off the ground).
    lift : ndarray, shape (N,)
        h = φ ℓ, how high the tilt lifts the sole's far rim [m].
    max_lift : float
        Largest h over the run [m].
    max_angle : float
        Largest φ [rad].
    """

    time: np.ndarray
    angle: np.ndarray
    edge: np.ndarray
    lift: np.ndarray
    max_lift: float
    max_angle: float

    def __post_init__(self) -> None:
        freeze_arrays(self)


def sole_slide(time, tangential_force, limit, stiffness) -> SoleSlide:
    """The slide of a welded sole that keeps its tangential force within friction (module docstring).

    Parameters
    ----------
    time : array_like, shape (N,)
        Sample times [s], nondecreasing.
    tangential_force : array_like, shape (N, 2)
        f_t, the welded run's tangential ground force on the sole, its axes [N].
    limit : array_like, shape (N,)
        μ f_z, the largest tangential force friction holds [N] (≥ 0); nan where the sole is off
        the ground (its contact ends there).
    stiffness : float or array_like, shape (N,)
        K, the closed chain's tangential stiffness at the sole [N/m] (> 0; ``inf``: rigid, the
        slide then 0).

    Returns
    -------
    SoleSlide
        δ per sample [m], the relieved force [N], the path and the largest slide [m].

    Raises
    ------
    ParameterError
        Shapes that differ, a stiffness not positive, a negative limit, times that decrease.

    Examples
    --------
    A push 3 N past a 10 N limit through a chain of 1e5 N/m slides the sole 30 µm, and it
    stays there when the push falls back:

    >>> import numpy as np
    >>> f = np.array([[0.0, 0.0], [10.0, 0.0], [13.0, 0.0], [5.0, 0.0]])
    >>> s = sole_slide(np.arange(4.0), f, np.full(4, 10.0), 1e5)
    >>> print(np.round(s.displacement[:, 0] * 1e6, 6), round(s.path * 1e6, 6))
    [ 0.  0. 30. 30.] 30.0
    """
    t = np.asarray(time, dtype=float)
    f = np.asarray(tangential_force, dtype=float)
    r = np.asarray(limit, dtype=float)
    k = np.broadcast_to(np.asarray(stiffness, dtype=float), t.shape) if np.ndim(stiffness) == 0 \
        else np.asarray(stiffness, dtype=float)
    if not (t.ndim == 1 and f.shape == (t.size, 2) and r.shape == t.shape == k.shape):
        raise ParameterError(f"sole slide: time {t.shape}, tangential force {f.shape}, limit {r.shape} and "
                             f"stiffness {k.shape}; expected (N,), (N, 2), (N,) and (N,)")
    check_nondecreasing("sole slide", t)
    held = np.isfinite(r) & np.all(np.isfinite(f), axis=1)
    check_positive_stiffness("sole slide: the stiffness", t, np.where(held, k, 1.0), "N/m")
    if np.any(r[held] < 0):
        j = int(np.flatnonzero(held & (r < 0))[0])
        raise ParameterError(f"sole slide: the friction limit at t = {t[j]:.6g} s is {r[j]:.6g} N; expected >= 0")
    shift = np.zeros(f.shape)
    relieved = np.full(f.shape, np.nan)
    dx = dy = path = 0.0
    fx, fy, lim, kk, hold = f[:, 0].tolist(), f[:, 1].tolist(), r.tolist(), k.tolist(), held.tolist()
    for i in range(t.size):      # plain floats: a walk's 18 000 samples a sole
        if not hold[i]:
            dx = dy = 0.0        # off the ground: the next contact starts afresh
            continue
        if math.isinf(kk[i]):    # rigid: any excess relieved by a vanishing slide
            dx = dy = 0.0
            gx, gy = fx[i], fy[i]
            size = math.hypot(gx, gy)
            scale = 1.0 if size <= lim[i] else lim[i] / size
            cx, cy = gx * scale, gy * scale
        else:
            cx, cy = fx[i] - kk[i] * dx, fy[i] - kk[i] * dy
            size = math.hypot(cx, cy)
            if size > lim[i]:
                excess = (size - lim[i]) / kk[i]
                dx += excess * cx / size
                dy += excess * cy / size
                path += excess
                cx, cy = fx[i] - kk[i] * dx, fy[i] - kk[i] * dy
        shift[i] = (dx, dy)
        relieved[i] = (cx, cy)
    return SoleSlide(time=t, displacement=shift, relieved_force=relieved, path=float(path),
                     max_displacement=float(np.max(np.hypot(shift[:, 0], shift[:, 1]))) if t.size else 0.0)


def edge_tilt(time, excess_moment, stiffness, lever) -> EdgeTilt:
    """The tilt of a welded sole about its edges that brings its centre of pressure back onto them (module docstring).

    Parameters
    ----------
    time : array_like, shape (N,)
        Sample times [s].
    excess_moment : array_like, shape (N, E)
        M_i = f_z max(0, d_i): the moment about each edge's line that the sole cannot carry [N m]
        (0 inside; nan off the ground).
    stiffness : array_like, shape (N, E)
        K_i, the chain's stiffness against a rotation about each edge [N m/rad] (> 0; ``inf``: rigid).
    lever : array_like, shape (E,)
        ℓ_i, the sole's largest distance from each edge's line [m] (≥ 0).

    Returns
    -------
    EdgeTilt
        φ and h per sample, the edge, the largest lift [m] and angle [rad].

    Raises
    ------
    ParameterError
        Shapes that differ, a stiffness not positive, a negative moment or lever.

    Examples
    --------
    0.02 N m beyond the toe through 1e4 N m/rad tilts the sole 2 µrad and lifts its heel,
    0.14 m behind, by 0.28 µm:

    >>> import numpy as np
    >>> m = np.array([[0.0, 0.0], [0.02, 0.0]])
    >>> s = edge_tilt([0.0, 1.0], m, np.full((2, 2), 1e4), [0.14, 0.07])
    >>> print(round(s.max_angle * 1e6, 9), round(s.max_lift * 1e6, 9), s.edge.tolist())
    2.0 0.28 [-1, 0]
    """
    t = np.asarray(time, dtype=float)
    m = np.asarray(excess_moment, dtype=float)
    k = np.asarray(stiffness, dtype=float)
    ell = np.asarray(lever, dtype=float)
    if not (t.ndim == 1 and m.ndim == 2 and m.shape[0] == t.size and m.shape[1] >= 1 and k.shape == m.shape
            and ell.shape == (m.shape[1],)):
        raise ParameterError(f"edge tilt: time {t.shape}, excess moment {m.shape}, stiffness {k.shape} and lever "
                             f"{ell.shape}; expected (N,), (N, E), (N, E) and (E,), E >= 1")
    if not np.all(np.isfinite(ell) & (ell >= 0)):
        raise ParameterError(f"edge tilt: levers {ell.tolist()} m; expected finite lengths >= 0")
    held = np.all(np.isfinite(m), axis=1)
    check_positive_stiffness("edge tilt: the stiffness", t, np.where(held[:, None], k, 1.0), "N m/rad")
    if np.any(m[held] < 0):
        raise ParameterError("edge tilt: a negative excess moment; expected f_z max(0, d) >= 0 [N m]")
    with np.errstate(invalid="ignore", divide="ignore"):
        phi = np.where(held[:, None] & (m > 0), m / k, 0.0)     # inf stiffness: 0
    lift = phi * ell[None, :]
    worst = np.argmax(lift, axis=1)
    tilted = np.any(phi > 0, axis=1)
    rows = np.arange(t.size)
    edge = np.where(tilted, worst, -1)
    angle = np.where(tilted, phi[rows, worst], 0.0)
    h = np.where(tilted, lift[rows, worst], 0.0)
    return EdgeTilt(time=t, angle=angle, edge=edge.astype(int), lift=h,
                    max_lift=float(np.max(h)) if t.size else 0.0, max_angle=float(np.max(angle)) if t.size else 0.0)


def slide_of_wrenches(time, force, mu: float, stiffness, *, held=None) -> SoleSlide:
    """:func:`sole_slide` of a welded sole's force series, its limit μ f_z.

    Parameters
    ----------
    time : array_like, shape (N,)
        Sample times [s].
    force : array_like, shape (N, 3)
        The ground's force on the sole, its axes [N].
    mu : float
        Friction coefficient [-] (≥ 0).
    stiffness : float or array_like, shape (N,)
        K_t, the chain's tangential stiffness at the sole [N/m] (read where ``held``).
    held : ndarray of bool, shape (N,), optional
        Where the estimate applies [-] (the sole pressed in double support); default every
        sample with f_z > 0.

    Returns
    -------
    SoleSlide
    """
    t = np.asarray(time, dtype=float)
    f = np.asarray(force, dtype=float)
    if f.shape != (t.size, 3):
        raise ParameterError(f"sole slide: force {f.shape}; expected ({t.size}, 3)")
    if not (np.isfinite(mu) and mu >= 0):
        raise ParameterError(f"sole slide: friction coefficient {mu!r}; expected a finite number >= 0")
    held = pressed_samples(f, held)
    k = np.broadcast_to(np.asarray(stiffness, dtype=float), t.shape)
    limit = np.where(held, mu * np.where(held, f[:, 2], 0.0), np.nan)
    return sole_slide(t, np.where(held[:, None], f[:, :2], 0.0), limit, np.where(held, k, 1.0))


def sole_levers(sole: SolePolygon) -> np.ndarray:
    """ℓ_i: the sole's largest distance from each edge's line [m] (how far a tilt about it lifts the rim per radian).

    Parameters
    ----------
    sole : SolePolygon
        The sole [m].

    Returns
    -------
    ndarray, shape (E,)
        [m].
    """
    return np.max(sole.edge_distances(sole.vertices), axis=0)   # row j: vertex j's distance from each edge


def tilt_of_wrenches(time, force, moment, sole: SolePolygon, stiffness, *, held=None) -> EdgeTilt:
    """:func:`edge_tilt` of a welded sole's wrench series (the centre of pressure against the sole's edges).

    Parameters
    ----------
    time : array_like, shape (N,)
        Sample times [s].
    force, moment : array_like, shape (N, 3)
        The ground's force [N] and its moment about the sole frame's origin [N m], its axes.
    sole : SolePolygon
        The sole [m] (counter-clockwise; edge i from vertex i to i + 1).
    stiffness : array_like, shape (N, E)
        K_i, the chain's stiffness against a rotation about each edge [N m/rad] (read where ``held``).
    held : ndarray of bool, shape (N,), optional
        Where the estimate applies [-]; default every sample with f_z > 0.

    Returns
    -------
    EdgeTilt
    """
    t = np.asarray(time, dtype=float)
    f, m = np.asarray(force, dtype=float), np.asarray(moment, dtype=float)
    if f.shape != (t.size, 3) or m.shape != (t.size, 3):
        raise ParameterError(f"edge tilt: force {f.shape} and moment {m.shape}; expected ({t.size}, 3) each")
    held = pressed_samples(f, held) & np.all(np.isfinite(m), axis=1)
    edges = sole.edge_count
    excess = np.full((t.size, edges), np.nan)
    fz = f[held, 2]
    cop = np.column_stack([-m[held, 1] / fz, m[held, 0] / fz])
    excess[held] = fz[:, None] * np.maximum(0.0, -sole.edge_distances(cop))
    k = np.asarray(stiffness, dtype=float)
    if k.shape != (t.size, edges):
        raise ParameterError(f"edge tilt: stiffness {k.shape}; expected ({t.size}, {edges}), one per edge")
    return edge_tilt(t, excess, np.where(held[:, None], k, 1.0), sole_levers(sole))
