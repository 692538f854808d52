"""ZMP references, feet and the stage-1 COM plan of the shipped walking and dancing patterns.

Independent sources: the footstep rule and eqs. (3.1)-(3.2) of AMARSi D2.2 chapter 3 evaluated
here; finite differences of the sampled signals for the splines' continuity; the cart-table
relation p = c - (z_c/g) c'' recomputed from the planned COM by central differences.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from compliantctl.errors import PatternError
from compliantctl.io.pattern_file import read_pattern
from compliantctl.walking.patterns import DancingSpec, FootGeometry, PatternSpec, PreviewSpec, WalkingSpec
from compliantctl.walking.reference import (inside_polygon, quintic_hermite, support_polygon, swing_profile,
                                            zmp_reference)
from compliantctl.walking.stage1 import plan_com

REPO = Path(__file__).resolve().parents[1]
WALK = REPO / "designs" / "ccub-walk.toml"
DANCES = [REPO / "designs" / "ccub-dance.toml", REPO / "designs" / "ccub-dance-k4.toml"]


@pytest.fixture(scope="module")
def walk():
    return read_pattern(WALK)


def test_the_walk_file_holds_the_deliverables_parameters(walk):
    m = walk.motion
    assert (m.step_length, 2 * m.step_time, m.step_width, m.foot_lift, m.double_support_fraction) == \
        pytest.approx((0.10, 3.0, 0.064, 0.03, 0.2)), "D2.2 3.2.2: 0.10 m, 3 s, 0.064 m, 0.03 m, 20 %"
    assert walk.preview.sample_time == pytest.approx(0.005) and walk.preview.preview_time == pytest.approx(1.6)


def test_footholds_zmp_and_swing_follow_the_step_rule(walk):
    ref = zmp_reference(walk.motion, walk.foot, walk.preview.sample_time)
    m, ts = walk.motion, walk.preview.sample_time
    assert len(ref.footsteps) == m.steps
    for step in ref.footsteps:
        ahead = min(step.index, m.steps - 1)  # the last step closes the feet
        assert step.target[0] == pytest.approx(ahead * m.step_length), f"step {step.index} lands at i*L"
        assert abs(step.target[1]) == pytest.approx(m.step_width)
        assert step.stance == ("right" if step.index % 2 == 1 else "left"), "first support right, then alternating"
        single = (ref.time >= step.lift_off - 1e-9) & (ref.time < step.end - 1e-9)
        assert single.sum() == round(m.single_support_time / ts), "single-support samples"
        assert set(ref.phase[single]) == {f"single_{step.stance}"}
        stance_foot = ref.right_foot if step.stance == "right" else ref.left_foot
        centre = stance_foot[single][0, :2] + [walk.foot.center_offset, 0.0]
        np.testing.assert_allclose(ref.zmp[single], np.tile(centre, (single.sum(), 1)), atol=1e-15,
                                   err_msg=f"step {step.index}: the ZMP stays at the stance foot's centre")
        swing = ref.right_foot if step.swing == "right" else ref.left_foot
        height = swing[single, 2]
        assert height.max() == pytest.approx(m.foot_lift, rel=2e-3), "peak lift at mid-swing"
        landed = np.searchsorted(ref.time, step.end - 1e-9)
        np.testing.assert_allclose(swing[landed], [*step.target, 0.0], atol=1e-15, err_msg="lands flat on target")
    # double support fills the rest and the ZMP ends between the final feet
    assert np.sum(ref.phase == "double") == ref.time.size - m.steps * round(m.single_support_time / ts)
    np.testing.assert_allclose(ref.zmp[-1], [(m.steps - 1) * m.step_length + walk.foot.center_offset, 0.0],
                               atol=1e-15)


def test_smooth_transfer_and_swing_are_continuous(walk):
    ref = zmp_reference(walk.motion, walk.foot, walk.preview.sample_time)
    ts = walk.preview.sample_time
    tds = walk.motion.double_support_time
    speed = np.abs(np.diff(ref.zmp, axis=0)) / ts
    # smoothstep's peak slope is 15/8 of the mean: ZMP moves at most 15/8 * distance / T_ds
    distance = np.hypot(walk.motion.step_length, 2 * walk.motion.step_width)
    assert speed.max() <= 15 / 8 * distance / tds * (1 + 1e-6), f"ZMP speed {speed.max():.3f} m/s"
    accel_jump = np.abs(np.diff(ref.zmp, 2, axis=0)).max() / ts ** 2
    assert accel_jump < 6 * 10 / np.sqrt(3) * distance / tds ** 2, "bounded curvature: no jumps in the ZMP"
    # the swing profile 64 h tau^3 (1 - tau)^3: zero height, speed and acceleration at both ends
    tau = np.array([0.0, 1e-4, 1 - 1e-4, 1.0])
    h = swing_profile(tau, 1.0)
    assert h[0] == 0 and h[-1] == 0 and h[1] < 1e-10 and h[2] < 1e-10, "lift-off and touch-down are flat to 3rd order"
    assert swing_profile(np.array([0.5]), 0.03)[0] == pytest.approx(0.03)


@pytest.mark.parametrize("path", DANCES, ids=lambda p: p.stem)
def test_dance_follows_eqs_3_1_and_3_2_and_enters_smoothly(path):
    spec = read_pattern(path)
    m, ts = spec.motion, spec.preview.sample_time
    ref = zmp_reference(m, spec.foot, ts)
    assert set(ref.phase) == {"double"}, "quasi-dancing keeps both feet on the ground"
    t_on = m.start_standing + m.entry_time
    on = (ref.time >= t_on - 1e-9) & (ref.time <= t_on + m.path_time + 1e-9)
    s = ref.time[on] - t_on
    np.testing.assert_allclose(ref.zmp[on, 0], m.amplitude_x * np.sin(m.k * m.omega * s) + m.offset, atol=1e-12,
                               err_msg="eq. (3.1)")
    np.testing.assert_allclose(ref.zmp[on, 1], m.amplitude_y * np.sin(m.omega * s) + m.offset_y, atol=1e-12,
                               err_msg="eq. (3.2), about the lateral centre offset_y")
    assert np.all(ref.zmp[ref.time < m.start_standing - 1e-9] == 0), "standing: ZMP at 0"
    np.testing.assert_allclose(ref.zmp[-1], [0.0, 0.0], atol=1e-15, err_msg="back to standing")
    # C2 at the junctions: from sample to sample the acceleration (second difference) changes by
    # about jerk * T; at the four junctions (standing/spline/path/spline/standing) it must change no
    # more than inside the pieces, where a step in acceleration (a spline that matched the velocity
    # only) would stand out
    second = np.diff(ref.zmp, 2, axis=0) / ts ** 2
    steps = np.abs(np.diff(second, axis=0))  # steps[i] spans samples i .. i + 3
    junctions = [m.start_standing, t_on, t_on + m.path_time, t_on + m.path_time + m.entry_time]
    near = np.zeros(steps.shape[0], dtype=bool)
    for tj in junctions:
        j = int(round(tj / ts))
        near[max(0, j - 4):j + 2] = True
    inside = steps[~near].max(axis=0)
    at_junctions = steps[near].max(axis=0)
    assert np.all(at_junctions <= 1.5 * inside), \
        f"acceleration steps at the junctions {at_junctions} m/s^2 against {inside} inside the pieces"


def test_quintic_hermite_meets_its_end_conditions():
    h, start, end = 0.7, (0.1, -0.3, 2.0), (0.5, 1.2, -1.0)
    eps = 1e-5
    t = np.array([0.0, eps, 2 * eps, h - 2 * eps, h - eps, h])
    p = quintic_hermite(t, h, start, end)
    assert p[0] == pytest.approx(start[0]) and p[-1] == pytest.approx(end[0])
    assert (p[1] - p[0]) / eps == pytest.approx(start[1] + start[2] * eps / 2, rel=1e-6, abs=1e-6)
    assert (p[-1] - p[-2]) / eps == pytest.approx(end[1] - end[2] * eps / 2, rel=1e-6, abs=1e-6)
    assert (p[2] - 2 * p[1] + p[0]) / eps ** 2 == pytest.approx(start[2], rel=1e-3)
    assert (p[-1] - 2 * p[-2] + p[-3]) / eps ** 2 == pytest.approx(end[2], rel=1e-3)


def test_support_polygon_of_two_feet():
    foot = FootGeometry(length=0.14, width=0.07, center_offset=0.02)
    poly = support_polygon(foot, [np.array([0.0, -0.064]), np.array([0.1, 0.064])])
    assert len(poly) == 6, "two offset rectangles: a hexagon"
    assert inside_polygon(poly, [0.02, -0.064]) == pytest.approx(0.035), "centre of the right sole: half a width"
    assert inside_polygon(poly, [0.02 - 0.08, -0.064]) == pytest.approx(-0.01), "1 cm behind the right heel"


@pytest.mark.parametrize("path", [WALK, *DANCES], ids=lambda p: p.stem)
def test_stage_one_cart_zmp_tracks_the_reference(path):
    spec = read_pattern(path)
    plan = plan_com(spec)
    ts, zc, g = spec.preview.sample_time, spec.com_height, plan.controller.gravity
    # the cart relation recomputed from the COM positions alone: with the jerk u held over each
    # sample the central difference is c''(k) + (T/6)(u(k) - u(k-1)), so it agrees to z_c/g * T/6 * Δu
    # (below 0.1 mm here)
    c = plan.com[:, :2]
    acc = (c[2:] - 2 * c[1:-1] + c[:-2]) / ts ** 2
    np.testing.assert_allclose(c[1:-1] - zc / g * acc, plan.cart_zmp[1:-1], atol=1e-4,
                               err_msg="cart ZMP = c - z_c/g c'' from the planned COM")
    assert plan.peak_cart_error < 1e-3, f"{path.stem}: the cart's ZMP within 1 mm of the reference, got " \
                                        f"{plan.peak_cart_error * 1e3:.2f} mm"
    assert np.all(plan.com[:, 2] == zc)
    np.testing.assert_allclose(plan.com[-1, :2], plan.reference.zmp[-1], atol=1e-3,
                               err_msg="ends standing above the final ZMP")


# ---------------------------------------------------------------------------- bad input
def _file(tmp_path, text):
    p = tmp_path / "p.toml"
    p.write_text(text)
    return p


GOOD = WALK.read_text().replace('plant = "../plants/ccub-legs.toml"\n', "")


@pytest.mark.parametrize("old, new, words", [
    ("double_support_fraction = 0.2", "double_support_fraction = 1.2", ["double_support_fraction", "1.2", "(0, 1)"]),
    ("double_support_fraction = 0.2", "double_support_fraction = 0", ["double_support_fraction", "(0, 1)"]),
    ('preview_time = "1.6 s"', 'preview_time = "1.0 s"', ["preview_time", "1 s", "step time 1.5 s"]),
    ('step_length = "0.10 m"', 'step_length = "0.10 s"', ["step_length", "0.10 s", "m"]),
    ("steps = 4", "steps = 1", ["steps", "1", "[2,"]),
    ('first_support = "right"', 'first_support = "middle"', ["first_support", "middle", "right"]),
    ('foot_lift = "0.03 m"', 'foot_lift = "0.03 m"\nlift_height = 1', ["lift_height", "unknown"]),
    ('step_width = "0.064 m"', 'step_width = "0.02 m"', ["step_width", "overlap"]),
], ids=["fraction-above-1", "fraction-0", "preview-short", "unit", "steps", "side", "unknown-key", "overlap"])
def test_bad_walking_files_name_the_file_key_value_and_expectation(tmp_path, old, new, words):
    assert old in GOOD
    path = _file(tmp_path, GOOD.replace(old, new))
    with pytest.raises(PatternError) as err:
        read_pattern(path)
    message = str(err.value)
    assert str(path) in message, message
    for w in words:
        assert w in message, f"{w!r} not in: {message}"


def test_odd_k_and_both_motions_are_refused(tmp_path):
    dance = DANCES[0].read_text().replace('plant = "../plants/ccub-legs.toml"\n', "")
    with pytest.raises(PatternError, match=r"\[dancing\] k: 3 is odd"):
        read_pattern(_file(tmp_path, dance.replace("k = 2", "k = 3")))
    both = GOOD + "\n[dancing]\nk = 2\n"
    with pytest.raises(PatternError, match="exactly one of the tables"):
        read_pattern(_file(tmp_path, both))


def test_a_reference_off_the_soles_names_the_time():
    spec = DancingSpec(amplitude_x=0.02, amplitude_y=0.09, k=2, omega=2 * np.pi, offset=0.02, cycles=1,
                       entry_time=1.0, step_width=0.064)
    with pytest.raises(PatternError, match=r"leaves the support polygon at t = \d+\.\d+ s"):
        zmp_reference(spec, FootGeometry(), 0.005)


def test_specs_refuse_bad_values_directly():
    with pytest.raises(PatternError, match="double_support_fraction"):
        WalkingSpec(step_length=0.1, step_time=1.5, step_width=0.064, foot_lift=0.03, double_support_fraction=1.0,
                    steps=4)
    walking = WalkingSpec(step_length=0.1, step_time=1.5, step_width=0.064, foot_lift=0.03,
                          double_support_fraction=0.2, steps=4)
    with pytest.raises(PatternError, match="shorter than the step time"):
        PatternSpec(name="x", motion=walking, com_height=0.36, preview=PreviewSpec(preview_time=1.0))


def test_transfer_end_speed_blends_the_quintic_towards_linear():
    """s(τ) = (1 − λ)(10τ³ − 15τ⁴ + 6τ⁵) + λτ: its ends' slopes by finite differences, its limits, monotone."""
    from compliantctl.walking.reference import smoothstep, transfer_shape
    tau = np.linspace(0.0, 1.0, 2001)
    assert np.array_equal(transfer_shape(tau, "smooth", 0.0), smoothstep(tau)), "λ = 0: the quintic, bit for bit"
    assert np.array_equal(transfer_shape(tau, "linear"), tau)
    h = 1e-6
    for lam in (0.1, 0.2, 0.5, 1.0):
        s = transfer_shape(tau, "smooth", lam)
        assert s[0] == 0 and s[-1] == pytest.approx(1.0, abs=1e-15)
        assert np.all(np.diff(s) > 0), f"λ = {lam}: monotone"
        # the slope at both ends is λ (second-order one-sided differences), the curvature there zero
        ends = transfer_shape(np.array([0.0, h, 2 * h, 1 - 2 * h, 1 - h, 1.0]), "smooth", lam)
        assert (-3 * ends[0] + 4 * ends[1] - ends[2]) / (2 * h) == pytest.approx(lam, abs=1e-6)
        assert (3 * ends[5] - 4 * ends[4] + ends[3]) / (2 * h) == pytest.approx(lam, abs=1e-6)
        np.testing.assert_allclose(s, (1 - lam) * (10 * tau ** 3 - 15 * tau ** 4 + 6 * tau ** 5) + lam * tau, atol=1e-15)


