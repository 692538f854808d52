"""Frequency-response cases of python-control's test files, numbers carried over (the code is
ours), plus the exactness cases of issue 10 (ω = 0 with rigid-body modes, poles on channels,
round-off entries that mislead the balancing).

References: python-control 0.10.2 ``control/tests/statesp_test.py``, ``xferfcn_test.py`` and
``freqresp_test.py`` (test names cited at each case); 40-digit mpmath evaluation of
C (sI - A)^{-1} B + D; transfer-function closed forms.
"""

from __future__ import annotations

from pathlib import Path

import control
import mpmath
import numpy as np
import pytest

import compliantctl
from compliantctl.analysis import frequency_response
from compliantctl.errors import ParameterError

PLANTS = Path(__file__).resolve().parents[1] / "plants"


def mp_transfer(a, b, c, d, point: complex, digits: int = 40) -> np.ndarray:
    """C (sI - A)^{-1} B + D at the complex point s in ``digits``-digit arithmetic, (ny, nu)."""
    a, b, c, d = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (a, b, c, d))
    with mpmath.workdps(digits):
        m = mpmath.eye(a.shape[0]) * mpmath.mpc(point.real, point.imag) - mpmath.matrix(a.tolist())
        cm = mpmath.matrix(c.tolist())
        cols = [mpmath.lu_solve(m, mpmath.matrix(b[:, j].tolist())) for j in range(b.shape[1])]
        g = np.array([[complex((cm[i, :] * cols[j])[0]) for j in range(b.shape[1])] for i in range(c.shape[0])])
    return g + d


def row_error(value: np.ndarray, reference: np.ndarray) -> float:
    """Worst error of an output row relative to its largest entry (over inputs and frequencies)."""
    return float((np.abs(value - reference).max(axis=(1, 2)) / np.abs(reference).max(axis=(1, 2))).max())


# ----------------------------------------------------------------- statesp_test.py
# A, B, C, D of statesp_test.py::TestStateSpace::test_freq_resp and ::test_call
SYS22 = ([[-2, 0.5], [0.5, -0.3]], [[0.3, -1.3], [0.1, 0.]], [[0., 0.1], [-0.3, -0.2]], [[0., -0.8], [-0.3, 0.]])


def test_statesp_freq_resp_magnitude_and_phase():
    # statesp_test.py::TestStateSpace::test_freq_resp (published to 15 digits)
    true_mag = [[[0.0852992637230322, 0.00103596611395218], [0.935374692849736, 0.799380720864549]],
                [[0.55656854563842, 0.301542699860857], [0.609178071542849, 0.0382108097985257]]]
    true_phase = [[[-0.566195599644593, -1.68063565332582], [3.0465958317514, 3.14141384339534]],
                  [[2.90457947657161, 3.10601268291914], [-0.438157380501337, -1.40720969147217]]]
    resp = frequency_response(control.ss(*SYS22), [0.1, 10.0])
    assert np.allclose(resp.magnitude, true_mag, rtol=1e-12, atol=0), "magnitudes differ from the published ones"
    assert np.allclose(resp.phase, true_phase, rtol=1e-12, atol=0), "phases differ from the published ones"


@pytest.mark.parametrize("omega, expected", [
    (1.0, [[4.37636761e-05 - 0.01522976j, -7.92603939e-01 + 0.02617068j],
           [-3.31544858e-01 + 0.0576105j, 1.28919037e-01 - 0.14382495j]]),
    (32.0, [[-1.16548243e-05 - 3.13444825e-04j, -7.99936828e-01 + 4.54201816e-06j],
            [-3.00137118e-01 + 3.42881660e-03j, 6.32015038e-04 - 1.21462255e-02j]])], ids=["w1", "w32"])
