"""Closed-loop analysis: disk margins against closed forms, S + T = I, the broken loop and the
classical margins against python-control, closed-loop poles against the gain file's."""

from __future__ import annotations

import control
import numpy as np
import pytest

import compliantctl
from compliantctl.plants.statespace import as_statespace
from compliantctl.synthesis import DiscreteController
from compliantctl.synthesis.loop_analysis import (analyze_loop, command_disturbance_response, disk_gain_phase,
                                                  sensitivity_bandwidth)

TS = 1e-3


def _first_order_loop(a, k):
    """Plant 1/(z − a) (dt = TS) under the static controller u = k (r − y): l = k / (z − a)."""
    plant = control.ss([[a]], [[1.0]], [[1.0]], [[0.0]], dt=TS, inputs=["u"], outputs=["y"])
    ctrl = DiscreteController(Ts=TS, A=[[0.0]], B=[[0.0, 0.0]], C=[[0.0]], D=[[-k, k]], states=("x",),
                              inputs=("y", "ref_y"), outputs=("u",))
    return plant, ctrl


def _disk_margin_closed_form(a, k, skew):
    """α = 1 / max_θ |S + (σ−1)/2| for l = k/(z − a) on |z| = 1.

    S + (σ−1)/2 = (1+σ)/2 · (z − b1)/(z − b2) with b1 = a + k (1−σ)/(1+σ), b2 = a − k; the ratio
    |z − b1|/|z − b2| is monotone in cos θ, so its maximum is at z = 1 or z = −1.
    """
    b1, b2 = a + k * (1 - skew) / (1 + skew), a - k
    peak = max(abs(1 - b1) / abs(1 - b2), abs(1 + b1) / abs(1 + b2))
    return 1.0 / ((1 + skew) / 2 * peak)


@pytest.mark.parametrize("a, k", [(0.9, 0.4), (0.5, 0.3), (0.95, 0.05), (0.2, 0.9)],
                         ids=["nyquist-peak", "mid", "slow", "fast"])
@pytest.mark.parametrize("skew", [0.0, 0.5, -0.5], ids=["symmetric", "skew+0.5", "skew-0.5"])
def test_disk_margin_of_a_first_order_discrete_loop_matches_the_closed_form(a, k, skew):
    plant, ctrl = _first_order_loop(a, k)
    loop = analyze_loop(plant, ctrl, skew=skew).loops[0]
    expected = _disk_margin_closed_form(a, k, skew)
    # the grid ends exactly at Nyquist and starts at 1e-3/Ts (cos θ = 1 − 5e-7): the extremum at z = 1
    # is missed by O(θ²) relative
    assert loop.disk_margin == pytest.approx(expected, rel=1e-5), f"alpha {loop.disk_margin} vs {expected}"
    if skew == 0.0:
        assert loop.margins.disk_margin == pytest.approx(expected, rel=1e-5), "the checks' symmetric disk margin"


def test_disk_gain_and_phase_of_the_symmetric_disk():
    # σ = 0: gains [(2 − α)/(2 + α), (2 + α)/(2 − α)], phase 2 atan(α/2) (Seiler et al. 2020, eq. 9)
    for alpha in (0.1, 0.75, 1.5):
        low, high, phase = disk_gain_phase(alpha)
        assert low == pytest.approx((2 - alpha) / (2 + alpha), rel=1e-13)
        assert high == pytest.approx((2 + alpha) / (2 - alpha), rel=1e-13)
        assert phase == pytest.approx(2 * np.arctan(alpha / 2), rel=1e-13)


def test_disk_phase_with_skew_lies_on_the_disk_boundary():
    # the phase margin e^{jθ} must be a point of the boundary |δ| = α of D(α, σ): invert the Möbius map
    for alpha, skew in ((0.6, 0.5), (0.9, -0.5), (0.4, 1.0)):
        _, _, theta = disk_gain_phase(alpha, skew)
        f = np.exp(1j * theta)
        delta = (f - 1) / ((1 - skew) / 2 + f * (1 + skew) / 2)
        assert abs(delta) == pytest.approx(alpha, rel=1e-12), f"alpha {alpha}, skew {skew}"


def test_sensitivity_bandwidth_of_a_first_order_loop():
    # continuous L = k/s: S = s/(s + k), |S| = 1/√2 at ω = k exactly
    w = np.logspace(-2, 3, 5001)
    s = 1j * w / (1j * w + 10.0)
    assert sensitivity_bandwidth(w, s) == pytest.approx(10.0, rel=1e-5)


