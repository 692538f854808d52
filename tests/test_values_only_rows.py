"""A sweep run's plant computes only the output rows its engine reads; the rows are the model's.

``CompliantModel.signals(names)`` computes the rows of the named outputs alone (a sweep run's
engine reads a few: the measured linear rows and the rows left linear after the run), and
``signal_units`` / ``output_names`` compute none. The rows are checked against their
definitions (identity rows for the states, the rows of A and B for the accelerations, the
spring's c, k c, b c, the current's back-EMF row and command map) and against the model's
first-order system ``ss()``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import compliantctl
from compliantctl.errors import SignalNameError
from compliantctl.plants.model import CompliantModel

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module", params=["waist.toml", "ccub-knee.toml", "differential-pair.toml"])
def plant(request):
    return compliantctl.load_plant(ROOT / "plants" / request.param)


def _fresh(model):
    """The same plant as a new model (nothing computed on it yet)."""
    return model.builder(model.params)


def test_rows_of_a_few_outputs_equal_their_definitions_and_the_full_table(plant):
    full = _fresh(plant).signals()
    n, nx = plant.n_coordinates, len(plant.state_names)
    a, b = plant.abcd_states()
    for name, sig in full.items():
        if name in plant.state_names:
            expected_c = np.eye(nx)[plant.state_names.index(name)]
            assert np.array_equal(sig.c, expected_c) and not np.any(sig.d), name
        elif name.endswith("_ddot"):
            i = plant.coordinates.index(name[:-len("_ddot")])
            assert np.array_equal(sig.c, a[n + i]) and np.array_equal(sig.d, b[n + i]), name
    for sp in plant.springs:
        assert np.array_equal(full[f"delta_{sp.name}"].c[:n], sp.coefficients)
        assert np.array_equal(full[sp.output_name].c[n:2 * n], sp.damping * np.asarray(sp.coefficients))
    system = plant.ss(list(full))
    assert np.array_equal(np.asarray(system.C), np.array([s.c for s in full.values()]))
    for picked in (list(full)[-2:], [list(full)[0], list(full)[-1]], list(full)):
        model = _fresh(plant)
        some = model.signals(picked)
        assert list(some) == [k for k in full if k in picked], "the table's order"
        for k in picked:
            assert some[k].unit == full[k].unit
            assert np.array_equal(some[k].c, full[k].c) and np.array_equal(some[k].d, full[k].d), k
            assert not some[k].c.flags.writeable and not some[k].d.flags.writeable
        assert model.signals() == model.signals() and list(model.signals()) == list(full), "the rest computed later"


def test_units_and_names_need_no_row(plant, monkeypatch):
    full = _fresh(plant).signals()
    model = _fresh(plant)
    monkeypatch.setattr(CompliantModel, "_signal_rows", lambda self, names: pytest.fail(f"rows {names} computed"))
    assert model.output_names == tuple(full)
    units = model.signal_units()
    assert {k: units[k] for k in full} == {k: s.unit for k, s in full.items()}
    assert {units[c] for c in model.command_names} <= {"V", "N*m"}


def test_an_unknown_output_is_refused_naming_the_outputs(plant):
    with pytest.raises(SignalNameError, match=r"no outputs \['nope'\]; outputs: \["):
        _fresh(plant).signals(["nope"])
    model = _fresh(plant)
    model.signals()
    with pytest.raises(SignalNameError, match=r"no outputs \['nope'\]"):
        model.signals(["nope"])


def test_a_sweep_run_computes_no_acceleration_row_and_no_state_row(tmp_path, monkeypatch):
    # was: the first signal_units() of a run's changed plant (its sensors) computed every row,
    # the first-order model for the accelerations included, for a run that reads a few
    from compliantctl.cli.main import main
    from compliantctl.verifier import load_target
    from compliantctl.verify.sweep import SerialExecutor, run_sweep
    out = tmp_path / "waist-gains.json"
    assert main(["design", str(ROOT / "designs" / "waist-lqg.toml"), "-o", str(out)]) == 0
    target = load_target(out, ROOT / "designs" / "waist-lqg-verify.toml")
    spec = target.verify.sweep
    run_sweep(target, spec, runs=1, executor=SerialExecutor(), progress=False)  # compiles or loads the step
    asked = []
    real = getattr(CompliantModel, "_signal_rows", None)  # (the code before computed every row at once)

    def counting(self, names):
        asked.extend(names)
        return real(self, names)
    monkeypatch.setattr(CompliantModel, "_signal_rows", counting, raising=False)
    abcd = []
    real_abcd = CompliantModel._computed_abcd
    monkeypatch.setattr(CompliantModel, "_computed_abcd", lambda self: abcd.append(1) or real_abcd(self))
    result = run_sweep(target, spec, runs=3, executor=SerialExecutor(), progress=False)
    assert result.total_runs == 3 and all(r.worst_check != "error" for r in result.runs), result.summary_text()
    assert abcd == [], f"{len(abcd)} first-order models computed for output rows in 3 runs"
    states = set(target.model.state_names)
    assert asked, "the engine reads some rows (the deflections, left linear)"
    assert not [k for k in asked if k in states or k.endswith("_ddot")], f"rows computed: {sorted(set(asked))}"