@pytest.mark.parametrize("dt", [0.0, 1e-3], ids=["continuous", "zoh-1ms"])
def test_statesp_call_mimo_with_feedthrough(omega, expected, dt):
    # statesp_test.py::TestStateSpace::test_call: published to 9 digits (atol 1e-3 there, for the
    # sampled system too); ours against 40-digit arithmetic at the same point to 1e-12
    sys = control.ss(*SYS22)
    if dt:
        sys = control.sample_system(sys, dt)
    point = np.exp(1j * omega * dt) if dt else 1j * omega
    resp = frequency_response(sys, [omega]).complex[:, :, 0]
    reference = mp_transfer(sys.A, sys.B, sys.C, sys.D, point)
    assert np.allclose(resp, expected, rtol=0, atol=1e-3), f"G differs from the published value: {resp}"
    err = np.abs(resp - reference).max() / np.abs(reference).max()
    assert err < 1e-12, f"dt={dt}, ω={omega}: error {err:.1e} against 40-digit arithmetic"


def test_statesp_dc_gain_cases():
    # statesp_test.py::TestStateSpace::test_dc_gain_cont and ::test_dc_gain_discr (ω = 0)
    assert frequency_response(control.ss(-2., 6., 5., 0), [0.0]).complex[0, 0, 0] == pytest.approx(15.0, rel=1e-15)
    sys2 = control.ss(-2, [[6., 4.]], [[5.], [7.], [11]], np.zeros((3, 2)))
    expected = np.array([[15., 10.], [21., 14.], [33., 22.]])
    assert np.allclose(frequency_response(sys2, [0.0]).complex[:, :, 0], expected, rtol=1e-15, atol=0), \
        "dc gain of the 3x2 system"
    with np.errstate(all="ignore"):
        assert np.isinf(frequency_response(control.ss(0., 1., 1., 0.), [0.0]).complex[0, 0, 0]), \
            "integrator at ω = 0 is not infinite"
        averaging = frequency_response(control.ss(0.5, 0.5, 1, 0, True), [0.0]).complex[0, 0, 0]
        differencer = frequency_response(control.ss(0, 1, -1, 1, True), [0.0]).complex[0, 0, 0]
        summer = frequency_response(control.ss(1, 1, 1, 0, True), [0.0]).complex[0, 0, 0]
    assert averaging == pytest.approx(1.0, rel=1e-15), f"averaging filter dc gain {averaging}"
    assert abs(differencer) < 1e-15, f"differencer dc gain {differencer}"
    assert np.isinf(summer), f"summer (pole at z = 1) dc gain {summer} is not infinite"


def test_statesp_horner_system_322():
    # statesp_test.py::TestStateSpace::test_horner (sys322): G(j1) against 40 digits
    a = [[-3., 4., 2.], [-1., -3., 0.], [2., 5., 3.]]
    b = [[1., 4.], [-3., -3.], [-2., 1.]]
    c = [[4., 2., -3.], [1., 4., 3.]]
    d = [[-2., 4.], [0., 1.]]
    resp = frequency_response(control.ss(a, b, c, d), [1.0]).complex[:, :, 0]
    err = np.abs(resp - mp_transfer(a, b, c, d, 1j)).max()
    assert err < 1e-13, f"sys322 at j: error {err:.1e}"


# ----------------------------------------------------------------- xferfcn_test.py
def test_xferfcn_frequency_response_siso():
    # xferfcn_test.py::TestXferFcn::test_frequency_response_siso: (s² + 3s + 5)/(s³ + 6s² + 2s - 1)
    sys = control.ss(control.tf([1., 3., 5], [1., 6., 2., -1]))
    resp = frequency_response(sys, [0.1, 1., 10.])
    assert np.allclose(resp.magnitude[0, 0], [4.63507337473906, 0.707106781186548, 0.0866592803995351],
                       rtol=1e-12, atol=0), "magnitudes differ from the published ones"
    assert np.allclose(resp.phase[0, 0], [-2.89596891081488, -2.35619449019234, -1.32655885133871],
                       rtol=1e-12, atol=0), "phases differ from the published ones"


def test_xferfcn_call_discrete_time():
    # xferfcn_test.py::TestXferFcn::test_call_dtime: same TF with dt = 0.1 at z = j (ω T = π/2)
    sys = control.ss(control.tf([1., 3., 5], [1., 6., 2., -1], 0.1))
    g = frequency_response(sys, [np.pi / 2 / 0.1]).complex[0, 0, 0]
    assert abs(g - (-0.5 - 0.5j)) < 1e-12, f"G(z = j) = {g}, expected -0.5 - 0.5j"


