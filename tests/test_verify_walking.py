"""Verified walking: ``compliantctl verify`` walks a pattern on the hybrid simulator and judges it.

A shortened walk of designs/ccub-walk-tracking-verify.toml (the first step of designs/ccub-walk.toml:
from 1.0 s in the first double support, lift-off, single support, the left sole's touchdown, the
exchange of support, 0.1 s on the left foot) with the decentralised servo of
designs/ccub-walk-tracking.toml. Checked against independent sources:

- the ZMP of the report against the force-weighted mean of the two soles' centres of pressure
  (flat soles on the ground: an independent formula), and its margin against the rectangle hull;
- the touchdown check's value against the touchdown record's peaks and the catalog by hand;
- the phases against the pattern's plan (lift-off planned at 1.3 s, the exchange at 2.8 s);
- the findings pinned (docs/hybrid.md, "Verified walking"): the walk does not fall, tracks within
  the limits, keeps the ZMP 5 mm inside the support polygon and the touchdown gearbox torques
  under the catalog peak, and fails ``foot_contact`` (the double-support internal wrench); the
  variant with stiff ankles falls (``no_fall``); with the pelvis 30 % heavier it fails what the
  nominal step fails and no more, its series-elastic stance ankle sagging by the extra torque over
  the cable drive's stiffness (the servo holds the motor angle).

The full 4-step walk is the example ``examples/verify_walk.py`` (its wall time in docs/hybrid.md).
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from compliantctl import designer  # noqa: E402
from compliantctl.io.design_file import read_design  # noqa: E402
from compliantctl.io.gain_file import write_gains  # noqa: E402
from compliantctl.legs.actuators import transmission_matrix  # noqa: E402
from compliantctl.verifier import load_target  # noqa: E402
from compliantctl.verify.runner import run_scenario  # noqa: E402
from compliantctl.walking.patterns import FootGeometry  # noqa: E402
from compliantctl.walking.reference import inside_polygon, support_polygon  # noqa: E402

from conftest import REPO  # noqa: E402

DESIGNS = REPO / "designs"
SHORT = f"""schema = "compliantctl-verify/1"
design = "{(DESIGNS / 'ccub-walk-tracking.toml').as_posix()}"
[verify]
duration = "1.9 s"
seed = 5
nonlinear = "all"
trajectory = "{(DESIGNS / 'ccub-walk.toml').as_posix()}"
[verify.hybrid]
simulator = "hybrid"
step = "0.5 ms"
start = "1.0 s"
steps = 2
wrench_bandwidth = "2.5 Hz"
wrench_period = "32 ms"
light_sole_wrench_bandwidth = "10 Hz"
[verify.sensors]
motor_encoder_counts = 16384
joint_encoder_counts = 16384
[verify.spec]
stable = false
max_rms_error = "0.5 deg"
max_peak_error = "2 deg"
min_zmp_margin = "5 mm"
max_touchdown_torque_fraction = 1.0
max_torque_fraction = 1.0
max_current_fraction = 1.0
max_saturation_time = "0.05 s"
friction_coefficient = 0.8
[[verify.scenario]]
name = "step"
[[verify.scenario]]
name = "stiff-ankles"
parameters = {{ "actuators[r_ankle_pitch].stiffness" = {{ scale = 24 }}, "actuators[l_ankle_pitch].stiffness" = {{ scale = 24 }} }}
[[verify.scenario]]
name = "heavier-pelvis"
parameters = {{ "links[pelvis].mass" = {{ scale = 1.3 }} }}
[[verify.scenario]]
name = "uncompensated"
hybrid = {{ backlash_compensation = false }}
[[verify.scenario]]
name = "gap-free"
nonlinear = {{ backlash = false }}
[[verify.scenario]]
name = "retimed"
hybrid = {{ touchdown_adaptation = true }}
"""


@pytest.fixture(scope="module")
def gains(tmp_path_factory):
    folder = tmp_path_factory.mktemp("walk")
    grid, designer.GRID_POINTS = designer.GRID_POINTS, 60   # the margins' grid only: the controller is the same
    try:
        result = designer.design(read_design(DESIGNS / "ccub-walk-tracking.toml"))
    finally:
        designer.GRID_POINTS = grid
    path = folder / "gains.json"
    write_gains(result.gains, path, "json")
    return path


@pytest.fixture(scope="module")
def target(gains):
    scen = gains.parent / "walk-verify.toml"
    scen.write_text(SHORT)
    return load_target(gains, scen)


@pytest.fixture(scope="module")
def step_run(target):
    return run_scenario(target.model, target.controller, target.verify.scenarios[0])


def test_the_walk_goes_through_its_planned_phases(step_run):
    h = step_run.trajectory.hybrid
    assert h.fall is None
    assert [p.phase for p in h.phases] == ["double", "single_right", "double", "single_left"], h.phases
    assert 1.25 <= h.phases[1].start <= 1.3, "lift-off at the plan (1.3 s) or up to 50 ms before"
    # the gearbox backlash in the motor references (backlash_compensation): the swing sole lands at
    # 2.5166 s when measured (2.4391 s with the gap-free references, 2.5449 s without backlash)
    assert len(h.touchdowns) == 1 and 2.48 < h.touchdowns[0].time < 2.56
    assert len(h.exchanges) == 1 and 2.75 <= h.exchanges[0].time <= 2.8


def test_the_zmp_is_the_force_weighted_centre_of_pressure(step_run):
    tr = step_run.trajectory
    h = tr.hybrid
    foot = FootGeometry()
    rng = np.random.default_rng(0)
    for i in rng.choice(np.flatnonzero(np.isfinite(tr.zmp_margin)), 40, replace=False):
        fz, num, soles = 0.0, np.zeros(2), []
        for f, m, p in ((h.right_force[i], h.right_moment[i], h.right_sole[i]),
                        (h.left_force[i], h.left_moment[i], h.left_sole[i])):
            if np.isfinite(f[2]):
                cop = p[:2] + np.array([-m[1], m[0]]) / f[2]   # flat soles at z = 0, axes along the world's
                num += f[2] * cop
                fz += f[2]
                soles.append(p)
        # the formula neglects the soles' heights (the landed sole's frame within ~0.1 mm of z = 0)
        # times their tangential forces: 0.1 mm x 30 N / 170 N ~ 2e-5 m
        assert np.allclose(tr.zmp[i], num / fz, rtol=0, atol=1e-4), h.time[i]
        assert tr.zmp_margin[i] == pytest.approx(inside_polygon(support_polygon(foot, soles), num / fz), abs=1e-4)


def test_the_nominal_step_passes_all_but_the_feet_at_low_load(step_run):
    checks = {c.name: c for c in step_run.verdict.checks}
    for name in ("no_fall", "zmp_margin", "tracking_rms", "tracking_peak", "touchdown_torque", "torque_fraction",
                 "current_fraction", "saturation_time"):
        assert checks[name].passed, checks[name]
    td = step_run.trajectory.hybrid.touchdowns[0]
    by_hand = float(np.max(np.abs(td.peak_spring_torque) / td.gearbox_peak_torque))
    assert checks["touchdown_torque"].value == pytest.approx(by_hand, rel=1e-12)
    assert by_hand < 0.5, "a gentle planned landing"
    # the finding (docs/hybrid.md): the welded soles' wrench leaves the admissible set in double
    # support (the closed chain's internal wrench), so foot_contact fails and names its events
    h = step_run.trajectory.hybrid
    assert not checks["foot_contact"].passed and h.events
    assert checks["foot_contact"].value == len(step_run.metrics.contact_events) > 0
    assert all(e.kind in ("rotation", "slip", "spin", "lift_off") for e in h.events)
    # the check's reason counts the unplanned events by kind
    kinds = [e.split()[3].rstrip(":") for e in step_run.metrics.contact_events]   # "<t> s <sole> <kind>: ..."
    assert set(kinds) <= {"rotation", "slip", "spin", "lift_off"}, kinds
    for kind in set(kinds):
        count = kinds.count(kind)
        assert f"{count} {kind}" in checks["foot_contact"].reason, checks["foot_contact"].reason


def test_the_gap_in_the_motor_references_lands_the_swing_sole_near_the_gap_free_drives_time(target, step_run):
    """The servo's motor references through each drive's spring law behind its backlash
    (``backlash_compensation``, default) against the gap-free law's references (the code before)
    and against drives without backlash, on the first step. With the gap-free references every
    loaded joint lags its motor by the half gap (0.29 mrad) and the slowly descending swing sole
    lands early, 2.4391 s against 2.5449 s without backlash when measured, and the ZMP nears the
    support polygon's edge after it (with the servo before the knees' joint-rate weight it left
    the polygon, ``zmp_margin`` failed; with it 9.4 mm inside against 26.6 mm with the gap in the
    references, measured 2026-12-18); with the gap in the references it lands at 2.5166 s (of the
    106 ms early, 78 are recovered; what is left: the swing leg's drives carry little torque and sit
    near their gaps, where the inverse is steep). Fails on the code before (the shipped walk's
    references were the gap-free ones: its touchdown was the early one, and its ZMP margin the
    smaller)."""
    uncompensated = run_scenario(target.model, target.controller, target.verify.scenarios[3])
    gap_free = run_scenario(target.model, target.controller, target.verify.scenarios[4])
    assert all(r.trajectory.hybrid.fall is None for r in (uncompensated, gap_free))
    landed = [r.trajectory.hybrid.touchdowns[0].time for r in (step_run, uncompensated, gap_free)]
    compensated, early, reference = landed
    assert reference - early > 0.05, landed
    assert compensated - early > 0.6 * (reference - early) and compensated < reference + 0.02, landed
    zmp = [{c.name: c for c in r.verdict.checks}["zmp_margin"] for r in (step_run, uncompensated, gap_free)]
    assert zmp[0].passed and zmp[2].passed, zmp
    # the early touchdown costs ZMP margin (with the light-sole loop, measured 2026-12-18: 20.7 mm against
    # 24.5 and 28.9; without it 9.4 against 26.6: the loop holds the landing sole's squeeze)
    assert zmp[1].value < min(zmp[0].value, zmp[2].value), "the early touchdown costs the ZMP margin"


def test_stiff_ankles_fail_the_named_check(target):
    run = run_scenario(target.model, target.controller, target.verify.scenarios[1])
    checks = {c.name: c for c in run.verdict.checks}
    assert not run.passed
    assert not checks["no_fall"].passed, checks["no_fall"]
    assert run.trajectory.hybrid.fall.quantity == "contact", run.trajectory.hybrid.fall


def test_a_heavier_pelvis_fails_only_the_feet_and_the_cable_ankle_sags_by_its_extra_deflection(target, step_run):
    run = run_scenario(target.model, target.controller, target.verify.scenarios[2])
    checks = {c.name: c for c in run.verdict.checks}
    nominal = {c.name: c for c in step_run.verdict.checks}
    failed = {n for n, c in checks.items() if not c.passed}
    assert failed == {n for n, c in nominal.items() if not c.passed} == {"foot_contact"}, checks
    assert run.trajectory.hybrid.fall is None
    # the body's centre of mass moves towards the pelvis's (the pattern planned the nominal one):
    # the ZMP margin in the right single support shrinks (27.8 -> 21.3 mm when measured; without
    # the gearbox backlash 29.5 -> 19.3 mm over the whole step) but stays above the 5 mm limit
    def single_support_margin(tr):
        inside = (tr.hybrid.time >= 1.35) & (tr.hybrid.time <= 2.40) & np.isfinite(tr.zmp_margin)
        return float(np.min(tr.zmp_margin[inside]))
    heavy_margin, nominal_margin = single_support_margin(run.trajectory), single_support_margin(step_run.trajectory)
    assert 0.005 < heavy_margin < nominal_margin - 0.001, (heavy_margin, nominal_margin)
    # why the tracking error grows at the series-elastic ankle pitch: the servo holds the motor
    # angle the nominal pattern asks for, so the extra ankle torque deflects the cable drive
    # (k at the wheel, transmission r = 1.25) and the joint follows: Δθ = −Δτ_s / (k r)
    params = target.model.params
    i = params.joint_names.index("r_ankle_pitch")
    k = params.actuators[i].stiffness_at(0.0)
    r = transmission_matrix(params.actuators, params.joint_names)[i, i]
    t = np.linspace(1.35, 2.40, 500)  # the right single support: lift-off 1.3 s, touchdown after 2.44 s

    def mean(tr, values):
        return float(np.mean(np.interp(t, tr.hybrid.time, values)))

    heavy, light = run.trajectory, step_run.trajectory
    d_error = (mean(heavy, heavy.hybrid.theta[:, i] - heavy.reference[:, i])
               - mean(light, light.hybrid.theta[:, i] - light.reference[:, i]))
    d_torque = mean(heavy, heavy.hybrid.spring_torques[:, i]) - mean(light, light.hybrid.spring_torques[:, i])
    d_motor = mean(heavy, heavy.hybrid.theta_m[:, i]) - mean(light, light.hybrid.theta_m[:, i])
    assert d_error > 1e-3 and d_torque < -0.2, (d_error, d_torque)  # 1.3 mrad, -0.37 N m when measured
    assert abs(d_motor / r) < 0.05 * d_error, f"the servo holds the motor angle: {d_motor} rad"
    assert d_error == pytest.approx(-d_torque / (k * r), rel=0.05), "the joint error is the extra deflection"


def test_the_report_draws_the_walking_plots_and_lists_the_drive_effects(target, step_run, tmp_path):
    from compliantctl.verifier import write_report
    from compliantctl.verify.runner import VerificationResult
    out = write_report(VerificationResult(target=target, runs=(step_run,)), tmp_path / "report")
    for suffix in ("phases", "zmp", "forces", "touchdowns", "sole-motion"):
        assert (out / f"step-{suffix}.png").stat().st_size > 1000, suffix
    # the sole-motion plot's curves end at the estimates' own totals (turn at the rim, slide path, largest lift)
    from compliantctl.plotting.walking_verify import plot_walk_sole_motion
    fig = plot_walk_sole_motion(step_run)
    for k, relief in enumerate(step_run.trajectory.reliefs):
        turn, slide, lift = (np.asarray(ax.lines[k].get_ydata()) * 1e-3 for ax in fig.axes[:3])
        assert turn[-1] == pytest.approx(relief.spin.rim_path, rel=1e-9, abs=1e-12)
        assert slide[-1] == pytest.approx(relief.slide.path, rel=1e-9, abs=1e-12)
        assert np.max(lift) == pytest.approx(relief.tilt.max_lift, rel=1e-12, abs=1e-15)
    summary = (out / "summary.md").read_text()
    assert "voltage saturation" in summary and "gearbox backlash" in summary and "cogging" in summary
    effects = next(line for line in summary.splitlines() if line.startswith("Drive effects in the run"))
    included, left_out = effects.split(". Not in it: ")
    assert "winding inductance (current states" in included and "inductance" not in left_out, effects
    assert "touchdown_torque" in (out / "metrics.json").read_text()


def test_planned_transition_rule_keeps_unplanned_rotations():
    """foot_contact's rule (walking_run.planned_transition): a sole's event at low load inside its
    transition window is its planned unloading or loading; the same event loaded, or outside the
    window, is not. The plan: the left sole lifts at 1.3 s, lands at 2.54 s (planned 2.5 s)."""
    from compliantctl.hybrid import planned_lift_offs
    from compliantctl.verify.walking_run import TRANSITION_LOAD, planned_transition, planned_touchdowns
    time = np.array([1.0, 1.295, 1.3, 2.495, 2.5, 2.8])
    phase = np.array(["double", "double", "single_right", "single_right", "double", "double"])
    lift_offs, planned = planned_lift_offs(time, phase), planned_touchdowns(time, phase)
    assert planned == (("left", 2.5),)
    landed = (("left", 2.54),)
    low, loaded = 0.5 * TRANSITION_LOAD, 2 * TRANSITION_LOAD

    def judged(t, kind, side="left", load=low):
        return planned_transition(t, kind, side, load, lift_offs, landed, planned, 0.05)

    assert judged(1.27, "rotation") and judged(1.299, "slip"), "unloading in the last 50 ms before the lift-off"
    assert not judged(1.27, "rotation", load=loaded), "a loaded sole rotating before its lift-off"
    assert not judged(1.2, "rotation"), "100 ms before the lift-off: not the transition"
    assert not judged(1.27, "rotation", side="right"), "the other sole does not lift"
    assert judged(1.26, "lift_off", load=loaded) and not judged(1.2, "lift_off"), "an early lift-off: 50 ms, as before"
    assert judged(2.54, "slip") and judged(2.589, "rotation"), "loading: 50 ms past the later touchdown (2.54 s)"
    assert not judged(2.6, "rotation") and not judged(2.56, "slip", load=loaded)
    assert not judged(2.52, "rotation"), "before its touchdown the sole does not hold"


def test_a_hand_set_unplanned_rotation_fails_foot_contact(target, step_run):
    """The walk's own events against a rotation set by hand in the middle of the double support
    (the right sole at its full load): that one is counted, while some of the walk's own (its soles
    at a few newtons next to their lift-off and touchdown) are not."""
    from dataclasses import replace

    from compliantctl.contact.events import ContactEvent
    from compliantctl.verify.walking_run import walking_metrics
    definition = target.verify.scenarios[0]
    tr = step_run.trajectory
    h = tr.hybrid
    before = walking_metrics(tr, step_run.model, definition).contact_events
    t = 2.65  # the double support after the left sole's touchdown (2.54 s) and before the exchange (2.77 s)
    i = int(np.searchsorted(h.time, t))
    assert h.phase[i] == "double" and h.right_force[i, 2] > 0.3 * (h.right_force[i, 2] + h.left_force[i, 2])
    hand = ContactEvent(t, "r_sole", "rotation", "about edge 1", "set by hand", ())
    bad = replace(tr, hybrid=replace(h, events=tuple(sorted(h.events + (hand,), key=lambda e: e.time))))
    after = walking_metrics(bad, step_run.model, definition).contact_events
    assert len(after) == len(before) + 1 and any(e.startswith("2.6500 s r_sole rotation") for e in after)
    # and the walk's own rolling and sliding at a few newtons next to its lift-off and touchdown are
    # its planned transitions (before the rule every one of them counted)
    rolling = [e for e in h.events if e.kind in ("rotation", "slip")]
    counted = [e for e in before if " rotation: " in e or " slip: " in e]
    assert len(counted) < len(rolling), (counted, rolling)


def test_the_spins_turn_the_soles_by_the_play_of_their_yaw_moment_and_the_spec_may_accept_them(target, step_run):
    """The run's estimated turn of each sole (verify.walk_sole_relief) keeps the relieved yaw moment inside
    the limits of its sole's cone (recomputed here) wherever both soles hold; with a max_spin_slip over
    the estimate the double-support spins leave foot_contact's count for the accepted ones (the other
    events stay), with one under it they count; a spin set by hand in single support always counts."""
    from dataclasses import replace

    from compliantctl.contact import contact_wrench_cone
    from compliantctl.contact.events import ContactEvent
    from compliantctl.hybrid import HybridSettings
    from compliantctl.verify.walking_run import walking_metrics
    definition = target.verify.scenarios[0]
    tr = step_run.trajectory
    h = tr.hybrid
    cone = contact_wrench_cone(HybridSettings().sole, 0.8)
    with np.errstate(invalid="ignore"):
        both = (h.right_force[:, 2] > 0) & (h.left_force[:, 2] > 0)     # NaN off the ground
    spins = [e for e in h.events if e.kind == "spin"]
    assert spins, "the walk's soles spin in double support (docs/hybrid.md, the yaw moment)"
    for slip, force, moment in zip(tr.spin_slip, (h.right_force, h.left_force), (h.right_moment, h.left_moment)):
        lo, hi = cone.yaw_limits(force[both], moment[both])
        ok = np.isfinite(lo)
        relieved = slip.relieved_moment[both][ok]
        assert np.all(relieved <= hi[ok] + 1e-9) and np.all(relieved >= lo[ok] - 1e-9)
        assert np.allclose(slip.angle[~both], 0.0), "no estimate off double support"
    path = {s: sl.rim_path for s, sl in zip(("r_sole", "l_sole"), tr.spin_slip)}
    assert 0 < max(path.values()) < 1e-3, path          # micrometres, not a millimetre
    before = walking_metrics(tr, step_run.model, definition)
    assert not before.accepted_events and any(" spin: " in e for e in before.contact_events)

    def judged(limit, run=tr):
        changed = replace(definition, spec=replace(definition.spec, max_spin_slip=limit))
        return walking_metrics(run, step_run.model, changed)
    wide = judged(2 * max(path.values()))
    double_spins = [e for e in before.contact_events if " spin: " in e
                    and both[min(int(np.searchsorted(h.time, float(e.split()[0]))), len(h.time) - 1)]]
    assert sorted(wide.accepted_events) == sorted(double_spins) and double_spins
    assert sorted(wide.contact_events) == sorted(e for e in before.contact_events if e not in double_spins)
    tight = judged(0.5 * min(p for p in path.values() if p > 0))
    assert len(tight.contact_events) + len(tight.accepted_events) == len(before.contact_events)
    assert all(path[e.split()[2]] <= 0.5 * min(p for p in path.values() if p > 0) for e in tight.accepted_events)
    # a spin set by hand in the single support on the right sole: no closed chain relieves it
    t = 2.0
    i = int(np.searchsorted(h.time, t))
    assert h.phase[i] == "single_right" and not both[i]
    hand = ContactEvent(t, "r_sole", "spin", "yaw", "set by hand", ())
    bad = replace(tr, hybrid=replace(h, events=tuple(sorted(h.events + (hand,), key=lambda e: e.time))))
    assert any(e.startswith("2.0000 s r_sole spin") for e in judged(1.0, bad).contact_events)


def test_the_slips_and_rolls_slide_and_tilt_the_soles_by_their_excess_and_the_spec_may_accept_them(target, step_run):
    """The run's estimated slide of each sole (verify.walk_sole_relief) keeps the relieved tangential
    force within μ f_z wherever both soles hold; its tilt is the centre of pressure's excess moment over
    the chain's stiffness about that edge (recomputed here from the wrench and the stored stiffness) and
    lifts the rim by the sole's lever; with max_sole_slip / max_sole_lift over the estimates the
    double-support slips / rotations leave foot_contact's count for the accepted ones, under them they
    count."""
    from dataclasses import replace

    from compliantctl.contact.slide_tilt import sole_levers
    from compliantctl.hybrid import HybridSettings
    from compliantctl.verify.walking_run import walking_metrics
    definition = target.verify.scenarios[0]
    tr = step_run.trajectory
    h = tr.hybrid
    sole = HybridSettings().sole
    with np.errstate(invalid="ignore"):
        both = (h.right_force[:, 2] > 0) & (h.left_force[:, 2] > 0)
    stiff = tr.closure_stiffness
    for side, (relief, force, moment) in enumerate(zip(tr.reliefs, (h.right_force, h.left_force),
                                                      (h.right_moment, h.left_moment))):
        carried = np.hypot(*relief.slide.relieved_force[both].T)
        assert np.all(carried <= 0.8 * force[both, 2] * (1 + 1e-9) + 1e-9)
        assert np.allclose(relief.slide.displacement[~both], 0.0) and np.allclose(relief.tilt.lift[~both], 0.0)
        i = int(np.argmax(relief.tilt.lift))
        e = int(relief.tilt.edge[i])
        assert e >= 0 and both[i], "the walk's lightly loaded soles roll over an edge in double support"
        cop = (-moment[i, 1] / force[i, 2], moment[i, 0] / force[i, 2])
        excess = force[i, 2] * -sole.edge_distances(cop)[e]
        k = np.interp(tr.pattern_time[i], stiff.time, stiff.tilt[:, side, e])
        assert relief.tilt.angle[i] == pytest.approx(excess / k, rel=1e-9)
        assert relief.tilt.lift[i] == pytest.approx(excess / k * sole_levers(sole)[e], rel=1e-9)
    before = walking_metrics(tr, step_run.model, definition)
    lift = {s: v[0] for s, v in before.sole_tilt.items()}
    slide = {s: v[0] for s, v in before.sole_slide.items()}

    def judged(**limits):
        return walking_metrics(tr, step_run.model, replace(definition, spec=replace(definition.spec, **limits)))

    def in_double(e):
        return both[min(int(np.searchsorted(h.time, float(e.split()[0]))), len(h.time) - 1)]
    for kind, key, sizes in (("rotation", "max_sole_lift", lift), ("slip", "max_sole_slip", slide)):
        counted = [e for e in before.contact_events if f" {kind}: " in e and in_double(e)]
        assert counted, f"the short walk {kind}s in double support"
        wide = judged(**{key: 2 * max(sizes.values())})
        assert sorted(e for e in wide.accepted_events if f" {kind}: " in e) == sorted(counted)
        assert sorted(wide.contact_events) == sorted(e for e in before.contact_events if e not in counted)
        tight = judged(**{key: 0.5 * min(v for v in sizes.values() if v > 0)})
        assert all(sizes[e.split()[2]] <= 0.5 * min(v for v in sizes.values() if v > 0)
                   for e in tight.accepted_events)
        assert len(tight.contact_events) + len(tight.accepted_events) == len(before.contact_events)


STANDING = SHORT.split("[verify.spec]")[0].replace('duration = "1.9 s"', 'duration = "4.3 s"') + """[verify.spec]
stable = false
friction_coefficient = 0.8
[[verify.scenario]]
name = "loop"
[[verify.scenario]]
name = "no-loop"
[verify.scenario.hybrid]
wrench_bandwidth = "0 Hz"
"""


def test_the_wrench_loop_takes_out_the_closed_chains_squeeze_in_standing(gains):
    """The 2-step walk to 1.3 s into its final standing (the right sole lands at 4.0 s): without
    the double-support wrench loop (the servo before it) the soles squeeze each other more and more —
    the motor-angle servos' integrators wind up against a chain that cannot move; the left sole's
    largest shear and twist over the last 0.3 s measured 18.5 N and 17.8 N m (growing), with the
    loop 4.4 N and 3.7 N m (its 2.5 Hz integrator holding the split's wrench against the servo's
    ripple) before the hybrid simulator had the gearbox backlash. With it, 35.0 N and 29.5 N m
    without the loop, with it 8.2 N and 6.9 N m (the motor references through the gaps; 11.5 N and
    11.3 N m with the gap-free references): the shear's bound against the normal force (80.6 N)
    is therefore 1/8, not 1/10 (the drives near zero torque sit in their gaps, which no loop
    stiffens)."""
    scen = gains.parent / "standing.toml"
    scen.write_text(STANDING)
    t = load_target(gains, scen)
    ends = {}
    for definition in t.verify.scenarios:
        h = run_scenario(t.model, t.controller, definition).trajectory.hybrid
        assert h.fall is None and h.phases[-1].phase == "double"
        late = h.time > h.time[-1] - 0.3
        ends[definition.name] = (np.abs(h.left_force[late, 1]).max(), np.abs(h.left_moment[late, 2]).max(),
                                 h.left_force[late, 2].min())
    shear, twist, normal = ends["loop"]
    shear_off, twist_off, _ = ends["no-loop"]
    assert shear_off > 10.0 and twist_off > 10.0, ends
    assert shear < 0.4 * shear_off and twist < 0.4 * twist_off and shear < 0.125 * normal, ends


def test_wrench_loop_options_are_checked(target):
    """A negative crossover, a loop without its plan and a period that is not a whole number of the
    servo's samples: named errors."""
    from compliantctl.errors import ScenarioError
    from compliantctl.verify.scenarios.scenario import HybridOptions, SensorOptions
    from compliantctl.verify.walking_run import JointServo
    with pytest.raises(ScenarioError, match="wrench_bandwidth"):
        HybridOptions(wrench_bandwidth=-1.0)
    definition = target.verify.scenarios[0]
    sensors = SensorOptions.from_mapping(definition.sensors, "sensors")
    args = (target.controller, target.model, definition.walking_pattern, sensors, 5, 10)
    with pytest.raises(ScenarioError, match="sole plan"):
        JointServo(*args, wrench_bandwidth=2.0)
    from compliantctl.hybrid.support_split import SolePlan
    n = len(target.model.params.joint_names)
    plan = SolePlan(time=np.array([0.0, 1.0]), left_wrench=np.zeros((2, 6)), torque_map=np.zeros((2, n, 6)),
                    normal_forces=np.ones((2, 2)), right_wrench=np.zeros((2, 6)), sole_offset=np.zeros((2, 3)))
    with pytest.raises(ScenarioError, match="0.0015 s is not a whole number"):
        JointServo(*args, sole_plan=plan, wrench_bandwidth=2.0, wrench_period=1.5e-3)
    # touchdown adaptation: a flag, and it re-times a sole plan (none given: a named error)
    from compliantctl.verify.touchdown_timing import PhaseClock
    with pytest.raises(ScenarioError, match="touchdown_adaptation: expected true or false"):
        HybridOptions(touchdown_adaptation="yes")
    with pytest.raises(ScenarioError, match="touchdown adaptation re-times the sole plan"):
        JointServo(*args, phase=PhaseClock([("left", 2.5)], [2.8]))


