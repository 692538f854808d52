"""Touchdown-time adaptation: the walking servo follows the pattern's phase across each touchdown, not the clock.

A walking pattern plans each touchdown at an instant t_p; the real swing sole lands at t_a, early
or late by the drives' sag (on the cCub walk the sole lands with zero speed, so micrometres move
the touchdown by tens of milliseconds). Timed by the clock, the references then shift load onto a
sole that has not landed, or keep a landed sole unloaded. :class:`PhaseClock` re-times them: the
servo reads the pattern at the phase τ(t) instead of the clock t,

- **before a touchdown**: τ = t until ``hold_window`` before the planned touchdown; from there, while
  the sole's contact switch has not closed, the phase runs at ``hold_rate`` (< 1: the swing
  sole's last descent and the start of the load transfer slowed until the sole lands),
  τ = h + r (t − h), h = t_p − ``hold_window``;
- **at the touchdown** t_a (reported by the contact switch, :meth:`PhaseClock.observe_touchdown`):
  the phase moves on to the planned double-support start if it is behind it, τ(t_a⁺) =
  max(τ(t_a⁻), t_p) — an early touchdown jumps the phase forward by t_p − t_a (the rest of the
  planned descent, a few micrometres at zero speed), so the planned load transfer starts at the
  actual touchdown; it never jumps back;
- **over the double support**: the shift D = τ(t_a⁺) − t_a is blended back to the clock by the
  smoothstep s(u) = 3u² − 2u³, u = (t − t_a)/(t_e − t_a),

  .. math::

      \\tau(t) = t + D\\,(1 - s(u)), \\qquad \\tau' = 1 - \\frac{D\\, s'(u)}{t_e - t_a}

  (τ' continuous at both ends: 1 at t_a⁺ and at t_e), ending at t_e = the next planned lift-off
  − ``lift_margin`` (at least ``min_blend`` after t_a; ``final_blend`` after t_p when no lift-off
  follows), so the phase is the clock again before the next lift-off, which the simulator (and a
  robot's gait scheduler) keeps at its planned clock time.

The map is causal: τ(t) for t before a touchdown does not change when the touchdown is observed,
so a servo may evaluate it ahead of time (the compiled chunks evaluate their signals at the
chunk's start; a chunk ends before a touchdown). ``catch_up`` > 0 spreads an early touchdown's
jump over that time (a smoothstep ρ: τ = t + (τ(t_a⁻) − t_a + J ρ) (1 − s(u))).

What the walking servo reads at τ is the split of the load between the soles
(:class:`compliantctl.verify.walking_run.JointServo`, its Notes): the joint motion stays the
clock's (re-timing the whole pattern jumps or races the body; measured, docs/hybrid.md,
"Touchdown-time adaptation", with the walk's numbers: not shipped).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ParameterError

__all__ = ["PhaseClock", "PlannedTouchdown", "HOLD_WINDOW", "HOLD_RATE", "LIFT_MARGIN", "MIN_BLEND", "FINAL_BLEND", "CATCH_UP",
           "ADVANCE_EARLY"]

#: From this long before a planned touchdown the phase slows while the sole has not landed [s].
HOLD_WINDOW = 0.03
#: The phase's rate over the hold (τ' until the contact switch closes) [-].
HOLD_RATE = 0.5
#: The blend back to the clock ends this long before the next planned lift-off [s].
LIFT_MARGIN = 0.1
#: The shortest blend back [s].
MIN_BLEND = 0.05
#: The blend after the last touchdown (no lift-off follows), from its planned instant [s].
FINAL_BLEND = 0.25
#: An early touchdown's jump forward spread over this long (a smoothstep; 0: a jump) [s].
CATCH_UP = 0.0
#: Whether a touchdown before its planned instant moves the phase on to it (false: only a late sole's hold) [-].
ADVANCE_EARLY = True


@dataclass(frozen=True)
class PlannedTouchdown:
    """One planned touchdown and the end of its blend back to the clock.

    Attributes
    ----------
    side : str
        ``right`` or ``left``: the sole that lands.
    time : float
        t_p, the first planned double-support instant [s].
    blend_end : float
        t_e before any observation: the next planned lift-off − ``lift_margin`` [s].
    """

    side: str
    time: float
    blend_end: float


class PhaseClock:
    """The pattern's phase τ(t) [s] from the clock t and the touchdowns a contact switch reports (module docstring).

    Parameters
    ----------
    touchdowns : sequence of (str, float)
        The planned touchdowns (side, t_p) [s]
        (:func:`compliantctl.verify.walking_run.planned_touchdowns`).
    lift_off_times : sequence of float
        The planned lift-offs' instants [s].
    hold_window : float, optional
        [s] (default :data:`HOLD_WINDOW`).
    hold_rate : float, optional
        The phase's rate over the hold, in (0, 1] (default :data:`HOLD_RATE`; 1: no hold) [-].
    lift_margin, min_blend, final_blend, catch_up : float, optional
        [s] (defaults :data:`LIFT_MARGIN`, :data:`MIN_BLEND`, :data:`FINAL_BLEND`, :data:`CATCH_UP`).
    advance_early : bool, optional
        Move the phase on to the planned touchdown at an early one (default :data:`ADVANCE_EARLY`;
        false: only a late sole's hold re-times).

    Raises
    ------
    ParameterError
        A hold rate outside (0, 1] or a negative window or margin.

    Examples
    --------
    >>> clock = PhaseClock([("left", 2.5)], [1.3, 2.8], hold_window=0.03, hold_rate=0.5, lift_margin=0.1)
    >>> float(clock.phase(2.4))                  # the clock, before the hold
    2.4
    >>> clock.observe_touchdown(2.46, "left")     # 40 ms early: the phase jumps to the planned 2.5 s
    >>> float(clock.phase(2.46)), float(clock.phase(2.7))
    (2.5, 2.7)
    """

    def __init__(self, touchdowns, lift_off_times, *, hold_window: float | None = None, hold_rate: float | None = None,
                 lift_margin: float | None = None, min_blend: float | None = None, final_blend: float | None = None,
                 catch_up: float | None = None, advance_early: bool | None = None):
        self.hold_window = HOLD_WINDOW if hold_window is None else float(hold_window)
        self.hold_rate = HOLD_RATE if hold_rate is None else float(hold_rate)
        self.lift_margin = LIFT_MARGIN if lift_margin is None else float(lift_margin)
        self.min_blend = MIN_BLEND if min_blend is None else float(min_blend)
        self.final_blend = FINAL_BLEND if final_blend is None else float(final_blend)
        self.catch_up = CATCH_UP if catch_up is None else float(catch_up)
        self.advance_early = ADVANCE_EARLY if advance_early is None else bool(advance_early)
        if not 0.0 < self.hold_rate <= 1.0:
            raise ParameterError(f"touchdown adaptation: hold_rate {self.hold_rate!r} must lie in (0, 1] (1: no hold)")
        for name in ("hold_window", "lift_margin", "min_blend", "final_blend", "catch_up"):
            if not getattr(self, name) >= 0.0:
                raise ParameterError(f"touchdown adaptation: {name} {getattr(self, name)!r} s must be >= 0")
        lifts = np.sort(np.asarray(list(lift_off_times), dtype=float))
        planned = []
        for side, t_p in sorted(touchdowns, key=lambda st: st[1]):
            later = lifts[lifts > t_p]
            end = later[0] - self.lift_margin if later.size else t_p + self.final_blend
            planned.append(PlannedTouchdown(side=str(side), time=float(t_p), blend_end=float(end)))
        self.planned = tuple(planned)
        #: the observed touchdown instant of each planned one (None: not yet)
        self._landed: list[float | None] = [None] * len(planned)

    @property
    def observed(self) -> tuple[float | None, ...]:
        """t_a of each planned touchdown, None where none was observed [s]."""
        return tuple(self._landed)

    def observe_touchdown(self, time: float, side: str) -> None:
        """The contact switch of ``side``'s sole closed at ``time``: re-time from there (module docstring).

        Matched to the nearest planned touchdown of that side not yet observed; ignored if none is left.

        Parameters
        ----------
        time : float
            t_a [s].
        side : str
            ``right`` or ``left``.
        """
        free = [j for j, p in enumerate(self.planned) if p.side == side and self._landed[j] is None]
        if free:
            j = min(free, key=lambda i: abs(self.planned[i].time - time))
            self._landed[j] = float(time)

    def _segment(self, j: int, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(where, τ, τ', τ'') of planned touchdown j at the clock times t (where: the times it governs)."""
        p = self.planned[j]
        h = p.time - self.hold_window
        r = self.hold_rate
        a = self._landed[j]
        end = p.blend_end if a is None else max(p.blend_end, a + self.min_blend)
        begin = h if a is None else min(h, a)
        where = (t >= begin) & ((t < end) if a is not None else np.ones_like(t, dtype=bool))
        tau, rate, accel = t.copy(), np.ones_like(t), np.zeros_like(t)
        holding = t >= h if a is None else (t >= h) & (t < a)
        tau = np.where(holding, h + r * (t - h), tau)
        rate = np.where(holding, r, rate)
        if a is not None:
            before = a if a < h else h + r * (a - h)
            jump = max(p.time - before, 0.0) if (self.advance_early or a >= p.time) else 0.0
            span = end - a
            u = np.clip((t - a) / span, 0.0, 1.0)
            # the shift D(t) = (τ(t_a⁻) − t_a + J ρ(v)) (1 − s(u)): the jump J spread by ρ over catch_up
            if self.catch_up > 0:
                v = np.clip((t - a) / self.catch_up, 0.0, 1.0)
                rho, rho1, rho2 = v * v * (3 - 2 * v), 6 * v * (1 - v) / self.catch_up, \
                    np.where(v < 1, (6 - 12 * v) / self.catch_up ** 2, 0.0)
            else:
                rho, rho1, rho2 = np.ones_like(t), np.zeros_like(t), np.zeros_like(t)
            d = before - a + jump * rho
            d1, d2 = jump * rho1, jump * rho2
            sm, s1, s2 = 1.0 - u * u * (3.0 - 2.0 * u), -6.0 * u * (1.0 - u) / span, \
                np.where(u < 1.0, -(6.0 - 12.0 * u) / span ** 2, 0.0)
            after = t >= a
            tau = np.where(after, t + d * sm, tau)
            rate = np.where(after, 1.0 + d1 * sm + d * s1, rate)
            accel = np.where(after, d2 * sm + 2 * d1 * s1 + d * s2, accel)
        return where, tau, rate, accel

    def phase(self, time):
        """τ at the clock ``time`` [s] (float or array).

        Parameters
        ----------
        time : float or ndarray, shape (N,)
            Clock [s].

        Returns
        -------
        float or ndarray, shape (N,)
            Pattern time [s].
        """
        return self.phase_and_rates(time)[0]

    def phase_and_rates(self, time):
        """τ, τ' and τ'' at the clock ``time``.

        Parameters
        ----------
        time : float or ndarray, shape (N,)
            Clock [s].

        Returns
        -------
        tau : float or ndarray
            [s].
        rate : float or ndarray
            dτ/dt [-].
        acceleration : float or ndarray
            d²τ/dt² [1/s].
        """
        t = np.atleast_1d(np.asarray(time, dtype=float))
        tau, rate, accel = t.copy(), np.ones_like(t), np.zeros_like(t)
        for j in range(len(self.planned)):
            where, tj, rj, aj = self._segment(j, t)
            # a later touchdown's region (its hold, an early landing) takes over from an earlier blend
            tau, rate, accel = np.where(where, tj, tau), np.where(where, rj, rate), np.where(where, aj, accel)
        if np.ndim(time) == 0:
            return float(tau[0]), float(rate[0]), float(accel[0])
        return tau, rate, accel
