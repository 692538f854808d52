"""The compiled posture solver and the batched multibody ZMP give the Python path's numbers.

Second algorithm: :func:`compliantctl.legs.ik.solve_posture` (Pinocchio's frame Jacobians, N_1,
Jlog3 and numpy's factorisations) against the same iteration compiled from adam's kinematics
with algorithmic-differentiation Jacobians and a Cholesky solve. The iterates agree up to
rounding, so the tolerances are far tighter than the IK tolerance's effect (1e-10 m or rad on the
tasks): 1e-8 rad on the joint angles and, through the second differences (x 1/T_s^2 = 1e4 at
10 ms), 1e-6 m on the multibody ZMP.
"""

from __future__ import annotations

import numpy as np
import pytest

pytest.importorskip("pinocchio")
pytest.importorskip("adam")

from compliantctl.compile_cache import c_compiler  # noqa: E402
from compliantctl.legs.actuators import transmission_matrix  # noqa: E402
from compliantctl.legs.engine import load_engine  # noqa: E402
from compliantctl.legs.ik import IKTarget, solve_posture  # noqa: E402
from compliantctl.walking.multibody import multibody_zmp, multibody_zmps  # noqa: E402
from compliantctl.walking.stage1 import plan_com  # noqa: E402
from compliantctl.walking.two_stage import generate_pattern  # noqa: E402
from compliantctl.walking.whole_body import SUPPORTS, _compiled_solver, drive_loads, whole_body_motion  # noqa: E402

from test_walking_stage2 import DANCE, LEGS, WALK  # noqa: E402

pytestmark = pytest.mark.skipif(c_compiler() is None, reason="no C compiler")


@pytest.fixture(scope="module")
def engine():
    return load_engine(LEGS.urdf, LEGS.joint_names, dict(LEGS.locked_joints), LEGS.lock_unlisted)


@pytest.fixture(scope="module")
def solver(engine):
    compiled = _compiled_solver(engine)
    assert compiled is not None, "adam, CasADi and a compiler are here: the compiled solver must be used"
    return compiled


@pytest.fixture(scope="module")
def start(engine):
    posture = dict(LEGS.posture)
    return np.array([posture[j] for j in engine.joint_names])


def test_compiled_iteration_is_solve_posture_in_every_support(engine, solver, start):
    """Each support's targets along the walk (single right, single left, double): same posture, same iterations."""
    plan = plan_com(WALK)
    ref = plan.reference
    seen = set()
    for k in range(0, ref.time.size, 7):
        phase = str(ref.phase[k])
        seen.add(phase)
        stance, other = (ref.left_foot[k], ref.right_foot[k]) if phase == "single_left" else \
            (ref.right_foot[k], ref.left_foot[k])
        reference = solve_posture(engine, SUPPORTS[phase], IKTarget(com=plan.com[k] - stance,
                                                                    foot_position=other - stance,
                                                                    foot_rotation=np.eye(3), base_rotation=np.eye(3)),
                                  start)
        target = np.concatenate([plan.com[k] - stance, other - stance, np.eye(3).ravel(), np.eye(3).ravel()])
        theta, iterations, com, _, _ = solver.solve(phase, target, start)
        expected = np.array([reference.joint_angles[j] for j in engine.joint_names])
        np.testing.assert_allclose(theta, expected, rtol=0, atol=1e-8, err_msg=f"{phase} at t = {ref.time[k]}")
        assert iterations == reference.iterations, f"{phase} at t = {ref.time[k]}: the same iteration"
        np.testing.assert_allclose(com, plan.com[k] - stance, rtol=0, atol=1e-9, err_msg="COM at the solution")
    assert seen == {"double", "single_right", "single_left"}


@pytest.mark.parametrize("spec", [WALK, DANCE], ids=["walk", "dance"])
def test_compiled_pattern_is_the_python_pattern(spec):
    fast = generate_pattern(spec, LEGS)
    slow = generate_pattern(spec, LEGS, compiled=False)
    np.testing.assert_allclose(fast.joint_angles, slow.joint_angles, rtol=0, atol=1e-8, err_msg="joint angles")
    np.testing.assert_allclose(fast.configurations, slow.configurations, rtol=0, atol=1e-8, err_msg="configurations")
    np.testing.assert_allclose(fast.com, slow.com, rtol=0, atol=1e-9, err_msg="COM")
    np.testing.assert_allclose(fast.multibody_zmp, slow.multibody_zmp, rtol=0, atol=1e-6, err_msg="multibody ZMP")
    np.testing.assert_allclose(fast.joint_torques, slow.joint_torques, rtol=0, atol=1e-6, err_msg="joint torques")


def test_batched_multibody_zmp_is_the_per_sample_one(engine, start):
    plan = plan_com(DANCE)
    motion = whole_body_motion(engine, plan, start)
    one_by_one = np.array([multibody_zmp(engine, q, v, a) for q, v, a in
                           zip(motion.configurations, motion.velocities, motion.accelerations)])
    np.testing.assert_allclose(motion.zmp, one_by_one, rtol=0, atol=1e-12, err_msg="the same wrench, batched")


def test_motor_angles_add_each_drives_deflection(engine, start):
    """θ_m = R θ + δ(R⁻ᵀ τ) sample by sample, with each drive's scalar deflection."""
    plan = plan_com(DANCE)
    motion = whole_body_motion(engine, plan, start)
    torques, motors = drive_loads(engine, LEGS.actuators, motion, plan.reference.phase)
    r = transmission_matrix(LEGS.actuators, engine.joint_names)
    for k in range(0, motion.joint_angles.shape[0], 17):
        spring = np.linalg.solve(r.T, torques[k])
        expected = r @ motion.joint_angles[k] + np.array([a.deflection_at(float(spring[j]))
                                                          for j, a in enumerate(LEGS.actuators)])
        np.testing.assert_allclose(motors[k], expected, rtol=0, atol=1e-12, err_msg=f"sample {k}")


def test_a_failed_compile_warns_and_leaves_the_python_path(engine, tmp_path, monkeypatch):
    import shutil

    from compliantctl.compile_cache import CompileCacheWarning
    failing = shutil.which("false")
    if failing is None:
        pytest.skip("no 'false' program to stand in for a broken compiler")
    monkeypatch.setenv("CC", failing)
    monkeypatch.setenv("COMPLIANTCTL_CACHE", str(tmp_path / "cache"))
    with pytest.warns(CompileCacheWarning, match="inverse kinematics run in Python"):
        assert _compiled_solver.__wrapped__(engine) is None
