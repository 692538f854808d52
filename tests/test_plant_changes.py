"""The one vocabulary for changing a plant (compliantctl/plants/changes.py)."""

from __future__ import annotations

from pathlib import Path

import pytest

import compliantctl
from compliantctl.errors import ParameterError
from compliantctl.plants.changes import (OperatingTorque, ScaleValue, SetValue, StiffnessSegment, apply_changes,
                                         change_from_record, changes_from_table, changes_to_table,
                                         gear_stiffness_paths, parameter_path, walk)

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def knee():
    return compliantctl.load_plant(ROOT / "plants" / "ccub-knee.toml")


@pytest.fixture(scope="module")
def waist():
    return compliantctl.load_plant(ROOT / "plants" / "waist.toml")


def test_paths_in_every_spelling():
    assert parameter_path("actuator1.gear_stiffness") == ("actuator1", "gear_stiffness"), "dotted"
    assert parameter_path("load__inertia") == ("load", "inertia"), "rebuilt-style double underscore"
    assert parameter_path(("load", "inertia")) == ("load", "inertia"), "tuple"
    with pytest.raises(ParameterError, match="field names joined by dots"):
        parameter_path("load.1nertia")


def test_operating_torque_moves_stiffness_and_spring_torque_together(knee):
    # CSD-17 (seed Table 2.3, the shipped catalog): 8400 / 9400 / 13000 N*m/rad, breaks 3.9 and 12 N*m
    assert knee.springs[0].stiffness == 9400.0 and knee.springs[0].operating_torque == 8.0, "the plant file's 8 N*m"
    for torque, stiffness in ((2.0, 8400.0), (8.0, 9400.0), (25.0, 13000.0), (-25.0, 13000.0)):
        model = apply_changes(knee, [OperatingTorque("gear_stiffness", torque)])
        assert model.springs[0].stiffness == stiffness, f"tangent stiffness at {torque} N*m"
        assert model.springs[0].operating_torque == torque, f"the spring transmits {torque} N*m at rest"
        assert model.stiffness[0, 0] == stiffness, "the linear model's K uses the tangent"
    assert knee.springs[0].stiffness == 9400.0, "apply_changes is pure: the nominal model is untouched"


def test_stiffness_segment_keeps_or_drops_the_operating_torque(knee):
    same = apply_changes(knee, [StiffnessSegment("gear_stiffness", 2)])
    assert (same.springs[0].stiffness, same.springs[0].operating_torque) == (9400.0, 8.0), \
        "8 N*m lies in segment 2: kept"
    soft = apply_changes(knee, [StiffnessSegment("gear_stiffness", 1)])
    assert soft.springs[0].stiffness == 8400.0, "segment 1 of Table 2.3"
    assert soft.springs[0].operating_torque is None, "8 N*m is not on segment 1: the posture is no longer known"
    with pytest.raises(ParameterError, match="segments 1..3"):
        apply_changes(knee, [StiffnessSegment("gear_stiffness", 4)])
    with pytest.raises(ParameterError, match="gear_curve beside it"):
        apply_changes(knee, [StiffnessSegment("load.inertia", 1)])


def test_set_and_scale_in_order(knee):
    model = apply_changes(knee, [SetValue("load.inertia", 0.2), ScaleValue("load.inertia", 1.5)])
    assert model.inertia[1, 1] == pytest.approx(0.3, rel=1e-15), "set, then scale the set value"
    assert model.springs[0].operating_torque == 8.0, "a set leaves the operating torque alone"
    with pytest.raises(ParameterError, match="'mass' is not a parameter of Load; valid: \\['inertia', 'damping'\\]"):
        apply_changes(knee, [SetValue("load.mass", 1.0)])
    with pytest.raises(ParameterError, match="not a number"):
        apply_changes(knee, [SetValue("load", 1.0)])
    with pytest.raises(ParameterError, match="load inertia"):
        apply_changes(knee, [SetValue("load.inertia", -1.0)])


def test_every_gearbox_of_the_waist(waist):
    paths = gear_stiffness_paths(waist.params)
    assert paths == tuple((f"actuator{i}", "gear_stiffness") for i in (1, 2, 3)), f"three catalog gearboxes: {paths}"
    model = apply_changes(waist, [OperatingTorque(p, 25.0) for p in paths])
    curve = walk(waist.params, "actuator1.gear_curve")
    for i in (1, 2, 3):
        assert walk(model.params, f"actuator{i}.gear_stiffness") == curve.tangent_stiffness(25.0), f"gear {i}"
        assert walk(model.params, f"actuator{i}.gear_operating_torque") == 25.0, f"gear {i} torque"


