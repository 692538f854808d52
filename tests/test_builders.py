"""Drive builders against closed forms, limits of each other, and the seed's equations."""

from __future__ import annotations

from dataclasses import replace

import control
import numpy as np
import pytest
import sympy as sp

from compliantctl.errors import ParameterError, SignalNameError
from compliantctl.io.plant_file import read_plant
from compliantctl.parts import Drive
from compliantctl.plants import (CableActuator, CableDriveParams, DifferentialDriveParams, Load, SingleDriveParams,
                                 WaistDriveParams, cable_drive, cable_drive_reduced, differential_drive,
                                 differential_drive_reduced, series_stiffness, single_drive, waist_drive)


def _two_mass(jm=0.14, jl=0.09, k=9400.0, **kw):
    return single_drive(SingleDriveParams(drive=Drive(name="m", rotor_inertia=jm, **kw.pop("drive", {})),
                                          gear_stiffness=k, load=Load(inertia=jl), **kw))


def _freq_resp(sys, w):
    """Independent evaluation C (jwI - A)^-1 B + D by dense solves."""
    a, b, c, d = (np.asarray(m) for m in (sys.A, sys.B, sys.C, sys.D))
    n = a.shape[0]
    return np.array([c @ np.linalg.solve(1j * wi * np.eye(n) - a, b) + d for wi in w])


def test_two_mass_resonance_and_antiresonance_closed_forms():
    jm, jl, k = 0.14, 0.09, 9400.0
    model = _two_mass(jm, jl, k, electrical="torque")
    sys = model.ss(outputs=["theta_m"])
    a = np.asarray(sys.A)
    poles = np.linalg.eigvals(a)
    w_res = np.sqrt(k * (1 / jm + 1 / jl))
    w_anti = np.sqrt(k / jl)
    # the oscillatory pair: simple eigenvalues, accurate to ~eps ||A||
    pair = poles[np.argsort(-np.abs(poles))[:2]]
    assert np.sort(pair.imag) == pytest.approx([-w_res, w_res], rel=1e-9), "resonance sqrt(K(1/Jm + 1/JL))"
    assert np.abs(pair.real).max() < 1e-9 * w_res, "undamped: the oscillatory pair is on the imaginary axis"
    # the rigid-body mode is a Jordan block at 0, whose computed eigenvalues scatter by up to
    # ~sqrt(eps) ||A|| (1.9e-6 on some CPUs): check its structure, and only the cluster's mean
    # (a trace, accurate to ~eps ||A||) and size on the eigenvalues
    rigid_position, rigid_velocity = np.array([1.0, 1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0, 1.0])
    assert np.array_equal(a @ rigid_position, np.zeros(4)), "a common rotation is in the null space of A (K 1 = 0)"
    assert np.array_equal(a @ rigid_velocity, rigid_position), "a common speed drifts: Jordan chain A v = x"
    assert np.linalg.matrix_rank(a) == 3, "rank A = 3: the double eigenvalue 0 has one eigenvector (defective)"
    rigid = poles[np.argsort(-np.abs(poles))[2:]]
    norm = np.linalg.norm(a, 2)
    assert abs(rigid.mean()) < 100 * np.finfo(float).eps * norm, f"rigid cluster {rigid} is not centred on 0"
    assert np.abs(rigid).max() < 10 * np.sqrt(np.finfo(float).eps) * norm, f"rigid cluster {rigid} is not at 0"
    zeros = control.zeros(control.ss(sys.A, sys.B[:, :1], sys.C, sys.D[:, :1]))
    assert np.abs(zeros.imag).max() == pytest.approx(w_anti, rel=1e-9), "anti-resonance sqrt(K/JL): motor-side zeros"


