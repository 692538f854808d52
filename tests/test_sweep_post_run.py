"""What a sweep run does after the compiled simulation returns: its events and its metrics.

The events of a run (limiter intervals, step checks) and its metrics are computed on whole
arrays of signals at once (one gather per block, one comparison of every limiter flag, each
drive's peak speed found once). Checked here against the definitions computed signal by
signal: plain Python loops over the samples for the limiter intervals, and the documented
numpy formulas (``np.trapezoid``, windows by boolean masks) on the returned trajectory for
the metrics, to 1e-12 relative (different summation orders round differently in the last
bits; a wrong window, row or sample is off by far more).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from compliantctl.cli.main import main
from compliantctl.errors import SignalNameError
from compliantctl.verify.checks.metrics import gearbox_springs
from compliantctl.verify.engine import sampled_loop
from compliantctl.verify.runner import run_scenario
from compliantctl.verify.sweep import sweep_samples, swept_definition

ROOT = Path(__file__).resolve().parents[1]
REL = 1e-12


@pytest.fixture(scope="module")
def waist_run(tmp_path_factory):
    """One run of the waist sweep (pitch step, every nonlinearity on), with the nonlinear plant it ran on."""
    from compliantctl.verifier import load_target
    out = tmp_path_factory.mktemp("waist") / "waist-gains.json"
    assert main(["design", str(ROOT / "designs" / "waist-lqg.toml"), "-o", str(out)]) == 0, "waist design"
    target = load_target(out, ROOT / "designs" / "waist-lqg-verify.toml")
    spec = target.verify.sweep
    name = (spec.scenarios or (target.verify.scenarios[0].name,))[0]
    definition = swept_definition(target, name, sweep_samples(spec, target.model, 1)[0])
    seen = {}
    events = sampled_loop._events

    def spy(plant, by_name, t, ts):
        seen.update(plant=plant, by_name=dict(by_name), t=t, ts=ts)
        return events(plant, by_name, t, ts)

    sampled_loop._events = spy
    try:
        with sampled_loop.plants_of_their_own():
            run = run_scenario(target.model, target.controller, definition, linear=False)
    finally:
        sampled_loop._events = events
    return target, definition, run, seen


def _runs_of(flag: np.ndarray) -> list[tuple[int, int]]:
    """(first, one past the last) sample of each run of flag > 0.5, by a loop over the samples."""
    runs, begin = [], None
    for k, v in enumerate(flag.tolist()):
        if v > 0.5 and begin is None:
            begin = k
        elif not v > 0.5 and begin is not None:
            runs.append((begin, k))
            begin = None
    if begin is not None:
        runs.append((begin, len(flag)))
    return runs


def test_limiter_intervals_equal_those_found_sample_by_sample(waist_run):
    _, _, _, seen = waist_run
    plant, t, ts = seen["plant"], seen["t"], seen["ts"]
    n = len(t)
    by_name = dict(seen["by_name"])
    keys = [k for k in by_name if k.startswith(("sat_voltage_", "sat_current_"))]
    assert len(keys) >= 4, keys
    # flags that start and end at the ends of the run, several runs in one row, one-sample runs,
    # a NaN tail (a diverged run is padded with NaN) and a row never active
    patterns = [np.zeros(n) for _ in keys]
    patterns[0][:5] = 1.0
    patterns[0][n - 3:] = 1.0
    patterns[1][[0, 10, 12, 13, 40]] = 1.0  # (active where the row before ends active: two runs, not one)
    patterns[2][n // 2:] = np.nan
    patterns[2][n // 2 - 7:n // 2] = 1.0
    for key, flag in zip(keys, patterns):
        by_name[key] = flag
    events = sampled_loop._events(plant, by_name, t, ts)
    got = sorted((e.signal, e.kind, e.time, e.duration) for e in events if e.kind != "step_check")
    want = []
    for dr in plant.drives:
        for kind, prefix in (("voltage_saturation", "sat_voltage_"), ("current_limit", "sat_current_")):
            if prefix + dr.name in by_name:
                want += [(dr.name, kind, float(t[a]), (b - a) * ts) for a, b in _runs_of(by_name[prefix + dr.name])]
    assert len(got) == len(want) == 7, (got, want)
    for g, w in zip(got, sorted(want)):
        assert g[:3] == w[:3] and g[3] == pytest.approx(w[3], rel=REL), (g, w)


def test_step_checks_name_each_drives_peak_speed(waist_run):
    _, _, run, seen = waist_run
    plant, by_name, t = seen["plant"], seen["by_name"], seen["t"]
    checks = [e for e in run.trajectory.events if e.kind == "step_check"]
    assert checks, "the waist's stick-slip friction and cogging are flagged at this step"
    for dr in plant.drives:
        speed = np.abs(by_name[plant.model.coordinates[dr.coordinate] + "_dot"])
        for e in checks:
            if e.signal == dr.name and "cogging" in e.detail:
                assert e.time == float(t[int(np.argmax(speed))])
                assert f"at {float(np.max(speed)):.3g} rad/s" in e.detail
            if e.signal == dr.name and "stick-slip" in e.detail:
                assert f"peak speed {float(np.max(speed)):.3g} rad/s" in e.detail


def test_metrics_equal_the_formulas_on_the_trajectory(waist_run):
    target, definition, run, _ = waist_run
    tr, model, m = run.trajectory, run.model, run.metrics
    t = np.asarray(tr.time)
    span = t[-1] - t[0]
    # tracking: e = y − r over the run; the final window is the last 10 % of the samples
    tail = max(1, int(round(0.1 * len(t))))
    for tm in m.tracking:
        e = np.asarray(tr[tm.output]) - np.asarray(definition.reference(tm.output, t))
        assert tm.rms_error == pytest.approx(math.sqrt(np.mean(e ** 2)), rel=REL)
        assert tm.peak_error == np.max(np.abs(e))
        assert tm.final_error == pytest.approx(np.mean(e[-tail:]), rel=REL, abs=1e-300)
        assert tm.residual == np.max(e[-tail:]) - np.min(e[-tail:])
    assert {tm.output for tm in m.tracking} == set(target.controller.references)
    # the gearbox torques and winding currents: peaks, and time averages by the trapezoidal rule
    pairs = gearbox_springs(model)
    assert len(m.torques) == len(m.average_torques) == len(pairs) == 3
    for (sp, _), tq, av in zip(pairs, m.torques, m.average_torques):
        tau = np.abs(np.asarray(tr[f"{sp.output_name}_total"]))
        assert tq.peak == np.max(tau)
        assert av.average == pytest.approx(np.trapezoid(tau, t) / span, rel=REL)
    for d, c, rc in zip(model.drives, m.currents, m.rms_currents):
        i = np.asarray(tr[f"i_{d.name}_total"])
        assert c.peak == np.max(np.abs(i))
        assert rc.rms == pytest.approx(math.sqrt(np.trapezoid(i ** 2, t) / span), rel=REL)
    # limiter times: each active sample holds until the next one (the last for the median interval)
    holds = np.append(np.diff(t), np.median(np.diff(t)))
    assert m.saturation, "the waist's drives have voltage and current limiters"
    for s in m.saturation:
        flag = np.asarray(tr[f"sat_{s.kind}_{s.signal}"])
        assert s.time == pytest.approx(sum(h for h, f in zip(holds, flag) if f > 0.5), rel=REL, abs=1e-300)
    assert any(s.time > 0 for s in m.saturation), "some limiter is active in this run"
    # stability: late/early peak deviation from the last window's mean, the windows by boolean masks;
    # a state whose late deviation is within 2 % of the largest excursion of its unit counts as settled
    st = m.stability
    assert st.bounded and st.decaying
    start = max([0.0] + [s.time for s in definition.steps])
    first = (t >= start) & (t <= start + 0.5 * (t[-1] - start))
    last = t >= t[-1] - 0.25 * (t[-1] - start)
    units = model.signal_units()
    excursion = {s: float(np.max(np.abs(np.asarray(tr[s]) - tr[s][0]))) for s in model.state_names}
    ratios = {}
    for s in model.state_names:
        x = np.asarray(tr[s])
        centre = np.mean(x[last])
        late, early = np.max(np.abs(x[last] - centre)), np.max(np.abs(x[first] - centre))
        scale = max(excursion[o] for o in model.state_names if units[o] == units[s])
        if late > 0.02 * scale:
            ratios[s] = late / early
    if ratios:
        worst = max(ratios, key=ratios.get)
        assert st.worst_state == worst and st.worst_ratio == pytest.approx(ratios[worst], rel=REL)
    else:
        assert (st.worst_state, st.worst_ratio) == ("", 0.0)
    # the step of the scenario's referenced output: overshoot over the final reference
    (step,) = m.steps
    y = np.asarray(tr[step.output])
    k0 = int(np.searchsorted(t, step.step_time))
    assert step.overshoot == pytest.approx(max(0.0, np.max(np.sign(step.amplitude) * (y[k0:] - step.amplitude))
                                               / abs(step.amplitude)), rel=REL, abs=1e-300)


def test_signal_rows_gathers_any_block_in_the_order_asked(waist_run):
    tr = waist_run[2].trajectory
    names = [tr.output_names[3], tr.state_names[2], tr.input_names[0], tr.state_names[0], tr.output_names[1]]
    rows = tr.signal_rows(names)
    assert rows.shape == (5, len(tr.time)) and rows.flags.c_contiguous
    for row, name in zip(rows, names):
        assert np.array_equal(row, tr[name], equal_nan=True)
    same_block = tr.signal_rows(list(tr.state_names[::-1]))
    assert same_block.flags.c_contiguous and np.array_equal(same_block, tr.states.T[::-1])
    assert tr.signal_rows([]).shape == (0, len(tr.time))
    with pytest.raises(SignalNameError, match="no_such_signal"):
        tr.signal_rows([tr.state_names[0], "no_such_signal"])
