"""Touchdown impact map of the legs (seed 2.48) against independent sources.

Sources: Pinocchio's own impulse dynamics (``pinocchio.impulseDynamics`` with rigid constraint
models, its proximal algorithm, a different route from the Delassus pseudo-inverse here); the
joint-space form of the welded-stance model (M_1, J_2, a KKT system solved directly); momentum
conservation about a contact point (Pinocchio's centroidal map); a planar two-link walker with
point masses solved by hand from angular-momentum conservation; and a compliant-contact
simulation through the full nonlinear legs with their drives (a stiff damper on the landing
sole), whose limit is the plastic impact and in which the motors visibly do not jump.
"""

from __future__ import annotations

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")

import scipy.integrate  # noqa: E402

import compliantctl  # noqa: E402
from compliantctl.errors import ParameterError  # noqa: E402
from compliantctl.legs.actuators import transmission_matrix  # noqa: E402
from compliantctl.legs.impact_map import SoleContact, contact_jacobian, impact_map, rotor_inertia_matrix, \
    touchdown, touchdown_state  # noqa: E402
from compliantctl.legs.nonlinear import LegsDynamics  # noqa: E402
from compliantctl.legs.support import stance_basis, welded_configuration  # noqa: E402

from conftest import REPO  # noqa: E402

SINGLE = REPO / "plants" / "ccub-legs.toml"
HEEL_EDGE = ((-0.04, 0.03, 0.0), (-0.04, -0.03, 0.0))  # sole frame [m]


@pytest.fixture(scope="module")
def single():
    return compliantctl.load_plant(SINGLE)


def _landing_state(model, sole_twist, seed=1, spread=0.3):
    """(θ, θ'⁻): the plant's posture and joint rates giving the swing sole ``sole_twist`` (plus noise)."""
    eng = model.params.engine()
    theta = np.array(model.operating_point.joint_angles)
    q = welded_configuration(eng, theta, "r_sole")
    j2 = eng.frame_jacobian(q, "l_sole") @ stance_basis(eng, q, "r_sole")
    rng = np.random.default_rng(seed)
    return theta, np.linalg.pinv(j2) @ np.asarray(sole_twist) + spread * rng.normal(size=theta.size)


def _pinocchio_impulse(eng, q, v_minus, contacts):
    """Pinocchio's impulseDynamics with one rigid constraint per contact (6-D sole or 3-D point)."""
    model = eng.model
    data = model.createData()
    pin.framesForwardKinematics(model, data, q)
    cms, cds = pin.StdVec_RigidConstraintModel(), pin.StdVec_RigidConstraintData()
    for c in contacts:
        fid = model.getFrameId(c.frame)
        fr = model.frames[fid]
        placements = [pin.SE3.Identity()] if not c.points else [pin.SE3(np.eye(3), np.array(p)) for p in c.points]
        kind = pin.ContactType.CONTACT_6D if not c.points else pin.ContactType.CONTACT_3D
        for off in placements:
            cm = pin.RigidConstraintModel(kind, model, fr.parentJoint, fr.placement * off, 0, data.oMf[fid] * off,
                                          pin.LOCAL)
            cms.append(cm)
            cds.append(cm.createData())
    pin.initConstraintDynamics(model, data, cms, cds)
    # a redundant edge needs the proximal term mu > 0; Pinocchio 4.1 solves the regularised system
    # once, so its velocity is off by O(mu) (measured: 3e-11 at mu = 1e-12, linear in mu)
    redundant = any(len(c.points) == 2 for c in contacts)
    settings = pin.ProximalSettings(1e-14, 1e-12 if redundant else 0.0, 1)
    v_plus = np.array(pin.impulseDynamics(model, data, q, v_minus, cms, cds, 0.0, settings))
    sizes = [6 if not c.points else 3 for c in contacts for _ in (c.points or [None])]
    return v_plus, [np.array(d.contact_force.vector)[:k] for d, k in zip(cds, sizes)]


# ---------------------------------------------------------------------------- Pinocchio's impulse dynamics
@pytest.mark.parametrize("stance_holds", [True, False], ids=["double-support-after", "stance-released"])
def test_flat_touchdown_matches_pinocchio_impulse_dynamics(single, stance_holds):
    theta, theta_dot = _landing_state(single, [0.1, 0.0, -0.5, 0.0, 0.2, 0.0])
    res = touchdown(single.params, theta, theta_dot, stance_holds=stance_holds)
    eng = single.params.engine()
    q = welded_configuration(eng, theta, "r_sole")
    v_ref, impulses_ref = _pinocchio_impulse(eng, q, res.velocity_before, res.contacts)
    scale = np.abs(res.velocity_before).max()
    # same mechanics by two algorithms: agreement to round-off of a 16-dof solve (1e-9 relative)
    assert np.allclose(res.velocity_after, v_ref, rtol=0, atol=1e-9 * scale), \
        f"v+ differs from pinocchio.impulseDynamics by {np.abs(res.velocity_after - v_ref).max():.3g}"
    # Pinocchio's 6-D contact force is [linear; angular] in the contact frame (LOCAL), as ours
    for lam, ref in zip(res.impulses, impulses_ref):
        assert np.allclose(lam, ref, rtol=0, atol=1e-8 * max(1.0, np.abs(ref).max())), \
            f"impulse {lam} != Pinocchio's {ref}"