def test_the_walks_leaving_sole_keeps_a_share_of_the_load_until_its_lift_off(walk):
    """The shipped walk's planned share of the leaving sole over the last 50 ms before each lift-off.

    With the quintic transfer the share falls as s₂(Δτ) ≈ 10 Δτ³ (Δτ = time to lift-off / T_ds): under
    2 % of the load from 40 ms before the lift-off, the planned low-load dwell where the real soles
    rolled and slid (docs/hybrid.md, "Verified walking"). The shipped end speed λ keeps
    1 − s(1 − Δτ) = λ Δτ + (1 − λ) s₂(Δτ): the formula here against the share split_share computes
    from the ZMP reference and the feet.
    """
    from types import SimpleNamespace

    from compliantctl.hybrid.support_split import split_share
    ref = zmp_reference(walk.motion, walk.foot, walk.preview.sample_time)
    share = split_share(SimpleNamespace(zmp_reference=ref.zmp, right_foot=ref.right_foot, left_foot=ref.left_foot),
                        walk.foot)
    lam, tds = getattr(walk.motion, "transfer_end_speed", 0.0), walk.motion.double_support_time
    for step in ref.footsteps[1:]:   # from one stance sole's centre to the other's (the first starts between the feet)
        leaving = share if step.swing == "left" else 1 - share
        k40 = int(round((step.lift_off - 0.04) / walk.preview.sample_time))
        assert leaving[k40] > 0.035, f"step {step.index}: {leaving[k40]:.4f} of the load 40 ms before the lift-off"
        for before in (0.01, 0.02, 0.03, 0.04, 0.05):
            k = int(round((step.lift_off - before) / walk.preview.sample_time))
            d = before / tds
            expected = lam * d + (1 - lam) * (10 * d ** 3 - 15 * d ** 4 + 6 * d ** 5)
            assert leaving[k] == pytest.approx(expected, abs=1e-9), (step.index, before)
    assert 0.1 <= lam <= 0.35, "inside the measured neighbourhood (docs/hybrid.md)"


