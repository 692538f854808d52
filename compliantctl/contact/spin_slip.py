"""How far a welded sole would turn about its normal: the yaw slip that relieves a spin, quasi-statically.

A welded run holds each sole rigidly, so where its yaw moment m_z leaves the interval
[τ_min, τ_max] friction over the sole holds (:meth:`~compliantctl.contact.ContactWrenchCone.yaw_limits`)
it reports a spin and carries on with the excess. In double support the excess is an internal
twist of the closed chain (the two soles twisting against each other through the legs), and a
real sole relieves it by turning: a turn φ of the sole about its normal, the other five
components of its motion held by friction and the ground, changes the chain's internal wrench
by the chain's twist stiffness K (:func:`compliantctl.legs.closure_stiffness.sole_twist_stiffness`),
so the sole turns just as far as brings its yaw moment back to the interval's edge:

.. math::

    m_z^{real}(t) = m_z(t) - K(t)\\,\\varphi(t) \\in [\\tau_{min}(t), \\tau_{max}(t)], \\qquad
    \\dot\\varphi \\ne 0 \\text{ only at an edge (and away from the interval)}

— the play (backlash) operator of Prandtl and Ishlinskii on the welded run's yaw moment: the sole
sticks while the relieved moment lies inside, slips at an edge, and sticks again when the
moment turns back. Sampled: φ_k = φ_{k−1} + max(0, m_k − K_k φ_{k−1} − τ_max,k) / K_k −
max(0, τ_min,k − m_k + K_k φ_{k−1}) / K_k. A sole that leaves the ground (no limits at a
sample) starts its next contact from φ = 0.

What it assumes (first order): the turn is small (the welded run's motion and the other wrench
components are unchanged by it); the chain is quasi-static at the turn's time scale (its twist
mode, K over the foot's yaw inertia, lies at kilohertz); the turn is about the sole frame's
origin. It does not hold for a single-support stance sole, whose yaw moment the motion itself
sets (no closed chain relieves it): there a spin is a real one, and K is infinite only where the
caller says so. The estimate's result is the path ∫|dφ| (the distance the sole's rim slides,
``path × rim``) and the largest net turn |φ|.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._readonly import freeze_arrays
from ..errors import ParameterError
from ._series import check_nondecreasing, check_positive_stiffness, pressed_samples

__all__ = ["YawSlip", "yaw_slip", "spin_slip_of_wrenches"]


@dataclass(frozen=True, eq=False)
class YawSlip:
    """The quasi-static yaw slip of one sole along a run (module docstring).

    Attributes
    ----------
    time : ndarray, shape (N,)
        Sample times [s].
    angle : ndarray, shape (N,)
        φ, the sole's turn about its normal since its contact began [rad] (0 off the ground).
    relieved_moment : ndarray, shape (N,)
        m_z − K φ, the yaw moment the turning sole carries [N m] (nan off the ground).
    path : float
        ∫|dφ| over the run [rad].
    max_angle : float
        Largest |φ| [rad].
    rim_radius : float
        The sole's largest distance from its frame's origin [m] (what a turn moves its rim by).
    """

    time: np.ndarray
    angle: np.ndarray
    relieved_moment: np.ndarray
    path: float
    max_angle: float
    rim_radius: float

    def __post_init__(self) -> None:
        freeze_arrays(self)

    @property
    def rim_path(self) -> float:
        """The distance the sole's rim slides over the run, ``path × rim_radius`` [m]."""
        return float(self.path * self.rim_radius)

    @property
    def slipping(self) -> bool:
        """Whether the sole turns at all (a spin somewhere)."""
        return bool(self.path > 0.0)


