"""Joint-stiffness tuning: the stiffest springs whose impact keeps every joint under its limit.

Section 4.2–4.3 sized the joint springs "after different trials" so that every peak joint
torque of the impact simulation stays close to but under the actuator's peak torque (55 N m,
CSD-17); one row of Table 4.4 per worst configuration. Here the trials are a secant iteration
on log k per joint: a spring's peak torque under an impact grows roughly like √k (the energy
k θ²/2 it stores is bounded by what the impact brings), so

.. math::

    \\log k_j \\leftarrow \\log k_j + \\frac{\\log \\tau^{target}_j - \\log \\tau^{peak}_j}{s_j},
    \\qquad \\tau^{target}_j = (1 - m)\\, \\tau^{limit}_j,

with the slope s_j = d log τ^peak_j / d log k_j from the last two trials (1/2 at first), every
joint at once, k within [k_min, k_max]. It stops when every joint's peak lies in
[(1 − 2m) τ^limit, τ^limit], or is under the limit at k_max (the spring cannot be stiffer than the
gearbox it works with). Where the joints' coupling keeps every trial unsafe (an impact's peaks
need not grow monotonically with k: a stiffer spring can shift a rebound), the trial nearest
to safe is taken and the springs of the joints over their limit are halved until every peak is
under it. The answer is always a trial that was simulated and found safe.

Each trial simulates the joint spring k in series with the harmonic drive's stiffening catalog
curve (:meth:`~compliantctl.impact.chain.SerialArm.spring_curves`; CSD-17: 0.84e4 → 1.3e4 N m/rad):
k is the design variable, the drive's curve is what it comes with.
"""

from __future__ import annotations

import math
import sys
from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from .._readonly import freeze_arrays
from ..errors import ParameterError
from ..validation import check_scalar
from .chain import SerialArm
from .hertz import HertzContact
from .simulate import ImpactStart, simulate_impact
from .worst import WorstConfiguration

__all__ = ["StiffnessTuning", "tune_stiffnesses", "tune_joint_stiffnesses", "peak_torque_curve", "safe_set"]


@dataclass(frozen=True)
class StiffnessTuning:
    """The tuned springs of one case (a row of Table 4.4).

    Attributes
    ----------
    stiffnesses : ndarray (n,)
        The largest safe k found [N m/rad].
    peak_torques : ndarray (n,)
        The peak joint torques with them [N m].
    limits : ndarray (n,)
        The torque limits [N m].
    safe : bool
        Every peak under its limit.
    converged : bool
        Every joint within 2 margins under its limit, or safe at k_max. A safe result that did
        not converge is the stiffest safe trial (or the over-limit springs halved until safe):
        safe, not necessarily the stiffest.
    over_limit : tuple of int
        Joints (numbered from 1) over their limit at k_min: no spring keeps them under it.
    trials_stiffnesses, trials_peak_torques : ndarray (m, n)
        Every trial [N m/rad] and its peaks [N m] (the evidence).
    """

    stiffnesses: np.ndarray
    peak_torques: np.ndarray
    limits: np.ndarray
    safe: bool
    converged: bool
    over_limit: tuple[int, ...]
    trials_stiffnesses: np.ndarray
    trials_peak_torques: np.ndarray

    def __post_init__(self) -> None:
        freeze_arrays(self)


