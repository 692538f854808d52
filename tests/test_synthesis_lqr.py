"""Discrete LQR: closed forms, agreement with scipy and python-control, hard cases, random systems."""

from __future__ import annotations

import control
import numpy as np
import pytest
import scipy.linalg as sla
import sympy as sp
from hypothesis import given, settings, strategies as st

from compliantctl import DesignError, load_plant
from compliantctl.synthesis import discretize, dlqr, solve_dare
from compliantctl.synthesis.riccati import uncontrollable_modes


def _scalar_dare(a, b, q, r):
    """Positive root of b² s² + (r(1 − a²) − q b²) s − q r = 0 (the scalar DARE)."""
    p = r * (1 - a * a) - q * b * b
    return (-p + np.sqrt(p * p + 4 * b * b * q * r)) / (2 * b * b)


@pytest.mark.parametrize("a, b, q, r", [(0.5, 1.0, 1.0, 1.0), (1.0, 1.0, 1.0, 1.0), (2.0, 0.3, 4.0, 0.1),
                                        (-1.5, 2.0, 0.01, 10.0)],
                         ids=["stable", "integrator", "unstable", "unstable-negative"])
def test_scalar_lqr_matches_closed_form(a, b, q, r):
    plant = control.ss([[a]], [[b]], [[1.0]], [[0.0]], dt=0.01)
    design = dlqr(plant, [[q]], [[r]])
    s = _scalar_dare(a, b, q, r)
    k = a * b * s / (r + b * b * s)
    # backward-stable solver on a 1x1 problem: relative error at rounding level
    assert design.S[0, 0] == pytest.approx(s, rel=1e-10), f"S = {design.S[0, 0]} vs closed form {s}"
    assert design.K[0, 0] == pytest.approx(k, rel=1e-10), f"K = {design.K[0, 0]} vs closed form {k}"
    assert design.poles[0] == pytest.approx(a - b * k, abs=1e-12), "closed-loop pole must be a - b k"
    assert abs(design.poles[0]) < 1, "LQR must stabilise"


def test_double_integrator_matches_exact_sympy_solution():
    # x+ = [[1, 1], [0, 1]] x + [[1/2], [1]] u (unit-step double integrator), Q = diag(1, 0), R = 1
    s11, s12, s22 = sp.symbols("s11 s12 s22", real=True)
    S = sp.Matrix([[s11, s12], [s12, s22]])
    A = sp.Matrix([[1, 1], [0, 1]])
    B = sp.Matrix([[sp.Rational(1, 2)], [1]])
    res = A.T * S * A - S - (A.T * S * B) * (B.T * S * A) / (1 + (B.T * S * B)[0]) + sp.diag(1, 0)
    eqs = [sp.numer(sp.together(res[i, j])) for i, j in ((0, 0), (0, 1), (1, 1))]
    roots = [r for r in sp.solve(eqs, [s11, s12, s22], dict=True) if all(v.is_real for v in r.values())]
    psd = [r for r in roots if r[s11] > 0 and r[s11] * r[s22] - r[s12] ** 2 > 0]
    assert len(psd) == 1, f"exactly one positive-definite real root expected, got {roots}"
    s_exact = np.array([[psd[0][s11], psd[0][s12]], [psd[0][s12], psd[0][s22]]], dtype=float)
    plant = control.ss([[1.0, 1.0], [0.0, 1.0]], [[0.5], [1.0]], np.eye(2), np.zeros((2, 1)), dt=1.0)
    design = dlqr(plant, np.diag([1.0, 0.0]), [[1.0]])
    np.testing.assert_allclose(design.S, s_exact, rtol=1e-10, err_msg="S against the exact algebraic root")
    k_exact = np.linalg.solve(1 + [[0.5, 1.0]] @ s_exact @ [[0.5], [1.0]], [[0.5, 1.0]] @ s_exact @ plant.A)
    np.testing.assert_allclose(design.K, k_exact, rtol=1e-10, err_msg="K from the exact S")