def yaw_slip(time, yaw_moment, lower, upper, stiffness, *, rim_radius: float) -> YawSlip:
    """The turn of a welded sole that keeps its yaw moment within friction's limits (module docstring).

    Parameters
    ----------
    time : array_like, shape (N,)
        Sample times [s], nondecreasing.
    yaw_moment : array_like, shape (N,)
        m_z of the welded run, about the sole frame's origin, its axes [N m].
    lower, upper : array_like, shape (N,)
        τ_min, τ_max: the yaw moments friction over the sole holds beside the other five
        components [N m]; nan where the sole is off the ground (its contact ends there), ∓inf
        where it holds any yaw moment (it sticks).
    stiffness : float or array_like, shape (N,)
        K: the closed chain's twist stiffness at the sole [N m/rad] (> 0; ``inf``: a chain that
        no turn relieves less than all at once, the turn then 0).
    rim_radius : float
        The sole's largest distance from its frame's origin [m] (≥ 0).

    Returns
    -------
    YawSlip
        φ per sample [rad], the relieved moment [N m], the path and the largest turn [rad].

    Raises
    ------
    ParameterError
        Shapes that differ, a stiffness not positive, τ_min > τ_max, times that decrease.

    Examples
    --------
    A yaw moment ramped to 3 N m past a limit of 5 N m through a chain of 1e5 N m/rad turns the
    sole by 3e-5 rad and keeps it there when the moment falls back:

    >>> import numpy as np
    >>> m = np.array([0.0, 5.0, 8.0, 6.0, 0.0])
    >>> s = yaw_slip(np.arange(5.0), m, np.full(5, -5.0), np.full(5, 5.0), 1e5, rim_radius=0.08)
    >>> print(np.round(s.angle * 1e5, 6), s.path * 1e5)
    [0. 0. 3. 3. 3.] 3.0
    """
    t = np.asarray(time, dtype=float)
    m = np.asarray(yaw_moment, dtype=float)
    lo, hi = np.asarray(lower, dtype=float), np.asarray(upper, dtype=float)
    k = np.broadcast_to(np.asarray(stiffness, dtype=float), m.shape) if np.ndim(stiffness) == 0 \
        else np.asarray(stiffness, dtype=float)
    if not (t.ndim == 1 and m.shape == t.shape == lo.shape == hi.shape == k.shape):
        raise ParameterError(f"yaw slip: time {t.shape}, yaw moment {m.shape}, limits {lo.shape} / {hi.shape} and "
                             f"stiffness {k.shape} must be one series each of the same length")
    check_nondecreasing("yaw slip", t)
    check_positive_stiffness("yaw slip: the twist stiffness", t, k, "N m/rad")
    held = ~np.isnan(lo) & ~np.isnan(hi) & np.isfinite(m)
    if np.any(lo[held] > hi[held]):
        j = int(np.flatnonzero(held & (lo > hi))[0])
        raise ParameterError(f"yaw slip: at t = {t[j]:.6g} s the lower limit {lo[j]:.6g} N m exceeds the upper "
                             f"{hi[j]:.6g} N m")
    if not (np.isfinite(rim_radius) and rim_radius >= 0):
        raise ParameterError(f"yaw slip: rim radius {rim_radius!r} m; expected a finite length >= 0")
    angle = np.zeros(m.shape)
    relieved = np.full(m.shape, np.nan)
    phi, path = 0.0, 0.0
    for i in range(m.size):
        if not held[i]:
            phi = 0.0           # off the ground: the next contact starts afresh
            continue
        if np.isinf(k[i]):      # a rigid chain: any excess relieved by a vanishing turn
            phi, carried = 0.0, float(np.clip(m[i], lo[i], hi[i]))
        else:
            carried = m[i] - k[i] * phi
            step = (max(0.0, carried - hi[i]) - max(0.0, lo[i] - carried)) / k[i]
            phi += step
            path += abs(step)
            carried -= k[i] * step
        angle[i], relieved[i] = phi, carried
    return YawSlip(time=t, angle=angle, relieved_moment=relieved, path=float(path),
                   max_angle=float(np.max(np.abs(angle))) if angle.size else 0.0, rim_radius=float(rim_radius))


def spin_slip_of_wrenches(time, force, moment, cone, stiffness, *, held=None) -> YawSlip:
    """:func:`yaw_slip` of a welded sole's wrench series, its limits from the sole's contact wrench cone.

    Parameters
    ----------
    time : array_like, shape (N,)
        Sample times [s], nondecreasing.
    force, moment : array_like, shape (N, 3)
        The ground's force [N] on the sole and its moment about the sole frame's origin [N m],
        in the sole frame.
    cone : ContactWrenchCone
        The sole's (:func:`~compliantctl.contact.contact_wrench_cone`), which gives τ_min, τ_max
        and the rim radius (its sole's largest distance from the frame's origin).
    stiffness : float or array_like, shape (N,)
        K, the closed chain's twist stiffness at the sole [N m/rad] (read where ``held``).
    held : ndarray of bool, shape (N,), optional
        The samples where the estimate applies [-] (the sole pressed in double support); default
        every sample with f_z > 0. Elsewhere the sole's contact ends (its turn starts again from
        0). At a held sample where the centre of pressure or the friction cone fails first (no
        yaw limits: :meth:`~compliantctl.contact.ContactWrenchCone.yaw_limits`) the turn is left as
        it is.

    Returns
    -------
    YawSlip
    """
    t = np.asarray(time, dtype=float)
    f, m = np.asarray(force, dtype=float), np.asarray(moment, dtype=float)
    if f.shape != (t.size, 3) or m.shape != (t.size, 3):
        raise ParameterError(f"spin slip: force {f.shape} and moment {m.shape}; expected ({t.size}, 3) each")
    held = pressed_samples(f, held)
    lo, hi = np.full(t.size, np.nan), np.full(t.size, np.nan)
    if np.any(held):
        lo[held], hi[held] = cone.yaw_limits(f[held], m[held])
    lo[held & np.isnan(lo)] = -np.inf
    hi[held & np.isnan(hi)] = np.inf
    k = np.broadcast_to(np.asarray(stiffness, dtype=float), t.shape)
    rim = float(np.max(np.hypot(*np.asarray(cone.sole.vertices, dtype=float).T)))
    return yaw_slip(t, np.where(held, m[:, 2], np.nan), lo, hi, np.where(held, k, 1.0), rim_radius=rim)