#: xferfcn_test.py::TestXferFcn::test_freqresp_mimo without its improper entry (2, 3):
#: (3s² - 4s + 1)/1 has no state-space realisation; that entry is replaced by 0.
MIMO_NUM = [[[1., 2.], [0., 3.], [2., -1.]], [[1.], [4., 0.], [0.]]]
MIMO_DEN = [[[-3., 2., 4.], [1., 0., 0.], [2., -1.]], [[3., 0., .0], [2., -1., -1.], [1.]]]
MIMO_MAG = [[[0.49628709, 0.30714755, 0.03347381], [300., 3., 0.03], [1., 1., 1.]],
            [[33.333333, 0.33333333, 0.00333333], [0.39028569, 1.26491106, 0.19875914]]]


def test_xferfcn_mimo_with_round_off_entries():
    # control.ss of this TF carries 1e-17 entries and a 4-fold pole at 0 scattered to 1e-8:
    # balancing scaled states by 1.7e10 and lost 5 digits (3.7e-8 of the peak at ω = 0.1);
    # python-control itself (TB05AD) is within 4e-12 of the TF. Ours must hold 1e-9.
    tf = control.tf(MIMO_NUM, MIMO_DEN)
    sys = control.ss(tf)
    omega = np.array([0.1, 1., 10.])
    resp = frequency_response(sys, omega)
    exact = tf(1j * omega)
    err = row_error(resp.complex, exact)
    assert err < 1e-9, f"{resp.method}: row-normwise error {err:.1e} against the transfer functions"
    mag = resp.magnitude
    assert np.allclose(mag[0], MIMO_MAG[0], rtol=1e-7) and np.allclose(mag[1, :2], MIMO_MAG[1], rtol=1e-7), \
        "magnitudes differ from the published ones (8 digits)"


def test_xferfcn_call_mimo_at_2j():
    # xferfcn_test.py::TestXferFcn::test_call_mimo, at s = 2j (published to 15 digits); the
    # improper entry is not realisable and left out
    resp = frequency_response(control.ss(control.tf(MIMO_NUM, MIMO_DEN)), [2.0]).complex[:, :, 0]
    expected = [[0.147058823529412 + 0.0882352941176471j, -0.75, 1.],
                [-0.083333333333333, -0.188235294117647 - 0.847058823529412j]]
    assert np.allclose(resp[0], expected[0], rtol=1e-12, atol=0), f"row 1: {resp[0]}"
    assert np.allclose(resp[1, :2], expected[1], rtol=1e-12, atol=0), f"row 2: {resp[1, :2]}"


# ----------------------------------------------------------------- freqresp_test.py
# A, B, C, D of freqresp_test.py::dsystem_dt ("ssmimo")
SSMIMO = ([[-3., 4., 2.], [-1., -3., 0.], [2., 5., 3.]], [[1., 4.], [-3., -3.], [-2., 1.]],
          [[4., 2., -3.], [1., 4., 3.]], [[-2., 4.], [0., 1.]])


@pytest.mark.parametrize("dt", [0.1, True], ids=["dt0.1", "dtTrue"])
def test_freqresp_discrete_below_and_above_nyquist(dt):
    # freqresp_test.py::test_discrete: 100 points up to 0.99 Nyquist and 10 up to 1.1 Nyquist
    sys = control.ss(*SSMIMO, dt)
    period = 1.0 if dt is True else dt
    for omega in (np.linspace(10e-4, 0.99, 100) * np.pi / period, np.linspace(10e-4, 1.1, 10) * np.pi / period):
        resp = frequency_response(sys, omega)
        assert resp.dt == period, f"dt {resp.dt}, expected {period}"
        reference = np.stack([mp_transfer(*SSMIMO, np.exp(1j * w * period)) for w in omega[::9]], axis=-1)
        err = row_error(resp.complex[:, :, ::9], reference)
        assert err < 1e-12, f"dt={dt}: error {err:.1e} against 40-digit arithmetic at z = exp(jωT)"


