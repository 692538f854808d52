"""Where the wrench loop's references aim the soles' centres of pressure (compliantctl.verify.wrench_reference).

The lever rule (compliantctl.legs.wrench_split) puts both centres of pressure at the ZMP's offset from
the line of the soles' centres. The dance's references share that offset so that both soles resist the
same tipping moment f_i (L - |x_i|) (equalise_tipping_capacity, shipped; docs/contact.md, "The whole
pattern"); the earlier share by load (share_offset_by_load) is kept for comparison. Checked by statics by
hand: the offsets each rule gives, the stance sole (the total minus the closing sole's share) carrying the
rest, the forces and the twist about each centre of pressure the lever split's, and the capacity rule's
split against a brute-force search for the largest smaller capacity.
"""

from __future__ import annotations

import numpy as np
import pytest

from compliantctl.errors import ParameterError
from compliantctl.legs.wrench_split import lever_split
from compliantctl.verify.wrench_reference import equalise_tipping_capacity, planned_closing_wrench, share_offset_by_load
from test_legs_wrench_split import AHEAD, WIDTH, _total  # the same two soles and total wrench


def _cop(force, moment):
    """The centre of pressure (x, y) [m] of a sole's wrench about its frame's origin."""
    return np.array([-moment[1] / force[2], moment[0] / force[2]])


@pytest.mark.parametrize("share", [1.0 / 3.0, 0.5, 0.8], ids=["closing-lighter", "equal", "closing-heavier"])
def test_the_zmps_offset_is_shared_by_load(share):
    """150 N with its ZMP 30 mm ahead of the centres' line, a share of it on the closing sole: by hand its
    centre of pressure lies beta_c x 30 mm ahead of its centre (1/3: 0.6 x, 18 mm; equal: the lever's 30 mm;
    0.8: 1.18 x) and the stance sole's beta_s x 30 mm; the total wrench is kept."""
    weight, offset = 150.0, 0.03
    f, m = _total(weight, (AHEAD + offset, share * WIDTH), tangential=(6.0, -3.0), twist=1.5)
    lever = lever_split(f, m, np.eye(3), [0.0, WIDTH, 0.0], AHEAD)
    aimed = share_offset_by_load(lever[None, :], np.array([f[2]]), AHEAD)[0]
    fc, fs = share * weight, (1.0 - share) * weight
    beta_c, beta_s = weight * fc / (fc ** 2 + fs ** 2), weight * fs / (fc ** 2 + fs ** 2)
    np.testing.assert_allclose(aimed[:3], lever[:3], rtol=1e-12, err_msg="the forces are the lever's")
    np.testing.assert_allclose(_cop(aimed[:3], aimed[3:]), [AHEAD + beta_c * offset, 0.0], atol=1e-12,
                               err_msg=f"the closing sole's centre of pressure beta_c = {beta_c:.4g} of the offset")
    rest_f = f - aimed[:3]
    rest_m = m - (aimed[3:] + np.cross([0.0, WIDTH, 0.0], aimed[:3]))
    np.testing.assert_allclose(_cop(rest_f, rest_m), [AHEAD + beta_s * offset, 0.0], atol=1e-12,
                               err_msg=f"the stance sole carries the rest: beta_s = {beta_s:.4g} of the offset")
    # the yaw moment about each sole's own centre of pressure is the lever's share of the twist (alpha 1.5 N m)
    cop_lever, cop_aimed = (np.r_[_cop(w[:3], w[3:]), 0.0] for w in (lever, aimed))
    twist_lever = lever[5] - np.cross(cop_lever, lever[:3])[2]
    twist_aimed = aimed[5] - np.cross(cop_aimed, aimed[:3])[2]
    assert twist_aimed == pytest.approx(twist_lever, abs=1e-12) and twist_lever == pytest.approx(share * 1.5), \
        f"the twist about the centre of pressure: {twist_aimed} against the lever's {twist_lever}"
    if share == 0.5:
        np.testing.assert_allclose(aimed, lever, atol=1e-12, err_msg="on equal loads the lever rule")


