"""Closed-loop co-simulation in MuJoCo with the runtime controller, against ``verify``.

Three computations of the same closed-loop step, all with the runtime controller and no
nonlinear effect: MuJoCo integrating the exported plant (``run_closed_loop``), ``verify``
(``compliantctl.verify.simulate`` with ``NonlinearOptions.none()``: the exact ZOH
discretisation), and two numpy loops written here, one on the exact ZOH sample map
(expm), one on MuJoCo's implicitfast one-step map raised to Ts/h. The tolerance of MuJoCo
against verify is the integrators' difference: the distance between the two numpy loops
(plus 10⁻⁹ of the step), which says how far symplectic Euler at h lies from the exact
solution; the two other comparisons show each simulator is the map it stands for (MuJoCo and
verify each to 10⁻⁹ of the step; measured 3·10⁻¹² and 3·10⁻¹⁵).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.linalg

import compliantctl
from compliantctl.designer import design
from compliantctl.io.design_file import read_design
from compliantctl.io.gain_file import write_gains
from compliantctl.io.gain_plant import plant_from_gains
from compliantctl.plants.statespace import as_statespace
from compliantctl.runtime.mjcf import implicit_euler_map, mujoco_model
from compliantctl.verify import simulate
from compliantctl.verify.scenarios.scenario import NonlinearOptions, ReferenceSignal, Scenario, SensorOptions

from conftest import REPO

mujoco = pytest.importorskip("mujoco")
from compliantctl.runtime.mujoco_cosim import MujocoPlant, Push, run_closed_loop  # noqa: E402 (needs mujoco)

CASES = {"ccub-knee-servo": "theta_L", "waist-lqg": "theta_La"}
STEP = 0.002  # rad: the runtime does not clip it (checked), so the loop is linear
START, DURATION = 0.01, 0.3


@pytest.fixture(scope="module")
def deployed(tmp_path_factory):
    folder = tmp_path_factory.mktemp("cosim")
    out = {}
    for name in CASES:
        path = write_gains(design(read_design(REPO / "designs" / f"{name}.toml")).gains, folder / f"{name}.json")
        gains = compliantctl.load_gains(path)
        model, _, _ = plant_from_gains(gains, path, None)
        out[name] = (gains, model, compliantctl.load_runtime(path))
    return out


def _reference(rt, output):
    i = rt.references.index(output)

    def ref(t):
        r = rt.r0.copy()
        r[i] += STEP if t >= START - 1e-12 else 0.0
        return r
    return ref


def _numpy_loop(rt, model, phi, gamma, reference, n):
    """The runtime around x⁺ = Φ x + Γ (u − u₀), y = y₀ + C x (deviations), delay 1: positions at t_k."""
    ss = as_statespace(model, outputs=list(rt.measurements))
    c = np.asarray(ss.C, dtype=float)
    x = np.zeros(phi.shape[0])
    state = rt.start(rt.y0 + c @ x)
    previous = state.applied.copy()
    out = np.zeros((n, len(model.coordinates)))
    for k in range(n):
        out[k] = x[:len(model.coordinates)]
        u = rt.step(state, rt.y0 + c @ x, reference(k * rt.Ts))
        x = phi @ x + gamma @ (previous - rt.u0)
        previous = u.copy()
    return out


@pytest.mark.parametrize("name", list(CASES))
def test_mujoco_closed_loop_step_matches_verify_with_effects_off(deployed, name):
    gains, model, rt = deployed[name]
    output = CASES[name]
    exported = mujoco_model(model, timestep=rt.Ts)
    plant = MujocoPlant(exported, model, rt)
    run = run_closed_loop(rt, plant, duration=DURATION, reference=_reference(rt, output))
    assert not run.saturated.any(), "a linear loop: the step is small enough not to clip"
    n = len(run.time)

    scenario = Scenario(duration=DURATION, references={output: ReferenceSignal(kind="step", amplitude=STEP, start=START)},
                        nonlinearities=NonlinearOptions.none(), sensors=SensorOptions.ideal())
    verified = simulate(model, gains.controller, scenario)
    assert np.allclose(verified.time[:n], run.time, rtol=0, atol=1e-12)
    v = np.column_stack([verified[c][:n] for c in model.coordinates])

    # the two sample maps of the same plant: exact ZOH, and MuJoCo's implicitfast step Ts/h times
    ss = as_statespace(model)
    assert list(ss.state_labels[:len(model.coordinates)]) == list(model.coordinates)
    a = np.asarray(ss.A, dtype=float)
    b = np.asarray(ss.B, dtype=float)[:, [list(ss.input_labels).index(c) for c in rt.commands]]
    nx, nu = a.shape[0], b.shape[1]
    block = scipy.linalg.expm(np.block([[a, b], [np.zeros((nu, nx + nu))]]) * rt.Ts)
    exact = _numpy_loop(rt, model, block[:nx, :nx], block[:nx, nx:], _reference(rt, output), n)
    m = int(round(rt.Ts / exported.timestep))
    phi_h, gamma_h = implicit_euler_map(model, exported.timestep)
    phi, gamma = np.eye(nx), np.zeros_like(gamma_h)
    for _ in range(m):
        phi, gamma = phi_h @ phi, phi_h @ gamma + gamma_h
    semi = _numpy_loop(rt, model, phi, gamma, _reference(rt, output), n)

    scale = np.max(np.abs(v))
    assert scale > 0.5 * STEP, "the step moved the joint"
    assert np.max(np.abs(v - exact)) < 1e-9 * scale, "verify with every effect off is the exact ZOH loop"
    assert np.max(np.abs(run.positions - semi)) < 1e-9 * scale, "MuJoCo's loop is its implicitfast map's"
    integrators = np.max(np.abs(semi - exact))
    err = np.max(np.abs(run.positions - v))
    assert integrators < 5e-3 * scale, f"{name}: the integrators differ by {integrators / scale:.2g} of the step"
    # measured: knee 3.14e-6 rad (1.4e-3 of the step, h = 62.5 us), waist 7.84e-6 rad (3.7e-3, h = 0.5 ms),
    # each the integrators' difference to 1e-15 rad
    assert err <= integrators + 1e-9 * scale, f"{name}: MuJoCo vs verify {err:.3g} rad, beyond the integrators' " \
        f"difference {integrators:.3g} rad"


def test_push_needs_a_known_body_and_a_whole_number_of_steps(deployed):
    gains, model, rt = deployed["ccub-knee-servo"]
    plant = MujocoPlant(mujoco_model(model, timestep=3e-4), model, rt)
    with pytest.raises(compliantctl.errors.ParameterError, match="whole number"):
        run_closed_loop(rt, plant, duration=0.01)
    plant = MujocoPlant(mujoco_model(model), model, rt)
    with pytest.raises(compliantctl.errors.ParameterError, match="no such body"):
        run_closed_loop(rt, plant, duration=0.01, pushes=[Push(body="pelvis", force=(1, 0, 0), start=0, duration=1)])


# ---------------------------------------------------------------------- the legs on one foot, pushed
FORCE, PUSH_START, PUSH_WIDTH, PUSH_RUN = 10.0, 0.1, 0.1, 0.6


@pytest.fixture(scope="module")
def legs_gains(tmp_path_factory):
    pytest.importorskip("pinocchio")
    folder = tmp_path_factory.mktemp("legs_cosim")
    return write_gains(design(read_design(REPO / "designs" / "ccub-legs-single-support.toml")).gains,
                       folder / "ccub-legs-single-gains.json")


def _linear_push(model, rt, n):
    """The toolbox's linear legs (exact ZOH) with the runtime, the push as joint torques (J_comᵀ F): pelvis x."""
    from compliantctl.legs.support import stance_basis, welded_configuration
    engine = model.params.engine()
    q = welded_configuration(engine, np.asarray(model.operating_point.joint_angles), model.stance_frame)
    jac = engine.frame_jacobian(q, "pelvis", world_aligned=True)
    rot, _ = engine.frame_placement(q, "pelvis")
    pm = engine.model
    lever = rot @ np.asarray(pm.inertias[pm.frames[engine.frame_id("pelvis")].parentJoint].lever)
    skew = np.array([[0, -lever[2], lever[1]], [lever[2], 0, -lever[0]], [-lever[1], lever[0], 0]])
    at_com = (jac[:3] - skew @ jac[3:]) @ stance_basis(engine, q, model.stance_frame)  # (3, n_joints)
    order = [list(engine.joint_names).index(j) for j in model.independent_joints]
    tau = at_com[:, order].T @ np.array([FORCE, 0.0, 0.0])
    ss = as_statespace(model, outputs=list(rt.measurements) + ["pelvis_x"])
    a = np.asarray(ss.A, dtype=float)
    b = np.asarray(ss.B, dtype=float)[:, [list(ss.input_labels).index(c) for c in rt.commands]]
    so = model.second_order()
    ncoord = len(model.coordinates)
    push = np.zeros(ncoord)
    push[:len(tau)] = tau
    e = np.r_[np.zeros(ncoord), np.linalg.solve(np.asarray(so.J, dtype=float), push)]
    assert list(ss.state_labels[:ncoord]) == list(model.coordinates)
    nx, nu = a.shape[0], b.shape[1]
    block = scipy.linalg.expm(np.block([[a, b, e[:, None]], [np.zeros((nu + 1, nx + nu + 1))]]) * rt.Ts)
    phi, gamma, push_map = block[:nx, :nx], block[:nx, nx:nx + nu], block[:nx, -1]
    c = np.asarray(ss.C, dtype=float)
    x = np.zeros(nx)
    state = rt.start(rt.y0 + c[:-1] @ x)
    previous = state.applied.copy()
    pelvis = np.zeros(n)
    for k in range(n):
        pelvis[k] = c[-1] @ x
        u = rt.step(state, rt.y0 + c[:-1] @ x)
        on = PUSH_START <= k * rt.Ts + 1e-12 < PUSH_START + PUSH_WIDTH
        x = phi @ x + gamma @ (previous - rt.u0) + (push_map if on else 0.0)
        previous = u.copy()
    return pelvis


