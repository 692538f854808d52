"""Continuous limits in verification (issue 17): RMS winding current against the continuous
current, time-averaged gearbox torque against the catalog's average (or rated) torque.

Closed forms: over whole periods of A sin(ωt), RMS = A/√2 and mean |x| = 2A/π. The shipped
knee's run is checked against the same integrals computed here from its trajectory, and its
limits against the catalog values of Table 2.3/2.4 (CSD-17: 27 N m average, 16 N m rated;
RBE-01211 winding B: 3.63 A continuous stall current)."""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from compliantctl.cli.main import main
from compliantctl.io.catalog_file import default_catalog
from compliantctl.parts.drive import reflect
from compliantctl.verify.checks.metrics import (AverageTorqueMetrics, RmsCurrentMetrics, ScenarioMetrics,
                                                StabilityMetrics, judge, mean_absolute_value, rms_value)
from compliantctl.verify.checks.report import summary_markdown
from compliantctl.verify.scenarios.definition import VerifySpec

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.parametrize("periods", [1, 3, 7])
def test_rms_and_mean_absolute_of_a_sinusoid(periods):
    amplitude, f = 2.5, 4.0
    t = np.linspace(0.0, periods / f, 4000 * periods + 1)
    x = amplitude * np.sin(2 * np.pi * f * t + 0.3)
    # trapezoidal rule on a periodic integrand over whole periods: exact for sin² up to rounding;
    # |sin| has kinks, error O(h²) ~ 1e-7 relative here
    assert rms_value(t, x) == pytest.approx(amplitude / math.sqrt(2), rel=1e-9), "RMS of A sin = A/sqrt(2)"
    assert mean_absolute_value(t, x) == pytest.approx(2 * amplitude / math.pi, rel=1e-6), "mean |A sin| = 2A/pi"


def test_rms_and_mean_absolute_weight_time_not_samples():
    # 1 over [0, 1] then 3 over [1, 1.1], sampled unevenly: a sample mean would count 3 as often as 1
    t = np.array([0.0, 0.5, 1.0, 1.0 + 1e-12, 1.05, 1.1])
    x = np.array([1.0, 1.0, 1.0, -3.0, -3.0, -3.0])
    expected_sq = (1.0 * 1.0 + 9.0 * 0.1) / 1.1
    assert rms_value(t, x) == pytest.approx(math.sqrt(expected_sq), rel=1e-9), "time-weighted RMS"
    assert mean_absolute_value(t, x) == pytest.approx((1.0 + 0.3) / 1.1, rel=1e-9), "time-weighted mean |x|"


def _metrics(rms_limit=3.63, average_limit=27.0):
    rms, average = 4.0, 10.0
    return ScenarioMetrics(
        scenario="s", duration=1.0, stability=StabilityMetrics(True, True, "x", 0.1),
        rms_currents=(RmsCurrentMetrics(drive="m", rms=rms, limit=rms_limit, limit_name="continuous_stall_current",
                                        fraction=rms / rms_limit if math.isfinite(rms_limit) else math.nan),),
        average_torques=(AverageTorqueMetrics(spring="gear", drive="m", average=average, limit=average_limit,
                                              limit_name="average",
                                              fraction=average / average_limit if math.isfinite(average_limit)
                                              else math.nan),))


def test_judge_rms_current_and_average_torque():
    v = judge(_metrics(), VerifySpec())
    by_name = {c.name: c for c in v.checks}
    assert not by_name["rms_current[m]"].passed, "4 A RMS over 3.63 A continuous fails by default"
    assert by_name["rms_current[m]"].value == pytest.approx(4.0 / 3.63), "fraction of the continuous current"
    assert by_name["average_torque[gear]"].passed, "10 N m average under 27 N m passes"
    assert "3.63 A" in by_name["rms_current[m]"].reason and "continuous_stall_current" in by_name["rms_current[m]"].reason
    assert not v.passed and v.skipped == (), "nothing skipped when the catalog gives both limits"
    off = judge(_metrics(), VerifySpec(max_rms_current_fraction=None, max_average_torque_fraction=None))
    assert [c.name for c in off.checks] == ["stable"], "switched off: no continuous checks"


def test_missing_catalog_limit_is_skipped_and_reported():
    v = judge(_metrics(rms_limit=math.inf, average_limit=math.inf), VerifySpec())
    assert v.passed, "a check the catalog cannot support does not fail the run"
    assert [c.name for c in v.checks] == ["stable"], "no continuous check without catalog values"
    assert [c.name for c in v.skipped] == ["rms_current[m]", "average_torque[gear]"], "both listed as skipped"
    assert all("skipped: the catalog gives no" in c.reason for c in v.skipped), [c.reason for c in v.skipped]

    run = SimpleNamespace(definition=SimpleNamespace(name="s", description="", parameter_changes=()),
                          verdict=v, passed=v.passed)
    target = SimpleNamespace(gain_file="g.json", model=SimpleNamespace(name="p"), scenario_origin="f.toml", notes=())
    result = SimpleNamespace(runs=(run,), passed=True, target=target)
    text = summary_markdown(result, None, {})
    assert "| rms_current[m] |  | 1 | skipped | skipped: the catalog gives no continuous current" in text, text


