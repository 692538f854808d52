"""The gearbox's stiffening curve in the impact simulation and the stiffness tuning (issue 14).

Hand case: the 1-DOF joint of :mod:`impact_models` (link J_L on a lever r, gravity along the axis,
so no motion torque to hold) with a drive whose gearbox curve stiffens from 300 to 3000 N m/rad at
2 N m, behind a joint spring k = 600 N m/rad, hits an undamped Hertz wall at 5 rad/s. The spring
law is written here by hand: the same torque T goes through the spring and the gearbox, so the
deflections add,

    φ(T) = T/k + T/K1                       (|T| ≤ T1),
    φ(T) = T/k + T1/K1 + (|T| − T1)/K2      (|T| > T1, odd),

inverted per segment, and the equations of motion

    J_L θ'' = τ_s − F r cos θ,   J_m θm'' = −τ_s,   τ_s = T(θm − θ),   F = k_c max(r sin θ, 0)^1.5

are integrated by scipy's DOP853 (a second integrator, adaptive, 8th order) at tight tolerances.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import compliantctl
from compliantctl.parts.stiffness import StiffnessCurve

pytest.importorskip("pinocchio")

from compliantctl.impact import ArmParams, HertzContact, SerialArm  # noqa: E402
from compliantctl.impact.simulate import ImpactStart, simulate_impact  # noqa: E402
from compliantctl.impact.tuning import tune_joint_stiffnesses  # noqa: E402
from compliantctl.legs.actuators import JointActuator  # noqa: E402

from impact_models import IC, MASS, ONE_JOINT_URDF, R  # noqa: E402

JM, K, OMEGA0 = 0.05, 600.0, 5.0
K1, K2, T1 = 300.0, 3000.0, 2.0
JL = MASS * R ** 2 + IC
CONTACT = HertzContact(damping=0.0)  # k_c = 1e6, e = 1.5
START = ImpactStart(q=np.zeros(1), joint_velocities=np.array([OMEGA0]), joint_accelerations=np.zeros(1),
                    force_direction=np.array([0.0, 1.0, 0.0]))
DURATION = 0.05


def arm_with(k: float, tmp: Path) -> SerialArm:
    path = tmp / "one.urdf"
    path.write_text(ONE_JOINT_URDF)
    catalog_drive = compliantctl.load_plant(Path(__file__).resolve().parents[1] / "plants" / "arm4.toml").actuators[0].drive
    gearbox = replace(catalog_drive.gearbox, stiffness_curve=StiffnessCurve(stiffnesses=(K1, K2), break_torques=(T1,)))
    drive = replace(catalog_drive, rotor_inertia=JM, viscous_damping=0.0, gearbox=gearbox)
    act = JointActuator(joint="j", kind="harmonic", drive=drive, stiffness=k)
    return SerialArm(ArmParams(name="one", urdf=path, joint_names=("j",), actuators=(act,), end_effector="tip",
                               gravity=(0.0, 0.0, -9.81)))


def hand_torque(phi: float, k: float) -> float:
    """T(φ) of the spring k in series with the curve (module docstring), by hand."""
    c1 = 1.0 / k + 1.0 / K1
    phi1 = T1 * c1
    a = abs(phi)
    t = a / c1 if a <= phi1 else T1 + (a - phi1) / (1.0 / k + 1.0 / K2)
    return float(np.sign(phi) * t)


def hand_peak(k: float) -> float:
    """max |τ_s| over DURATION by DOP853 on the hand-written equations."""
    def rhs(_, y):
        th, thm, thd, thmd = y
        tau = hand_torque(thm - th, k)
        force = CONTACT.stiffness * max(R * np.sin(th), 0.0) ** 1.5
        return [thd, thmd, (tau - force * R * np.cos(th)) / JL, -tau / JM]
    sol = solve_ivp(rhs, (0.0, DURATION), [0.0, 0.0, OMEGA0, OMEGA0], method="DOP853", rtol=1e-11, atol=1e-13,
                    max_step=2e-5, dense_output=True)
    assert sol.success, sol.message
    t = np.linspace(0.0, DURATION, 200001)
    y = sol.sol(t)
    return float(max(abs(hand_torque(a - b, k)) for a, b in zip(y[1], y[0])))


def test_the_spring_law_is_the_joint_spring_in_series_with_the_gearbox_curve(tmp_path):
    curve = arm_with(K, tmp_path).spring_curves()[0]
    for phi in (-0.05, -0.008, 0.0, 0.004, 0.01, 0.05):
        assert np.isclose(curve.torque(phi), hand_torque(phi, K), rtol=1e-12, atol=1e-12), phi
    linear = arm_with(K, tmp_path).spring_curves(gearbox_curve=False)[0]
    assert linear.stiffnesses == (K,) and linear.break_torques == ()


@pytest.mark.parametrize("backend", ["compiled", "python"])
def test_peak_torque_with_the_curve_matches_a_second_integrator(tmp_path, backend):
    if backend == "compiled":
        pytest.importorskip("adam")
    arm = arm_with(K, tmp_path)
    resp = simulate_impact(arm, START, contact=CONTACT, duration=DURATION, time_step=1e-5, backend=backend)
    expected = hand_peak(K)
    assert expected > 2 * T1, "the case must load the gearbox past its break torque"
    # RK4 at 1e-5 s (2e-6 s moves the peak by 1e-7 relative) and the peak sampled per step
    # (|τ''| h² / 8 ~ 1e-5 relative) against DOP853's 1e-11
    assert np.isclose(resp.peak_spring_torques[0], expected, rtol=1e-4), (resp.peak_spring_torques[0], expected)
    # the curve matters here: the spring alone (a rigid gearbox) gives another peak
    rigid = simulate_impact(arm, START, contact=CONTACT, duration=DURATION, time_step=1e-5, backend=backend,
                            gearbox_curve=False).peak_spring_torques[0]
    assert abs(rigid - expected) > 0.05 * expected, (rigid, expected)


def test_tuned_spring_meets_the_limit_with_the_curve_by_the_second_integrator(tmp_path):
    limit, margin = 30.0, 0.01  # the peak lies inside the simulated 50 ms for k near the answer
    arm = arm_with(300.0, tmp_path)
    res = tune_joint_stiffnesses(arm, START, limits=[limit], k_min=20.0, k_max=1e4, margin=margin,
                                 contact=CONTACT, duration=DURATION, time_step=1e-5)
    assert res.safe and res.converged, res
    k = float(res.stiffnesses[0])
    peak = hand_peak(k)
    # within the tuner's band [(1 − 2m), 1] × limit, checked by the independent integrator (1e-3 slack
    # for RK4 at 1e-5 s against DOP853)
    assert (1 - 2 * margin) * limit * (1 - 1e-3) <= peak <= limit * (1 + 1e-3), (k, peak)
