"""The quasi-static yaw slip of a welded sole (the play operator on its yaw moment).

Independent sources: the play operator's closed forms (a ramp past a limit, a reversal, a
sinusoid's steady cycle 4 (A − L) / K); and a second engine — the contact room's rigid time
stepping (complementarity and Coulomb friction at the sole's corners, :class:`RigidContact`) of a
box on the ground twisted through a torsional spring, whose own turn the estimate must match.
"""

import math

import numpy as np
import pytest

from compliantctl.contact import (RigidBody, RigidContact, SolePolygon, contact_wrench_cone, spin_slip_of_wrenches,
                                  yaw_slip)
from compliantctl.errors import ParameterError


def test_a_ramp_past_the_limit_turns_the_sole_by_the_excess_over_the_stiffness():
    t = np.linspace(0.0, 1.0, 101)
    m = 10.0 * t                                   # up to 10 N m against a limit of 4 N m
    s = yaw_slip(t, m, np.full(t.size, -4.0), np.full(t.size, 4.0), 2e5, rim_radius=0.1)
    assert np.allclose(s.angle, np.maximum(m - 4.0, 0.0) / 2e5, rtol=0, atol=1e-15)
    assert np.allclose(s.relieved_moment, np.minimum(m, 4.0), rtol=0, atol=1e-9)
    assert s.path == pytest.approx(6.0 / 2e5, rel=1e-12) and s.rim_path == pytest.approx(0.1 * 6.0 / 2e5, rel=1e-12)


def test_the_sole_sticks_on_the_way_back_and_slides_back_past_the_other_limit():
    """Up to 8 N m, back to −8 N m with limits ±5: turn 3/K, held while |m − Kφ| ≤ 5, then −3/K; path 9/K."""
    k = 1e5
    m = np.concatenate([np.linspace(0, 8, 81), np.linspace(8, -8, 161)[1:]])
    t = np.arange(m.size) * 1e-3
    s = yaw_slip(t, m, np.full(m.size, -5.0), np.full(m.size, 5.0), k, rim_radius=0.08)
    assert s.angle[80] == pytest.approx(3.0 / k, rel=1e-12)
    held = (m[80:] - k * 3.0 / k >= -5.0 - 1e-12)   # back from the top: stuck until m − 3 reaches −5, i.e. m = −2
    assert np.allclose(s.angle[80:][held], 3.0 / k, rtol=0, atol=1e-15)
    assert s.angle[-1] == pytest.approx(-3.0 / k, rel=1e-12)
    assert s.path == pytest.approx(9.0 / k, rel=1e-12) and s.max_angle == pytest.approx(3.0 / k, rel=1e-12)


def test_a_sinusoid_past_its_limits_slides_four_excesses_a_cycle():
    """m = A sin(2π t) with limits ±L: after the first quarter each cycle slides 4 (A − L) / K."""
    a, lim, k = 9.0, 5.0, 3e5
    t = np.linspace(0.0, 3.0, 3 * 400 + 1)          # the peaks on the samples
    s = yaw_slip(t, a * np.sin(2 * np.pi * t), np.full(t.size, -lim), np.full(t.size, lim), k, rim_radius=0.1)
    steps = np.abs(np.diff(s.angle))
    cycle = np.sum(steps[(t[1:] > 1.0) & (t[1:] <= 2.0)])
    assert cycle == pytest.approx(4 * (a - lim) / k, rel=1e-9)
    # the first quarter (A − L), five half cycles between the peaks 0.25 … 2.75 s at 2 (A − L) each,
    # and nothing on the last way down (m − (A − L) ends at −(A − L), inside the limits)
    assert s.path == pytest.approx(11 * (a - lim) / k, rel=1e-9)
    assert np.nanmax(np.abs(s.relieved_moment)) <= lim + 1e-9


