"""Servo designs and controller assembly on the knee: zero steady-state error, delay handling,
the DiscreteController's step() against its state-space form, discretisation."""

from __future__ import annotations

import control
import numpy as np
import pytest

from compliantctl import DesignError, load_plant
from compliantctl.synthesis import (DiscreteController, assemble_controller, build_weights, bryson, closed_loop,
                                    default_limits, discretize, kalman, place_observer, reference_feedforward,
                                    servo_lqr)

TS = 1e-3
ENCODER_VAR = (2 * np.pi / 2 ** 14) ** 2 / 12


@pytest.fixture(scope="module")
def knee():
    return load_plant("plants/ccub-knee.toml")


def _design(knee, *, delay, sensors, form, integral):
    plant = discretize(knee, TS, delay_steps=delay)
    limits = default_limits(knee)
    w = build_weights(plant, inputs=["V_m"], states=bryson({"theta_L": 2e-3, "theta_m_dot": 20.0}),
                      outputs=bryson({"tau_gear": limits["tau_gear"]}), input_weights=bryson({"V_m": limits["V_m"]}))
    servo = servo_lqr(plant, w.Q, w.R, N=w.N, inputs=["V_m"], references=["theta_L"],
                      integral={"theta_L": 1e4} if integral else None)
    kf = kalman(plant, sensors=sensors, process_noise={"V_m": 0.1 ** 2, "tau_L": 1.0},
                measurement_noise={s: ENCODER_VAR for s in sensors})
    return plant, servo, assemble_controller(plant, servo, kf, form=form)


CASES = [(d, s, f, i) for d in (0, 1) for s in (("theta_m",), ("theta_m", "theta_L")) for f in ("current", "predictor")
         for i in (False, True)]


@pytest.mark.parametrize("delay, sensors, form, integral", CASES,
                         ids=[f"delay{d}-{'+'.join(s)}-{f}-{'PI' if i else 'P'}" for d, s, f, i in CASES])
def test_step_reference_has_zero_steady_state_error(knee, delay, sensors, form, integral):
    _, _, ctrl = _design(knee, delay=delay, sensors=list(sensors), form=form, integral=integral)
    cl = closed_loop(knee, ctrl)
    rho = np.max(np.abs(cl.poles()))
    assert rho < 1, f"closed loop must be stable, rho = {rho}"
    i_out, i_ref = cl.output_labels.index("theta_L"), cl.input_labels.index("ref_theta_L")
    a, b, c, d = (np.array(x) for x in (cl.A, cl.B, cl.C, cl.D))
    dc = (c @ np.linalg.solve(np.eye(a.shape[0]) - a, b) + d)[i_out, i_ref]
    # nominal linear model: the feedforward equations hold to solver precision
    assert dc == pytest.approx(1.0, abs=1e-8), f"steady-state gain ref_theta_L -> theta_L = {dc}"


def test_integral_action_on_measured_load_angle_rejects_load_torque(knee):
    gains = {}
    for integral in (False, True):
        _, _, ctrl = _design(knee, delay=1, sensors=["theta_m", "theta_L"], form="current", integral=integral)
        cl = closed_loop(knee, ctrl)
        a, b, c, d = (np.array(x) for x in (cl.A, cl.B, cl.C, cl.D))
        g = c @ np.linalg.solve(np.eye(a.shape[0]) - a, b) + d
        gains[integral] = g[cl.output_labels.index("theta_L"), cl.input_labels.index("tau_L")]
    assert abs(gains[False]) > 1e-5, f"without integral action a load torque leaves an error: {gains[False]}"
    assert abs(gains[True]) < 1e-9 * abs(gains[False]), f"integral action removes it: {gains[True]} rad/(N m)"


def test_controller_step_matches_closed_loop_state_space(knee):
    _, _, ctrl = _design(knee, delay=1, sensors=["theta_m"], form="current", integral=True)
    plant = discretize(knee, TS)  # the undelayed plant: the simulator applies the delay below
    a, b, c = np.array(plant.A), np.array(plant.B), np.array(plant.C)
    sens = [plant.output_labels.index(s) for s in ctrl.measurements]
    x, xc, u_applied = np.zeros(4), ctrl.initial_state(), np.zeros(1)
    steps, ref = 400, 0.1
    theta_l = []
    for _ in range(steps):
        y = c[sens] @ x
        xc, u = ctrl.step(xc, np.concatenate([y, [ref]]))
        x = a @ x + b[:, 0] * u_applied[0]  # apply the command computed one sample earlier
        u_applied = u
        theta_l.append(x[1])
    cl = closed_loop(knee, ctrl)
    resp = control.forced_response(cl, T=np.arange(steps + 1) * TS,
                                   U=np.vstack([np.full(steps + 1, ref), np.zeros(steps + 1)]))
    sim_cl = resp.outputs[cl.output_labels.index("theta_L")][1:]
    np.testing.assert_allclose(theta_l, sim_cl, atol=1e-12, rtol=1e-9,
                               err_msg="hand loop with controller.step == closed_loop state space")
    ss_err = abs(theta_l[-1] - ref)
    assert ss_err < 0.02 * ref, f"load angle near the reference after {steps * TS} s: error {ss_err} rad"


