"""Plots: figures with the expected axes, labels and data (display conversions checked).

Figures are closed after every test by the autouse ``_close_figures`` fixture of conftest.py.
"""

from __future__ import annotations

import io
from pathlib import Path

import matplotlib
import numpy as np
import pytest
from matplotlib.figure import Figure

import compliantctl
from compliantctl.analysis import frequency_response
from compliantctl.analysis.coupling import coupling_ratios, relative_gain_array, singular_values, waist_pairing
from compliantctl.plotting import (Marker, bode_grid, compare_magnitudes, coupling_ratio_plot, load_velocity_plot,
                                   rga_plot, singular_value_plot)
from compliantctl.plotting.labels import gain_unit, pretty, signal_unit

REPO = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def waist():
    return compliantctl.load_plant(REPO / "plants" / "waist.toml")


@pytest.fixture(scope="module")
def knee():
    return compliantctl.load_plant(REPO / "plants" / "ccub-knee.toml")


@pytest.fixture(scope="module")
def knee_resp(knee):
    return frequency_response(knee, 2 * np.pi * np.geomspace(1, 1000, 300), inputs=["V_m"],
                              outputs=["theta_m_dot", "theta_L_dot"])


def test_backend_is_headless():
    assert matplotlib.get_backend().lower() == "agg", (
        f"tests must run headless (MPLBACKEND=Agg), backend is {matplotlib.get_backend()}")


def test_bode_grid_layout_labels_and_data(knee, knee_resp):
    fig = bode_grid(knee_resp, units=knee.signal_units())
    assert isinstance(fig, Figure), "bode_grid must return a Figure"
    assert len(fig.axes) == 4, f"2 outputs x (magnitude + phase) x 1 input = 4 axes, got {len(fig.axes)}"
    mag_ax, phase_ax = fig.axes[0], fig.axes[1]
    assert "theta_m_dot" in mag_ax.get_title() and "V_m" in mag_ax.get_title(), (
        f"channel names in the title, got {mag_ax.get_title()!r}")
    assert mag_ax.get_ylabel() == "magnitude [dB re 1 (rad/s)/V]", f"unit label {mag_ax.get_ylabel()!r}"
    assert phase_ax.get_ylabel() == "phase [deg]", f"phase label {phase_ax.get_ylabel()!r}"
    assert fig.axes[-1].get_xlabel() == "frequency [Hz]", f"x label {fig.axes[-1].get_xlabel()!r}"
    x, y = mag_ax.lines[0].get_data()
    np.testing.assert_allclose(x, knee_resp.omega / (2 * np.pi), rtol=1e-15, err_msg="x must be Hz")
    np.testing.assert_allclose(y, 20 * np.log10(np.abs(knee_resp["theta_m_dot", "V_m"])), rtol=1e-12,
                               err_msg="y must be 20 log10 |G|")
    _, ph = phase_ax.lines[0].get_data()
    assert np.all(np.abs(np.diff(ph)) < 90), "phase must be unwrapped (no 360-degree jumps between points)"
    legend = [t.get_text() for t in mag_ax.get_legend().get_texts()]
    assert legend and "theta" in legend[0], f"legend with the signal name, got {legend}"


def test_bode_grid_rad_abs_and_reuses_fig(knee_resp):
    target = Figure()
    fig = bode_grid(knee_resp, outputs=["theta_L_dot"], hz=False, db=False, phase=False, fig=target)
    assert fig is target, "the given figure must be drawn into and returned"
    assert len(fig.axes) == 1, f"one channel without phase = 1 axes, got {len(fig.axes)}"
    ax = fig.axes[0]
    assert ax.get_xlabel() == "frequency [rad/s]" and ax.get_yscale() == "log", "rad/s and a log magnitude axis"
    assert ax.get_ylabel() == "magnitude [(rad/s)/V]", f"absolute magnitude label {ax.get_ylabel()!r}"
    x, y = ax.lines[0].get_data()
    np.testing.assert_allclose(x, knee_resp.omega, rtol=0, err_msg="x must be rad/s")
    np.testing.assert_allclose(y, np.abs(knee_resp["theta_L_dot", "V_m"]), rtol=1e-15, err_msg="absolute |G|")


