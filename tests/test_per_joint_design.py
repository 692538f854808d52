"""The decentralised (per-joint) servo design: its model, its blocks, and the joined controller.

- The per-joint drive model's motor row equals the legs' own linear model's (built by
  compliantctl.legs.linearize from the whole multibody: the rotor meets its spring only), given
  the model's tangent stiffness.
- The link inertias are the diagonal of the welded chain's mass matrix, against a fresh Pinocchio
  model's CRBA with the stance foot's constraint eliminated by hand.
- Each joint's block of the design of designs/ccub-walk-tracking.toml equals the LQR gain from
  scipy's ``solve_discrete_are`` on that joint's integral-augmented model with the file's Bryson
  weights (built here by hand), and python-control's ``dlqr`` (SLICOT) to its own accuracy; the
  gains between joints are exactly zero.
- The assembled controller's blocks equal the controllers assembled joint by joint.
"""

from __future__ import annotations

import math

import control
import numpy as np
import pytest
import scipy.linalg

pin = pytest.importorskip("pinocchio")

import compliantctl  # noqa: E402
from compliantctl import designer  # noqa: E402
from compliantctl.errors import DesignError  # noqa: E402
from compliantctl.io.design_file import read_design  # noqa: E402
from compliantctl.legs.joint_drive import joint_drive_model, welded_inertias  # noqa: E402
from compliantctl.legs.support import welded_configuration  # noqa: E402
from compliantctl.synthesis import assemble_controller, discretize, kalman, servo_lqr  # noqa: E402
from compliantctl.synthesis.block_diagonal import block_diagonal_kalman, block_diagonal_model, \
    block_diagonal_servo  # noqa: E402

from conftest import REPO  # noqa: E402

LEGS = REPO / "plants" / "ccub-legs.toml"
DESIGN = REPO / "designs" / "ccub-walk-tracking.toml"


@pytest.fixture(scope="module")
def legs():
    return compliantctl.load_plant(LEGS)


def test_the_joint_model_has_the_legs_motor_row(legs):
    params = legs.params
    sys = legs.ss(list(legs.output_names))
    states = list(sys.state_labels)
    a, b = np.array(sys.A), np.array(sys.B)
    for joint in ("r_knee", "r_ankle_pitch", "l_ankle_roll"):
        one = joint_drive_model(params, joint, 0.5, stiffness=legs.tangent_stiffness[joint])
        cols = [states.index(s) for s in one.state_labels]
        row = states.index(f"theta_m_{joint}_dot")
        assert np.allclose(np.array(one.A)[3], a[row, cols], rtol=1e-12, atol=0), joint
        others = [i for i in range(len(states)) if i not in cols]
        assert np.all(a[row, others] == 0), "the rotor meets only its own spring"
        command = list(sys.input_labels).index(f"V_{joint}")
        assert np.array(one.B)[3, 0] == pytest.approx(b[row, command], rel=1e-12)


def test_link_inertias_are_the_welded_mass_matrix_diagonal(legs):
    params = legs.params
    theta = np.array(legs.operating_point.joint_angles)
    got = welded_inertias(params, theta)
    model = pin.buildModelFromUrdf(str(params.urdf), pin.JointModelFreeFlyer())
    data = model.createData()
    idx = [model.joints[model.getJointId(j)].idx_v for j in params.joint_names]
    for row, sole in enumerate(("r_sole", "l_sole")):
        q = welded_configuration(params.engine(), theta, sole)
        mass = pin.crba(model, data, q)
        mass = np.triu(mass) + np.triu(mass, 1).T
        jc = pin.computeFrameJacobian(model, data, q, model.getFrameId(sole), pin.LOCAL)
        n1 = np.zeros((model.nv, len(idx)))
        n1[idx, np.arange(len(idx))] = 1.0
        n1[:6] = -np.linalg.solve(jc[:, :6], jc[:, idx])   # the base moves so that the sole stays
        assert np.allclose(got[row], np.diag(n1.T @ mass @ n1), rtol=1e-10, atol=1e-12)
    swing_ankle = list(params.joint_names).index("l_ankle_pitch")
    assert got[0, swing_ankle] < 0.01 < 1.0 < got[1, swing_ankle], "the foot alone, or the whole body"


@pytest.fixture(scope="module")
def parts():
    spec = designer.resolve_design(read_design(DESIGN))
    return spec, designer._per_joint_parts(spec)


