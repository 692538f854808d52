"""The rigid contact law against MuJoCo on the same scene (issue 13: validation by an independent engine).

The scene (compliantctl.contact.mjcf): the body's mass and inertia on a free joint, a sphere of
0.1 mm radius at each sole vertex, a ground plane, the same μ (elliptic cone, condim 3).

MuJoCo's settings and why (docs/contact.md): its contacts are soft, so it runs at a finer step
than ours, h = 0.2 ms, with solref = (2 ms, 1) — the stiffest time constant MuJoCo keeps stable
is about 2 steps, and at h = 1 ms with solref 2 ms a sliding block hops by 8 mm; solimp
(0.99, 0.999, 0.1 mm) for a near-rigid impedance; noslip_iterations 20, which removes the
creep of its soft friction (without it a block held at 0.9 μ m g creeps 5 µm in 0.5 s). Ours
runs at h = 1 ms. The tolerances are the measured differences with a margin (about 1.5–2×),
and they follow the errors' sources: ours is first order in h (x of a slide lies a h t / 2
ahead of a t² / 2, exactly; a tilt trajectory is off by O(h), more after the block passes its
unstable top), MuJoCo's sliding block still rocks by ~7 mrad and its velocity chatters
(±4 %) while its mean velocity and displacement follow Newton to 0.1 %.
"""

from __future__ import annotations

import numpy as np
import pytest

from compliantctl.contact import (BodyState, FallCriterion, Push, RigidBody, RigidContact, SolePolygon,
                                  rotation_about, simulate_contact)
from compliantctl.contact.mjcf import MujocoSettings, contact_scene_mjcf, run_mujoco_scene

mujoco = pytest.importorskip("mujoco")

G = 9.81
H = 1e-3
MUJOCO = MujocoSettings(timestep=2e-4, solref=(0.002, 1.0))
BLOCK = RigidBody.box("block", 1.0, 0.1, 0.1, 0.3)
FOOT = RigidBody.box("foot", 2.0, 0.2, 0.1, 0.04)


def test_the_scene_is_the_body():
    model = mujoco.MjModel.from_xml_string(contact_scene_mjcf(BLOCK, 0.7, MUJOCO))
    body = model.body("block")
    assert body.mass[0] == pytest.approx(BLOCK.mass), "mass"
    np.testing.assert_allclose(np.sort(body.inertia), np.sort(np.diag(BLOCK.inertia)), rtol=1e-9,
                               err_msg="principal inertia")
    assert model.ngeom == 1 + 4, "the ground and one sphere per sole vertex"
    assert model.geom_friction[1, 0] == pytest.approx(0.7) and model.opt.timestep == pytest.approx(2e-4)


def rocking_state(omega: float) -> BodyState:
    """The block flat, turning at omega [rad/s] about its front edge."""
    return BodyState(position=[0.0, 0.0, 0.15], rotation=np.eye(3), velocity=[0.15 * omega, 0.0, 0.05 * omega],
                     angular_velocity=[0.0, omega, 0.0])


@pytest.mark.parametrize("fraction", [0.9, 1.1])
def test_block_tipping_over_an_edge_matches_mujoco(fraction):
    r = np.hypot(0.05, 0.15)
    critical = np.sqrt(2 * BLOCK.mass * G * (r - 0.15) / (BLOCK.inertia[1, 1] + BLOCK.mass * r * r))
    state = rocking_state(fraction * critical)
    ours = simulate_contact(BLOCK, RigidContact(mu=1.0), state, step=H, duration=0.8,
                            fall=FallCriterion(max_tilt=np.pi / 4))
    theirs = run_mujoco_scene(BLOCK, 1.0, state, duration=0.8, settings=MUJOCO)
    tips = theirs.tilt[-1] > np.pi / 2
    assert (ours.fall is not None) == tips == (fraction > 1), "both tip exactly above the energy threshold"
    # until the first landing (0.9: at 0.43 s) or while tipping (1.1: to 0.6 s, past 90 deg)
    window = ours.time <= (0.42 if fraction < 1 else 0.6)
    difference = np.max(np.abs(ours.tilt[window] - np.interp(ours.time[window], theirs.time, theirs.tilt)))
    tolerance = 0.015 if fraction < 1 else 0.04  # measured 7.4 and 19.7 mrad
    assert difference < tolerance, f"tilt trajectories differ by {difference:.4f} rad"
    if tips:
        theirs_45 = theirs.time[np.argmax(theirs.tilt > np.pi / 4)]
        assert ours.fall.time == pytest.approx(theirs_45, abs=0.01), "time to 45 deg (measured 3 ms apart)"
    else:
        assert np.max(ours.tilt) == pytest.approx(np.max(theirs.tilt), abs=0.01), "peak tilt (measured 1.7 mrad)"


