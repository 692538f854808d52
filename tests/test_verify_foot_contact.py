"""Would the welded feet have held? (compliantctl.verify.checks.foot_contact, issue 13).

Independent sources: statics by hand (a standing robot's ground force is its weight, its centre
of pressure the COM's projection), the operating point's closing wrench (the legs room's static
split), Pinocchio's constrained dynamics with both soles as 6-D contacts (a second algorithm for
the double-support split), and wrench series whose crossing times follow from a linear ramp.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("pinocchio")

from compliantctl.cli.main import main
from compliantctl.contact import SolePolygon
from compliantctl.io.plant_file import load_plant
from compliantctl.legs.nonlinear import LegsDynamics
from compliantctl.legs.support import welded_configuration
from compliantctl.verify.checks.foot_contact import (FootContactMetrics, foot_contact, foot_contact_metrics,
                                                     sole_wrenches)
from compliantctl.verify.checks.metrics import (ScenarioMetrics, StabilityMetrics, foot_contact_checks, judge,
                                                to_jsonable)
from compliantctl.verify.scenarios.definition import VerifySpec

ROOT = Path(__file__).resolve().parents[1]
G = 9.81
#: the cCub sole of the pattern files: 0.14 m x 0.07 m, centre 0.02 m ahead of the sole frame
SOLE = SolePolygon.rectangle(0.14, 0.07, center_offset=0.02, name="r_sole")


class _Standing:
    """A run that holds the operating point: every joint deviation zero, springs at their operating torques."""

    def __init__(self, model, n=5, ts=1e-3):
        self.time = np.arange(n) * ts
        self._signals = {f"theta_{j}": np.zeros(n) for j in model.joint_names}
        held = dict(zip((a.joint for a in model.params.actuators), model.operating_point.motor_torques))
        for sp in model.springs:
            self._signals[f"{sp.output_name}_total"] = np.full(n, held[sp.name])
            self._signals[f"delta_{sp.name}"] = np.zeros(n)

    def __contains__(self, name):
        return name in self._signals

    def __getitem__(self, name):
        return self._signals[name]


@pytest.fixture(scope="module")
def single_legs():
    return load_plant(ROOT / "plants" / "ccub-legs.toml")


@pytest.fixture(scope="module")
def double_legs():
    return load_plant(ROOT / "plants" / "ccub-legs-double.toml")


def _weight(model):
    return model.params.engine().total_mass * G


# ---------------------------------------------------------------------- standing: statics by hand
def test_standing_on_one_foot_the_sole_carries_the_weight_at_the_com_projection(single_legs):
    fc = foot_contact_metrics(_Standing(single_legs), single_legs, mu=0.8)
    (r,) = fc.feet
    assert r.foot == "r_sole" and not r.events, f"a standing robot comes loose: {r.events}"
    assert r.min_normal_force == pytest.approx(_weight(single_legs), rel=1e-9), "normal force is not the weight"
    assert r.peak_friction_ratio == pytest.approx(0.0, abs=1e-9), "tangential force at rest"
    com = np.asarray(single_legs.operating_point.com)
    hand = float(np.min(SOLE.edge_distances(com[:2])))  # the CoP is the COM's projection
    assert r.min_cop_margin == pytest.approx(hand, abs=1e-9), f"CoP margin {r.min_cop_margin} vs COM's {hand}"
    checks = foot_contact_checks(fc)
    assert [c.name for c in checks] == ["foot_lift[r_sole]", "foot_rotation[r_sole]", "foot_slip[r_sole]",
                                        "foot_spin[r_sole]"]
    assert all(c.passed for c in checks), [c.reason for c in checks]


def test_standing_on_two_feet_the_split_is_the_operating_points_and_sums_to_the_weight(double_legs):
    fc = foot_contact_metrics(_Standing(double_legs), double_legs, mu=0.8)
    right, left = fc.feet
    assert (right.foot, left.foot) == ("r_sole", "l_sole")
    eng = double_legs.params.engine()
    op = double_legs.operating_point
    q = welded_configuration(eng, np.asarray(op.joint_angles), "r_sole")
    w = sole_wrenches(eng, q, np.zeros(eng.nv), np.zeros(eng.nv), double_legs.params.support,
                      joint_torques=op.joint_torques)
    np.testing.assert_allclose(np.concatenate(w.closing), op.closing_wrench, atol=1e-8,
                               err_msg="the closing sole's wrench differs from the operating point's static split")
    rot, pos = eng.frame_placement(q, "l_sole")
    f_left = rot @ w.closing[0]
    total_f = w.stance[0] + f_left
    total_m = w.stance[1] + rot @ w.closing[1] + np.cross(pos, f_left)
    np.testing.assert_allclose(total_f, [0.0, 0.0, _weight(double_legs)], atol=1e-8, err_msg="not the weight")
    com = np.asarray(op.com)
    np.testing.assert_allclose([-total_m[1] / total_f[2], total_m[0] / total_f[2]], com[:2], atol=1e-9,
                               err_msg="the centre of pressure of both soles is not the COM's projection")
    assert fc.split_residual < 1e-8, f"a static run's split has residual {fc.split_residual}"


def test_mu_below_the_standing_friction_ratio_slips_at_the_start(double_legs):
    """The operating point's split needs |f_t|/f_z = r on each sole: μ just below r slips, just above holds."""
    fc = foot_contact_metrics(_Standing(double_legs), double_legs, mu=0.8)
    for f in fc.feet:
        need = f.peak_friction_ratio
        assert 0 < need < 0.8, f"{f.foot}: standing needs a friction ratio {need}"
        below = foot_contact_metrics(_Standing(double_legs), double_legs, mu=need * 0.99)
        above = foot_contact_metrics(_Standing(double_legs), double_legs, mu=need * 1.01)
        slips = [e for g in below.feet if g.foot == f.foot for e in g.events if e.kind == "slip"]
        assert [(e.kind, e.time) for e in slips] == [("slip", 0.0)], slips
        assert not [e for g in above.feet if g.foot == f.foot for e in g.events if e.kind == "slip"]
        # the least-norm split's yaw moment (about 21.5 N m) is more than friction over the sole holds at
        # any of these mu (at most mu f_z sqrt(X^2 + Y^2) = 0.8 x 85 N x 0.078 m = 5.3 N m): the sole spins
        assert f.peak_yaw_moment > 0.8 * f.min_normal_force * np.hypot(0.07, 0.035)
        assert [e.kind for e in f.events] == ["spin"] and f.min_yaw_margin < 0


