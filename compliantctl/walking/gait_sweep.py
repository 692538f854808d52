"""The compass gait against the slope: period-one gaits by continuation, their stability, period doubling.

Goswami, Thuilot and Espiau (1998) show that as the slope grows the symmetric period-one gait
of the compass loses stability by a period-doubling bifurcation (an eigenvalue of the Poincaré
Jacobian leaves the unit circle through −1), then period-four and chaotic gaits follow.
:func:`slope_sweep` continues the period-one fixed point along the slope (each Newton starts from
the linear extrapolation of the two previous fixed points), records the eigenvalues and locates
the crossing of −1 between two slopes; :func:`period_two_gait` finds the period-two gait that
is born there (Newton on P∘P).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .._readonly import readonly
from .compass_gait import CompassGait
from .compass_walk import walk
from .poincare import GaitFixedPoint, find_fixed_point

__all__ = ["SlopeSweep", "slope_sweep", "period_two_gait"]


@dataclass(frozen=True)
class SlopeSweep:
    """Period-one gaits of one walker along the slope.

    Attributes
    ----------
    slopes : ndarray, shape (k,)
        φ [rad], in the order swept.
    gaits : tuple of GaitFixedPoint
        The fixed point at each slope (``converged`` False where none was found).
    states : ndarray, shape (k, 4)
        Post-impact states [rad, rad/s] (nan where not converged).
    periods : ndarray, shape (k,)
        Step periods [s] (nan where not converged).
    step_lengths : ndarray, shape (k,)
        Step lengths [m] (nan where not converged).
    eigenvalues : ndarray, shape (k, 4), complex
        Eigenvalues of the Poincaré Jacobian by decreasing modulus (nan where not converged).
    spectral_radii : ndarray, shape (k,)
        max |eigenvalue| [-] (nan where not converged).
    period_doubling_slope : float
        The slope [rad] where a real eigenvalue crosses −1 (linear interpolation between the
        two sweep points around the crossing); nan if none crosses in the swept range.
    """

    slopes: np.ndarray
    gaits: tuple[GaitFixedPoint, ...]
    states: np.ndarray
    periods: np.ndarray
    step_lengths: np.ndarray
    eigenvalues: np.ndarray
    spectral_radii: np.ndarray
    period_doubling_slope: float

    @property
    def converged(self) -> np.ndarray:
        """Boolean mask of the slopes with a period-one gait, shape (k,) [dimensionless]."""
        return np.array([g.converged for g in self.gaits])

    @property
    def stable(self) -> np.ndarray:
        """Boolean mask of the slopes whose period-one gait is stable, shape (k,) [dimensionless]."""
        return np.array([g.stable for g in self.gaits])


def _most_negative_real(eigenvalues: np.ndarray) -> float:
    """The smallest real part among the (nearly) real eigenvalues [-] (nan if none is real)."""
    real = [e.real for e in eigenvalues if abs(e.imag) <= 1e-9 * max(1.0, abs(e))]
    return min(real) if real else float("nan")


def slope_sweep(walker: CompassGait, slopes, *, guess=None, step_size: float | None = None) -> SlopeSweep:
    """Continue the period-one gait of ``walker`` over ``slopes``.

    Parameters
    ----------
    walker : CompassGait
        The walker; its own slope is ignored (each slope of ``slopes`` replaces it).
    slopes : array_like, shape (k,)
        Slopes φ [rad], ordered (increasing or decreasing): continuation follows the order.
    guess : array_like, shape (4,), optional
        Post-impact state near the gait at ``slopes[0]`` [rad, rad/s]; default the walker's
        :meth:`~CompassGait.default_guess`.
    step_size : float, optional
        Runge–Kutta step [s]; default the walker's own.

    Returns
    -------
    SlopeSweep
        Fixed points, periods, step lengths, eigenvalues and the period-doubling slope.

    Raises
    ------
    WalkerParameterError
        If a slope is not in (−π/2, π/2).
    """
    slopes = np.asarray(slopes, dtype=float).ravel()
    step_size = walker.default_step_size if step_size is None else step_size
    gaits: list[GaitFixedPoint] = []
    found: list[np.ndarray] = []
    for slope in slopes:
        model = replace(walker, slope=float(slope))
        if len(found) >= 2 and gaits[-1].converged and gaits[-2].converged:
            start = 2.0 * found[-1] - found[-2]
        elif found and gaits[-1].converged:
            start = found[-1]
        else:
            start = model.default_guess() if guess is None or gaits else np.asarray(guess, dtype=float)
        gait = model.fixed_point(start, step_size=step_size)
        if not gait.converged and found:
            retry = model.fixed_point(found[-1], step_size=step_size)
            gait = retry if retry.converged else gait
        gaits.append(gait)
        if gait.converged:
            found.append(np.array(gait.state))
    ok = np.array([g.converged for g in gaits])

    def column(values, shape=(), dtype=float):
        out = np.full((len(gaits), *shape), np.nan, dtype=dtype)
        for i, g in enumerate(gaits):
            if ok[i]:
                out[i] = values(g)
        return readonly(out, dtype=None)

    eig = column(lambda g: g.eigenvalues, (4,), complex)
    doubling = float("nan")
    lowest = [(_most_negative_real(e) if ok[i] else float("nan")) for i, e in enumerate(eig)]
    for i in range(1, len(gaits)):
        a, b = lowest[i - 1] + 1.0, lowest[i] + 1.0
        if np.isfinite(a) and np.isfinite(b) and a * b <= 0.0 and a != b:
            doubling = float(slopes[i - 1] + (slopes[i] - slopes[i - 1]) * a / (a - b))
            break
    return SlopeSweep(readonly(slopes), tuple(gaits), column(lambda g: g.state, (4,)),
                      column(lambda g: g.period), column(lambda g: g.step_length), eig,
                      column(lambda g: g.spectral_radius), doubling)


def period_two_gait(walker: CompassGait, period_one: GaitFixedPoint, *, offset: float = 0.01,
                    settle_steps: int = 40, step_size: float | None = None) -> GaitFixedPoint:
    """The period-two gait born at the period doubling: Newton on P∘P.

    Newton starts where the walker settles after ``settle_steps`` steps from the period-one gait
    pushed by ``offset`` along the eigenvector of its eigenvalue below −1 (the period-two gait
    is the attractor just past the bifurcation).

    Parameters
    ----------
    walker : CompassGait
        The walker, on a slope past the period-doubling slope.
    period_one : GaitFixedPoint
        Its (unstable) period-one gait.
    offset : float, optional
        Length of the push along that eigenvector [rad, rad/s].
    settle_steps : int, optional
        Steps walked before Newton starts (an even number keeps the step's parity).
    step_size : float, optional
        Runge–Kutta step [s]; default the walker's own.

    Returns
    -------
    GaitFixedPoint
        A fixed point of P∘P: ``state`` is the post-impact state of the first of the two steps,
        ``period`` the duration of both [s], ``jacobian`` ∂(P∘P)/∂x; ``converged`` False with a
        reason if the walker falls, Newton fails or lands back on the period-one gait.
    """
    step_size = walker.default_step_size if step_size is None else step_size
    values, vectors = np.linalg.eig(period_one.jacobian)
    k = int(np.argmin([v.real if abs(v.imag) < 1e-9 else np.inf for v in values]))
    direction = np.real(vectors[:, k])
    start = np.asarray(period_one.state) + offset * direction / np.linalg.norm(direction)
    run = walk(walker, start, settle_steps, step_size=step_size)
    if not run.fell:
        start = run.post_impact_states[-1]
    gait = find_fixed_point(_TwoSteps(walker), start, step_size=step_size)
    if gait.converged and np.max(np.abs(gait.state - period_one.state)) < 1e-6:
        return replace(gait, converged=False, reason="Newton on P∘P returned to the period-one gait")
    return gait


@dataclass(frozen=True)
class _TwoSteps:
    """Two steps of a walker as one hybrid step of :func:`~compliantctl.walking.poincare.find_fixed_point`."""

    walker: CompassGait

    @property
    def state_names(self) -> tuple[str, ...]:
        return self.walker.state_names

    def step_length(self, state) -> float:
        return self.walker.step_length(state)

    def step(self, state, *, step_size: float, variational: bool):
        first = self.walker.step(state, step_size=step_size, variational=variational)
        if not first.impacted:
            return first
        second = self.walker.step(first.final_state, step_size=step_size, variational=variational)
        if not second.impacted:
            return replace(second, initial_state=first.initial_state)
        jacobian = None if second.jacobian is None else readonly(second.jacobian @ first.jacobian)
        return replace(second, initial_state=first.initial_state, duration=first.duration + second.duration,
                       jacobian=jacobian, transition=None, transitions=None)
