"""Gearbox torques at touchdown against the legs' linear double-support model.

Independent source: the linearised double-support plant ``plants/ccub-legs-double.toml`` (coordinate
partitioning, tangent springs, its own state space) started from the post-impact velocities and
simulated by python-control; for a slow landing (2 cm/s) the nonlinear transient (closed chain by
Lagrange multipliers, the harmonic drives' torque curves, back-EMF) must follow it.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

pytest.importorskip("pinocchio")

import control  # noqa: E402

import compliantctl  # noqa: E402
from compliantctl.errors import ParameterError  # noqa: E402
from compliantctl.legs.actuators import transmission_matrix  # noqa: E402
from compliantctl.legs.nonlinear import LegsDynamics  # noqa: E402
from compliantctl.legs.support import Support, stance_basis, welded_configuration  # noqa: E402
from compliantctl.legs.touchdown_load import touchdown_gearbox_load  # noqa: E402

from conftest import REPO  # noqa: E402

DOUBLE = REPO / "plants" / "ccub-legs-double.toml"


@pytest.fixture(scope="module")
def slow_landing():
    """The double-support plant's equilibrium, reached by the left sole landing at 2 cm/s."""
    double = compliantctl.load_plant(DOUBLE)
    op = double.operating_point
    params = replace(double.params, support=Support(mode="single_right"), sign_convention="swing_reversed",
                     independent=None, saved_operating_point=None)
    eng = params.engine()
    theta = np.array(op.joint_angles)
    q = welded_configuration(eng, theta, "r_sole")
    j2 = eng.frame_jacobian(q, "l_sole") @ stance_basis(eng, q, "r_sole")
    theta_dot = np.linalg.pinv(j2) @ np.array([0.0, 0.0, -0.02, 0.0, 0.0, 0.0])
    r = transmission_matrix(params.actuators, params.joint_names)
    x = np.concatenate([theta, np.array(op.motor_angles), theta_dot, r @ theta_dot])
    command = LegsDynamics(double.params).holding_commands(op)
    load = touchdown_gearbox_load(params, x, command, duration=0.03)
    return double, params, x, r, load


def test_touchdown_transient_follows_the_linear_double_support_model(slow_landing):
    double, params, x, r, load = slow_landing
    names = tuple(params.joint_names)
    sys = double.ss(outputs=[f"tau_{j}" for j in names])
    independent = [names.index(j) for j in double.independent_joints]
    # linear states: [z, θm deviations, z', θm']; the impact leaves positions at the operating point
    x0 = np.concatenate([np.zeros(4 + 10), load.impact.joint_rates_after[independent], x[30:]])
    linear = np.array(control.initial_response(sys, load.times, x0).outputs).T + load.spring_torque_before
    deviation = np.abs(load.spring_torques - load.spring_torque_before).max(axis=0)
    error = np.abs(linear - load.spring_torques).max(axis=0)
    # 2 cm/s keeps every spring near its tangent: the second-order terms measured ~1 % of the swing
    assert np.all(error <= 0.03 * deviation + 1e-3), \
        f"nonlinear vs linear spring torques: error {error.round(4)} N m for swings {deviation.round(4)} N m"
    assert deviation.max() > 1.0, "the landing loads the drives (the check is not on a flat line)"


def test_spring_torque_jumps_by_the_damper_only_and_peaks_later(slow_landing):
    _, params, x, r, load = slow_landing
    jump = r @ (load.impact.joint_rates_after - load.impact.joint_rates_before)
    damping = np.array([a.damping for a in params.actuators])
    # no impulse through a compliant drive: the deflection is kept, the damper feels −R Δθ'
    assert np.allclose(load.spring_torque_after - load.spring_torque_before, -damping * jump, rtol=1e-9, atol=1e-12)
    hip_roll = params.joint_names.index("l_hip_roll")
    assert load.peak("l_hip_roll") > 3 * abs(load.spring_torque_after[hip_roll]), \
        "the rotor winding the spring up dominates the hip roll's load"
    assert np.all(np.abs(load.rigid_gearbox_impulse) > 0.0), "a rigid drive's gearbox takes an impulse"
    catalog = {"r_hip_roll": 55.0, "r_ankle_roll": 31.0}  # CSD-17-100 and CSD-14-100 peak torques (seed section 9)
    for joint, peak in catalog.items():
        assert load.gearbox_peak_torque[params.joint_names.index(joint)] == peak, f"{joint}'s gearbox peak"
    assert load.over_gearbox_peak == (), "a 2 cm/s landing stays under every gearbox's peak"


def test_touchdown_load_rejects_bad_input(slow_landing):
    double, params, x, _, _ = slow_landing
    with pytest.raises(ParameterError, match=r"command must have shape \(10,\)"):
        touchdown_gearbox_load(params, x, np.zeros(3))
    with pytest.raises(ParameterError, match="must be > 0 s"):
        touchdown_gearbox_load(params, x, np.zeros(10), duration=-1.0)
    with pytest.raises(ParameterError, match="unknown joint"):
        slow_landing[4].peak("neck")