def test_the_split_plans_with_the_share_of_friction_it_is_given(target):
    """split_friction: the admissible split's tangential forces inside the pyramid of s μ / √2 and its
    yaw moments within s μ (W/2) f_z on both soles at every double-support sample (recomputed from the
    plan's wrenches); with all of μ the least-‖τ‖ split uses more than half of it on a light sole (the
    reserve is a real change); a share outside (0, 1] is a named error."""
    from compliantctl.errors import ScenarioError
    from compliantctl.hybrid.support_split import split_with_sole_plan
    from compliantctl.verify.checks.contact_zmp import scenario_foot
    from compliantctl.verify.scenarios.scenario import HybridOptions
    definition = target.verify.scenarios[0]
    foot = scenario_foot(definition)
    pattern = definition.walking_pattern
    double = np.asarray(pattern.phase).astype(str) == "double"
    used = {}
    for share in (1.0, 0.5):
        plan = split_with_sole_plan(pattern, target.model.params, foot, mu=0.8 * share, margin=0.025)[1]
        worst = 0.0
        for w in (plan.right_wrench[double], plan.left_wrench[double]):
            fz = w[:, 2]
            assert np.all(np.abs(w[:, :2]) <= 0.8 * share / np.sqrt(2) * fz[:, None] * (1 + 1e-6) + 1e-6), share
            assert np.all(np.abs(w[:, 5]) <= 0.8 * share * foot.width / 2 * fz * (1 + 1e-6) + 1e-6), share
            light = fz > 1.0
            worst = max(worst, float(np.max(np.hypot(w[light, 0], w[light, 1]) / (0.8 * fz[light]))))
        used[share] = worst
    assert used[1.0] > 0.6 and used[0.5] <= 0.5 * (1 + 1e-6), used
    for bad in (0.0, 1.5):
        with pytest.raises(ScenarioError, match="split_friction"):
            HybridOptions(split_friction=bad)