def test_off_the_ground_the_turn_starts_again_and_a_rigid_chain_turns_nothing():
    t = np.arange(6.0)
    m = np.array([0.0, 7.0, 7.0, np.nan, 7.0, 7.0])
    lo, hi = np.full(6, -5.0), np.full(6, 5.0)
    lo[3] = hi[3] = np.nan                        # lifted at the fourth sample
    s = yaw_slip(t, m, lo, hi, 1e5, rim_radius=0.1)
    assert s.angle.tolist() == pytest.approx([0, 2e-5, 2e-5, 0, 2e-5, 2e-5])
    assert s.path == pytest.approx(4e-5)          # two contacts, each relieving 2 N m
    rigid = yaw_slip(t, m, lo, hi, np.inf, rim_radius=0.1)
    assert rigid.path == 0.0 and np.nanmax(rigid.relieved_moment) == 5.0


def test_the_relieved_moment_stays_inside_varying_limits_through_a_varying_stiffness():
    rng = np.random.default_rng(3)
    n = 2000
    t = np.arange(n) * 1e-3
    m = np.cumsum(rng.normal(0.0, 0.5, n))
    width = 3.0 + 2.0 * np.sin(t * 7.0)
    centre = 0.5 * np.sin(t * 3.0)
    k = 1e5 * (1.0 + 0.5 * np.cos(t * 5.0))
    s = yaw_slip(t, m, centre - width, centre + width, k, rim_radius=0.1)
    assert np.all(s.relieved_moment <= centre + width + 1e-9) and np.all(s.relieved_moment >= centre - width - 1e-9)
    assert np.allclose(s.relieved_moment, m - k * s.angle, rtol=0, atol=1e-9)
    # the turn changes only where the relieved moment sits on an edge (it sticks inside)
    moved = np.flatnonzero(np.abs(np.diff(s.angle)) > 0) + 1
    on_edge = np.minimum(np.abs(s.relieved_moment - (centre + width)), np.abs(s.relieved_moment - (centre - width)))
    assert moved.size > 50 and np.all(on_edge[moved] < 1e-9)


def test_bad_series_are_named():
    t = np.arange(3.0)
    ok = dict(rim_radius=0.1)
    with pytest.raises(ParameterError, match="stiffness"):
        yaw_slip(t, t, -np.ones(3), np.ones(3), -1.0, **ok)
    with pytest.raises(ParameterError, match="lower limit"):
        yaw_slip(t, t, np.ones(3), -np.ones(3), 1.0, **ok)
    with pytest.raises(ParameterError, match="same length"):
        yaw_slip(t, t[:2], -np.ones(3), np.ones(3), 1.0, **ok)
    with pytest.raises(ParameterError, match="decrease"):
        yaw_slip(t[::-1], t, -np.ones(3), np.ones(3), 1.0, **ok)
    with pytest.raises(ParameterError, match="rim radius"):
        yaw_slip(t, t, -np.ones(3), np.ones(3), 1.0, rim_radius=-1.0)


def _twisted_box(psi, k, *, mu, mass=8.0, step=2e-4, damping=0.0):
    """A box on the ground turned through a torsional spring k (and a damper beside it) to the angle ψ(t):
    the rigid time stepping's own turn of the box [rad] and the welded box's yaw moment k ψ [N m]."""
    length, width, height = 0.14, 0.07, 0.02
    body = RigidBody.box("sole", mass, length, width, height)
    law = RigidContact(mu=mu)
    pos, rot = np.array([0.0, 0.0, height / 2]), np.eye(3)
    vel, omega = np.zeros(3), np.zeros(3)
    gravity = np.array([0.0, 0.0, -9.81 * mass])
    angle, warm = [], None
    rate = np.gradient(psi, step)
    for target, target_rate in zip(psi, rate):
        yaw = math.atan2(rot[1, 0], rot[0, 0])   # the spring and its damper between the driven end and the box
        torque = np.array([0.0, 0.0, k * (target - yaw) + damping * (target_rate - omega[2])])
        r = law.step(body, pos, rot, vel, omega, gravity, torque, step, warm_start=warm)
        pos, rot, vel, omega, warm = r.position, r.rotation, r.velocity, r.angular_velocity, r.forces
        angle.append(math.atan2(rot[1, 0], rot[0, 0]))
    return body, np.array(angle)


