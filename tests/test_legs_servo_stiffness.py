"""The drives' stiffness with their motors under the servo (compliantctl.legs.servo_stiffness).

Independent source: a time-domain simulation of cCub drives (RK4 on the rotors, each gear spring
to a link moved sinusoidally, a discrete servo with its hold and one sample of delay — a PI on one
motor angle, and on two a coupled one that also feeds back a sensor feeling both springs and the
commands) whose steady spring-torque amplitudes per link amplitude must be |K_j(jω) v|; the limits
of the formula (the motors held at zero frequency by an integrator, the rotor's inertia at high
frequency).
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from compliantctl.legs.servo_stiffness import motor_side_impedance, servo_joint_stiffness

ROOT = Path(__file__).resolve().parents[1]

pytest.importorskip("pinocchio")


@pytest.fixture(scope="module")
def knee():
    from compliantctl.io.plant_file import load_plant
    params = load_plant(ROOT / "plants" / "ccub-legs.toml").params
    act = params.actuators[list(params.joint_names).index("r_knee")]
    return SimpleNamespace(actuators=[act], electrical=params.electrical, joint_names=("r_knee",))


def _pi_servo(kp, ki, ts, delay=1):
    """V = −kp e − ki Σ e T_s on the motor-angle error e: one integrator state (predictor form)."""
    return SimpleNamespace(A=np.array([[1.0]]), B=np.array([[ts]]), C=np.array([[-ki]]), D=np.array([[-kp]]),
                           Ts=ts, delay_steps=delay)


def _simulated(params, servo, sens, feed, direction, frequency, amplitude=1e-4, cycles=8):
    """Each drive's spring-torque phasor per link amplitude, n drives simulated with their links moved as
    ``direction`` × a sine and a servo on measurements y = S θm + D_y u (the applied command)."""
    drives = [a.drive for a in params.actuators]
    n = len(drives)
    k = np.array([a.stiffness_at(0.0) for a in params.actuators])
    gain = np.array([d.voltage_gain for d in drives])
    damping = np.array([d.viscous_damping + d.back_emf_damping for d in drives])
    inertia = np.array([d.rotor_inertia for d in drives])
    ts, sub = servo.Ts, 20
    h, w = ts / sub, 2 * np.pi * frequency
    steps = int(round(cycles / frequency / ts))
    x = np.zeros(2 * n)
    z = np.zeros(servo.A.shape[0])
    pending = np.zeros(n)
    applied = np.zeros(n)
    times, torques = [], []

    def rate(t, x, v):
        spring = k * (x[:n] - amplitude * direction * np.sin(w * t))
        return np.concatenate([x[n:], (gain * v - damping * x[n:] - spring) / inertia])

    t = 0.0
    for _ in range(steps):
        y = sens @ x[:n] + feed @ applied        # the sensors feel the command being applied
        u = servo.C @ z + servo.D @ y
        z = servo.A @ z + servo.B @ y
        applied, pending = pending, u            # one sample of computation delay
        for _ in range(sub):
            k1 = rate(t, x, applied)
            k2 = rate(t + h / 2, x + h / 2 * k1, applied)
            k3 = rate(t + h / 2, x + h / 2 * k2, applied)
            k4 = rate(t + h, x + h * k3, applied)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            t += h
            times.append(t)
            torques.append(k * (x[:n] - amplitude * direction * np.sin(w * t)))
    times, torques = np.array(times), np.array(torques)
    late = times > times[-1] - 2.0 / frequency
    basis = np.column_stack([np.sin(w * times[late]), np.cos(w * times[late]), np.ones(late.sum())])
    coef = np.linalg.lstsq(basis, torques[late], rcond=None)[0]
    return np.hypot(coef[0], coef[1]) / amplitude


@pytest.mark.parametrize("frequency", [2.0, 20.0])
def test_the_series_stiffness_is_the_simulated_drives(knee, frequency):
    """A PI servo whose proportional stiffness is about the gear's (g_V kp ≈ k): the drive's spring torque
    per radian of link motion, simulated, against |(1/k + 1/Z_m)⁻¹| (2 %: the hold taken as half a sample)."""
    d = knee.actuators[0].drive
    k = knee.actuators[0].stiffness_at(0.0)
    kp = k / abs(d.voltage_gain)
    servo = _pi_servo(np.sign(d.voltage_gain) * kp, np.sign(d.voltage_gain) * kp * 2 * np.pi * 0.3, 1e-3)
    # the formula's drive space is one drive here: the settings slot its motor angle at input 0
    formula = abs(servo_joint_stiffness(servo, [[1.0]], knee, [0.0], frequency)[0, 0])
    simulated = _simulated(knee, servo, np.eye(1), np.zeros((1, 1)), np.ones(1), frequency,
                           cycles=8 if frequency < 5 else 40)[0]
    assert simulated == pytest.approx(formula, rel=0.02), (simulated, formula, k)
    assert 0.3 * k < formula < 0.9 * k, "the servo yields about as much as the gear"


def test_the_motors_are_held_at_zero_frequency_and_by_their_inertia_at_high(knee):
    d = knee.actuators[0].drive
    k = knee.actuators[0].stiffness_at(0.0)
    kp = k / abs(d.voltage_gain)
    servo = _pi_servo(np.sign(d.voltage_gain) * kp, np.sign(d.voltage_gain) * kp * 2 * np.pi * 0.3, 1e-3)
    assert abs(servo_joint_stiffness(servo, [[1.0]], knee, [0.0], 1e-4)[0, 0]) == pytest.approx(k, rel=1e-3)
    high = 2e3
    inertia = d.rotor_inertia * (2 * np.pi * high) ** 2
    assert abs(servo_joint_stiffness(servo, [[1.0]], knee, [0.0], high)[0, 0]) == pytest.approx(
        1 / abs(1 / k - 1 / inertia), rel=0.05), "the rotor's inertia (negative stiffness) in series with the gear"
    # an unmeasured motor is held by nothing but its inertia and damping: it yields at low frequency
    assert abs(motor_side_impedance(servo, [[0.0]], knee, 0.1)[0, 0]) < 0.01 * k


def test_a_coupled_servo_with_a_force_sensor_and_its_feedthrough_is_the_simulated_pair(knee):
    """Two drives under one servo that also feeds back a sensor feeling both springs and the commands
    (as a sole's force/torque sensor does): each drive's spring-torque amplitude per link amplitude,
    simulated, against |K_j(jω) v| of the formula with S and D_y (3 %; leaving the sensor out of the formula
    moves it by 4-7 %, the feedthrough 6-13 %)."""
    from compliantctl.io.plant_file import load_plant
    legs = load_plant(ROOT / "plants" / "ccub-legs.toml").params
    acts = [legs.actuators[list(legs.joint_names).index(j)] for j in ("r_knee", "l_knee")]
    pair = SimpleNamespace(actuators=acts, electrical=legs.electrical, joint_names=("r_knee", "l_knee"))
    k = np.array([a.stiffness_at(0.0) for a in acts])
    g = np.array([a.drive.voltage_gain for a in acts])
    kp = k / np.abs(g)
    sens = np.array([[1.0, 0.0], [0.0, 1.0], [k[0], -k[1]]])       # two motor encoders and a "squeeze" sensor
    feed = np.array([[0.0, 0.0], [0.0, 0.0], [-3.0 * abs(g[0]), 3.0 * abs(g[1])]])
    ts = 1e-3
    cross = 0.1 / k[0]
    servo = SimpleNamespace(A=np.eye(2), B=ts * np.array([[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]),
                            C=-np.diag(np.sign(g) * kp * 2 * np.pi * 0.3),
                            D=-np.sign(g)[:, None] * kp[:, None] * np.array([[1.0, 0.0, cross], [0.0, 1.0, -cross]]),
                            Ts=ts, delay_steps=1)
    direction = np.array([1.0, 0.5])
    for frequency in (2.0, 20.0):
        formula = np.abs(servo_joint_stiffness(servo, sens, pair, [0.0, 0.0], frequency, feedthrough=feed) @ direction)
        simulated = _simulated(pair, servo, sens, feed, direction, frequency, cycles=8 if frequency < 5 else 40)
        np.testing.assert_allclose(simulated, formula, rtol=0.03, err_msg=f"{frequency} Hz")


def test_the_legs_models_sensitivity_reads_the_motor_angles_and_nothing_of_the_links():
    from compliantctl.io.plant_file import load_plant
    from compliantctl.legs.servo_stiffness import model_sensitivity
    model = load_plant(ROOT / "plants" / "ccub-legs-double.toml")
    names = tuple(model.params.joint_names)
    meas = (f"theta_m_{names[2]}", f"theta_{names[0]}", "l_sole_fz", "l_sole_mz")
    sens, feed = model_sensitivity(model, meas)
    assert sens.shape == (4, len(names)) and feed.shape == (4, len(names))
    np.testing.assert_array_equal(sens[0], np.eye(len(names))[2]), "a motor encoder reads its motor"
    assert not np.any(sens[1]), "a joint encoder reads nothing of the motors with the links held"
    assert np.max(np.abs(sens[2:])) > 1e2, "the sole's sensor feels the springs (N per rad, N m per rad)"