def test_damped_two_mass_poles_match_characteristic_polynomial():
    jm, jl, k, bm, bg, bl = 0.14, 0.09, 9400.0, 0.5, 2.0, 0.05
    model = single_drive(SingleDriveParams(drive=Drive(name="m", rotor_inertia=jm, viscous_damping=bm),
                                           gear_stiffness=k, gear_damping=bg, load=Load(inertia=jl, damping=bl),
                                           electrical="torque"))
    s = np.polynomial.Polynomial([0, 1])
    char = (jm * s**2 + (bm + bg) * s + k) * (jl * s**2 + (bl + bg) * s + k) - (bg * s + k) ** 2
    expected = np.sort_complex(char.roots())
    got = np.sort_complex(np.linalg.eigvals(np.asarray(model.ss().A)))
    assert np.allclose(got, expected, rtol=1e-9, atol=1e-9), "poles = roots of det(J s^2 + B s + K)"


def test_voltage_static_gain_equals_back_emf_formula():
    drive = dict(viscous_damping=0.2, torque_constant=-6.57, back_emf_constant=-6.57, resistance=1.75)
    model = _two_mass(drive=drive, electrical="voltage")
    d = model.drives[0]
    # steady speed: N Kt/R V = (N^2 Kt Kb/R + B_mm + B_LL) w
    w_ss = d.voltage_gain / (d.back_emf_damping + 0.2 + 0.0)
    sys = model.ss(outputs=["theta_L_dot", "i_m"])
    g = _freq_resp(sys, [1e-7])[0]
    assert g[0, 0].real == pytest.approx(w_ss, rel=1e-6), "steady speed per volt (back-EMF formula)"
    i_ss = (1 - d.back_emf_constant * w_ss) / d.resistance
    assert g[1, 0].real == pytest.approx(i_ss, rel=1e-6), "steady current (V - N Kb w)/R per volt"
    assert abs(d.back_emf_damping - 6.57**2 / 1.75) < 1e-12, "back-EMF damping N^2 Kt Kb / R"


def test_inductance_model_tends_to_the_voltage_model():
    drive = dict(viscous_damping=0.2, torque_constant=-6.57, back_emf_constant=-6.57, resistance=1.75,
                 inductance=8.3e-4)
    lmod = _two_mass(drive=drive, electrical="voltage_inductance")
    vmod = _two_mass(drive=drive, electrical="voltage")
    assert lmod.state_names[-1] == "i_m", "current state added"
    w = np.logspace(-1, 2, 30)  # R/L = 2100 rad/s: well below the electrical pole
    gl = _freq_resp(lmod.ss(["theta_L_dot"]), w)[:, 0, 0]
    gv = _freq_resp(vmod.ss(["theta_L_dot"]), w)[:, 0, 0]
    assert np.allclose(gl, gv, rtol=0.06), "inductance only matters near R/L"
    tiny = _two_mass(drive={**drive, "inductance": 1e-9}, electrical="voltage_inductance")
    gt = _freq_resp(tiny.ss(["theta_L_dot"]), w)[:, 0, 0]
    assert np.allclose(gt, gv, rtol=1e-5), "L -> 0 gives the voltage model (2.4)"


def _cable_params(jc):
    return CableDriveParams(actuator=CableActuator(drive=Drive(name="m", rotor_inertia=0.07), gear_stiffness=4400.0,
                                                   cable_stiffness=5.9e5, wheel_radius=0.02, wheel_inertia=jc),
                            load=Load(inertia=0.0086), pulley_radius=0.025, electrical="torque")


def test_series_stiffness_formula():
    km, kc, r = 4400.0, 5.9e5, 0.02
    assert series_stiffness(km, kc, r) == pytest.approx(1 / (1 / km + 1 / (kc * r * r)), rel=1e-12), \
        "springs in series add compliances"


def test_reduced_cable_model_is_the_limit_of_the_full_one():
    reduced = cable_drive_reduced(_cable_params(0.0))
    full = cable_drive(_cable_params(1e-9))
    w_first = reduced.natural_frequencies()[-1]
    w = np.linspace(0.05, 0.8, 20) * w_first
    gr = _freq_resp(reduced.ss(["theta_L", "theta_m"]), w)[:, :, 0]
    gf = _freq_resp(full.ss(["theta_L", "theta_m"]), w)[:, :, 0]
    assert np.allclose(gf, gr, rtol=1e-5), "below the first resonance, J_c -> 0 recovers the series model"
    assert full.natural_frequencies()[1] == pytest.approx(w_first, rel=1e-6), "same first mode"
    with pytest.raises(ParameterError, match="J_c > 0"):
        cable_drive(_cable_params(0.0))