@pytest.fixture(scope="module")
def waist(tmp_path_factory):
    """The shipped waist LQG design (3 commands, 6 sensors) written and read back as a gain file."""
    from compliantctl.designer import design
    from compliantctl.io.design_file import read_design
    from compliantctl.io.gain_file import write_gains
    from compliantctl.io.gain_plant import plant_from_gains
    path = write_gains(design(read_design("designs/waist-lqg.toml")).gains,
                       tmp_path_factory.mktemp("waist") / "waist.json", "json")
    gains = compliantctl.load_gains(path)
    model, _, _ = plant_from_gains(gains, path)
    return gains, model, analyze_loop(model, gains.controller)


def test_s_plus_t_is_the_identity_at_input_and_output(waist):
    _, _, res = waist
    for s, t, where in ((res.input_sensitivity, res.input_complementary_sensitivity, "input"),
                        (res.output_sensitivity, res.output_complementary_sensitivity, "output")):
        eye = np.eye(s.shape[-1])
        scale = 1 + np.max(np.abs(s)) + np.max(np.abs(t))
        err = np.max(np.abs(s + t - eye))
        assert err < 1e-10 * scale, f"{where}: max |S + T - I| = {err:.3g}"
    for lp in res.loops:
        assert np.max(np.abs(lp.sensitivity + lp.complementary_sensitivity - 1)) < 1e-12, lp.actuator


def _python_control_parts(model, ctrl):
    """The waist loop assembled with python-control: the plant sampled by sample_system (ZOH), the
    one-sample delay as its own system, the controller; returned unconnected with the connections."""
    sys_c = as_statespace(model)
    pd = control.sample_system(sys_c, TS, method="zoh")
    cmds, sens = list(ctrl.outputs), list(ctrl.measurements)
    delay = control.ss(np.zeros((len(cmds),) * 2), np.eye(len(cmds)), np.eye(len(cmds)), np.zeros((len(cmds),) * 2),
                       dt=TS, inputs=[f"{u}_new" for u in cmds], outputs=cmds, name="delay")
    plant = control.ss(pd.A, pd.B, pd.C, pd.D, dt=TS, inputs=list(sys_c.input_labels),
                       outputs=list(sys_c.output_labels), name="plant")
    connections = ([[f"plant.{u}", f"delay.{u}"] for u in cmds]
                   + [[f"controller.{s}", f"plant.{s}"] for s in sens])
    k = control.ss(ctrl.A, ctrl.B, ctrl.C, ctrl.D, dt=TS, inputs=list(ctrl.inputs), outputs=cmds, name="controller")
    return plant, delay, k, connections


def _python_control_loops(model, ctrl):
    """Per command j, −(positive loop broken at j, others closed) via interconnect and feedback."""
    plant, delay, k, connections = _python_control_parts(model, ctrl)
    cmds = list(ctrl.outputs)
    # G = K_y · delay · P (commands ← commands), positive feedback
    g = control.interconnect([plant, delay, k], inplist=[f"delay.{u}_new" for u in cmds],
                             outlist=[f"controller.{u}" for u in cmds], connections=connections, dt=TS,
                             check_unused=False)
    out = []
    for j in range(len(cmds)):
        e = np.diag([0.0 if i == j else 1.0 for i in range(len(cmds))])
        closed = control.feedback(g, e, sign=+1)  # (I − G E)⁻¹ G: the other loops closed
        out.append(-closed[j, j])
    return out


def test_loop_broken_at_each_input_matches_python_control_feedback(waist):
    _, model, res = waist
    w = res.frequencies[::50]
    for j, lp in enumerate(res.loops):
        pc = _python_control_loops(model, waist[0].controller)[j]
        ref = control.frequency_response(pc, w).complex.reshape(-1)
        mine = lp.loop[::50]
        err = np.max(np.abs(mine - ref) / (1 + np.abs(ref)))
        assert err < 1e-7, f"{lp.actuator}: loop differs from python-control by {err:.3g} (relative)"


def test_classical_margins_match_python_control_stability_margins(waist):
    _, model, res = waist
    loops = _python_control_loops(model, waist[0].controller)
    for j, lp in enumerate(res.loops):
        w = np.logspace(0, np.log10(np.pi / TS * 0.999), 4000)
        resp = control.frequency_response(loops[j], w).complex.reshape(1, 1, -1)
        gm, pm, _, _, wgc, _ = control.stability_margins(control.frd(resp, w, dt=TS))
        m = lp.margins
        # both interpolate between grid points (2000 vs 4000 per span): agreement to 0.2 %
        assert m.gain_margin == pytest.approx(gm, rel=2e-3), f"{lp.actuator}: gain margin {m.gain_margin} vs {gm}"
        assert np.degrees(m.phase_margin) == pytest.approx(pm, rel=2e-3), f"{lp.actuator}: phase margin"
        assert m.gain_crossover == pytest.approx(wgc, rel=2e-3), f"{lp.actuator}: gain crossover [rad/s]"