@pytest.mark.parametrize("points", [((0.05, 0.02, 0.0),), HEEL_EDGE], ids=["toe-point", "heel-edge"])
def test_point_and_edge_touchdown_match_pinocchio(single, points):
    theta, theta_dot = _landing_state(single, [0.0, 0.0, -0.4, 0.3, -0.2, 0.1], seed=2)
    landing = SoleContact(frame="l_sole", points=points)
    res = touchdown(single.params, theta, theta_dot, landing=landing, stance_holds=False)
    eng = single.params.engine()
    q = welded_configuration(eng, theta, "r_sole")
    v_ref, impulses_ref = _pinocchio_impulse(eng, q, res.velocity_before, res.contacts)
    scale = np.abs(res.velocity_before).max()
    # the edge's two points are redundant (rank 5); the velocity is unique: 1e-9 relative covers
    # Pinocchio's O(mu) regularisation error
    assert np.allclose(res.velocity_after, v_ref, rtol=0, atol=1e-9 * scale), \
        f"{landing.kind}: v+ differs from Pinocchio by {np.abs(res.velocity_after - v_ref).max():.3g}"
    # the generalised impulse Jᵀ Λ is unique even where Λ is not (the edge)
    jac = contact_jacobian(eng, q, landing)
    ours, ref = jac.T @ res.impulses[0], jac.T @ np.concatenate(impulses_ref)
    assert np.allclose(ours, ref, rtol=0, atol=1e-6 * np.abs(ref).max()), f"{landing.kind}: Jᵀ Λ differs"
    assert np.abs(jac @ res.velocity_after).max() < 1e-10 * scale, "contact points not at rest after"


def test_rigid_drives_match_pinocchio_with_armature(single):
    """Rigid drives: the rotors' reflected inertia as Pinocchio's armature (R diagonal on these legs)."""
    p = single.params
    theta, theta_dot = _landing_state(single, [0.1, 0.0, -0.5, 0.0, 0.2, 0.0])
    res = touchdown(p, theta, theta_dot, rigid_drives=True)
    eng = p.engine()
    r = transmission_matrix(p.actuators, p.joint_names)
    assert np.allclose(r, np.diag(np.diag(r))), "these legs have no coupled drive"
    jm = np.array([a.drive.rotor_inertia for a in p.actuators])
    model = eng.model.copy()
    armature = np.zeros(model.nv)
    armature[eng.idx_v] = np.diag(r) ** 2 * jm
    model.armature = armature
    data = model.createData()
    q = welded_configuration(eng, theta, "r_sole")
    jac = np.vstack([contact_jacobian(eng, q, c) for c in res.contacts])
    v_ref = np.array(pin.impulseDynamics(model, data, q, res.velocity_before, jac, 0.0, 0.0))
    assert np.allclose(res.velocity_after, v_ref, rtol=0, atol=1e-9 * np.abs(v_ref).max()), \
        "rigid-drive impact differs from Pinocchio's with model.armature = N² J_m"
    expected = jm * (r @ (res.joint_rates_after - res.joint_rates_before))
    assert np.allclose(res.gearbox_impulses, expected), "gearbox impulse is J_m (R Δθ')"
    compliant = touchdown(p, theta, theta_dot)
    assert np.array_equal(compliant.gearbox_impulses, np.zeros(10)), "a compliant drive passes no impulse"
    assert not np.allclose(compliant.joint_rates_after, res.joint_rates_after, atol=1e-3), \
        "the rotors' inertia changes the impact (it is 10x a thigh's)"


# ---------------------------------------------------------------------------- mechanics
def test_energy_loss_is_half_dv_m_dv_and_feet_at_rest(single):
    p = single.params
    eng = p.engine()
    for seed in range(4):
        theta, theta_dot = _landing_state(single, [0.2, -0.1, -0.6, 0.1, 0.0, 0.3], seed=seed, spread=0.5)
        for rigid in (False, True):
            res = touchdown(p, theta, theta_dot, rigid_drives=rigid)
            q = welded_configuration(eng, theta, "r_sole")
            m = eng.mass_matrix(q) + (rotor_inertia_matrix(p, eng) if rigid else 0.0)
            dv = res.velocity_after - res.velocity_before
            assert res.energy_loss >= 0.0, f"impact created energy ({res.energy_loss} J)"
            assert res.energy_loss == pytest.approx(0.5 * dv @ m @ dv, rel=1e-9), "loss != ½ Δvᵀ M Δv"
            for sole in ("r_sole", "l_sole"):
                twist = eng.frame_jacobian(q, sole) @ res.velocity_after
                assert np.abs(twist).max() < 1e-10 * np.abs(res.velocity_before).max(), f"{sole} moves after"


