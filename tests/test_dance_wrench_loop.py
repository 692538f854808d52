"""The dance's internal-wrench loop: the closing sole's measured wrench, its lever-split reference, the verdict.

In double support the 4 joint-angle loops leave six directions of the 10 drives free; they set
the soles' internal wrench (docs/contact.md). The shipped dance design measures the closing
sole's wrench (a force/torque sensor, ``l_sole_fx`` … ``l_sole_mz``) and regulates it with
integral action to the lever split of the pattern's ground wrench
(:mod:`compliantctl.verify.wrench_reference`). Checked here:

- the measured wrench of the simulation is the closed chain's constraint force, against the
  foot-contact check's split (a second algorithm: free-flyer RNEA of the rebuilt motion with
  finite-difference accelerations, least squares on the closure);
- standing, the loop takes the soles from the operating point's least-‖τ‖ split (14.8 N lateral
  squeeze, 21.5 N m of yaw) to the lever rule, whose normal-force share is computed here by hand
  from the centre of mass and the soles' centres;
- the 4-joint servo alone (the same design without the wrench loop) fails at the feet.
"""

from __future__ import annotations

import re
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from compliantctl.cli.main import main
from compliantctl.legs.engine import GRAVITY
from compliantctl.legs.support import welded_configuration
from compliantctl.verifier import load_target
from compliantctl.synthesis.loop_analysis import command_disturbance_response
from compliantctl.verify.checks.contact_zmp import welded_motion
from compliantctl.verify.checks.foot_contact import run_joint_torques, sole_wrenches
from compliantctl.verify.engine.nonlinear_plant import nonlinear_plant
from compliantctl.verify.runner import run_scenario
from compliantctl.verify.scenarios.scenario import Scenario
from compliantctl.verify.wrench_reference import BLEND_TIME, planned_closing_wrench
from compliantctl.walking.patterns import FootGeometry

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = ROOT / "designs"
WRENCH = ("fx", "fy", "fz", "mx", "my", "mz")


def joint_only_design(folder: Path) -> Path:
    """The shipped dance design without its wrench loop and feedforward: the 4 joint-angle references, sensors and weights only."""
    text = (DESIGNS / "ccub-dance-tracking.toml").read_text()
    text = re.sub(r'^plant = "\.\./plants/', f'plant = "{ROOT}/plants/', text, flags=re.M)
    text = re.sub(r"^references = \[.*\]", 'references = ["theta_r_hip_pitch", "theta_r_hip_roll", "theta_r_knee", '
                  '"theta_r_ankle_pitch"]', text, flags=re.M)
    # no wrench loop and no derivative feedforward (it needs as many references as commands)
    text = "\n".join(line for line in text.splitlines() if not line.startswith(("l_sole_", "derivative_")))
    text = re.sub(r'^path = .*', f'path = "{folder}/joint-only-gains.json"', text, flags=re.M)
    path = folder / "dance-joint-only.toml"
    path.write_text(text + "\n")
    return path


def scenario_copy(folder: Path, duration: str | None = None, tracking_limits: bool = True) -> Path:
    """The shipped dance scenario without its design key (so another design may use it), paths absolute."""
    text = (DESIGNS / "ccub-dance-tracking-verify.toml").read_text()
    text = re.sub(r'^design = .*\n', "", text, flags=re.M)
    text = re.sub(r'^trajectory = "', f'trajectory = "{DESIGNS}/', text, flags=re.M)
    if duration is not None:
        text = re.sub(r'^duration = .*', f'duration = "{duration}"', text, count=1, flags=re.M)
    if not tracking_limits:  # the joint-only servo tracks no wrench: drop the wrench outputs' limits
        text = "\n".join(line for line in text.splitlines() if not line.startswith("l_sole_"))
    path = folder / f"dance-{duration or 'full'}-verify.toml"
    path.write_text(text + "\n")
    return path


@pytest.fixture(scope="module")
def joint_only(tmp_path_factory):
    folder = tmp_path_factory.mktemp("joint-only")
    gains = folder / "joint-only-gains.json"
    assert main(["design", str(joint_only_design(folder)), "-o", str(gains)]) == 0, "the joint-only dance design"
    return folder, gains


@pytest.fixture(scope="module")
def shipped(tmp_path_factory):
    folder = tmp_path_factory.mktemp("dance")
    gains = folder / "dance-gains.json"
    assert main(["design", str(DESIGNS / "ccub-dance-tracking.toml"), "-o", str(gains)]) == 0, "the dance design"
    return folder, gains


