"""One ``as_statespace`` for analysis and synthesis (issue 11, names that mean one thing).

The conversion behaves the same whichever room calls it: unknown output names are a
:class:`SignalNameError` listing the valid ones, and a model's selected outputs are the
rows ``model.ss(names)`` builds (python-control's own state space is the second source).
"""

from __future__ import annotations

import control
import numpy as np
import pytest

import compliantctl.analysis as analysis
import compliantctl.synthesis as synthesis
from compliantctl.analysis import frequency_response
from compliantctl.errors import ParameterError, SignalNameError
from compliantctl.parts import Drive
from compliantctl.plants import Load, SingleDriveParams, as_statespace, single_drive
from compliantctl.synthesis import discretize


def two_mass():
    """Torque-driven motor–gear–load, J_m = 0.1, J_L = 0.4 kg m², K = 1e4 N m/rad."""
    return single_drive(SingleDriveParams(drive=Drive(name="m", rotor_inertia=0.1), gear_stiffness=1e4,
                                          gear_damping=1.0, load=Load(inertia=0.4), electrical="torque"))


def test_unknown_output_of_a_statespace_is_the_same_error_in_both_rooms():
    sys = two_mass().ss()
    with pytest.raises(SignalNameError, match=r"unknown output\(s\) \['theta_X'\].*valid outputs"):
        discretize(sys, 1e-3, outputs=["theta_X"])
    with pytest.raises(SignalNameError, match="valid outputs"):
        frequency_response(sys, [1.0], outputs=["theta_X"])
    with pytest.raises(SignalNameError, match="valid outputs"):
        as_statespace(sys, outputs="theta_X")


def test_outputs_are_selected_by_name_and_default_to_every_output():
    model = two_mass()
    full = as_statespace(model)
    assert list(full.output_labels) == list(model.output_names), "default: every output the model offers"
    picked = as_statespace(full, outputs=["tau_gear", "theta_L"])
    direct = model.ss(["tau_gear", "theta_L"])
    assert list(picked.output_labels) == ["tau_gear", "theta_L"]
    np.testing.assert_array_equal(np.asarray(picked.C), np.asarray(direct.C))
    np.testing.assert_array_equal(np.asarray(picked.D), np.asarray(direct.D))
    # the analysis default for a model stays its states (documented in frequency_response)
    assert frequency_response(model, [1.0]).outputs == tuple(model.state_names)


def test_transfer_function_and_bad_systems():
    tf = control.tf([1.0], [1.0, 1.0])
    sys = as_statespace(tf)
    g = frequency_response(sys, [2.0])["y[0]", "u[0]"][0]
    assert abs(g - 1.0 / (1.0 + 2.0j)) < 1e-12, "1/(s+1) at ω = 2 rad/s"
    with pytest.raises(ParameterError, match="expected a compliantctl model"):
        as_statespace("not a system")
    with pytest.raises(ParameterError, match="expected a compliantctl model"):
        discretize("not a system", 1e-3)


def test_one_name_one_meaning():
    assert synthesis.ClosedLoopChecks.__name__ == "ClosedLoopChecks"
    assert not hasattr(synthesis, "DesignReport"), "the designer's report is compliantctl.designer.DesignReport"
    assert not hasattr(analysis, "default_band")
    assert not hasattr(synthesis, "as_statespace") and not hasattr(analysis, "as_statespace")
