"""The closed chain's twist stiffness at the closing sole (compliantctl.legs.closure_stiffness).

Independent sources: statics by hand (one joint per wrench component); the least elastic energy
of the joints that moves the sole by a turn alone, found by a general minimiser (SLSQP) instead
of the compliance's inverse; and on the cCub legs the closing sole's placement differenced
through Pinocchio's forward kinematics instead of the closure Jacobian, and the walk's sole plan
(the floating base's elimination) for the same chain.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.optimize import minimize

from compliantctl.errors import ParameterError
from compliantctl.legs.closure_stiffness import (joint_stiffness_matrix, rotation_screw, sole_compliance,
                                                sole_motion_stiffness, sole_shear_stiffness, sole_twist_stiffness)

ROOT = Path(__file__).resolve().parents[1]


def test_one_joint_per_component_is_its_stiffness_over_its_lever_squared():
    levers = np.array([1.0, 0.8, 1.2, 0.5, 0.4, 0.05])
    k = np.array([8400.0, 8400.0, 5000.0, 8400.0, 3000.0, 8400.0])
    c = sole_compliance(np.diag(levers), k)
    np.testing.assert_allclose(np.diag(c), levers ** 2 / k, rtol=1e-14)
    assert sole_twist_stiffness(np.diag(levers), k) == pytest.approx(8400.0 / 0.05 ** 2, rel=1e-12)


def test_the_twist_stiffness_is_the_least_energy_that_turns_the_sole_alone():
    """K_yaw φ²/2 = min ½ δθᵀ K_j δθ over the joint deflections that move the sole by (0, 0, 0, 0, 0, φ)."""
    rng = np.random.default_rng(11)
    for trial in range(5):
        t = rng.normal(0.0, 0.5, (10, 6))
        t[:, 5] *= 0.1                               # a weak yaw direction, as the legs have
        a = rng.normal(0.0, 1.0, (10, 10))
        k_j = 8400.0 * (np.eye(10) + 0.1 * a @ a.T / 10)
        phi, unit = 1.0, 8400.0                       # linear: a unit turn, the energy in units of 8400 N m
        target = np.array([0, 0, 0, 0, 0, phi])
        res = minimize(lambda d: 0.5 * d @ k_j @ d / unit, np.linalg.lstsq(t.T, target, rcond=None)[0],
                       jac=lambda d: k_j @ d / unit, method="SLSQP",
                       constraints=[{"type": "eq", "fun": lambda d: t.T @ d - target, "jac": lambda d: t.T}],
                       options={"ftol": 1e-14, "maxiter": 500})
        assert res.success, res.message
        k_yaw = sole_twist_stiffness(t, k_j)
        assert 2 * res.fun * unit / phi ** 2 == pytest.approx(k_yaw, rel=1e-6), trial
        # holding the other five components stiffens: at least 1 / C_zz (the yaw moment alone)
        assert k_yaw >= 1.0 / sole_compliance(t, k_j)[5, 5] * (1 - 1e-12)


def _least_energy(t, k_j, motion):
    """min ½ δθᵀ K_j δθ over the joint deflections that move the sole by ``motion`` (SLSQP) [units of 8400 N m]."""
    unit = 8400.0
    res = minimize(lambda d: 0.5 * d @ k_j @ d / unit, np.linalg.lstsq(t.T, motion, rcond=None)[0],
                   jac=lambda d: k_j @ d / unit, method="SLSQP",
                   constraints=[{"type": "eq", "fun": lambda d: t.T @ d - motion, "jac": lambda d: t.T}],
                   options={"ftol": 1e-14, "maxiter": 500})
    assert res.success, res.message
    return res.fun * unit


def test_a_tilt_about_an_edge_and_a_slide_take_the_least_energy_that_moves_the_sole_so():
    """K_s q²/2 for a rotation about a sole's edge line (the screw [p × e; e]) and for slides in the
    plane, from the general minimiser; the shear stiffness is the softest slide over every direction."""
    rng = np.random.default_rng(5)
    for trial in range(4):
        t = rng.normal(0.0, 0.5, (10, 6))
        a = rng.normal(0.0, 1.0, (10, 10))
        k_j = 8400.0 * (np.eye(10) + 0.1 * a @ a.T / 10)
        # the toe edge of a sole 0.3 m to the right and 0.05 m ahead of the closing sole's origin
        edge = rotation_screw([0.14, -0.3, 0.0], [0.0, 1.0, 0.0])
        slides = [np.array([np.cos(a_), np.sin(a_), 0, 0, 0, 0]) for a_ in np.linspace(0, np.pi, 19)]
        k = sole_motion_stiffness(t, k_j, [edge] + slides)
        assert 2 * _least_energy(t, k_j, 1e-3 * edge) / 1e-6 == pytest.approx(k[0], rel=1e-6), trial
        for d, k_d in zip(slides[::6], k[1::6]):
            assert 2 * _least_energy(t, k_j, 1e-3 * d) / 1e-6 == pytest.approx(k_d, rel=1e-6), trial
        fine = sole_motion_stiffness(t, k_j, [[np.cos(a_), np.sin(a_), 0, 0, 0, 0]
                                              for a_ in np.linspace(0, np.pi, 3601)])
        shear = sole_shear_stiffness(t, k_j)
        assert shear <= np.min(fine) * (1 + 1e-12)                  # the softest direction, and no softer
        assert shear == pytest.approx(np.min(fine), rel=1e-5)


def test_a_rotation_screw_leaves_its_axis_where_it_is():
    p, e = np.array([0.09, -0.035, 0.0]), np.array([0.0, 1.0, 0.0])
    s = rotation_screw(p, 2.5 * e)
    v, w = s[:3], s[3:]
    for point in (p, p + 0.07 * e):
        np.testing.assert_allclose(v + np.cross(w, point), 0.0, atol=1e-15)   # a point of the axis stays
    assert np.linalg.norm(w) == pytest.approx(1.0)
    with pytest.raises(ParameterError, match="axis not zero"):
        rotation_screw(p, np.zeros(3))


def test_a_torque_map_without_a_yaw_column_is_rigid_and_bad_input_is_named():
    t = np.diag([1.0, 1.0, 1.0, 1.0, 1.0, 0.0])
    assert sole_twist_stiffness(t, np.full(6, 8400.0)) == np.inf
    assert sole_twist_stiffness(np.ones((4, 6)), np.full(4, 8400.0)) == np.inf, "four joints cannot hold six"
    with pytest.raises(ParameterError, match="torque map"):
        sole_compliance(np.ones((6, 5)), np.ones(6))
    with pytest.raises(ParameterError, match="expected finite > 0"):
        sole_compliance(np.eye(6), np.array([1, 1, 1, 1, 1, -1.0]))
    with pytest.raises(ParameterError, match="positive definite"):
        sole_compliance(np.eye(6), -np.eye(6))


pytest.importorskip("pinocchio")


@pytest.fixture(scope="module")
def double_legs():
    from compliantctl.io.plant_file import load_plant
    return load_plant(ROOT / "plants" / "ccub-legs-double.toml")


def _log_rotation(rot):
    angle = np.arccos(np.clip((np.trace(rot) - 1) / 2, -1.0, 1.0))
    axis = np.array([rot[2, 1] - rot[1, 2], rot[0, 2] - rot[2, 0], rot[1, 0] - rot[0, 1]])
    return axis * (0.5 if angle < 1e-12 else angle / (2 * np.sin(angle)))


def test_the_legs_twist_stiffness_from_the_closure_jacobian_and_from_the_kinematics_differenced(double_legs):
    """The closing sole's twist per joint angle by central differences of its placement (Pinocchio's
    forward kinematics of the welded chain, in its own axes) against J_2; K_yaw from each."""
    from compliantctl.legs.support import closure_jacobian, stance_basis, welded_configuration
    p, op = double_legs.params, double_legs.operating_point
    eng = p.engine()
    theta = np.asarray(op.joint_angles)
    stance, closing = p.support.stance_frame, p.support.closing_frame
    q = welded_configuration(eng, theta, stance)
    j2 = closure_jacobian(eng, q, p.support, stance_basis(eng, q, stance))
    rot0, pos0 = eng.frame_placement(q, closing)
    eps = 1e-6
    fd = np.zeros((6, theta.size))
    for i in range(theta.size):
        ends = []
        for sign in (1.0, -1.0):
            th = theta.copy()
            th[i] += sign * eps
            rot, pos = eng.frame_placement(welded_configuration(eng, th, stance), closing)
            ends.append(np.concatenate([rot0.T @ (pos - pos0), _log_rotation(rot0.T @ rot)]))
        fd[:, i] = (ends[0] - ends[1]) / (2 * eps)
    np.testing.assert_allclose(fd, j2, rtol=0, atol=1e-7)
    k_j = joint_stiffness_matrix(p.actuators, p.joint_names, np.asarray(op.motor_torques))
    k_yaw = sole_twist_stiffness(-j2.T, k_j)
    assert sole_twist_stiffness(-fd.T, k_j) == pytest.approx(k_yaw, rel=1e-5)
    # the stiff chain: a harmonic drive's 8400 N m/rad over the weak direction's lever of a few centimetres squared
    assert 1e5 < k_yaw < 1e8


def test_the_walk_plans_torque_map_gives_the_legs_rooms_twist_stiffness():
    """The sole plan's T (the floating base eliminated with the right sole welded, hybrid room) at two
    double-support samples of the cCub walk against −J_2ᵀ of the legs room (the stance basis)."""
    from compliantctl.hybrid.support_split import split_with_sole_plan
    from compliantctl.io.pattern_file import read_pattern
    from compliantctl.io.plant_file import load_plant
    from compliantctl.legs.support import Support, closure_jacobian, stance_basis, welded_configuration
    from compliantctl.walking.patterns import FootGeometry
    from compliantctl.walking.two_stage import generate_pattern
    params = load_plant(ROOT / "plants" / "ccub-legs.toml").params
    pattern = generate_pattern(read_pattern(ROOT / "designs" / "ccub-walk.toml"), params)
    _, plan = split_with_sole_plan(pattern, params, FootGeometry(), mu=0.8, admissible=False)
    eng = params.engine()
    names = tuple(params.joint_names)
    cols = [tuple(pattern.joint_names).index(j) for j in names]
    k_j = joint_stiffness_matrix(params.actuators, names, np.zeros(len(names)))
    right, left = params.support.right_sole, params.support.left_sole
    support = Support(mode="double", right_sole=right, left_sole=left)
    phase = np.asarray(pattern.phase).astype(str)
    samples = [0, int(np.flatnonzero(phase == "double")[-1])]     # standing at the start, the last double support
    for k in samples:
        q = welded_configuration(eng, np.asarray(pattern.joint_angles)[k, cols], right)
        j2 = closure_jacobian(eng, q, support, stance_basis(eng, q, right))
        np.testing.assert_allclose(plan.torque_map[k], -j2.T, rtol=0, atol=1e-9)
        assert sole_twist_stiffness(plan.torque_map[k], k_j) == pytest.approx(sole_twist_stiffness(-j2.T, k_j),
                                                                              rel=1e-7)


def test_the_walks_sole_screws_turn_each_sole_about_its_own_lines():
    """verify.walk_sole_relief's screws (all samples at once) are rotation_screw's about the right lines:
    the turn about the vertical through each sole's origin and the rotation about each edge, whose two
    corners (placed by the soles' offset) stay where they are."""
    from compliantctl.contact import SolePolygon
    from compliantctl.verify.walk_sole_relief import _sole_screws
    sole = SolePolygon.rectangle(0.14, 0.07, center_offset=0.02)
    offsets = np.array([[0.01, -0.13, 0.0], [0.10, 0.20, 0.003]])
    screws = _sole_screws(sole, offsets)
    corners = np.column_stack([sole.vertices, np.zeros(4)])
    for origin, rows in zip(offsets, screws):
        np.testing.assert_allclose(rows[0], rotation_screw(origin, [0.0, 0.0, 1.0]), atol=1e-15)
        for i, s in enumerate(rows[1:]):
            v, w = s[:3], s[3:]
            for corner in (corners[i], corners[(i + 1) % 4]):
                np.testing.assert_allclose(v + np.cross(w, origin + corner), 0.0, atol=1e-15)
            np.testing.assert_allclose(w, (corners[(i + 1) % 4] - corners[i]) / np.linalg.norm(
                corners[(i + 1) % 4] - corners[i]), atol=1e-15)