def test_continuous_limit_of_double_integrator():
    # continuous double integrator, Q = diag(q1, q2), R = r: K = [√(q1/r), √(q2/r + 2√(q1/r))];
    # the discrete design with Q Ts, R Ts approaches it with an O(ωn Ts) error
    q1, q2, r, ts = 4.0, 1.0, 1.0, 1e-4
    k_cont = np.array([np.sqrt(q1 / r), np.sqrt(q2 / r + 2 * np.sqrt(q1 / r))])
    plant = discretize(control.ss([[0, 1], [0, 0]], [[0], [1]], np.eye(2), np.zeros((2, 1))), ts)
    design = dlqr(plant, np.diag([q1, q2]) * ts, [[r * ts]])
    wn = np.sqrt(k_cont[0])
    np.testing.assert_allclose(design.K[0], k_cont, rtol=5 * wn * ts,
                               err_msg="discrete LQR must approach the continuous closed form as Ts -> 0")


@pytest.fixture(scope="module")
def knee_d():
    return discretize(load_plant("plants/ccub-knee.toml"), 1e-3, outputs=["theta_m", "theta_L", "tau_gear"])


def test_knee_agrees_with_scipy_and_python_control(knee_d):
    q = np.diag([1e2, 1e4, 1e-3, 1e-3])
    r = np.array([[1 / 24.0 ** 2]])
    n = np.array([[1e-3], [0.0], [0.0], [2e-4]])
    design = dlqr(knee_d, q, r, N=n)
    a, b = knee_d.A, knee_d.B[:, :1]
    s_ref = sla.solve_discrete_are(a, b, q, r, s=n)
    k_ref, s_ctl, _ = control.dlqr(a, b, q, r, n)
    # both references solve the same DARE; agreement to 1e-8 relative reflects the conditioning
    np.testing.assert_allclose(design.S, s_ref, rtol=1e-7, atol=1e-9 * np.abs(s_ref).max(),
                               err_msg="S against scipy.linalg.solve_discrete_are")
    np.testing.assert_allclose(design.K, k_ref, rtol=1e-7, atol=1e-9 * np.abs(k_ref).max(),
                               err_msg="K against python-control dlqr (slycot)")
    assert design.residual < 1e-10, f"residual {design.residual} must be small"
    assert design.states == ("theta_m", "theta_L", "theta_m_dot", "theta_L_dot"), "gains labelled by state"
    assert design.inputs == ("V_m",), "R of size 1 picks the first (command) input"
    assert design.gain("V_m", "theta_L") == design.K[0, 1], "gain by name"


def test_weights_by_name_equal_matrix_weights(knee_d):
    by_name = dlqr(knee_d, {"theta_L": 1e4, "theta_m": 1.0}, {"V_m": 1e-3})
    by_matrix = dlqr(knee_d, np.diag([1.0, 1e4, 0, 0]), [[1e-3]])
    np.testing.assert_allclose(by_name.K, by_matrix.K, rtol=1e-12, err_msg="named weights = diagonal matrix")


def test_continuous_model_with_sample_time():
    knee = load_plant("plants/ccub-knee.toml")
    d1 = dlqr(knee, {"theta_L": 1e4, "theta_m": 1.0}, {"V_m": 1e-3}, Ts=1e-3)
    d2 = dlqr(discretize(knee, 1e-3), {"theta_L": 1e4, "theta_m": 1.0}, {"V_m": 1e-3})
    np.testing.assert_allclose(d1.K, d2.K, rtol=1e-12, err_msg="dlqr(model, Ts=) samples with ZOH")
    with pytest.raises(DesignError, match="continuous"):
        dlqr(knee, np.eye(4), [[1.0]])


def _chain(masses: int, seed: int, rayleigh: float) -> control.StateSpace:
    """Lightly damped chain of inertias (free at both ends: one rigid mode), torque at the first."""
    rng = np.random.default_rng(seed)
    j = 10 ** rng.uniform(-4, -1, masses)
    k = 10 ** rng.uniform(3, 5, masses - 1)
    kk = np.zeros((masses, masses))
    for i, ki in enumerate(k):
        kk[i:i + 2, i:i + 2] += ki * np.array([[1, -1], [-1, 1]])
    jinv = np.diag(1 / j)
    a = np.block([[np.zeros((masses, masses)), np.eye(masses)], [-jinv @ kk, -rayleigh * jinv @ kk]])
    b = np.vstack([np.zeros((masses, 1)), jinv[:, :1]])
    names = [f"q{i}" for i in range(masses)] + [f"q{i}_dot" for i in range(masses)]
    return control.ss(a, b, np.eye(2 * masses), np.zeros((2 * masses, 1)), states=names, outputs=names,
                      inputs=["tau"])


