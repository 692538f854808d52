"""The shipped iCub-legs designs: ``compliantctl design`` and a verification run of each.

Each design is made with the CLI from its file; then the scenario of its ``-verify.toml`` that
the stable check's ratio alone failed (the push whose residual rings within one encoder count,
see the scenario files) runs on the full nonlinear plant with every effect, and so does the
double support's COM shift, whose welded soles hold only because its reference is a ramp: the
same shift as a step still fails at the feet (the left sole would lift). Checked against
the scenario's own spec and against the encoder quantum 2π/16384 written out here. The full
``compliantctl verify`` of both files (every scenario, with the linear runs) is slower than a
test should be; its margins are in the scenario files' comments.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import compliantctl
from compliantctl.cli.main import main
from compliantctl.verifier import load_target
from compliantctl.verify.runner import run_scenario

pytest.importorskip("icub_models")  # the legs extra; in the test extra, so CI runs these

REPO = Path(__file__).resolve().parents[1]
#: the 14-bit joint encoder of the scenarios [rad]
JOINT_QUANTUM = 2 * math.pi / 16384


@pytest.mark.parametrize(("design", "scenario"), [("icub-legs-single-support", "swing-hip-push"),
                                                  ("icub-legs-double-support", "hip-push"),
                                                  ("icub-legs-double-support", "com-shift")],
                         ids=["single", "double", "double-com-shift"])
def test_icub_design_passes_its_push_on_the_nonlinear_plant(design, scenario, tmp_path, capsys):
    gains_path = tmp_path / f"{design}.json"
    assert main(["design", str(REPO / "designs" / f"{design}.toml"), "-o", str(gains_path)]) == 0, \
        f"design {design} failed:\n{capsys.readouterr().err}"
    gains = compliantctl.load_gains(gains_path)
    assert gains.spectral_radius < 1, f"{design}: closed-loop spectral radius {gains.spectral_radius}"
    target = load_target(gains_path, REPO / "designs" / f"{design}-verify.toml")
    definition = next(d for d in target.verify.scenarios if d.name == scenario)
    assert dict(definition.nonlinear) == {"preset": "all"}, \
        f"{design}: the scenario runs every nonlinear effect, got {definition.nonlinear}"
    assert dict(definition.sensors) == {"motor_encoder_counts": 16384, "joint_encoder_counts": 16384}, \
        f"{design}: the 14-bit encoders the design assumes, got {definition.sensors}"
    run = run_scenario(target.model, target.controller, definition, linear=False)
    if design.endswith("double-support"):
        # the double-support operating point's least-‖τ‖ split twists the soles by more than friction over
        # them holds (±24 N m at rest; docs/contact.md, "The yaw moment"): they spin from the start, by
        # micro-slips (the turn that relieves the twist through the stiff chain: micrometres at the rim over
        # the run) the scenario file's max_spin_slip (0.1 mm) accepts
        for foot in run.metrics.foot_contact.feet:
            assert foot.events and foot.events[0].kind == "spin" and foot.events[0].time == 0.0, foot.events
            assert 0 < foot.spin_slip_rim_path < 2e-5, f"{foot.foot}: {foot.spin_slip_rim_path} m"
        spins = [c for c in run.verdict.checks if c.name.startswith("foot_spin[")]
        assert len(spins) == 2 and all(c.passed and "accepts" in c.reason for c in spins), spins
    failed = [f"{c.name}: {c.reason}" for c in run.verdict.failures]
    assert not failed, f"{design} / {scenario} fails:\n" + "\n".join(failed)
    st = run.metrics.stability
    assert st.bounded and st.decaying, f"{design} / {scenario}: {st}"
    # the states that pass on the encoder floor only: within 2 counts of the joint encoder
    t = np.asarray(run.trajectory.time)
    last = max([p.start + p.width for p in definition.pulses] + [r.end for r in definition.ramps])
    late = t >= t[-1] - 0.25 * (t[-1] - last)  # the stable check's last window
    for name in st.floored:
        x = np.asarray(run.trajectory[name])
        residual = float(np.max(np.abs(x[late] - np.mean(x[late]))))
        assert residual <= 2 * JOINT_QUANTUM, \
            f"{name} rests {residual:.3g} rad from its mean, more than 2 joint-encoder counts"


def test_icub_double_support_com_step_still_fails_at_the_feet(tmp_path, capsys):
    """The shipped com-shift with its 1 s ramp replaced by the 2 mm step it used to be: the LQR drives
    both hip rolls hard within 10 ms and the closed chain can balance that only by pulling the left
    sole down, so the left foot would lift just after the step (t = 0.05 s) and only the foot checks
    fail: the ramp is what mends the scenario, not a changed check."""
    from dataclasses import replace
    from compliantctl.verify.scenarios.definition import StepReference
    design = "icub-legs-double-support"
    gains_path = tmp_path / f"{design}.json"
    assert main(["design", str(REPO / "designs" / f"{design}.toml"), "-o", str(gains_path)]) == 0, \
        capsys.readouterr().err
    target = load_target(gains_path, REPO / "designs" / f"{design}-verify.toml")
    shift = next(d for d in target.verify.scenarios if d.name == "com-shift")
    (ramp,) = shift.ramps
    step = replace(shift, ramps=(), steps=(StepReference(output=ramp.output, amplitude=ramp.amplitude,
                                                         time=ramp.start),))
    run = run_scenario(target.model, target.controller, step, linear=False)
    failed = sorted(c.name for c in run.verdict.failures)
    assert failed and all(name.startswith("foot_") for name in failed), f"only the feet fail: {failed}"
    left = {f.foot: f for f in run.metrics.foot_contact.feet}["l_sole"]
    lifts = [e for e in left.events if e.kind == "lift_off"]
    assert lifts and ramp.start < lifts[0].time < ramp.start + 0.02, f"l_sole lifts right after the step: {left.events}"
    assert left.min_normal_force < -50.0, f"the weld pulls l_sole by only {-left.min_normal_force:.3g} N"