def test_transfer_end_speed_is_checked_with_the_file_and_the_key(tmp_path):
    text = WALK.read_text().replace('plant = "../plants/ccub-legs.toml"\n', "")
    for value, expected in (("1.5", "transfer_end_speed"), ("-0.1", "transfer_end_speed")):
        bad = tmp_path / "bad.toml"
        bad.write_text(_with_end_speed(text, value))
        with pytest.raises(PatternError, match=expected) as info:
            read_pattern(bad)
        assert str(bad) in str(info.value)
    bad.write_text(_with_end_speed(text, "0.2").replace('transfer = "smooth"', 'transfer = "linear"'))
    with pytest.raises(PatternError, match="transfer_end_speed.*linear") as info:
        read_pattern(bad)
    assert str(bad) in str(info.value)
    # a file without the key keeps the quintic (λ = 0): its reference is the old one, bit for bit
    plain = tmp_path / "plain.toml"
    plain.write_text(_with_end_speed(text, None))
    spec = read_pattern(plain)
    assert spec.motion.transfer_end_speed == 0.0
    ref = zmp_reference(spec.motion, spec.foot, spec.preview.sample_time)
    step = ref.footsteps[1]
    window = (ref.time >= step.start - 1e-9) & (ref.time < step.lift_off - 1e-9)
    tau = (ref.time[window] - step.start) / (step.lift_off - step.start)
    a, b = ref.zmp[np.flatnonzero(window)[0] - 1], ref.zmp[np.flatnonzero(window)[-1] + 1]
    quintic = tau ** 3 * (10 - 15 * tau + 6 * tau * tau)
    assert np.array_equal(ref.zmp[window], a + (b - a) * quintic[:, None])


def _with_end_speed(text: str, value: str | None) -> str:
    """The walk file's text with ``transfer_end_speed`` set to ``value`` (None: without the key)."""
    lines = [line for line in text.splitlines() if not line.startswith("transfer_end_speed")]
    if value is not None:
        lines.insert(lines.index("[walking]") + 1, f"transfer_end_speed = {value}")
    return "\n".join(lines) + "\n"
