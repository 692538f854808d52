"""The drives' stiffness with their motors under the servo (compliantctl.verify.servo_compliance).

Independent source: a time-domain simulation of one cCub drive (RK4 on the rotor, the gear spring
to a link moved sinusoidally, a discrete PI servo on the motor angle with its hold and one sample
of delay) whose steady spring-torque amplitude per link amplitude must be |K_s,eff(jω)|; the
limits of the formula (the motors held at zero frequency by an integrator, the rotor's inertia at
high frequency).
"""

from __future__ import annotations

from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from compliantctl.verify.servo_compliance import motor_side_impedance, servo_joint_stiffness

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


def _simulated_stiffness(params, servo, frequency, amplitude=1e-4, cycles=6):
    """Spring torque amplitude over link amplitude, the drive simulated with the link moved as a sine."""
    act = params.actuators[0]
    d = act.drive
    k = act.stiffness_at(0.0)
    gain, damping = d.voltage_gain, d.viscous_damping + d.back_emf_damping
    ts = servo.Ts
    sub = 20
    h = ts / sub
    w = 2 * np.pi * frequency
    steps = int(round(cycles / frequency / ts))
    x = np.zeros(2)                       # θm, θm'
    z, pending, volt = 0.0, 0.0, 0.0
    times, torques = [], []

    def rate(t, x, v):
        spring = k * (x[0] - amplitude * np.sin(w * t))
        return np.array([x[1], (gain * v - damping * x[1] - spring) / d.rotor_inertia])

    t = 0.0
    for _ in range(steps):
        e = x[0]
        u = float(servo.C[0, 0] * z + servo.D[0, 0] * e)
        z = float(servo.A[0, 0] * z + servo.B[0, 0] * e)
        volt, pending = (pending, u) if servo.delay_steps else (u, u)
        for _ in range(sub):
            k1 = rate(t, x, volt)
            k2 = rate(t + h / 2, x + h / 2 * k1, volt)
            k3 = rate(t + h / 2, x + h / 2 * k2, volt)
            k4 = rate(t + h, x + h * k3, volt)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
            t += h
            times.append(t)
            torques.append(k * (x[0] - amplitude * np.sin(w * t)))
    times, torques = np.array(times), np.array(torques)
    late = times > times[-1] - 2.0 / frequency          # the last two cycles: past the transient
    basis = np.column_stack([np.sin(w * times[late]), np.cos(w * times[late]), np.ones(late.sum())])
    coef = np.linalg.lstsq(basis, torques[late], rcond=None)[0]
    return float(np.hypot(coef[0], coef[1]) / amplitude)


@pytest.mark.parametrize("frequency", [2.0, 20.0])
def test_the_series_stiffness_is_the_simulated_drives(knee, frequency):
    """A PI servo whose proportional stiffness is about the gear's (g_V kp ≈ k): the drive's spring torque
    per radian of link motion, simulated, against |(1/k + 1/Z_m)⁻¹| (2 %: the hold taken as half a sample)."""
    d = knee.actuators[0].drive
    k = knee.actuators[0].stiffness_at(0.0)
    kp = k / abs(d.voltage_gain)
    servo = _pi_servo(np.sign(d.voltage_gain) * kp, np.sign(d.voltage_gain) * kp * 2 * np.pi * 0.3, 1e-3)
    # the formula's drive space is one drive here: the settings slot its motor angle at input 0
    formula = abs(servo_joint_stiffness(servo, [0], knee, [0.0], frequency)[0, 0])
    simulated = _simulated_stiffness(knee, servo, frequency, cycles=8 if frequency < 5 else 40)
    assert simulated == pytest.approx(formula, rel=0.02), (simulated, formula, k)
    assert 0.3 * k < formula < 0.9 * k, "the servo yields about as much as the gear"


def test_the_motors_are_held_at_zero_frequency_and_by_their_inertia_at_high(knee):
    d = knee.actuators[0].drive
    k = knee.actuators[0].stiffness_at(0.0)
    kp = k / abs(d.voltage_gain)
    servo = _pi_servo(np.sign(d.voltage_gain) * kp, np.sign(d.voltage_gain) * kp * 2 * np.pi * 0.3, 1e-3)
    assert abs(servo_joint_stiffness(servo, [0], knee, [0.0], 1e-4)[0, 0]) == pytest.approx(k, rel=1e-3)
    high = 2e3
    inertia = d.rotor_inertia * (2 * np.pi * high) ** 2
    assert abs(servo_joint_stiffness(servo, [0], knee, [0.0], high)[0, 0]) == pytest.approx(
        1 / abs(1 / k - 1 / inertia), rel=0.05), "the rotor's inertia (negative stiffness) in series with the gear"
    # an unmeasured motor is held by nothing but its inertia and damping: it yields at low frequency
    assert abs(motor_side_impedance(servo, [-1], knee, 0.1)[0, 0]) < 0.01 * k
