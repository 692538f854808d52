"""The report's sweep plots cover every swept parameter and every check; their content read from the data.

The reference is the sweep result itself: the scatter matrix's points are the runs' parameter
values over their nominal values (the file wrote factors), split by the runs' verdicts; each
check's histogram holds the runs' value / threshold (recomputed here from full runs).
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

from compliantctl.cli.main import main  # noqa: E402
from compliantctl.plotting.verify_plots import plot_sweep_checks, plot_sweep_matrix  # noqa: E402
from compliantctl.verify.checks.sweep_views import check_spreads, parameter_scatter  # noqa: E402
from compliantctl.verify.runner import run_scenario  # noqa: E402
from compliantctl.verify.sweep import SerialExecutor, SweepRun, run_sweep, swept_definition  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(autouse=True)
def _close_figures():
    yield
    plt.close("all")


@pytest.fixture(scope="module")
def waist_sweep():
    from compliantctl.verifier import load_target
    import tempfile
    out = Path(tempfile.mkdtemp()) / "waist-gains.json"
    assert main(["design", str(ROOT / "designs" / "waist-lqg.toml"), "-o", str(out)]) == 0, "waist design"
    target = load_target(out, ROOT / "designs" / "waist-lqg-verify.toml")
    sweep = run_sweep(target, runs=6, executor=SerialExecutor(), progress=False)
    # two runs marked failed (their verdicts changed by hand) so that both colours show
    runs = tuple(replace(r, passed=False) if r.index in (1, 4) else r for r in sweep.runs)
    return target, replace(sweep, runs=runs)


def test_the_scatter_matrix_holds_every_parameter_of_every_run(waist_sweep):
    _, sweep = waist_sweep
    view = parameter_scatter(sweep)
    n = len(sweep.parameters)
    assert view.parameters == sweep.parameters and n == 6, "every swept parameter, not only the first"
    expected = np.array([[r.values[p] / sweep.nominal[p] for p in sweep.parameters] for r in sweep.runs])
    assert np.array_equal(view.values, expected), "values as the file wrote them: factors of the nominal"
    assert list(view.passed) == [r.passed for r in sweep.runs] and list(view.indices) == [r.index for r in sweep.runs]
    assert all(label.endswith("[x nominal]") for label in view.labels)
    fig = plot_sweep_matrix(sweep)
    axes = np.array(fig.axes).reshape(n, n)
    ok = view.passed
    for i in range(n):
        for j in range(n):
            if i == j:
                continue
            passing, failing = axes[i, j].collections[:2]
            assert np.array_equal(passing.get_offsets(), np.column_stack([view.values[ok, j], view.values[ok, i]]))
            assert np.array_equal(failing.get_offsets(), np.column_stack([view.values[~ok, j], view.values[~ok, i]]))
    assert axes[-1, 2].get_xlabel() == view.labels[2] and axes[3, 0].get_ylabel() == view.labels[3]


def test_every_check_is_spread_against_its_threshold(waist_sweep):
    target, sweep = waist_sweep
    spreads = check_spreads(sweep)
    run = sweep.runs[0]
    assert [s.check for s in spreads] == list(run.checks), "one distribution per check"
    full = run_scenario(target.model, target.controller, swept_definition(target, run.scenario, run.values),
                        linear=False)
    for check in full.verdict.checks:  # value / threshold from the verdict itself
        spread = next(s for s in spreads if s.check == check.name)
        want = (check.value / check.threshold if check.threshold > 0 and not math.isnan(check.value)
                else (0.0 if check.passed or check.threshold > 0 else math.inf))
        if check.threshold > 0 and math.isnan(check.value):
            want = math.inf
        assert spread.ratios[0] == want, f"{check.name}: {spread.ratios[0]} vs {want}"
    fig = plot_sweep_checks(sweep)
    visible = [ax for ax in fig.axes if ax.get_visible()]
    assert len(visible) == len(spreads)
    for ax, spread in zip(visible, spreads):
        finite = spread.ratios[np.isfinite(spread.ratios)]
        counts = sum(p.get_height() for p in ax.patches)
        assert counts == len(finite), f"{spread.check}: the histogram holds every run"
        assert [ln.get_xdata()[0] for ln in ax.get_lines()] == [1.0], "the threshold line at 1"
        assert ax.get_title().startswith(f"{spread.check}: {spread.failed_runs} fail")


def test_the_report_draws_them(waist_sweep, tmp_path):
    from compliantctl.verifier import write_report
    from compliantctl.verify.runner import VerificationResult
    target, sweep = waist_sweep
    report = write_report(VerificationResult(target=target, runs=()), tmp_path / "r", sweep=sweep)
    for name in ("sweep.png", "sweep-parameters.png", "sweep-checks.png"):
        assert (report / name).stat().st_size > 1000, name
        assert f"]({name})" in (report / "summary.md").read_text(), f"the summary shows {name}"


def test_a_run_without_a_check_is_left_out_of_its_spread():
    from compliantctl.verify.scenarios.sweep_spec import SweepSpec, Uncertainty
    spec = SweepSpec(parameters=(Uncertainty(path="load.inertia", distribution="uniform", low=0.5, high=2.0),))
    from compliantctl.verify.sweep import SweepResult
    runs = (SweepRun(0, "a", {"load.inertia": 1.0}, True, (), "x", 0.5, checks={"x": True}, ratios={"x": 0.5}),
            SweepRun(1, "a", {"load.inertia": 2.0}, False, ("error: bad plant",), "error", math.inf))
    result = SweepResult(spec=spec, parameters=("load.inertia",), nominal={"load.inertia": 0.5}, runs=runs)
    (spread,) = check_spreads(result)
    assert list(spread.indices) == [0] and list(spread.ratios) == [0.5]
    assert list(parameter_scatter(result).values[:, 0]) == [2.0, 4.0], "factors of the nominal 0.5"
