"""The sole polygon, the admissibility of a contact wrench and a welded run's wrench (compliantctl.contact, issue 13).

Independent sources: the shoelace area and centroid of a triangle and a rectangle by hand;
scipy's convex hull (Qhull) for random convex polygons and for which points lie inside; the
contact conditions worked out by hand for wrenches that break each one by a known amount.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.spatial import ConvexHull

from compliantctl.contact import (CompliantContact, ContactWrench, FallCriterion, RigidContact, SolePolygon,
                                  admissibility, support_mode, welded_contact_events)
from compliantctl.contact.wrench import CENTRE_OF_PRESSURE, FRICTION_CONE, NORMAL_FORCE
from compliantctl.errors import ContactError, FrictionCoefficientError, ParameterError, SolePolygonError


# ---------------------------------------------------------------------- the sole
def test_rectangle_area_centroid_and_orientation():
    sole = SolePolygon.rectangle(0.14, 0.07, center_offset=0.02, name="r_sole")
    assert sole.area == pytest.approx(0.14 * 0.07, rel=1e-12), "area of a 0.14 x 0.07 m rectangle"
    np.testing.assert_allclose(sole.centroid, [0.02, 0.0], atol=1e-15, err_msg="centroid: the offset centre")
    x, y = sole.vertices[:, 0], sole.vertices[:, 1]
    assert 0.5 * np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y) > 0, "vertices stored counter-clockwise"


def test_clockwise_input_is_stored_counter_clockwise_and_keeps_its_first_vertex():
    clockwise = [(0.0, 0.0), (0.0, 1.0), (1.0, 0.0)]
    sole = SolePolygon(clockwise)
    np.testing.assert_array_equal(sole.vertices, [(0.0, 0.0), (1.0, 0.0), (0.0, 1.0)],
                                  err_msg="reversed to counter-clockwise from the first vertex")
    assert sole.area == pytest.approx(0.5), "triangle area 1/2"
    np.testing.assert_allclose(sole.centroid, [1 / 3, 1 / 3], rtol=1e-12, err_msg="triangle centroid: vertex mean")


@pytest.mark.parametrize("vertices, words", [
    ([(0, 0), (2, 0), (1, 0.2), (2, 2), (0, 2)], "not convex"),      # a notch: reflex corner at (1, 0.2)
    ([(0, 0), (1, 0), (2, 0)], "zero area"),                         # collinear
    ([(0, 0), (1, 0), (1, 0), (0, 1)], "repeats"),                   # repeated vertex
    ([(0, 0), (1, 1)], "at least three"),
    ([(0, 0), (1, 0), (float("nan"), 1)], "finite"),
], ids=["non-convex", "collinear", "repeated", "two-vertices", "nan"])
def test_bad_sole_polygons_are_named_errors(vertices, words):
    with pytest.raises(SolePolygonError, match=words) as info:
        SolePolygon(vertices, name="l_sole")
    assert "l_sole" in str(info.value), "the message names the sole"
    assert isinstance(info.value, ContactError) and isinstance(info.value, ValueError), "a ContactError, a ValueError"


def test_a_self_intersecting_star_is_refused():
    angles = np.arange(5) * 4 * np.pi / 5  # the pentagram: every turn to the left, but winding twice
    with pytest.raises(SolePolygonError, match="crosses itself"):
        SolePolygon(np.column_stack([np.cos(angles), np.sin(angles)]))


def test_zero_size_rectangle_is_refused():
    with pytest.raises(SolePolygonError, match="width"):
        SolePolygon.rectangle(0.1, 0.0)


@pytest.mark.parametrize("make", [lambda: RigidContact(mu=-0.1), lambda: CompliantContact(
    mu=-0.1, stiffness=1e4, damping=10.0, slip_velocity=1e-3), lambda: admissibility(
    ContactWrench(force=(0, 0, 1), moment=(0, 0, 0)), SolePolygon.rectangle(0.1, 0.1), -0.1)],
    ids=["rigid", "compliant", "admissibility"])
def test_negative_friction_coefficient_is_a_named_error(make):
    with pytest.raises(FrictionCoefficientError, match=">= 0"):
        make()


@settings(max_examples=60, deadline=None)
@given(st.integers(min_value=0, max_value=2 ** 31 - 1))
def test_random_convex_polygons_against_qhull(seed):
    rng = np.random.default_rng(seed)
    points = rng.normal(size=(12, 2)) * [0.1, 0.05]
    hull = ConvexHull(points)
    start = int(rng.integers(len(hull.vertices)))
    ordered = np.roll(points[hull.vertices], -start, axis=0)  # Qhull: counter-clockwise in 2-D
    sole = SolePolygon(ordered[::-1] if rng.random() < 0.5 else ordered)
    assert sole.area == pytest.approx(hull.volume, rel=1e-9), "area: Qhull's 'volume' in 2-D"
    for p in rng.normal(size=(20, 2)) * [0.12, 0.06]:
        qhull_margin = -np.max(hull.equations[:, :2] @ p + hull.equations[:, 2])  # unit outward normals
        assert np.min(sole.edge_distances(p)) == pytest.approx(qhull_margin, abs=1e-12), \
            "signed distance inside the sole against Qhull's facet equations"


# ---------------------------------------------------------------------- admissibility
SOLE = SolePolygon.rectangle(0.2, 0.1, name="foot")  # x in [-0.1, 0.1], y in [-0.05, 0.05]


def test_a_wrench_inside_all_three_conditions_is_admissible_with_its_margins():
    # f = (1, 2, 20) N, CoP (0.03, -0.01) m: m_x = y f_z = -0.2, m_y = -x f_z = -0.6
    result = admissibility(ContactWrench(force=(1.0, 2.0, 20.0), moment=(-0.2, -0.6, 0.0)), SOLE, 0.5)
    assert result.admissible, result.violations
    np.testing.assert_allclose(result.centre_of_pressure, (0.03, -0.01), rtol=1e-12, err_msg="CoP = (-m_y, m_x)/f_z")
    assert result.cop_margin == pytest.approx(0.04), "nearest edge: y = -0.05, 0.04 m away"
    assert result.friction_margin == pytest.approx(0.5 * 20 - np.hypot(1, 2)), "mu f_z - |f_t|"


@pytest.mark.parametrize("wrench, condition, amount", [
    (ContactWrench(force=(0.0, 0.0, -3.0), moment=(0.0, 0.0, 0.0)), NORMAL_FORCE, 3.0),
    (ContactWrench(force=(0.0, 0.0, 10.0), moment=(0.0, -1.3, 0.0)), CENTRE_OF_PRESSURE, 0.03),   # CoP x = 0.13
    (ContactWrench(force=(0.0, 0.0, 10.0), moment=(0.7, 0.0, 0.0)), CENTRE_OF_PRESSURE, 0.02),    # CoP y = 0.07
    (ContactWrench(force=(3.0, 4.0, 8.0), moment=(0.0, 0.0, 0.0)), FRICTION_CONE, 5.0 - 0.5 * 8.0),
], ids=["pulling", "cop-front", "cop-left", "friction"])
def test_each_broken_condition_is_named_with_its_amount(wrench, condition, amount):
    result = admissibility(wrench, SOLE, 0.5)
    assert not result.admissible
    assert [v.condition for v in result.violations] == [condition], result.violations
    assert result.violations[0].amount == pytest.approx(amount, rel=1e-12), "how far beyond the limit"


def test_the_violated_edge_is_the_one_the_foot_would_rotate_about():
    result = admissibility(ContactWrench(force=(0.0, 0.0, 10.0), moment=(0.0, -1.3, 0.0)), SOLE, 0.5)
    front = SOLE.vertices[result.nearest_edge: result.nearest_edge + 2]
    np.testing.assert_allclose(front[:, 0], [0.1, 0.1], err_msg="the front edge x = +0.1 m")
    assert "edge" in result.violations[0].detail and "foot" in result.violations[0].detail


def test_support_modes_of_a_rectangle():
    assert support_mode(SOLE, np.array([True] * 4)).kind == "flat"
    assert support_mode(SOLE, np.array([False] * 4)).kind == "lifted"
    edge = support_mode(SOLE, np.array([False, True, True, False]))
    assert (edge.kind, edge.edge) == ("edge", 1), "vertices 1, 2: the front edge (edge 1)"
    assert support_mode(SOLE, np.array([True, False, True, False])).kind == "line", "a diagonal"
    assert support_mode(SOLE, np.array([False, False, True, False])).kind == "vertex"


def test_fall_criterion():
    fall = FallCriterion(max_tilt=0.5, min_height=0.3)
    assert fall.check(1.0, "pelvis", 0.1, 0.5) is None
    report = fall.check(1.0, "r_foot", 0.6, 0.5)
    assert (report.quantity, report.body, report.time) == ("tilt", "r_foot", 1.0)
    assert fall.check(2.0, "pelvis", 0.1, 0.2).quantity == "height"
    with pytest.raises(ParameterError):
        FallCriterion(max_tilt=-1.0)


@settings(max_examples=60, deadline=None)
@given(st.integers(min_value=0, max_value=2 ** 31 - 1))
def test_forces_inside_each_vertex_cone_sum_to_an_admissible_wrench(seed):
    # the contact conditions are those of a sum of vertex forces inside their cones: convexity
    rng = np.random.default_rng(seed)
    mu = float(rng.uniform(0.1, 1.0))
    fz = rng.uniform(0.0, 10.0, size=SOLE.edge_count)
    angle = rng.uniform(0, 2 * np.pi, size=SOLE.edge_count)
    ft = mu * fz * rng.uniform(0.0, 1.0, size=SOLE.edge_count)
    forces = np.column_stack([ft * np.cos(angle), ft * np.sin(angle), fz])
    points = np.column_stack([SOLE.vertices, np.zeros(SOLE.edge_count)])
    wrench = ContactWrench(force=tuple(forces.sum(axis=0)), moment=tuple(np.cross(points, forces).sum(axis=0)))
    result = admissibility(wrench, SOLE, mu)
    assert result.admissible, result.violations
    assert result.cop_margin >= -1e-12 and result.friction_margin >= -1e-9


# ---------------------------------------------------------------------- a welded run's wrench
def test_welded_wrench_events_are_located_between_samples():
    sole = SolePolygon.rectangle(0.14, 0.07, center_offset=0.02, name="r_sole")  # front edge x = 0.09
    t = np.linspace(0.0, 2.0, 201)
    fz = np.full_like(t, 10.0)
    cop_x = 0.1 * t                                   # reaches the front edge at t = 0.9 s
    force = np.column_stack([3.0 * t, np.zeros_like(t), fz])   # |f_t| = mu f_z = 5 N at t = 5/3 s
    moment = np.column_stack([np.zeros_like(t), -cop_x * fz, np.zeros_like(t)])
    rotation, slip = welded_contact_events(t, force, moment, sole, 0.5)
    assert (rotation.kind, rotation.body) == ("rotation", "r_sole") and "edge 1" in rotation.detail
    assert rotation.time == pytest.approx(0.9, abs=1e-12), "CoP margin 0.09 - 0.1 t crosses zero at 0.9 s"
    assert slip.kind == "slip" and slip.time == pytest.approx(5.0 / 3.0, abs=1e-12), "5 - 3 t crosses zero at 5/3 s"
    assert slip.violations[0].condition == FRICTION_CONE


def test_welded_wrench_lift_off():
    sole = SolePolygon.rectangle(0.14, 0.07, name="l_sole")
    t = np.linspace(0.0, 1.0, 11)
    force = np.column_stack([np.zeros_like(t), np.zeros_like(t), 10.0 - 8.0 * t])  # zero at 1.25 s: no event
    assert welded_contact_events(t, force, np.zeros((11, 3)), sole, 0.5) == ()
    force[:, 2] = 10.0 - 16.0 * t  # zero at 0.625 s
    (lift,) = welded_contact_events(t, force, np.zeros((11, 3)), sole, 0.5)
    assert lift.kind == "lift_off" and lift.time == pytest.approx(0.625, abs=1e-12)
    assert lift.violations[0].condition == NORMAL_FORCE


def test_welded_wrench_event_is_not_located_before_the_sample_it_follows():
    """A sole pulling the ground (f_z < 0: the friction condition is not the broken one, yet its
    margin μ max(f_z, 0) − |f_t| is negative) then pushing with too much tangential force: the
    slip starts at the second sample, not extrapolated back through two negative margins (the
    hybrid walk's landing sole, whose first samples pull)."""
    sole = SolePolygon.rectangle(0.14, 0.07, name="l_sole")
    t = np.array([0.0, 0.1, 0.2])
    force = np.array([[0.28, 0.0, -0.3], [0.54, 0.0, 0.27], [0.54, 0.0, 0.27]])
    events = welded_contact_events(t, force, np.zeros((3, 3)), sole, 0.8)
    slip = next(e for e in events if e.kind == "slip")
    assert slip.time == pytest.approx(0.1, abs=1e-12), f"slip located at {slip.time} s, before the sample it broke at"


@pytest.mark.parametrize("make, words", [
    (lambda: RigidContact(mu=0.5, iterations=2.5), "whole number"),
    (lambda: RigidContact(mu=0.5, gap_tolerance=0.0), "gap_tolerance"),
    (lambda: CompliantContact(mu=0.5, stiffness=0.0, damping=1.0, slip_velocity=1e-3), "stiffness"),
    (lambda: CompliantContact(mu=0.5, stiffness=1e4, damping=-1.0, slip_velocity=1e-3), "damping"),
], ids=["iterations", "gap", "stiffness", "damping"])
def test_bad_law_settings_are_parameter_errors(make, words):
    with pytest.raises(ParameterError, match=words):
        make()
