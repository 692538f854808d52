"""Design checks: margins against python-control, s-plane equivalents, bandwidth, weakest modes."""

from __future__ import annotations

import control
import numpy as np
import pytest

from compliantctl import load_plant
from compliantctl.synthesis import (DiscreteController, assemble_controller, check_design, discretize, kalman,
                                    servo_lqr)

TS = 1e-3


def _knee_controller(form):
    knee = load_plant("plants/ccub-knee.toml")
    plant = discretize(knee, TS, delay_steps=1)
    servo = servo_lqr(plant, {"theta_L": 1e5, "theta_m": 10.0}, {"V_m": 1e-2}, inputs=["V_m"],
                      references=["theta_L"], integral={"theta_L": 1e6})
    kf = kalman(plant, sensors=["theta_m"], process_noise={"V_m": 0.01, "tau_L": 1.0},
                measurement_noise={"theta_m": 1e-8})
    return knee, plant, assemble_controller(plant, servo, kf, form=form)


def _broken_loop(plant, ctrl, j):
    """SISO negative-feedback loop broken at command j, other loops closed (python-control)."""
    p = control.ss(plant.A, plant.B, plant.C, plant.D, dt=TS, inputs=list(plant.input_labels),
                   outputs=list(plant.output_labels), name="plant")
    k = ctrl.ss()
    cmds = list(ctrl.outputs)
    conns = [[f"controller.{s}", f"plant.{s}"] for s in ctrl.measurements]
    conns += [[f"plant.{u}", f"controller.{u}"] for i, u in enumerate(cmds) if i != j]
    sys = control.interconnect([p, k], connections=conns, inplist=[f"plant.{cmds[j]}"],
                               outlist=[f"controller.{cmds[j]}"], dt=TS, check_unused=False)
    return -sys


def _pc_margins(loop):
    """python-control's margins of the loop's response on a log grid 1 rad/s .. Nyquist.

    (Its default search on these discrete loops, which have a pole at z = 1, reports a
    spurious crossover near 3 rad/s for the waist, so the FRD route is used.)
    """
    w = np.logspace(0, np.log10(np.pi / TS * 0.999), 4000)
    resp = control.frequency_response(loop, w)
    return control.stability_margins(control.frd(resp.complex.reshape(1, 1, -1), w, dt=TS))


@pytest.mark.parametrize("form", ["current", "predictor"])
def test_knee_margins_match_python_control(form):
    knee, plant, ctrl = _knee_controller(form)
    report = check_design(knee, ctrl)
    gm, pm, _, wpc, wgc, _ = _pc_margins(_broken_loop(plant, ctrl, 0))
    m = report.margins[0]
    # both interpolate between grid points: agreement to 0.1 %
    assert m.gain_margin == pytest.approx(gm, rel=1e-3), f"gain margin {m.gain_margin} vs {gm}"
    assert np.degrees(m.phase_margin) == pytest.approx(pm, rel=1e-3), f"phase margin {m.phase_margin} vs {pm} deg"
    assert m.gain_crossover == pytest.approx(wgc, rel=1e-3), "gain crossover [rad/s]"
    assert report.stable and report.spectral_radius < 1, "stable loop"


def test_waist_margins_each_actuator_match_python_control():
    waist = load_plant("plants/waist.toml")
    plant = discretize(waist, TS, delay_steps=1)
    loads = {"theta_La": 1e5, "theta_Lb": 1e5, "theta_Lc": 1e5}
    servo = servo_lqr(plant, {**loads, "theta_m1": 1.0, "theta_m2": 1.0, "theta_m3": 1.0},
                      {"V1": 1e-2, "V2": 1e-2, "V3": 1e-2}, inputs=["V1", "V2", "V3"], references=list(loads))
    sensors = ["theta_m1", "theta_m2", "theta_m3", "theta_La", "theta_Lb", "theta_Lc"]
    kf = kalman(plant, sensors=sensors, process_noise={n: 1.0 for n in waist.input_names},
                measurement_noise={s: 1e-8 for s in sensors})
    ctrl = assemble_controller(plant, servo, kf)
    report = check_design(waist, ctrl)
    assert [m.actuator for m in report.margins] == ["V1", "V2", "V3"], "one entry per actuator"
    for j, m in enumerate(report.margins):
        gm, pm, _, _, _, _ = _pc_margins(_broken_loop(plant, ctrl, j))
        assert m.gain_margin == pytest.approx(gm, rel=2e-3), f"{m.actuator}: gain margin {m.gain_margin} vs {gm}"
        assert np.degrees(m.phase_margin) == pytest.approx(pm, rel=2e-3), f"{m.actuator}: phase margin"


