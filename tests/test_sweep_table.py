"""A sweep's results as data: sweep.parquet and sweep.csv beside metrics.json, read back equal to the runs.

The reference is the :class:`~compliantctl.verify.sweep.SweepResult` the sweep returned: its
runs' index, parameter values, metrics and checks must come back from both files (floats bit
for bit: Parquet stores doubles, the CSV writes their shortest round-trip form).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import pytest

from compliantctl.cli.main import main
from compliantctl.io.sweep_table import CSV_NAME, PARQUET_NAME
from compliantctl.verify.runner import VerificationResult
from compliantctl.verify.sweep import SerialExecutor, run_sweep

pd = pytest.importorskip("pandas", reason="pandas is in the test extra (the tables extra)")
pytest.importorskip("pyarrow", reason="pyarrow is in the test extra (the tables extra)")

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def waist_sweep(tmp_path_factory):
    from compliantctl.verifier import load_target
    out = tmp_path_factory.mktemp("waist") / "waist-gains.json"
    assert main(["design", str(ROOT / "designs" / "waist-lqg.toml"), "-o", str(out)]) == 0, "waist design"
    target = load_target(out, ROOT / "designs" / "waist-lqg-verify.toml")
    return target, run_sweep(target, runs=5, executor=SerialExecutor(), progress=False)


def _same(a, b) -> bool:
    """Equal values, nan equal to nan, None equal to a missing cell."""
    if a is None or (isinstance(a, float) and math.isnan(a)):
        return b is None or (isinstance(b, float) and math.isnan(b))
    return a == b


def _check_against_runs(frame, sweep, what: str) -> None:
    assert list(frame["run"]) == [r.index for r in sweep.runs], f"{what}: one row per run, in index order"
    for row, run in zip(frame.to_dict("records"), sweep.runs):
        assert row["scenario"] == run.scenario and bool(row["passed"]) == run.passed, f"{what}: run {run.index}"
        assert row["status"] == ("pass" if run.passed else "fail"), f"{what}: run {run.index} status"
        for path, value in run.values.items():
            assert row[f"{path} [SI]"] == value, f"{what}: run {run.index} {path} in SI"
            # relative parameters: the file wrote factors of the nominal value
            assert row[f"{path} [x nominal]"] == value / sweep.nominal[path], f"{what}: run {run.index} {path} factor"
        assert run.metrics and run.checks, "the runs carry their metrics and checks"
        for name, value in run.metrics.items():
            assert _same(value, row[f"metric: {name}"]), f"{what}: run {run.index} metric {name}"
        for name, passed in run.checks.items():
            assert bool(row[f"check: {name}"]) == passed, f"{what}: run {run.index} check {name}"
        assert row["worst_ratio"] == run.worst_ratio and row["worst_check"] == run.worst_check, what


def test_the_report_holds_the_sweep_table_and_it_reads_back_as_the_runs(waist_sweep, tmp_path):
    from compliantctl.verifier import write_report
    target, sweep = waist_sweep
    report = write_report(VerificationResult(target=target, runs=()), tmp_path / "report", sweep=sweep, plots=False)
    assert (report / "metrics.json").is_file()
    _check_against_runs(pd.read_parquet(report / PARQUET_NAME), sweep, "parquet")
    _check_against_runs(pd.read_csv(report / CSV_NAME), sweep, "csv")
    assert f"[{PARQUET_NAME}]({PARQUET_NAME})" in (report / "summary.md").read_text(), "the summary links the table"


def test_every_metric_of_a_run_is_a_column(waist_sweep):
    # the flat names against the metrics object itself (an independent walk over its fields)
    from compliantctl.verify.runner import run_scenario
    from compliantctl.verify.sweep import swept_definition
    target, sweep = waist_sweep
    run = sweep.runs[0]
    full = run_scenario(target.model, target.controller, swept_definition(target, run.scenario, run.values), linear=False)
    for step in full.metrics.steps:
        assert run.metrics[f"steps.{step.output}.overshoot"] == step.overshoot
    for torque in full.metrics.torques:
        assert run.metrics[f"torques.{torque.spring}/{torque.drive}.peak"] == torque.peak
    assert run.metrics["stability.worst_ratio"] == full.metrics.stability.worst_ratio
    assert dict(run.checks) == {c.name: c.passed for c in full.verdict.checks}
    columns = sweep.table()
    assert all(f"metric: {m}" in columns for m in run.metrics), "every metric has its column"


def test_without_pyarrow_the_table_is_written_as_csv_and_the_writer_says_so(waist_sweep, tmp_path, monkeypatch, capsys):
    from compliantctl.verifier import write_report
    target, sweep = waist_sweep
    monkeypatch.setitem(sys.modules, "pyarrow", None)  # import pyarrow now raises ImportError
    monkeypatch.setitem(sys.modules, "pyarrow.parquet", None)
    report = write_report(VerificationResult(target=target, runs=()), tmp_path / "report", sweep=sweep, plots=False)
    assert not (report / PARQUET_NAME).exists() and (report / CSV_NAME).is_file()
    assert "pyarrow is not installed" in capsys.readouterr().err
    monkeypatch.undo()
    _check_against_runs(pd.read_csv(report / CSV_NAME), sweep, "csv")


def test_lost_runs_are_rows_without_metrics(waist_sweep):
    from dataclasses import replace as dc_replace
    from compliantctl.verify.sweep import LostRun
    _, sweep = waist_sweep
    gone = sweep.runs[2]
    partial = dc_replace(sweep, runs=tuple(r for r in sweep.runs if r.index != 2),
                         lost=(LostRun(index=2, scenario=gone.scenario, values=gone.values, reason="worker died"),))
    columns = partial.table()
    assert columns["run"] == [0, 1, 2, 3, 4] and columns["status"][2] == "lost"
    assert columns["reason"][2] == "worker died" and columns["passed"][2] is None
    assert all(columns[c][2] is None for c in columns if c.startswith(("metric: ", "check: ")))
    assert np.isfinite([v for v in columns["metric: stability.worst_ratio"] if v is not None]).all()