def test_records_round_trip():
    changes = (OperatingTorque("actuator1.gear_stiffness", 25.0), StiffnessSegment("gear_stiffness", 2),
               ScaleValue("load.inertia", 1.3), SetValue("decoupling_gain", 1.0006397))
    table = changes_to_table(changes)
    assert table == {"path": ["actuator1.gear_stiffness", "gear_stiffness", "load.inertia", "decoupling_gain"],
                     "kind": ["operating_torque", "stiffness_segment", "scale", "set"],
                     "value": [25.0, 2.0, 1.3, 1.0006397]}, "three parallel columns of names and numbers"
    assert changes_from_table(table) == changes, "and back, same kinds and values"
    assert SetValue("a", 1.0) != ScaleValue("a", 1.0), "kinds differ even with the same path and value"
    with pytest.raises(ParameterError, match="kind 'nudge' unknown"):
        change_from_record({"path": "a", "kind": "nudge", "value": 1.0})
    with pytest.raises(ParameterError, match="differ in length"):
        changes_from_table({"path": ["a"], "kind": [], "value": []})


@pytest.fixture(scope="module")
def legs():
    pytest.importorskip("pinocchio", reason="the legs extra is in the test extra")
    return compliantctl.load_plant(ROOT / "plants" / "ccub-legs.toml")


def test_items_of_a_tuple_field_by_position_and_by_joint_name():
    # was: walk followed dataclass fields only, so the legs' actuators (a tuple) had no path
    assert parameter_path("actuators[3].stiffness") == ("actuators", "[3]", "stiffness")
    assert parameter_path("actuators[r_knee].drive.inertia") == ("actuators", "[r_knee]", "drive", "inertia")
    assert SetValue("actuators[r_knee].stiffness", 1.0).dotted == "actuators[r_knee].stiffness", "written back alike"
    for bad in ("actuators[-1].stiffness", "actuators[3", "[3].stiffness", "actuators.3.stiffness"):
        with pytest.raises(ParameterError, match="in brackets"):
            parameter_path(bad)


def test_a_legs_actuator_changes_alone(legs):
    # the series-elastic ankle: its linear model takes the stated stiffness (the harmonic drives
    # take their curve's tangent at the operating point instead)
    actuators = legs.params.actuators
    k = [a.joint for a in actuators].index("r_ankle_pitch")
    assert not actuators[k].tangent_at_equilibrium
    assert walk(legs.params, "actuators[r_ankle_pitch].stiffness") == actuators[k].stiffness
    assert walk(legs.params, f"actuators[{k}].stiffness") == actuators[k].stiffness, "by position too"
    changed = apply_changes(legs, [ScaleValue("actuators[r_ankle_pitch].stiffness", 1.25)])
    new = changed.params.actuators
    assert new[k].stiffness == 1.25 * actuators[k].stiffness, "the named actuator"
    assert [a for i, a in enumerate(new) if i != k] == [a for i, a in enumerate(actuators) if i != k], "only it"
    assert legs.params.actuators[k].stiffness == actuators[k].stiffness, "the nominal parameters are untouched"
    # the rebuilt plant carries the change: the knee spring's stiffness row scales with it
    spring = next(s for s in changed.springs if s.name == "r_ankle_pitch")
    nominal = next(s for s in legs.springs if s.name == "r_ankle_pitch")
    assert spring.stiffness == pytest.approx(1.25 * nominal.stiffness, rel=1e-12), "the plant rebuilt with it"


def test_a_missing_item_is_named_with_the_valid_ones(legs):
    with pytest.raises(ParameterError, match=r"no item named 'r_toe'; valid: \['r_hip_pitch'"):
        walk(legs.params, "actuators[r_toe].stiffness")
    n = len(legs.params.actuators)
    with pytest.raises(ParameterError, match=rf"the tuple has {n} items, \[0\] to \[{n - 1}\]"):
        walk(legs.params, f"actuators[{n}].stiffness")
    with pytest.raises(ParameterError, match="follows a tuple; pick an item first"):
        walk(legs.params, "actuators.stiffness")
    with pytest.raises(ParameterError, match="picks an item of a tuple"):
        walk(legs.params, "name[0]")
