"""The hybrid simulator's gearbox backlash and motor cogging (compliantctl.legs.actuator_effects).

- Backlash: inside the gap the gear transmits no torque, elastic or damped (the smoothed dead
  zone's bound ε²/(3h) on z and 1.12 ε²/h² on its slope for |δ| ≤ h/2); beyond it the catalog
  curve shifted by the half gap, T(δ − h) — on the Python path and in the compiled modes.
- Cogging: the motor-side ripple's period 2π/(p N) and amplitude N T_pp / 2 from the plant file's
  motor (p the scenario's periods per revolution); averaged over the step, sinc(k θm' h / 2)
  times that (2/π where k θm' h / 2 = π/2).
- A run with both effects, compiled against the Python path: the same RK4, so they agree to
  round-off, far inside the integrator's own error (the same run at half the step); the motor
  states do not jump at the touchdown.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pytest.importorskip("adam.casadi")

import compliantctl  # noqa: E402
from compliantctl.hybrid import HybridSettings, LiftOff, simulate_hybrid  # noqa: E402
from compliantctl.hybrid.compiled_modes import mode_functions  # noqa: E402
from compliantctl.legs.nonlinear import LegsDynamics  # noqa: E402
from compliantctl.verify.hybrid_drives import drive_effects  # noqa: E402
from compliantctl.verify.scenarios.scenario import NonlinearOptions  # noqa: E402

from conftest import REPO  # noqa: E402
from hybrid_scenes import single_support_drop  # noqa: E402

LEGS = REPO / "plants" / "ccub-legs.toml"
CORNERS = np.column_stack([HybridSettings().sole.vertices, np.zeros(4)])
STEP = 5e-4


@pytest.fixture(scope="module")
def legs():
    return compliantctl.load_plant(LEGS)


def _rest(params):
    op = params.operating_point()
    n = len(params.joint_names)
    return np.concatenate([op.joint_angles, op.motor_angles, np.zeros(2 * n)])


def test_backlash_gear_torque_is_zero_inside_the_gap_and_the_shifted_curve_beyond(legs):
    params = legs.params
    effects = drive_effects(legs, NonlinearOptions(cogging=False), STEP).actuator_effects
    gearbox = [a.drive.gearbox for a in params.actuators]
    n = len(params.joint_names)
    dyn = LegsDynamics(params, effects=effects)
    fast = mode_functions(params, False, CORNERS, effects=effects)
    x = _rest(params)
    th, r = x[:n], dyn.transmission
    for j, a in enumerate(params.actuators):
        h = 0.5 * gearbox[j].backlash  # the plant file's gearbox: half its backlash
        eps = NonlinearOptions().backlash_smoothing * h
        assert h > 0 and effects.half_gap[j] == pytest.approx(h, rel=1e-12)
        stiffest = max(a.curve.stiffnesses) if a.tangent_at_equilibrium else a.stiffness
        for delta, rate in ((-0.5 * h, 0.3), (0.0, -0.7), (0.5 * h, 0.5), (0.25 * h, 0.0)):
            thm = r @ th
            thm[j] += delta
            thmd = np.zeros(n)
            thmd[j] = rate
            bound = stiffest * eps ** 2 / (3 * h) + a.damping * 1.12 * eps ** 2 / h ** 2 * abs(rate) + 1e-12
            spring = dyn.spring_torques(th, thm, np.zeros(n), thmd)[j]
            assert abs(spring) <= bound, f"{a.joint}: {spring} N m inside the gap (delta {delta / h:+.2f} h)"
            xs = np.concatenate([th, thm, np.zeros(n), thmd])
            compiled = fast.sample(xs, np.zeros(n))[fast.layout["spring"]][j]
            assert abs(compiled - spring) <= 1e-12 * max(stiffest * h, 1.0), "compiled spring torque"
        for beyond in (3.0, 20.0):  # the curve behind the gap, its corner ε²/(4 d) away
            thm = r @ th
            thm[j] += beyond * h
            spring = dyn.spring_torques(th, thm, np.zeros(n), np.zeros(n))[j]
            d = (beyond - 1) * h
            curve = a.curve.torque(d) if a.tangent_at_equilibrium else a.stiffness * d
            assert abs(spring - curve) <= stiffest * eps ** 2 / (4 * d) * 1.01, f"{a.joint} at {beyond} h"


def test_the_deflection_behind_the_gap_inverts_the_simulators_spring_law(legs):
    """The motor references' inverse (ActuatorEffects.deflection) against the forward law the hybrid
    simulator integrates (LegsDynamics.spring_torques): a round trip to 1e-9 of the torque over the
    gear's range and through zero torque, strictly increasing (the smoothed corner makes it
    invertible), and beyond the corner the gap-free deflection shifted by the analytic half gap h
    (within the corner's ε²/(4 d)). Fails on the code before: there was no inverse (the walk's
    motor references were the gap-free deflection, h short under every load)."""
    params = legs.params
    effects = drive_effects(legs, NonlinearOptions(cogging=False), STEP).actuator_effects
    n = len(params.joint_names)
    dyn = LegsDynamics(params, effects=effects)
    th = _rest(params)[:n]
    r = dyn.transmission
    for j, a in enumerate(params.actuators):
        h, eps = effects.half_gap[j], effects.corner[j]
        stiffest = max(a.curve.stiffnesses) if a.tangent_at_equilibrium else a.stiffness
        peak = a.drive.gearbox.peak_torque
        torques = np.concatenate([np.linspace(-0.5 * peak, 0.5 * peak, 41), stiffest * eps * np.linspace(-3, 3, 61)])
        torques = np.unique(torques)
        delta = effects.deflection(j, a, torques)
        assert np.all(np.diff(delta) > 0), f"{a.joint}: the inverse is not increasing"
        for tau, d in zip(torques, delta):
            thm = r @ th
            thm[j] += d
            spring = dyn.spring_torques(th, thm, np.zeros(n), np.zeros(n))[j]
            assert spring == pytest.approx(tau, rel=1e-9, abs=1e-9 * peak), f"{a.joint} at {tau} N m"
        free = a.deflection_at(torques)
        beyond = np.abs(free) >= 2 * h
        shift = delta[beyond] - free[beyond] - np.sign(torques[beyond]) * h
        assert np.all(np.abs(shift) <= eps ** 2 / (4 * np.abs(free[beyond])) * 1.01), a.joint
        assert effects.deflection(j, a, 0.0) == 0.0
        # inside the gap the inverse is steep: dδ/dτ at zero torque 1 / (k z'(0)), z'(0) = 1 − h/√(h² + ε²)
        tiny = 1e-6 * stiffest * eps
        slope = (effects.deflection(j, a, tiny) - effects.deflection(j, a, -tiny)) / (2 * tiny)
        k0 = a.stiffness_at(0.0)
        assert slope == pytest.approx(1 / (k0 * (1 - h / math.hypot(h, eps))), rel=1e-4), a.joint


def _motor_accelerations(dyn, params, x):
    n = len(params.joint_names)
    return dyn.accelerations(x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:], np.zeros(n))[1]


def test_cogging_ripple_period_and_amplitude_are_the_plant_files(legs):
    params = legs.params
    options = NonlinearOptions(backlash=False)
    effects = drive_effects(legs, options, STEP).actuator_effects
    n = len(params.joint_names)
    plain, cogged = LegsDynamics(params), LegsDynamics(params, effects=effects)
    fast = mode_functions(params, False, CORNERS, effects=effects)
    fast_plain = mode_functions(params, False, CORNERS)
    inertia = np.array([a.drive.rotor_inertia for a in params.actuators])
    x0 = _rest(params)
    for j in (0, 3):  # a hip (the hip motor) and an ankle pitch (the ankle motor)
        drive = params.actuators[j].drive
        amplitude = 0.5 * abs(drive.ratio) * drive.motor.cogging_torque_pp  # joint side [N m]
        period = 2 * math.pi / (options.cogging_periods_per_revolution * abs(drive.ratio))  # joint side [rad]
        s = np.linspace(0.0, 5 * period, 2001)
        ripple = []
        for ds in s:
            x = x0.copy()
            x[n + j] += ds
            ripple.append(inertia[j] * (_motor_accelerations(plain, params, x)[j]
                                        - _motor_accelerations(cogged, params, x)[j]))
        ripple = np.array(ripple)
        assert np.max(np.abs(ripple)) == pytest.approx(amplitude, rel=1e-3), "amplitude N T_pp / 2"
        crossings = s[:-1][np.sign(ripple[:-1]) != np.sign(ripple[1:])]
        spacing = np.diff(crossings)
        assert len(crossings) >= 9 and np.allclose(spacing, period / 2, rtol=0, atol=2 * (s[1] - s[0])), \
            "zero crossings every half period"
        # averaged over the step at speed: sinc(k w h / 2), here 2/π; compiled as in Python
        k = options.cogging_periods_per_revolution * abs(drive.ratio)
        x = x0.copy()
        x[n + j] += s[np.argmax(np.abs(ripple))]  # the ripple's crest
        x[3 * n + j] = math.pi / (k * STEP)
        torque = inertia[j] * (_motor_accelerations(plain, params, x)[j] - _motor_accelerations(cogged, params, x)[j])
        assert abs(torque) == pytest.approx(2 / math.pi * np.max(np.abs(ripple)), rel=1e-6), "the step's mean"
        compiled = inertia[j] * (fast_plain.rate(x, np.zeros(n))[3 * n + j] - fast.rate(x, np.zeros(n))[3 * n + j])
        assert compiled == pytest.approx(torque, rel=1e-9, abs=1e-12)


def _drop(step, dynamics, effects):
    params, x0, command = single_support_drop()
    return simulate_hybrid(params, x0, lambda t, x: command, start_time=0.0, end_time=0.02, initial_double=False,
                           lift_offs=(LiftOff(0.018, "right"),),
                           settings=HybridSettings(step=step, arm_height=1e-3, load_window=0.005,
                                                   dynamics=dynamics), actuator_effects=effects)


@pytest.fixture(scope="module")
def effects(legs):
    return drive_effects(legs, NonlinearOptions(), STEP).actuator_effects


def _grid_states(run, grid):
    """[θ, θm, θ', θm'] at the times k ``grid`` of the run (the last sample at each: after an event)."""
    state = np.hstack([run.theta, run.theta_m, run.theta_dot, run.theta_m_dot])
    k = np.round(run.time / grid)
    on_grid = np.abs(run.time - k * grid) < 1e-9 * grid
    last = {int(kk): i for i, kk in enumerate(k) if on_grid[i]}
    return {kk: state[i] for kk, i in last.items()}


def _largest_difference(a, b):
    shared = sorted(set(a) & set(b))
    assert len(shared) > 40
    return np.max(np.abs(np.array([a[k] for k in shared]) - np.array([b[k] for k in shared])), axis=0)


def test_compiled_run_with_backlash_and_cogging_is_the_python_run(effects):
    grid = 4e-4
    compiled, python = _drop(grid, "compiled", effects), _drop(grid, "python", effects)
    plain, fine = _drop(grid, "compiled", None), _drop(grid / 2, "compiled", effects)
    assert len(compiled.touchdowns) == len(python.touchdowns) == 1
    assert compiled.touchdowns[0].time == pytest.approx(python.touchdowns[0].time, abs=1e-12)
    n = compiled.theta.shape[1]
    states = {name: _grid_states(run, grid) for name, run in
              (("compiled", compiled), ("python", python), ("plain", plain), ("fine", fine))}
    agreement = _largest_difference(states["compiled"], states["python"])
    integrator = _largest_difference(states["compiled"], states["fine"])  # the integrator's own error
    effect = _largest_difference(states["compiled"], states["plain"])
    motors = slice(n, 2 * n)
    assert effect[motors].max() > 1e-5, "the effects change the motor angles (else the test proves nothing)"
    assert np.all(agreement <= 1e-3 * integrator + 1e-11), "compiled and Python paths differ beyond round-off"
    td = compiled.touchdowns[0]
    assert np.array_equal(td.state_before[n:2 * n], td.state_after[n:2 * n]), "motor angles jumped"
    assert np.array_equal(td.state_before[3 * n:], td.state_after[3 * n:]), "motor rates jumped"
