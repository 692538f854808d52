"""Plant changes copy the parameter objects as ``dataclasses.replace`` does, and name bad changes as before.

:func:`~compliantctl.plants.changes.apply_changes` copies each object on a change's path by
cached field names instead of ``dataclasses.replace`` (a sweep run copies a dozen). The
reference here is ``dataclasses.replace`` itself, level by level along the path; the errors
are those the scenario reader reports (file, scenario, path, value, what was expected).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

import compliantctl
from compliantctl.errors import ScenarioError
from compliantctl.plants.changes import ScaleValue, SetValue, applied_parameters, parameter_path, walk
from compliantctl.verify.scenarios.against_model import apply_parameter_changes

ROOT = Path(__file__).resolve().parents[1]


def _replaced_by_dataclasses(obj, parts, value):
    """The reference: ``dataclasses.replace`` at every level of ``parts`` (field names only)."""
    head, rest = parts[0], parts[1:]
    return dataclasses.replace(obj, **{head: _replaced_by_dataclasses(getattr(obj, head), rest, value)
                                       if rest else value})


WAIST_CHANGES = (("load_a.inertia", 1.1), ("actuator1.cable_stiffness", 0.9), ("actuator2.drive.resistance", 1.2),
                 ("actuator3.drive.motor.static_friction", 0.8), ("pulley_radius_b", 1.05), ("alpha", 1.5))


def test_changed_parameters_equal_those_dataclasses_replace_gives():
    waist = compliantctl.load_plant(ROOT / "plants" / "waist.toml")
    changes = [ScaleValue(p, f) if i % 2 else SetValue(p, f * walk(waist.params, p)) for i, (p, f) in
               enumerate(WAIST_CHANGES)]
    expected = waist.params
    for c in changes:
        old = walk(expected, c.path)
        expected = _replaced_by_dataclasses(expected, parameter_path(c.path), old * c.value if c.kind == "scale"
                                            else c.value)
    got = applied_parameters(waist.params, changes)
    assert got == expected and got is not expected
    assert waist.params == compliantctl.load_plant(ROOT / "plants" / "waist.toml").params, "the nominal untouched"
    for c in changes:
        assert walk(got, c.path) == walk(expected, c.path) != walk(waist.params, c.path), c.describe()


def test_bad_changes_are_named_with_the_path_the_value_and_what_was_expected():
    waist = compliantctl.load_plant(ROOT / "plants" / "waist.toml")
    where = "designs/x.toml: scenario 'pitch-step'"
    cases = [
        (SetValue("load_a.mass", 1.0), r"'mass' is not a parameter of Load; valid: \['inertia', 'damping'\]"),
        (ScaleValue("actuator1.drive.name", 2.0), "not a number"),
        (SetValue("load_a.inertia", -0.1), "load inertia"),
        (ScaleValue("actuator9.cable_stiffness", 2.0), "'actuator9' is not a parameter of WaistDriveParams"),
    ]
    for change, message in cases:
        with pytest.raises(ScenarioError, match=message) as err:
            apply_parameter_changes(waist, (SetValue("alpha", 0.0), change), where=where)
        assert str(err.value).startswith(where), str(err.value)