def _actuator(name, jc=0.0, kc=1.31e5, r=0.02):
    return CableActuator(drive=Drive(name=name, rotor_inertia=0.0725), gear_stiffness=4400.0, cable_stiffness=kc,
                         wheel_radius=r, wheel_inertia=jc)


def _diff_params(jc, scale=1.0):
    return DifferentialDriveParams(actuator1=_actuator("m1", jc, 1.31e5 * scale), actuator2=_actuator("m2", jc, 1.2e5 * scale, 0.021),
                                   load_a=Load(inertia=0.15), load_b=Load(inertia=0.14),
                                   pulley_radius_a=0.02, pulley_radius_b=0.019, electrical="torque")


def test_reduced_differential_is_the_limit_of_the_full_one():
    reduced = differential_drive_reduced(_diff_params(0.0))
    full = differential_drive(_diff_params(1e-10))
    w = np.linspace(0.05, 0.8, 15) * reduced.natural_frequencies()[-1]
    outs = ["theta_La", "theta_Lb", "theta_m1", "theta_m2"]
    gr = _freq_resp(reduced.ss(outs), w)[:, :, :2]
    gf = _freq_resp(full.ss(outs), w)[:, :, :2]
    assert np.allclose(gf, gr, rtol=1e-5), "J1, J2 -> 0 recovers (2.23)-(2.26)"


def _static_equilibrium(model, clamp, tau):
    """Solve K q = Gd tau with the clamped coordinates held at 0 (motors position-locked)."""
    k = np.asarray(model.stiffness)
    free = [i for i, c in enumerate(model.coordinates) if c not in clamp]
    q = np.zeros(model.n_coordinates)
    q[free] = np.linalg.solve(k[np.ix_(free, free)], (model.disturbance_matrix @ tau)[free])
    return q


@pytest.mark.parametrize("scale", [1.0, 1e6], ids=["nominal", "stiff"])
def test_differential_rigid_kinematics_at_static_equilibrium(scale):
    p = _diff_params(2e-5, scale)
    model = differential_drive(p)
    tau = np.array([3.0, -2.0])
    q = dict(zip(model.coordinates, _static_equilibrium(model, {"theta_m1", "theta_m2"}, tau)))
    r1, r2, ra, rb = 0.02, 0.021, p.pulley_radius_a, p.pulley_radius_b
    s1 = r1 * q["theta_1"] - ra * q["theta_La"] - rb * q["theta_Lb"]
    s2 = r2 * q["theta_2"] - ra * q["theta_La"] + rb * q["theta_Lb"]
    f1, f2 = p.actuator1.cable_stiffness * s1, p.actuator2.cable_stiffness * s2
    # free-body statics of the loads (2.17)-(2.18) at rest: the cable tensions balance the load torques
    assert ra * (f1 + f2) == pytest.approx(-tau[0], rel=1e-9), "axis a torque balance"
    assert rb * (f1 - f2) == pytest.approx(-tau[1], rel=1e-9), "axis b torque balance"
    # cable wheels (2.16): the gear torque balances the cable torque
    assert p.actuator1.gear_stiffness * (0 - q["theta_1"]) == pytest.approx(r1 * f1, rel=1e-9), "wheel 1 statics"
    assert p.actuator2.gear_stiffness * (0 - q["theta_2"]) == pytest.approx(r2 * f2, rel=1e-9), "wheel 2 statics"
    # rigid kinematics r1 th1 = Ra thLa + Rb thLb hold up to the cable stretch F/K, which vanishes when stiff
    relative = max(abs(s1) / abs(r1 * q["theta_1"]), abs(s2) / abs(r2 * q["theta_2"]))
    if scale > 1:
        assert relative < 1e-3, f"stiff cables: rigid kinematics hold (relative residual {relative:.2e})"
    else:
        assert relative > 1.0, "nominal cables stretch more than the gears twist (the test is sensitive)"


