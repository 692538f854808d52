"""``compliantctl verify``: exit codes, the report directory, deliberately bad designs, sweeps."""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from compliantctl.cli.main import main
from compliantctl.io.gain_file import load_gains, write_gains

ROOT = Path(__file__).resolve().parents[1]
DESIGNS = ROOT / "designs"


def design(name: str, out: Path) -> Path:
    rc = main(["design", str(DESIGNS / f"{name}.toml"), "-o", str(out)])
    assert rc == 0, f"designing {name} must succeed (rc {rc})"
    return out


@pytest.fixture(scope="module")
def knee_gains(tmp_path_factory) -> Path:
    return design("ccub-knee-servo", tmp_path_factory.mktemp("knee") / "knee-gains.json")


def scaled_gains(gains_path: Path, factor: float, out: Path) -> Path:
    """The same controller with its output (the voltage command) multiplied by ``factor``."""
    gains = load_gains(gains_path)
    c = gains.controller
    bad = replace(c, C=np.asarray(c.C) * factor, D=np.asarray(c.D) * factor)
    return write_gains(replace(gains, controller=bad), out)


def test_shipped_knee_passes_and_writes_a_readable_report(knee_gains, tmp_path, capsys):
    report = tmp_path / "report"
    rc = main(["verify", str(knee_gains), "--report", str(report)])
    out = capsys.readouterr().out
    assert rc == 0, f"the shipped knee design must pass its own spec on the nonlinear plant:\n{out}"
    doc = json.loads((report / "metrics.json").read_text())
    assert doc["passed"] is True and doc["schema"] == "compliantctl-verify-report/1", "metrics.json states the verdict"
    names = [s["name"] for s in doc["scenarios"]]
    assert names == ["step", "sine", "impact", "heavy-load-soft-gear"], \
        f"every scenario of designs/ccub-knee-servo-verify.toml is reported, got {names}"
    step = doc["scenarios"][0]
    assert step["metrics"]["steps"][0]["amplitude"] == pytest.approx(math.radians(1)), "the 1 deg step, in rad"
    checks = {c["name"] for c in step["checks"]}
    assert {"stable", "overshoot[theta_L]", "torque[gear]", "current[m]", "linear_deviation[theta_L]"} <= checks, \
        f"the step is judged on stability, overshoot, limits and the linear prediction: {checks}"
    for name in names:
        for suffix in ("tracking", "torques", "currents", "commands"):
            png = report / f"{name}-{suffix}.png"
            image = matplotlib.image.imread(png)
            assert image.ndim == 3 and image.shape[0] > 100 and image.shape[1] > 100, f"{png.name} is a real image"
    md = (report / "summary.md").read_text()
    assert md.startswith("# Verification of") and ": PASS" in md.splitlines()[0], "summary.md headline verdict"
    assert "<table>" in (report / "summary.html").read_text(), "summary.html holds the check tables"
    assert not list(report.glob(".*.tmp")), "no temporary files are left behind (atomic writes)"


def test_a_gain_that_saturates_the_voltage_fails(knee_gains, tmp_path, capsys):
    bad = scaled_gains(knee_gains, 6.0, tmp_path / "too-aggressive.json")
    report = tmp_path / "bad-report"
    rc = main(["verify", str(bad), "--scenario", str(DESIGNS / "ccub-knee-servo-verify.toml"),
               "--report", str(report), "--no-plots"])
    out = capsys.readouterr().out
    assert rc == 1, f"6x the designed gain must fail the spec (exit 1):\n{out}"
    doc = json.loads((report / "metrics.json").read_text())
    failed = {c["name"] for s in doc["scenarios"] for c in s["checks"] if not c["passed"]}
    assert failed & {"stable", "saturation_voltage[m]", "overshoot[theta_L]"}, \
        f"the failure is the saturated, oscillating loop: {failed}"
    sat = [c for s in doc["scenarios"] for c in s["checks"] if c["name"] == "saturation_voltage[m]"]
    assert max(c["value"] for c in sat) > 0.1, "the voltage saturates longer than the 0.1 s the spec allows"
    assert "FAIL" in out and "verdict: FAIL" in out, "the console says which checks fail"


def test_bad_scenario_file_exits_2_naming_file_and_key(knee_gains, tmp_path, capsys):
    bad = tmp_path / "bad-verify.toml"
    bad.write_text((DESIGNS / "ccub-knee-servo-verify.toml").read_text().replace("max_overshoot", "max_overshot", 1))
    rc = main(["verify", str(knee_gains), "--scenario", str(bad)])
    err = capsys.readouterr().err
    assert rc == 2, "a bad scenario file is bad input (exit 2)"
    assert str(bad) in err and "max_overshot" in err and "Traceback" not in err, f"clear message: {err}"