def test_the_servo_moves_the_sole_plan_to_the_touchdown_phase_by_hand(target):
    """JointServo with touchdown adaptation (verify/touchdown_timing.py): the left sole reported
    down 40 ms early at 2.46 s (planned 2.5 s). The motion stays the clock's; the left sole's planned
    wrench is the plan's at the phase τ, traded onto the chain by the plan's torque map at the clock:
    by hand Δτ_s = R⁻ᵀ T(t) (λ_l(τ) − λ_l(t)), the motor references moved by Δτ_s / k(τ_s^ref(t)) and
    the commands by Δτ_s / (N K_t / R_m), with τ = 2.5 s at the touchdown (the left sole still
    swinging by the clock, λ_l(t) = 0) and τ = 2.60 s at 2.58 s; nothing before the touchdown nor
    from 2.7 s (the blend's end, 0.1 s before the right lift-off) on."""
    from compliantctl.hybrid.support_split import split_with_sole_plan
    from compliantctl.verify.checks.contact_zmp import scenario_foot
    from compliantctl.verify.scenarios.scenario import SensorOptions
    from compliantctl.verify.touchdown_timing import PhaseClock
    from compliantctl.verify.walking_run import JointServo, planned_touchdowns
    definition = target.verify.scenarios[0]
    params = target.model.params
    pattern, plan = split_with_sole_plan(definition.walking_pattern, params, scenario_foot(definition), mu=0.8,
                                         admissible=False)
    sensors = SensorOptions.from_mapping(definition.sensors, "sensors")
    clock = PhaseClock(planned_touchdowns(pattern.time, pattern.phase), [1.3, 2.8], hold_window=0.03, hold_rate=0.5,
                       lift_margin=0.1, catch_up=0.0)
    args = (target.controller, target.model, pattern, sensors, 5, 10)
    plain, servo = JointServo(*args, sole_plan=plan), JointServo(*args, sole_plan=plan, phase=clock)
    servo.observe_touchdown(2.46, params.support.left_sole)
    assert clock.observed[0] == 2.46
    n = servo.n
    r = transmission_matrix(params.actuators, params.joint_names)
    drives = [a.drive for a in params.actuators]
    gain = np.array([d.voltage_gain for d in drives])
    for t, tau in ((2.46, 2.5), (2.58, 2.60)):
        left_now, torque_map = plan.at(t)[:2]
        spring = np.linalg.solve(r.T, torque_map @ (plan.at(tau)[0] - left_now))
        planned_torque = np.asarray(plain._torque(t))
        stiffness = np.array([a.stiffness_at(float(x)) for a, x in zip(params.actuators, planned_torque)])
        offset, command = servo.touchdown_shift(t)
        assert np.allclose(offset[:n], 0.0, atol=0) and np.allclose(offset[n:], spring / stiffness, rtol=1e-9,
                                                                     atol=1e-15), t
        assert np.allclose(command, spring / gain, rtol=1e-9, atol=1e-12), t
        assert np.max(np.abs(spring)) > 1e-3, (t, "the plan moved")
    assert np.all(plan.at(2.46)[0] == 0.0), "by the clock the left foot still swings at 2.46 s"
    assert plan.at(2.5)[2][1] >= 0.0
    from compliantctl.hybrid import pattern_state
    for x in (plain, servo):  # the first update (the noise's sample count starts there)
        x.update(1.0, pattern_state(pattern, params, 1.0))
    noise, refs, ff = servo.servo_signals(np.array([2.40, 2.46, 2.70, 2.75]))
    _, refs0, ff0 = plain.servo_signals(np.array([2.40, 2.46, 2.70, 2.75]))
    assert np.array_equal(refs[[0, 2, 3]], refs0[[0, 2, 3]]) and np.array_equal(ff[[0, 2, 3]], ff0[[0, 2, 3]]), \
        "the clock's references before the touchdown and after the blend"
    assert not np.array_equal(ff[1], ff0[1]), "the re-timed plan reaches the servo's signals (the compiled chunks)"