def _waist_params(coupling, **kw):
    acts = dict(actuator1=_actuator("m1"), actuator2=_actuator("m2", r=0.021), actuator3=_actuator("m3", kc=6.5e4, r=0.022))
    acts.update(kw.pop("actuators", {}))
    return WaistDriveParams(**acts, load_a=Load(inertia=0.15), load_b=Load(inertia=0.14), load_c=Load(inertia=0.09),
                            pulley_radius_a=0.02, pulley_radius_b=0.019, pulley_radius_c=0.04, yaw_drag_radius=0.022,
                            coupling=coupling, electrical="torque", **kw)


def _symbolic_waist_k(p):
    """K of (2.23)-(2.26), (2.31)-(2.32) derived with sympy from the printed equations."""
    th = sp.symbols("m1 La Lb m2 m3 Lc")
    m1, la, lb, m2, m3, lc = th
    k1, k2, k3 = (sp.nsimplify(a.series_stiffness, rational=False) for a in (p.actuator1, p.actuator2, p.actuator3))
    r1, r2, r3 = (a.wheel_radius for a in (p.actuator1, p.actuator2, p.actuator3))
    ra, rb, rc, d3 = p.pulley_radius_a, p.pulley_radius_b, p.pulley_radius_c, p.yaw_drag_radius
    d1 = m1 - ra / r1 * la - rb / r1 * lb
    d2 = m2 - ra / r2 * la + rb / r2 * lb
    dy = m3 - rc / r3 * lc - d3 / r3 * lb
    # each row: the spring terms moved to the left-hand side, "J th'' + (this) = inputs"
    rows = [k1 * d1,
            -(k1 * ra / r1 * d1 + k2 * ra / r2 * d2),
            -(k1 * rb / r1 * d1 - k2 * rb / r2 * d2),
            k2 * d2,
            k3 * dy,
            -(k3 * rc / r3 * dy)]
    return np.array(sp.Matrix(rows).jacobian(sp.Matrix(th)).tolist(), dtype=float)


def test_waist_seed_k_equals_the_printed_equations():
    p = _waist_params("seed")
    k = np.asarray(waist_drive(p).stiffness)
    ks = _symbolic_waist_k(p)
    assert np.allclose(k, ks, rtol=1e-12, atol=1e-9), "seed K = Jacobian of (2.23)-(2.26), (2.31)-(2.32)"
    assert k[3, 2] > 0, "K(4,3) = +Kme2 Rb/r2 as (2.26), not Appendix A's sign"


def test_waist_symmetric_variant_and_the_seed_asymmetry():
    p = _waist_params("symmetric")
    k_sym = np.asarray(waist_drive(p).stiffness)
    k_seed = np.asarray(waist_drive(replace(p, coupling="seed")).stiffness)
    assert np.allclose(k_sym, k_sym.T, rtol=0, atol=1e-12), "symmetric variant is symmetric"
    assert np.linalg.eigvalsh(k_sym).min() > -1e-9 * np.abs(k_sym).max(), "and positive semi-definite"
    diff = k_sym - k_seed
    kme3, r3, d3, rc = p.actuator3.series_stiffness, 0.022, 0.022, 0.04
    expected = np.zeros((6, 6))
    lb, m3, lc = 2, 4, 5
    # the yaw cable's reaction on theta_Lb: -(D3/r3) Kme3 * delta3 in the theta_Lb row
    expected[lb, m3] = -kme3 * d3 / r3
    expected[lb, lc] = kme3 * d3 * rc / r3**2
    expected[lb, lb] = kme3 * (d3 / r3) ** 2
    assert np.allclose(diff, expected, rtol=1e-12, atol=1e-9), "the seed's asymmetry is exactly the yaw term"
    asym = k_seed - k_seed.T
    nz = {tuple(ix) for ix in np.argwhere(np.abs(asym) > 1e-9)}
    assert nz == {(lb, m3), (m3, lb), (lb, lc), (lc, lb)}, "only the yaw/theta_Lb entries are asymmetric"