def test_the_estimate_matches_a_rigid_time_stepped_box_twisted_past_its_torsional_friction():
    """The welded box's yaw moment k ψ through the play operator against the box the rigid contact
    law actually turns: a spring of k = 2000 N m/rad driven up to ψ = 6 mrad and back to −6 mrad over
    1.2 s (quasi-static: the spring on the box's yaw inertia rings at 2.8 kHz; a damper beside it, ζ = 0.5).
    The limit is the rigid corners' torsional friction μ m g √(X² + Y²) (the cone's pure twist; the
    16-sided pyramid is up to 2 % wider, so the estimate uses the circle)."""
    k, mu, mass, step = 2000.0, 0.8, 8.0, 2e-4
    t = np.arange(0.0, 1.2, step)
    psi = 6e-3 * np.sin(2 * np.pi * t / 0.8)        # up, down past zero, and up again
    inertia_z = mass / 12.0 * (0.14 ** 2 + 0.07 ** 2)
    body, turned = _twisted_box(psi, k, mu=mu, mass=mass, step=step, damping=2 * 0.5 * math.sqrt(k * inertia_z))
    limit = mu * mass * 9.81 * math.hypot(0.07, 0.035)
    welded = k * psi
    assert np.max(np.abs(welded)) > 1.4 * limit, "the spring twists past the sole's friction"
    est = yaw_slip(t, welded, np.full(t.size, -limit), np.full(t.size, limit), k, rim_radius=math.hypot(0.07, 0.035))
    # the rigid box turns by the spring's excess over the friction limit, as the estimate, but for
    # its inertia at each stop of the sliding (measured: 0.8 % of the largest turn; without the
    # damper the box slides on past each stop, 5 %: the estimate neglects that overshoot)
    assert np.max(np.abs(turned - est.angle)) < 0.02 * np.max(np.abs(est.angle)), np.max(np.abs(turned - est.angle))
    path = np.sum(np.abs(np.diff(turned)))
    assert path == pytest.approx(est.path, rel=0.01)
    # through the cone of its sole (its pressed wrench series): the same within the pyramid's 2 %
    cone = contact_wrench_cone(SolePolygon.rectangle(0.14, 0.07), mu)
    force = np.tile([0.0, 0.0, mass * 9.81], (t.size, 1))
    moment = np.column_stack([np.zeros(t.size), np.zeros(t.size), welded])
    by_cone = spin_slip_of_wrenches(t, force, moment, cone, k)
    assert by_cone.path == pytest.approx(est.path, rel=0.05) and by_cone.path <= est.path


def test_the_wrench_series_form_holds_where_told_and_keeps_the_turn_where_the_limits_do_not_exist():
    cone = contact_wrench_cone(SolePolygon.rectangle(0.14, 0.07), 0.8)
    t = np.arange(5.0)
    force = np.tile([0.0, 0.0, 80.0], (5, 1))
    moment = np.zeros((5, 3))
    moment[:, 2] = [0.0, 9.0, 9.0, 9.0, 9.0]
    moment[2, 0] = 80.0 * 0.05                    # the centre of pressure 5 cm outside: no yaw limits there
    s = spin_slip_of_wrenches(t, force, moment, cone, 1e5)
    assert s.angle[1] > 0 and s.angle[2] == s.angle[1] and s.angle[3] == s.angle[1]
    held = np.array([True, True, True, False, True])
    s2 = spin_slip_of_wrenches(t, force, moment, cone, 1e5, held=held)
    assert s2.angle[3] == 0.0 and s2.angle[4] == pytest.approx(s2.angle[1])
    with pytest.raises(ParameterError, match="force"):
        spin_slip_of_wrenches(t, force[:3], moment, cone, 1e5)