def test_forty_state_lightly_damped_chain_where_slycot_fails():
    chain = _chain(20, seed=0, rayleigh=1e-5)
    plant = discretize(chain, 1e-3)
    q, r = np.eye(40), np.eye(1)
    # python-control 0.10.2 + slycot raises SlycotArithmeticError on this raw system (measured;
    # not asserted, so that a future slycot that copes does not fail this test)
    design = dlqr(plant, q, r)
    assert design.residual < 1e-8, f"residual {design.residual}"
    assert design.spectral_radius < 1, f"closed loop must be stable, rho = {design.spectral_radius}"
    # second algorithm: slycot after a diagonal state scaling (here balancing the continuous A,
    # which scales positions by ~1/ω against velocities) succeeds
    _, (t, _) = sla.matrix_balance(chain.A, permute=False, separate=True)
    ab = plant.A / t[:, None] * t[None, :]
    bb = plant.B / t[:, None]
    k_bal, _, _ = control.dlqr(ab, bb, q * t[:, None] * t[None, :], r)
    np.testing.assert_allclose(design.K, k_bal / t[None, :], rtol=1e-5,
                               err_msg="K against slycot on the balanced system (lightly damped: "
                                       "conditioning ~1e8, so 1e-5 relative)")


def test_uncontrollable_unstable_mode_is_explained():
    # a second, unactuated unstable state
    plant = control.ss([[1.0, 0.0], [0.0, 1.2]], [[1.0], [0.0]], np.eye(2), np.zeros((2, 1)), dt=0.01,
                       states=["theta_m", "theta_spin"], inputs=["V_m"])
    with pytest.raises(DesignError) as info:
        dlqr(plant, np.eye(2), [[1.0]])
    msg = str(info.value)
    assert "not stabilisable" in msg and "theta_spin" in msg and "z = 1.2" in msg, msg
    assert "theta_m," not in msg, f"the controllable state must not be blamed: {msg}"


def test_unweighted_rigid_mode_is_explained(knee_d):
    # the knee's rigid mode (z = 1: both angles together) is not seen by a velocity-only weight
    with pytest.raises(DesignError) as info:
        dlqr(knee_d, {"theta_m_dot": 1.0, "theta_L_dot": 1.0}, {"V_m": 1.0})
    msg = str(info.value)
    assert "not weighted by Q" in msg and "rigid-body" in msg, msg
    assert "theta_m" in msg and "theta_L" in msg, msg


def test_bad_weights_are_refused(knee_d):
    with pytest.raises(DesignError, match="unknown name"):
        dlqr(knee_d, {"theta_X": 1.0}, {"V_m": 1.0})
    with pytest.raises(DesignError, match="positive definite"):
        dlqr(knee_d, np.eye(4), [[0.0]])
    with pytest.raises(DesignError, match=r"shape \(4, 4\)"):
        dlqr(knee_d, np.eye(3), [[1.0]])
    with pytest.raises(DesignError, match="semidefinite"):
        dlqr(knee_d, np.eye(4), [[1.0]], N=np.full((4, 1), 10.0))


def test_pbh_counts_repeated_rigid_modes():
    a = sla.block_diag(np.eye(3), 0.5 * np.eye(2))
    b = np.vstack([np.zeros((3, 1)), np.ones((2, 1))])
    defects = uncontrollable_modes(a, b, ["a", "b", "c", "d", "e"])
    assert len(defects) == 1 and defects[0].multiplicity == 3, f"three modes at z = 1: {defects}"
    assert set(defects[0].states) == {"a", "b", "c"}, defects[0].states