def test_waist_exact_decoupling_condition():
    """Identical drives with Ra/r1 = Rb/r2 = Ra/r2 = Rb/r1: V1 -> axis a only, V2 -> axis b only."""
    same = _actuator("m")
    p = WaistDriveParams(actuator1=replace(same, drive=replace(same.drive, name="m1")),
                         actuator2=replace(same, drive=replace(same.drive, name="m2")),
                         actuator3=_actuator("m3", r=0.022), load_a=Load(inertia=0.15), load_b=Load(inertia=0.14),
                         load_c=Load(inertia=0.09), pulley_radius_a=0.02, pulley_radius_b=0.02, pulley_radius_c=0.04,
                         yaw_drag_radius=0.0, electrical="voltage", alpha=1e-3)
    sys = waist_drive(p).ss(["theta_La", "theta_Lb"])
    g = _freq_resp(sys, np.logspace(0, 3, 25))
    assert np.abs(g[:, 0, 1]).max() < 1e-12 * np.abs(g[:, 0, 0]).max(), "V2 does not move axis a"
    assert np.abs(g[:, 1, 0]).max() < 1e-12 * np.abs(g[:, 1, 1]).max(), "V1 does not move axis b"


def test_waist_decoupling_matrix_and_names():
    model = waist_drive(_waist_params("symmetric", decoupling_gain=0.4))
    assert np.allclose(model.command_map, [[1, 1, 0], [1, -1, 0], [0, 0.4, 1]]), "G_dec(lambda) of (2.36)"
    assert model.input_names == ("T1", "T2", "T3", "tau_La", "tau_Lb", "tau_Lc")
    g = model.second_order().G
    assert np.allclose(g[4], [0, 0.4, 1]), "motor 3 receives lambda V2 + V3"


def test_ss_names_and_spring_outputs():
    model = _two_mass(electrical="torque")
    sys = model.ss(outputs=["tau_gear", "delta_gear", "theta_L_ddot"])
    assert list(sys.state_labels) == ["theta_m", "theta_L", "theta_m_dot", "theta_L_dot"]
    assert list(sys.input_labels) == ["tau_m", "tau_L"]
    x = np.array([0.01, 0.004, 0.0, 0.0])
    y = np.asarray(sys.C) @ x
    assert y[0] == pytest.approx(9400.0 * 0.006), "transmitted torque K_m (theta_m - theta_L)"
    assert y[1] == pytest.approx(0.006), "deflection"
    with pytest.raises(SignalNameError, match=r"unknown output\(s\) \['tau_gearbox'\].*valid outputs.*tau_gear"):
        model.ss(outputs=["tau_gearbox"])


def test_models_are_immutable(repo):
    model = read_plant(repo / "plants" / "ccub-knee.toml").build()
    with pytest.raises(ValueError):
        model.stiffness[0, 0] = 1.0
    with pytest.raises(AttributeError):
        model.name = "other"
    assert model.rebuilt(load__inertia=0.2).inertia[1, 1] == 0.2, "rebuilt gives a new model"
    assert model.inertia[1, 1] == 0.09, "the original is unchanged"


def test_rejects_non_physical_parameters():
    with pytest.raises(ParameterError, match=r"load inertia J_L: expected a value > 0 kg\*m\^2, got -1.0"):
        Load(inertia=-1.0)
    with pytest.raises(ParameterError, match="gear stiffness K_m: expected a value > 0"):
        _two_mass(k=0.0)
    with pytest.raises(ParameterError, match="ratio N: expected a non-zero value"):
        Drive(name="m", rotor_inertia=1.0, ratio=0.0)
    with pytest.raises(ParameterError, match="expected a finite number"):
        Load(inertia=float("nan"))