def test_bode_markers_on_their_channel(knee_resp):
    marks = [Marker("theta_m_dot", "V_m", 51.4, 0.01, "anti-resonance"),
             Marker("theta_L_dot", "V_m", 62.0, 0.2, "resonance")]
    fig = bode_grid(knee_resp, markers=marks, phase=False)
    motor_ax, load_ax = fig.axes
    (line,) = [ln for ln in motor_ax.lines if ln.get_marker() == "v"]
    assert line.get_xdata()[0] == 51.4 and line.get_ydata()[0] == pytest.approx(-40.0), (
        "notch marker at 51.4 Hz, 20 log10(0.01) = -40 dB")
    assert not [ln for ln in motor_ax.lines if ln.get_marker() == "^"], "the load resonance is not on the motor axes"
    assert [ln.get_marker() for ln in load_ax.lines].count("^") == 1, "one resonance marker on the load channel"
    labels = [t.get_text() for t in load_ax.get_legend().get_texts()]
    assert "resonance" in labels, f"marker kinds in the legend, got {labels}"


def test_bode_unknown_channel_lists_names(knee_resp):
    with pytest.raises(compliantctl.SignalNameError, match="valid outputs"):
        bode_grid(knee_resp, outputs=["theta_X"])


def test_load_velocity_plot_as_figures_2_5_and_2_6(waist):
    omega = 2 * np.pi * np.geomspace(0.1, 50, 200)
    outputs = ["theta_La_dot", "theta_Lb_dot", "theta_Lc_dot"]
    resp0 = frequency_response(waist, omega, inputs=["V1", "V2", "V3"], outputs=outputs)
    resp1 = frequency_response(waist.rebuilt(decoupling_gain=1.0), omega, inputs=["V1", "V2", "V3"], outputs=outputs)
    fig = load_velocity_plot(resp0, compensated=resp1, units=waist.signal_units())
    assert len(fig.axes) == 3, f"one panel per voltage input, got {len(fig.axes)}"
    assert [("V1" in a.get_title(), "V2" in a.get_title(), "V3" in a.get_title()) for a in fig.axes] == [
        (True, False, False), (False, True, False), (False, False, True)], "panel titles name V1, V2, V3"
    ax = fig.axes[1]
    assert len(ax.lines) == 6, f"3 outputs x (lambda = 0, tuned) = 6 lines, got {len(ax.lines)}"
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    for name in outputs + ["λ = 0", "tuned λ"]:
        assert any(name in t for t in legend), f"legend should name {name!r}: {legend}"
    assert ax.get_ylabel() == "load velocity [dB re 1 (rad/s)/V]", f"y label {ax.get_ylabel()!r}"
    dashed = [ln for ln in ax.lines if ln.get_linestyle() == "--"]
    np.testing.assert_allclose(dashed[2].get_ydata(), 20 * np.log10(np.abs(resp0["theta_Lc_dot", "V2"])),
                               rtol=1e-12, err_msg="dashed yaw line is the lambda = 0 response")
    lo, hi = ax.get_ylim()
    assert hi - lo == pytest.approx(110.0), "magnitude axis spans the 100 dB dynamic range plus 10 dB headroom"
    single = load_velocity_plot(resp0, inputs=["V2"])
    assert len(single.axes) == 1 and len(single.axes[0].lines) == 3, "Fig 2.6: V2 only, three load velocities"


def test_coupling_rga_and_singular_value_plots_use_given_axes(waist):
    import matplotlib.pyplot as plt

    resp = frequency_response(waist, 2 * np.pi * np.geomspace(0.1, 50, 100))
    pairing = waist_pairing(waist.command_names)
    fig, axes = plt.subplots(1, 3)
    assert coupling_ratio_plot(coupling_ratios(resp, pairing), ax=axes[0]) is fig, "returns the axes' figure"
    assert len(axes[0].lines) == 6, f"3x3 pairing has 6 off-diagonal ratios, got {len(axes[0].lines)}"
    assert rga_plot(relative_gain_array(resp, pairing), ax=axes[1]) is fig, "returns the axes' figure"
    assert len(axes[1].lines) == 9, "RGA: one line per entry"
    sub = frequency_response(waist, resp.omega, inputs=["V1", "V2", "V3"],
                             outputs=["theta_La_dot", "theta_Lb_dot", "theta_Lc_dot"])
    sv = singular_values(sub)
    assert singular_value_plot(sv, ax=axes[2], units=waist.signal_units()) is fig, "returns the axes' figure"
    assert len(axes[2].lines) == 3, "three singular values"
    assert axes[2].get_ylabel() == "singular value [dB re 1 (rad/s)/V]", f"label {axes[2].get_ylabel()!r}"
    np.testing.assert_allclose(axes[2].lines[0].get_ydata(), 20 * np.log10(sv.values[0]), rtol=1e-12,
                               err_msg="σ1 in dB")
    buf = io.BytesIO()
    fig.savefig(buf, format="png")
    assert buf.getvalue()[:8] == b"\x89PNG\r\n\x1a\n", "figures render headless to PNG"