# ---------------------------------------------------------------------- the split: a second algorithm
def _two_contact_dynamics(engine, q, v, tau, frames):
    """Pinocchio's constrained forward dynamics with each sole a 6-D contact: a and each sole's λ (LOCAL)."""
    pin, m = engine.pin, engine.model
    d = m.createData()
    pin.framesForwardKinematics(m, d, q)
    models = pin.StdVec_RigidConstraintModel()
    for frame in frames:
        fid = m.getFrameId(frame)
        fr = m.frames[fid]
        models.append(pin.RigidConstraintModel(pin.ContactType.CONTACT_6D, m, fr.parentJoint, fr.placement, 0,
                                               d.oMf[fid], pin.LOCAL))
    datas = pin.StdVec_RigidConstraintData()
    for cm in models:
        datas.append(cm.createData())
    pin.initConstraintDynamics(m, d, models, datas)
    tau_full = np.zeros(engine.nv)
    tau_full[engine.idx_v] = tau
    a = np.array(pin.constraintDynamics(m, d, q, v, tau_full, models, datas, pin.ProximalSettings(1e-14, 0.0, 1)))
    lam = np.array(d.lambda_c)
    return a, lam[:6], lam[6:12]


def test_double_support_split_equals_pinocchios_two_contact_multipliers(double_legs):
    params, op = double_legs.params, double_legs.operating_point
    eng = params.engine()
    kin = LegsDynamics(replace(params, electrical="torque"))
    ind = tuple(params.joint_names.index(j) for j in double_legs.independent_joints)
    rng = np.random.default_rng(13)
    q0 = welded_configuration(eng, np.asarray(op.joint_angles), "r_sole")
    target = eng.frame_placement(q0, "l_sole")
    guess = np.asarray(op.joint_angles, dtype=float).copy()
    guess[list(ind)] += rng.normal(0, 0.03, len(ind))
    theta = kin.close_chain(guess, ind, target)
    q = welded_configuration(eng, theta, "r_sole")
    jac = np.vstack([eng.frame_jacobian(q, "r_sole"), eng.frame_jacobian(q, "l_sole")])
    basis = np.linalg.svd(jac)[2][12:].T  # the velocities both soles allow (nv − 12 = 4)
    v = basis @ rng.normal(0, 0.5, basis.shape[1])
    tau = np.asarray(op.joint_torques) + rng.normal(0, 1.0, len(theta))
    a, lam_r, lam_l = _two_contact_dynamics(eng, q, v, tau, ("r_sole", "l_sole"))
    w = sole_wrenches(eng, q, v, a, params.support, joint_torques=tau)
    scale = np.max(np.abs(np.concatenate([lam_r, lam_l])))
    np.testing.assert_allclose(np.concatenate(w.closing), lam_l, atol=1e-7 * scale,
                               err_msg="closing sole: our split vs Pinocchio's multiplier")
    np.testing.assert_allclose(np.concatenate(w.stance), lam_r, atol=1e-7 * scale,
                               err_msg="stance sole: our split vs Pinocchio's multiplier")
    assert w.residual < 1e-7 * scale, f"a consistent motion's split has residual {w.residual}"