def test_scenario_output_the_controller_does_not_track_exits_2(knee_gains, tmp_path, capsys):
    bad = tmp_path / "wrong-output.toml"
    bad.write_text('[verify]\nduration = 0.2\n[[verify.scenario]]\nname = "s"\n'
                   'step = { output = "theta_m", amplitude = 0.01 }\n')
    rc = main(["verify", str(knee_gains), "--scenario", str(bad)])
    err = capsys.readouterr().err
    assert rc == 2 and "does not track" in err and "theta_L" in err, f"names what the controller tracks: {err}"


def test_missing_gain_file_exits_2(tmp_path, capsys):
    rc = main(["verify", str(tmp_path / "nope.json")])
    assert rc == 2 and "nope.json" in capsys.readouterr().err, "a missing gain file is bad input"


def test_sweep_is_deterministic_for_a_seed(knee_gains):
    from compliantctl.verifier import load_target
    from compliantctl.verify.sweep import ProcessExecutor, SerialExecutor, run_sweep, sweep_samples
    target = load_target(knee_gains)
    spec = replace(target.verify.sweep, scenarios=("impact",))
    serial = run_sweep(target, spec, runs=6, executor=SerialExecutor(), progress=False)
    pool = ProcessExecutor(2)
    try:
        parallel = run_sweep(target, spec, runs=6, executor=pool, progress=False)
    finally:
        pool.shutdown()
    assert serial.runs == parallel.runs, "the same seed gives the same runs, serial or on 2 processes"
    again = sweep_samples(spec, target.model, 6)
    assert [dict(r.values) for r in serial.runs] == again, "the runs are the drawn samples, in order"
    other = sweep_samples(replace(spec, seed=spec.seed + 1), target.model, 6)
    assert other != again, "another seed draws other plants"
    longer = sweep_samples(spec, target.model, 20)
    assert longer[:6] == again, "a longer sweep starts with the same runs (one stream per parameter)"
    lo, hi = 0.8 * target.model.params.load.inertia, 1.2 * target.model.params.load.inertia
    assert all(lo <= v["load.inertia"] <= hi for v in again), "uniform relative draws stay in [0.8, 1.2] x nominal"
    assert serial.total_runs == 6 and 0 <= serial.pass_rate <= 1, "one run per draw and scenario"


def test_grid_sweep_is_the_cartesian_product(knee_gains):
    from compliantctl.verifier import load_target
    from compliantctl.verify.scenarios.sweep_spec import Uncertainty
    from compliantctl.verify.sweep import sweep_samples
    target = load_target(knee_gains)
    spec = replace(target.verify.sweep, method="grid", parameters=(
        Uncertainty(path="load.inertia", distribution="grid", values=(0.5, 1.0)),
        Uncertainty(path="gear_stiffness", distribution="uniform", low=8400.0, high=13000.0, relative=False)))
    samples = sweep_samples(spec, target.model)
    j = target.model.params.load.inertia
    expected = [(a * j, k) for a in (0.5, 1.0) for k in (8400.0, 10700.0, 13000.0)]
    got = [(s["load.inertia"], s["gear_stiffness"]) for s in samples]
    np.testing.assert_allclose(got, expected, rtol=1e-12, err_msg="2 x 3 grid: values x nominal, low/mid/high")


def test_shipped_ankle_passes(tmp_path, capsys):
    gains = design("ankle-sea", tmp_path / "ankle-gains.json")
    rc = main(["verify", str(gains), "--quiet"])
    out = capsys.readouterr().out
    assert rc == 0, f"the shipped ankle design must pass designs/ankle-sea-verify.toml:\n{out}"
    assert out.count(": pass") == 4, f"four scenarios, each passing:\n{out}"


def test_shipped_waist_passes(tmp_path, capsys):
    gains = design("waist-lqg", tmp_path / "waist-gains.json")
    rc = main(["verify", str(gains), "--quiet"])
    out = capsys.readouterr().out
    assert rc == 0, f"the shipped waist LQG must pass designs/waist-lqg-verify.toml (friction included):\n{out}"
    assert out.count(": pass") == 5, f"five scenarios, each passing:\n{out}"


def test_shipped_double_support_fails_at_the_feet_of_its_com_step(tmp_path, capsys):
    """Both scenarios fail only at the feet, so verify exits 1: com-shift's left sole would lift
    (test_verify_legs, docs/contact.md), and in both the soles spin from the start (the operating point's
    least-‖τ‖ split twists them by ±21.5 N m) and would creep millimetres — past the scenario's
    max_spin_slip — through the design's LQR, which hardly holds the motors in the chain's twist direction."""
    gains = design("ccub-legs-double-support", tmp_path / "legs-double-gains.json")
    rc = main(["verify", str(gains), "--no-plots"])
    out = capsys.readouterr().out
    assert rc == 1, f"the com-shift scenario's feet would not hold:\n{out}"
    assert "scenario hip-push: FAIL" in out and "scenario com-shift: FAIL" in out, out
    failing = [line for line in out.splitlines() if line.strip().startswith("FAIL")]
    assert failing and all(line.split()[1].startswith("foot_") for line in failing), "\n".join(failing)
    names = {line.split()[1].rstrip(":") for line in failing}
    assert names >= {"foot_spin[r_sole]", "foot_spin[l_sole]", "foot_lift[l_sole]"}, "\n".join(failing)


