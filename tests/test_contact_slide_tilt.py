"""The quasi-static slide and tilt of a welded sole (contact.slide_tilt).

Independent sources: the play operator's closed forms (a ramp past the limit, a push turning
round the friction disk), the lever rule of a tilt (φ = M / K, the rim rising φ ℓ), and a second
engine — the contact room's rigid time stepping (complementarity and Coulomb friction at the
sole's corners, :class:`RigidContact`) of a box on the ground dragged through a spring and tipped
through a torsional spring, whose own slide and tilt the estimates must match.
"""

import math

import numpy as np
import pytest

from compliantctl.contact import RigidBody, RigidContact, SolePolygon
from compliantctl.contact.slide_tilt import edge_tilt, slide_of_wrenches, sole_levers, sole_slide, tilt_of_wrenches
from compliantctl.errors import ParameterError

LENGTH, WIDTH, HEIGHT, MASS = 0.14, 0.07, 0.02, 8.0


def test_a_ramp_past_the_limit_slides_the_sole_by_the_excess_over_the_stiffness_in_its_direction():
    t = np.arange(5.0)
    direction = np.array([0.6, 0.8])
    push = np.outer([0.0, 8.0, 14.0, 11.0, 0.0], direction)
    s = sole_slide(t, push, np.full(5, 10.0), 2e4)
    assert s.displacement[2] == pytest.approx(direction * 4.0 / 2e4)          # (14 − 10) / K along the push
    assert np.allclose(s.displacement[3:], s.displacement[2])                  # sticks on the way back
    assert s.path == pytest.approx(4.0 / 2e4) and s.max_displacement == pytest.approx(4.0 / 2e4)
    assert np.hypot(*s.relieved_force[2]) == pytest.approx(10.0)


def test_a_push_turning_round_the_disk_slides_along_the_circle_of_the_excess():
    """A push of constant size A > r turning slowly round: the steady slide keeps the relieved force on
    the disk's edge and trails the push, δ on a circle of radius √(A² − r²) / K (the relieved force
    f − K δ has size r and is perpendicular to Kδ in the steady state), and the path per turn is that
    circle's circumference."""
    a, r, k = 15.0, 10.0, 1e4
    angle = np.linspace(0.0, 4 * np.pi, 40001)
    push = a * np.column_stack([np.cos(angle), np.sin(angle)])
    s = sole_slide(angle, push, np.full(angle.size, r), k)
    late = angle > 2 * np.pi
    radius = np.hypot(*s.displacement[late].T)
    assert np.allclose(radius, math.sqrt(a * a - r * r) / k, rtol=2e-3)
    assert np.allclose(np.hypot(*s.relieved_force[late].T), r, rtol=1e-9)
    per_turn = s.path - sole_slide(angle[~late], push[~late], np.full((~late).sum(), r), k).path
    assert per_turn == pytest.approx(2 * np.pi * math.sqrt(a * a - r * r) / k, rel=2e-3)


def test_off_the_ground_the_slide_starts_again_and_a_rigid_chain_slides_nothing():
    t = np.arange(4.0)
    push = np.array([[12.0, 0.0], [12.0, 0.0], [12.0, 0.0], [12.0, 0.0]])
    s = sole_slide(t, push, np.array([10.0, np.nan, 10.0, 10.0]), 1e3)
    assert s.displacement[:, 0] == pytest.approx([2e-3, 0.0, 2e-3, 2e-3])
    rigid = sole_slide(t, push, np.full(4, 10.0), np.inf)
    assert rigid.path == 0.0 and np.allclose(np.hypot(*rigid.relieved_force.T), 10.0)


