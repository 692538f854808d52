"""An interrupted sweep resumes: only the missing indices run, and the result is the uninterrupted one.

The reference is the same sweep run without interruption in this process (same seed: every
run's plant comes from the seed and its index). The interruption is a KeyboardInterrupt raised
after a few batches were stored, as Ctrl-C would leave it.
"""

from __future__ import annotations

import json
from dataclasses import replace
from pathlib import Path

import pytest

import compliantctl.verify.sweep as sweep_module
from compliantctl.cli.main import main
from compliantctl.errors import ScenarioError
from compliantctl.io.sweep_state import SweepState, partial_directory
from compliantctl.verify.sweep import SerialExecutor, run_sweep

ROOT = Path(__file__).resolve().parents[1]
RUNS = 10


@pytest.fixture(scope="module")
def waist(tmp_path_factory):
    from compliantctl.verifier import load_target
    out = tmp_path_factory.mktemp("waist") / "waist-gains.json"
    assert main(["design", str(ROOT / "designs" / "waist-lqg.toml"), "-o", str(out)]) == 0, "waist design"
    target = load_target(out, ROOT / "designs" / "waist-lqg-verify.toml")
    full = run_sweep(target, runs=RUNS, executor=SerialExecutor(), progress=False)
    return out, target, full


def _interrupted(target, state: SweepState, batches: int) -> None:
    """Run the sweep, storing each batch, and stop it after ``batches`` were stored."""
    stored = []

    def save_then_stop(runs):
        state.save(runs)
        stored.append(runs)
        if len(stored) == batches:
            raise KeyboardInterrupt
    with pytest.raises(KeyboardInterrupt):
        run_sweep(target, runs=RUNS, executor=SerialExecutor(), progress=False, on_batch=save_then_stop)


def _counting_runs(monkeypatch) -> list:
    calls = []
    real = sweep_module.run_scenario

    def counting(model, controller, definition, **kwargs):
        calls.append(definition.name)
        return real(model, controller, definition, **kwargs)
    monkeypatch.setattr(sweep_module, "run_scenario", counting)
    return calls


def test_a_resumed_sweep_runs_only_the_missing_indices_and_equals_the_uninterrupted_one(waist, tmp_path, monkeypatch):
    _, target, full = waist
    state = SweepState(tmp_path / "report", "this sweep")
    state.start()
    _interrupted(target, state, batches=4)
    kept = state.load()
    assert 0 < len(kept) < RUNS, f"the interruption left {len(kept)} of {RUNS} runs"
    assert repr(kept) == repr(full.runs[:len(kept)]), "the stored runs read back as they were (floats bit for bit)"
    calls = _counting_runs(monkeypatch)
    resumed = run_sweep(target, runs=RUNS, executor=SerialExecutor(), progress=False, done=kept, on_batch=state.save)
    assert len(calls) == RUNS - len(kept), f"ran {len(calls)} runs; {RUNS - len(kept)} were missing"
    assert repr(resumed.runs) == repr(full.runs), "same runs as the uninterrupted sweep"
    assert resumed.to_document() == full.to_document() and resumed.table() == full.table()
    assert len(state.load()) == RUNS, "the resumed runs were stored too"


def test_runs_of_another_sweep_are_not_resumed(waist, tmp_path):
    _, target, full = waist
    other = run_sweep(target, replace(target.verify.sweep, seed=target.verify.sweep.seed + 1), runs=2,
                      executor=SerialExecutor(), progress=False)
    with pytest.raises(ScenarioError, match="not a run of this sweep"):
        run_sweep(target, runs=RUNS, executor=SerialExecutor(), progress=False, done=other.runs[:1])
    SweepState(tmp_path / "report", "sweep A").start()
    with pytest.raises(ScenarioError, match="other gain, scenario or plant files"):
        SweepState(tmp_path / "report", "sweep B").load()


def test_verify_resume_writes_the_report_of_the_uninterrupted_sweep(waist, tmp_path, monkeypatch, capsys):
    from compliantctl.verifier import sweep_identity
    gains, target, _ = waist
    scenario = str(ROOT / "designs" / "waist-lqg-verify.toml")
    command = ["verify", str(gains), "--scenario", scenario, "--sweep", str(RUNS), "--workers", "1", "--no-plots",
               "--quiet"]
    straight = tmp_path / "straight"
    main(command + ["--report", str(straight)])
    assert not partial_directory(straight).exists(), "a finished sweep leaves no partial state"
    resumed = tmp_path / "resumed"
    state = SweepState(resumed, sweep_identity(target, target.verify.sweep, RUNS))
    state.start()
    _interrupted(target, state, batches=3)
    kept = len(state.load())
    capsys.readouterr()
    calls = _counting_runs(monkeypatch)
    main(command + ["--report", str(resumed), "--resume"])
    assert f"resuming the sweep: {kept} run(s)" in capsys.readouterr().out
    assert len(calls) == RUNS - kept + 1, "the missing runs, and the worst one replayed for the report"
    doc = {p: json.loads((p / "metrics.json").read_text()) for p in (straight, resumed)}
    assert doc[straight]["sweep"] == doc[resumed]["sweep"], "same sweep section as without the interruption"
    assert (straight / "sweep.csv").read_bytes() == (resumed / "sweep.csv").read_bytes(), "same table"
    assert not partial_directory(resumed).exists(), "the partial state is removed once the report is written"


def test_resume_without_a_report_directory_is_refused(waist, capsys):
    gains, _, _ = waist
    code = main(["verify", str(gains), "--scenario", str(ROOT / "designs" / "waist-lqg-verify.toml"), "--sweep", "4",
                 "--resume", "--quiet"])
    assert code == 2 and "--resume" in capsys.readouterr().err