def test_a_sole_that_carries_it_all_keeps_the_lever_split():
    """Where the ZMP lies beyond a sole's centre the lever gives that sole the whole wrench (the other nothing):
    beta_c = F f_c/(f_c^2 + 0) = 1 for the closing sole carrying it all, and a closing sole carrying nothing
    keeps its zero wrench."""
    for zmp_y in (WIDTH + 0.01, -0.01):
        f, m = _total(100.0, (AHEAD + 0.03, zmp_y))
        lever = lever_split(f, m, np.eye(3), [0.0, WIDTH, 0.0], AHEAD)
        aimed = share_offset_by_load(lever[None, :], np.array([f[2]]), AHEAD)[0]
        np.testing.assert_allclose(aimed, lever, atol=1e-12, err_msg=f"ZMP at y = {zmp_y} m: the lever split")


def test_a_share_that_is_not_one_is_refused():
    with pytest.raises(ParameterError, match="closing sole carries -1 N of a total normal force of 100 N"):
        share_offset_by_load(np.array([[0.0, 0.0, -1.0, 0.0, 0.0, 0.0]]), np.array([100.0]), AHEAD)
    with pytest.raises(ParameterError, match="at sample 1 the closing sole carries 120 N"):
        share_offset_by_load(np.array([[0.0, 0.0, 50.0, 0.0, -2.0, 0.0], [0.0, 0.0, 120.0, 0.0, -2.0, 0.0]]),
                             np.array([100.0, 100.0]), AHEAD)


HALF_LENGTH = 0.07  # the cCub sole, 0.14 m long [m]


def _stance_cop(f, m, aimed):
    """The stance sole's centre of pressure (x, y) [m] when it carries the total minus the closing sole's ``aimed``."""
    rest_f = f - aimed[:3]
    rest_m = m - (aimed[3:] + np.cross([0.0, WIDTH, 0.0], aimed[:3]))
    return _cop(rest_f, rest_m)


@pytest.mark.parametrize("share, offset, closing_x, stance_x", [
    (1.0 / 3.0, 0.03, 0.010, 0.040),     # 50 / 100 N: c = 150 (0.07 - 0.03)/2 = 3 N m; 0.07 - 3/50 = 10 mm
    (0.6, 0.03, 0.11 / 3.0, 0.020),      # 90 / 60 N: the stance sole the lighter, 0.07 - 3/60 = 20 mm; 3.3/90
    (1.0 / 3.0, -0.03, -0.010, -0.040),  # the ZMP behind the centres: the heels, mirrored
    (0.2, 0.03, 0.0, 0.0375),            # 30 / 120 N: 0.07 - 3/30 < 0: the light sole at its centre, 4.5/120
    (0.5, 0.03, 0.03, 0.03),             # equal loads: the lever rule
], ids=["closing-lighter", "closing-heavier", "heels", "light-sole-centred", "equal"])
def test_the_offset_is_shared_so_both_soles_resist_the_same_tipping_moment(share, offset, closing_x, stance_x):
    """150 N with its ZMP 30 mm ahead of (or behind) the centres' line: by hand f_c x_c + f_s x_s = F D, and
    f_c (L - |x_c|) = f_s (L - |x_s|) = F (L - |D|)/2 = 3 N m (L = 70 mm), unless the lighter sole would have to
    pass its centre (then it sits there and the heavier carries F D). The forces and the twist about each
    centre of pressure are the lever's. (The share by load aims the first case's closing sole 18 mm ahead,
    F f_c/(f_c^2 + f_s^2) D: 3.1 against 3.0 N m here, but at D = 10 mm 3.3 N m against 4.6 for the heavy sole.)"""
    weight = 150.0
    f, m = _total(weight, (AHEAD + offset, share * WIDTH), tangential=(6.0, -3.0), twist=1.5)
    lever = lever_split(f, m, np.eye(3), [0.0, WIDTH, 0.0], AHEAD)
    aimed = equalise_tipping_capacity(lever[None, :], np.array([f[2]]), AHEAD, HALF_LENGTH)[0]
    np.testing.assert_allclose(aimed[:3], lever[:3], rtol=1e-12, err_msg="the forces are the lever's")
    np.testing.assert_allclose(_cop(aimed[:3], aimed[3:]), [AHEAD + closing_x, 0.0], atol=1e-12,
                               err_msg=f"the closing sole's centre of pressure {closing_x * 1e3:.4g} mm ahead of its centre")
    np.testing.assert_allclose(_stance_cop(f, m, aimed), [AHEAD + stance_x, 0.0], atol=1e-12,
                               err_msg=f"the stance sole carries the rest, {stance_x * 1e3:.4g} mm ahead of its centre")
    fc, fs = share * weight, (1.0 - share) * weight
    capacities = (fc * (HALF_LENGTH - abs(closing_x)), fs * (HALF_LENGTH - abs(stance_x)))
    if closing_x and stance_x:
        assert capacities[0] == pytest.approx(3.0) and capacities[1] == pytest.approx(3.0), \
            f"both soles resist 3 N m: {capacities}"
    cop_lever, cop_aimed = (np.r_[_cop(w[:3], w[3:]), 0.0] for w in (lever, aimed))
    twist_lever = lever[5] - np.cross(cop_lever, lever[:3])[2]
    twist_aimed = aimed[5] - np.cross(cop_aimed, aimed[:3])[2]
    assert twist_aimed == pytest.approx(twist_lever, abs=1e-12), \
        f"the twist about the centre of pressure: {twist_aimed} against the lever's {twist_lever}"