def test_welded_joint_space_form_agrees(single):
    """M_1(θ'⁺ − θ'⁻) = J_2ᵀ Λ, J_2 θ'⁺ = 0 in the welded joint coordinates, as one KKT solve."""
    p = single.params
    eng = p.engine()
    theta, theta_dot = _landing_state(single, [0.0, 0.1, -0.5, 0.0, 0.0, 0.1], seed=7)
    q = welded_configuration(eng, theta, "r_sole")
    n1 = stance_basis(eng, q, "r_sole")
    m1 = n1.T @ eng.mass_matrix(q) @ n1
    j2 = eng.frame_jacobian(q, "l_sole") @ n1
    kkt = np.block([[m1, -j2.T], [j2, np.zeros((6, 6))]])
    sol = np.linalg.solve(kkt, np.concatenate([m1 @ theta_dot, np.zeros(6)]))
    res = touchdown(p, theta, theta_dot)
    assert np.allclose(res.joint_rates_after, sol[:10], rtol=0, atol=1e-9), "joint-space KKT differs"
    assert np.allclose(res.impulse("l_sole"), sol[10:], rtol=0, atol=1e-8), "landing impulse differs"


def test_point_impact_conserves_angular_momentum_about_the_point(single):
    """Only the landing point pushes: the angular momentum about it does not change (gravity is finite)."""
    p = single.params
    eng = p.engine()
    point = np.array([0.05, -0.02, 0.0])
    theta, theta_dot = _landing_state(single, [0.1, 0.0, -0.5, 0.2, 0.1, 0.0], seed=3)
    res = touchdown(p, theta, theta_dot, landing=SoleContact(frame="l_sole", points=(tuple(point),)),
                    stance_holds=False)
    q = welded_configuration(eng, theta, "r_sole")
    rot, pos = eng.frame_placement(q, "l_sole")
    contact = pos + rot @ point
    c = eng.com(q)
    a_g = eng.centroidal_map(q)

    def about_point(v):
        h = a_g @ v
        return h[3:] + np.cross(c - contact, h[:3])

    before, after = about_point(res.velocity_before), about_point(res.velocity_after)
    assert np.allclose(after, before, rtol=0, atol=1e-9 * np.abs(before).max()), \
        f"L about the contact changed: {before} -> {after}"
    lin = a_g[:3] @ (res.velocity_after - res.velocity_before)
    assert np.allclose(lin, rot @ res.impulses[0], rtol=0, atol=1e-9), "Δ(m c') is the contact impulse"


def test_planar_two_link_walker_closed_form():
    """Point masses (hip m_H, feet m), legs l, half inter-leg angle α; the trailing foot lifts.

    By hand: the trailing leg's angular momentum about the hip and the whole walker's about the
    new contact are kept; the landing foot's mass stops. With ω⁻ the stance leg's rate before,
    ω1 = m_H cos 2α ω⁻ / (m_H + m sin² 2α) (new stance leg) and ω2 = ω1 cos 2α (trailing leg),
    whatever the swing leg's rate before.
    """
    m_h, m_f, l, alpha, w_minus, w_swing = 10.0, 2.0, 0.8, 0.3, -1.2, 0.7
    d, h = l * np.sin(alpha), l * np.cos(alpha)
    # coordinates (x_H, y_H, φ1, φ2): hip position, absolute angles of the legs to the trailing
    # foot (φ1 = −α) and the landing foot (φ2 = α), from the downward vertical, CCW
    phi = (-alpha, alpha)

    def foot_jacobian(i):
        jac = np.zeros((2, 4))
        jac[:, :2] = np.eye(2)
        jac[:, 2 + i] = l * np.array([np.cos(phi[i]), np.sin(phi[i])])
        return jac

    mass = m_h * np.diag([1.0, 1.0, 0.0, 0.0]) + sum(m_f * foot_jacobian(i).T @ foot_jacobian(i) for i in (0, 1))
    v_minus = np.array([-w_minus * h, w_minus * d, w_minus, w_swing])  # trailing foot at rest
    assert np.allclose(foot_jacobian(0) @ v_minus, 0.0)
    v_plus, lam = impact_map(mass, foot_jacobian(1), v_minus)
    w1 = m_h * np.cos(2 * alpha) * w_minus / (m_h + m_f * np.sin(2 * alpha) ** 2)
    w2 = w1 * np.cos(2 * alpha)
    expected = np.array([-w1 * h, -w1 * d, w2, w1])
    assert np.allclose(v_plus, expected, rtol=1e-12, atol=1e-12), f"{v_plus} != closed form {expected}"
    assert lam[1] > 0.0, "the ground pushes up"