def test_freqresp_jordan_block_siso_and_mimo():
    # freqresp_test.py::ss_siso / ss_mimo: A = [[1, 1], [0, 1]] (defective, unstable)
    a, omega = [[1., 1.], [0., 1.]], np.logspace(-1, 2, 50)
    s = 1j * omega
    siso = frequency_response(control.ss(a, [[0.], [1.]], [[1., 0.]], 0), omega).complex[0, 0]
    assert np.max(np.abs(siso * (s - 1) ** 2 - 1)) < 1e-13, "ss_siso is not 1/(s - 1)²"
    mimo = frequency_response(control.ss(a, np.eye(2), [[1., 0.]], [[0., 0.]]), omega).complex[0]
    assert np.max(np.abs(mimo[0] * (s - 1) - 1)) < 1e-13 and np.max(np.abs(mimo[1] * (s - 1) ** 2 - 1)) < 1e-13, \
        "ss_mimo is not [1/(s - 1), 1/(s - 1)²]"


def test_freqresp_poles_at_the_origin_and_on_the_axis():
    # freqresp_test.py::test_freqresp_warn_infinite and ::test_dcgain_consistency
    with np.errstate(all="ignore"):
        finite = frequency_response(control.tf2ss(control.tf([1], [1, 0.01])), [0.0]).complex[0, 0, 0]
        infinite = frequency_response(control.tf2ss(control.tf([1], [1, 0.01, 0])), [0.0]).complex[0, 0, 0]
        on_pole = frequency_response(control.tf2ss(control.tf([1, 1], [1, 0, 1])), [1.0]).complex[0, 0, 0]
    assert finite == pytest.approx(100.0, rel=1e-13), f"1/(s + 0.01) at 0: {finite}"
    assert np.isinf(infinite), f"1/(s² + 0.01 s) at 0: {infinite}"
    assert not np.isfinite(on_pole) or abs(on_pole) > 1e15, f"(s + 1)/(s² + 1) at j: {on_pole}"


# ----------------------------------------------------------------- issue 10: exact at ω = 0
def test_finite_channel_beside_an_integrator_is_exact_at_zero():
    # diag(1/s, 1/(s + 1)): only the (1, 1) channel sees the pole at 0 (was inf everywhere)
    sys = control.ss([[0., 0.], [0., -1.]], np.eye(2), np.eye(2), np.zeros((2, 2)))
    with np.errstate(all="ignore"):
        g = frequency_response(sys, [0.0, 2.0]).complex
    assert np.isinf(g[0, 0, 0]) and g[0, 1, 0] == 0 and g[1, 0, 0] == 0 and g[1, 1, 0] == 1.0, \
        f"G(0) = {g[:, :, 0]}, expected [[inf, 0], [0, 1]]"
    assert abs(g[0, 0, 1] - 1 / 2j) < 1e-16 and abs(g[1, 1, 1] - 1 / (1 + 2j)) < 1e-16, "G(2j) is wrong"


@pytest.mark.parametrize("plant, channels", [
    ("ccub-knee", [("theta_L_dot", "V_m"), ("theta_m_dot", "V_m"), ("tau_gear", "V_m"), ("theta_L_dot", "tau_L")]),
    ("waist", [("theta_La_dot", "V1"), ("theta_Lb_dot", "V2"), ("theta_m3_dot", "V3"), ("theta_Lc_dot", "tau_La")]),
], ids=["knee", "waist"])
def test_rigid_body_velocities_are_their_dc_gain_at_zero(plant, channels):
    # Was: knee θL'/V_m at 0 gave +0.2549 for the DC gain -0.1507, the waist θLa'/V1 0.204
    # for -0.301. Reference: the real part of 40-digit arithmetic at ω = 1e-5 rad/s: the finite
    # channels are analytic and real at 0, Re G(jω) = G(0) + O(ω²/ω_slow²) with the slowest
    # nonzero pole ω_slow > 1 rad/s; nearer 0 the rounding of the float A (its rigid-body
    # eigenvalue at ~1e-13 instead of 0) would spoil even the 40-digit evaluation.
    model = compliantctl.load_plant(PLANTS / f"{plant}.toml")
    outputs = sorted({o for o, _ in channels})
    inputs = sorted({i for _, i in channels})
    sys = model.ss(outputs)
    slowest = np.abs(np.linalg.eigvals(np.asarray(sys.A)))
    assert slowest[slowest > 1e-6].min() > 1.0, "the reference needs the slowest nonzero pole above 1 rad/s"
    cols = [model.input_names.index(i) for i in inputs]
    resp = frequency_response(model, [0.0], outputs=outputs, inputs=inputs)
    reference = mp_transfer(sys.A, np.asarray(sys.B)[:, cols], sys.C, np.asarray(sys.D)[:, cols], 1e-5j).real
    for out, inp in channels:
        i, j = outputs.index(out), inputs.index(inp)
        value, exact = resp[out, inp][0], reference[i, j]
        assert np.isfinite(value) and abs(value - exact) <= 1e-8 * np.abs(reference[i]).max(), \
            f"{plant} {out}/{inp} at ω = 0: {value}, DC gain {exact:.10g}"