def test_continuous_current_comes_from_the_catalog_winding():
    cat = default_catalog()
    gear = cat.gearbox("CSD-17-100-2A-GR")
    rbe = reflect("m", cat.motor("RBE-01211"), "B", gear, 100.0)
    assert rbe.continuous_current == (pytest.approx(3.63), "continuous_stall_current"), "RBE-01211 B, Table 2.4"
    ec = reflect("m", cat.motor("EC-45-flat-50W"), "24V", gear, 100.0)
    assert ec.continuous_current == (pytest.approx(2.52), "rated_current"), "maxon gives only the rated current"


def test_spec_reader_takes_the_new_thresholds():
    from compliantctl.errors import ScenarioError
    from compliantctl.io.scenario_file import parse_verify_table
    table = parse_verify_table({"spec": {"max_rms_current_fraction": "80 %", "max_average_torque_fraction": False,
                                         "average_torque_limit": "rated"},
                                "scenario": [{"name": "hold", "duration": "0.1 s"}]}, "f.toml")
    spec = table.scenarios[0].spec
    assert spec.max_rms_current_fraction == pytest.approx(0.8) and spec.max_average_torque_fraction is None
    assert spec.average_torque_limit == "rated"
    assert VerifySpec().max_rms_current_fraction == 1.0 and VerifySpec().average_torque_limit == "average"
    with pytest.raises(ScenarioError, match="average_torque_limit"):
        parse_verify_table({"spec": {"average_torque_limit": "typical"}, "scenario": [{"name": "hold"}]}, "f.toml")


@pytest.fixture(scope="module")
def knee_step(tmp_path_factory):
    from compliantctl.verifier import load_target
    from compliantctl.verify.runner import verify_target
    out = tmp_path_factory.mktemp("knee") / "knee-gains.json"
    assert main(["design", str(ROOT / "designs" / "ccub-knee-servo.toml"), "-o", str(out)]) == 0, "knee design"
    target = load_target(out)
    step = target.verify.scenario("step")
    target = replace(target, verify=replace(target.verify, scenarios=(step,)))
    return verify_target(target).runs[0]


def test_shipped_knee_checks_continuous_limits_and_passes(knee_step):
    run = knee_step
    t = np.asarray(run.trajectory.time, float)
    (rc,) = run.metrics.rms_currents
    i = np.asarray(run.trajectory["i_m_total"], float)
    hand = math.sqrt(float(np.sum(0.5 * (i[1:] ** 2 + i[:-1] ** 2) * np.diff(t))) / (t[-1] - t[0]))
    assert rc.rms == pytest.approx(hand, rel=1e-12), "RMS of the winding current (holding current included)"
    assert rc.rms <= float(np.max(np.abs(i))), "RMS is at most the peak"
    assert (rc.limit, rc.limit_name) == (pytest.approx(3.63), "continuous_stall_current"), "RBE-01211 B"
    (at,) = run.metrics.average_torques
    tau = np.abs(np.asarray(run.trajectory["tau_gear_total"], float))
    hand = float(np.sum(0.5 * (tau[1:] + tau[:-1]) * np.diff(t))) / (t[-1] - t[0])
    assert at.average == pytest.approx(hand, rel=1e-12), "time average of |tau| of the gearbox spring"
    assert (at.limit, at.limit_name) == (pytest.approx(27.0), "average"), "CSD-17 limit for average torque"
    names = {c.name: c for c in run.verdict.checks}
    assert names["rms_current[m]"].passed and names["average_torque[gear]"].passed, run.verdict.checks
    assert run.passed, [c.reason for c in run.verdict.failures]


# ---------------------------------------------------------------------- peak limits missing
def _peak_metrics(torque_limit, current_limit):
    from compliantctl.verify.checks.metrics import CurrentMetrics, TorqueMetrics
    peak_torque, peak_current = 40.0, 12.0
    return ScenarioMetrics(
        scenario="s", duration=1.0, stability=StabilityMetrics(True, True, "x", 0.1),
        torques=(TorqueMetrics(spring="gear", drive="m", peak=peak_torque, limit=torque_limit, limit_name="peak",
                               fraction=peak_torque / torque_limit if math.isfinite(torque_limit) else math.nan),),
        currents=(CurrentMetrics(drive="m", peak=peak_current, limit=current_limit,
                                 fraction=peak_current / current_limit if math.isfinite(current_limit) else math.nan),))


