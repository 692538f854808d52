"""Exchange of support (2.49)–(2.51) and the touchdown event, against world kinematics.

Independent source: Pinocchio's forward kinematics on a fresh model of the same URDF, evaluated
with each support's welded configuration and mapped into one world frame; the swapped state must
put every body at the same place with the same velocity. The event location is checked against a
closed-form fall time, and a short run across touchdown + exchange must be continuous in world
coordinates.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

import compliantctl  # noqa: E402
from compliantctl.errors import ParameterError  # noqa: E402
from compliantctl.legs.actuators import transmission_matrix  # noqa: E402
from compliantctl.legs.hybrid_events import CubicHermite, locate_crossing, swing_sole_velocity, \
    touchdown_guard  # noqa: E402
from compliantctl.legs.impact_map import touchdown_state  # noqa: E402
from compliantctl.legs.nonlinear import LegsDynamics  # noqa: E402
from compliantctl.legs.operating_point import static_equilibrium  # noqa: E402
from compliantctl.legs.support import Support, stance_basis, welded_configuration  # noqa: E402
from compliantctl.legs.support_exchange import exchange_permutation, exchange_support, \
    touchdown_and_exchange  # noqa: E402

from conftest import REPO  # noqa: E402

DOUBLE = REPO / "plants" / "ccub-legs-double.toml"


@pytest.fixture(scope="module")
def landing():
    """Single support on the right foot at the double-support plant's posture (left sole flat on the
    ground), with the holding motor angles and commands of that welded posture."""
    double = compliantctl.load_plant(DOUBLE)
    params = replace(double.params, support=Support(mode="single_right"), sign_convention="swing_reversed",
                     independent=None, saved_operating_point=None)
    eng = params.engine()
    op = static_equilibrium(eng, params.actuators, params.support, np.array(double.operating_point.joint_angles))
    return params, op


def _sole_rate_jacobian(params, theta):
    eng = params.engine()
    q = welded_configuration(eng, theta, params.support.stance_frame)
    return eng.frame_jacobian(q, params.support.swing_frame) @ stance_basis(eng, q, params.support.stance_frame)


def _state(params, op, sole_twist, theta=None, seed=0, spread=0.2):
    """x = [θ, θm, θ', θm'] with the swing sole moving at ``sole_twist`` and the drives undeflected."""
    theta = np.array(op.joint_angles) if theta is None else theta
    rng = np.random.default_rng(seed)
    thd = np.linalg.pinv(_sole_rate_jacobian(params, theta)) @ np.asarray(sole_twist) + spread * rng.normal(size=10)
    r = transmission_matrix(params.actuators, params.joint_names)
    return np.concatenate([theta, np.array(op.motor_angles) + r @ (theta - np.array(op.joint_angles)), thd, r @ thd])


def _world_bodies(params, x, to_world=None, velocity=None):
    """Every joint's placement and spatial velocity (world frame) by a fresh Pinocchio model
    (the floating-base ``velocity`` if given, else the welded one of the joint rates)."""
    eng = params.engine()
    n = len(params.joint_names)
    q = welded_configuration(eng, x[:n], params.support.stance_frame)
    v = stance_basis(eng, q, params.support.stance_frame) @ x[2 * n:3 * n] if velocity is None else velocity
    model = pin.buildModelFromUrdf(str(params.urdf), pin.JointModelFreeFlyer())
    assert model.nq == eng.model.nq and [j for j in model.names] == [j for j in eng.model.names]
    data = model.createData()
    pin.forwardKinematics(model, data, q, v)
    world = pin.SE3.Identity() if to_world is None else pin.SE3(*to_world)
    out = {}
    for jid in range(1, model.njoints):
        placement = world * data.oMi[jid]
        twist = world.act(data.oMi[jid].act(data.v[jid]))  # spatial velocity in world coordinates
        out[model.names[jid]] = (placement.homogeneous, twist.vector)
    return out


def test_exchange_swaps_blocks_by_2_49(landing):
    params, op = landing
    x_b, _ = touchdown_state(params, _state(params, op, [0.0, 0.0, -0.3, 0.0, 0.0, 0.0]))
    ex = exchange_support(params, x_b)
    names_b, names_a = tuple(params.joint_names), tuple(ex.params.joint_names)
    assert names_a[:5] == names_b[5:] and names_a[5:] == names_b[:5], "stance leg first after: the old swing leg"
    assert ex.params.support.mode == "single_left" and ex.params.support.stance_frame == "l_sole"
    for part in range(4):  # θ, θm, θ', θm': [stance; swing]^a = [swing; stance]^b
        a, b = ex.state[10 * part:10 * part + 10], x_b[10 * part:10 * part + 10]
        assert np.array_equal(a[:5], b[5:]) and np.array_equal(a[5:], b[:5]), f"part {part} not swapped"
    assert [a.joint for a in ex.params.actuators] == list(names_a), "actuators follow their joints"
    _, perm = exchange_permutation(names_b)
    assert np.array_equal(perm @ perm, np.eye(10)), "exchanging twice is the identity"
    # the springs see the same deflections: the same torque in every physical drive
    tau_b = dict(zip(names_b, LegsDynamics(params).spring_torques(*np.split(x_b, 4))))
    tau_a = dict(zip(names_a, LegsDynamics(ex.params).spring_torques(*np.split(ex.state, 4))))
    assert all(tau_a[j] == pytest.approx(tau_b[j], rel=1e-12, abs=1e-12) for j in names_b), "drive torques moved"


def test_exchange_reproduces_world_positions_and_velocities(landing):
    """Every body, before (right sole welded) and after (left sole welded), in one world frame."""
    params, op = landing
    x_b, _ = touchdown_state(params, _state(params, op, [0.05, 0.0, -0.4, 0.0, 0.1, 0.0], seed=4))
    ex = exchange_support(params, x_b)
    before = _world_bodies(params, x_b)
    after = _world_bodies(ex.params, ex.state, to_world=ex.world_from_new)
    assert ex.tilt < 1e-6, f"the double-support posture has both soles flat (tilt {ex.tilt})"
    for body, (placement, twist) in before.items():
        assert np.allclose(after[body][0], placement, rtol=0, atol=1e-12), f"{body} moved at the exchange"
        assert np.allclose(after[body][1], twist, rtol=0, atol=1e-10), f"{body}'s velocity changed at the exchange"
    assert ex.new_stance_speed < 1e-10


def test_released_stance_touchdown_then_exchange_keeps_world_velocities(landing):
    """The old stance sole released at the impact (compass-gait style): the floating-base v⁺ is
    what the new support's welded formulation reproduces, body by body."""
    params, op = landing
    x = _state(params, op, [0.05, 0.0, -0.4, 0.0, 0.1, 0.0], seed=5)
    ex, impact = touchdown_and_exchange(params, x, stance_holds=False)
    before = _world_bodies(params, x, velocity=impact.velocity_after)
    after = _world_bodies(ex.params, ex.state, to_world=ex.world_from_new)
    for body, (placement, twist) in before.items():
        assert np.allclose(after[body][0], placement, rtol=0, atol=1e-12), f"{body} moved at the exchange"
        assert np.allclose(after[body][1], twist, rtol=0, atol=1e-10), f"{body}'s velocity differs from v+"
    eng = params.engine()
    q = welded_configuration(eng, x[:10], "r_sole")
    assert np.abs(eng.frame_jacobian(q, "r_sole") @ impact.velocity_after).max() > 1e-3, "the old stance sole lifts"
    with pytest.raises(ParameterError, match="apply the touchdown impact first"):
        exchange_support(params, np.concatenate([x[:20], impact.joint_rates_after, x[30:]]))  # without v+
    held, held_impact = touchdown_and_exchange(params, x)
    assert np.array_equal(held.state, exchange_support(params, touchdown_state(params, x)[0]).state)
    assert held_impact.energy_loss > impact.energy_loss > 0.0, "holding the stance sole dissipates more"


