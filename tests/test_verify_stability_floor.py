"""The stability check's absolute floor: a few encoder quanta (``stable_floor_counts``).

Independent sources: the quanta are 2π/c (joint encoder) and 2π/(c·|N|) (motor encoder
through the ratio) written out here, not read from the code; the test signals are closed
forms (a decaying and a growing sinusoid, a ±1-count square-wave limit cycle).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

import compliantctl
from compliantctl.errors import ScenarioError
from compliantctl.io.scenario_file import parse_verify_table
from compliantctl.verify.checks.metrics import encoder_floors, stability_metrics
from compliantctl.verify.scenarios.scenario import SensorOptions

REPO = Path(__file__).resolve().parents[1]
#: joint-encoder quantum of a 14-bit encoder [rad] (0.022 deg), the iCub scenarios' encoders
Q = 2 * math.pi / 16384
T = np.arange(0.0, 3.0, 1e-3)
PUSH_END = 0.15  # the last input event [s]


def _after_push(residual: np.ndarray) -> np.ndarray:
    """A push of half a quantum decaying with 50 ms, plus ``residual`` (a joint angle [rad]).

    A push the robot hardly feels, as the iCub double-support hip push (7e-6 rad early).
    """
    push = np.where(T >= PUSH_END, 0.5 * Q * np.exp(-(T - PUSH_END) / 0.05), 0.5 * Q * T / PUSH_END)
    return push + residual


def _judge(x: np.ndarray, floor: float | None) -> bool:
    st = stability_metrics(T, {"theta": x}, last_event=PUSH_END, units={"theta": "rad"},
                           absolute_floor=None if floor is None else {"theta": floor})
    return st.decaying


def test_one_count_limit_cycle_passes_with_the_floor_and_fails_without():
    # the reading toggles between the neighbours of the rest count at 5 Hz: the true angle
    # swings ±1 quantum about its centre, as quantisation against stick-slip friction makes
    cycle = Q * np.sign(np.sin(2 * math.pi * 5 * T))
    x = _after_push(cycle)
    # late/early 1/1.5 > 0.5, and the run's excursion is 1.5 quanta: the relative 2 % floor
    # (0.03 quantum) does not cover it
    assert not _judge(x, None), "without the absolute floor a ±1-count limit cycle does not decay by the ratio"
    st = stability_metrics(T, {"theta": x}, last_event=PUSH_END, units={"theta": "rad"},
                           absolute_floor={"theta": 2 * Q})
    assert st.decaying, f"a ±1-count limit cycle is within 2 counts: settled at the encoder's resolution ({st})"
    assert st.floored == ("theta",), "the state passing on the absolute floor only is named"


def test_decaying_run_passes_and_growing_run_fails_with_the_floor():
    decaying = _after_push(20 * Q * np.exp(-T / 0.3) * np.sin(2 * math.pi * 2 * T))
    assert _judge(decaying, 2 * Q), "a response decaying with 0.3 s passes"
    # grows from 0.2 quantum to ~6 quanta over the run: the floor does not hide it
    growing = _after_push(0.2 * Q * np.exp(T / 0.9) * np.sin(2 * math.pi * 2 * T))
    st = stability_metrics(T, {"theta": growing}, last_event=PUSH_END, units={"theta": "rad"},
                           absolute_floor={"theta": 2 * Q})
    assert not st.decaying and st.worst_state == "theta", f"a growing oscillation fails despite the floor: {st}"


@pytest.fixture(scope="module")
def knee():
    return compliantctl.load_plant(REPO / "plants" / "ccub-knee.toml")


def test_encoder_floors_are_counts_times_each_encoders_quantum(knee):
    sensors = SensorOptions(motor_encoder_counts=4096, joint_encoder_counts=16384)
    floors = encoder_floors(knee, sensors, 2.0)
    ratio = abs(knee.drives[0].ratio)
    assert ratio == 100, "ccub-knee.toml: a ratio-100 harmonic drive"
    assert floors == pytest.approx({"theta_m": 2 * 2 * math.pi / (4096 * 100), "theta_L": 2 * 2 * math.pi / 16384},
                                   rel=1e-12), "motor angle: through the ratio; joint angle: the joint encoder"
    assert set(floors) == {"theta_m", "theta_L"}, "only the angle coordinates get a floor (no velocities)"
    override = encoder_floors(knee, SensorOptions(counts_per_revolution={"theta_L": 1024}), 1.0)
    assert override["theta_L"] == pytest.approx(2 * math.pi / 1024, rel=1e-12), "counts_per_revolution overrides"
    assert encoder_floors(knee, SensorOptions.ideal(), 2.0) == {}, "no quantisation: no floor"
    assert encoder_floors(knee, sensors, None) == {}, "stable_floor_counts = false: no floor"


def test_scenario_file_reads_stable_floor_counts():
    def spec(value):
        return parse_verify_table({"duration": "1 s", "spec": {"stable_floor_counts": value},
                                   "scenario": [{"name": "hold"}]}, "f.toml").scenarios[0].spec
    assert parse_verify_table({"duration": "1 s", "scenario": [{"name": "hold"}]},
                              "f.toml").scenarios[0].spec.stable_floor_counts == 2.0, "default: 2 counts"
    assert spec(3).stable_floor_counts == 3.0, "a number of counts"
    assert spec(False).stable_floor_counts is None, "false switches the floor off"
    with pytest.raises(ScenarioError, match="stable_floor_counts") as err:
        spec(-1)
    assert "f.toml" in str(err.value), f"the message names the file: {err.value}"