def test_a_tilt_is_the_excess_moment_over_the_stiffness_and_lifts_the_far_rim_by_its_lever():
    sole = SolePolygon.rectangle(LENGTH, WIDTH, center_offset=0.02)
    assert sole_levers(sole) == pytest.approx([WIDTH, LENGTH, WIDTH, LENGTH])   # edges: right, front, left, rear
    fz = 50.0
    beyond = 0.004                              # the centre of pressure 4 mm ahead of the toe (edge 1)
    x = 0.02 + LENGTH / 2 + beyond
    force = np.array([[0.0, 0.0, fz], [0.0, 0.0, fz], [0.0, 0.0, -1.0]])
    moment = np.array([[0.0, -fz * x, 0.0], [0.0, -fz * 0.02, 0.0], [0.0, 0.0, 0.0]])
    k = np.full((3, 4), 3e3)
    tilt = tilt_of_wrenches(np.arange(3.0), force, moment, sole, k)
    assert tilt.edge.tolist() == [1, -1, -1]
    assert tilt.angle[0] == pytest.approx(fz * beyond / 3e3)
    assert tilt.lift[0] == pytest.approx(fz * beyond / 3e3 * LENGTH) and tilt.max_lift == tilt.lift[0]
    assert tilt.angle[1] == 0.0 and tilt.angle[2] == 0.0       # flat inside; off the ground (pulling) nothing


def test_bad_series_are_named():
    t = np.arange(3.0)
    with pytest.raises(ParameterError, match="stiffness"):
        sole_slide(t, np.zeros((3, 2)), np.ones(3), -1.0)
    with pytest.raises(ParameterError, match="friction limit"):
        sole_slide(t, np.zeros((3, 2)), -np.ones(3), 1.0)
    with pytest.raises(ParameterError, match=r"\(N, 2\)"):
        sole_slide(t, np.zeros((3, 3)), np.ones(3), 1.0)
    with pytest.raises(ParameterError, match="decrease"):
        sole_slide(t[::-1], np.zeros((3, 2)), np.ones(3), 1.0)
    with pytest.raises(ParameterError, match="levers"):
        edge_tilt(t, np.zeros((3, 2)), np.ones((3, 2)), [-1.0, 1.0])
    with pytest.raises(ParameterError, match="negative excess"):
        edge_tilt(t, -np.ones((3, 2)), np.ones((3, 2)), [1.0, 1.0])
    with pytest.raises(ParameterError, match="friction coefficient"):
        slide_of_wrenches(t, np.zeros((3, 3)), -0.1, 1.0)


def _box_run(force_of, torque_of, steps, *, mu=0.8, step=2e-4):
    """A box on the ground under an extra force and torque (functions of its pose and rates):
    the rigid time stepping's own positions and rotations."""
    body = RigidBody.box("sole", MASS, LENGTH, WIDTH, HEIGHT)
    law = RigidContact(mu=mu)
    pos, rot = np.array([0.0, 0.0, HEIGHT / 2]), np.eye(3)
    vel, omega = np.zeros(3), np.zeros(3)
    weight = np.array([0.0, 0.0, -9.81 * MASS])
    poses, warm = [], None
    for i in range(steps):
        r = law.step(body, pos, rot, vel, omega, weight + force_of(i, pos, vel),
                     torque_of(i, rot, omega), step, warm_start=warm)
        pos, rot, vel, omega, warm = r.position, r.rotation, r.velocity, r.angular_velocity, r.forces
        poses.append((pos.copy(), rot.copy()))
    return poses


