"""Legs: the single-support model is unstable and the shipped designs stabilise the linear model.

The closed loop is rebuilt here from the continuous model (scipy's ZOH discretisation, the
one-sample command delay as explicit states) and the gain set's controller matrices, independently
of the designer's own closed-loop routine.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.signal

pytest.importorskip("pinocchio")

import compliantctl  # noqa: E402
from compliantctl.legs.modes import dominant_coordinates, format_modes, unstable_modes  # noqa: E402

from conftest import REPO  # noqa: E402


@pytest.fixture(scope="module")
def single():
    return compliantctl.load_plant(REPO / "plants" / "ccub-legs.toml")


def test_single_support_is_unstable_with_listed_modes(single):
    modes = unstable_modes(single)
    assert modes, "the single-support legs with free motors must be unstable (the deliverable's demo model)"
    eig = np.linalg.eigvals(single.ss().A)
    assert len(modes) == int(np.sum((eig.real > 0) & (eig.imag >= 0))), "every unstable eigenvalue (pair) is listed"
    top = dominant_coordinates(modes[0])
    assert top and top[0].startswith("theta"), f"shape names coordinates: {top}"
    assert "theta_" in format_modes(modes), "the report shows the shapes"
    # falling modes are real (divergence, not flutter) and involve the stance leg
    assert all(abs(m.eigenvalue.imag) < 1e-9 for m in modes), [m.eigenvalue for m in modes]
    assert any(c.startswith("theta_r_") for m in modes for c in dominant_coordinates(m)), "the stance leg falls"


def _closed_loop_radius(model, controller, ts, delay):
    """Spectral radius of plant (ZOH, delay states) + controller, built from the raw matrices."""
    sys = model.ss(outputs=list(controller.inputs[: len(controller.inputs) - _n_refs(controller)]))
    cmd = [list(sys.input_labels).index(c) for c in controller.outputs]
    ad, bd, cd, dd, _ = scipy.signal.cont2discrete((sys.A, sys.B[:, cmd], sys.C, sys.D[:, cmd]), ts, method="zoh")
    n, m = ad.shape[0], len(cmd)
    if delay:  # x+ = A x + B u_prev, u_prev+ = u
        ad = np.block([[ad, bd], [np.zeros((m, n)), np.zeros((m, m))]])
        bd = np.vstack([np.zeros((n, m)), np.eye(m)])
        cd = np.hstack([cd, np.zeros((cd.shape[0], m))])
        dd = np.zeros_like(dd)
    p = cd.shape[0]
    ac, bc, cc, dc = controller.A, controller.B[:, :p], controller.C, controller.D[:, :p]
    assert np.allclose(dd, 0), "encoder outputs have no feedthrough"
    top = np.hstack([ad + bd @ dc @ cd, bd @ cc])
    bottom = np.hstack([bc @ cd, ac])
    return float(np.max(np.abs(np.linalg.eigvals(np.vstack([top, bottom])))))


def _n_refs(controller) -> int:
    return sum(1 for name in controller.inputs if name.startswith("ref_"))


@pytest.mark.parametrize("design_file", ["ccub-legs-single-support.toml", "ccub-legs-double-support.toml"])
def test_shipped_design_stabilises_the_linear_model(design_file, tmp_path):
    from compliantctl.designer import design
    from compliantctl.io.design_file import read_design
    spec = read_design(REPO / "designs" / design_file)
    result = design(spec)
    ctrl = result.controller
    model = spec.model
    radius = _closed_loop_radius(model, ctrl, ctrl.Ts, ctrl.delay_steps)
    assert radius < 1.0, f"{design_file}: closed-loop spectral radius {radius} >= 1"
    assert radius == pytest.approx(result.report.spectral_radius, abs=1e-6), \
        "independent closed loop agrees with the designer's report"
    sensors = set(ctrl.inputs)
    assert {f"theta_m_{j}" for j in model.params.joint_names} <= sensors, "motor encoders are measured"
    assert {f"theta_{j}" for j in model.params.joint_names} <= sensors, "joint encoders are measured"


def test_single_support_design_balances_the_nonlinear_legs():
    """Closed loop on the nonlinear multibody legs (not the linear model): a perturbation decays.

    Plant: LegsDynamics (Pinocchio, harmonic-drive curves, back-EMF), RK4 with 4 substeps per
    1 ms sample, voltages held over the sample and applied one sample late (the design's delay).
    Start: every joint 5 mrad off the operating point (seed 0), motors with their springs at
    the operating deflection, controller state zero. After 0.4 s the largest joint deviation
    must be below 1e-3 of the initial one (the linear closed loop's slowest pole, |z| = 0.979
    per ms, gives 2e-4 of it over 400 samples).
    """
    from compliantctl.designer import design
    from compliantctl.io.design_file import read_design
    from compliantctl.legs.nonlinear import LegsDynamics
    spec = read_design(REPO / "designs" / "ccub-legs-single-support.toml")
    ctrl = design(spec).controller
    p = spec.model.params
    op = spec.model.info["operating_point"]
    dyn = LegsDynamics(p)
    n, names = dyn.n, list(p.joint_names)
    rows = [(n + names.index(s[8:]), op.motor_angles[names.index(s[8:])]) if s.startswith("theta_m_")
            else (names.index(s[6:]), op.joint_angles[names.index(s[6:])]) for s in ctrl.inputs]
    idx, ref = np.array([r[0] for r in rows]), np.array([r[1] for r in rows])

    def f(x, v):
        return np.concatenate([x[2 * n:], *dyn.accelerations(x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:], v)])

    rng = np.random.default_rng(0)
    dtheta = rng.normal(scale=5e-3, size=n)
    x = np.concatenate([op.joint_angles + dtheta, op.motor_angles + dyn.transmission @ dtheta, np.zeros(2 * n)])
    xc, applied, v0 = np.zeros(len(ctrl.states)), np.zeros(n), dyn.holding_commands(op)
    h = ctrl.Ts / 4
    for _ in range(400):
        xc, u = ctrl.step(xc, x[idx] - ref)
        v = v0 + applied
        for _ in range(4):
            k1 = f(x, v)
            k2 = f(x + h / 2 * k1, v)
            k3 = f(x + h / 2 * k2, v)
            k4 = f(x + h * k3, v)
            x = x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        applied = u  # delay_steps = 1: computed at k, applied from k + 1
    assert ctrl.delay_steps == 1, "the design file asks for one sample of delay"
    final = np.max(np.abs(x[:n] - op.joint_angles))
    assert final < 1e-3 * np.max(np.abs(dtheta)), f"nonlinear closed loop: deviation {final} rad after 0.4 s"
