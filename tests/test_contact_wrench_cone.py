"""The sole's contact wrench cone: the yaw moment friction over a flat sole can hold.

Independent sources: the closed form of Caron, Pham and Nakamura (ICRA 2015) for a rectangle with
axis-aligned friction pyramids at its corners; a linear program over the vertices' pyramid
generators (scipy's HiGHS) for a pentagon; the analytic torsional limit μ f_z √(X² + Y²) of a
rectangle pressed at its centre; wrenches built from point forces inside Coulomb's cone.
"""

import math

import numpy as np
import pytest
from scipy.optimize import linprog

from compliantctl.contact import (SolePolygon, admissibility, ContactWrench, contact_wrench_cone,
                                  welded_contact_events)
from compliantctl.contact.wrench import YAW_FRICTION
from compliantctl.errors import FrictionCoefficientError, ParameterError
from compliantctl.hybrid.simulate import _admissible_screen

FOOT = SolePolygon.rectangle(0.14, 0.07, center_offset=0.02, name="r_sole")   # the cCub sole
X, Y, CENTRE = 0.07, 0.035, np.array([0.02, 0.0])
PENTAGON = SolePolygon(np.array([[0.10, 0.0], [0.03, 0.05], [-0.05, 0.03], [-0.05, -0.03], [0.03, -0.05]]),
                       name="pentagon")


def _random_pressed(rng, mu, count, sole_box=((-0.05, 0.09), (-0.035, 0.035))):
    """Forces inside the cone and centres of pressure inside the box [N, N m about the origin]."""
    out = []
    for _ in range(count):
        fz = rng.uniform(1.0, 150.0)
        ft = rng.uniform(0.0, 0.95) * mu * fz
        angle = rng.uniform(0, 2 * math.pi)
        px, py = rng.uniform(*sole_box[0]), rng.uniform(*sole_box[1])
        out.append((np.array([ft * math.cos(angle), ft * math.sin(angle), fz]), np.array([py * fz, -px * fz, 0.0])))
    return out


def test_the_rectangle_with_pyramids_is_carons_closed_form():
    """sides = 4 is the |f_x|, |f_y| <= mu f_z pyramid: the limits equal Caron et al.'s (2015) formula."""
    mu = 0.8
    cone = contact_wrench_cone(FOOT, mu, sides=4)
    rng = np.random.default_rng(3)
    compared = 0
    for force, moment in _random_pressed(rng, mu, 400):
        fx, fy, fz = force
        # the moments about the sole's centre (Caron's frame)
        tx, ty = moment[0] - CENTRE[1] * fz, moment[1] + CENTRE[0] * fz
        tmin = -mu * (X + Y) * fz + abs(Y * fx - mu * tx) + abs(X * fy - mu * ty)
        tmax = mu * (X + Y) * fz - abs(Y * fx + mu * tx) - abs(X * fy + mu * ty)
        shift = CENTRE[0] * fy - CENTRE[1] * fx        # m_z about the origin = about the centre + (c x f)_z
        lo, hi = cone.yaw_limits(force, moment)
        if tmin > tmax:       # the pyramid's projection does not hold this force and centre of pressure
            assert not np.isfinite(lo)
            continue
        compared += 1
        assert lo == pytest.approx(tmin + shift, abs=1e-9 * fz)
        assert hi == pytest.approx(tmax + shift, abs=1e-9 * fz)
    assert compared > 300


def test_the_polygon_limits_equal_a_linear_program_over_the_vertices_generators():
    """Any convex sole: the largest and smallest m_z of the vertices' pyramids by HiGHS."""
    mu, sides = 0.6, 16
    cone = contact_wrench_cone(PENTAGON, mu, sides=sides)
    angle = math.pi / sides + 2 * math.pi * np.arange(sides) / sides
    radius = mu / math.cos(math.pi / sides)
    generators = []
    for x, y in PENTAGON.vertices:
        for a in angle:
            g = np.array([radius * math.cos(a), radius * math.sin(a), 1.0])
            generators.append(np.concatenate([g, np.cross([x, y, 0.0], g)]))
    G = np.array(generators).T
    rng = np.random.default_rng(11)
    for force, moment in _random_pressed(rng, mu, 60, sole_box=((-0.04, 0.07), (-0.025, 0.025))):
        lo, hi = cone.yaw_limits(force, moment)
        for sign, limit in ((+1, hi), (-1, lo)):
            # variables: the generators' weights >= 0 and m_z; maximise sign * m_z
            cost = np.zeros(G.shape[1] + 1)
            cost[-1] = -sign
            a_eq = np.hstack([G, np.zeros((6, 1))])
            a_eq[5, -1] = -1.0
            res = linprog(cost, A_eq=a_eq, b_eq=np.concatenate([force, moment[:2], [0.0]]),
                          bounds=[(0, None)] * G.shape[1] + [(None, None)], method="highs")
            assert res.status == 0
            assert limit == pytest.approx(res.x[-1], abs=1e-7 * force[2])


def test_pure_yaw_of_a_rectangle_pressed_at_its_centre_is_coulombs_limit_within_the_pyramids_width():
    """mu f_z sqrt(X^2 + Y^2): all the friction at the corners, along the circle through them."""
    mu, fz = 0.8, 100.0
    exact = mu * fz * math.hypot(X, Y)
    force, moment = np.array([0.0, 0.0, fz]), np.array([CENTRE[1] * fz, -CENTRE[0] * fz, 0.0])
    for sides in (8, 16, 32):
        lo, hi = contact_wrench_cone(FOOT, mu, sides=sides).yaw_limits(force, moment)
        assert exact <= hi <= exact / math.cos(math.pi / sides) + 1e-9
        assert lo == pytest.approx(-hi)