def _static_controller(plant, gain_y=0.0, gain_r=0.0):
    return DiscreteController(Ts=TS, A=np.zeros((0, 0)), B=np.zeros((0, 2)), C=np.zeros((1, 0)),
                              D=[[gain_y, gain_r]], states=(), inputs=("y", "ref_y"), outputs=("u",))


def test_s_plane_equivalents_of_a_sampled_oscillator():
    wn, zeta = 40.0, 0.1
    cont = control.ss([[0, 1], [-wn ** 2, -2 * zeta * wn]], [[0], [1]], [[1, 0]], [[0]], inputs=["u"], outputs=["y"])
    report = check_design(cont, _static_controller(cont))
    # ZOH maps s to e^{s Ts} exactly: the open-loop poles come back as ωn, ζ
    np.testing.assert_allclose(report.natural_frequencies, [wn, wn], rtol=1e-10, err_msg="ωn [rad/s]")
    np.testing.assert_allclose(report.damping_ratios, [zeta, zeta], rtol=1e-10, err_msg="ζ")
    assert report.spectral_radius == pytest.approx(np.exp(-zeta * wn * TS), rel=1e-12), "|z| = e^{-ζ ωn Ts}"


def test_unstable_loop_is_reported():
    cont = control.ss([[5.0]], [[1.0]], [[1.0]], [[0.0]], inputs=["u"], outputs=["y"])
    report = check_design(cont, _static_controller(cont))
    assert not report.stable and report.spectral_radius > 1, "an unstable pole is reported"
    stabilised = check_design(cont, _static_controller(cont, gain_y=-50.0))
    assert stabilised.stable, f"u = -50 y stabilises: rho = {stabilised.spectral_radius}"


def test_bandwidth_of_a_first_order_loop():
    a = 0.9
    # x+ = a x + (1 - a) u, u = r: |H(e^{jωT})|² = 1/2 at cos ωT = (1 + a² - 2 (1 - a)²) / (2a)
    plant = control.ss([[a]], [[1 - a]], [[1.0]], [[0.0]], dt=TS, inputs=["u"], outputs=["y"])
    report = check_design(plant, _static_controller(plant, gain_r=1.0))
    w_exact = np.arccos((1 + a * a - 2 * (1 - a) ** 2) / (2 * a)) / TS
    # log grid of 2000 points over 3.5 decades: spacing 0.4 %
    assert report.bandwidths["y"] == pytest.approx(w_exact, rel=5e-3), f"{report.bandwidths} vs {w_exact} rad/s"


def test_weakest_controllable_mode_is_named():
    plant = control.ss(np.diag([0.5, 0.8]), [[1.0], [1e-6]], np.eye(2), np.zeros((2, 1)), dt=TS,
                       states=["strong", "weak"], inputs=["u"], outputs=["strong", "weak"])
    ctrl = DiscreteController(Ts=TS, A=np.zeros((0, 0)), B=np.zeros((0, 1)), C=np.zeros((1, 0)), D=[[0.0]],
                              states=(), inputs=("strong",), outputs=("u",))
    report = check_design(plant, ctrl)
    assert report.controllability.states == ("weak",), f"weakest mode names 'weak': {report.controllability}"
    assert report.controllability.eigenvalue == pytest.approx(0.8), "at z = 0.8"
    assert report.observability.states == ("weak",), "'weak' is not measured"
    assert any("weakest" in line for line in report.summary_lines()), "summary mentions it"