def test_the_retimed_walk_starts_the_double_support_at_its_touchdown_and_keeps_the_checks(target, step_run):
    """The first step with touchdown_adaptation = true (the contact switch the hybrid simulator's
    touchdown): the phase is the planned 2.5 s at the first sample after the touchdown if it came
    early (or the phase held at half rate from 2.47 s caught up to 2.5 s if late), the clock again by
    2.7 s (0.1 s before the right lift-off at 2.8 s) and before 2.47 s; every check the plain step
    passes it passes."""
    from compliantctl.verify.touchdown_timing import HOLD_RATE, HOLD_WINDOW, LIFT_MARGIN
    run = run_scenario(target.model, target.controller, target.verify.scenarios[5])
    h, tau = run.trajectory.hybrid, run.trajectory.pattern_time
    assert h.fall is None and len(h.touchdowns) == 1
    landed = float(h.touchdowns[0].time)
    hold = 2.5 - HOLD_WINDOW
    k = int(np.searchsorted(h.time, landed, side="right"))   # the first sample after the touchdown
    before = landed if landed < hold else hold + HOLD_RATE * (landed - hold)
    shift = max(before, 2.5) - landed
    assert tau[k] - h.time[k] == pytest.approx(shift, abs=2e-3), (landed, tau[k], h.time[k])
    early = h.time < min(hold, landed)
    assert np.array_equal(tau[early], h.time[early]), "the clock before the hold"
    late = (h.time >= 2.8 - LIFT_MARGIN) & (h.time < 2.8)
    assert np.allclose(tau[late], h.time[late], rtol=0, atol=1e-12), "the clock again before the lift-off"
    assert np.array_equal(step_run.trajectory.pattern_time, step_run.trajectory.hybrid.time), "no adaptation: the clock"
    checks = {c.name: c for c in run.verdict.checks}
    plain = {c.name: c for c in step_run.verdict.checks}
    for name, c in plain.items():
        if c.passed:
            assert checks[name].passed, (name, checks[name])


