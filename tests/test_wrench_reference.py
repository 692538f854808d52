"""Where the wrench loop's references aim the soles' centres of pressure (compliantctl.verify.wrench_reference).

The lever rule (compliantctl.legs.wrench_split) puts both centres of pressure at the ZMP's offset from
the line of the soles' centres; the dance's references share that offset by load instead, so the
lighter sole's centre of pressure stays nearer its centre (docs/contact.md, "The whole pattern").
Checked by statics by hand: the two soles' offsets are beta_i D with beta_i = F f_i / (f_c^2 + f_s^2),
the stance sole (the total minus the closing sole's share) carries the rest, the forces and the twist
about each centre of pressure are the lever split's.
"""

from __future__ import annotations

import numpy as np
import pytest

from compliantctl.errors import ParameterError
from compliantctl.legs.wrench_split import lever_split
from compliantctl.verify.wrench_reference import share_offset_by_load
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