# ---------------------------------------------------------------------- events at known times
def _ramp(n=101, duration=1.0):
    return np.linspace(0.0, duration, n)


def test_a_centre_of_pressure_crossing_the_side_edge_is_a_rotation_at_the_crossing_time():
    """f_z = 100 N, m_x ramping so that the CoP y = m_x/f_z = 0.035 t/0.503 crosses the left edge
    y = 0.035 m at t = 0.503 s, between the samples 0.50 and 0.51 s."""
    t = _ramp()
    shift = 0.503  # crossing time [s]
    cop_y = 0.035 * t / shift
    force = np.column_stack([np.zeros_like(t), np.zeros_like(t), np.full_like(t, 100.0)])
    moment = np.column_stack([100.0 * cop_y, np.zeros_like(t), np.zeros_like(t)])
    f = foot_contact("r_sole", t, force, moment, SOLE, 0.8)
    (event,) = f.events
    assert event.kind == "rotation" and event.body == "r_sole"
    assert event.time == pytest.approx(shift, abs=1e-9), f"rotation at {event.time}, the CoP crosses at {shift}"
    left_edge = [i for i in range(4) if np.allclose(SOLE.vertices[i][1], 0.035)
                 and np.allclose(SOLE.vertices[(i + 1) % 4][1], 0.035)][0]
    assert f"edge {left_edge}" in event.detail, event.detail
    assert f.min_cop_margin == pytest.approx(0.035 - 0.035 / shift, abs=1e-12), "worst margin: the last sample's"
    metrics = ScenarioMetrics(scenario="s", duration=1.0, stability=StabilityMetrics(True, True, "", 0.0),
                              foot_contact=FootContactMetrics(friction_coefficient=0.8, split="constructed",
                                                              split_residual=0.0, feet=(f,), sole=()))
    checks = {c.name: c for c in judge(metrics, VerifySpec(stable=False)).checks}
    assert not checks["foot_rotation[r_sole]"].passed and checks["foot_lift[r_sole]"].passed \
        and checks["foot_slip[r_sole]"].passed
    assert "t = 0.5030 s: r_sole rotation" in checks["foot_rotation[r_sole]"].reason
    assert "beyond edge" in checks["foot_rotation[r_sole]"].reason
    doc = to_jsonable(metrics)
    assert doc["foot_contact"]["feet"][0]["events"][0]["kind"] == "rotation", "metrics.json lacks the event"
    off = judge(metrics, VerifySpec(stable=False, friction_coefficient=None)).checks
    assert not [c for c in off if c.name.startswith("foot_")], "friction_coefficient = None still judges the feet"


@pytest.mark.parametrize("mu, slip_time", [(0.3, 0.6), (0.45, 0.9), (0.6, None)], ids=["0.3", "0.45", "0.6"])
def test_slip_when_the_tangential_ratio_exceeds_mu(mu, slip_time):
    """f_z = 100 N, f_x ramping 0 → 50 N over 1 s: the ratio t/2 exceeds μ at t = 2 μ (none for μ ≥ 0.5)."""
    t = _ramp()
    force = np.column_stack([50.0 * t, np.zeros_like(t), np.full_like(t, 100.0)])
    moment = np.zeros_like(force)
    f = foot_contact("r_sole", t, force, moment, SOLE, mu)
    assert f.peak_friction_ratio == pytest.approx(0.5, rel=1e-12)
    if slip_time is None:
        assert not f.events, f.events
        return
    (event,) = f.events
    assert event.kind == "slip" and event.time == pytest.approx(slip_time, abs=1e-9)
    assert "exceeds mu f_z" in event.cause


def test_a_pull_on_the_sole_is_a_lift_off_when_the_normal_force_crosses_zero():
    t = _ramp()
    force = np.column_stack([np.zeros_like(t), np.zeros_like(t), 100.0 - 250.0 * t])  # zero at t = 0.4 s
    moment = np.zeros_like(force)
    f = foot_contact("l_sole", t, force, moment, SOLE, 0.8)
    assert [(e.kind, e.body) for e in f.events] == [("lift_off", "l_sole")]
    assert f.events[0].time == pytest.approx(0.4, abs=1e-9)
    assert f.min_normal_force == pytest.approx(-150.0)