def test_each_joint_block_is_python_controls_dlqr(parts):
    spec, (sys_d, servo, _) = parts
    params = spec.model.params
    inertia = welded_inertias(params, np.array(spec.model.operating_point.joint_angles)).min(axis=0)
    deg = math.pi / 180
    states, commands = list(servo.states), list(servo.inputs)
    integ = [f"xi_{o}" for o in servo.integral_outputs]
    for j, joint in enumerate(params.joint_names):
        one = discretize(joint_drive_model(params, joint, float(inertia[j])), 1e-3, delay_steps=1,
                         commands=[f"V_{joint}"])
        a, bu = np.array(one.A), np.array(one.B)[:, :1]
        nx = a.shape[0]
        c_i = np.zeros((1, nx))
        c_i[0, 1] = 1.0                               # the motor angle, integrated
        a_aug = np.block([[a, np.zeros((nx, 1))], [1e-3 * c_i, np.eye(1)]])
        b_aug = np.vstack([bu, np.zeros((1, 1))])
        knee_rate = 1 / (20 * deg) ** 2 if joint.endswith("knee") else 0.0   # the knees' joint rate (the ring)
        q = np.diag([1 / (0.5 * deg) ** 2, 1 / (0.1 * deg) ** 2, knee_rate, 1 / (20 * deg) ** 2, 0, 1 / 2e-3 ** 2])
        r = np.array([[1 / 24.0 ** 2]])
        s_ref = scipy.linalg.solve_discrete_are(a_aug, b_aug, q, r)
        k_ref = np.linalg.solve(r + b_aug.T @ s_ref @ b_aug, b_aug.T @ s_ref @ a_aug)
        k_slicot, _, _ = control.dlqr(a_aug, b_aug, q, r)
        row = commands.index(f"V_{joint}")
        cols = [states.index(s) for s in one.state_labels]
        got = np.concatenate([servo.K[row, cols], servo.Ki[row, [integ.index(f"xi_theta_m_{joint}")]]])
        assert np.allclose(got, k_ref[0], rtol=1e-8, atol=1e-10 * np.abs(k_ref).max()), joint
        # SLICOT's (python-control) solution of this stiff DARE leaves a relative residual ~5e-7,
        # so its integrator gain is off by up to 3e-4; the others agree to ~2e-6
        assert np.allclose(got, k_slicot[0], rtol=1e-3, atol=0), joint
        others = [c for c in range(len(states)) if c not in cols]
        assert np.all(servo.K[row, others] == 0) and np.count_nonzero(servo.Ki[row]) == 1, "no gain between joints"


def test_the_joined_controller_is_the_joint_controllers_side_by_side(legs):
    params = legs.params
    inertia = welded_inertias(params, np.array(legs.operating_point.joint_angles)).min(axis=0)
    models, servos, filters, controllers = [], [], [], []
    for joint in ("r_knee", "r_ankle_pitch", "l_hip_roll"):
        j = list(params.joint_names).index(joint)
        sys_d = discretize(joint_drive_model(params, joint, float(inertia[j])), 1e-3, delay_steps=1,
                           commands=[f"V_{joint}"])
        servo = servo_lqr(sys_d, {f"theta_m_{joint}": 3e5, f"theta_{joint}": 1e4}, {f"V_{joint}": 1 / 576},
                          inputs=[f"V_{joint}"], references=[f"theta_m_{joint}"], integral={f"theta_m_{joint}": 2.5e5})
        kf = kalman(sys_d, sensors=[f"theta_m_{joint}", f"theta_{joint}"],
                    process_noise={f"u_prev_V_{joint}": 0.04, f"tau_L_{joint}": 4.0},
                    measurement_noise={f"theta_m_{joint}": 1.2e-12, f"theta_{joint}": 1.2e-8})
        models.append(sys_d), servos.append(servo), filters.append(kf)
        controllers.append(assemble_controller(sys_d, servo, kf, form="current"))
    joined = assemble_controller(block_diagonal_model(models), block_diagonal_servo(servos),
                                 block_diagonal_kalman(filters), form="current")
    assert joined.inputs == tuple(s for c in controllers for s in c.measurements) + tuple(
        f"ref_{r}" for c in controllers for r in c.references), "all sensors first, then all references"
    for c in controllers:
        rows = [joined.states.index(s) for s in c.states]
        cols = [joined.inputs.index(s) for s in c.inputs]
        outs = [joined.outputs.index(s) for s in c.outputs]
        scale = max(np.abs(c.A).max(), np.abs(c.B).max(), np.abs(c.C).max(), np.abs(c.D).max())
        for got, ref in ((joined.A[np.ix_(rows, rows)], c.A), (joined.B[np.ix_(rows, cols)], c.B),
                         (joined.C[np.ix_(outs, rows)], c.C), (joined.D[np.ix_(outs, cols)], c.D)):
            assert np.allclose(got, ref, rtol=1e-12, atol=1e-12 * scale)
        other_rows = [i for i in range(len(joined.states)) if i not in rows]
        other_cols = [i for i in range(len(joined.inputs)) if i not in cols]
        assert np.all(joined.A[np.ix_(rows, other_rows)] == 0) and np.all(joined.B[np.ix_(rows, other_cols)] == 0)
        assert np.all(joined.D[np.ix_(outs, other_cols)] == 0)


def test_names_shared_by_two_parts_are_refused(legs):
    sys_d = discretize(joint_drive_model(legs.params, "r_knee", 0.5), 1e-3)
    with pytest.raises(DesignError, match="more than one part"):
        block_diagonal_model([sys_d, sys_d])
