"""lqrd (continuous cost sampled exactly), weights by name and Bryson defaults."""

from __future__ import annotations

import control
import numpy as np
import pytest
from scipy.integrate import quad_vec
from scipy.linalg import expm

from compliantctl import DesignError, load_plant
from compliantctl.synthesis import build_weights, bryson, default_limits, discretize, dlqr, lqrd, sample_cost


def test_sampled_cost_of_an_integrator_matches_closed_form():
    # x' = b u, cost q x² + r u²: Φ(t) = [[1, b t], [0, 1]] integrates to
    # Qd = q T, Nd = q b T²/2, Rd = r T + q b² T³/3
    b, q, r, ts = 3.0, 2.0, 0.5, 0.01
    cost = sample_cost([[0.0]], [[b]], [[q]], [[r]], None, ts)
    assert cost.Q[0, 0] == pytest.approx(q * ts, rel=1e-12), "Qd"
    assert cost.N[0, 0] == pytest.approx(q * b * ts ** 2 / 2, rel=1e-12), "Nd"
    assert cost.R[0, 0] == pytest.approx(r * ts + q * b * b * ts ** 3 / 3, rel=1e-12), "Rd"


@pytest.mark.parametrize("plant_file", ["plants/ccub-knee.toml", "plants/ankle-sea.toml"])
def test_sampled_cost_against_quadrature(plant_file):
    # the ankle's stiff cable mode makes e^{-Fᵀ Ts} overflow without the halving
    model = load_plant(plant_file)
    sys_c = model.ss()
    nx = sys_c.nstates
    a, b = np.array(sys_c.A), np.array(sys_c.B)[:, :1]
    rng = np.random.default_rng(3)
    g = rng.normal(size=(nx, nx))
    q = g @ g.T
    r = np.array([[0.7]])
    n = rng.normal(size=(nx, 1)) * 0.1
    ts = 1e-3
    cost = sample_cost(a, b, q, r, n, ts)
    f = np.zeros((nx + 1, nx + 1))
    f[:nx, :nx], f[:nx, nx:] = a, b
    w = np.block([[q, n], [n.T, r]])
    # adaptive quadrature of Φᵀ W Φ, an independent route (slow, but only a few ms of integrand)
    ref, err = quad_vec(lambda t: expm(f * t).T @ w @ expm(f * t), 0.0, ts, epsrel=1e-11, epsabs=0)
    wd = np.block([[cost.Q, cost.N], [cost.N.T, cost.R]])
    np.testing.assert_allclose(wd, ref, rtol=1e-8, atol=1e-10 * np.abs(ref).max(),
                               err_msg="W_d against adaptive quadrature")


def test_lqrd_approaches_continuous_lqr():
    knee = load_plant("plants/ccub-knee.toml")
    q = np.diag([0.0, 1e4, 0.0, 1.0])
    r = np.array([[1e-2]])
    k_cont, _, _ = control.lqr(knee.ss().A, knee.ss().B[:, :1], q, r)
    design = lqrd(knee, q, r, Ts=1e-5)
    # the sampled design differs from the continuous one by O(Ts · bandwidth); here < 1 %
    np.testing.assert_allclose(design.K, k_cont, rtol=1e-2, err_msg="lqrd -> continuous LQR as Ts -> 0")
    assert design.spectral_radius < 1, "stable"


def test_lqrd_refuses_discrete_models():
    knee = load_plant("plants/ccub-knee.toml")
    with pytest.raises(DesignError, match="continuous"):
        lqrd(discretize(knee, 1e-3), np.eye(4), [[1.0]], Ts=1e-3)


def test_output_weights_are_ct_qy_c_with_feedthrough():
    knee = load_plant("plants/ccub-knee.toml")
    plant = discretize(knee, 1e-3)
    w = build_weights(plant, inputs=["V_m"], outputs={"tau_gear": 2.0, "i_m": 3.0}, input_weights={"V_m": 0.5})
    sig = knee.signals()
    c_t, c_i, d_i = sig["tau_gear"].c, sig["i_m"].c, sig["i_m"].d[0]
    np.testing.assert_allclose(w.Q, 2.0 * np.outer(c_t, c_t) + 3.0 * np.outer(c_i, c_i), rtol=1e-12,
                               err_msg="Q = Cᵀ Qy C")
    np.testing.assert_allclose(w.N[:, 0], 3.0 * c_i * d_i, rtol=1e-12, err_msg="N = Cᵀ Qy D (current has D)")
    assert w.R[0, 0] == pytest.approx(0.5 + 3.0 * d_i ** 2, rel=1e-12), "R = R_u + Dᵀ Qy D"
    design = dlqr(plant, w.Q + np.diag([0, 1e4, 0, 0]), w.R, N=w.N)
    assert design.spectral_radius < 1, "the weights make a valid design"


def test_bryson_and_default_limits():
    assert bryson({"V_m": 24.0})["V_m"] == pytest.approx(1 / 576), "1 / max²"
    knee = load_plant("plants/ccub-knee.toml")
    lim = default_limits(knee)
    assert lim["V_m"] == 24.0, f"supply voltage of the knee: {lim}"
    assert lim["tau_gear"] == 55.0, f"peak torque of the CSD-17-100 gearbox (catalog): {lim}"
    waist = load_plant("plants/waist.toml")
    wl = default_limits(waist)
    assert set(wl) >= {"V1", "V2", "V3"}, f"every waist command has a limit: {wl}"
    with pytest.raises(DesignError, match="> 0"):
        bryson({"V_m": 0.0})


def test_weight_errors_name_the_signal():
    plant = discretize(load_plant("plants/ccub-knee.toml"), 1e-3)
    with pytest.raises(DesignError, match="tau_spring"):
        build_weights(plant, inputs=["V_m"], outputs={"tau_spring": 1.0}, input_weights={"V_m": 1.0})
    with pytest.raises(DesignError, match="positive definite"):
        build_weights(plant, inputs=["V_m"], states={"theta_L": 1.0})
    with pytest.raises(DesignError, match=">= 0"):
        build_weights(plant, inputs=["V_m"], states={"theta_L": -1.0}, input_weights={"V_m": 1.0})