def test_exchange_keeps_the_robot_encoder_signs(landing):
    params, op = landing
    x_b, _ = touchdown_state(params, _state(params, op, [0.0, 0.0, -0.3, 0.0, 0.0, 0.0]))
    ex = exchange_support(params, x_b)
    old, names_b = params.signs, tuple(params.joint_names)
    assert np.array_equal(np.diag(old.w), [1.0] * 5 + [-1.0] * 5), "before: the seed's W (2.51)"
    robot_b = dict(zip(names_b, old.joint_to_robot(x_b[:10])))
    robot_a = dict(zip(ex.params.joint_names, ex.signs.joint_to_robot(ex.state[:10])))
    motor_b = dict(zip(names_b, old.motor_to_robot(x_b[10:20])))
    motor_a = dict(zip(ex.params.joint_names, ex.signs.motor_to_robot(ex.state[10:20])))
    for j in names_b:
        assert robot_a[j] == robot_b[j] and motor_a[j] == motor_b[j], f"{j}: encoder reading changed"
    # 2.51 taken afresh for the new support reverses the new swing leg instead: every leg joint flips
    fresh = ex.params.signs
    assert np.array_equal(np.diag(fresh.w), np.diag(old.w)), "stance-first W of the new support"
    assert np.array_equal(np.diag(ex.signs.w), -np.diag(fresh.w)), "the carried signs are the fresh ones reversed"