def test_the_slide_matches_a_rigid_time_stepped_box_dragged_round_through_a_spring():
    """A spring k = 2e6 N/m from the box's centre to an end driven round a circle out to twice
    friction's stretch μ m g / k and back to its start over 1 s (a damper beside it, ζ = 0.3;
    quasi-static: the spring on the box's mass rings at 80 Hz): the welded box's force k x_end through
    the play operator on the friction disk μ m g against the slide the rigid contact law gives the box."""
    k, mu, step = 2e6, 0.8, 1e-3
    t = np.arange(0.0, 1.0, step)
    end = 2.0 * mu * MASS * 9.81 / k * np.column_stack([np.sin(np.pi * t) ** 2 * np.cos(2 * np.pi * t),
                                                       np.sin(np.pi * t) ** 2 * np.sin(2 * np.pi * t)])
    rate = np.gradient(end, step, axis=0)
    damping = 2 * 0.3 * math.sqrt(k * MASS)

    def drag(i, pos, vel):
        return np.append(k * (end[i] - pos[:2]) + damping * (rate[i] - vel[:2]), 0.0)
    poses = _box_run(drag, lambda i, rot, omega: np.zeros(3), t.size, mu=mu, step=step)
    moved = np.array([p[:2] for p, _ in poses])
    welded = np.column_stack([k * end, np.full(t.size, MASS * 9.81)])
    est = slide_of_wrenches(t, welded, mu, k)
    assert est.max_displacement > 0.4 * np.max(np.hypot(*end.T)), "the spring drags the box past friction"
    # the rigid box slides by the spring's excess over friction, as the estimate, but for its inertia
    # at the stops and the damper's share of the force (measured: 0.55 % of the largest slide, the
    # path 0.2 % short; with ζ = 0.7, 1.3 % and 2.1 %)
    err = np.max(np.hypot(*(moved - est.displacement).T))
    assert err < 0.02 * est.max_displacement, (err, est.max_displacement)
    path = np.sum(np.hypot(*np.diff(moved, axis=0).T))
    assert path == pytest.approx(est.path, rel=0.02)


def test_the_tilt_matches_a_rigid_time_stepped_box_tipped_through_a_torsional_spring():
    """A torsional spring k = 400 N m/rad about y, its end driven to 1.5× the moment the box's weight
    holds about its front edge and back (ζ = 0.7): the welded box's centre of pressure beyond the
    front edge through the lever rule against the box the rigid contact law tips (its pitch and the
    rise of its rear edge)."""
    k, step = 400.0, 2e-4
    t = np.arange(0.0, 1.0, step)
    hold = MASS * 9.81 * LENGTH / 2           # the weight's moment about the front edge
    target = 1.5 * hold / k * np.sin(np.pi * t) ** 2
    rate = np.gradient(target, step)
    inertia = MASS / 12 * (LENGTH ** 2 + HEIGHT ** 2) + MASS * ((LENGTH / 2) ** 2 + (HEIGHT / 2) ** 2)
    damping = 2 * 0.7 * math.sqrt(k * inertia)

    def pitch(rot):
        return math.atan2(rot[0, 2], rot[2, 2])     # rotation about +y: the front (+x) down

    def spring(i, rot, omega):
        return np.array([0.0, k * (target[i] - pitch(rot)) + damping * (rate[i] - omega[1]), 0.0])
    poses = _box_run(lambda i, pos, vel: np.zeros(3), spring, t.size, step=step)
    pitched = np.array([pitch(r) for _, r in poses])
    rear_rise = np.array([(p + r @ np.array([-LENGTH / 2, 0.0, -HEIGHT / 2]))[2] for p, r in poses])
    # the welded box: the spring's moment k target about y on the ground's reaction, the weight at the centre
    force = np.tile([0.0, 0.0, MASS * 9.81], (t.size, 1))
    moment = np.column_stack([np.zeros(t.size), -k * target, np.zeros(t.size)])
    est = tilt_of_wrenches(t, force, moment, SolePolygon.rectangle(LENGTH, WIDTH), np.full((t.size, 4), k))
    assert est.max_angle == pytest.approx(0.5 * hold / k, rel=1e-6)
    # measured: the engine's pitch within 3.0 % of the largest tilt (the weight's lever shortening as the
    # box tips, and its inertia), its rear edge's rise 1.0 % above the estimate's lift
    assert np.max(np.abs(pitched - est.angle)) < 0.05 * est.max_angle, np.max(np.abs(pitched - est.angle))
    assert np.max(rear_rise) == pytest.approx(est.max_lift, rel=0.05)
