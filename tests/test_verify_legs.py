"""The legs in closed loop on the full nonlinear multibody (compliantctl.verify.legs.simulation).

Independent sources: Pinocchio's constrained dynamics (``LegsDynamics``, a second rigid-body
library beside adam, which the simulator compiles), the linearised closed loop (the exact ZOH
discretisation of the linear model, itself checked in test_verify_engine), and Taylor's theorem
(the nonlinear/linear gap is second order in the perturbation).
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import compliantctl
from compliantctl.verify import DisturbanceSignal, NonlinearOptions, Scenario, SensorOptions, simulate

pytest.importorskip("adam")
pytest.importorskip("pinocchio")

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / "designs" / "ccub-legs-single-support.toml"


def _design(tmp_path_factory, design):
    """Gain file of a shipped design, made by the CLI."""
    from compliantctl.cli.main import main
    out = tmp_path_factory.mktemp(design.stem) / f"{design.stem}-gains.json"
    assert main(["design", str(design), "-o", str(out)]) == 0, f"the shipped design {design.name} must design"
    return out


def _loop(gain_file):
    g = compliantctl.load_gains(gain_file)
    return compliantctl.load_plant(g.plant_file), g.controller


@pytest.fixture(scope="module")
def gains(tmp_path_factory):
    return _design(tmp_path_factory, DESIGN)


@pytest.fixture(scope="module")
def loop(gains):
    return _loop(gains)


def _push(amplitude, *, multibody, duration=0.4, sensors=None):
    """A roll push at the stance hip, actuators linear (smooth plant: Taylor applies)."""
    return Scenario(duration=duration, nonlinearities=NonlinearOptions.none(multibody=multibody),
                    sensors=sensors or SensorOptions.ideal(),
                    disturbances={"tau_L_r_hip_roll": DisturbanceSignal(amplitude=amplitude, start=0.02,
                                                                         width=0.05)})


def test_dynamics_match_pinocchio_at_a_perturbed_state(loop):
    """The simulator's ẋ (adam, generated) equals LegsDynamics (Pinocchio) away from the operating point."""
    import casadi as ca
    from compliantctl.legs.nonlinear import LegsDynamics
    from compliantctl.verify.engine.dynamics import ParameterPack
    from compliantctl.verify.legs.simulation import legs_multibody_dynamics
    from compliantctl.verify.engine.nonlinear_plant import nonlinear_plant
    model, _ = loop
    op = model.operating_point
    # the gearbox curves on (LegsDynamics has them), about the operating point's spring torques
    held = dict(zip((sp.name for sp in model.springs), map(float, op.motor_torques)))
    options = NonlinearOptions.none(multibody=True, stiffness_curve=True, operating_torques=held)
    plant = nonlinear_plant(model, options, step=1e-3)
    pack = ParameterPack()
    nx, nu = len(plant.state_names), len(model.command_names)
    x, u, d = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("d", nu)
    xdot, _ = legs_multibody_dynamics(plant, pack, x, u, d)
    f = ca.Function("f", [x, u, d, pack.vector()], [xdot])
    rng = np.random.default_rng(3)
    n = model.n_coordinates // 2
    joints = rng.normal(0, 0.05, n)
    # spring deflections of a few mrad: 10-30 N*m, across the curves' first break points
    motors = dyn_transmission(model) @ joints + rng.normal(0, 2e-3, n)
    state = np.concatenate([joints, motors, rng.normal(0, 0.3, 2 * n)])
    du, load = rng.normal(0, 1.0, nu), rng.normal(0, 0.5, nu)
    got = np.asarray(f(state, du, load, pack.numeric())).ravel()
    dyn = LegsDynamics(model.params)
    u0 = np.array([model.operating_commands[c] for c in model.command_names])
    want_j, want_m = dyn.accelerations(op.joint_angles + state[:n], op.motor_angles + state[n:2 * n],
                                       state[2 * n:3 * n], state[3 * n:], u0 + du, load)
    scale = np.max(np.abs(want_j))
    # two libraries, same equations: round-off of a 10-joint solve (rel. 1e-9 leaves margin)
    assert np.max(np.abs(got[2 * n:3 * n] - want_j)) < 1e-9 * scale, \
        f"joint accelerations differ from Pinocchio's by {np.max(np.abs(got[2 * n:3 * n] - want_j)):.3e} " \
        f"(scale {scale:.3e})"
    assert np.max(np.abs(got[3 * n:] - want_m)) < 1e-9 * np.max(np.abs(want_m)), "motor accelerations differ"


