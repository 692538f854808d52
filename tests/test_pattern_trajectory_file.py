"""The trajectory file holds the legs' configurations, and they read back to the pattern's feet and COM.

Independent source: Pinocchio's forward kinematics and centre of mass of the configurations read
from the file, against the sole positions and the COM the pattern planned (the IK meets them to
1e-10 m).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from compliantctl.errors import ScenarioError  # noqa: E402
from compliantctl.io.pattern_output import write_trajectory  # noqa: E402
from compliantctl.io.trajectory_file import read_joint_trajectory, read_trajectory_configurations  # noqa: E402
from compliantctl.legs.engine import load_engine  # noqa: E402
from compliantctl.walking.two_stage import generate_pattern  # noqa: E402

from test_walking_stage2 import LEGS, WALK  # noqa: E402


@pytest.fixture(scope="module")
def walk():
    return generate_pattern(WALK, LEGS)


@pytest.fixture(scope="module")
def engine():
    return load_engine(LEGS.urdf, LEGS.joint_names, dict(LEGS.locked_joints), LEGS.lock_unlisted)


def test_configurations_read_back_place_the_soles_and_the_com(tmp_path, walk, engine):
    path = write_trajectory(walk, tmp_path / "walk.npz")
    read = read_trajectory_configurations(path)
    assert read.names[:7] == ("base_x", "base_y", "base_z", "base_qx", "base_qy", "base_qz", "base_qw")
    for joint in walk.joint_names:  # each joint's column holds its angle
        np.testing.assert_array_equal(read.configurations[:, read.names.index(joint)],
                                      walk.joint_angles[:, walk.joint_names.index(joint)], err_msg=joint)
    np.testing.assert_array_equal(read.time, walk.time)
    for k in range(0, walk.time.size, 20):
        q = read.configurations[k]
        for frame, feet in (("r_sole", walk.right_foot), ("l_sole", walk.left_foot)):
            rot, pos = engine.frame_placement(q, frame)
            np.testing.assert_allclose(pos, feet[k], rtol=0, atol=1e-9, err_msg=f"{frame} at t = {walk.time[k]}")
            np.testing.assert_allclose(rot, np.eye(3), rtol=0, atol=1e-9, err_msg=f"{frame} flat")
        np.testing.assert_allclose(engine.com(q), walk.com[k], rtol=0, atol=1e-9, err_msg=f"COM at {walk.time[k]}")
    # the joint reference of verify still reads the same file
    assert read_joint_trajectory(path).joint_names == walk.joint_names


def test_csv_has_the_configuration_columns(tmp_path, walk):
    lines = write_trajectory(walk, tmp_path / "walk.csv").read_text().splitlines()
    header = lines[0].split(",")
    columns = [header.index(f"q_{name}") for name in walk.configuration_names]
    row = np.array([float(v) for v in np.array(lines[5].split(","))[columns]])
    np.testing.assert_array_equal(row, walk.configurations[4], err_msg="17 significant digits round-trip")


def test_a_file_without_configurations_is_refused_naming_the_array(tmp_path, walk):
    old = tmp_path / "old.npz"
    np.savez(old, schema=np.array("compliantctl-pattern-trajectory/1"), time=walk.time,
             joint_names=np.array(walk.joint_names))
    with pytest.raises(ScenarioError, match=r"old\.npz.*configurations"):
        read_trajectory_configurations(old)
    bad = tmp_path / "bad.npz"
    np.savez(bad, schema=np.array("compliantctl-pattern-trajectory/1"), time=walk.time,
             configurations=walk.configurations[:, :5], configuration_names=np.array(walk.configuration_names))
    with pytest.raises(ScenarioError, match=r"bad\.npz: configurations must be float of shape"):
        read_trajectory_configurations(bad)
