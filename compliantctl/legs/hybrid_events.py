"""Hybrid events of walking: the touchdown guard and its location within an integration step.

A fixed-step integrator advances x_k → x_{k+1} over [t_k, t_k + h]; an event (the swing foot
reaching the ground) is located *inside* the step, not at the next sample: a root of the guard
g(x(t)) on the step's interpolant. For a one-step method without its own dense output (the
project's RK4) the interpolant is the cubic Hermite polynomial through (x_k, f_k) and
(x_{k+1}, f_{k+1}) (:class:`CubicHermite`, error O(h⁴) on the step); any callable t → x (e.g.
scipy's ``OdeSolution``) serves as well. The root is found by Brent's method
(:func:`scipy.optimize.brentq`).

The touchdown guard (:func:`touchdown_guard`) is the swing sole's height above the ground plane
of the welded-stance model (the stance sole's plane, z = 0), taken at the sole's origin or at
the lowest of given sole points; touchdown is its crossing from above with the sole moving
down (``direction = -1``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
import scipy.optimize

from ..errors import ParameterError
from .support import stance_basis, welded_configuration

__all__ = ["CubicHermite", "Crossing", "locate_crossing", "touchdown_guard", "swing_sole_velocity"]


@dataclass(frozen=True, kw_only=True)
class CubicHermite:
    """The cubic Hermite interpolant of one integration step.

    Parameters
    ----------
    t0, t1 : float
        Start and end of the step [s].
    x0, x1 : ndarray, shape (m,)
        State at t0 and t1.
    f0, f1 : ndarray, shape (m,)
        State derivative at t0 and t1 [state unit / s].
    """

    t0: float
    t1: float
    x0: np.ndarray
    x1: np.ndarray
    f0: np.ndarray
    f1: np.ndarray

    def __post_init__(self) -> None:
        if not self.t1 > self.t0:
            raise ParameterError(f"Hermite interpolant: expected t1 > t0 [s], got t0 = {self.t0}, t1 = {self.t1}")

    def __call__(self, t: float) -> np.ndarray:
        """x(t) on the step.

        Parameters
        ----------
        t : float
            Time in [t0, t1] [s].

        Returns
        -------
        ndarray, shape (m,)
            The interpolated state (exact at both ends, with the right slopes there).
        """
        h = self.t1 - self.t0
        s = (t - self.t0) / h
        h00, h10 = 2 * s ** 3 - 3 * s ** 2 + 1, s ** 3 - 2 * s ** 2 + s
        h01, h11 = -2 * s ** 3 + 3 * s ** 2, s ** 3 - s ** 2
        return (h00 * np.asarray(self.x0) + h10 * h * np.asarray(self.f0) + h01 * np.asarray(self.x1)
                + h11 * h * np.asarray(self.f1))


@dataclass(frozen=True, kw_only=True)
class Crossing:
    """A located guard crossing.

    Attributes
    ----------
    time : float
        Event time [s].
    state : ndarray
        The interpolated state at ``time``.
    guard : float
        The guard's value there (≈ 0, to the root finder's tolerance).
    """

    time: float
    state: np.ndarray
    guard: float


def locate_crossing(guard: Callable[[np.ndarray], float], interpolant: Callable[[float], np.ndarray], t0: float,
                    t1: float, *, direction: int = -1, xtol: float = 1e-13) -> Crossing | None:
    """The guard's zero crossing within [t0, t1] on the interpolant, or None.

    Parameters
    ----------
    guard : callable
        g(x) → float; the event is g crossing zero.
    interpolant : callable
        x(t) on the step (e.g. :class:`CubicHermite`).
    t0, t1 : float
        The step [s].
    direction : {-1, 1}, optional
        −1: g from positive to ≤ 0 (a foot coming down); +1: from negative to ≥ 0.
    xtol : float, optional
        Absolute time tolerance of Brent's method [s].

    Returns
    -------
    Crossing or None
        None when g does not cross in ``direction`` between the step's ends (a step with two
        crossings, in and out again, is not seen: keep steps shorter than the guard's fastest
        swing).

    Raises
    ------
    ParameterError
        ``direction`` is not ±1.
    """
    if direction not in (-1, 1):
        raise ParameterError(f"locate_crossing: direction must be -1 or +1, got {direction!r}")
    g0, g1 = float(guard(interpolant(t0))), float(guard(interpolant(t1)))
    if not (direction * g0 < 0.0 <= direction * g1):
        return None
    if g1 == 0.0:
        return Crossing(time=float(t1), state=np.asarray(interpolant(t1)), guard=0.0)
    t_star = scipy.optimize.brentq(lambda t: float(guard(interpolant(t))), t0, t1, xtol=xtol,
                                   rtol=4 * np.finfo(float).eps)
    x_star = np.asarray(interpolant(t_star))
    return Crossing(time=float(t_star), state=x_star, guard=float(guard(x_star)))


def _sole_points(points: Sequence[Sequence[float]] | None) -> np.ndarray:
    pts = np.zeros((1, 3)) if points is None else np.asarray(points, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) == 0:
        raise ParameterError(f"touchdown guard: sole points must be a list of 3-vectors in the sole frame [m], "
                             f"got {points!r}")
    return pts


def touchdown_guard(params, points: Sequence[Sequence[float]] | None = None) -> Callable[[np.ndarray], float]:
    """g(x): the swing sole's height above the ground [m] (touchdown: g crosses 0 downwards).

    Parameters
    ----------
    params : compliantctl.legs.linearize.LegsParams
        The legs in single support.
    points : sequence of 3-vectors, optional
        Points of the swing sole in its own frame [m] (its corners): the guard is the lowest
        one's height. Default: the sole frame's origin.

    Returns
    -------
    callable
        ``guard(x)`` for x = [θ, ...] (at least the n joint angles first, e.g. the legs' state
        [θ, θm, θ', θm']) → height [m] in the stance sole's frame.

    Raises
    ------
    ParameterError
        The plant is in double support, or ``points`` is malformed.
    """
    sup = params.support
    if sup.swing_frame is None:
        raise ParameterError(f"touchdown guard: the plant {params.name!r} is in {sup.mode!r}; expected single support")
    eng, n, pts = params.engine(), len(params.joint_names), _sole_points(points)

    def guard(x: np.ndarray) -> float:
        q = welded_configuration(eng, np.asarray(x)[:n], sup.stance_frame)
        rot, pos = eng.frame_placement(q, sup.swing_frame)
        return float(np.min(pos[2] + pts @ rot[2]))

    return guard


def swing_sole_velocity(params, state: np.ndarray) -> np.ndarray:
    """Linear velocity of the swing sole's origin in the world (the stance sole's frame) [m/s].

    Parameters
    ----------
    params : compliantctl.legs.linearize.LegsParams
        The legs in single support.
    state : ndarray, shape (4n,)
        x = [θ, θm, θ', θm'] [rad, rad/s].

    Returns
    -------
    ndarray, shape (3,)
        Its velocity [m/s]; the z component < 0 at a touchdown.
    """
    sup = params.support
    if sup.swing_frame is None:
        raise ParameterError(f"swing sole velocity: the plant {params.name!r} is in {sup.mode!r}; "
                             "expected single support")
    eng, n = params.engine(), len(params.joint_names)
    x = np.asarray(state, dtype=float)
    q = welded_configuration(eng, x[:n], sup.stance_frame)
    v = stance_basis(eng, q, sup.stance_frame) @ x[2 * n:3 * n]
    return eng.frame_jacobian(q, sup.swing_frame, world_aligned=True)[:3] @ v