def _hand_plan(params, shares, total=170.0, seed=13):
    """A SolePlan made by hand over 0 .. 1 s: the left sole's share of ``total`` from shares[0] to shares[1]."""
    from compliantctl.hybrid.support_split import SolePlan
    n = len(params.joint_names)
    torque_map = np.random.default_rng(seed).normal(size=(n, 6)) * 0.05
    left = np.array([[1.0, 2.0, shares[0] * total, 0.1, -0.4, 0.3], [0.5, 1.0, shares[1] * total, 0.05, -0.2, 0.1]])
    normals = np.array([[(1 - shares[0]) * total, shares[0] * total], [(1 - shares[1]) * total, shares[1] * total]])
    right = np.zeros((2, 6))
    right[:, 2] = normals[:, 0]
    return SolePlan(time=np.array([0.0, 1.0]), left_wrench=left, torque_map=np.stack([torque_map] * 2),
                    normal_forces=normals, right_wrench=right, sole_offset=np.zeros((2, 3))), torque_map


@pytest.mark.parametrize("shares", [(0.4, 0.0), (0.0, 0.4)], ids=["unloading-to-lift-off", "loading-after-touchdown"])
def test_the_light_sole_wrench_loop_by_hand(target, shares):
    """JointServo with the light-sole loop (f_u = 10 Hz every 8 ms, the ordinary loop 2.5 Hz every 32 ms),
    on a plan made by hand: the left sole's planned share falls linearly from 0.4 at 0 s to 0 at 1 s (its
    lift-off), or rises from 0 (its touchdown) to 0.4, and the measured left wrench is the plan's plus a
    constant error e. By hand: while the share is 20 % or more, one ordinary step every fourth call,
    c ← c − 2π 2.5 Hz 32 ms e (no fade there); below it, a step at every call, c ← c − 2π 10 Hz 8 ms e on
    the tangential force and the moments, unfaded, while the normal force's correction leaks by
    β = share / 0.2 per call; the servo's command moves by R⁻ᵀ T c / (N K_t / R_m). Unloading, after the
    lift-off the correction is ramped out linearly over the 0.1 s release (half of it at 50 ms, none at
    100 ms). The loop's wanted instants (``next_wrench_instant``) are every 8 ms where the share is under
    20 % and every 32 ms elsewhere and in single support."""
    from compliantctl.verify.scenarios.scenario import SensorOptions
    from compliantctl.verify.walking_run import WRENCH_FADE, JointServo
    definition = target.verify.scenarios[0]
    params = target.model.params
    total = 170.0
    plan, torque_map = _hand_plan(params, shares, total)
    sensors = SensorOptions.from_mapping(definition.sensors, "sensors")
    servo = JointServo(target.controller, target.model, definition.walking_pattern, sensors, 5, 10, sole_plan=plan,
                       wrench_bandwidth=2.5, wrench_period=0.032, light_sole_bandwidth=10.0, light_sole_period=0.008,
                       wrench_release=0.1)
    assert servo.wrench_sample_time == pytest.approx(0.008)
    error = np.array([0.5, -0.8, 1.5, 0.05, -0.03, 0.2])
    g_ordinary, g_light = 2 * np.pi * 2.5 * 0.032, 2 * np.pi * 10.0 * 0.008
    r = transmission_matrix(params.actuators, params.joint_names)
    gain = np.array([a.drive.voltage_gain for a in params.actuators])
    c = np.zeros(6)
    light_calls, peak, wanted = 0, 0.0, []
    for k in range(int(0.99 / 0.008) + 1):
        t = k * 0.008
        share = plan.at(t)[2][1] / total
        if share < WRENCH_FADE or k % 4 == 0:
            wanted.append(k)
        # the error is internal: the right sole measures its plan minus it (the soles' origins together)
        servo.observe_wrenches(t, True, plan.at(t)[3] - error, plan.at(t)[0] + error)
        if share < WRENCH_FADE:
            c = c - g_light * error
            c[2] = share / WRENCH_FADE * (c[2] + g_light * error[2])
            light_calls += 1
            ramp = 0.008
        elif k % 4 == 0:
            c = c - g_ordinary * error
            ramp = 0.032
        else:
            continue
        _, command = servo.wrench_correction(t + ramp)   # the step's ramp ended
        expected = np.linalg.solve(r.T, torque_map @ c) / gain
        assert np.allclose(command, expected, rtol=1e-9, atol=1e-12), (t, share)
        peak = max(peak, float(np.max(np.abs(expected))))
    assert light_calls > 50 and peak > 10 * np.max(np.abs(np.linalg.solve(r.T, torque_map @ (g_ordinary * error))
                                                           / gain)), "the light-sole loop acted, unfaded"
    # the instants the loop asks for, from each wanted one to the next (double support)
    asked = [0]
    while asked[-1] < wanted[-1]:
        asked.append(int(round(servo.next_wrench_instant(asked[-1] * 0.008) / 0.008)))
    assert asked == wanted, "8 ms where the share is under 20 %, 32 ms elsewhere"
    if shares[1] == 0.0:
        assert abs(c[2]) < 1e-6 * abs(g_light * error[2]), "its normal force's correction leaked to zero"
        lift = 1.0
        _, held = servo.wrench_correction(lift)
        servo.observe_wrenches(lift, False, np.full(6, np.nan), np.full(6, np.nan))
        servo.observe_wrenches(lift + 0.008, False, np.full(6, np.nan), np.full(6, np.nan))
        assert np.allclose(servo.wrench_correction(lift + 0.05)[1], 0.5 * held, rtol=1e-9, atol=1e-12), "half at 50 ms"
        assert np.allclose(servo.wrench_correction(lift + 0.1)[1], 0.0, atol=1e-15), "none at the release's end"
        # single support: only the ordinary instants (the plan's share is zero there)
        assert servo.next_wrench_instant(lift + 0.008) == pytest.approx(1.024)