@pytest.mark.parametrize("ratio", [0.95, 1.05])
def test_static_tipping_threshold_matches_mujoco(ratio):
    hp = 0.25
    push = (Push(force=[ratio * BLOCK.mass * G * 0.05 / hp, 0.0, 0.0], point=[-0.05, 0.0, hp - 0.15]),)
    ours = simulate_contact(BLOCK, RigidContact(mu=0.8), BodyState.resting(BLOCK), step=H, duration=1.0, pushes=push)
    theirs = run_mujoco_scene(BLOCK, 0.8, BodyState.resting(BLOCK), duration=1.0, pushes=push, settings=MUJOCO)
    if ratio < 1:
        assert np.max(ours.tilt) < 1e-12 and np.max(theirs.tilt) < 1e-4, "both stay flat (MuJoCo's soft 2 µrad)"
    else:
        assert ours.tilt[-1] > 1.0 and theirs.tilt[-1] > 1.0, "both topple"


@pytest.mark.parametrize("ratio", [0.9, 1.5])
def test_foot_sliding_under_a_push_matches_newton_and_mujoco(ratio):
    mu = 0.5
    force = ratio * mu * FOOT.mass * G
    a = max(force / FOOT.mass - mu * G, 0.0)
    push = (Push(force=[force, 0.0, 0.0]),)
    ours = simulate_contact(FOOT, RigidContact(mu=mu), BodyState.resting(FOOT), step=H, duration=0.5, pushes=push)
    theirs = run_mujoco_scene(FOOT, mu, BodyState.resting(FOOT), duration=0.5, pushes=push, settings=MUJOCO)
    x_newton = 0.5 * a * 0.5 ** 2
    if a == 0:
        assert abs(ours.position[-1, 0]) < 1e-12 and abs(theirs.position[-1, 0]) < 1e-6, \
            "below mu m g neither slides (MuJoCo with noslip: 6 nm)"
        return
    assert abs(theirs.position[-1, 0] - x_newton) < 2e-4, "MuJoCo's displacement against a t^2/2 (measured 0.06 mm)"
    assert abs(ours.position[-1, 0] - theirs.position[-1, 0]) < 0.5 * a * H * 0.5 + 2e-4, \
        "ours against MuJoCo: our first-order a h t/2 (0.6 mm) plus MuJoCo's own error"
    late = theirs.time > 0.25
    mean_theirs = np.mean(theirs.velocity[late, 0])
    assert mean_theirs == pytest.approx(a * np.mean(theirs.time[late]), rel=1e-3), \
        "MuJoCo's mean sliding velocity follows a t (its instantaneous one chatters by a few %)"
    assert ours.velocity[-1, 0] == pytest.approx(a * 0.5, rel=1e-9), "ours: v = a t"


def test_slip_onset_under_a_ramp_matches_mu_m_g_in_both():
    mu, rate = 0.5, 20.0
    push = (Push(force=[0.0, 0.0, 0.0], rate=[rate, 0.0, 0.0]),)
    onset = mu * FOOT.mass * G / rate
    ours = simulate_contact(FOOT, RigidContact(mu=mu), BodyState.resting(FOOT), step=H, duration=0.7, pushes=push)
    theirs = run_mujoco_scene(FOOT, mu, BodyState.resting(FOOT), duration=0.7, pushes=push, settings=MUJOCO)
    (slip,) = ours.events_of("slip")
    assert onset <= slip.time <= onset + 2 * H, "ours slips within a step of mu m g"
    # v = k (t - t*)^2 / (2 m) reaches 0.1 mm/s 4.5 ms after the onset t*
    theirs_onset = theirs.time[np.argmax(theirs.velocity[:, 0] > 1e-4)]
    assert onset <= theirs_onset <= onset + 0.01, f"MuJoCo slips at {theirs_onset:.4f} s (mu m g at {onset:.4f} s)"