def test_compare_magnitudes_one_line_per_variant(knee, knee_resp):
    other = frequency_response(knee.rebuilt(load__inertia=0.2), knee_resp.omega, inputs=["V_m"],
                               outputs=["theta_L_dot"])
    fig = compare_magnitudes({"J_L = 0.09": knee_resp, "J_L = 0.2": other}, "theta_L_dot", "V_m")
    (ax,) = fig.axes
    assert [t.get_text() for t in ax.get_legend().get_texts()] == ["J_L = 0.09", "J_L = 0.2"], "legend = labels"
    assert len(ax.lines) == 2, "one line per variant"


@pytest.mark.parametrize("name, expected", [
    ("theta_Lc_dot", r"$\dot{\theta}_{Lc}$"), ("theta_m", r"$\theta_{m}$"), ("theta_L_ddot", r"$\ddot{\theta}_{L}$"),
    ("V2", "$V_{2}$"), ("V_m", "$V_{m}$"), ("tau_La", r"$\tau_{La}$"), ("T1", "$T_{1}$"),
    ("Vx", "Vx"), ("custom_name", r"custom\_name")])
def test_pretty_names(name, expected):
    assert pretty(name) == expected, f"pretty({name!r}) = {pretty(name)!r}, expected {expected!r}"


def test_units_follow_model_signals(waist):
    units = waist.signal_units()
    for name in ("theta_La_dot", "theta_m1", "theta_Lc_ddot", "tau_series1", "i_m1", "V1", "tau_La"):
        assert signal_unit(name) == units[name], (
            f"naming rule for {name!r} gives {signal_unit(name)!r}, the model says {units[name]!r}")
    assert gain_unit("theta_La_dot", "V1") == "(rad/s)/V", "gain unit of a velocity per volt"
    assert gain_unit("tau_series1", "tau_La") == "N*m/(N*m)", "a product in the denominator is bracketed"


def test_bode_markers_from_resonance_table(knee, knee_resp):
    from compliantctl.analysis import resonances

    table = resonances(knee, knee_resp.omega, inputs=["V_m"], outputs=["theta_m_dot", "theta_L_dot"])
    fig = bode_grid(knee_resp, markers=table, phase=False)
    for ax, out in zip(fig.axes, ("theta_m_dot", "theta_L_dot")):
        drawn = sorted(ln.get_xdata()[0] for ln in ax.lines if ln.get_marker() in ("^", "v"))
        expected = sorted(f.frequency_hz for f in table.channel(out, "V_m"))
        assert drawn == pytest.approx(expected, rel=1e-12), f"{out}: markers at {drawn}, table says {expected}"
        assert drawn, f"{out}: the knee has at least one peak or notch on this channel"


def test_mode_shape_bars_match_two_mass_closed_form(knee):
    """Two-mass elastic mode: J_m θm = −J_L θL, so θm/θL = −J_L/J_m (bars normalised to the largest)."""
    from compliantctl.analysis import modal_analysis
    from compliantctl.plotting import mode_shape_plot

    result = modal_analysis(knee)
    fig = mode_shape_plot(result)
    (ax,) = [a for a in fig.axes if a.get_visible()]
    heights = [p.get_height() for p in ax.patches]
    ratio = -knee.params.load.inertia / knee.params.drive.rotor_inertia
    expected = [ratio, 1.0] if abs(ratio) < 1 else [1.0, 1.0 / ratio]
    assert heights == pytest.approx(expected, rel=1e-9), f"bars {heights}, closed form {expected}"
    assert [t.get_text() for t in ax.get_xticklabels()] == [r"$\theta_{m}$", r"$\theta_{L}$"], "coordinate labels"
    f_r = np.sqrt(knee.params.gear_stiffness * (1 / knee.params.drive.rotor_inertia + 1 / knee.params.load.inertia))
    assert f"{f_r / (2 * np.pi):.3g} Hz" in ax.get_title(), f"title should give the frequency: {ax.get_title()!r}"
    with_rigid = mode_shape_plot(result.natural_modes, include_rigid=True)
    assert sum(a.get_visible() for a in with_rigid.axes) == 2, "include_rigid draws the rigid mode too"
    assert "rigid" in with_rigid.axes[0].get_title(), "the rigid mode is labelled"
