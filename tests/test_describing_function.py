"""Describing functions of Coulomb friction and the backlash dead zone, and the harmonic balance of friction loops.

Independent sources: the closed forms against the fundamental's Fourier integral taken by quadrature of
the nonlinearity itself; the predicted limit cycle of a relay loop against Åström & Hägglund's relay
experiment on G(s) = K/(s(s+1)(s+2)) in closed form (ω = √2 rad/s, where arg G = −π, |G| = K/6) and
against a direct time-stepping simulation of the same relay loop.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from compliantctl.analysis.describing_function import (dead_zone_describing_function, friction_limit_cycle,
                                                       relay_describing_function)
from compliantctl.errors import ParameterError


def fundamental_gain(nonlinearity, amplitude: float, points: int = 200001) -> float:
    """b1 / A of y = f(A sin phi) by the trapezoidal rule over one period (the definition of the describing function)."""
    phi = np.linspace(0.0, 2 * np.pi, points)
    y = nonlinearity(amplitude * np.sin(phi))
    return float(np.trapezoid(y * np.sin(phi), phi) / np.pi / amplitude)


@pytest.mark.parametrize("amplitude", [1.05, 1.5, 2.0, 5.0, 40.0])
def test_dead_zone_closed_form_against_the_fourier_integral(amplitude):
    """Half width 1: the closed form (Gelb & Vander Velde) against quadrature of z = x - sign(x) h outside the gap, 1e-6."""
    h = 1.0
    numeric = fundamental_gain(lambda x: np.where(np.abs(x) > h, x - np.sign(x) * h, 0.0), amplitude)
    assert dead_zone_describing_function(amplitude, h) == pytest.approx(numeric, abs=1e-6)


def test_dead_zone_limits():
    """Inside the gap the spring sees nothing; far outside it sees all of its stiffness (N -> 1 - 4h/(pi A))."""
    assert dead_zone_describing_function(0.5, 1.0) == 0.0
    assert dead_zone_describing_function(1.0, 1.0) == pytest.approx(0.0, abs=1e-12)
    big = 1e4
    assert dead_zone_describing_function(big, 1.0) == pytest.approx(1 - 4 / (math.pi * big), rel=1e-9)


@pytest.mark.parametrize("amplitude", [0.01, 0.3, 7.0])
def test_relay_closed_form_against_the_fourier_integral(amplitude):
    """Coulomb friction F_c sign(v): 4 F_c/(pi A) against quadrature, 1e-5 relative (the jump limits the trapezoid)."""
    numeric = fundamental_gain(lambda v: 3.6 * np.sign(v), amplitude)
    assert relay_describing_function(amplitude, 3.6) == pytest.approx(numeric, rel=1e-5)


def test_bad_amplitudes_are_refused():
    with pytest.raises(ParameterError, match="amplitude > 0"):
        relay_describing_function(0.0, 1.0)
    with pytest.raises(ParameterError, match="half_width >= 0"):
        dead_zone_describing_function(1.0, -1.0)
    with pytest.raises(ParameterError, match="positive Coulomb torques"):
        friction_limit_cycle(lambda w: np.zeros((1, 1)), [0.0], frequency_guess=1.0)


def _relay_plant(w: float, gain: float) -> complex:
    s = 1j * w
    return gain / (s * (s + 1) * (s + 2))


def test_one_relay_channel_against_the_closed_form():
    """u = -D sign(y), y = G u: harmonic balance at arg G = -pi, omega = sqrt(2), A = 4 D |G| / pi = 4 D K / (6 pi).

    Written as the friction balance v = -H f with f = D sign(v), H = G: the solver must find exactly the
    closed form (1e-8)."""
    gain, level = 3.0, 2.0
    cycle = friction_limit_cycle(lambda w: np.array([[_relay_plant(w, gain)]]), [level], frequency_guess=1.0)
    assert cycle is not None
    assert cycle.frequency == pytest.approx(math.sqrt(2), rel=1e-8)
    assert cycle.amplitudes[0] == pytest.approx(4 * level * gain / (6 * math.pi), rel=1e-8)


def test_one_relay_channel_against_a_simulation():
    """The same relay loop stepped in time (RK4, 0.5 ms, the relay held over each step) from rest with y(0) = 0.1:
    the settled oscillation's period and the amplitude of y's fundamental against the prediction.

    Tolerances 5 % on the frequency, 10 % on the amplitude: the describing function keeps the fundamental only;
    G rolls off as 1/omega^3, so the relay's third harmonic reaches y at 1/27 of |G(j omega)| / 3 (about 1 %),
    and the settled relay loop of this plant is known to run within a few per cent of the prediction."""
    gain, level = 3.0, 2.0
    a = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 1.0], [0.0, -2.0, -3.0]])  # y''' + 3 y'' + 2 y' = K u
    b = np.array([0.0, 0.0, gain])
    h, steps = 5e-4, 120000
    x = np.array([0.1, 0.0, 0.0])
    ys = np.empty(steps)
    for k in range(steps):
        u = -level * np.sign(x[0])
        f = lambda s: a @ s + b * u  # noqa: E731
        k1 = f(x); k2 = f(x + h / 2 * k1); k3 = f(x + h / 2 * k2); k4 = f(x + h * k3)
        x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        ys[k] = x[0]
    t = np.arange(1, steps + 1) * h
    late = t > 30.0
    y, tl = ys[late], t[late]
    ups = tl[1:][(y[:-1] < 0) & (y[1:] >= 0)]
    period = float(np.mean(np.diff(ups)))
    window = (tl >= ups[0]) & (tl < ups[-1])
    w = 2 * math.pi / period
    fundamental = 2 * abs(np.mean(y[window] * np.exp(-1j * w * tl[window])))
    cycle = friction_limit_cycle(lambda om: np.array([[_relay_plant(om, gain)]]), [level], frequency_guess=1.0)
    assert w == pytest.approx(cycle.frequency, rel=0.05)
    assert fundamental == pytest.approx(cycle.amplitudes[0], rel=0.10)


def test_two_coupled_channels_reduce_to_the_common_mode():
    """Two identical channels coupled symmetrically, H = [[g, c], [c, g]]: the in-phase cycle is the one-channel
    balance of g + c (equal amplitudes, zero relative phase), found from an unequal start."""
    gain, level = 3.0, 2.0

    def pair(w):
        g = _relay_plant(w, gain)
        return np.array([[0.6 * g, 0.4 * g], [0.4 * g, 0.6 * g]])

    cycle = friction_limit_cycle(pair, [level, level], frequency_guess=1.2, amplitude_guess=[0.5, 0.3],
                                 phase_guess=[0.0, 0.2])
    assert cycle is not None
    assert cycle.frequency == pytest.approx(math.sqrt(2), rel=1e-7)
    assert cycle.amplitudes == pytest.approx([4 * level * gain / (6 * math.pi)] * 2, rel=1e-7)
    assert abs(cycle.phases[1]) < 1e-7
