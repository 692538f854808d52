"""A sweep run that draws a spring's values registers them and builds none of its expressions again.

The values-only pass (``ParameterPack(symbolic=False)``) registers a spring's values first
and takes its expressions (and the end-of-step projection's) from a group keyed by the
structure alone, so a drawn cable stiffness (a new series curve, operating deflection and
tangent stiffness for its spring) costs the registrations only. The runs stay equal bit for
bit to the rebuilt ones (``tests/test_sweep_values_only.py``, cable-stiffness case).
"""

from __future__ import annotations

from pathlib import Path

import pytest

from compliantctl.cli.main import main
from compliantctl.verify.engine import dynamics
from compliantctl.verify.engine.dynamics import ParameterPack
from compliantctl.verify.sweep import SerialExecutor, run_sweep

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def waist_target(tmp_path_factory):
    from compliantctl.verifier import load_target
    out = tmp_path_factory.mktemp("waist") / "waist-gains.json"
    assert main(["design", str(ROOT / "designs" / "waist-lqg.toml"), "-o", str(out)]) == 0, "waist design"
    return load_target(out, ROOT / "designs" / "waist-lqg-verify.toml")


def test_a_sweep_over_cable_stiffnesses_builds_no_spring_expression_after_its_first_run(waist_target, monkeypatch):
    # was: every run whose draw changed a spring ran the spring's whole law again on placeholders
    from compliantctl.verify.scenarios.sweep_spec import SweepSpec, Uncertainty
    spec = SweepSpec(method="monte_carlo", runs=1, seed=8, min_pass_rate=0.5, scenarios=("pitch-step",),
                     parameters=tuple(Uncertainty(path=p, distribution="uniform", low=0.9, high=1.1)
                                      for p in ("actuator1.cable_stiffness", "actuator3.cable_stiffness")))
    run_sweep(waist_target, spec, executor=SerialExecutor(), progress=False)  # the groups' first build
    laws, registered = [], []
    real_law, real_scalar = dynamics.gap_curve_torque, ParameterPack.scalar

    def counting_law(*args, **kwargs):
        laws.append(1)
        return real_law(*args, **kwargs)

    def counting_scalar(self, name, value):
        if not self.symbolic and name.startswith("spring") and name.endswith("_x0"):
            registered.append(name)
        return real_scalar(self, name, value)
    monkeypatch.setattr(dynamics, "gap_curve_torque", counting_law)
    monkeypatch.setattr(ParameterPack, "scalar", counting_scalar)
    from dataclasses import replace
    result = run_sweep(waist_target, replace(spec, runs=3, seed=9), executor=SerialExecutor(), progress=False)
    assert all(r.worst_check != "error" for r in result.runs), result.summary_text()
    assert len(registered) >= 3, f"the drawn springs' values are registered at every run: {registered}"
    assert laws == [], f"{len(laws)} spring laws built again on placeholders in 3 runs"