def test_the_capacity_split_is_the_best_of_every_split_of_the_same_moment():
    """A second algorithm: for random loads and offsets, a brute-force search over the closing sole's fore-aft
    centre of pressure (1 um grid over the sole, the stance sole's from the total's moment, both inside their
    soles) for the largest smaller tipping capacity min_i f_i (L - |x_i|); the rule's split reaches it within
    the grid's step times the loads (2e-4 N m) and is admissible."""
    rng = np.random.default_rng(12)
    grid = np.linspace(-HALF_LENGTH, HALF_LENGTH, 140001)
    for _ in range(40):
        weight, share, offset = rng.uniform(80.0, 200.0), rng.uniform(0.05, 0.95), rng.uniform(-0.065, 0.065)
        f, m = _total(weight, (AHEAD + offset, share * WIDTH))
        lever = lever_split(f, m, np.eye(3), [0.0, WIDTH, 0.0], AHEAD)
        aimed = equalise_tipping_capacity(lever[None, :], np.array([f[2]]), AHEAD, HALF_LENGTH)[0]
        fc, fs = lever[2], weight - lever[2]
        xc, xs = _cop(aimed[:3], aimed[3:])[0] - AHEAD, _stance_cop(f, m, aimed)[0] - AHEAD
        assert fc * xc + fs * xs == pytest.approx(weight * offset, abs=1e-12), "the total's fore-aft moment kept"
        got = min(fc * (HALF_LENGTH - abs(xc)), fs * (HALF_LENGTH - abs(xs)))
        xs_grid = (weight * offset - fc * grid) / fs
        inside = np.abs(xs_grid) <= HALF_LENGTH
        best = np.max(np.minimum(fc * (HALF_LENGTH - np.abs(grid)), fs * (HALF_LENGTH - np.abs(xs_grid)))[inside])
        assert got == pytest.approx(best, abs=2e-4) and abs(xc) <= HALF_LENGTH and abs(xs) <= HALF_LENGTH, \
            f"F {weight:.4g} N, share {share:.3g}, D {offset * 1e3:.4g} mm: {got} N m against the best {best} N m"


def test_the_capacity_split_refuses_a_sole_without_length():
    lever = np.array([[0.0, 0.0, 50.0, 0.0, -2.0, 0.0]])
    with pytest.raises(ParameterError, match="half_length 0.0 m; expected > 0"):
        equalise_tipping_capacity(lever, np.array([100.0]), AHEAD, 0.0)
    with pytest.raises(ParameterError, match="at sample 0 the closing sole carries 50 N of a total normal force of 40 N"):
        equalise_tipping_capacity(lever, np.array([40.0]), AHEAD, HALF_LENGTH)


def test_an_unknown_sharing_is_refused_naming_the_choices():
    with pytest.raises(ParameterError, match="offset_sharing 'equal'; expected one of capacity, load, lever"):
        planned_closing_wrench(None, None, offset_sharing="equal")
