"""The shipped iCub-legs designs: ``compliantctl design`` and a verification run of each.

Each design is made with the CLI from its file; then the scenario of its ``-verify.toml`` that
the stable check's ratio alone failed (the push whose residual rings within one encoder count,
see the scenario files) runs on the full nonlinear plant with every effect. Checked against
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
                                                  ("icub-legs-double-support", "hip-push")],
                         ids=["single", "double"])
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
    failed = [f"{c.name}: {c.reason}" for c in run.verdict.failures]
    assert run.verdict.passed, f"{design} / {scenario} fails:\n" + "\n".join(failed)
    st = run.metrics.stability
    assert st.bounded and st.decaying, f"{design} / {scenario}: {st}"
    # the states that pass on the encoder floor only: within 2 counts of the joint encoder
    t = np.asarray(run.trajectory.time)
    late = t >= t[-1] - 0.25 * (t[-1] - 0.15)
    for name in st.floored:
        x = np.asarray(run.trajectory[name])
        residual = float(np.max(np.abs(x[late] - np.mean(x[late]))))
        assert residual <= 2 * JOINT_QUANTUM, \
            f"{name} rests {residual:.3g} rad from its mean, more than 2 joint-encoder counts"
