"""The multivariable describing-function test of friction loops (compliantctl.analysis.friction_loop).

Independent sources: closed forms of scalar loops (a mass under PD + integral control; three equal lags,
arg = -pi at omega = sqrt(3), |h| = K/8), carried into two channels by a known modal decomposition
H = V diag(h_a, h_b) V^T (V orthogonal: the eigenloci are h_a and h_b, the Hermitian part's smallest
eigenvalue min(Re h_a, Re h_b)), and the harmonic balance solved directly by friction_limit_cycle
(least squares on v = -H f) from the crossing's starting values.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from compliantctl.analysis.describing_function import friction_limit_cycle
from compliantctl.analysis.friction_loop import friction_loop_test, pair_directions
from compliantctl.errors import ParameterError

W = np.logspace(-2, 2, 4000)  # rad/s


def mass_pid(w: np.ndarray, mass: float, kd: float, kp: float, ki: float) -> np.ndarray:
    """Velocity per friction torque of a mass J under u = -(Kp + Ki/s + Kd s) x: s^2 / (J s^3 + Kd s^2 + Kp s + Ki)."""
    s = 1j * w
    return s * s / (mass * s ** 3 + kd * s * s + kp * s + ki)


def three_lags(w: np.ndarray, gain: float) -> np.ndarray:
    """K / (s + 1)^3: arg = -pi at omega = sqrt(3) rad/s, where |h| = K / 8."""
    return gain / (1j * w + 1) ** 3


def two_modes(h_a: np.ndarray, h_b: np.ndarray, angle: float = math.pi / 4) -> np.ndarray:
    """H = V diag(h_a, h_b) V^T, V the rotation by ``angle``: shape (nw, 2, 2)."""
    c, s = math.cos(angle), math.sin(angle)
    v = np.array([[c, -s], [s, c]])
    return np.einsum("ij,nj,kj->nik", v, np.stack([h_a, h_b], axis=1), v)


@pytest.mark.parametrize("kd, kp, ki", [(2.0, 4.0, 1.0), (6.0, 30.0, 20.0), (1.0, 9.0, 6.5)],
                         ids=["slow-integrator", "stiff", "near-limit"])
def test_a_mass_under_pid_never_hunts_and_is_active_below_sqrt_ki_over_kd(kd, kp, ki):
    """J = 1.3 kg m^2, stable (Kd Kp > J Ki). Closed forms: H(j omega) is real only at omega = sqrt(Kp/J), where
    H = (Kp/J) / (Kd Kp/J - Ki) > 0 (the positive real axis: no relay balance, the known result that Coulomb
    friction alone makes no PID hunting); Re H = omega^2 (Kd omega^2 - Ki) / |den|^2 < 0 exactly below
    sqrt(Ki/Kd). The active band's upper edge within one grid step (0.23 %)."""
    mass = 1.3
    assert kd * kp > mass * ki
    result = friction_loop_test(W, mass_pid(W, mass, kd, kp, ki)[:, None, None], [3.6], channels=["m"])
    assert result.crossings == () and result.largest_amplitude == 0.0, result.crossings
    assert not result.passive
    edge = float(result.active_band.max())
    assert edge == pytest.approx(math.sqrt(ki / kd), rel=2.5e-3), f"active below {edge}, closed form {math.sqrt(ki / kd)}"
    assert np.all(np.diff(np.flatnonzero(result.hermitian_floor < 0)) == 1), "one active band from the lowest frequency"


def test_one_channel_crossing_against_the_closed_form():
    """h = K/(s + 1)^3 with F = 2.5 N m: crossing at sqrt(3) rad/s, |g| = F K / 8, A = 4 |g| / pi (1e-5: the grid
    interpolation), found once as the channel and once as the eigenlocus."""
    gain, level = 0.4, 2.5
    result = friction_loop_test(W, three_lags(W, gain)[:, None, None], [level])
    for crossing in (result.channel_crossings[0], result.eigenlocus_crossings[0]):
        assert crossing.frequency == pytest.approx(math.sqrt(3), rel=1e-5)
        assert crossing.gain == pytest.approx(level * gain / 8, rel=1e-5)
        assert crossing.amplitude == pytest.approx(4 * level * gain / (8 * math.pi), rel=1e-5)
    assert len(result.crossings) == 2
    assert result.active_band.min() == pytest.approx(1 / math.sqrt(3), rel=2.5e-3), "Re h < 0 above 1/sqrt(3)"


