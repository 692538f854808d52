"""The compiled run's log is signal by signal: row s of the (nlog, N) log is signal s at every sample.

The driver gathers the samples a block at a time before writing them out (one store per signal
and sample touched a page per signal). Checked against the samples of runs of other lengths
(every partial block) and of a run that diverges in the middle of a block, and against the
trajectory the engine builds from the log.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from compliantctl.cli.main import main
from compliantctl.compile_cache import c_compiler
from compliantctl.verify.engine import compiled_run

ROOT = Path(__file__).resolve().parents[1]
pytestmark = pytest.mark.skipif(c_compiler() is None, reason="needs a C compiler")


@pytest.fixture(scope="module")
def waist_call(tmp_path_factory):
    """The compiled run of the waist's pitch step, its inputs, and the trajectory made from its log."""
    from compliantctl.verifier import load_target
    from compliantctl.verify.runner import run_scenario
    out = tmp_path_factory.mktemp("waist") / "waist-gains.json"
    assert main(["design", str(ROOT / "designs" / "waist-lqg.toml"), "-o", str(out)]) == 0, "waist design"
    target = load_target(out, ROOT / "designs" / "waist-lqg-verify.toml")
    seen = []
    real = compiled_run._CompiledRun.__call__
    patch = pytest.MonkeyPatch()
    patch.setattr(compiled_run._CompiledRun, "__call__", lambda self, *a: seen.append((self, a)) or real(self, *a))
    try:
        run = run_scenario(target.model, target.controller, target.verify.scenario("pitch-step"), linear=False,
                           backend="compiled")
    finally:
        patch.undo()
    (program, args), = seen
    return program, args, run.trajectory


def test_each_row_of_the_log_is_one_signal_at_every_sample(waist_call):
    program, args, trajectory = waist_call
    log, done = program(*args)
    n = args[4].shape[0]
    assert log.shape == (program.sizes["NLOG"], n) and done == n and log.flags.c_contiguous
    nx = len(trajectory.state_names)
    assert np.array_equal(log[:nx].T, trajectory.states), "the states are the log's first rows"
    for name in ("theta_La", "theta_m1"):
        assert np.array_equal(log[trajectory.state_names.index(name)], trajectory[name]), name
    # the logged block after the states and commands is the trajectory's first outputs, in order
    first = nx + len(trajectory.command_names)
    assert np.array_equal(log[first:].T, trajectory.outputs[:, :program.sizes["NLOG"] - first])


@pytest.mark.parametrize("samples", [1, 7, 8, 9, 13, 100])
def test_a_shorter_run_logs_the_first_samples_of_the_long_one(waist_call, samples):
    program, (x0, xc0, up0, p, r, w, d), _ = waist_call
    full, _ = program(x0, xc0, up0, p, r, w, d)
    short, done = program(x0, xc0, up0, p, r[:samples], w[:samples], d[:samples])
    assert done == samples and short.shape == (full.shape[0], samples)
    assert np.array_equal(short, full[:, :samples]), f"{samples} samples (a partial block of 8 at the end)"


def test_a_run_diverging_within_a_block_keeps_the_samples_it_logged(waist_call):
    program, (x0, xc0, up0, p, r, w, d), _ = waist_call
    full, _ = program(x0, xc0, up0, p, r, w, d)
    nx = len(x0)
    loads = np.array(d, dtype=float)  # (samples x substeps, loads)
    loads[10 * program.sizes["MSUB"], :] = np.inf  # an infinite load over sample 10's steps: its state is not finite
    log, done = program(x0, xc0, up0, p, r, w, loads)
    assert done == 11, "the run stops after sample 10, the third of its block of 8"
    assert np.array_equal(log[:, :10], full[:, :10]), "the samples before the load as in the full run"
    assert np.array_equal(log[:nx, 10], full[:nx, 10]), "sample 10's state (logged before its steps)"