def tune_stiffnesses(peaks_of: Callable[[np.ndarray], np.ndarray], initial: Sequence[float], limits: Sequence[float],
                     *, k_min: Sequence[float] | float = 10.0, k_max: Sequence[float] | float = 1e5,
                     margin: float = 0.01, max_trials: int = 16, progress: bool = False) -> StiffnessTuning:
    """The largest stiffnesses k with every peak torque ``peaks_of(k)`` under ``limits`` (module docstring).

    Parameters
    ----------
    peaks_of : callable
        k (n,) [N m/rad] → peak joint torques (n,) [N m], e.g. an impact simulation.
    initial : sequence of float
        First trial k (n,) [N m/rad].
    limits : sequence of float
        Torque limits (n,) [N m].
    k_min, k_max : float or sequence of float
        Bounds on each k [N m/rad].
    margin : float
        m: the target peak is (1 − m) of the limit.
    max_trials : int
        Peak evaluations at most.
    progress : bool
        One line per trial on stderr.

    Returns
    -------
    StiffnessTuning
    """
    k = np.asarray(initial, float).copy()
    lim = np.asarray(limits, float)
    n = k.size
    lo = np.broadcast_to(np.asarray(k_min, float), (n,)).copy()
    hi = np.broadcast_to(np.asarray(k_max, float), (n,)).copy()
    if lim.shape != (n,) or np.any(lim <= 0):
        raise ParameterError(f"limits: expected {n} positive torques [N m], got {lim.tolist()}")
    if np.any(lo <= 0) or np.any(hi < lo):
        raise ParameterError(f"k_min, k_max: expected 0 < k_min <= k_max [N m/rad], got {lo.tolist()}, {hi.tolist()}")
    check_scalar("margin", margin, positive=True)
    if margin >= 0.5:
        raise ParameterError(f"margin: expected a fraction below 0.5, got {margin}")
    target = (1 - margin) * lim
    k = np.clip(k, lo, hi)
    trials_k, trials_p = [], []
    slope = np.full(n, 0.5)
    best = None
    converged = False
    for trial in range(max_trials):
        p = np.asarray(peaks_of(k), float)
        trials_k.append(k.copy()), trials_p.append(p.copy())
        if progress:
            print(f"stiffness trial {trial + 1}: k = {np.round(k, 1).tolist()} N*m/rad, "
                  f"peaks = {np.round(p, 2).tolist()} N*m", file=sys.stderr)
        safe = bool(np.all(p <= lim))
        if safe and (best is None or np.sum(np.log(k)) > np.sum(np.log(best[0]))):
            best = (k.copy(), p.copy())
        done = (p <= lim) & ((p >= (1 - 2 * margin) * lim) | (k >= hi))
        stuck = (p > lim) & (k <= lo)
        if np.all(done):
            converged = True
            best = (k.copy(), p.copy())
            break
        if np.any(stuck) and np.all(done | stuck):
            break
        if len(trials_k) >= 2:
            dk = np.log(trials_k[-1]) - np.log(trials_k[-2])
            dp = np.log(np.maximum(trials_p[-1], 1e-12)) - np.log(np.maximum(trials_p[-2], 1e-12))
            moved = np.abs(dk) > 1e-9
            slope[moved] = np.clip(dp[moved] / dk[moved], 0.1, 2.0)
        step = np.clip((np.log(target) - np.log(np.maximum(p, 1e-12))) / slope, -math.log(4), math.log(4))
        step[done & (p >= (1 - 2 * margin) * lim)] = 0.0
        k = np.clip(k * np.exp(step), lo, hi)
    if best is None:
        # no safe trial (the joints' coupling made the peaks jump): from the trial nearest to safe,
        # halve the springs of the joints over their limit until every peak is under it
        nearest = int(np.argmin([np.max(p / lim) for p in trials_p]))
        k, p = trials_k[nearest].copy(), trials_p[nearest].copy()
        for _ in range(12):
            over = p > lim
            if np.all(k[over] <= lo[over]):
                break
            k = np.where(over, np.maximum(k / 2.0, lo), k)
            p = np.asarray(peaks_of(k), float)
            trials_k.append(k.copy()), trials_p.append(p.copy())
            if progress:
                print(f"stiffness trial {len(trials_k)} (softening the joints over the limit): "
                      f"k = {np.round(k, 1).tolist()} N*m/rad, peaks = {np.round(p, 2).tolist()} N*m", file=sys.stderr)
            if np.all(p <= lim):
                best = (k.copy(), p.copy())
                break
    if best is None:
        k_last, p_last = trials_k[-1], trials_p[-1]
        over = tuple(int(j) + 1 for j in np.flatnonzero((p_last > lim) & (k_last <= lo)))
        return StiffnessTuning(stiffnesses=k_last, peak_torques=p_last, limits=lim, safe=False,
                               converged=False, over_limit=over, trials_stiffnesses=np.array(trials_k),
                               trials_peak_torques=np.array(trials_p))
    return StiffnessTuning(stiffnesses=best[0], peak_torques=best[1], limits=lim, safe=True, converged=converged,
                           over_limit=(), trials_stiffnesses=np.array(trials_k), trials_peak_torques=np.array(trials_p))


def _start(start: ImpactStart | WorstConfiguration) -> ImpactStart:
    if isinstance(start, WorstConfiguration):
        return ImpactStart(q=start.q, joint_velocities=start.joint_velocities,
                           joint_accelerations=start.joint_accelerations, force_direction=start.force_direction)
    return start


def _gearbox_stiffness(arm: SerialArm) -> np.ndarray:
    """The stiffest segment of each drive's gearbox curve [N m/rad] (1e5 without a catalog gearbox)."""
    return np.array([max(a.drive.gearbox.stiffness_curve.stiffnesses) if a.drive.gearbox is not None else 1e5
                     for a in arm.actuators])