def test_impact_map_rejects_bad_input(single):
    with pytest.raises(ParameterError, match="points must be none"):
        SoleContact(frame="l_sole", points=((0, 0, 0),) * 3)
    with pytest.raises(ParameterError, match="stance sole"):
        touchdown(single.params, np.zeros(10), np.zeros(10), landing=SoleContact(frame="r_sole"))
    with pytest.raises(ParameterError, match=r"shape \(40,\)"):
        touchdown_state(single.params, np.zeros(30))
    double = compliantctl.load_plant(REPO / "plants" / "ccub-legs-double.toml")
    with pytest.raises(ParameterError, match="needs single support"):
        touchdown(double.params, np.zeros(10), np.zeros(10))


# ---------------------------------------------------------------------------- compliant drives
def _damped_contact_run(model, x0, command, rate):
    """The nonlinear legs (every drive's spring, motor and damping) with the landing sole held by
    a stiff damper F = −C J_2 θ', C = rate · (J_2 M_1⁻¹ J_2ᵀ)⁻¹ (every contact mode decays at
    ``rate`` [1/s]), run over 15 / rate; as rate → ∞ this tends to the plastic impact."""
    p = model.params
    eng, dyn, n = p.engine(), LegsDynamics(p), len(p.joint_names)
    q0 = welded_configuration(eng, x0[:n], "r_sole")
    n1 = stance_basis(eng, q0, "r_sole")
    j2 = eng.frame_jacobian(q0, "l_sole") @ n1
    m1 = n1.T @ eng.mass_matrix(q0) @ n1
    damper = rate * np.linalg.inv(j2 @ np.linalg.solve(m1, j2.T))

    def f(_t, x):
        th, thm, thd, thmd = x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:]
        q = welded_configuration(eng, th, "r_sole")
        jac = eng.frame_jacobian(q, "l_sole") @ stance_basis(eng, q, "r_sole")
        thdd, thmdd = dyn.accelerations(th, thm, thd, thmd, command, -jac.T @ (damper @ (jac @ thd)))
        return np.concatenate([thd, thmd, thdd, thmdd])

    sol = scipy.integrate.solve_ivp(f, (0.0, 15.0 / rate), x0, method="Radau", rtol=1e-8, atol=1e-10)
    assert sol.status == 0, sol.message
    return sol.y[:, -1]


def test_motors_do_not_jump_through_compliant_drives(single):
    """A near-impulsive contact through the full actuator model: the links jump to Φ(θ'⁻), the
    motors keep their velocity, and both errors shrink with the contact's duration (→ the map)."""
    p = single.params
    op = single.operating_point
    n = 10
    theta, theta_dot = _landing_state(single, [0.1, 0.0, -0.5, 0.0, 0.2, 0.0], spread=0.0)
    r = transmission_matrix(p.actuators, p.joint_names)
    x0 = np.concatenate([theta, np.array(op.motor_angles), theta_dot, r @ theta_dot])  # drives not deflecting
    x_plus, res = touchdown_state(p, x0)
    assert np.array_equal(x_plus[3 * n:], x0[3 * n:]) and np.array_equal(x_plus[:2 * n], x0[:2 * n]), \
        "only the joint rates jump"
    link_jump = np.abs(res.joint_rates_after - theta_dot).max()
    rigid_motor_jump = np.abs(r @ (res.joint_rates_after - theta_dot)).max()  # what a rigid drive would do
    command = LegsDynamics(p).holding_commands(op)
    errors = []
    for rate in (2e5, 2e6):  # contact durations 75 µs and 7.5 µs
        x_end = _damped_contact_run(single, x0, command, rate)
        link_err = np.abs(x_end[2 * n:3 * n] - res.joint_rates_after).max()
        motor_change = np.abs(x_end[3 * n:] - x0[3 * n:]).max()
        errors.append((link_err, motor_change))
    (link_slow, motor_slow), (link_fast, motor_fast) = errors
    # 7.5 µs contact: the finite spring, gravity and motor torques act for 7.5 µs only — 1 % bounds
    assert link_fast < 0.01 * link_jump, f"links: {link_fast:.3g} rad/s from Φ (jump {link_jump:.3g})"
    assert motor_fast < 0.01 * rigid_motor_jump, \
        f"motors changed {motor_fast:.3g} rad/s; a rigid drive would jump {rigid_motor_jump:.3g}"
    # first order in the contact duration: 10x shorter, at least 5x smaller
    assert motor_fast < motor_slow / 5 and link_fast < link_slow / 5, f"no convergence to the map: {errors}"