def test_rigid_body_positions_are_infinite_at_zero_and_right_just_above():
    # knee θL/V_m: a pole at 0 (was 4.2e12 at ω = 0); at 1e-6 rad/s against 40 digits
    model = compliantctl.load_plant(PLANTS / "ccub-knee.toml")
    sys = model.ss(["theta_L", "theta_m"])
    with np.errstate(all="ignore"):
        resp = frequency_response(model, [0.0, 1e-6, 1.0], outputs=["theta_L", "theta_m"], inputs=["V_m"])
    assert np.all(np.isinf(resp.complex[:, 0, 0])), f"positions at ω = 0: {resp.complex[:, 0, 0]}"
    for k, w in ((1, 1e-6), (2, 1.0)):
        exact = mp_transfer(sys.A, np.asarray(sys.B)[:, :1], sys.C, np.asarray(sys.D)[:, :1], 1j * w)[:, 0]
        err = np.abs(resp.complex[:, 0, k] - exact).max() / np.abs(exact).max()
        assert err < 1e-9, f"knee positions at ω = {w}: error {err:.1e} against 40 digits"


@pytest.mark.parametrize("gear_damping", [0.0, 2.0], ids=["undamped", "damped"])
def test_torque_driven_two_mass_is_exact_at_zero(gear_damping):
    # torque-driven two-mass, nothing to ground: a double zero eigenvalue (position and
    # momentum). At DC: gear torque / motor torque J_L / (J_m + J_L) = 0.8, over the load
    # torque -J_m / (J_m + J_L) = -0.2; deflection those over K; accelerations 1 / (J_m + J_L);
    # velocities and positions infinite. (Was: velocities 1e31, spring torque -5e15,
    # accelerations 0 with the gear damping.)
    from compliantctl.parts import Drive
    from compliantctl.plants import Load, SingleDriveParams, single_drive
    jm, jl, k = 0.1, 0.4, 1e4
    model = single_drive(SingleDriveParams(drive=Drive(name="m", rotor_inertia=jm, viscous_damping=0.0),
                                           gear_stiffness=k, gear_damping=gear_damping, load=Load(inertia=jl),
                                           electrical="torque"))
    outputs = ["tau_gear", "delta_gear", "theta_m_ddot", "theta_L_ddot", "theta_L_dot", "theta_m"]
    with np.errstate(all="ignore"):
        resp = frequency_response(model, [0.0], outputs=outputs, inputs=["tau_m", "tau_L"])
    g = resp.complex[:, :, 0]
    sign = np.sign(g[0, 0].real)        # the deflection's sign convention is the builder's
    expected = {"tau_gear": sign * np.array([jl, -jm]) / (jm + jl),
                "delta_gear": sign * np.array([jl, -jm]) / (jm + jl) / k,
                "theta_m_ddot": np.full(2, 1 / (jm + jl)), "theta_L_ddot": np.full(2, 1 / (jm + jl))}
    for out, value in expected.items():
        got = resp[out, "tau_m"][0], resp[out, "tau_L"][0]
        assert np.allclose(got, value, rtol=1e-12, atol=0), f"{out} at ω = 0: {got}, expected {value}"
    assert np.all(np.isinf(g[4:])), f"velocity and position at ω = 0 are not infinite: {g[4:]}"


def test_non_finite_frequencies_are_named():
    sys = control.ss(*SYS22)
    for bad in (np.nan, np.inf, -np.inf):
        with pytest.raises(ParameterError, match=r"finite.*index 1"):
            frequency_response(sys, [1.0, bad, 2.0])