def test_shipped_dance_passes_with_its_soles_regulated_and_its_motion_fed_forward(tmp_path, capsys):
    """The quasi-dancing demo (docs/contact.md): its internal-wrench loop, the feedforward of the references'
    derivatives through the design model's inverse, and the sway centred between the feet
    (designs/ccub-dance-double.toml offset_y) pass every check of the welded double-support run with every
    actuator effect and mu = 0.8 (verify exits 0). Its soles spin from the start (the operating point's
    least-‖τ‖ split, whose ±21.5 N m twist no sole holds; docs/contact.md, "The yaw moment"), by micro-slips
    the scenario's max_spin_slip accepts: the turn that relieves them slides the rims by micrometres
    (measured 8.4 and 15.0 µm; "How far a spinning sole turns"). Without the feedforward the left sole's centre of
    pressure left it by 14.5 mm (sway centred) or 24.7 mm (sway about the standing COM); with the feedforward
    and the sway about the standing COM by 22.2 mm; the 4-joint servo alone slides
    (tests/test_dance_wrench_loop.py). Measured in metrics.json (2026-12-18, the pattern leaving under the
    envelope, the wrench references' fore-aft offset shared so both soles resist the same tipping moment):
    smallest normal forces 95.4 (right) and 47.1 N (left), friction ratios 0.16 and 0.21, centre-of-pressure
    margins 12.5 and 10.2 mm (shared by load, the same run: 16.8 and 18.1 mm; the plain lever references 19.9
    and 7.6 mm), ZMP margin 26.8 mm; over the design and four neighbours whose weights differ by 1e-8 the
    left sole's 8.7-10.2 mm, the right's 12.5-14.5 mm (shared by load 15.1-19.9 and 16.0-16.9 mm). The capacity
    rule gives up these 6-10 mm of the first 3 s for the whole pattern's fore-aft reversal at 4.19 s, where
    the left sole tipped in 6 of 15 runs shared by load and in none with it (docs/contact.md, "The whole
    pattern"). Bounds here: > 40 N, < 0.4, >= 6 mm (the smallest of 15 runs' first 3 s: 8.3 mm), >= the
    spec's 10 mm."""
    gains = design("ccub-dance-tracking", tmp_path / "dance-gains.json")
    report = tmp_path / "dance-report"
    rc = main(["verify", str(gains), "--no-plots", "--report", str(report)])
    out = capsys.readouterr().out
    failing = [line.split()[1].rstrip(":") for line in out.splitlines() if line.strip().startswith("FAIL")]
    assert rc == 0 and failing == [], f"every check passes:\n{out}"
    scenario = json.loads((report / "metrics.json").read_text())["scenarios"][0]
    feet = {f["foot"]: f for f in scenario["metrics"]["foot_contact"]["feet"]}
    spin = {c["name"]: c for c in scenario["checks"] if c["name"].startswith("foot_spin")}
    for name, foot in feet.items():
        assert foot["events"][0]["kind"] == "spin" and foot["events"][0]["time"] == 0.0, foot["events"][0]
        assert 0 < foot["spin_slip_rim_path"] < 1e-4, f"{name} creeps micrometres: {foot['spin_slip_rim_path']}"
        assert spin[f"foot_spin[{name}]"]["passed"] and "micro-slips the spec accepts" in spin[f"foot_spin[{name}]"]["reason"]
        assert foot["min_normal_force"] > 40.0, f"{name} stays loaded: {foot['min_normal_force']}"
        assert foot["peak_friction_ratio"] < 0.4, f"{name} sticks: {foot['peak_friction_ratio']}"
        assert foot["min_cop_margin"] >= 6e-3, \
            f"{name}'s centre of pressure stays 6 mm inside (the references by tipping capacity): {foot['min_cop_margin']}"
    zmp = next(c for c in scenario["checks"] if c["name"] == "zmp_margin")
    assert zmp["passed"] and zmp["value"] >= 0.01, zmp


