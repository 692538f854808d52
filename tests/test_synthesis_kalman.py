"""Steady-state Kalman filter: predictor/filter identities, python-control dlqe, sensor sets,
undetectable waist; pole-placement observer."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg as sla

from compliantctl import DesignError, load_plant
from compliantctl.synthesis import discretize, kalman, place_observer

ENCODER_VAR = (2 * np.pi / 2 ** 14) ** 2 / 12  # 14-bit encoder quantisation variance [rad²]
NOISE = {"V_m": 0.05 ** 2, "tau_L": 0.5 ** 2}


@pytest.fixture(scope="module")
def knee():
    return load_plant("plants/ccub-knee.toml")


@pytest.fixture(scope="module")
def knee_d(knee):
    return discretize(knee, 1e-3)


SENSOR_SETS = {
    "motor-encoder": {"theta_m": ENCODER_VAR},
    "motor-and-load-encoders": {"theta_m": ENCODER_VAR, "theta_L": ENCODER_VAR},
    "motor-encoder-and-torque": {"theta_m": ENCODER_VAR, "tau_gear": 0.05 ** 2},
}


@pytest.mark.parametrize("sensors", SENSOR_SETS.values(), ids=SENSOR_SETS.keys())
def test_kalman_identities_and_python_control(knee_d, sensors):
    kf = kalman(knee_d, sensors=list(sensors), process_noise=NOISE, measurement_noise=sensors)
    a = np.array(knee_d.A)
    rows = [list(knee_d.output_labels).index(s) for s in sensors]
    c = np.array(knee_d.C)[rows]
    g = np.array(knee_d.B)
    w = np.diag([NOISE["V_m"], NOISE["tau_L"]])
    v = np.diag(list(sensors.values()))
    scale = np.abs(kf.P).max()
    np.testing.assert_allclose(kf.L, a @ kf.M, rtol=1e-12, atol=1e-12 * np.abs(kf.L).max(),
                               err_msg="predictor gain L = A M")
    np.testing.assert_allclose(kf.Z, kf.P - kf.M @ c @ kf.P, atol=1e-10 * scale,
                               err_msg="a-posteriori covariance Z = P - M C P")
    # time update: the a-priori covariance is the propagated a-posteriori one plus process noise
    np.testing.assert_allclose(kf.P, a @ kf.Z @ a.T + g @ w @ g.T, atol=1e-8 * scale,
                               err_msg="P = A Z Aᵀ + G W Gᵀ")
    # P is the error covariance of the predictor with gain L (Lyapunov, independent of the DARE)
    acl = a - kf.L @ c
    p_lyap = sla.solve_discrete_lyapunov(acl, g @ w @ g.T + kf.L @ v @ kf.L.T)
    np.testing.assert_allclose(kf.P, p_lyap, atol=1e-7 * scale, err_msg="P from the Lyapunov equation of A - L C")
    # second solver, same equation: scipy on the dual DARE (unbalanced)
    p_sp = sla.solve_discrete_are(a.T, c.T, g @ w @ g.T, v)
    np.testing.assert_allclose(kf.P, p_sp, rtol=1e-8, atol=1e-10 * scale, err_msg="P against scipy")
    # python-control's dlqe returns the predictor gain (its issue #1173). Its slycot solution is
    # less accurate on the mixed encoder/torque set (Riccati residual 1.6e-8 against 1e-15 here,
    # gains differ by 2e-4 relative), hence the looser tolerance
    l_ctl, p_ctl, _ = control.dlqe(a, g, c, w, v)
    np.testing.assert_allclose(kf.L, l_ctl, rtol=1e-3, atol=1e-6 * np.abs(l_ctl).max(),
                               err_msg="L against control.dlqe (predictor form)")
    np.testing.assert_allclose(kf.P, p_ctl, rtol=1e-3, atol=1e-6 * scale, err_msg="P against control.dlqe")
    assert not np.allclose(kf.M, l_ctl, rtol=1e-3), "dlqe's gain is not the filter gain M (the trap)"
    assert kf.spectral_radius < 1, f"estimator must be stable, rho = {kf.spectral_radius}"
    assert kf.sensors == tuple(sensors), "columns labelled by sensor"


def test_form_selects_gain(knee_d):
    cur = kalman(knee_d, sensors=["theta_m"], process_noise=NOISE, measurement_noise={"theta_m": ENCODER_VAR})
    pred = kalman(knee_d, sensors=["theta_m"], process_noise=NOISE, measurement_noise={"theta_m": ENCODER_VAR},
                  form="predictor")
    assert cur.form == "current" and np.array_equal(cur.gain, cur.M), "current form uses M"
    assert pred.form == "predictor" and np.array_equal(pred.gain, pred.L), "predictor form uses L"


def test_waist_measured_by_velocities_only_is_undetectable():
    waist = load_plant("plants/waist.toml")
    plant = discretize(waist, 1e-3)
    sensors = list(waist.velocity_names)
    noise = {n: 1.0 for n in waist.input_names}
    # the trap: scipy returns a "solution" that leaves three estimator poles on |z| = 1 (or, as
    # the last bits fall on another CPU, refuses the pencil): it has no stabilising solution
    rows = [list(plant.output_labels).index(s) for s in sensors]
    c = np.array(plant.C)[rows]
    try:
        x = sla.solve_discrete_are(plant.A.T, c.T, plant.B @ plant.B.T, 1e-4 * np.eye(6))
    except np.linalg.LinAlgError:
        pass
    else:
        lg = plant.A @ x @ c.T @ np.linalg.inv(c @ x @ c.T + 1e-4 * np.eye(6))
        rho = np.abs(np.linalg.eigvals(plant.A - lg @ c))
        assert np.sum(rho > 1 - 1e-6) >= 3, f"scipy leaves three marginal estimator poles: {np.sort(rho)[-4:]}"
    with pytest.raises(DesignError) as info:
        kalman(plant, sensors=sensors, process_noise=noise, measurement_noise={s: 1e-4 for s in sensors})
    msg = str(info.value)
    assert "not detectable" in msg and "3 modes at z = 1" in msg and "rigid-body" in msg, msg
    assert all(q in msg for q in waist.coordinates), f"every position takes part in the rigid modes: {msg}"


def test_noise_fed_through_to_an_accelerometer(knee_d):
    # theta_L_ddot = c x + d tau_L: the load-torque noise is correlated with the innovation
    sensors = {"theta_m": ENCODER_VAR, "theta_L_ddot": 0.1}
    kf = kalman(knee_d, sensors=list(sensors), process_noise=NOISE, measurement_noise=sensors)
    rows = [list(knee_d.output_labels).index(s) for s in sensors]
    a, c = np.array(knee_d.A), np.array(knee_d.C)[rows]
    g, d_w = np.array(knee_d.B), np.array(knee_d.D)[rows]
    w, v = np.diag([NOISE["V_m"], NOISE["tau_L"]]), np.diag(list(sensors.values()))
    # the predictor's error x̃+ = (A − L C) x̃ + (G − L D_w) w − L v has covariance P (Lyapunov)
    acl, gw = a - kf.L @ c, g - kf.L @ d_w
    p_lyap = sla.solve_discrete_lyapunov(acl, gw @ w @ gw.T + kf.L @ v @ kf.L.T)
    np.testing.assert_allclose(kf.P, p_lyap, rtol=1e-7, atol=1e-9 * np.abs(kf.P).max(),
                               err_msg="P is the error covariance of the correlated-noise predictor")
    # optimality: any other gain gives a larger error covariance (python-control's dlqe has no
    # cross-covariance option for discrete systems, so this replaces the comparison)
    rng = np.random.default_rng(7)
    for _ in range(3):
        other = kf.L * (1 + 0.05 * rng.normal(size=kf.L.shape))
        acl_o, gw_o = a - other @ c, g - other @ d_w
        p_other = sla.solve_discrete_lyapunov(acl_o, gw_o @ w @ gw_o.T + other @ v @ other.T)
        worst = np.linalg.eigvalsh(p_other - kf.P).min()
        assert worst > -1e-9 * np.abs(kf.P).max(), f"perturbed gain must not do better (eig {worst})"
    assert not np.allclose(kf.L, a @ kf.M, rtol=1e-6), "with feedthrough L ≠ A M"


def test_unknown_noise_name(knee_d):
    with pytest.raises(DesignError, match="not an input"):
        kalman(knee_d, sensors=["theta_m"], process_noise={"tau_X": 1.0}, measurement_noise={"theta_m": 1.0})


def test_delay_states_are_known_to_the_estimator(knee):
    plant = discretize(knee, 1e-3, delay_steps=1)
    kf = kalman(plant, sensors=["theta_m"], process_noise=NOISE, measurement_noise={"theta_m": ENCODER_VAR})
    i = plant.state_labels.index("u_prev_V_m")
    # u_prev[k+1] = u[k] (+ command noise) is fixed by the controller's own output: the row of
    # A at u_prev is zero (so L = A M has a zero row) and no sensor sees u_prev directly (so
    # the filter never corrects it, M row zero)
    assert abs(kf.L[i, 0]) < 1e-12 * np.abs(kf.L).max(), f"L row of u_prev: {kf.L[i]}"
    assert abs(kf.M[i, 0]) < 1e-9 * np.abs(kf.M).max(), f"M row of u_prev: {kf.M[i]}"


@pytest.mark.parametrize("form", ["current", "predictor"])
def test_pole_placement_puts_the_poles(knee, form):
    plant = discretize(knee, 1e-3, delay_steps=1)
    wanted = np.exp(-np.array([300, 320, 340 + 100j, 340 - 100j]) * 1e-3)
    ob = place_observer(plant, sensors=["theta_m"], poles=wanted, form=form)
    a = np.array(plant.A)
    c = np.array(plant.C)[[plant.output_labels.index("theta_m")]]
    got = np.sort_complex(np.linalg.eigvals(a - ob.L @ c))
    expect = np.sort_complex(np.concatenate([wanted, [0.0]]))  # the delay state's pole is at z = 0
    np.testing.assert_allclose(got, expect, atol=1e-8, err_msg="eig(A - L C) = wanted poles and 0")
    got_cur = np.sort_complex(np.linalg.eigvals(a @ (np.eye(5) - ob.M @ c)))
    np.testing.assert_allclose(got_cur, expect, atol=1e-8, err_msg="eig(A (I - M C)) = the same poles")


def test_pole_placement_speed_factor(knee_d):
    reg_poles = np.exp(np.array([-10, -20, -30 + 40j, -30 - 40j]) * 1e-3)
    ob = place_observer(knee_d, sensors=["theta_m"], speed_factor=4, regulator_poles=reg_poles)
    s_obs = np.sort_complex(np.log(ob.poles) / 1e-3)
    np.testing.assert_allclose(s_obs, np.sort_complex(4 * np.log(reg_poles) / 1e-3), rtol=1e-6,
                               err_msg="s-plane poles 4 times the regulator's")


def test_pole_placement_unobservable_is_explained():
    waist = load_plant("plants/waist.toml")
    plant = discretize(waist, 1e-3)
    with pytest.raises(DesignError, match="do not observe"):
        place_observer(plant, sensors=list(waist.velocity_names), poles=np.linspace(0.1, 0.5, 12))


def test_state_process_noise_equals_an_input_with_that_column(knee_d):
    # noise "on a state" enters through the unit column of that state; an extra input with the
    # same column must give the same filter
    sensors = {"theta_m": ENCODER_VAR}
    by_state = kalman(knee_d, sensors=list(sensors), process_noise={"tau_L": 1.0, "theta_L_dot": 1e-4},
                      measurement_noise=sensors)
    e = np.zeros((4, 1))
    e[3, 0] = 1.0
    extended = control.ss(knee_d.A, np.hstack([knee_d.B, e]), knee_d.C, np.hstack([knee_d.D, np.zeros((9, 1))]),
                          dt=knee_d.dt, states=list(knee_d.state_labels),
                          inputs=list(knee_d.input_labels) + ["w_theta_L_dot"], outputs=list(knee_d.output_labels))
    by_input = kalman(extended, sensors=list(sensors), process_noise={"tau_L": 1.0, "w_theta_L_dot": 1e-4},
                      measurement_noise=sensors)
    np.testing.assert_allclose(by_state.P, by_input.P, rtol=1e-10, err_msg="same covariance")
    assert by_state.noise_inputs == ("tau_L", "theta_L_dot"), "noise channels by name"


def test_kalman_result_is_frozen(knee_d):
    kf = kalman(knee_d, sensors=["theta_m"], process_noise=NOISE, measurement_noise={"theta_m": ENCODER_VAR})
    with pytest.raises(ValueError):
        kf.L[0, 0] = 1.0  # read-only array
    with pytest.raises(AttributeError):
        kf.form = "predictor"  # frozen dataclass


def test_marginal_mode_without_process_noise_is_explained(knee_d):
    # with no process noise the rigid mode (z = 1) is never disturbed: no stabilising filter
    with pytest.raises(DesignError) as info:
        kalman(knee_d, sensors=["theta_m"], process_noise={}, measurement_noise={"theta_m": ENCODER_VAR})
    msg = str(info.value)
    assert "not excited by the process noise" in msg and "rigid-body" in msg, msg


def test_zero_measurement_noise_is_refused(knee_d):
    with pytest.raises(DesignError, match="measurement-noise covariance V must be positive definite"):
        kalman(knee_d, sensors=["theta_m"], process_noise=NOISE, measurement_noise={"theta_m": 0.0})


def test_gain_entries_by_name(knee_d):
    kf = kalman(knee_d, sensors=["theta_m", "theta_L"], process_noise=NOISE,
                measurement_noise={"theta_m": ENCODER_VAR, "theta_L": ENCODER_VAR})
    assert kf.entry("theta_L_dot", "theta_L") == kf.M[3, 1], "row by state, column by sensor"
    with pytest.raises(DesignError, match="sensors are"):
        kf.entry("theta_L", "tau_gear")
