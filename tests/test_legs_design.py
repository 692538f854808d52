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