def test_exchange_refuses_a_moving_new_stance_foot(landing):
    params, op = landing
    x = _state(params, op, [0.0, 0.0, -0.3, 0.0, 0.0, 0.0])
    with pytest.raises(ParameterError, match="apply the touchdown impact first"):
        exchange_support(params, x)
    double = compliantctl.load_plant(DOUBLE)
    with pytest.raises(ParameterError, match="expected single support"):
        exchange_support(double.params, x)
    with pytest.raises(ParameterError, match=r"shape \(40,\)"):
        exchange_support(params, x[:30])


# ---------------------------------------------------------------------------- events
def test_crossing_on_hermite_interpolant_matches_closed_form_fall():
    """A point dropped from 1 m at 0.5 m/s up, RK4 steps of 50 ms: t* = (v0 + √(v0² + 2 g z0)) / g."""
    g, z0, v0, h = 9.81, 1.0, 0.5, 0.05

    def f(x):
        return np.array([x[1], -g])

    t, x, found = 0.0, np.array([z0, v0]), None
    while found is None and t < 2.0:
        k1 = f(x)
        k2 = f(x + h / 2 * k1)
        k3 = f(x + h / 2 * k2)
        k4 = f(x + h * k3)
        x1 = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        step = CubicHermite(t0=t, t1=t + h, x0=x, x1=x1, f0=f(x), f1=f(x1))
        found = locate_crossing(lambda s: s[0], step, t, t + h, direction=-1)
        assert locate_crossing(lambda s: s[0], step, t, t + h, direction=+1) is None, "no upward crossing"
        t, x = t + h, x1
    t_exact = (v0 + np.sqrt(v0 ** 2 + 2 * g * z0)) / g
    # the fall is a parabola: RK4 and the cubic Hermite are exact on it, so only round-off remains
    assert found is not None and found.time == pytest.approx(t_exact, abs=1e-12), f"{found} vs {t_exact}"
    assert found.time < t and found.time > t - h, "located inside the step, not at its end"
    assert abs(found.guard) < 1e-12