def test_delay_closed_loop_equals_hand_built_interconnection(knee):
    _, _, ctrl = _design(knee, delay=1, sensors=["theta_m"], form="predictor", integral=True)
    undelayed = discretize(knee, TS, outputs=["theta_m", "theta_L"])
    delay = control.ss(np.zeros((1, 1)), np.eye(1), np.eye(1), np.zeros((1, 1)), dt=TS, inputs=["u"],
                       outputs=["V_m_applied"], states=["held"], name="delay")
    plant_sys = control.ss(undelayed.A, undelayed.B, undelayed.C, undelayed.D, dt=TS, inputs=["V_m", "tau_L"],
                           outputs=["theta_m", "theta_L"], name="plant")
    k = ctrl.ss()
    hand = control.interconnect([plant_sys, delay, k], connections=[
        ["plant.V_m", "delay.V_m_applied"], ["delay.u", "controller.V_m"], ["controller.theta_m", "plant.theta_m"]],
        inplist=["controller.ref_theta_L", "plant.tau_L"], outlist=["plant.theta_L"], dt=TS)
    ours = closed_loop(knee, ctrl)
    # a double pole at z = 0 (delay state and its estimate) moves by ~sqrt(eps) under rounding
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(np.array(hand.A))),
                               np.sort_complex(np.linalg.eigvals(np.array(ours.A))), atol=1e-7,
                               err_msg="closed-loop poles: augmented model vs plant + z^-1 block")
    for j, name in enumerate(["ref_theta_L", "tau_L"]):
        g_hand = control.dcgain(hand[0, j])
        g_ours = control.dcgain(ours[ours.output_labels.index("theta_L"), ours.input_labels.index(name)])
        assert g_hand == pytest.approx(g_ours, rel=1e-8, abs=1e-12), f"DC gain from {name}"


def test_delay_augmentation_matrices_against_hand_built(knee):
    cont = knee.ss(["theta_m", "tau_gear"])
    zoh = control.c2d(cont, TS, method="zoh")
    aug = discretize(knee, TS, delay_steps=1, outputs=["theta_m", "tau_gear"])
    ad, bd, cd, dd = (np.array(m) for m in (zoh.A, zoh.B, zoh.C, zoh.D))
    a_hand = np.block([[ad, bd[:, :1]], [np.zeros((1, 5))]])
    b_hand = np.block([[np.zeros((4, 1)), bd[:, 1:]], [np.eye(1), np.zeros((1, 1))]])
    c_hand = np.hstack([cd, dd[:, :1]])
    np.testing.assert_allclose(aug.A, a_hand, atol=1e-12, err_msg="A of the delay-augmented model")
    np.testing.assert_allclose(aug.B, b_hand, atol=1e-12, err_msg="B: command into u_prev, disturbance undelayed")
    np.testing.assert_allclose(aug.C, c_hand, atol=1e-9, err_msg="C")
    assert aug.state_labels[-1] == "u_prev_V_m" and aug.input_labels == ["V_m", "tau_L"], "names kept"


@pytest.mark.parametrize("method", ["zoh", "tustin"])
def test_discretize_against_python_control(knee, method):
    cont = knee.ss()
    ours = discretize(knee, TS, method=method, outputs=list(knee.state_names))
    ref = control.sample_system(cont, TS, method=method)
    for m in "ABCD":
        np.testing.assert_allclose(getattr(ours, m), getattr(ref, m), rtol=1e-10, atol=1e-12,
                                   err_msg=f"{m} ({method}) against control.sample_system")
    assert ours.dt == TS and ours.state_labels == list(knee.state_names), "dt and names"


def test_discretize_refuses_bad_input(knee):
    with pytest.raises(DesignError, match="delay_steps"):
        discretize(knee, TS, delay_steps=2)
    with pytest.raises(DesignError, match="method"):
        discretize(knee, TS, method="foh")
    with pytest.raises(DesignError, match="Ts"):
        discretize(knee, -1.0)
    with pytest.raises(DesignError, match="resample"):
        discretize(discretize(knee, TS), 2 * TS)


def test_unreachable_reference_is_explained(knee):
    plant = discretize(knee, TS)
    with pytest.raises(DesignError, match="cannot all be held"):
        servo_lqr(plant, {"theta_L": 1.0, "theta_m": 1.0}, {"V_m": 1.0}, inputs=["V_m"],
                  references=["theta_L", "theta_m"])


def test_pole_placement_controller_tracks(knee):
    plant = discretize(knee, TS, delay_steps=1)
    servo = servo_lqr(plant, {"theta_L": 1e5, "theta_m": 1.0}, {"V_m": 1e-2}, inputs=["V_m"], references=["theta_L"])
    ob = place_observer(plant, sensors=["theta_m"], speed_factor=3.0, regulator_poles=servo.poles)
    ctrl = assemble_controller(plant, servo, ob)
    cl = closed_loop(knee, ctrl)
    assert np.max(np.abs(cl.poles())) < 1, "stable"
    expect = np.sort_complex(np.concatenate([servo.poles, ob.poles]))
    np.testing.assert_allclose(np.sort_complex(cl.poles()), expect, atol=1e-7,
                               err_msg="separation principle: regulator poles ∪ observer poles")