def test_peak_checks_without_catalog_limits_are_skipped_and_reported():
    v = judge(_peak_metrics(math.inf, math.inf), VerifySpec())
    assert [c.name for c in v.checks] == ["stable"], "no peak check is judged without its catalog limit"
    assert [c.name for c in v.skipped] == ["torque[gear]", "current[m]"], "both peak checks listed as skipped"
    assert "no peak_torque for the gearbox of drive m" in v.skipped[0].reason, v.skipped[0].reason
    assert "no peak current is known for drive m" in v.skipped[1].reason, v.skipped[1].reason
    assert "40 N*m" in v.skipped[0].reason and "12 A" in v.skipped[1].reason, "the measured peaks are reported"
    with_limits = judge(_peak_metrics(55.0, 10.6), VerifySpec())
    names = {c.name: c for c in with_limits.checks}
    assert names["torque[gear]"].passed and names["torque[gear]"].value == pytest.approx(40 / 55), "40 of 55 N*m"
    assert not names["current[m]"].passed and names["current[m]"].value == pytest.approx(12 / 10.6), "12 of 10.6 A"
    assert with_limits.skipped == (), "nothing skipped when the catalog gives the limits"
    off = judge(_peak_metrics(math.inf, math.inf), VerifySpec(max_torque_fraction=None, max_current_fraction=None))
    assert off.skipped == (), "a check switched off is neither judged nor listed"


def test_peak_fraction_is_nan_without_a_limit_in_the_run_metrics():
    """scenario_metrics gives nan (not 0, which passed silently) for a drive without a peak current."""
    from compliantctl.io.plant_file import load_plant
    from compliantctl.verify.checks.metrics import scenario_metrics
    from compliantctl.verify.scenarios.definition import ScenarioDefinition
    model = load_plant(ROOT / "docs" / "reference" / "examples" / "plant-cable_drive_reduced.toml")
    t = np.linspace(0.0, 0.1, 11)

    class Signals(dict):  # a trajectory's interface: signals by name, and the time
        time = t
    signals = Signals({name: np.zeros_like(t) for name in model.state_names})
    signals.update({name: 0.5 * np.ones_like(t) for name in model.current_names})  # 0.5 A held
    signals.update({sp.output_name: np.ones_like(t) for sp in model.springs})
    m = scenario_metrics(signals, model, ScenarioDefinition(name="s", duration=0.1), torque_limit="peak")
    (current,) = m.currents
    assert math.isinf(current.limit) and math.isnan(current.fraction), "an explicit drive has no peak current"
    v = judge(m, VerifySpec())
    assert [c.name for c in v.skipped][:1] == ["current[m]"], f"reported as skipped: {v.skipped}"


def test_cli_reports_peak_checks_skipped_without_catalog_peaks(tmp_path, capsys):
    """A knee whose user catalog gives no peak torque or current: `verify` prints, reports and records the skips."""
    import json
    import re as _re
    text = (ROOT / "docs" / "reference" / "examples" / "catalog-user.toml").read_text(encoding="utf-8")
    text = _re.sub(r"(?m)^peak_(torque|current) = .*\n", "", text)  # a datasheet without peak values
    (tmp_path / "parts.toml").write_text(text, encoding="utf-8")
    plant = (ROOT / "plants" / "ccub-knee.toml").read_text(encoding="utf-8")
    plant = plant.replace('motor = "RBE-01211"', 'motor = "MY-RBE-01211"').replace(
        'gearbox = "CSD-17-100-2A-GR"', 'gearbox = "MY-CSD-17"').replace(
        'builder = "single_drive"', 'builder = "single_drive"\ncatalog = "parts.toml"')
    (tmp_path / "plants").mkdir()
    (tmp_path / "plants" / "parts.toml").write_text(text, encoding="utf-8")
    (tmp_path / "plants" / "knee.toml").write_text(plant, encoding="utf-8")
    design = (ROOT / "designs" / "ccub-knee-servo.toml").read_text(encoding="utf-8")
    design = design.replace('plant = "../plants/ccub-knee.toml"', 'plant = "plants/knee.toml"')
    design = _re.sub(r'(?m)^path = .*$', 'path = "knee-gains.json"', design)
    (tmp_path / "knee.toml").write_text(design, encoding="utf-8")
    (tmp_path / "knee-verify.toml").write_text(
        'schema = "compliantctl-verify/1"\n[verify]\nduration = "0.3 s"\n[[verify.scenario]]\nname = "step"\n'
        'step = [{ output = "theta_L", amplitude = "0.02 rad", time = "0.05 s" }]\n', encoding="utf-8")
    assert main(["design", str(tmp_path / "knee.toml")]) == 0, capsys.readouterr().err
    capsys.readouterr()
    code = main(["verify", str(tmp_path / "knee-gains.json"), "--report", str(tmp_path / "report"), "--no-plots"])
    out = capsys.readouterr().out
    assert code == 0, out
    assert "skip torque[gear]: skipped: the catalog gives no peak_torque for the gearbox of drive m" in out, out
    assert "skip current[m]: skipped: no peak current is known for drive m" in out, out
    doc = json.loads((tmp_path / "report" / "metrics.json").read_text())
    (run,) = doc["scenarios"]
    assert [c["name"] for c in run["skipped"]] == ["torque[gear]", "current[m]"], run["skipped"]
    assert run["metrics"]["torques"][0]["fraction"] == "nan", "no fraction without a limit (was 0.0: passed)"
    assert "| torque[gear] |  | 1 | skipped |" in (tmp_path / "report" / "summary.md").read_text(), "report table"