def test_legs_pushed_in_mujoco_follow_the_linear_model(legs_gains):
    """MuJoCo's nonlinear multibody legs (runtime in the loop) against the toolbox's linear closed loop.

    Tolerance 1 % of the peak: the joints move up to 0.02 rad, which bounds the geometry's
    second-order terms relative to the response at ~1-2 % (measured: 2.6e-4 of the 4.2 mm peak);
    the integrators differ by less than the 1e-3 frequency bound.
    """
    from compliantctl.runtime.mjcf_legs import legs_mujoco_model
    gains = compliantctl.load_gains(legs_gains)
    model, _, _ = plant_from_gains(gains, legs_gains, None)
    rt = compliantctl.load_runtime(legs_gains)
    plant = MujocoPlant(legs_mujoco_model(model, timestep=rt.Ts), model, rt)
    run = run_closed_loop(rt, plant, duration=PUSH_RUN, bodies=("pelvis",),
                          pushes=[Push(body="pelvis", force=(FORCE, 0, 0), start=PUSH_START, duration=PUSH_WIDTH)])
    assert not run.saturated.any() and run.contacts.max() == 0, "linear range: no clipping, the swing foot in the air"
    mujoco_x = run.body_positions[:, 0, 0] - run.body_positions[0, 0, 0]
    linear_x = _linear_push(model, rt, len(run.time))
    peak = np.max(np.abs(linear_x))
    assert peak > 1e-3 and np.max(mujoco_x) > 0.5 * peak, "the push moves the pelvis forward by millimetres"
    err = np.max(np.abs(mujoco_x - linear_x)) / peak
    assert err < 0.01, f"MuJoCo's pelvis differs from the linear model's by {err:.3f} of the peak ({peak * 1e3:.2f} mm)"
    assert abs(mujoco_x[-1]) < 0.05 * peak, "the balance controller brings the pelvis back"


def test_the_legs_push_example_runs(legs_gains, capsys):
    import runpy
    example = runpy.run_path(str(REPO / "examples" / "legs_push_mujoco.py"))
    assert example["main"](["--gains", str(legs_gains), "--duration", "0.6"]) == 0
    printed = capsys.readouterr().out
    assert "recovered" in printed and "512 steps per 1 ms sample" in printed, printed
