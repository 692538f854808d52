"""Coupled drives in a pattern: the torque limits and the joint plot go through the transmission R.

The cCub legs with the cable-differential waist (plants/ccub-legs-waist.toml) have the coupled
rows R_waist = [1, 1, 0; 1, -1, 0; 0, 1, 40/22] of AMARSi D2.2 (2.43) for (pitch, roll, yaw).
Independent source: R_waist inverted by hand,

    tau_s3 = tau_yaw 22/40, tau_s1 = (tau_pitch + tau_roll - tau_s3)/2, tau_s2 = (tau_pitch - tau_roll + tau_s3)/2

from tau = R^T tau_s, and (R^-1 theta_m)_pitch = (theta_m1 + theta_m2)/2, (R^-1 theta_m)_roll =
(theta_m1 - theta_m2)/2, (R^-1 theta_m)_yaw = (theta_m3 - roll) 22/40 from theta_m = R theta + delta.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from compliantctl.cli.pattern_cmd import limit_lines  # noqa: E402
from compliantctl.io.plant_file import read_plant  # noqa: E402
from compliantctl.walking.patterns import DancingSpec, PatternSpec, PreviewSpec  # noqa: E402
from compliantctl.walking.two_stage import generate_pattern  # noqa: E402

from conftest import REPO  # noqa: E402

WAIST_LEGS = read_plant(REPO / "plants" / "ccub-legs-waist.toml").params
SWAY = PatternSpec(name="waist-sway", com_height=0.355, stages=1,
                   preview=PreviewSpec(sample_time=0.02, preview_time=1.0),
                   motion=DancingSpec(amplitude_x=0.01, amplitude_y=0.02, k=2, omega=2 * np.pi, offset=0.0, cycles=1,
                                      entry_time=0.5, step_width=0.06, start_standing=0.2, stop_standing=0.2))


@pytest.fixture(scope="module")
def sway():
    return generate_pattern(SWAY, WAIST_LEGS)


def _waist(traj, array):
    return [array[:, traj.joint_names.index(j)] for j in ("waist_pitch", "waist_roll", "waist_yaw")]


def test_torque_limits_use_the_gearbox_torques_of_the_coupled_drives(sway):
    pitch, roll, yaw = _waist(sway, sway.joint_torques)
    s3 = yaw * 22 / 40
    by_hand = {"waist_pitch": (pitch + roll - s3) / 2, "waist_roll": (pitch - roll + s3) / 2, "waist_yaw": s3}
    lines, _ = limit_lines(sway, WAIST_LEGS)
    for joint, gearbox in by_hand.items():
        line = next(x for x in lines if x.split()[0] == joint)
        printed = float(re.search(r"([-\d.]+) N\*m", line).group(1))
        assert printed == pytest.approx(np.max(np.abs(gearbox)), abs=0.006), f"{joint}: {line}"
    assert np.max(np.abs(by_hand["waist_pitch"])) != pytest.approx(np.max(np.abs(pitch)), abs=0.01), \
        "the case tells the drive's torque from the joint's"


def test_joint_plot_shows_the_motor_angles_through_the_transmission(sway):
    from compliantctl.plotting import joint_plot
    m1, m2, m3 = _waist(sway, sway.motor_angles)
    roll = (m1 - m2) / 2
    by_hand = {"waist_pitch": (m1 + m2) / 2, "waist_roll": roll, "waist_yaw": (m3 - roll) * 22 / 40}
    fig = joint_plot(sway)
    for joint, expected in by_hand.items():
        ax = fig.axes[sway.joint_names.index(joint)]
        motor_line = ax.get_lines()[1]
        np.testing.assert_allclose(motor_line.get_ydata(), expected, rtol=0, atol=1e-12, err_msg=joint)
        # beside theta: the motor side differs from it only by the drives' deflection
        theta = sway.joint_angles[:, sway.joint_names.index(joint)]
        assert np.max(np.abs(expected - theta)) < 0.01, f"{joint}: deflections are small"