def test_controller_validates_shapes():
    with pytest.raises(DesignError, match="shape"):
        DiscreteController(Ts=1e-3, A=np.eye(2), B=np.zeros((2, 1)), C=np.zeros((1, 2)), D=np.zeros((1, 2)),
                           states=("a", "b"), inputs=("y",), outputs=("u",))
    with pytest.raises(DesignError, match="delay_steps"):
        DiscreteController(Ts=1e-3, A=np.eye(1), B=np.zeros((1, 1)), C=np.zeros((1, 1)), D=np.zeros((1, 1)),
                           states=("a",), inputs=("y",), outputs=("u",), delay_steps=3)


def test_controller_signal_names_follow_the_contract(knee):
    plant, _, ctrl = _design(knee, delay=1, sensors=["theta_m", "tau_gear"], form="current", integral=True)
    assert ctrl.inputs == ("theta_m", "tau_gear", "ref_theta_L"), f"measurements then references: {ctrl.inputs}"
    assert ctrl.outputs == ("V_m",), "the model's command names"
    assert ctrl.states == tuple(f"xhat_{s}" for s in plant.state_labels) + ("xi_theta_L",), ctrl.states
    assert ctrl.delay_steps == 1 and ctrl.form == "current", "delay and form recorded"
    assert ctrl.measurements == ("theta_m", "tau_gear") and ctrl.references == ("theta_L",), "views by role"
    k = ctrl.ss()
    assert k.dt == TS and k.input_labels == list(ctrl.inputs) and k.output_labels == ["V_m"], "named discrete ss"
    with pytest.raises(ValueError):
        ctrl.A[0, 0] = 1.0  # read-only


def test_tustin_design_model_also_tracks(knee):
    plant = discretize(knee, TS, method="tustin", delay_steps=1)
    servo = servo_lqr(plant, {"theta_L": 1e5, "theta_m": 10.0}, {"V_m": 1e-2}, inputs=["V_m"], references=["theta_L"])
    kf = kalman(plant, sensors=["theta_m"], process_noise={"V_m": 0.01, "tau_L": 1.0},
                measurement_noise={"theta_m": ENCODER_VAR})
    ctrl = assemble_controller(plant, servo, kf, form="predictor")
    cl = closed_loop(plant, ctrl)  # on its own (Tustin) model: the feedforward is exact there
    a, b, c, d = (np.array(x) for x in (cl.A, cl.B, cl.C, cl.D))
    g = (c @ np.linalg.solve(np.eye(a.shape[0]) - a, b) + d)[cl.output_labels.index("theta_L"), 0]
    assert np.max(np.abs(cl.poles())) < 1 and g == pytest.approx(1.0, abs=1e-8), f"stable, unit DC gain: {g}"


def test_integral_on_an_unmeasured_output_with_feedthrough_is_refused():
    plant = control.ss([[0.5]], [[1.0]], [[1.0], [1.0]], [[0.0], [1.0]], dt=TS, states=["x"], inputs=["u"],
                       outputs=["y", "z"])
    servo = servo_lqr(plant, {"x": 1.0}, {"u": 1.0}, inputs=["u"], references=["z"], integral={"z": 1.0})
    ob = place_observer(plant, sensors=["y"], poles=[0.2])
    with pytest.raises(DesignError, match="not measured and the commands feed through"):
        assemble_controller(plant, servo, ob)


def test_transfer_function_is_accepted():
    tf = control.tf([1.0], [1.0, 0.0], inputs="u", outputs="y")  # integrator
    plant = discretize(tf, 0.1)
    # ZOH of 1/s is Ts / (z − 1): pole at 1, B C = Ts, no feedthrough
    assert plant.A[0, 0] == pytest.approx(1.0) and (plant.C @ plant.B)[0, 0] == pytest.approx(0.1), "Ts/(z - 1)"
    assert plant.D[0, 0] == 0.0, "no feedthrough"
    assert plant.input_labels == ["u"] and plant.output_labels == ["y"], "names kept"


def test_feedforward_solves_the_equilibrium_equations(knee):
    plant = discretize(knee, TS, delay_steps=1)
    ff = reference_feedforward(plant, ["theta_L"], inputs=["V_m"])
    a, b = np.array(plant.A), np.array(plant.B)[:, :1]
    c = np.array(plant.C)[[plant.output_labels.index("theta_L")]]
    # least-squares solution of a system with condition ~1e4: residual at 1e-10
    np.testing.assert_allclose(a @ ff.Nx + b @ ff.Nu, ff.Nx, atol=1e-10, err_msg="x = A x + B u at equilibrium")
    np.testing.assert_allclose(c @ ff.Nx, [[1.0]], atol=1e-12, err_msg="y_r = r")
    # free load, no gravity: holding any angle needs no voltage, motor and load turned together
    assert abs(ff.Nu[0, 0]) < 1e-9 and ff.Nx[0, 0] == pytest.approx(1.0), f"Nx {ff.Nx.ravel()}, Nu {ff.Nu}"