def test_disk_margin_of_a_first_order_loop():
    # l(z) = k b / (z − a): S − 1/2 = (z − c1) / (2 (z − c2)) with c1 = a + k b, c2 = a − k b; on
    # the unit circle |S − 1/2|² is a Möbius function of cos θ, so its maximum sits at z = ±1
    a, b, k = 0.95, 0.05, 4.0
    plant = control.ss([[a]], [[b]], [[1.0]], [[0.0]], dt=TS, inputs=["u"], outputs=["y"])
    report = check_design(plant, _static_controller(plant, gain_y=-k))
    c1, c2 = a + k * b, a - k * b
    alpha = 1 / max(abs(x - c1) / (2 * abs(x - c2)) for x in (1.0, -1.0))
    m = report.margins[0]
    # the grid ends at Nyquist and starts at 1 rad/s (z = 1 − 1e-3): 1e-4 relative
    assert m.disk_margin == pytest.approx(alpha, rel=1e-4), f"disk margin {m.disk_margin} vs {alpha}"
    # the phase reaches −180° only at Nyquist, l(−1) = −k b / (1 + a)
    assert m.gain_margin == pytest.approx((1 + a) / (k * b), rel=1e-9), f"gain margin {m.gain_margin}"
    assert m.phase_crossover == pytest.approx(np.pi / TS, rel=1e-12), "at Nyquist"
    lo, hi = m.disk_gain_range
    assert lo < 1 < hi and m.disk_phase_margin == pytest.approx(2 * np.arctan(alpha / 2)), "derived ranges"


def test_deadbeat_poles_have_no_s_plane_equivalent():
    """A one-sample delay adds poles at z = 0 (eig returns ~1e-16): no finite ωn, ζ for them."""
    from compliantctl.synthesis.checks import DEADBEAT_RADIUS
    from compliantctl.synthesis.controller import DiscreteController
    import control as ct
    plant = ct.ss([[1.0]], [[1.0]], [[1.0]], [[0.0]], dt=1e-3, inputs=["u"], outputs=["y"], states=["x"])
    # u = -y on x[k+1] = x + u puts the plant's pole at z = 0; the controller's state is idle (z = 0)
    ctrl = DiscreteController(Ts=1e-3, A=[[0.0]], B=[[0.0, 0.0]], C=[[0.0]], D=[[-1.0, 0.0]],
                              states=("d",), inputs=("y", "ref_y"), outputs=("u",))
    report = check_design(plant, ctrl)
    dead = np.abs(report.poles) < DEADBEAT_RADIUS
    assert dead.all(), f"both closed-loop poles are at z = 0 (got {report.poles})"
    assert np.all(np.isnan(report.natural_frequencies[dead])), "deadbeat: no equivalent natural frequency"
    assert np.all(np.isnan(report.damping_ratios[dead])), "deadbeat: no equivalent damping ratio"


def test_split_defective_deadbeat_cluster_is_still_deadbeat():
    """A fourfold pole at z = 0 (a nilpotent Jordan block) comes back from LAPACK as a ring of
    radius ~eps^(1/4); every copy must be reported deadbeat, whatever the CPU's last bits."""
    from compliantctl.synthesis.checks import describe_pole
    jordan = np.diag(np.ones(3), k=1)                      # nilpotent: all four eigenvalues are 0
    rng = np.random.default_rng(7)
    for _ in range(5):
        bumped = jordan + 1e-15 * rng.standard_normal((4, 4))   # last-bit noise of a real computation
        ring = np.linalg.eigvals(bumped)
        assert np.abs(ring).max() > 1e-6, f"the split is eps^(1/4)-sized, got {np.abs(ring).max():.2e}"
        for z in ring:
            assert describe_pole(z, 1e-3) == "deadbeat", f"pole {z:.3g} of a split deadbeat cluster"
