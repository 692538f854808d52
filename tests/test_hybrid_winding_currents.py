"""The winding currents as states of the hybrid simulator (hybrid.drive_law, hybrid.exponential_rk4).

With the engine's ``inductance`` switch each voltage drive's current is a state,
L i' = clip(V, ±V_sup) − R_m i − N K_b θm', T_m = N K_t clip(i, ±i_pk) − F_c tanh(θm'/v_s); cCub's
windings have L/R = 0.47 ms and 0.39 ms against the 0.5 ms step (z = h R/L = 1.05–1.28).

- The step on a two-state drive (one motor rate, one current) against the matrix exponential:
  exact for the current's decay under a held voltage, fourth order with the back-EMF coupling,
  and the quasi-static current (V − N K_b w)/R as L → 0 — where classical RK4 on the current is
  8 % off per step (z = 1.28) and unstable beyond z = 2.79.
- A drop through a touchdown and an exchange of support: the compiled held chunks give the
  Python path's run to round-off; the impact keeps the currents, the exchange moves them with
  their motors (by joint: the run is continuous through it).
- As L → 0 the run tends to the quasi-static run at the same step, its difference falling in
  proportion to L (no floor).
- Against an independent reference: LSODA at rtol 1e-10 on the same single-support equations
  written here from the catalog numbers (LegsDynamics for the mechanics), to the touchdown.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm

pin = pytest.importorskip("pinocchio")
pytest.importorskip("adam.casadi")

import compliantctl  # noqa: E402
from compliantctl.hybrid import HybridSettings, LiftOff, simulate_hybrid  # noqa: E402
from compliantctl.hybrid.exponential_rk4 import exponential_rk4  # noqa: E402
from compliantctl.legs.hybrid_events import touchdown_guard  # noqa: E402
from compliantctl.legs.nonlinear import LegsDynamics  # noqa: E402
from compliantctl.verify.hybrid_drives import drive_effects  # noqa: E402
from compliantctl.verify.scenarios.scenario import NonlinearOptions  # noqa: E402

from conftest import REPO  # noqa: E402
from hybrid_scenes import single_support_drop  # noqa: E402

LEGS = REPO / "plants" / "ccub-legs.toml"
STEP = 5e-4
CORNERS = np.column_stack([HybridSettings().sole.vertices, np.zeros(4)])


# ---------------------------------------------------------------------- the step on one drive
def _drive(inductance):
    """A motor rate w and its current i: J w' = K_t i − B w, L i' = V − R i − K_b w (cCub's hip motor
    reflected to the joint: J_m 0.1387 kg m², N K_t = N K_b = 6.57, R 1.75 Ω), V = 12 V held.
    Returns A, c (x' = A x + c, x = [w, i]) and the pieces for exponential_rk4."""
    jm, kt, kb, r, b, volts = 0.1387, 6.57, 6.57, 1.75, 0.05, 12.0
    a = np.array([[-b / jm, kt / jm], [-kb / inductance, -r / inductance]])
    c = np.array([0.0, volts / inductance])
    decay = np.array([r / inductance])

    def rate(x):
        return a @ x + c

    def forcing(y):
        return np.array([(volts - kb * y[0]) / inductance])
    return a, c, decay, rate, forcing


def _exact(a, c, x0, h):
    block = np.zeros((3, 3))
    block[:2, :2], block[:2, 2] = a, c
    return (expm(block * h) @ np.append(x0, 1.0))[:2]


def _classical_rk4(rate, x0, h):
    k1 = rate(x0)
    k2 = rate(x0 + h / 2 * k1)
    k3 = rate(x0 + h / 2 * k2)
    k4 = rate(x0 + h * k3)
    return x0 + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def test_the_exponential_step_is_exact_on_the_winding_and_fourth_order_with_the_back_emf():
    """cCub's hip winding (0.83 mH, z = 1.05 at 0.5 ms): with the motor held still the current's step
    is the exponential to round-off (classical RK4 misses it: its decay factor 0.358 against
    e^{−z} = 0.349); with the back-EMF coupling one step's error is below a tenth of classical RK4's
    (measured 3.4e-5 against 1.8e-2) and falls 12 to 28 times per halving (local order 4 to 5:
    measured 20, 12.7, 22.8); as L → 0 (z = 1e4) the current is the quasi-static (V − N K_b w)/R at
    the step's end while classical RK4 diverges."""
    x0 = np.array([3.0, -2.0])
    a, c, decay, rate, forcing = _drive(0.83e-3)
    held = a.copy()
    held[0, :] = 0.0   # the motor held still: w' = 0

    def held_rate(x):
        return held @ x + c
    exact = _exact(held, c, x0, STEP)
    step = exponential_rk4(x0, held_rate(x0), STEP, held_rate, held_rate, decay, 1, forcing, forcing)
    assert abs(step[1] - exact[1]) < 1e-12 * abs(exact[1]), "the held winding's current is the exponential"
    rk4 = _classical_rk4(held_rate, x0, STEP)
    assert abs(rk4[1] - exact[1]) > 1e-3 * abs(exact[1] - x0[1]), "classical RK4 misses it (the test can fail)"
    errors = []
    for h in (STEP, STEP / 2, STEP / 4, STEP / 8):
        step = exponential_rk4(x0, rate(x0), h, rate, rate, decay, 1, forcing, forcing)
        errors.append(np.abs(step - _exact(a, c, x0, h)).max())
    assert errors[0] < 0.1 * np.abs(_classical_rk4(rate, x0, STEP) - _exact(a, c, x0, STEP)).max(), errors
    assert all(10 < errors[i] / errors[i + 1] < 40 for i in range(3)), f"local order 4 to 5: {errors}"
    a, c, decay, rate, forcing = _drive(0.83e-3 * 1e-4)
    step = exponential_rk4(x0, rate(x0), STEP, rate, rate, decay, 1, forcing, forcing)
    quasi_static = (12.0 - 6.57 * step[0]) / 1.75
    lag = 0.83e-7 / 1.75 * abs(6.57 / 1.75 * rate(step)[0])   # (L/R) |dq/dt|: the winding's own lag [A]
    assert abs(step[1] - quasi_static) < 2 * lag, "L → 0: the quasi-static current, up to the lag L/R"
    assert not np.all(np.abs(_classical_rk4(rate, x0, STEP)) < 1e6), "classical RK4 is unstable there"


# ---------------------------------------------------------------------- the drop through a touchdown
class HeldCommand:
    """A sampled controller holding the drives' holding voltages (1 ms samples)."""

    sample_time = 1e-3

    def __init__(self, command):
        self.command = np.asarray(command, dtype=float)

    def update(self, time, state):
        assert state.shape == (4 * len(self.command),), "the controller sees [θ, θm, θ', θm']"
        return self.command


@pytest.fixture(scope="module")
def drop():
    return single_support_drop()


@pytest.fixture(scope="module")
def effects():
    """Every drive effect but the cogging (its torque is averaged over the step: the runs at other
    steps would see another torque)."""
    return drive_effects(compliantctl.load_plant(LEGS), NonlinearOptions(cogging=False), STEP)


def _drop(drop, effects, *, step=STEP, dynamics="compiled"):
    params, x0, command = drop
    return simulate_hybrid(params, x0, HeldCommand(command), start_time=0.0, end_time=0.02, initial_double=False,
                           lift_offs=(LiftOff(0.018, "right"),),
                           settings=HybridSettings(step=step, arm_height=1e-3, load_window=0.005, early_lift_off=0.0,
                                                   dynamics=dynamics), drive_effects=effects)


def _grid_states(run, grid=STEP):
    """[θ, θm, θ', θm', i] at the times k·grid of the run (the last sample at each: after an event)."""
    state = np.hstack([run.theta, run.theta_m, run.theta_dot, run.theta_m_dot]
                      + ([run.currents] if run.currents is not None else []))
    k = np.round(run.time / grid)
    on_grid = np.abs(run.time - k * grid) < 1e-9 * grid
    return {int(kk): state[i] for i, kk in enumerate(k) if on_grid[i]}


def _largest_difference(a, b):
    shared = sorted(set(a) & set(b))
    assert len(shared) > 30
    return np.max(np.abs(np.array([a[k] for k in shared]) - np.array([b[k] for k in shared])), axis=0)


def test_effects_list_the_winding_inductance_and_the_switch_removes_it(effects):
    assert effects.windings and np.all(effects.inductance > 0)
    assert any("winding inductance" in e for e in effects.included), effects.included
    assert not any("inductance" in e for e in effects.left_out), effects.left_out
    off = drive_effects(compliantctl.load_plant(LEGS), NonlinearOptions(inductance=False), STEP)
    assert not off.windings and any("winding inductance (switched off" in e for e in off.left_out)
    np.testing.assert_allclose(effects.inductance[[0, 3]], [0.83e-3, 0.54e-3], rtol=1e-12,
                               err_msg="the catalog windings (hip/knee, ankle)")


def test_compiled_chunks_are_the_python_path_and_the_currents_pass_the_impact_and_the_exchange(drop, effects):
    """The compiled held chunks (the currents' step in C) against the Python path through the touchdown
    and the exchange: the same equations, so a thousand times closer than the step's own error (the
    run at half the step); the impact map leaves motor states and currents; the exchange moves each
    current with its motor, so by joint (the run's order) nothing jumps there."""
    compiled, python = _drop(drop, effects), _drop(drop, effects, dynamics="python")
    halved = _drop(drop, effects, step=STEP / 2)
    n = compiled.theta.shape[1]
    assert compiled.currents is not None and compiled.currents.shape == (len(compiled.time), n)
    assert len(compiled.touchdowns) == len(python.touchdowns) == 1 and len(compiled.exchanges) == 1
    assert compiled.touchdowns[0].time == pytest.approx(python.touchdowns[0].time, abs=1e-12)
    states = {name: _grid_states(run) for name, run in (("compiled", compiled), ("python", python),
                                                         ("halved", halved))}
    agreement = _largest_difference(states["compiled"], states["python"])
    integrator = _largest_difference(states["compiled"], states["halved"])
    assert integrator[4 * n:].max() > 1e-6, "the step halving shows the step's error in the currents"
    assert np.all(agreement <= 1e-3 * integrator + 1e-11), "compiled and Python paths differ beyond round-off"
    td = compiled.touchdowns[0]
    assert td.state_before.shape == (5 * n,)
    assert np.array_equal(td.state_before[n:2 * n], td.state_after[n:2 * n]), "motor angles jumped"
    assert np.array_equal(td.state_before[3 * n:], td.state_after[3 * n:]), "motor rates or currents jumped"
    assert np.abs(td.state_before[4 * n:]).max() > 0.1, "currents flow at the impact [A]"
    ex = compiled.exchanges[0]
    perm = np.kron(np.eye(5), exchange_matrix(ex))
    assert np.array_equal(ex.state_after, perm @ ex.state_before), "the exchange permutes every block"
    at = np.flatnonzero(compiled.time == ex.time)
    assert len(at) >= 2, "the exchange instant is recorded before and after"
    assert np.array_equal(compiled.currents[at[0]], compiled.currents[at[-1]]), "currents jump at the exchange"
    assert np.array_equal(compiled.theta_m[at[0]], compiled.theta_m[at[-1]])
    assert not np.array_equal(ex.state_before[4 * n:], ex.state_after[4 * n:]), "the slots did change"


def exchange_matrix(ex):
    names_before, names_after = tuple(ex.params_before.joint_names), tuple(ex.params_after.joint_names)
    perm = np.zeros((len(names_before), len(names_before)))
    perm[np.arange(len(names_after)), [names_before.index(j) for j in names_after]] = 1.0
    return perm


def test_the_run_tends_to_the_quasi_static_run_in_proportion_to_the_inductance(drop, effects):
    """L scaled by 0.1, 0.01, 0.001: the run's difference from the quasi-static run (inductance off,
    the same 0.5 ms step) falls tenfold each time — the current's lag L/R times its rate — with no
    floor: the quasi-static model is the limit at the walk's step (measured: the touchdown 3.0e-6,
    2.93e-7, 2.93e-8 s later; a stage-lagged exponential step, Cox and Matthews' stages, stops at
    4.2e-6 s)."""
    n = len(drop[0].joint_names)
    quasi_static = _drop(drop, replace(effects, inductance=np.zeros(n)))
    assert quasi_static.currents is None
    reference = _grid_states(quasi_static)
    touchdown, angles = [], []
    for scale in (0.1, 0.01, 0.001):
        run = _drop(drop, replace(effects, inductance=effects.inductance * scale))
        touchdown.append(abs(run.touchdowns[0].time - quasi_static.touchdowns[0].time))
        angles.append(_largest_difference({k: v[:4 * n] for k, v in _grid_states(run).items()}, reference)[:n].max())
        own = effects.currents(run.commands, run.theta_m_dot)[0]
        lag = np.abs(run.currents - own).max()
        assert lag < 2.0 * scale, f"L x {scale}: the current within {lag:.3g} A of the quasi-static current"
    for series in (touchdown, angles):
        assert all(7 < series[i] / series[i + 1] < 13 for i in range(2)), f"∝ L: {touchdown}, {angles}"


def _reference_to_touchdown(drop, effects):
    """LSODA (rtol 1e-10) on the single-support equations with the windings written here: LegsDynamics
    for the mechanics (its voltage drive: T_m = g V − b_e θm', so V_eq = (T_m + b_e θm')/g) and
    L i' = clip(V) − R i − N K_b θm', T_m = N K_t clip(i) − F_c tanh(θm'/v_s), to the touchdown."""
    params, x0, command = drop
    n = len(params.joint_names)
    dyn = LegsDynamics(params, effects=effects.actuator_effects)
    gain = np.array([a.drive.voltage_gain for a in params.actuators])
    back_emf = np.array([a.drive.back_emf_damping for a in params.actuators])
    volts = np.clip(command, -effects.supply_voltage, effects.supply_voltage)

    def rate(_, x):
        w, i = x[3 * n:4 * n], x[4 * n:]
        torque = effects.torque_constant * np.clip(i, -effects.peak_current, effects.peak_current) \
            - effects.coulomb_torque * np.tanh(w / effects.friction_velocity)
        thdd, thmdd = dyn.accelerations(x[:n], x[n:2 * n], x[2 * n:3 * n], w, (torque + back_emf * w) / gain)
        di = (volts - effects.resistance * i - effects.back_emf_constant * w) / effects.inductance
        return np.concatenate([x[2 * n:4 * n], thdd, thmdd, di])
    guard = touchdown_guard(params, CORNERS)

    def event(_, x):
        return guard(x)
    event.terminal, event.direction = True, -1
    current0 = np.clip((volts - effects.back_emf_constant * x0[3 * n:]) / effects.resistance, -effects.peak_current,
                       effects.peak_current)
    sol = solve_ivp(rate, (0.0, 0.02), np.concatenate([x0, current0]), method="LSODA", rtol=1e-10, atol=1e-12,
                    events=event, dense_output=True)
    assert sol.status == 1, "the reference reaches the touchdown"
    return sol


def test_the_winding_run_against_an_independent_reference_and_a_fine_step_through_the_touchdown(drop, effects):
    """To the touchdown, against LSODA (rtol 1e-10, atol 1e-12): the run at 0.01 ms lands within 1e-11 s
    (measured 4e-13 s) with every state within 1e-5 of its excursion (measured 3e-7) — the simulator
    converges to the reference; the run at the walk's 0.5 ms lands within 2e-7 s (measured 5.3e-8 s;
    the quasi-static run lands 2.8e-5 s away: the inductance is over a hundred times the tolerance),
    every state within 1 % of its excursion over the drop (measured 0.36 %, the swing ankle roll's
    rate; the angles 0.06 %), the currents within 2e-3 A (measured 3.1e-4 A; the quasi-static current
    is over 0.3 A off). Through the touchdown to the exchange, the 0.5 ms run against the 0.01 ms
    one: the angles within 0.5 % of the largest angle excursion (measured 0.06 %), the rates 2 %
    (measured 0.37 %), the currents within 0.05 A of their 10 A excursion (measured 0.0126 A)."""
    sol = _reference_to_touchdown(drop, effects)
    n = len(drop[0].joint_names)
    landed = sol.t_events[0][0]
    quasi_static = _drop(drop, replace(effects, inductance=np.zeros(n)))
    assert abs(quasi_static.touchdowns[0].time - landed) > 1e-5, "the inductance shows (the test can fail)"
    runs = {step: _drop(drop, effects, step=step) for step in (STEP, 1e-5)}
    for step, touchdown, relative, amperes in ((1e-5, 1e-11, 1e-5, 1e-6), (STEP, 2e-7, 1e-2, 2e-3)):
        run = runs[step]
        assert run.touchdowns[0].time == pytest.approx(landed, abs=touchdown), f"the touchdown instant at {step} s"
        grid = _grid_states(run)
        before = [k for k in grid if k * STEP < landed - 1e-9]
        reference = np.array([sol.sol(k * STEP) for k in before])
        error = np.abs(np.array([grid[k] for k in before]) - reference)
        excursion = np.ptp(reference, axis=0)
        assert np.all(error[:, :4 * n] <= relative * excursion[:4 * n]), f"mechanical states at {step} s"
        assert error[:, 4 * n:].max() < amperes, f"currents at {step} s: {error[:, 4 * n:].max():.3g} A"
    own = effects.currents(np.array([drop[2]] * len(before)), reference[:, 3 * n:4 * n])[0]
    assert np.abs(own - reference[:, 4 * n:]).max() > 0.3, "the quasi-static current is farther off [A]"
    exchange = runs[1e-5].exchanges[0].time
    coarse, fine = ({k: v for k, v in _grid_states(runs[step]).items() if k * STEP < exchange - 1e-9}
                    for step in (STEP, 1e-5))
    difference = _largest_difference(coarse, fine)
    excursion = np.ptp(np.array(list(fine.values())), axis=0)
    for block, share in ((slice(0, 2 * n), 5e-3), (slice(2 * n, 4 * n), 2e-2)):
        assert difference[block].max() <= share * excursion[block].max(), f"states {block} after the touchdown"
    assert difference[4 * n:].max() < 0.05 and excursion[4 * n:].max() > 5, "currents through the touchdown [A]"
