"""Closed-loop plots (data and units on the axes) and ``compliantctl analyze`` (printout, plots, exit codes)."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

import compliantctl
from compliantctl.cli.main import main
from compliantctl.plotting.loop_plots import closed_loop_response_plot, disk_margin_plot, loop_bode_plot, nichols_plot
from compliantctl.synthesis import analyze_loop

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def knee_gains(tmp_path_factory):
    """The shipped knee servo design written as a gain file (by the CLI, as a user does)."""
    path = tmp_path_factory.mktemp("knee") / "knee.json"
    assert main(["design", str(REPO / "designs" / "ccub-knee-servo.toml"), "-o", str(path)]) == 0
    return path


@pytest.fixture(scope="module")
def knee_analysis(knee_gains):
    from compliantctl.io.gain_plant import plant_from_gains
    gains = compliantctl.load_gains(knee_gains)
    model, _, _ = plant_from_gains(gains, knee_gains)
    return gains, analyze_loop(model, gains.controller)


def test_loop_bode_draws_l_s_t_in_db_over_hz(knee_analysis):
    _, res = knee_analysis
    fig = loop_bode_plot(res)
    mag_ax, ph_ax = fig.axes[0], fig.axes[1]
    lines = {ln.get_label(): ln for ln in mag_ax.get_lines()}
    lp = res.loops[0]
    np.testing.assert_allclose(lines["L (loop)"].get_xdata(), res.frequencies / (2 * np.pi), rtol=1e-12,
                               err_msg="frequency axis in Hz")
    np.testing.assert_allclose(lines["S"].get_ydata(), 20 * np.log10(np.abs(lp.sensitivity)), rtol=1e-12)
    np.testing.assert_allclose(lines["T"].get_ydata(), 20 * np.log10(np.abs(lp.complementary_sensitivity)), rtol=1e-12)
    assert ph_ax.get_xlabel() == "frequency [Hz]" and "[deg]" in ph_ax.get_ylabel()
    assert "[dB]" in mag_ax.get_ylabel()
    pm = [ln for ln in mag_ax.get_lines() if ln.get_label().startswith("PM")]
    assert pm and pm[0].get_xdata()[0] == pytest.approx(lp.margins.gain_crossover / (2 * np.pi), rel=1e-9), \
        "the phase-margin marker sits at the gain crossover"
    assert pm[0].get_ydata()[0] == pytest.approx(0.0, abs=0.05), "|L| = 0 dB at the gain crossover"


def test_disk_margin_and_nichols_plots(knee_analysis):
    _, res = knee_analysis
    lp = res.loops[0]
    ax = disk_margin_plot(res, hz=False).axes[0]
    curve, marker = ax.get_lines()[:2]
    np.testing.assert_allclose(curve.get_xdata(), res.frequencies, rtol=1e-12, err_msg="rad/s when hz=False")
    assert marker.get_ydata()[0] == pytest.approx(lp.disk_margin) and min(curve.get_ydata()) == lp.disk_margin
    assert ax.get_xlabel() == "frequency [rad/s]" and "alpha" in ax.get_ylabel()
    ax = nichols_plot(res).axes[0]
    line = ax.get_lines()[0]
    np.testing.assert_allclose(line.get_ydata(), 20 * np.log10(np.abs(lp.loop)), rtol=1e-12)
    np.testing.assert_allclose(np.cos(np.radians(line.get_xdata())), np.cos(np.angle(lp.loop)), atol=1e-9)
    critical = [(x, y) for ln in ax.get_lines() if ln.get_marker() == "x" for x, y in zip(ln.get_xdata(), ln.get_ydata())]
    assert critical and all(y == 0 and (x + 180) % 360 == 0 for x, y in critical), critical


def test_closed_loop_response_plot_units(knee_analysis):
    gains, res = knee_analysis
    fig = closed_loop_response_plot(res, units=dict(gains.metadata["units"]))
    ref_ax, load_ax = fig.axes
    assert ref_ax.get_ylabel() == "magnitude [dB re 1 rad/rad]", ref_ax.get_ylabel()
    assert load_ax.get_ylabel() == "magnitude [dB re 1 rad/(N*m)]", load_ax.get_ylabel()
    np.testing.assert_allclose(ref_ax.get_lines()[0].get_ydata(), 20 * np.log10(res.reference_responses[0].magnitude))


def test_analyze_prints_margins_with_units_and_writes_plots(knee_gains, knee_analysis, tmp_path, capsys):
    _, res = knee_analysis
    plots = tmp_path / "plots"
    (plots / "old").mkdir(parents=True)  # a previous directory is replaced as a whole
    assert main(["analyze", str(knee_gains), "--plots", str(plots)]) == 0, capsys.readouterr().err
    out = capsys.readouterr().out
    lp = res.loops[0]
    assert f"disk margin {lp.disk_margin:.3g} at {lp.disk_margin_frequency / (2 * np.pi):.4g} Hz" in out, out
    assert f"phase margin {np.degrees(lp.margins.phase_margin):.1f} deg at " in out, out
    assert f"({20 * np.log10(lp.margins.gain_margin):.1f} dB)" in out, out
    assert f"bandwidth (|S| = -3 dB from below) {lp.bandwidth / (2 * np.pi):.4g} Hz" in out, out
    assert sorted(p.name for p in plots.iterdir()) == sorted(
        ["loop-bode.png", "disk-margin.png", "nichols.png", "closed-loop-responses.png"])
    assert all(p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for p in plots.iterdir())


def test_analyze_bad_input_exits_2(knee_gains, tmp_path, capsys):
    assert main(["analyze", str(tmp_path / "missing.json")]) == 2
    bad = tmp_path / "bad.json"
    doc = json.loads(knee_gains.read_text())
    doc["closed_loop_poles"] = "many"
    bad.write_text(json.dumps(doc))
    assert main(["analyze", str(bad)]) == 2
    err = capsys.readouterr().err
    assert "bad.json" in err and "Traceback" not in err, err


def test_analyze_exits_1_on_an_unstable_loop(knee_gains, tmp_path, capsys):
    # the other harmonic-drive mounting flips the ratio's sign (N = +101 for -100): the servo's
    # negative feedback becomes positive, and the loop must be reported unstable
    text = (REPO / "plants" / "ccub-knee.toml").read_text()
    flipped = tmp_path / "flipped.toml"
    flipped.write_text(text.replace('mounting = "circular_spline_fixed"', 'mounting = "flexspline_fixed"'))
    assert main(["analyze", str(knee_gains), "--plant", str(flipped)]) == 1
    out = capsys.readouterr().out
    assert "UNSTABLE" in out and "given with --plant" in out, out


def test_design_plots_are_the_analyze_plots_of_the_gain_file_written(tmp_path, capsys):
    """`design --plots DIR` writes what `analyze GAINS --plots DIR` writes for the same gain file."""
    from compliantctl.cli.analyze_cmd import PLOTS
    gains = tmp_path / "knee.json"
    code = main(["design", str(REPO / "designs" / "ccub-knee-servo.toml"), "-o", str(gains),
                 "--plots", str(tmp_path / "design-plots")])
    out = capsys.readouterr().out
    assert code == 0, out
    assert sorted(p.name for p in (tmp_path / "design-plots").iterdir()) == sorted(PLOTS), "the four analyze figures"
    assert all((tmp_path / "design-plots" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" for name in PLOTS)
    assert f"wrote {tmp_path / 'design-plots' / 'loop-bode.png'}" in out, out
    assert main(["analyze", str(gains), "--plots", str(tmp_path / "analyze-plots")]) == 0
    capsys.readouterr()
    for name in PLOTS:  # same data through the same plotting code: the same image, to the pixel
        import matplotlib.image as mpimg
        a = mpimg.imread(tmp_path / "design-plots" / name)
        b = mpimg.imread(tmp_path / "analyze-plots" / name)
        assert a.shape == b.shape and np.array_equal(a, b), f"{name}: design --plots differs from analyze --plots"


def test_design_plots_into_an_unwritable_place_is_bad_input(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a directory")
    code = main(["design", str(REPO / "designs" / "ccub-knee-servo.toml"), "-o", str(tmp_path / "k.json"),
                 "--plots", str(blocker / "plots")])
    err = capsys.readouterr().err
    assert code == 2 and "--plots" in err and "cannot write the plots" in err, err