def _run(gains: Path, scenario: Path):
    target = load_target(gains, scenario)
    definition = target.verify.scenarios[0]
    return target, run_scenario(target.model, target.controller, definition, linear=False)


def test_measured_closing_wrench_is_the_closed_chains_constraint_force(joint_only):
    """The l_sole_* signals of a double-support run against the foot-contact check's split of the same run.

    Tolerance 2 N / 2 N m: the check's accelerations are central differences of the rebuilt motion at
    1 ms, the signal's the model's own (the two agree to 0.6 N in f_z, 1.5 N m in m_z on this run); the
    linear model's rows (what the run logged before) differ from both by tens of newtons."""
    folder, gains = joint_only
    target, run = _run(gains, scenario_copy(folder, "1 s", tracking_limits=False))
    model = run.model
    tr = run.trajectory
    lam0 = np.asarray(model.operating_point.closing_wrench)
    measured = np.column_stack([np.asarray(tr[f"l_sole_{c}"]) for c in WRENCH]) + lam0
    motion = welded_motion(tr, model)
    nonlinear = Scenario.from_definition(run.definition).nonlinearities
    laws = {s.name: s for s in nonlinear_plant(model, nonlinear, step=tr.step or target.controller.Ts).springs}
    tau = run_joint_torques(tr, model, motion, spring_laws=laws)
    engine = model.params.engine()
    split = np.array([np.r_[w.closing[0], w.closing[1]] for w in
                      (sole_wrenches(engine, motion.configurations[k], motion.velocities[k], motion.accelerations[k],
                                     model.params.support, joint_torques=tau[k]) for k in range(motion.time.size))])
    inner = slice(2, -2)  # the check's one-sided rates at the two ends
    gap = np.abs(measured[inner] - split[inner]).max(axis=0)
    assert np.all(gap[:3] < 2.0) and np.all(gap[3:] < 2.0), f"measured vs split, per component [N, N m]: {gap}"
    assert np.abs(measured[inner, 1]).max() > 5.0, "the run does squeeze the soles (the comparison is not vacuous)"


def test_standing_the_loop_brings_the_soles_to_the_lever_split(shipped, tmp_path):
    """The dance stands for its first second: the wrench loop moves the left sole from the operating
    point's least-norm split (f_y = -14.8 N, m_z = 21.5 N m) to the lever rule about the centre of mass.

    By hand: at rest the ZMP is the COM's projection p; with the soles' centres c_s, c_c (0.02 m ahead of
    their frames) the lever share is alpha = (p - c_s).(c_c - c_s) / |c_c - c_s|^2, so the left sole
    carries f_z = alpha m g, no tangential force and no yaw moment. Judged over 0.5-0.7 s (the reference is
    blended in over the first 0.5 s; from 0.7 s the pattern's preview already moves the joints by more than
    3 mrad towards its sway, centred 1.8 cm to the left of the standing COM): the mean within 2 N and 2 N m of
    the lever (against 14.8 N and 21.5 N m before); around it the loop hunts (stick-slip friction and backlash against its integrators: up to 10.5 N
    of squeeze and 15.6 N m of yaw measured), bounded here by the operating point's own split."""
    folder, gains = shipped
    target, run = _run(gains, scenario_copy(tmp_path, "1 s"))
    model = run.model
    engine = model.params.engine()
    op = model.operating_point
    support = model.params.support
    q0 = welded_configuration(engine, np.asarray(op.joint_angles), support.stance_frame)
    rot, pos = engine.frame_placement(q0, support.closing_frame)
    ahead = np.array([0.02, 0.0, 0.0])
    c_s, c_c = ahead[:2], (pos + rot @ ahead)[:2]
    alpha = float(np.dot(np.asarray(op.com)[:2] - c_s, c_c - c_s) / np.dot(c_c - c_s, c_c - c_s))
    weight = float(engine.total_mass * GRAVITY)
    tr = run.trajectory
    lam0 = np.asarray(op.closing_wrench)
    late = (np.asarray(tr.time) >= 0.5) & (np.asarray(tr.time) < 0.7)
    wrench = {c: np.asarray(tr[f"l_sole_{c}"])[late] + lam0[i] for i, c in enumerate(WRENCH)}
    assert abs(lam0[1]) > 14 and abs(lam0[5]) > 21, f"the operating point's split squeezes and twists: {lam0}"
    assert 0.2 < alpha < 0.5, f"the COM stands nearer the right sole: alpha = {alpha}"
    mean = {c: float(np.mean(v)) for c, v in wrench.items()}
    for c, expected in (("fx", 0.0), ("fy", 0.0), ("mz", 0.0), ("fz", alpha * weight)):
        assert abs(mean[c] - expected) < 2.0, f"mean l_sole {c} {mean[c]:.4g} against the lever's {expected:.4g}"
    assert np.abs(wrench["fy"]).max() < abs(lam0[1]) and np.abs(wrench["mz"]).max() < abs(lam0[5]), \
        f"the hunting stays below the least-norm split: {np.abs(wrench['fy']).max():.3g} N, {np.abs(wrench['mz']).max():.3g} N m"


