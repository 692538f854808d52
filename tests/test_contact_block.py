"""A rigid block or foot on flat ground with the contact laws, against closed forms (issue 13).

Independent sources: statics (the centre of pressure of a resting body is its centre of mass's
projection; a push F at height h_p tips a block of half-width w when F h_p > m g w; a foot
slips when the push exceeds μ m g); Newton's law for a sliding block (a = F/m − μ g) and its
exact symplectic-Euler discretisation; the energy of a block rotating about an edge (whether it
tips, how far it rocks) and that pendulum's trajectory (scipy's solve_ivp); the steady state of
the compliant law (sinking m g / (n k), creep v_s F / √((μ N)² − F²)).
"""

from __future__ import annotations

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from compliantctl.contact import (BodyState, CompliantContact, FallCriterion, Push, RigidBody, RigidContact,
                                  SolePolygon, rotation_about, simulate_contact)
from compliantctl.contact.wrench import CENTRE_OF_PRESSURE, FRICTION_CONE, NORMAL_FORCE

G = 9.81
H = 1e-3  # the step of every run here [s]
BLOCK = RigidBody.box("block", 1.0, 0.1, 0.1, 0.3)   # half-width 0.05 m, COM 0.15 m up
FOOT = RigidBody.box("foot", 2.0, 0.2, 0.1, 0.04)    # flat: slides before it tips


def test_resting_centre_of_pressure_is_the_com_projection():
    # a pentagonal sole, the centre of mass 1 cm ahead of and 5 mm right of the sole frame's origin
    sole = SolePolygon([(-0.05, -0.03), (0.08, -0.035), (0.1, 0.0), (0.07, 0.035), (-0.05, 0.03)], name="r_foot")
    foot = RigidBody(name="r_foot", mass=1.2, inertia=np.diag([2e-3, 3e-3, 4e-3]), sole=sole,
                     sole_origin=np.array([-0.01, 0.005, -0.05]))
    run = simulate_contact(foot, RigidContact(mu=0.6), BodyState.resting(foot), step=H, duration=0.2)
    np.testing.assert_allclose(run.centre_of_pressure[-1], [0.01, -0.005], atol=1e-9,
                               err_msg="CoP of the vertex forces = COM projection in the sole frame")
    assert run.total_force[-1, 2] == pytest.approx(1.2 * G, rel=1e-9), "the vertex forces carry the weight"
    assert np.max(np.abs(run.position - run.position[0])) < 1e-12, "the rigid sole neither sinks nor creeps"
    assert run.events == (), run.events


@pytest.mark.parametrize("ratio", [0.95, 1.05])
def test_static_tipping_threshold_of_a_push(ratio):
    hp = 0.25  # push height above the ground [m]
    threshold = BLOCK.mass * G * 0.05 / hp  # F hp = m g w
    force = ratio * threshold
    push = Push(force=[force, 0.0, 0.0], point=[-0.05, 0.0, hp - 0.15])
    run = simulate_contact(BLOCK, RigidContact(mu=0.8), BodyState.resting(BLOCK), step=H, duration=1.0,
                           pushes=(push,), fall=FallCriterion(max_tilt=0.2))
    if ratio < 1:
        assert run.events == (), f"below the threshold the block stays flat: {run.events}"
        assert np.max(run.tilt) < 1e-12, "no rotation"
        np.testing.assert_allclose(run.centre_of_pressure[-1], [force * hp / (BLOCK.mass * G), 0.0], atol=1e-9,
                                   err_msg="CoP = F h_p / (m g) ahead of the centre (moment balance)")
        return
    rotations = run.events_of("rotation")
    assert rotations and rotations[0].time == pytest.approx(H), "it starts rotating in the first step"
    assert "edge 1 (+0.05" in rotations[0].detail, "about the front edge x = +0.05 m"
    (broken,) = rotations[0].violations
    assert broken.condition == CENTRE_OF_PRESSURE
    assert broken.amount == pytest.approx(force * hp / (BLOCK.mass * G) - 0.05, rel=1e-9), \
        "the needed CoP lies F h_p/(m g) - w beyond the edge"
    assert run.fall is not None and run.fall.quantity == "tilt", "a constant push past the threshold topples it"


def test_slip_onset_under_a_ramped_push_is_at_mu_m_g():
    mu, rate = 0.5, 20.0  # N/s
    run = simulate_contact(FOOT, RigidContact(mu=mu), BodyState.resting(FOOT), step=H, duration=0.8,
                           pushes=(Push(force=[0.0, 0.0, 0.0], rate=[rate, 0.0, 0.0]),))
    onset = mu * FOOT.mass * G / rate
    (slip,) = run.events_of("slip")
    assert onset <= slip.time <= onset + 2 * H, f"slip at {slip.time} s, mu m g reached at {onset} s"
    assert slip.violations[0].condition == FRICTION_CONE and slip.violations[0].amount <= rate * 2 * H, \
        "the cause: the friction cone, broken by at most the ramp over a step"
    before = run.time < onset - H
    assert np.max(np.abs(run.position[before, 0])) < 1e-12, "no creep before the onset"
    t = run.time[-1]
    v_exact = rate * (t * t - onset * onset) / (2 * FOOT.mass) - mu * G * (t - onset)
    assert run.velocity[-1, 0] == pytest.approx(v_exact, abs=rate * H / FOOT.mass * 2), \
        "v = integral of (k t / m - mu g) from the onset, to the step's resolution"