def test_integrator_remainder_of_the_full_legs_is_f_minus_linear_part(loop):
    """With its frozen terms taken at the state itself, the split's remainder is exactly the
    full nonlinear f (checked against Pinocchio above) minus the linear part."""
    import casadi as ca
    from compliantctl.verify.engine.dynamics import ParameterPack
    from compliantctl.verify.legs.simulation import legs_multibody_dynamics, legs_multibody_split
    from compliantctl.verify.engine.nonlinear_plant import nonlinear_plant
    model, _ = loop
    op = model.operating_point
    held = dict(zip((sp.name for sp in model.springs), map(float, op.motor_torques)))
    plant = nonlinear_plant(model, NonlinearOptions(multibody=True, operating_torques=held), step=2e-4)
    nx, nu = len(plant.state_names), len(model.command_names)
    x, u, d = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("d", nu)
    pack_f, pack_g = ParameterPack(), ParameterPack()
    xdot, _ = legs_multibody_dynamics(plant, pack_f, x, u, d)
    split = legs_multibody_split(plant, pack_g, x, u, d)
    f = ca.Function("f", [x, u, d, pack_f.vector()], [xdot])
    g = ca.Function("g", [x, u, d, pack_g.vector(), split.aux], [split.remainder])
    aux = ca.Function("a", [x, pack_g.vector()], [split.aux_at])
    a_lin, b_lin = plant.linear_part()
    rng = np.random.default_rng(4)
    n = model.n_coordinates
    xv = np.concatenate([rng.normal(0, 0.05, n // 2), rng.normal(0, 0.05, n // 2), rng.normal(0, 0.3, nx - n)])
    xv[n // 2:n] += dyn_transmission(model) @ xv[:n // 2]  # spring deflections of a few mrad
    uv, dv = rng.normal(0, 1.0, nu), rng.normal(0, 0.5, nu)
    fv = np.asarray(f(xv, uv, dv, pack_f.numeric())).ravel()
    gv = np.asarray(g(xv, uv, dv, pack_g.numeric(), aux(xv, pack_g.numeric()))).ravel()
    want = fv[n:] - (a_lin @ xv + b_lin @ np.concatenate([uv, dv]))[n:]
    scale = np.max(np.abs(fv[n:]))
    assert np.max(np.abs(want)) > 1e-3 * scale, "no nonlinear remainder at this state: the check is moot"
    assert np.max(np.abs(gv - want)) < 1e-9 * scale, \
        f"legs remainder differs from f - A x - B c by {np.max(np.abs(gv - want)):.2e} (scale {scale:.2e})"


def dyn_transmission(model):
    from compliantctl.legs.actuators import transmission_matrix
    return transmission_matrix(model.params.actuators, model.params.joint_names)


def test_rest_at_the_operating_point(loop):
    """Without input the full nonlinear loop stays at the equilibrium the linear model is taken about."""
    model, ctrl = loop
    tr = simulate(model, ctrl, _push(0.0, multibody=True, duration=0.2), substeps=1, backend="casadi")
    assert tr.info["multibody"] == "nonlinear", f"expected the full multibody, ran {tr.info['multibody']}"
    # the equilibrium residual of the operating point (1e-13 N*m) grows through the unstable
    # balance mode for 0.2 s: 1e-10 rad is far below any push response (1e-4 rad)
    assert np.max(np.abs(tr.states)) < 1e-10, f"drifted from rest by {np.max(np.abs(tr.states)):.3e}"


def test_nonlinear_agrees_with_linearised_to_second_order(loop):
    """|x_nonlinear − x_linearised| shrinks as the push amplitude squared (Taylor)."""
    model, ctrl = loop
    gaps, peaks = [], []
    for amp in (5.0, 10.0, 20.0):
        nl = simulate(model, ctrl, _push(amp, multibody=True), substeps=1, backend="casadi")
        lin = simulate(model, ctrl, _push(amp, multibody=False), substeps=1, backend="casadi")
        assert lin.info["multibody"] == "linearised", "multibody=False must run the linearisation"
        q = slice(0, model.n_coordinates)
        gaps.append(float(np.max(np.abs(nl.states[:, q] - lin.states[:, q]))))
        peaks.append(float(np.max(np.abs(lin.states[:, q]))))
    ratios = [gaps[i + 1] / gaps[i] for i in range(2)]
    # second order: doubling the push quadruples the gap (third-order terms move it by ~10 %)
    assert all(3.3 < r < 4.7 for r in ratios), f"gap ratios {ratios} on doubling, expected about 4 (gaps {gaps})"
    assert gaps[0] < 0.05 * peaks[0], f"small push: gap {gaps[0]:.3e} vs response {peaks[0]:.3e} rad"
    assert gaps[0] > 1e-4 * peaks[0], "no gap at all: the full multibody did not run"


def test_step_from_the_visited_segments_keeps_the_accuracy(loop):
    """The unloaded swing ankle roll rests inside its backlash gap and the push swings it through:
    the first step choice counts that crossing, and the result matches a fine step. Preloaded out
    of its gap, the first run (operating contacts only) sees the gap open and is run again."""
    model, ctrl = loop
    q = slice(0, model.n_coordinates)
    for preload, push in ((None, 2.0), (3.0, 10.0)):
        torques = {} if preload is None else {"l_ankle_roll": preload}
        opts = NonlinearOptions(multibody=False, friction=False, cogging=False,  # smooth but for the gap
                                operating_torques=torques)
        sc = replace(_push(push, multibody=False, duration=0.25), nonlinearities=opts)
        run = simulate(model, ctrl, sc, backend="casadi")
        fine = simulate(model, ctrl, sc, substeps=16, backend="casadi")
        coarse = simulate(model, ctrl, sc, substeps=1, backend="casadi")
        scale = np.max(np.abs(fine.states[:, q]))
        err = np.max(np.abs(run.states[:, q] - fine.states[:, q])) / scale
        err_one = np.max(np.abs(coarse.states[:, q] - fine.states[:, q])) / scale
        runs = run.info["substeps_runs"]
        if preload is None:
            assert len(runs) == 1 and runs[0] > 1, f"resting in the gap: expected one run at > 1 substep, got {runs}"
        else:
            assert runs[0] == 1 and len(runs) > 1, f"preloaded: expected a rerun after the gap opened, got {runs}"
        # the engine's accuracy bound (rho h <= 0.1, gap at weight 0.2) measured 5e-5..3e-4 here
        assert err < 1e-3, f"preload {preload}: default step error {err:.2e} (relative) against 16 substeps"
        assert err_one > 10 * err, f"preload {preload}: 1 substep already accurate ({err_one:.2e} vs {err:.2e})"


def test_frozen_rigid_terms_converge_to_the_stagewise_dynamics(loop):
    """Freezing M_r⁻¹ and the bias over a step (the default) against evaluating the whole rigid-body
    dynamics at every RK4 stage: a small share of the multibody effect, shrinking with the step."""
    from compliantctl.verify.legs.simulation import simulate_legs
    model, ctrl = loop
    q = slice(0, model.n_coordinates)
    sc = _push(10.0, multibody=True)
    lin = simulate(model, ctrl, _push(10.0, multibody=False), substeps=1, backend="casadi")
    ref = simulate_legs(model, ctrl, sc, substeps=8, rigid_terms="stage", backend="casadi")
    gap = np.max(np.abs(ref.states[:, q] - lin.states[:, q]))
    errors = [np.max(np.abs(simulate_legs(model, ctrl, sc, substeps=m, backend="casadi").states[:, q]
                            - ref.states[:, q])) for m in (1, 2, 4)]
    # measured 3.1e-8, 8.8e-9, 2.8e-9 against a gap of 3.6e-6 rad (ratios 3.5 and 3.1 per halving)
    assert errors[0] < 0.02 * gap, f"freezing error {errors[0]:.2e} vs multibody gap {gap:.2e} at 1 substep"
    assert all(errors[i] > 2.5 * errors[i + 1] for i in range(2)), f"no convergence with the step: {errors}"
    with pytest.raises(compliantctl.errors.ScenarioError, match="rigid_terms"):
        simulate_legs(model, ctrl, sc, rigid_terms="exact")


def test_compiled_driver_equals_the_vm_on_the_full_legs(loop):
    """The C driver's loops (frozen rigid-body terms, AVX2 products) and CasADi's VM on one SX graph."""
    model, ctrl = loop
    sc = _push(10.0, multibody=True, duration=0.1)
    compiled = simulate(model, ctrl, sc, substeps=2, backend="compiled")
    vm = simulate(model, ctrl, sc, substeps=2, backend="casadi")
    assert compiled.info["backend"] == "compiled" and vm.info["backend"] == "casadi"
    scale = np.max(np.abs(vm.states))
    # same arithmetic; only the order of the sums (and fused multiply-adds) differs
    assert np.max(np.abs(compiled.states - vm.states)) < 1e-9 * scale, "compiled and VM runs differ"
    assert compiled.output_names == vm.output_names
    assert np.allclose(compiled.outputs, vm.outputs, rtol=1e-8, atol=1e-12 * scale)


def test_determinism_for_a_seed(loop):
    """Same seed, same run bit for bit; another seed, another noise draw."""
    model, ctrl = loop
    noisy = SensorOptions(quantization=False, angle_noise_std=1e-5)

    def run(seed):
        sc = replace(_push(5.0, multibody=True, duration=0.1, sensors=noisy), seed=seed)
        return simulate(model, ctrl, sc, substeps=1, backend="casadi")
    a, b, c = run(7), run(7), run(8)
    assert np.array_equal(a.states, b.states) and np.array_equal(a.outputs, b.outputs), "same seed differs"
    assert not np.array_equal(a.states, c.states), "another seed gave the same run"


def test_shipped_single_support_design_passes_on_full_nonlinear_legs(gains):
    from compliantctl.verifier import load_target
    from compliantctl.verify import verify_target
    target = load_target(gains)
    result = verify_target(target, linear=False)
    for run in result.runs:
        assert run.trajectory.info["multibody"] == "nonlinear", \
            f"{run.definition.name}: ran {run.trajectory.info['multibody']} multibody"
        assert run.passed, f"{run.definition.name} failed on the full nonlinear legs: {run.verdict.failures}"


# ---------------------------------------------------------------------- double support
DOUBLE = ROOT / "designs" / "ccub-legs-double-support.toml"


@pytest.fixture(scope="module")
def double_gains(tmp_path_factory):
    return _design(tmp_path_factory, DOUBLE)


@pytest.fixture(scope="module")
def double_loop(double_gains):
    return _loop(double_gains)


def test_double_support_dynamics_match_pinocchio_lagrange_multipliers(double_loop):
    """Closed chain by Newton in the generated code vs Pinocchio's Lagrange-multiplier projection
    (LegsDynamics, 2.46–2.47) at a perturbed posture on the constraint manifold."""
    import casadi as ca
    from compliantctl.legs.nonlinear import LegsDynamics
    from compliantctl.legs.support import closure_jacobian, stance_basis, welded_configuration
    from compliantctl.verify.engine.dynamics import ParameterPack
    from compliantctl.verify.legs.double_support import closure_data, double_support_split
    from compliantctl.verify.engine.nonlinear_plant import nonlinear_plant
    model, _ = double_loop
    params, op = model.params, model.operating_point
    held = dict(zip((sp.name for sp in model.springs), map(float, op.motor_torques)))
    plant = nonlinear_plant(model, NonlinearOptions.none(multibody=True, stiffness_curve=True,
                                                         operating_torques=held), step=1e-3)
    pack = ParameterPack()
    nx, nu = len(plant.state_names), len(model.command_names)
    x, u, d = ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("d", nu)
    split = double_support_split(plant, pack, x, u, d)
    g = ca.Function("g", [x, u, d, pack.vector(), split.aux], [split.remainder])
    aux = ca.Function("a", [x, pack.vector()], [split.aux_at])
    data = closure_data(model)
    ind, dep = list(data["independent"]), list(data["dependent"])
    nz, n, n_all = len(ind), len(params.joint_names), model.n_coordinates
    rng = np.random.default_rng(3)
    z, zdot = rng.normal(0, 0.02, nz), rng.normal(0, 0.3, nz)
    dyn = LegsDynamics(params)
    eng = dyn.engine
    q0 = welded_configuration(eng, op.joint_angles, params.support.stance_frame)
    target = eng.frame_placement(q0, params.support.closing_frame)
    theta = dyn.close_chain(op.joint_angles + data["joint_map"] @ z, tuple(ind), target)
    assert np.max(np.abs(theta - op.joint_angles - data["joint_map"] @ z)) > 1e-6, "closure is linear here: moot"
    q = welded_configuration(eng, theta, params.support.stance_frame)
    j2 = closure_jacobian(eng, q, params.support, stance_basis(eng, q, params.support.stance_frame))
    tangent = np.zeros((n, nz))
    tangent[ind] = np.eye(nz)
    tangent[dep] = -np.linalg.solve(j2[:, dep], j2[:, ind])
    theta_m = op.motor_angles + data["transmission"] @ (theta - op.joint_angles) + rng.normal(0, 2e-3, n)
    theta_m_dot = rng.normal(0, 0.3, n)
    du, load = rng.normal(0, 1.0, nu), rng.normal(0, 0.5, nu)
    u0 = np.array([model.operating_commands[c] for c in model.command_names])
    want_j, want_m = dyn.accelerations(theta, theta_m, tangent @ zdot, theta_m_dot, u0 + du, load)
    state = np.concatenate([z, theta_m - op.motor_angles, zdot, theta_m_dot])
    values = pack.numeric()
    a_lin, b_lin = plant.linear_part()
    got = np.asarray(g(state, du, load, values, aux(state, values))).ravel() \
        + (a_lin @ state + b_lin @ np.concatenate([du, load]))[n_all:]
    scale = np.max(np.abs(want_j))
    assert np.max(np.abs(got[:nz] - want_j[ind])) < 1e-8 * scale, \
        f"independent joint accelerations differ by {np.max(np.abs(got[:nz] - want_j[ind])):.2e} (scale {scale:.2e})"
    assert np.max(np.abs(got[nz:n_all] - want_m)) < 1e-9 * np.max(np.abs(want_m)), "motor accelerations differ"


def _double_push(amplitude, *, multibody, duration=0.3):
    return Scenario(duration=duration, nonlinearities=NonlinearOptions.none(multibody=multibody),
                    sensors=SensorOptions.ideal(),
                    disturbances={"tau_L_r_hip_roll": DisturbanceSignal(amplitude=amplitude, start=0.02,
                                                                         width=0.05)})


def test_double_support_rest_and_second_order_gap(double_loop):
    """At rest the closed chain stays at its equilibrium; pushed, it leaves the linearised loop at
    second order in the push (Taylor)."""
    model, ctrl = double_loop
    rest = simulate(model, ctrl, _double_push(0.0, multibody=True, duration=0.1), substeps=1, backend="casadi")
    assert rest.info["multibody"] == "nonlinear", f"double support ran {rest.info['multibody']}"
    assert np.max(np.abs(rest.states)) < 1e-10, f"drifted from rest by {np.max(np.abs(rest.states)):.3e}"
    q = slice(0, model.n_coordinates)
    gaps, peaks = [], []
    for amp in (10.0, 20.0, 40.0):
        nl = simulate(model, ctrl, _double_push(amp, multibody=True), substeps=1, backend="casadi")
        lin = simulate(model, ctrl, _double_push(amp, multibody=False), substeps=1, backend="casadi")
        gaps.append(float(np.max(np.abs(nl.states[:, q] - lin.states[:, q]))))
        peaks.append(float(np.max(np.abs(lin.states[:, q]))))
    ratios = [gaps[i + 1] / gaps[i] for i in range(2)]
    assert all(3.3 < r < 4.7 for r in ratios), f"gap ratios {ratios} on doubling, expected about 4 (gaps {gaps})"
    assert 1e-5 * peaks[0] < gaps[0] < 0.05 * peaks[0], f"gap {gaps[0]:.3e} vs response {peaks[0]:.3e}"


def test_shipped_double_support_design_on_full_nonlinear_legs_and_its_feet(double_gains):
    """Every check passes but the feet's: in com-shift the 2 mm COM step drives both hip rolls by
    about −10 N m within 10 ms, which the closed chain balances only by pulling the left sole down
    (about 124 N): the left foot would lift at t ≈ 0.055 s (issue 13; docs/contact.md). And in both
    scenarios the soles turn about their normals from the start: the operating point's least-‖τ‖
    split twists them by about ±21.5 N m, more than friction over a 0.14 × 0.07 m sole holds
    (docs/contact.md, "The yaw moment"), and the turn that relieves the twist through this LQR, which
    hardly holds the motors in the chain's twist direction, is millimetres: past the scenario file's
    max_spin_slip, foot_spin fails ("How far a spinning sole turns")."""
    from compliantctl.contact import SolePolygon, contact_wrench_cone
    from compliantctl.verifier import load_target
    from compliantctl.verify import verify_target
    target = load_target(double_gains)
    result = verify_target(target, linear=False)
    for run in result.runs:
        assert run.trajectory.info["multibody"] == "nonlinear", \
            f"{run.definition.name}: ran {run.trajectory.info['multibody']} multibody"
        others = [c for c in run.verdict.failures if not c.name.startswith("foot_")]
        assert not others, f"{run.definition.name} failed on the full nonlinear legs: {others}"
    runs = {run.definition.name: run for run in result.runs}
    # hip-push: its only contact events are spins, and they fail foot_spin: the turn that relieves them
    # through this LQR's soft twist direction is millimetres (below)
    assert {c.name for c in runs["hip-push"].verdict.failures} == {"foot_spin[r_sole]", "foot_spin[l_sole]"}, \
        runs["hip-push"].verdict.failures
    assert all(e.kind == "spin" for f in runs["hip-push"].metrics.foot_contact.feet for e in f.events)
    # the first spin is the rest's: the closing sole's event at t = 0 by the yaw moment of the operating
    # point's static split (the legs room's closing_wrench) beyond the sole cone's limit for its force
    closing = np.asarray(target.model.operating_point.closing_wrench)
    sole = SolePolygon.rectangle(0.14, 0.07, center_offset=0.02)
    lo, hi = contact_wrench_cone(sole, 0.8).yaw_limits(closing[:3], closing[3:])
    excess = max(closing[5] - hi, lo - closing[5])
    assert excess > 10.0, f"the operating point's twist {closing[5]:.3g} N m against [{lo:.3g}, {hi:.3g}] N m"
    left_push = {f.foot: f for f in runs["hip-push"].metrics.foot_contact.feet}["l_sole"]
    first = left_push.events[0]
    assert first.kind == "spin" and first.time == 0.0, left_push.events
    (violation,) = first.violations
    assert violation.amount == pytest.approx(excess, rel=1e-3)
    # the turn that relieves it (contact.spin_slip): the excess over the chain's twist stiffness at the
    # operating point (the closure Jacobian there, the drives' stiffness at their holding torques, the
    # motors under the LQR: the softest over the band, legs.servo_stiffness)
    from compliantctl.legs.closure_stiffness import joint_stiffness_matrix, sole_twist_stiffness
    from compliantctl.legs.servo_stiffness import DEFAULT_BAND, model_sensitivity, servo_joint_stiffness
    from compliantctl.legs.support import closure_jacobian, stance_basis, welded_configuration
    from compliantctl.verify.checks.metrics import foot_contact_checks
    params, op = target.model.params, target.model.operating_point
    eng = params.engine()
    q = welded_configuration(eng, np.asarray(op.joint_angles), params.support.stance_frame)
    j2 = closure_jacobian(eng, q, params.support, stance_basis(eng, q, params.support.stance_frame))
    sens, feed = model_sensitivity(target.model, tuple(target.controller.measurements))
    k_yaw = min(sole_twist_stiffness(-j2.T, servo_joint_stiffness(target.controller, sens, params, op.motor_torques, f,
                                                                  feedthrough=feed)) for f in DEFAULT_BAND)
    held = sole_twist_stiffness(-j2.T, joint_stiffness_matrix(params.actuators, params.joint_names, op.motor_torques))
    assert k_yaw < 0.01 * held, "this LQR hardly holds the motors in the twist direction"
    assert left_push.spin_slip.angle[0] == pytest.approx(np.sign(closing[5]) * excess / k_yaw, rel=2e-2)
    # millimetres at the rim; a spec that accepts that much passes foot_spin, the default (0) does not
    feet_push = runs["hip-push"].metrics.foot_contact
    rim = max(f.spin_slip.rim_path for f in feet_push.feet)
    assert 1e-3 < rim < 2e-2, rim
    spin_checks = lambda limit: {c.name: c.passed for c in foot_contact_checks(feet_push, max_spin_slip=limit)
                                 if c.name.startswith("foot_spin")}
    assert not any(spin_checks(0.0).values()) and all(spin_checks(1.01 * rim).values())
    assert not all(spin_checks(0.99 * rim).values())
    feet = runs["com-shift"].metrics.foot_contact
    left = {f.foot: f for f in feet.feet}["l_sole"]
    lifts = [e for e in left.events if e.kind == "lift_off"]
    assert lifts and 0.05 < lifts[0].time < 0.06, f"l_sole events {left.events}"
    assert left.min_normal_force < -50.0, f"the weld pulls l_sole by only {-left.min_normal_force:.3g} N"
    assert feet.split_residual < 0.1, f"the split's residual {feet.split_residual} N m"