def test_the_joint_angle_servo_alone_fails_at_the_feet(joint_only, tmp_path, capsys):
    """The shipped design without its wrench loop (the 4 joint-angle loops alone) on the shipped scenario: it
    tracks, holds its gearbox torques and ZMP margin, but the soles' unregulated internal wrench lets a welded
    foot rotate, so verify exits 1 with only foot checks failing. Measured: the left sole's centre of pressure
    leaves it and its friction ratio reaches 0.72 of mu = 0.8 (0.21 with the loop: test_verify_cli; on the sway
    about the standing COM, before designs/ccub-dance-double.toml's offset_y, the left sole slid)."""
    folder, gains = joint_only
    report = tmp_path / "joint-only-report"
    rc = main(["verify", str(gains), "--scenario", str(scenario_copy(tmp_path, tracking_limits=False)),
               "--no-plots", "--report", str(report)])
    out = capsys.readouterr().out
    assert rc == 1, f"the joint-only servo's feet would not hold:\n{out}"
    failing = [line for line in out.splitlines() if line.strip().startswith("FAIL")]
    assert failing and all(line.split()[1].startswith("foot_") for line in failing), "\n".join(failing)
    assert "ok   zmp_margin" in out and "ok   rms_error[theta_r_knee]" in out, out
    assert "FAIL foot_rotation[l_sole]" in out, f"the unregulated left sole rotates:\n{out}"


def test_the_hunting_after_the_pattern_is_the_friction_cycle_the_describing_function_predicts(shipped, tmp_path):
    """Held at the pattern's final sample, both ankle-pitch motors hunt (Coulomb friction F_c = 3.6 N m at the joint
    against the loop; docs/patterns.md, "Why the ankle pitches hunt"). Predicted from the design model alone: the
    closed loop's response H from a torque on the two ankle-pitch motors to their velocities
    (command_disturbance_response, the torque written as the voltage R/K_t tau) crosses the negative real axis in
    the common mode (both motors, equal torques) and not for either motor alone; the relay's describing function
    4 F_c/(pi A) puts the cycle at that crossing. Against the simulated cycle's fundamental (the right motor's
    velocity over the last second of a 9 s run): within 25 % in frequency (measured 5.28 Hz predicted, 4.3-4.5 Hz
    simulated: the relay describes a motor that slides throughout, these stick 40-77 % of the period). The run plays
    the plain lever references (offset_sharing="lever"), on which this cycle was measured: with the references
    shared by load, this run's ankle-pitch motors came to rest after the pattern (98 and 100 % of the last second;
    `stable` then failed on the right knee), a chaotic outcome of the run, not of the loop H."""
    folder, gains = shipped
    target = load_target(gains, scenario_copy(tmp_path, "9 s"))
    ratio, resistance = 3.28, 1.38  # |K_t| at the joint [N m/A] (RBE-01210 B through 100:1), winding [ohm]
    drives = {d.name: d for d in nonlinear_plant(target.model, Scenario.from_definition(
        target.verify.scenarios[0]).nonlinearities, step=target.controller.Ts).drives}
    law = drives["r_ankle_pitch"]
    assert law.coulomb_torque == pytest.approx(3.6, rel=1e-6) and abs(law.torque_constant) == pytest.approx(ratio)
    assert law.resistance == pytest.approx(resistance)
    f = np.linspace(0.5, 30.0, 600)
    h = command_disturbance_response(target.model, target.controller, ["V_r_ankle_pitch", "V_l_ankle_pitch"],
                                     ["theta_m_r_ankle_pitch_dot", "theta_m_l_ankle_pitch_dot"], 2 * np.pi * f)
    h = h * resistance / law.torque_constant  # per N m of motor torque in the sense of the motor's motion

    def negative_real_crossings(x):
        k = np.nonzero((np.diff(np.sign(x.imag)) != 0) & (x.real[:-1] < 0))[0]
        return f[k]

    assert negative_real_crossings(h[:, 0, 0]).size == 0 and negative_real_crossings(h[:, 1, 1]).size == 0
    common = negative_real_crossings(h[:, 0, 0] + h[:, 0, 1])
    assert common.size == 1, f"the common mode crosses the negative real axis once: {common}"
    predicted = float(common[0])

    definition = target.verify.scenarios[0]
    played = definition.trajectory
    lever = planned_closing_wrench(played, target.model, foot=FootGeometry(), offset_sharing="lever")
    names = [f"l_sole_{c}" for c in WRENCH]
    played = replace(played, wrenches=lever[:, [names.index(o) for o in played.wrench_outputs]])
    run = run_scenario(target.model, target.controller, replace(definition, trajectory=played), linear=False)
    tr = run.trajectory
    t = np.asarray(tr.time)
    late = t >= t[-1] - 1.0
    v = np.asarray(tr["theta_m_r_ankle_pitch_dot"])[late]
    spectrum = np.abs(np.fft.rfft((v - v.mean()) * np.hanning(v.size), 8192))
    freq = np.fft.rfftfreq(8192, float(t[1] - t[0]))
    simulated = float(freq[1 + np.argmax(spectrum[1:])])
    assert np.mean(v == 0.0) > 0.2, "the motor sticks for part of the cycle (stick-slip)"
    assert abs(simulated - predicted) < 0.25 * predicted, f"simulated {simulated:.3g} Hz, predicted {predicted:.3g} Hz"