@pytest.mark.parametrize("fraction", [0.9, 1.1])
def test_block_released_tilted_on_an_edge_matches_mujoco(fraction):
    state = BodyState.resting(BLOCK, rotation=rotation_about([0.0, 1.0, 0.0], fraction * np.arctan2(0.05, 0.15)))
    ours = simulate_contact(BLOCK, RigidContact(mu=1.0), state, step=H, duration=1.2)
    theirs = run_mujoco_scene(BLOCK, 1.0, state, duration=1.2, settings=MUJOCO)
    theirs_tilt = np.interp(ours.time, theirs.time, theirs.tilt)
    if fraction < 1:  # falls back: the landing time (measured 0.439 s and 0.438 s)
        land = ours.time[np.argmax(ours.tilt < 1e-3)]
        assert land == pytest.approx(theirs.time[np.argmax(theirs.tilt < 1e-3)], abs=0.005), "landing time"
        before = ours.time < land - 0.01
        assert np.max(np.abs(ours.tilt[before] - theirs_tilt[before])) < 1e-3, "tilt (measured 0.15 mrad)"
    else:  # falls over: time to 45 deg (measured 0.493 s and 0.494 s), tilt up to 1.2 rad (10 mrad)
        assert ours.tilt[-1] > np.pi / 2 and theirs.tilt[-1] > np.pi / 2, "both fall over"
        ours_45 = ours.time[np.argmax(ours.tilt > np.pi / 4)]
        theirs_45 = theirs.time[np.argmax(theirs.tilt > np.pi / 4)]
        assert ours_45 == pytest.approx(theirs_45, abs=0.005), "time to 45 deg"
        falling = ours.tilt < 1.2
        assert np.max(np.abs(ours.tilt[falling] - theirs_tilt[falling])) < 0.02, "tilt while falling"


@pytest.mark.parametrize("ratio", [0.9, 1.1])
def test_a_pentagonal_sole_tips_about_the_edge_its_geometry_says(ratio):
    # the centre of mass over (0.01, -0.005) of the sole frame, 0.05 m up; a push along +x at 0.3 m
    # moves the needed CoP along y = -0.005 to edge 1, (0.08, -0.035)-(0.1, 0), at x = 0.0971 m
    sole = SolePolygon([(-0.05, -0.03), (0.08, -0.035), (0.1, 0.0), (0.07, 0.035), (-0.05, 0.03)], name="r_foot")
    foot = RigidBody(name="r_foot", mass=1.2, inertia=np.diag([2e-3, 3e-3, 4e-3]), sole=sole,
                     sole_origin=np.array([-0.01, 0.005, -0.05]))
    edge_x = 0.08 + 0.02 * (0.03 / 0.035)
    threshold = foot.mass * G * (edge_x - 0.01) / 0.3
    push = (Push(force=[ratio * threshold, 0.0, 0.0], point=[0.0, 0.0, 0.25]),)
    ours = simulate_contact(foot, RigidContact(mu=0.6), BodyState.resting(foot), step=H, duration=0.6, pushes=push)
    theirs = run_mujoco_scene(foot, 0.6, BodyState.resting(foot), duration=0.6, pushes=push, settings=MUJOCO)
    if ratio < 1:
        assert np.max(ours.tilt) < 1e-12 and np.max(theirs.tilt) < 1e-3, "both stay flat (MuJoCo's soft 40 µrad)"
        return
    (rotation,) = ours.events_of("rotation")[:1]
    assert "edge 1 (+0.08, -0.035)-(+0.1, +0)" in rotation.detail, rotation
    beyond_along_x = ratio * threshold * 0.3 / (foot.mass * G) - (edge_x - 0.01)
    assert rotation.violations[0].amount == pytest.approx(beyond_along_x * 0.035 / np.hypot(0.02, 0.035), rel=1e-6), \
        "the CoP's distance beyond edge 1 (perpendicular to it)"
    assert ours.tilt[-1] > 3.0 and theirs.tilt[-1] > 3.0, "both topple"
    np.testing.assert_allclose(ours.position[-1], theirs.position[-1], atol=5e-3,
                               err_msg="where it lies after toppling (measured within 1.3 mm)")