def test_cli_sweep_writes_its_summary(knee_gains, tmp_path, capsys):
    report = tmp_path / "sweep-report"
    rc = main(["verify", str(knee_gains), "--sweep", "3", "--report", str(report), "--no-plots", "--quiet"])
    out = capsys.readouterr().out
    doc = json.loads((report / "metrics.json").read_text())
    sweep = doc["sweep"]
    assert sweep["runs"] == 3 * 2, "3 draws x the 2 scenarios the knee's [verify.sweep] names"
    assert sweep["seed"] == 7 and sweep["method"] == "monte_carlo", "the sweep of designs/ccub-knee-servo-verify.toml"
    assert rc == (0 if doc["passed"] else 1), "the exit code follows the verdict, sweep included"
    assert doc["passed"] == (all(s["passed"] for s in doc["scenarios"]) and sweep["passed"]), "one verdict for all"
    assert "runs pass" in out and "worst cases" in out, f"the console reports pass rate and worst cases:\n{out}"


def test_gain_file_without_design_uses_plant_and_operating_point(knee_gains, tmp_path):
    from compliantctl.io.design_file import read_design
    from compliantctl.verifier import load_target
    gains = load_gains(knee_gains)
    lone = write_gains(replace(gains, design_file=None, design_sha256=""), tmp_path / "lone.json")
    target = load_target(lone)
    design_model = read_design(DESIGNS / "ccub-knee-servo.toml").model
    np.testing.assert_allclose(target.model.stiffness, design_model.stiffness, rtol=1e-12,
                               err_msg="the plant file at the gain file's operating point is the design's model")
    assert [s.name for s in target.verify.scenarios] == ["default-step"], "no design: the default step scenario"
    assert any("default" in n for n in target.notes), f"the report says the scenario is a default: {target.notes}"
    found = load_target(knee_gains)
    assert "found next to the design" in found.scenario_origin, "with the design, <design>-verify.toml is found"


def test_metrics_json_is_deterministic(knee_gains, tmp_path):
    first, second = tmp_path / "a", tmp_path / "b"
    for d in (first, second):
        assert main(["verify", str(knee_gains), "--report", str(d), "--no-plots", "--quiet"]) == 0, "the knee passes"
    assert (first / "metrics.json").read_bytes() == (second / "metrics.json").read_bytes(), \
        "the same gain file and scenarios (seeded noise) give byte-identical metrics.json"


def test_sweep_without_a_sweep_table_exits_2(knee_gains, tmp_path, capsys):
    plain = tmp_path / "no-sweep.toml"
    plain.write_text('[verify]\nduration = 0.2\n[[verify.scenario]]\nname = "hold"\n')
    rc = main(["verify", str(knee_gains), "--scenario", str(plain), "--sweep", "5"])
    captured = capsys.readouterr()
    assert rc == 2 and "[verify.sweep]" in captured.err, f"asks for the sweep table: {captured.err}"
    assert "scenario hold" not in captured.out, "bad input is found before anything is simulated"


@pytest.fixture
def close_figures():
    import matplotlib.pyplot as plt
    yield
    plt.close("all")


def test_plots_draw_on_a_given_axes(knee_gains, close_figures):
    import matplotlib.pyplot as plt
    from compliantctl.plotting import verify_plots
    from compliantctl.verifier import load_target
    from compliantctl.verify.runner import run_scenario
    target = load_target(knee_gains)
    run = run_scenario(target.model, target.controller, target.verify.scenario("impact"))
    fig, axes = plt.subplots(2, 2)
    for ax, fn in zip(axes.ravel(), (verify_plots.plot_tracking, verify_plots.plot_torques,
                                     verify_plots.plot_currents, verify_plots.plot_commands)):
        assert fn(run, ax=ax) is fig, f"{fn.__name__} draws on the given axes and returns its figure"
        assert ax.lines, f"{fn.__name__} drew something"
    torque_ax = axes[0, 1]
    limits = sorted({abs(y) for line in torque_ax.lines for y in line.get_ydata()
                     if line.get_linestyle() == "--" and len(set(line.get_ydata())) == 1})
    assert 55.0 in limits, f"the CSD-17's 55 N*m peak torque is drawn as a limit line: {limits}"


def test_report_replays_the_worst_sweep_run(knee_gains, tmp_path, capsys):
    report = tmp_path / "worst"
    main(["verify", str(knee_gains), "--sweep", "2", "--report", str(report), "--quiet"])
    capsys.readouterr()
    doc = json.loads((report / "metrics.json").read_text())
    worst = doc["sweep"]["worst_run"]
    first = doc["sweep"]["worst"][0]
    assert worst["name"] == f"{first['scenario']}-run{first['index']}", "the replayed run is the worst one"
    assert len(worst["parameter_changes"]) == len(first["values"]), "replayed on the drawn plant"
    image = matplotlib.image.imread(report / f"{worst['name']}-tracking.png")
    assert image.shape[0] > 100, "the worst run's plots are in the report"
    assert "Worst run replayed" in (report / "summary.md").read_text(), "and in the summary"