def test_sliding_under_a_constant_push_follows_newton_exactly():
    mu = 0.5
    force = 1.5 * mu * FOOT.mass * G
    a = force / FOOT.mass - mu * G
    duration = 0.5
    run = simulate_contact(FOOT, RigidContact(mu=mu), BodyState.resting(FOOT), step=H, duration=duration,
                           pushes=(Push(force=[force, 0.0, 0.0]),))
    n = run.time.size - 1
    assert run.velocity[-1, 0] == pytest.approx(a * duration, rel=1e-9), "v = (F/m - mu g) t"
    # symplectic Euler: v_k = k h a, x_n = h^2 a n (n + 1) / 2 = a t^2/2 + a h t/2
    assert run.position[-1, 0] == pytest.approx(H * H * a * n * (n + 1) / 2, rel=1e-9), "x of the discrete law"
    assert abs(run.position[-1, 0] - 0.5 * a * duration ** 2) <= 0.5 * a * H * duration * (1 + 1e-9), \
        "within the first-order bound a h t / 2 of x = a t^2 / 2"
    assert np.max(np.abs(run.position[:, 2] - 0.02)) < 1e-12 and np.max(run.tilt) < 1e-9, "slides flat"
    (slip,) = run.events_of("slip")
    assert slip.violations[0].amount == pytest.approx(force - mu * FOOT.mass * G, rel=1e-9), "F - mu m g"


def _edge_pendulum():
    r, a0 = np.hypot(0.05, 0.15), np.arctan2(0.05, 0.15)
    inertia = BLOCK.inertia[1, 1] + BLOCK.mass * r * r  # about the edge
    critical = np.sqrt(2 * BLOCK.mass * G * (r - 0.15) / inertia)  # kinetic energy = the COM's climb
    return r, a0, inertia, critical


def rocking_state(omega: float) -> BodyState:
    """The block flat, turning at omega [rad/s] about its front edge (COM velocity omega x (c - edge))."""
    return BodyState(position=[0.0, 0.0, 0.15], rotation=np.eye(3), velocity=[0.15 * omega, 0.0, 0.05 * omega],
                     angular_velocity=[0.0, omega, 0.0])


@pytest.mark.parametrize("fraction", [0.9, 1.1])
def test_block_rotating_about_an_edge_tips_exactly_above_the_energy_threshold(fraction):
    r, a0, inertia, critical = _edge_pendulum()
    omega = fraction * critical
    run = simulate_contact(BLOCK, RigidContact(mu=1.0), rocking_state(omega), step=H, duration=0.8,
                           fall=FallCriterion(max_tilt=np.pi / 4))
    assert (run.initial_mode.kind, run.initial_mode.edge) == ("edge", 1), "it starts on the front edge"
    sol = solve_ivp(lambda t, y: [y[1], -(BLOCK.mass * G * r / inertia) * np.sin(a0 - y[0])], (0, 0.8),
                    [0.0, omega], rtol=1e-10, atol=1e-12, dense_output=True)
    ref = sol.sol(run.time)[0]
    pivoting = ((ref > 0) | (run.time == 0)) & (ref < 1.2)  # until the pendulum lands back or nears the ground
    pivoting &= np.cumprod(pivoting).astype(bool)
    # first-order time stepping: measured 9.7 mrad (0.9) and 29 mrad (1.1: past the top the error
    # grows with the unstable divergence) at h = 1 ms
    tolerance = 0.015 if fraction < 1 else 0.04
    assert np.max(np.abs(run.tilt[pivoting] - ref[pivoting])) < tolerance, "tilt against the edge pendulum"
    if fraction < 1:
        peak = a0 - np.arccos(np.cos(a0) + inertia * omega ** 2 / (2 * BLOCK.mass * G * r))
        assert np.max(run.tilt) == pytest.approx(peak, abs=0.01), "rocks to the energy's peak tilt"
        assert run.fall is None and run.events_of("flat"), "it comes back down flat"
    else:
        assert run.fall is not None and run.fall.body == "block", "tips over: a fall past 45 deg"
        crossing = sol.t[np.argmax(sol.y[0] > np.pi / 4)] if np.any(sol.y[0] > np.pi / 4) else None
        fall_time = float(run.time[np.argmax(ref > np.pi / 4)]) if crossing is None else crossing
        assert run.fall.time == pytest.approx(fall_time, abs=0.02), "fall time against the pendulum"