def _fore_aft_margin(wrench: np.ndarray) -> np.ndarray:
    """The centre of pressure's distance [m] inside the cCub sole's toe and heel (0.14 m long, centre 2 cm ahead)."""
    x = -wrench[:, 4] / wrench[:, 2]
    return np.minimum(0.09 - x, x + 0.05)


def test_the_references_keep_the_lighter_soles_centre_of_pressure_nearer_its_centre(shipped, tmp_path):
    """The wrench loop's planned references over the whole 7 s pattern (as verify plays them): the ZMP's fore-aft
    offset is shared so both soles resist the same tipping moment (compliantctl.verify.wrench_reference.
    equalise_tipping_capacity), so the left sole, the lighter (about 38 % of the weight at the fore-aft reversals),
    is aimed nearer its centre than the lever rule aims it. The played path runs up to 37 mm ahead of the soles'
    centre line (the pattern's 0-40 mm path starts from the operating point's standing ZMP, itself at the
    centres); by the lever rule the left sole's planned centre of pressure came within 32.6 mm of its toe at the
    reversals, where the ankle pitches' friction jolts it by up to 2.2 N m (docs/contact.md, "The whole
    pattern"). 65 ms after the exit's reversal (t = 4.19 s, where the left sole tipped in 6 of 15 runs with the
    offset shared by load) the capacity rule aims it 11.7 mm ahead of its centre, the share by load 18.7 mm.
    Judged after the reference's blend from the operating point's split (BLEND_TIME). Bounds: >= 44 mm inside
    toe and heel (measured 46.1 mm), the plain lever rule's < 35 mm, and at 4.19 s at least 5 mm nearer the
    centre than shared by load."""
    folder, gains = shipped
    target = load_target(gains, scenario_copy(tmp_path, "9 s"))
    model = target.model
    trajectory = target.verify.scenarios[0].trajectory
    lam0 = np.asarray(model.operating_point.closing_wrench)
    assert trajectory.wrench_outputs == tuple(f"l_sole_{c}" for c in WRENCH), trajectory.wrench_outputs
    aimed = np.asarray(trajectory.wrenches) + lam0
    lever, by_load = (planned_closing_wrench(trajectory, model, foot=FootGeometry(), offset_sharing=sharing) + lam0
                      for sharing in ("lever", "load"))
    np.testing.assert_allclose(aimed[:, :3], lever[:, :3], atol=1e-9, err_msg="the same forces: only the moments move")
    time = np.asarray(trajectory.time) - float(trajectory.time[0])
    after = time >= BLEND_TIME
    margin_aimed, margin_lever = (float(_fore_aft_margin(w[after]).min()) for w in (aimed, lever))
    assert margin_lever < 0.035, f"the lever rule aims the left sole near its front edge: {margin_lever * 1e3:.3g} mm"
    assert margin_aimed >= 0.044, f"the capacity rule aims it nearer its centre: {margin_aimed * 1e3:.3g} mm"
    k = int(np.argmin(np.abs(time - 4.19)))
    ahead = {name: float(-w[k, 4] / w[k, 2] - 0.02) for name, w in (("capacity", aimed), ("load", by_load))}
    assert ahead["capacity"] <= ahead["load"] - 0.005, f"at 4.19 s ahead of the centre [m]: {ahead}"
