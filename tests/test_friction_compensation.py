"""Coulomb-friction compensation: the friction feedforward from the reference velocity and the
describing function of a relay with dither (compliantctl.synthesis.friction_compensation,
compliantctl.analysis.describing_function)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from compliantctl.analysis import dither_removing_relay_cycle, relay_describing_function, relay_dither_describing_function
from compliantctl.errors import DesignError, ParameterError
from compliantctl.synthesis import coulomb_friction_feedforward

DESIGNS = Path(__file__).resolve().parents[1] / "designs"

# The cCub ankle pitch's drive at the joint (docs/patterns.md, "Why the ankle pitches hunt"):
# F_c = 3.6 N*m, R = 1.38 ohm, K_t = 3.28 N*m/A referred to the joint.
FC, R, KT = 3.6, 1.38, 3.28


@pytest.mark.parametrize("fraction", [1.0, 0.6])
def test_feedforward_is_the_plant_friction_law_as_a_voltage(fraction):
    """(K_t/R) V_ff equals the verify plant's tanh friction law alpha F_c tanh(v/v_s) at given reference
    velocities (analytic points: 0, v_s atanh(1/2) gives half, far beyond v_s the full level, odd)."""
    vs = 0.01
    v = np.array([0.0, vs * math.atanh(0.5), -vs * math.atanh(0.5), 50 * vs, -50 * vs])
    volts = coulomb_friction_feedforward(v, FC, velocity_scale=vs, resistance=R, torque_constant=KT, fraction=fraction)
    torque = KT / R * volts
    expected = fraction * FC * np.array([0.0, 0.5, -0.5, 1.0, -1.0])
    np.testing.assert_allclose(torque, expected, rtol=1e-12, atol=1e-12 * FC)
    assert coulomb_friction_feedforward(1.0, FC, velocity_scale=vs, resistance=R, torque_constant=KT) == \
        pytest.approx(R / KT * FC, rel=1e-12), "a steady current's voltage R i with K_t i = F_c"


@pytest.mark.parametrize("bad", [dict(coulomb_torque=-1.0), dict(velocity_scale=0.0), dict(resistance=math.nan),
                                 dict(fraction=1.5)])
def test_feedforward_refuses_bad_parameters(bad):
    kw = dict(coulomb_torque=FC, velocity_scale=0.01, resistance=R, torque_constant=KT, fraction=1.0) | bad
    fc = kw.pop("coulomb_torque")
    with pytest.raises(DesignError, match="friction feedforward"):
        coulomb_friction_feedforward(0.1, fc, **kw)


def _track_sine(feedforward: bool, *, amplitude=0.2, frequency=0.5, kp=50.0, inertia=0.01, h=2e-5, duration=1.1):
    """A voltage-driven drive (J, K_t, R, back-EMF) with the set-valued Coulomb law (it sticks while
    the drive torque stays within F_c) under V = kp (r - theta) [+ V_ff(r')], r = a sin(wt).
    Returns the time it sticks about the reversal at 0.5 s [s] and the peak error there [rad]."""
    w0 = 2 * math.pi * frequency
    theta, omega, stuck, peak = 0.0, amplitude * w0, 0.0, 0.0
    for k in range(int(duration / h)):
        t = k * h
        r, rd = amplitude * math.sin(w0 * t), amplitude * w0 * math.cos(w0 * t)
        volts = kp * (r - theta)
        if feedforward:
            volts += coulomb_friction_feedforward(rd, FC, velocity_scale=0.01, resistance=R, torque_constant=KT)
        tau = KT / R * (volts - KT * omega)
        if omega == 0.0 and abs(tau) <= FC:
            stuck += h if t > 0.3 else 0.0
        else:
            sign = math.copysign(1.0, omega if omega != 0.0 else tau)
            nxt = omega + h * (tau - FC * sign) / inertia
            omega = 0.0 if omega != 0.0 and nxt * omega < 0 else nxt
            theta += h * omega
        if t > 0.3:
            peak = max(peak, abs(r - theta))
    return stuck, peak


def test_friction_feedforward_shortens_the_stick_at_a_reversal():
    """A single drive with Coulomb friction tracking a slow sine (0.2 rad, 0.5 Hz): without the
    feedforward it sticks at the reversal until the loop's error has swung from +e_b to -e_b,
    e_b = R F_c/(K_t kp) (the closed form of the stick: the parabola r = a - a w^2 t^2/2 moves 2 e_b in
    sqrt(4 e_b/(a w^2)), the motor stopping at the peak: an upper bound, the lagging motor stops
    after it). With it the error need only swing through zero: the stick falls by at least 1.8x
    (measured 0.198 s -> 0.098 s) and the peak error about the reversal by 1.5x (70 -> 40 mrad)."""
    e_b = R * FC / (KT * 50.0)
    bound = math.sqrt(4 * e_b / (0.2 * (2 * math.pi * 0.5) ** 2))
    stick_off, peak_off = _track_sine(False)
    stick_on, peak_on = _track_sine(True)
    assert 0.6 * bound < stick_off <= bound, f"stick without the feedforward {stick_off:.3f} s, bound {bound:.3f} s"
    assert stick_on < stick_off / 1.8, f"the feedforward shortens the stick: {stick_off:.3f} -> {stick_on:.3f} s"
    assert peak_on < peak_off / 1.5, f"and the error at the reversal: {peak_off:.4f} -> {peak_on:.4f} rad"


def _averaged_relay_fundamental(amplitude, level, dither, n=2000):
    """Second algorithm: the relay's output F sign(A sin phi + D sin psi) averaged over the dither's phase
    psi (midpoint rule) and its fundamental in phi taken by quadrature, N = b_1 / A."""
    phi = (np.arange(n) + 0.5) * 2 * math.pi / n
    psi = (np.arange(n) + 0.5) * 2 * math.pi / n
    y = level * np.sign(amplitude * np.sin(phi)[:, None] + dither * np.sin(psi)[None, :]).mean(axis=1)
    return float((y * np.sin(phi)).mean() * 2 / amplitude)


@pytest.mark.parametrize("ratio", [0.05, 0.3, 0.7, 0.95, 1.0, 1.1, 1.5, 3.0])
def test_relay_dither_describing_function_against_averaging(ratio):
    """The closed form (elliptic integrals, A <= D) and the quadrature (A > D) against the direct average
    of the dithered relay's fundamental; the limits 2F/(pi D) at A -> 0 and 8F/(pi^2 D) at A = D."""
    d = 0.2
    closed = relay_dither_describing_function(ratio * d, FC, d)
    assert closed == pytest.approx(_averaged_relay_fundamental(ratio * d, FC, d, n=4000), rel=3e-3)
    assert relay_dither_describing_function(1e-9, FC, d) == pytest.approx(2 * FC / (math.pi * d), rel=1e-9)
    assert relay_dither_describing_function(d, FC, d) == pytest.approx(8 * FC / (math.pi ** 2 * d), rel=1e-12)
    assert closed < relay_describing_function(ratio * d, FC), "the dither lowers the relay's gain"


def test_dither_amplitude_that_removes_the_relay_cycle():
    """D_min = c F g with c = max N D/F (0.8550 by the averaged relay on a fine grid of A/D: the second
    source); at D just above it N(A) g < 1 for every A (no harmonic balance), just below it some A balances.
    For the dance's common mode (g = 0.0511 rad/s per N*m, F_c = 3.6 N*m) D_min = 0.157 rad/s."""
    rho = np.linspace(1.0, 1.25, 26)
    c_avg = max(_averaged_relay_fundamental(r, 1.0, 1.0, n=4000) for r in rho)
    g = 0.0511   # |H| at the dance's common-mode crossing (5.28 Hz, A = 4 F g / pi = 0.234 rad/s predicted)
    d_min = dither_removing_relay_cycle(FC, g)
    assert d_min == pytest.approx(c_avg * FC * g, rel=3e-3)
    assert d_min == pytest.approx(0.157, abs=1e-3)
    amplitudes = np.geomspace(1e-4, 20.0, 300)
    assert np.all(relay_dither_describing_function(amplitudes * d_min, FC, 1.01 * d_min) * g < 1)
    assert np.any(relay_dither_describing_function(amplitudes * d_min, FC, 0.99 * d_min) * g > 1)
    with pytest.raises(ParameterError, match="dither"):
        relay_dither_describing_function(0.3, FC, 0.0)


def _knee_design(tmp_path, fraction):
    from compliantctl.designer import design
    from compliantctl.io.design_file import read_design
    text = (DESIGNS / "ccub-knee-servo.toml").read_text()
    text = text.replace('plant = "../plants/ccub-knee.toml"', f'plant = "{(DESIGNS.parent / "plants" / "ccub-knee.toml").as_posix()}"')
    if fraction:
        text = text.replace("[regulator]\n", f"[regulator]\nfriction_feedforward = {fraction}\n", 1)
    path = tmp_path / f"knee-{fraction}.toml"
    path.write_text(text)
    return design(read_design(path))


def test_designed_friction_feedforward_is_the_drive_friction_law(tmp_path):
    """The designer's friction reference input adds alpha F_c R/K_t (the catalog's Coulomb friction, the
    drive's winding, its polarity) per unit of tanh(v_r/v_s) to the command, leaves the loop as it was
    (every other matrix entry equal to the design without the key), and is not fed to the estimator.
    The gain file carries it (read back equal); the runtime refuses it naming the key."""
    from compliantctl.io.gain_file import load_gains, write_gains
    from compliantctl.parts.drive import friction_torque
    from compliantctl.runtime.runtime import Runtime
    plain, comp = _knee_design(tmp_path, 0), _knee_design(tmp_path, 0.5)
    c0, c1 = plain.controller, comp.controller
    model = comp.spec.model
    drive = model.drives[0]
    extra = [r for r in c1.references if r.startswith("friction_")]
    assert len(extra) == 1 and c1.references[:len(c0.references)] == c0.references
    k = c1.inputs.index("ref_" + extra[0])
    g = float(model.second_order().G[model.drive_coordinates[0], 0])   # torque per volt, signed
    expected = 0.5 * math.copysign(1.0, g) * coulomb_friction_feedforward(
        10.0, friction_torque(drive), velocity_scale=1e-3, resistance=drive.resistance,
        torque_constant=abs(drive.torque_constant))
    assert abs(g) == pytest.approx(abs(drive.torque_constant) / drive.resistance, rel=1e-9)
    assert float(np.asarray(c1.D)[0, k]) == pytest.approx(expected, rel=1e-9) and expected != 0
    np.testing.assert_array_equal(np.asarray(c1.B)[:, k], 0.0)
    np.testing.assert_allclose(np.asarray(c1.D)[:, :k], np.asarray(c0.D), rtol=0, atol=0)
    np.testing.assert_allclose(np.asarray(c1.A), np.asarray(c0.A), rtol=0, atol=0)
    back = load_gains(write_gains(comp.gains, tmp_path / "knee-ff.json")).controller
    np.testing.assert_array_equal(np.asarray(back.D), np.asarray(c1.D))
    assert back.references == c1.references
    with pytest.raises(DesignError, match="friction_feedforward"):
        Runtime.from_gains(comp.gains, model)
    Runtime.from_gains(plain.gains, model)   # absent key: as before


def test_trajectory_gives_the_smooth_sign_of_the_reference_velocity():
    """friction_<joint> = tanh(v(t)/v_s) of the trajectory's motor velocity, else its joint velocity (linear between samples)."""
    from compliantctl.synthesis import FRICTION_VELOCITY_SCALE
    from compliantctl.verify.scenarios.joint_trajectory import JointTrajectory
    t = np.array([0.0, 1.0, 2.0])
    traj = JointTrajectory(joint_names=("knee",), time=t, angles=np.zeros((3, 1)),
                           velocities=np.array([[0.0], [2 * FRICTION_VELOCITY_SCALE], [-0.5]]))
    assert "friction_knee" in traj.outputs()
    sig = traj.signal("friction_knee")
    np.testing.assert_allclose(sig(np.array([0.0, 0.5, 1.0, 2.0])), np.tanh([0.0, 1.0, 2.0, -50.0]), rtol=1e-12)
    motor = JointTrajectory(joint_names=("knee",), time=t, angles=np.zeros((3, 1)), velocities=np.zeros((3, 1)),
                            motor_velocities=np.array([[0.0], [-FRICTION_VELOCITY_SCALE], [0.3]]))
    np.testing.assert_allclose(motor.signal("friction_knee")(np.array([1.0, 2.0])), np.tanh([-1.0, 30.0]), rtol=1e-12,
                               err_msg="the motor's reference velocity where the trajectory has it")