def tune_joint_stiffnesses(arm: SerialArm, start: ImpactStart | WorstConfiguration, *,
                           limits: Sequence[float] | None = None, k_min: float = 10.0,
                           k_max: Sequence[float] | float | None = None, margin: float = 0.01, max_trials: int = 16,
                           contact: HertzContact | None = None, duration: float = 0.3, time_step: float | None = None,
                           progress: bool = False, gearbox_curve: bool = True) -> StiffnessTuning:
    """Table 4.4's row for one case: the stiffest joint springs whose impact stays under the limits.

    Parameters
    ----------
    arm : SerialArm
        Its springs are the first trial.
    start : ImpactStart or WorstConfiguration
        The case (e.g. the worst configuration of a joint).
    limits : sequence of float, optional
        Torque limits (n,) [N m]; default the gearboxes' catalog peak torques (CSD-17: 55 N m).
    k_min : float
        Softest spring tried [N m/rad].
    k_max : float or sequence of float, optional
        Stiffest springs [N m/rad]; default each gearbox's stiffest segment (CSD-17: 1.3e4).
    margin : float
        Target peak (1 − margin) × limit [-] (:func:`tune_stiffnesses`).
    max_trials : int
        Simulations at most (before the softening fallback).
    contact : HertzContact, optional
        The wall (default: the deliverable's).
    duration : float
        Simulated time per trial [s].
    time_step : float, optional
        RK4 step [s] (default: :func:`~compliantctl.impact.simulate.stable_time_step`).
    progress : bool
        One line per trial on stderr.
    gearbox_curve : bool
        True (default): every trial simulates each joint spring k in series with its catalog
        gearbox's stiffening curve (:meth:`~compliantctl.impact.chain.SerialArm.spring_curves`), so
        the tuned k is the joint spring that, with the drive's own curve, meets the limits; False:
        the springs k alone.

    Returns
    -------
    StiffnessTuning
    """
    lim = arm.peak_torques() if limits is None else np.asarray(limits, float)
    if not np.all(np.isfinite(lim)):
        raise ParameterError("limits: a drive without a catalog gearbox has no peak torque; give limits [N m]")
    begin = _start(start)

    def peaks_of(k: np.ndarray) -> np.ndarray:
        return simulate_impact(arm.with_stiffnesses(k), begin, contact=contact, duration=duration,
                               time_step=time_step, gearbox_curve=gearbox_curve).peak_spring_torques

    return tune_stiffnesses(peaks_of, arm.stiffnesses, lim, k_min=k_min,
                            k_max=_gearbox_stiffness(arm) if k_max is None else k_max, margin=margin,
                            max_trials=max_trials, progress=progress)


def peak_torque_curve(arm: SerialArm, start: ImpactStart | WorstConfiguration, joint: int,
                      stiffnesses: Sequence[float], *, contact: HertzContact | None = None, duration: float = 0.3,
                      time_step: float | None = None, gearbox_curve: bool = True) -> np.ndarray:
    """Peak joint torques as one joint's spring varies, the others as in ``arm`` (the evidence of a tuning).

    Parameters
    ----------
    arm : SerialArm
    start : ImpactStart or WorstConfiguration
    joint : int
        The joint whose spring varies, numbered from 1.
    stiffnesses : sequence of float
        Its k values (m,) [N m/rad].
    contact : HertzContact, optional
    duration : float
        Simulated time [s].
    time_step : float, optional
        RK4 step [s].
    gearbox_curve : bool
        Each spring in series with its gearbox's catalog curve (default), or alone.

    Returns
    -------
    ndarray (m, n)
        Peak torque of every joint at each k [N m].
    """
    if not 1 <= joint <= arm.n_joints:
        raise ParameterError(f"joint {joint}: expected 1..{arm.n_joints}")
    begin = _start(start)
    rows = []
    for kj in stiffnesses:
        k = arm.stiffnesses.copy()
        k[joint - 1] = kj
        rows.append(simulate_impact(arm.with_stiffnesses(k), begin, contact=contact, duration=duration,
                                    time_step=time_step, gearbox_curve=gearbox_curve).peak_spring_torques)
    return np.array(rows)


def safe_set(rows: Sequence[StiffnessTuning]) -> np.ndarray:
    """The stiffnesses safe in every case: the smallest per joint over the rows.

    The deliverable reads its safe set off Table 4.4's diagonal, which is the column minimum
    there (every case's own joint is its softest).

    Parameters
    ----------
    rows : sequence of StiffnessTuning
        One per case, every one safe.

    Returns
    -------
    ndarray (n,)
        Stiffness per joint [N m/rad].
    """
    if not rows:
        raise ParameterError("safe_set: expected at least one tuned case")
    if not all(r.safe for r in rows):
        raise ParameterError("safe_set: a case has no safe stiffness (see its over_limit joints)")
    return np.min(np.array([r.stiffnesses for r in rows]), axis=0)
