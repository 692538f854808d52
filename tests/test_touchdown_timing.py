"""Touchdown-time adaptation (compliantctl.verify.touchdown_timing): the pattern's phase against hand-computed shifts.

The plan of the cCub walk: the left sole lands at 2.5 s, the right lifts at 2.8 s; the right lands at
4.0 s, the left lifts at 4.3 s. With the shipped constants (hold 30 ms before a touchdown at half
rate, the blend back over the smoothstep s(u) = 3u² − 2u³ ending 0.1 s before the next lift-off) the
phase τ is worked out by hand below; the rates are checked against central differences of τ.
"""

from __future__ import annotations

import numpy as np
import pytest

from compliantctl.errors import ParameterError
from compliantctl.verify.touchdown_timing import PhaseClock

PLAN = [("left", 2.5), ("right", 4.0)]
LIFTS = [1.3, 2.8, 4.3]


def clock() -> PhaseClock:
    return PhaseClock(PLAN, LIFTS, hold_window=0.03, hold_rate=0.5, lift_margin=0.1, min_blend=0.05,
                      final_blend=0.25)


def test_an_early_touchdown_starts_the_planned_double_support_and_blends_back_by_hand():
    c = clock()
    c.observe_touchdown(2.46, "left")   # 40 ms early, before the hold
    # at the touchdown the phase is the planned 2.5 s; the blend ends at 2.8 − 0.1 = 2.7 s
    assert c.phase(2.46) == pytest.approx(2.5, abs=1e-12), "the planned double support starts at the touchdown"
    # halfway (u = 0.5, s = 0.5): τ = 2.58 + 0.04 · 0.5; τ' = 1 − 0.04 · 6 · 0.25 / 0.24
    tau, rate, accel = c.phase_and_rates(2.58)
    assert tau == pytest.approx(2.60, abs=1e-12), tau
    assert rate == pytest.approx(0.75, abs=1e-12), rate
    assert accel == pytest.approx(0.0, abs=1e-9), "s'' = 0 at u = 1/2"
    # a quarter in (u = 0.25, s = 5/32): τ = 2.52 + 0.04 · 27/32
    assert c.phase(2.52) == pytest.approx(2.52 + 0.04 * 27 / 32, abs=1e-12)
    # the clock again from 2.7 s on, and before the touchdown
    for t in (2.7, 2.75, 3.5, 2.40):
        assert c.phase(t) == pytest.approx(t, abs=1e-12), t


def test_a_late_touchdown_is_held_then_caught_up_by_hand():
    c = clock()
    # not landed: from 2.47 s the phase runs at half rate
    assert c.phase(2.49) == pytest.approx(2.47 + 0.5 * 0.02, abs=1e-12)
    assert c.phase(2.55) == pytest.approx(2.47 + 0.5 * 0.08, abs=1e-12), "past the plan, still at half rate"
    held = c.phase(np.array([2.40, 2.48, 2.50]))
    c.observe_touchdown(2.52, "left")   # 20 ms late: τ(2.52⁻) = 2.495, moved on to the planned 2.5
    assert np.allclose(c.phase(np.array([2.40, 2.48, 2.50])), held, atol=0, rtol=0), \
        "causal: the phase before the touchdown does not change when it is observed"
    assert c.phase(2.52) == pytest.approx(2.5, abs=1e-12)
    # the lag D = −0.02 s caught up by 2.7 s: at u = 0.5 (t = 2.61) τ = 2.61 − 0.01, τ' = 1 + 0.02 · 1.5 / 0.18
    tau, rate, _ = c.phase_and_rates(2.61)
    assert tau == pytest.approx(2.60, abs=1e-12)
    assert rate == pytest.approx(1 + 0.03 / 0.18, abs=1e-12)
    assert c.phase(2.7) == pytest.approx(2.7, abs=1e-12)


def test_a_touchdown_after_its_planned_instant_in_the_hold_does_not_jump_back():
    c = clock()
    c.observe_touchdown(2.54, "left")   # τ(2.54⁻) = 2.47 + 0.035 = 2.505 > 2.5: no jump
    assert c.phase(2.54) == pytest.approx(2.505, abs=1e-12)
    assert c.phase(2.5399999) == pytest.approx(2.47 + 0.5 * 0.0699999, abs=1e-9)


def test_each_touchdown_is_matched_to_its_own_side_and_the_rates_are_the_phases_derivatives():
    c = clock()
    c.observe_touchdown(2.46, "left")
    c.observe_touchdown(3.95, "right")   # 50 ms early: τ = 4.0 there, the blend to 4.3 − 0.1 = 4.2 s
    assert c.observed == (2.46, 3.95)
    assert c.phase(3.95) == pytest.approx(4.0, abs=1e-12)
    assert c.phase(3.0) == pytest.approx(3.0, abs=1e-12), "between the steps: the clock"
    # τ' and τ'' against central differences (step 1e-5 s; the truncation error ~ h² τ''' ≈ 1e-7)
    eps = 1e-5
    for t in (2.5, 2.55, 2.65, 4.0, 4.1):
        tau, rate, accel = c.phase_and_rates(t)
        lo, hi = c.phase(t - eps), c.phase(t + eps)
        assert rate == pytest.approx((hi - lo) / (2 * eps), abs=1e-6), t
        assert accel == pytest.approx((hi - 2 * tau + lo) / eps ** 2, abs=1e-3), t


def test_the_last_touchdown_blends_over_its_final_window_and_bad_constants_are_named():
    c = PhaseClock([("left", 7.0)], [5.8], hold_window=0.03, hold_rate=0.5, lift_margin=0.1, final_blend=0.25)
    c.observe_touchdown(6.98, "left")   # no lift-off follows: the blend ends at 7.0 + 0.25 s
    assert c.phase(6.98) == pytest.approx(7.0, abs=1e-12)
    assert c.phase(7.115) == pytest.approx(7.115 + 0.02 * 0.5, abs=1e-12), "u = 0.5 of 6.98 .. 7.25 s"
    assert c.phase(7.25) == pytest.approx(7.25, abs=1e-12)
    with pytest.raises(ParameterError, match="hold_rate"):
        PhaseClock(PLAN, LIFTS, hold_rate=0.0)
    with pytest.raises(ParameterError, match="lift_margin"):
        PhaseClock(PLAN, LIFTS, lift_margin=-0.1)