@st.composite
def _stabilisable(draw):
    n = draw(st.integers(2, 6))
    m = draw(st.integers(1, 3))
    seed = draw(st.integers(0, 2 ** 31))
    rng = np.random.default_rng(seed)
    a = rng.normal(size=(n, n)) * draw(st.sampled_from([0.3, 1.0, 2.0]))
    b = rng.normal(size=(n, m))
    g = rng.normal(size=(n, n))
    q = g @ g.T + 1e-3 * np.eye(n)
    h = rng.normal(size=(m, m))
    r = h @ h.T + 0.1 * np.eye(m)
    return a, b, q, r


@settings(max_examples=40, deadline=None, derandomize=True)
@given(_stabilisable())
def test_random_stabilisable_systems_give_stable_loops(problem):
    a, b, q, r = problem
    # a random B of full column rank generically makes (A, B) controllable; Q > 0 observable
    sol = solve_dare(a, b, q, r)
    rho = np.max(np.abs(np.linalg.eigvals(a - b @ sol.K)))
    assert rho < 1, f"spectral radius {rho} must be < 1"
    assert sol.residual < 1e-8, f"residual {sol.residual}"
    s_ref = sla.solve_discrete_are(a, b, q, r)
    np.testing.assert_allclose(sol.S, s_ref, rtol=1e-6, atol=1e-8 * np.abs(s_ref).max(),
                               err_msg="against scipy on a well-posed random problem")


def test_waist_without_the_yaw_motor_is_not_stabilisable():
    waist = load_plant("plants/waist.toml")
    plant = discretize(waist, 1e-3)
    with pytest.raises(DesignError) as info:
        dlqr(plant, {q: 1.0 for q in waist.coordinates}, {"V1": 1.0, "V2": 1.0})
    msg = str(info.value)
    assert "not stabilisable from the commands ['V1', 'V2']" in msg and "theta_m3" in msg, msg


@pytest.fixture
def hard_problem():
    plant = discretize(_chain(8, seed=1, rayleigh=1e-4), 1e-3)
    return np.array(plant.A), np.array(plant.B), np.eye(16), np.eye(1)


def test_doubling_fallback_when_scipy_raises(monkeypatch, hard_problem):
    a, b, q, r = hard_problem
    s_ref = sla.solve_discrete_are(a, b, q, r)

    def broken(*args, **kwargs):
        raise np.linalg.LinAlgError("simulated failure")

    monkeypatch.setattr("compliantctl.synthesis.riccati.sla.solve_discrete_are", broken)
    sol = solve_dare(a, b, q, r)
    assert sol.solver.startswith("doubling"), f"the doubling fallback must be used, got {sol.solver}"
    np.testing.assert_allclose(sol.S, s_ref, rtol=1e-7, atol=1e-9 * np.abs(s_ref).max(),
                               err_msg="doubling agrees with scipy's Schur method")


def test_non_stabilising_scipy_answer_is_not_accepted(monkeypatch, hard_problem):
    a, b, q, r = hard_problem
    # S = 0 gives K = 0: the open loop, with its rigid mode at z = 1 — must be rejected
    monkeypatch.setattr("compliantctl.synthesis.riccati.sla.solve_discrete_are",
                        lambda a_, b_, q_, r_, s=None, balanced=True: np.zeros_like(q_))
    sol = solve_dare(a, b, q, r)
    assert sol.solver.startswith("doubling"), f"a wrong answer must fall back, got {sol.solver}"
    assert np.max(np.abs(sol.poles)) < 1 and sol.residual < 1e-8, "and the fallback is right"


def test_newton_refines_an_inaccurate_solution(monkeypatch, hard_problem):
    a, b, q, r = hard_problem
    s_ref = sla.solve_discrete_are(a, b, q, r)
    # a stabilising but perturbed S (relative error 1e-4): Newton steps must restore it
    exact = sla.solve_discrete_are
    monkeypatch.setattr("compliantctl.synthesis.riccati.sla.solve_discrete_are",
                        lambda a_, b_, q_, r_, s=None, balanced=True: exact(a_, b_, q_, r_) * (1 + 1e-4))
    sol = solve_dare(a, b, q, r)
    assert sol.solver == "scipy+newton", f"Newton refinement expected, got {sol.solver}"
    np.testing.assert_allclose(sol.S, s_ref, rtol=1e-8, atol=1e-10 * np.abs(s_ref).max(),
                               err_msg="refined S equals the accurate one")