def test_wrenches_of_point_forces_inside_coulombs_cone_are_never_refused():
    """The outer pyramid: a wrench some real pressure distribution makes is inside the cone."""
    mu = 0.7
    cone = contact_wrench_cone(FOOT, mu)
    rng = np.random.default_rng(5)
    vertices = np.asarray(FOOT.vertices)
    for _ in range(300):
        points = rng.uniform(0, 1, (5, 4))
        points = points / points.sum(axis=1, keepdims=True) @ vertices      # points inside the sole
        force, moment = np.zeros(3), np.zeros(3)
        for x, y in points:
            fz = rng.uniform(0.1, 40.0)
            ft, a = rng.uniform(0, 1) * mu * fz, rng.uniform(0, 2 * math.pi)
            f = np.array([ft * math.cos(a), ft * math.sin(a), fz])
            force += f
            moment += np.cross([x, y, 0.0], f)
        assert cone.contains(force, moment)
        assert admissibility(ContactWrench(force=force, moment=moment), FOOT, mu).admissible


def test_admissibility_fails_a_sole_twisted_past_its_friction_and_says_by_how_much():
    mu, fz = 0.8, 100.0
    exact = mu * fz * math.hypot(X, Y)               # 6.26 N m
    at_centre = (CENTRE[1] * fz, -CENTRE[0] * fz)
    held = admissibility(ContactWrench(force=(0.0, 0.0, fz), moment=(*at_centre, 0.95 * exact)), FOOT, mu)
    assert held.admissible and held.yaw_margin > 0
    twisted = admissibility(ContactWrench(force=(0.0, 0.0, fz), moment=(*at_centre, 1.1 * exact)), FOOT, mu)
    (violation,) = twisted.violations
    assert violation.condition == YAW_FRICTION and violation.unit == "N m"
    assert violation.amount == pytest.approx(1.1 * exact - twisted.yaw_limits[1])
    assert 0 < violation.amount < 0.1 * exact
    assert "spin" in violation.detail and "r_sole" in violation.detail
    # the tangential force takes its share of the friction: the same twist with 0.5 mu f_z sideways fails
    sideways = admissibility(ContactWrench(force=(0.0, 0.5 * mu * fz, fz), moment=(*at_centre, 0.95 * exact)), FOOT, mu)
    assert [v.condition for v in sideways.violations] == [YAW_FRICTION]


def test_a_welded_sole_twisted_past_its_limit_is_a_slip_event_at_the_crossing():
    mu, fz = 0.8, 100.0
    t = np.linspace(0.0, 1.0, 11)
    limit = contact_wrench_cone(FOOT, mu).yaw_limits([0.0, 0.0, fz], [CENTRE[1] * fz, -CENTRE[0] * fz, 0.0])[1]
    yaw = 10.0 * t                                              # crosses the limit at t = limit / 10
    force = np.tile([0.0, 0.0, fz], (t.size, 1))
    moment = np.column_stack([np.full(t.size, CENTRE[1] * fz), np.full(t.size, -CENTRE[0] * fz), yaw])
    (event,) = welded_contact_events(t, force, moment, FOOT, mu, body="r_sole")
    assert event.kind == "spin" and "normal" in event.detail
    assert event.time == pytest.approx(float(limit) / 10.0, abs=1e-9)


def test_the_hybrid_screen_never_clears_a_wrench_the_full_test_refuses():
    """The simulator's fast screen (a sufficient yaw bound) against admissibility, on random wrenches."""
    mu = 0.8
    screen = _admissible_screen(FOOT, mu)
    rng = np.random.default_rng(9)
    force = np.column_stack([rng.normal(0, 20, 4000), rng.normal(0, 20, 4000), rng.uniform(-5, 120, 4000)])
    moment = np.column_stack([rng.normal(0, 2, 4000), rng.normal(-1.5, 3, 4000), rng.normal(0, 4, 4000)])
    cleared = screen(force, moment)
    one = np.array([screen.one(np.concatenate([f, m])) for f, m in zip(force, moment)])
    assert 200 < np.count_nonzero(one) < np.count_nonzero(cleared) < 3800, "the series' cone test clears more"
    assert not np.any(one & ~cleared)
    for k in np.flatnonzero(cleared):
        assert admissibility(ContactWrench(force=force[k], moment=moment[k]), FOOT, mu).admissible


def test_bad_cone_parameters_are_named():
    with pytest.raises(ParameterError, match="sides"):
        contact_wrench_cone(FOOT, 0.5, sides=2)
    with pytest.raises(FrictionCoefficientError):
        contact_wrench_cone(FOOT, -0.1)
    frictionless = contact_wrench_cone(FOOT, 0.0)
    assert frictionless.yaw_limits([0.0, 0.0, 10.0], [0.0, 0.0, 0.0]) == (0.0, 0.0)
    assert not np.isfinite(frictionless.yaw_limits([1.0, 0.0, 10.0], [0.0, 0.0, 0.0])[0])


def test_the_modules_examples_hold():
    import doctest
    import compliantctl.contact.wrench_cone as module
    result = doctest.testmod(module)
    assert result.attempted >= 3 and result.failed == 0
