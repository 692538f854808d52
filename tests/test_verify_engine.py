"""The sampled closed-loop engine: exactness on the linear plant, integrator order, and the
physics of each nonlinearity against closed forms.

Independent references: the exact ZOH discretisation (``scipy.linalg.expm`` of the augmented
[A B; 0 0]) for the linear loop; Coulomb/viscous balances and constant-acceleration motion
for friction; the colleague's ``StiffnessCurve.torque`` for the curve; free flight of the
motor inertia inside the backlash gap.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.linalg as sl
from scipy.optimize import brentq

import compliantctl
from compliantctl.errors import ScenarioError, SignalNameError
from compliantctl.synthesis import DiscreteController
from compliantctl.verify import (DisturbanceSignal, NonlinearOptions, ReferenceSignal, Scenario, SensorOptions,
                                 choose_substeps, simulate)
from compliantctl.verify.nonlinear_plant import friction_torque, nonlinear_plant

TS = 1e-3


def _zoh(a, b, ts):
    n, m = b.shape
    e = sl.expm(np.block([[a, b], [np.zeros((m, n + m))]]) * ts)
    return e[:n, :n], e[:n, n:]


def _static_state(model):
    """Map from load-angle references to the state with every spring relaxed (K q = 0)."""
    n = model.n_coordinates
    motors = list(model.drive_coordinates)
    loads = [i for i in range(n) if i not in motors]
    k = np.array(model.stiffness)
    # rest positions of the non-reference coordinates for unit load angles (least squares on K q = 0)
    free = [i for i in range(n) if i not in loads]
    sol = -np.linalg.lstsq(k[:, free], k[:, loads], rcond=None)[0]
    q = np.zeros((n, len(loads)))
    q[loads, range(len(loads))] = 1.0
    q[free] = sol
    return np.vstack([q, np.zeros((len(model.state_names) - n, len(loads)))]), [model.coordinates[i] for i in loads]


def state_feedback(model, *, delay_steps=0, q_load=1e4, r_weight=1e-2):
    """Hand-made discrete LQR with full-state measurement (independent of compliantctl.synthesis).

    delay_steps = 1: the design model carries u_prev as a state; the controller keeps it as
    its own state (xc = u_prev, xc+ = u).
    """
    a, b_all = model.abcd_states()
    nu = len(model.command_names)
    ad, bd = _zoh(a, b_all[:, :nu], TS)
    nx = a.shape[0]
    xr, loads = _static_state(model)
    q = np.zeros(nx)
    n = model.n_coordinates
    for i, c in enumerate(model.coordinates):
        if c in loads:
            q[i] = q_load
        q[n + i] = 1.0
    if delay_steps:
        ad = np.block([[ad, bd], [np.zeros((nu, nx + nu))]])
        bd = np.vstack([np.zeros((nx, nu)), np.eye(nu)])
        q = np.concatenate([q, np.zeros(nu)])
    r = np.eye(nu) * r_weight
    p = sl.solve_discrete_are(ad, bd, np.diag(q), r)
    k = np.linalg.solve(r + bd.T @ p @ bd, bd.T @ p @ ad)
    kx = k[:, :nx]
    d = np.hstack([-kx, kx @ xr])
    inputs = tuple(model.state_names) + tuple("ref_" + c for c in loads)
    if delay_steps:
        ku = k[:, nx:]
        return DiscreteController(Ts=TS, A=-ku, B=d, C=-ku, D=d, states=tuple(f"u_prev_{c}" for c in model.command_names),
                                  inputs=inputs, outputs=model.command_names, delay_steps=1, form="none")
    return DiscreteController(Ts=TS, A=np.zeros((0, 0)), B=np.zeros((0, len(inputs))), C=np.zeros((nu, 0)), D=d,
                              states=(), inputs=inputs, outputs=model.command_names, form="none")


def exact_loop(model, ctrl, scenario, n_samples):
    """The exact ZOH discrete closed loop (linear plant, ideal sensors), states at t_k."""
    a, b_all = model.abcd_states()
    nu = len(model.command_names)
    ad, bd = _zoh(a, b_all, TS)
    x = np.zeros(a.shape[0])
    for name, v in scenario.initial_offsets.items():
        x[model.state_names.index(name)] = v
    xc = np.zeros(len(ctrl.states))
    up = np.zeros(nu)
    t = np.arange(n_samples) * TS
    refs = np.array([scenario.reference(r, t) for r in ctrl.references]).reshape(len(ctrl.references), -1)
    dist = np.array([scenario.disturbance(d, t) for d in model.disturbance_names]).reshape(-1, n_samples)
    out = np.zeros((n_samples, a.shape[0]))
    for k in range(n_samples):
        out[k] = x
        v = np.concatenate([x, refs[:, k]])
        xc, u = ctrl.A @ xc + ctrl.B @ v, ctrl.C @ xc + ctrl.D @ v
        ua = up if ctrl.delay_steps else u
        up = u
        x = ad @ x + bd @ np.concatenate([ua, dist[:, k]])
    return out


@pytest.fixture(scope="module")
def knee():
    return compliantctl.load_plant("plants/ccub-knee.toml")


@pytest.fixture(scope="module")
def waist():
    return compliantctl.load_plant("plants/waist.toml")


def _linear(duration, refs, **kw):
    return Scenario(duration=duration, references=refs, nonlinearities=NonlinearOptions.none(),
                    sensors=SensorOptions.ideal(), **kw)


def _rel_error(tr, exact):
    scale = np.max(np.abs(exact), axis=0)
    scale[scale == 0] = 1.0
    return float(np.max(np.abs(tr.states[:, :exact.shape[1]] - exact) / scale))


# ---------------------------------------------------------------------- linear exactness and order
@pytest.mark.parametrize("plant_name,delay", [("ccub-knee", 0), ("ccub-knee", 1), ("waist", 1)],
                         ids=["knee", "knee-delay", "waist-delay"])
def test_linear_loop_equals_exact_zoh(plant_name, delay):
    """Every effect off: the exponential integrator is the exact ZOH discretisation at any step."""
    model = compliantctl.load_plant(f"plants/{plant_name}.toml")
    ctrl = state_feedback(model, delay_steps=delay)
    refs = {r: ReferenceSignal(kind="step", amplitude=0.05 * (i + 1), start=0.01) for i, r in enumerate(ctrl.references)}
    # a load step at a sample instant: the engine samples loads at every substep, the ZOH loop per
    # sample; a step that starts on a sample is the same signal for both
    dist = {model.disturbance_names[0]: DisturbanceSignal(kind="step", amplitude=0.5, start=0.1)}
    sc = _linear(0.3, refs, disturbances=dist)
    exact = exact_loop(model, ctrl, sc, int(round(0.3 / TS)) + 1)
    tr = simulate(model, ctrl, sc)
    assert tr.info["substeps"] == 1, f"{plant_name}: a linear plant needs no substeps, got {tr.info['substeps']}"
    for m in (1, 3):
        err = _rel_error(simulate(model, ctrl, sc, substeps=m), exact)
        # only round-off separates the two: 1e-10 is ~1e6 machine epsilons over 300 samples
        assert err <= 1e-10, f"{plant_name}, {m} substeps: deviates {err:.3g} (relative) from the exact ZOH loop"
    assert np.max(np.abs(exact)) > 0.01, "the scenario must move the plant for the comparison to mean anything"


def test_inductance_loop_equals_exact_zoh(knee):
    """voltage_inductance plant (current states, the fastest mode ~1900 rad/s): still exact."""
    model = knee.rebuilt(electrical="voltage_inductance")
    ctrl = state_feedback(model)
    sc = _linear(0.2, {"theta_L": ReferenceSignal(kind="step", amplitude=0.05, start=0.01)})
    exact = exact_loop(model, ctrl, sc, int(round(0.2 / TS)) + 1)
    err = _rel_error(simulate(model, ctrl, sc), exact)
    assert err <= 1e-10, f"inductance loop deviates {err:.3g} from the exact ZOH loop"


def test_nonlinear_error_shrinks_at_order_4_against_tight_reference(knee):
    """All effects on (current limit off: the reference cannot project), large motion.

    Reference: solve_ivp DOP853 rtol 1e-10 piecewise per sample on the same equations. The
    friction velocity is fixed so every step size integrates the same plant.
    """
    from compliantctl.verify.reference import reference_run
    ctrl = state_feedback(knee)
    opts = NonlinearOptions(current_limit=False, friction_velocity=0.02)
    sc = Scenario(duration=0.3, references={"theta_L": ReferenceSignal(kind="step", amplitude=0.2, start=0.01)},
                  disturbances={"tau_L": DisturbanceSignal(kind="pulse", amplitude=6.0, start=0.15, width=0.0205)},
                  nonlinearities=opts, sensors=SensorOptions.ideal())
    ref = reference_run(knee, ctrl, sc)
    scale = np.max(np.abs(ref.states), axis=0)
    tr1 = simulate(knee, ctrl, sc)
    m = tr1.info["substeps"]
    tr2 = simulate(knee, ctrl, sc, substeps=2 * m)
    e1 = float(np.max(np.abs(tr1.states - ref.states) / scale))
    e2 = float(np.max(np.abs(tr2.states - ref.states) / scale))
    assert np.max(np.abs(tr1["tau_gear_total"])) > 12.0, "the run must cross the curve's last break (12 N*m)"
    assert any(e.kind == "voltage_saturation" for e in tr1.events), "the run must saturate the voltage"
    assert e1 <= 1e-4, f"default step ({m} substeps): error {e1:.3g} vs the tight reference"
    assert e1 / e2 >= 10, f"error {e1:.3g} -> {e2:.3g} when h halves; expected ~16x (order 4)"