def test_the_common_mode_crosses_while_each_channel_alone_does_not():
    """Two equal drives (F = 3.6 N m) whose common mode is the three lags and whose differential mode is passive
    (1/(s + 2)): H = V diag(h_c, h_d) V^T with V the 45 degree rotation. The eigenlocus and the in-phase pair
    both cross at sqrt(3) rad/s with |g| = F K/8; the eigenvector has equal components in phase, so the relay
    balance is exact, and friction_limit_cycle started from the crossing's guess finds the same cycle (1e-5). The
    channels alone see (h_c + h_d)/2, whose crossing (if any) is checked against a direct bisection of its
    imaginary part on the negative side."""
    gain, level = 2.0, 3.6
    h_c, h_d = three_lags(W, gain), 1.0 / (1j * W + 2.0)
    h = two_modes(h_c, h_d)
    result = friction_loop_test(W, h, [level, level], channels=["right", "left"])
    eigen = [c for c in result.eigenlocus_crossings if c.gain > 1e-6]
    assert len(eigen) == 1, eigen
    assert eigen[0].frequency == pytest.approx(math.sqrt(3), rel=1e-5)
    assert eigen[0].gain == pytest.approx(level * gain / 8, rel=1e-5)
    np.testing.assert_allclose(np.abs(eigen[0].direction), [1.0, 1.0], rtol=1e-9, err_msg="both drives move equally")
    assert abs(np.angle(eigen[0].direction[1] / eigen[0].direction[0])) < 1e-9, "in phase"
    in_phase = [c for c in result.group_crossings if c.name == "right+left"]
    assert len(in_phase) == 1 and in_phase[0].gain == pytest.approx(level * gain / 8, rel=1e-5)
    assert not [c for c in result.group_crossings if c.name == "right-left"], "the differential mode is passive"
    # the relay balance, solved by least squares on v = -H f (a second algorithm)
    guess = eigen[0].balance_guess()
    assert guess["channels"] == (0, 1)
    cycle = friction_limit_cycle(lambda w: two_modes(three_lags(np.array([w]), gain), 1.0 / (1j * np.array([w]) + 2.0))[0],
                                 [level, level], frequency_guess=guess["frequency_guess"],
                                 amplitude_guess=guess["amplitude_guess"], phase_guess=guess["phase_guess"])
    assert cycle is not None
    assert cycle.frequency == pytest.approx(eigen[0].frequency, rel=1e-5)
    np.testing.assert_allclose(cycle.amplitudes, eigen[0].amplitudes, rtol=1e-5)
    # each drive alone: (h_c + h_d)/2
    alone = 0.5 * (h_c + h_d)
    k = np.flatnonzero((np.sign(alone.imag[:-1]) != np.sign(alone.imag[1:])) & (alone.real[:-1] < 0))
    assert len(result.channel_crossings) == 2 * k.size
    for crossing in result.channel_crossings:
        assert any(abs(crossing.frequency - W[i]) <= W[i + 1] - W[i] for i in k)


def test_passivity_is_the_hermitian_parts_floor():
    """H = V diag(h_a, h_b) V^T (V orthogonal, 30 degrees): He H = V diag(Re h_a, Re h_b) V^T, so its smallest
    eigenvalue is min(Re h_a, Re h_b) (1e-12). Two passive modes (1/(s + 1), s/(s^2 + s + 4)) are passive with no
    crossing in any channel, pair or eigenlocus; a mode with Re < 0 makes the loop active there."""
    h_a, h_b = 1.0 / (1j * W + 1.0), 1j * W / ((1j * W) ** 2 + 1j * W + 4.0)
    result = friction_loop_test(W, two_modes(h_a, h_b, math.pi / 6), [1.0, 2.0])
    np.testing.assert_allclose(result.hermitian_floor, np.minimum(h_a.real, h_b.real), atol=1e-12)
    assert result.passive and result.crossings == () and result.active_band.size == 0
    active = friction_loop_test(W, two_modes(three_lags(W, 1.0), h_b, math.pi / 6), [1.0, 2.0])
    np.testing.assert_allclose(active.hermitian_floor, np.minimum(three_lags(W, 1.0).real, h_b.real), atol=1e-12)
    assert not active.passive