def _clusters_match(a, b, tol):
    """Every pole of a has one of b within tol and vice versa, with equal counts per cluster."""
    a, b = np.asarray(a, complex), np.asarray(b, complex)
    if a.size != b.size:
        return False
    for p in np.concatenate([a, b]):
        if np.sum(np.abs(a - p) < tol) != np.sum(np.abs(b - p) < tol):
            return False
    return True


def test_closed_loop_poles_equal_the_gain_files(waist):
    gains, _, res = waist
    # the file's poles are rounded to 12 digits and clusters merged; deadbeat and repeated poles split
    # by up to eps^(1/m): compare as clusters of radius 1e-5
    assert _clusters_match(res.poles, gains.closed_loop_poles, 1e-5), (
        f"poles {np.sort_complex(res.poles)} vs the gain file's {np.sort_complex(gains.closed_loop_poles)}")
    assert res.stable


def test_reference_and_load_responses_match_python_control_interconnect(waist):
    gains, model, res = waist
    ctrl = gains.controller
    assert [r.output for r in res.reference_responses] == ["theta_La", "theta_Lb", "theta_Lc"]
    plant, delay, k, connections = _python_control_parts(model, ctrl)
    cmds = list(ctrl.outputs)
    loads = [u for u in plant.input_labels if u not in cmds]
    assert {r.input for r in res.disturbance_responses} == set(loads), "disturbances are the non-command inputs"
    cl = control.interconnect([plant, delay, k], connections=connections + [[f"delay.{u}_new", f"controller.{u}"]
                                                                            for u in cmds],
                              inplist=[f"controller.ref_{r}" for r in ctrl.references] + [f"plant.{w}" for w in loads],
                              outlist=[f"plant.{r}" for r in ctrl.references], dt=TS, check_unused=False)
    w = res.frequencies[::100]
    h = control.frequency_response(cl, w).complex  # (outputs, inputs, nw)
    for j, r in enumerate(res.reference_responses):
        err = np.max(np.abs(r.response[::100] - h[j, j]) / (1 + np.abs(h[j, j])))
        assert err < 1e-7, f"{r.input} -> {r.output}: {err:.3g}"
    for d in res.disturbance_responses:
        col = len(ctrl.references) + loads.index(d.input)
        ref = h[ctrl.references.index(d.output), col]
        # relative to the load's largest effect on any tracked output (the cross terms are zero but for rounding)
        err = np.max(np.abs(d.response[::100] - ref)) / np.max(np.abs(h[:, col]))
        assert err < 1e-7, f"{d.input} -> {d.output}: {err:.3g}"
    for name, bw in res.tracking_bandwidths.items():
        assert 0 < bw < np.pi / TS, f"{name}: bandwidth {bw} rad/s"


def test_bad_frequency_grid_is_refused():
    plant, ctrl = _first_order_loop(0.5, 0.3)
    with pytest.raises(compliantctl.errors.DesignError, match="frequency grid"):
        analyze_loop(plant, ctrl, omega=[1.0, 2 * np.pi / TS])


@pytest.mark.parametrize("delay", [0, 1])
def test_command_disturbance_response_of_a_damped_mass_matches_the_closed_form(delay):
    """J v' = -c v + u + d, y = v, u = -k y (applied one sample late with delay 1); d enters without the delay.

    The ZOH plant is P(z) = b/(z - a), a = exp(-c Ts/J), b = (1 - a)/c; closing u = -k z^-delay y by hand gives
    y/d = P / (1 + k z^-delay P): b/(z - a + k b) and b z/(z (z - a) + k b). Agreement to 1e-9 relative."""
    inertia, damping, gain, ts = 0.02, 0.5, 3.0, 1e-3
    plant = control.ss([[-damping / inertia]], [[1.0 / inertia]], [[1.0]], [[0.0]], inputs=["u"], outputs=["y"],
                       states=["v"], name="mass")
    ctrl = DiscreteController(Ts=ts, A=[[0.0]], B=[[0.0, 0.0]], C=[[0.0]], D=[[-gain, gain]], states=("x",),
                              inputs=("y", "ref_y"), outputs=("u",), delay_steps=delay)
    omega = np.array([1.0, 30.0, 300.0, 3000.0])
    h = command_disturbance_response(plant, ctrl, ["u"], ["y"], omega)[:, 0, 0]
    a = np.exp(-damping * ts / inertia)
    b = (1 - a) / damping
    z = np.exp(1j * omega * ts)
    expected = b / (z - a + gain * b) if delay == 0 else b * z / (z * (z - a) + gain * b)
    assert np.allclose(h, expected, rtol=1e-9, atol=0)