@st.composite
def _stabilisable_not_controllable(draw):
    a, b, q, r = draw(_stabilisable())
    k = draw(st.integers(1, 3))
    seed = draw(st.integers(0, 2 ** 31))
    rng = np.random.default_rng(seed)
    # an uncontrollable but stable block (spectral radius 0.9) coupled into the controllable part
    a2 = rng.normal(size=(k, k))
    a2 *= 0.9 / max(np.max(np.abs(np.linalg.eigvals(a2))), 1e-12)
    n = a.shape[0]
    a_full = np.block([[a, rng.normal(size=(n, k))], [np.zeros((k, n)), a2]])
    b_full = np.vstack([b, np.zeros((k, b.shape[1]))])
    g = rng.normal(size=(n + k, n + k))
    return a_full, b_full, g @ g.T + 1e-3 * np.eye(n + k), r


@settings(max_examples=30, deadline=None, derandomize=True)
@given(_stabilisable_not_controllable())
def test_random_stabilisable_uncontrollable_systems_give_stable_loops(problem):
    a, b, q, r = problem
    sol = solve_dare(a, b, q, r)
    rho = np.max(np.abs(np.linalg.eigvals(a - b @ sol.K)))
    assert rho < 1, f"spectral radius {rho} must be < 1 (the uncontrollable block is stable)"
    assert sol.residual < 1e-8, f"residual {sol.residual}"


def test_solve_dare_shape_errors_name_the_matrix():
    with pytest.raises(DesignError, match=r"Q: expected shape \(2, 2\)"):
        solve_dare(np.eye(2), np.ones((2, 1)), np.eye(3), np.eye(1))
    with pytest.raises(DesignError, match="R: expected finite"):
        solve_dare(np.eye(2), np.ones((2, 1)), np.eye(2), [[np.nan]])


def test_pbh_handles_jordan_blocks_and_input_scaling():
    # integrator chain (a Jordan block at z = 1): one input at its end controls both states
    a = np.array([[1.0, 1.0], [0.0, 1.0]])
    assert uncontrollable_modes(a, np.array([[0.0], [1.0]]), ["x", "v"]) == [], "Jordan block is controllable"
    defects = uncontrollable_modes(a, np.array([[1.0], [0.0]]), ["x", "v"])
    assert len(defects) == 1 and defects[0].multiplicity == 1 and defects[0].states == ("v",), defects
    # the measure must not depend on the units of the inputs (a sensor with 1e-6 rad noise is
    # scaled by 1e6 inside the solver)
    waist = load_plant("plants/waist.toml")
    plant = discretize(waist, 1e-3)
    rows = [plant.output_labels.index(s) for s in ("theta_m1", "theta_m2", "theta_m3")]
    c = np.array(plant.C)[rows]
    for scale in (1e-6, 1.0, 1e6):
        found = uncontrollable_modes(np.array(plant.A).T, scale * c.T, list(plant.state_labels))
        assert found == [], f"motor encoders see the waist's rigid modes (sensor scale {scale}): {found}"


def test_rank_one_output_weight_blind_to_the_rigid_mode(knee_d):
    # weighting only the gear torque (θm − θL and its rate) leaves the rigid motion unweighted;
    # Q = Cᵀ C is rank one and its round-off must not hide that
    c = np.array(knee_d.C)[knee_d.output_labels.index("tau_gear")]
    with pytest.raises(DesignError, match="not weighted by Q"):
        dlqr(knee_d, np.outer(c, c) / 55.0 ** 2, [[1 / 24.0 ** 2]])
    ok = dlqr(knee_d, np.outer(c, c) / 55.0 ** 2 + np.diag([0, 1e2, 0, 0]), [[1 / 24.0 ** 2]])
    assert ok.spectral_radius < 1, "adding a load-angle weight makes it well posed"