def test_touchdown_run_across_the_exchange_is_continuous_in_world(landing):
    """Swing sole 3 mm up, coming down at 0.3 m/s: RK4 to the located touchdown, the impact, the
    exchange, RK4 on in the new support; the bodies' world positions have no jump."""
    params, op = landing
    theta_ground = np.array(op.joint_angles)
    lift = np.linalg.pinv(_sole_rate_jacobian(params, theta_ground)) @ np.array([0.0, 0.0, 0.003, 0.0, 0.0, 0.0])
    x = _state(params, op, [0.0, 0.0, -0.3, 0.0, 0.0, 0.0], theta=theta_ground + lift, spread=0.0)
    guard = touchdown_guard(params)
    assert 0.0025 < guard(x) < 0.0035, f"start height {guard(x)}"
    h, t = 2e-4, 0.0
    dyn = LegsDynamics(params)
    command = dyn.holding_commands(op)

    def rate(d, xx):
        n = 10
        thdd, thmdd = d.accelerations(xx[:n], xx[n:2 * n], xx[2 * n:3 * n], xx[3 * n:], command)
        return np.concatenate([xx[2 * n:], thdd, thmdd])

    def rk4(d, xx):
        k1 = rate(d, xx)
        k2 = rate(d, xx + h / 2 * k1)
        k3 = rate(d, xx + h / 2 * k2)
        k4 = rate(d, xx + h * k3)
        return xx + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4), k1

    crossing = None
    while crossing is None:
        x1, f0 = rk4(dyn, x)
        step = CubicHermite(t0=t, t1=t + h, x0=x, x1=x1, f0=f0, f1=rate(dyn, x1))
        crossing = locate_crossing(guard, step, t, t + h)
        t, x = t + h, x1
        assert t < 0.05, "no touchdown within 50 ms"
    assert abs(crossing.guard) < 1e-9 and swing_sole_velocity(params, crossing.state)[2] < 0.0
    assert t - h < crossing.time < t, "located inside the step"
    x_minus = crossing.state
    x_plus, impact = touchdown_state(params, x_minus)
    ex = exchange_support(params, x_plus)
    before, after = _world_bodies(params, x_plus), _world_bodies(ex.params, ex.state, to_world=ex.world_from_new)
    for body in before:
        assert np.allclose(before[body][0], after[body][0], rtol=0, atol=1e-12), f"{body} jumped"
        assert np.allclose(before[body][1], after[body][1], rtol=0, atol=1e-10), f"{body}'s velocity jumped"
    # on in the new support for 2 ms: every body moves continuously from where it was
    new_dyn = LegsDynamics(ex.params)
    command = ex.permutation @ command
    xa = ex.state
    speed = max(np.abs(tw[:3]).max() + np.abs(tw[3:]).max() for _, tw in _world_bodies(ex.params, xa).values())
    for _ in range(10):
        xa_next, _ = rk4(new_dyn, xa)
        p0 = _world_bodies(ex.params, xa, to_world=ex.world_from_new)
        p1 = _world_bodies(ex.params, xa_next, to_world=ex.world_from_new)
        for body in p0:
            jump = np.abs(p1[body][0][:3, 3] - p0[body][0][:3, 3]).max()
            assert jump < 3 * speed * h, f"{body} moved {jump:.3g} m in one {h} s step"
        xa = xa_next
    assert guard(x_minus) == pytest.approx(0.0, abs=1e-9)
    assert impact.energy_loss > 0.0


def test_touchdown_guard_is_the_lowest_sole_point(landing):
    """The guard with sole corners against Pinocchio's frame placement of a fresh model."""
    params, op = landing
    corners = ((0.09, 0.04, 0.0), (0.09, -0.04, 0.0), (-0.05, 0.04, 0.0), (-0.05, -0.04, 0.0))
    rng = np.random.default_rng(11)
    theta = np.array(op.joint_angles) + rng.normal(scale=0.1, size=10)
    x = np.concatenate([theta, np.zeros(30)])
    eng = params.engine()
    model = pin.buildModelFromUrdf(str(params.urdf), pin.JointModelFreeFlyer())
    data = model.createData()
    pin.framesForwardKinematics(model, data, welded_configuration(eng, theta, "r_sole"))
    sole = data.oMf[model.getFrameId("l_sole")]
    expected = min(float((sole * pin.SE3(np.eye(3), np.array(c))).translation[2]) for c in corners)
    assert touchdown_guard(params, corners)(x) == pytest.approx(expected, abs=1e-12), "lowest corner's height"
    assert touchdown_guard(params)(x) == pytest.approx(sole.translation[2], abs=1e-12), "the sole origin's height"
    with pytest.raises(ParameterError, match="3-vectors"):
        touchdown_guard(params, [(0.0, 0.0)])