def test_a_pull_above_the_weight_lifts_the_sole_off():
    pull = Push(force=[0.0, 0.0, 1.5 * BLOCK.mass * G], start=0.05)
    run = simulate_contact(BLOCK, RigidContact(mu=0.8), BodyState.resting(BLOCK), step=H, duration=0.1,
                           pushes=(pull,))
    (lift,) = run.events_of("lift_off")
    assert lift.time == pytest.approx(0.05 + H), "lifts in the first step of the pull"
    assert lift.violations[0].condition == NORMAL_FORCE
    assert lift.violations[0].amount == pytest.approx(0.5 * BLOCK.mass * G, rel=1e-9), "tension F - m g"


def test_runs_are_deterministic():
    args = dict(step=H, duration=0.3, pushes=(Push(force=[2.5, 0.5, 0.0], point=[-0.05, 0.0, 0.1]),))
    one = simulate_contact(BLOCK, RigidContact(mu=0.6), BodyState.resting(BLOCK), **args)
    two = simulate_contact(BLOCK, RigidContact(mu=0.6), BodyState.resting(BLOCK), **args)
    assert np.array_equal(one.position, two.position) and np.array_equal(one.forces, two.forces)
    assert one.events == two.events
    # and every vertex force of the run obeys the law: pushes only, inside its friction cone
    assert np.min(one.forces[:, :, 2]) >= 0.0, "no vertex pulls the ground"
    tangential = np.hypot(one.forces[:, :, 0], one.forces[:, :, 1])
    assert np.all(tangential <= 0.6 * one.forces[:, :, 2] + 1e-9), "every vertex force inside its cone"


# ---------------------------------------------------------------------- the compliant law's closed forms
def test_compliant_law_sinks_and_creeps_as_its_closed_form_says():
    mu, k, vs = 0.5, 5e4, 2.5e-3
    law = CompliantContact(mu=mu, stiffness=k, damping=2 * np.sqrt(k * FOOT.mass / 4), slip_velocity=vs)
    force = 0.9 * mu * FOOT.mass * G
    run = simulate_contact(FOOT, law, BodyState.resting(FOOT), step=2e-4, duration=0.6,
                           pushes=(Push(force=[force, 0.0, 0.0]),))
    assert 0.02 - run.position[-1, 2] == pytest.approx(FOOT.mass * G / (4 * k), rel=0.02), "sinks m g / (n k)"
    creep = vs * force / np.sqrt((mu * FOOT.mass * G) ** 2 - force ** 2)
    assert run.velocity[-1, 0] == pytest.approx(creep, rel=0.02), "creeps at v_s F / sqrt((mu N)^2 - F^2)"


@pytest.mark.parametrize("fraction", [0.9, 1.1])
def test_block_released_tilted_on_an_edge_falls_back_or_over(fraction):
    # released at rest on its front edge: it falls over exactly when the COM is past the edge,
    # tilt > atan(w / c) = atan(0.05 / 0.15)
    r, a0, inertia, _ = _edge_pendulum()
    tilt0 = fraction * a0
    state = BodyState.resting(BLOCK, rotation=rotation_about([0.0, 1.0, 0.0], tilt0))
    run = simulate_contact(BLOCK, RigidContact(mu=1.0), state, step=H, duration=1.2,
                           fall=FallCriterion(max_tilt=np.pi / 4))
    assert (run.initial_mode.kind, run.initial_mode.edge) == ("edge", 1), "resting on the front edge"
    sol = solve_ivp(lambda t, y: [y[1], -(BLOCK.mass * G * r / inertia) * np.sin(a0 - y[0])], (0, 1.2),
                    [tilt0, 0.0], rtol=1e-10, atol=1e-12, dense_output=True,
                    events=lambda t, y: y[0] - (np.pi / 4 if fraction > 1 else 0.0))
    if fraction < 1:
        landing = run.events[0]  # an inelastic landing of a rocking block: on to the rear edge (edge 3)
        assert run.fall is None and landing.kind in ("flat", "rotation"), run.events[:2]
        assert landing.time == pytest.approx(sol.t_events[0][0], abs=0.01), \
            "lands when the edge pendulum reaches zero tilt"
    else:
        assert run.fall is not None, "falls over"
        assert run.fall.time == pytest.approx(sol.t_events[0][0], abs=0.02), "reaches 45 deg with the pendulum"


def test_the_compliant_law_reports_the_same_transition():
    hp, k = 0.25, 2.5e4
    law = CompliantContact(mu=0.8, stiffness=k, damping=2 * np.sqrt(k * BLOCK.mass / 4), slip_velocity=2.5e-3)
    settle = simulate_contact(BLOCK, law, BodyState.resting(BLOCK), step=2e-4, duration=0.2)
    rested = BodyState(position=settle.position[-1], rotation=settle.rotation[-1])
    push = Push(force=[1.2 * BLOCK.mass * G * 0.05 / hp, 0.0, 0.0], point=[-0.05, 0.0, hp - 0.15])
    run = simulate_contact(BLOCK, law, rested, step=2e-4, duration=0.3, pushes=(push,))
    rotations = run.events_of("rotation")
    assert rotations and "edge 1" in rotations[0].detail, run.events[:3]
    assert rotations[0].violations[0].condition == CENTRE_OF_PRESSURE