# ---------------------------------------------------------------------- the scenario key
def test_a_negative_friction_coefficient_is_a_named_error_exit_2(tmp_path, capsys):
    gains = tmp_path / "gains.json"
    assert main(["design", str(ROOT / "designs" / "ccub-knee-servo.toml"), "-o", str(gains)]) == 0
    scen = tmp_path / "bad-mu.toml"
    scen.write_text('schema = "compliantctl-verify/1"\n[verify]\nduration = "0.1 s"\n[verify.spec]\n'
                    'friction_coefficient = -0.3\n[[verify.scenario]]\nname = "s"\n')
    capsys.readouterr()
    rc = main(["verify", str(gains), "--scenario", str(scen), "--no-plots", "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2, err
    assert str(scen) in err and "friction_coefficient" in err and "-0.3" in err and ">= 0" in err, err
    assert "Traceback" not in err


# ---------------------------------------------------------------------- a strong push, end to end
PUSH = """
schema = "compliantctl-verify/1"
[verify]
duration = "0.3 s"
seed = 5
nonlinear = "all"
[verify.spec]
stable = false
max_torque_fraction = false
max_current_fraction = false
max_rms_current_fraction = false
max_average_torque_fraction = false
min_zmp_margin = "0 m"
[[verify.scenario]]
name = "strong-push"
impact = [{ disturbance = "tau_L_r_hip_roll", amplitude = "30 N*m", start = "0.1 s", width = "50 ms" }]
"""


def test_a_strong_roll_push_on_one_foot_rotates_the_sole_about_its_side_edge(tmp_path):
    """30 N m at the stance hip for 50 ms: the sole would roll over its left edge (y = +0.035 m) when
    the push starts; on one foot the sole's centre of pressure is the multibody ZMP, so the rotation
    check's margin is the ZMP check's (walking.reference.inside_polygon, a second distance)."""
    from compliantctl.verifier import load_target
    from compliantctl.verify.runner import run_scenario
    gains = tmp_path / "gains.json"
    assert main(["design", str(ROOT / "designs" / "ccub-legs-single-support.toml"), "-o", str(gains)]) == 0
    scen = tmp_path / "push.toml"
    scen.write_text(PUSH)
    target = load_target(gains, scen)
    run = run_scenario(target.model, target.controller, target.verify.scenarios[0], linear=False)
    checks = {c.name: c for c in run.verdict.checks}
    assert not checks["foot_rotation[r_sole]"].passed and checks["foot_lift[r_sole]"].passed
    (r,) = run.metrics.foot_contact.feet
    # the sole turns about its normal as the push starts (its centre of pressure near the edge leaves friction
    # little lever against the push's yaw reaction), then rolls over its left edge
    first = next(e for e in r.events if e.kind == "rotation")
    assert first.body == "r_sole", first
    assert all(e.time >= 0.0995 for e in r.events), r.events
    assert "(+0.09, +0.035)-(-0.05, +0.035)" in first.detail, f"not the left edge: {first.detail}"
    assert 0.1 < first.time <= 0.101, f"the sole rotates at {first.time} s; the push starts at 0.1 s"
    zmp = run.metrics.zmp
    assert r.min_cop_margin == pytest.approx(zmp.min_margin, abs=1e-9), "CoP margin vs the ZMP check's"
    assert r.min_cop_margin_time == pytest.approx(zmp.time, abs=1e-12)


def test_a_diverged_legs_run_fails_its_contact_checks_instead_of_raising(double_legs):
    """A run whose joint angles turn NaN has no motion to rebuild: rebuilding it raised (LinAlgError, exit 3);
    the metrics now name the time it diverged and the verdict fails the ZMP and foot checks as not judged."""
    from compliantctl.verify.checks.metrics import divergence_time
    run = _Standing(double_legs, n=6)
    assert divergence_time(run, double_legs) is None
    run._signals["theta_r_knee"] = np.array([0.0, 0.0, 0.0, np.nan, np.inf, np.nan])
    assert divergence_time(run, double_legs) == pytest.approx(3e-3), "the first non-finite sample's time"
    metrics = ScenarioMetrics(scenario="s", duration=1.0, stability=StabilityMetrics(True, True, "", 0.0),
                              contact_unjudged="the run diverged (joint angles not finite from t = 0.0030 s)")
    checks = {c.name: c for c in judge(metrics, VerifySpec(stable=False, min_zmp_margin=0.005)).checks}
    assert not checks["zmp_margin"].passed and not checks["foot_contact"].passed, checks
    assert "0.0030 s" in checks["foot_contact"].reason
    assert "contact_unjudged" in to_jsonable(metrics), "metrics.json says why the feet were not judged"
