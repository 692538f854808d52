"""Several steps of a compass-gait walker in world coordinates (for gait checks and animations).

Each step starts just after an impact; at the next heel strike the swing foot becomes the
stance foot, so the pivot advances by the step vector along the slope. The walker's own
coordinates restart each step (the legs swap); the world positions of the points are continuous.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .._readonly import readonly

__all__ = ["CompassGaitRun", "walk"]


@dataclass(frozen=True)
class CompassGaitRun:
    """A multi-step run of a compass-gait walker.

    Attributes
    ----------
    times : ndarray, shape (k,)
        Time from the start [s] (each impact time appears twice: before and after).
    states : ndarray, shape (k, n)
        The walker's state at ``times`` [rad, rad/s], stance and swing as in that step.
    step_index : ndarray of int, shape (k,)
        The step each sample belongs to.
    stance_foot : ndarray, shape (k, 2)
        World position (x forward, y up) of the stance foot [m].
    hip, swing_foot : ndarray, shape (k, 2)
        World positions of the hip and the swing foot [m].
    periods : ndarray, shape (s,)
        Duration of each completed step [s].
    post_impact_states : ndarray, shape (s + 1, n)
        The state just after each impact, the initial state first [rad, rad/s].
    fell : bool
        True if the run ended with a fall before the requested number of steps.
    reason : str
        Why it ended early ("" otherwise).
    """

    times: np.ndarray
    states: np.ndarray
    step_index: np.ndarray
    stance_foot: np.ndarray
    hip: np.ndarray
    swing_foot: np.ndarray
    periods: np.ndarray
    post_impact_states: np.ndarray
    fell: bool
    reason: str


def walk(walker, initial_state, steps: int, *, step_size: float | None = None) -> CompassGaitRun:
    """Run ``steps`` steps of ``walker`` from the post-impact ``initial_state``.

    Parameters
    ----------
    walker : CompassGait
        The walker (anything with ``step`` and ``points``).
    initial_state : array_like, shape (n,)
        Post-impact state [rad, rad/s].
    steps : int
        Number of steps to run.
    step_size : float, optional
        Runge–Kutta step [s]; default the walker's own.

    Returns
    -------
    CompassGaitRun
        The samples of every step in world coordinates; ``fell`` with ``reason`` if a step
        ended without a heel strike.
    """
    step_size = walker.default_step_size if step_size is None else step_size
    foot = np.zeros(2)
    state = np.array(initial_state, dtype=float)
    t0 = 0.0
    times, states, index, feet, hips, swings, periods, posts = [], [], [], [], [], [], [], [state]
    fell, reason = False, ""
    for k in range(int(steps)):
        step = walker.step(state, step_size=step_size)
        points = walker.points(step.states)
        times.append(t0 + step.times)
        states.append(step.states)
        index.append(np.full(step.times.size, k))
        feet.append(np.broadcast_to(foot, (step.times.size, 2)))
        hips.append(foot + points["hip"])
        swings.append(foot + points["swing_foot"])
        if not step.impacted:
            fell, reason = True, step.reason
            break
        periods.append(step.duration)
        t0 += step.duration
        foot = foot + points["swing_foot"][-1]
        state = np.array(step.final_state)
        posts.append(state)
    return CompassGaitRun(readonly(np.concatenate(times)), readonly(np.concatenate(states)),
                          readonly(np.concatenate(index), dtype=int), readonly(np.concatenate(feet)),
                          readonly(np.concatenate(hips)), readonly(np.concatenate(swings)), readonly(periods),
                          readonly(np.array(posts)), fell, reason)