def test_pair_directions_and_bad_input():
    pairs = pair_directions(["a", "b", "c"])
    assert sorted(pairs) == ["a+b", "a+c", "a-b", "a-c", "b+c", "b-c"]
    np.testing.assert_array_equal(pairs["a-c"], [1.0, 0.0, -1.0])
    h = np.zeros((W.size, 2, 2), complex)
    with pytest.raises(ParameterError, match="positive Coulomb torques"):
        friction_loop_test(W, h, [1.0, 0.0])
    with pytest.raises(ParameterError, match=r"shape \(4000, 3, 3\)"):
        friction_loop_test(W, h, [1.0, 1.0, 1.0])
    with pytest.raises(ParameterError, match="increasing positive frequencies"):
        friction_loop_test(W[::-1], h, [1.0, 1.0])
    with pytest.raises(ParameterError, match="group 'x'"):
        friction_loop_test(W, h, [1.0, 1.0], groups={"x": [1.0]})


def test_the_common_mode_cycle_against_a_simulation_of_the_two_relays():
    """The two drives of test_the_common_mode_crosses_while_each_channel_alone_does_not, as a state-space system
    (common mode K/(s + 1)^3, differential mode 1/(s + 2), mixed by the 45 degree rotation) with each channel's
    relay f_i = F sign(v_i) acting against it, stepped in time (RK4, 0.5 ms, the relays held over each step) from
    an unequal start: the settled cycle runs in phase at the eigenlocus' crossing. Tolerances 5 % on the
    frequency and 10 % on the amplitudes, as for the one-channel relay loop in tests/test_describing_function.py
    (the describing function keeps the fundamental only; the common mode's roll-off, 1/omega^3, keeps the third
    harmonic near 1 %)."""
    gain, level = 2.0, 3.6
    c = math.cos(math.pi / 4)
    v_mix = np.array([[c, -c], [c, c]])
    # states: the common mode's three lags, then the differential mode's one
    a = np.array([[-1.0, 0, 0, 0], [1.0, -1.0, 0, 0], [0, 1.0, -1.0, 0], [0, 0, 0, -2.0]])

    def velocities(x):
        return v_mix @ np.array([x[2], x[3]])

    def step(x, u):
        b = np.array([gain * u[0], 0.0, 0.0, u[1]])
        f = lambda s: a @ s + b  # noqa: E731
        k1 = f(x); k2 = f(x + h / 2 * k1); k3 = f(x + h / 2 * k2); k4 = f(x + h * k3)
        return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    h, steps = 5e-4, 100000
    x = np.array([0.0, 0.0, 0.3, -0.1])
    vs = np.empty((steps, 2))
    for k in range(steps):
        v = velocities(x)
        x = step(x, v_mix.T @ (-level * np.sign(v)))
        vs[k] = velocities(x)
    t = np.arange(1, steps + 1) * h
    late = t > 30.0
    y, tl = vs[late], t[late]
    ups = tl[1:][(y[:-1, 0] < 0) & (y[1:, 0] >= 0)]
    w = 2 * math.pi / float(np.mean(np.diff(ups)))
    window = (tl >= ups[0]) & (tl < ups[-1])
    fundamental = 2 * np.mean(y[window] * np.exp(-1j * w * tl[window])[:, None], axis=0)
    wgrid = np.logspace(-2, 2, 4000)
    result = friction_loop_test(wgrid, two_modes(three_lags(wgrid, gain), 1.0 / (1j * wgrid + 2.0)), [level, level])
    predicted = max(result.eigenlocus_crossings, key=lambda cr: cr.gain)
    assert w == pytest.approx(predicted.frequency, rel=0.05)
    np.testing.assert_allclose(np.abs(fundamental), predicted.amplitudes, rtol=0.10)
    assert abs(np.angle(fundamental[1] / fundamental[0])) < 0.05, "the two drives move in phase (the eigenvector)"