def test_light_sole_loop_options_are_checked(target):
    """A light-sole loop period that does not divide the wrench loop's and a negative release time: named
    errors; the light-sole loop without the wrench loop is off (a part of it)."""
    from compliantctl.errors import ScenarioError
    from compliantctl.verify.scenarios.scenario import HybridOptions, SensorOptions
    from compliantctl.verify.walking_run import JointServo
    with pytest.raises(ScenarioError, match="wrench_release"):
        HybridOptions(wrench_release=-0.01)
    with pytest.raises(ScenarioError, match="light_sole_wrench_bandwidth"):
        HybridOptions(light_sole_wrench_bandwidth=-1.0)
    definition = target.verify.scenarios[0]
    sensors = SensorOptions.from_mapping(definition.sensors, "sensors")
    args = (target.controller, target.model, definition.walking_pattern, sensors, 5, 10)
    plan, _ = _hand_plan(target.model.params, (0.5, 0.5))
    alone = JointServo(*args, sole_plan=plan, light_sole_bandwidth=10.0)   # a part of the wrench loop: off without it
    assert alone.wrench_sample_time is None
    with pytest.raises(ScenarioError, match="divide the wrench loop's period 0.032 s"):
        JointServo(*args, sole_plan=plan, wrench_bandwidth=2.5, wrench_period=0.032, light_sole_bandwidth=10.0,
                   light_sole_period=0.006)
    with pytest.raises(ScenarioError, match="release time"):
        JointServo(*args, sole_plan=plan, wrench_bandwidth=2.5, wrench_period=0.032, wrench_release=-1.0)
