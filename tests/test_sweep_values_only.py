"""A sweep run pays only for the simulation: its plant values reach the compiled step without a CasADi graph.

The values-only pass (``ParameterPack(symbolic=False)``) runs the same builders as the
symbolic one; the reference here is the path before it (``REUSE_COMPILED_STEP = False``: the
graph is built again for every run only to collect the values). Both must give the same
values, the same trajectories and the same metrics bit for bit: same code, same floats.
"""

from __future__ import annotations

import dataclasses
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from compliantctl.cli.main import main
from compliantctl.verify.engine import compiled_run
from compliantctl.verify.engine.dynamics import ParameterPack, actuator_split
from compliantctl.verify.engine.nonlinear_plant import nonlinear_plant
from compliantctl.verify.runner import run_scenario
from compliantctl.verify.scenarios.scenario import NonlinearOptions
from compliantctl.verify.sweep import SerialExecutor, run_sweep, sweep_samples, swept_definition

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def waist_target(tmp_path_factory):
    from compliantctl.verifier import load_target
    out = tmp_path_factory.mktemp("waist") / "waist-gains.json"
    assert main(["design", str(ROOT / "designs" / "waist-lqg.toml"), "-o", str(out)]) == 0, "waist design"
    return load_target(out, ROOT / "designs" / "waist-lqg-verify.toml")


def _same_trajectory(a, b) -> list[str]:
    """Names of the fields in which two trajectories differ (arrays bit for bit, NaN equal to NaN)."""
    differ = []
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if isinstance(x, np.ndarray):
            if x.shape != y.shape or not np.array_equal(x, y, equal_nan=True):
                differ.append(f.name)
        elif f.name == "info":
            if {k: v for k, v in x.items() if k != "wall_time"} != {k: v for k, v in y.items() if k != "wall_time"}:
                differ.append(f.name)
        elif x != y:
            differ.append(f.name)
    return differ


def test_the_values_only_pass_registers_what_the_symbolic_one_does(waist_target):
    plant = nonlinear_plant(waist_target.model, NonlinearOptions(), step=1e-3)
    symbolic, values_only = ParameterPack(), ParameterPack(symbolic=False)
    import casadi as ca
    actuator_split(plant, symbolic, ca.SX.sym("x", len(plant.state_names)),
                   ca.SX.sym("u", len(plant.model.command_names)), ca.SX.sym("d", len(plant.model.disturbance_names)))
    actuator_split(plant, values_only, values_only.ca.SX.sym("x"), values_only.ca.SX.sym("u"), values_only.ca.SX.sym("d"))
    assert values_only.signature == symbolic.signature, "same structure (names, shapes, non-zero patterns, flags)"
    assert values_only.numeric().size > 10, "the waist registers its values"
    assert np.array_equal(values_only.numeric(), symbolic.numeric()), "same values in the same order, bit for bit"


def test_a_seeded_sweep_gives_the_same_runs_with_and_without_rebuilding_the_graph(waist_target, monkeypatch):
    spec = waist_target.verify.sweep
    name = spec.scenarios[0] if spec.scenarios else waist_target.verify.scenarios[0].name
    samples = sweep_samples(spec, waist_target.model, 6)
    assert len({tuple(s.values()) for s in samples}) == 6, "six different plants"
    runs = {}
    for reuse in (False, True):
        monkeypatch.setattr(compiled_run, "REUSE_COMPILED_STEP", reuse)
        runs[reuse] = [run_scenario(waist_target.model, waist_target.controller,
                                    swept_definition(waist_target, name, values), linear=False) for values in samples]
    for i, (old, new) in enumerate(zip(runs[False], runs[True])):
        assert not _same_trajectory(old.trajectory, new.trajectory), \
            f"run {i}: trajectories differ in {_same_trajectory(old.trajectory, new.trajectory)}"
        # every number (the reprs of ScenarioMetrics and Verdict are summaries)
        assert _every_number(old.metrics) == _every_number(new.metrics), f"run {i}: metrics differ"
        assert _every_check(old.verdict) == _every_check(new.verdict), f"run {i}: verdicts differ"
    monkeypatch.setattr(compiled_run, "REUSE_COMPILED_STEP", False)
    rebuilt = run_sweep(waist_target, spec, runs=6, executor=SerialExecutor(), progress=False)
    monkeypatch.setattr(compiled_run, "REUSE_COMPILED_STEP", True)
    reused = run_sweep(waist_target, spec, runs=6, executor=SerialExecutor(), progress=False)
    assert repr(rebuilt.runs) == repr(reused.runs), "the sweep's summaries are the same"


def test_a_sweep_run_after_the_first_builds_no_casadi_graph(waist_target, monkeypatch):
    # was: every run built the whole SX graph again (SX.sym, the dynamics, five Functions)
    import casadi as ca
    spec = replace(waist_target.verify.sweep, method="monte_carlo")
    run_sweep(waist_target, spec, runs=1, executor=SerialExecutor(), progress=False)  # compiles or loads the step
    calls = []
    real_sym = ca.SX.sym

    def counting_sym(*args, **kwargs):
        calls.append(args[0] if args else "")
        return real_sym(*args, **kwargs)
    monkeypatch.setattr(ca.SX, "sym", staticmethod(counting_sym))
    result = run_sweep(waist_target, spec, runs=4, executor=SerialExecutor(), progress=False)
    assert result.total_runs == 4 and all(r.worst_check != "error" for r in result.runs), result.summary_text()
    assert calls == [], f"a sweep run made CasADi symbols {sorted(set(calls))[:8]}"


def _counting_builder(model, calls):
    real = model.builder

    def builder(params):
        calls.append(params)
        return real(params)
    return replace(model, builder=builder)


def test_a_run_builds_its_changed_plant_once_and_apply_changes_keeps_nothing(waist_target):
    # was: one run asked apply_changes for the same changed plant up to five times (names
    # check, Scenario.from_definition, two simulations, the metrics), answered by a module-level
    # cache of the last 8 models; now run_scenario builds it once and passes it down
    from compliantctl.plants.changes import apply_changes
    spec = waist_target.verify.sweep
    name = spec.scenarios[0] if spec.scenarios else waist_target.verify.scenarios[0].name
    values = sweep_samples(spec, waist_target.model, 1)[0]
    definition = swept_definition(waist_target, name, values)
    calls = []
    nominal = _counting_builder(waist_target.model, calls)
    run = run_scenario(nominal, waist_target.controller, definition, linear=True)
    assert len(calls) == 1, f"the changed plant was built {len(calls)} times in one run (with its linear prediction)"
    assert run.model.params == calls[0], "the run reports the plant it built"
    first = apply_changes(waist_target.model, definition.parameter_changes)
    again = apply_changes(waist_target.model, definition.parameter_changes)
    assert first is not again, "apply_changes builds a new model at every call (no module-level memory of models)"
    assert first.params == again.params


def test_a_simulation_builds_its_nonlinear_plant_once(waist_target, monkeypatch):
    # was: built twice, at h = T_s to choose the step and at h = T_s/m to run
    from compliantctl.verify.engine import sampled_loop
    spec = waist_target.verify.sweep
    name = spec.scenarios[0] if spec.scenarios else waist_target.verify.scenarios[0].name
    values = sweep_samples(replace(spec, seed=spec.seed + 977), waist_target.model, 1)[0]  # a plant no test ran
    calls = []
    real = sampled_loop.nonlinear_plant

    def counting(model, options=None, *, step):
        calls.append(step)
        return real(model, options, step=step)
    monkeypatch.setattr(sampled_loop, "nonlinear_plant", counting)
    run_scenario(waist_target.model, waist_target.controller, swept_definition(waist_target, name, values), linear=False)
    assert len(calls) == 1, f"the nonlinear plant was built {len(calls)} times (steps {calls} s)"


@pytest.mark.parametrize("friction_velocity", [0.0, 0.05], ids=["automatic-tanh-velocity", "given-velocity"])
def test_a_plant_moved_to_another_step_equals_the_plant_built_for_it(waist_target, friction_velocity):
    # at_step keeps what does not depend on h; the automatic tanh friction velocity does
    options = NonlinearOptions(friction_model="tanh", friction_velocity=friction_velocity)
    coarse = nonlinear_plant(waist_target.model, options, step=1e-3)
    moved, built = coarse.at_step(1e-3 / 7), nonlinear_plant(waist_target.model, options, step=1e-3 / 7)
    for f in dataclasses.fields(built):
        a, b = getattr(moved, f.name), getattr(built, f.name)
        # arrays bit for bit; the rest by repr (a float's repr is its shortest round-trip form)
        same = np.array_equal(a, b) if isinstance(b, np.ndarray) else (a is b or repr(a) == repr(b))
        assert same, f"field {f.name} differs: {a!r} vs {b!r}"
    if friction_velocity == 0.0:
        assert [d.friction_velocity for d in moved.drives] != [d.friction_velocity for d in coarse.drives], \
            "the automatic friction velocity follows the step"


# ---------------------------------------------------------------------- the legs
@pytest.fixture(scope="module")
def legs_target(tmp_path_factory):
    from compliantctl.verifier import load_target
    out = tmp_path_factory.mktemp("legs") / "legs-gains.json"
    assert main(["design", str(ROOT / "designs" / "ccub-legs-single-support.toml"), "-o", str(out)]) == 0, \
        "single-support legs design"
    return load_target(out, ROOT / "designs" / "ccub-legs-single-support-verify.toml")


def _legs_spec():
    """Ankle stiffness and a knee rotor inertia drawn, on the full nonlinear multibody's hip push."""
    from compliantctl.verify.scenarios.sweep_spec import SweepSpec, Uncertainty
    return SweepSpec(method="monte_carlo", runs=2, seed=3, scenarios=("stance-hip-push",), min_pass_rate=0.5,
                     parameters=(Uncertainty(path="actuators[r_ankle_pitch].stiffness", distribution="normal", std=0.1),
                                 Uncertainty(path="actuators[r_knee].drive.rotor_inertia", distribution="uniform",
                                             low=0.9, high=1.1)))


def _legs_plant(legs_target, monkeypatch):
    """The nonlinear plant and the split builder one legs sweep run hands to build_program."""
    from compliantctl.verify.engine import sampled_loop
    seen = []
    real = sampled_loop.build_program

    def recording(plant, controller, substeps, meas_names, quanta, backend, dynamics=None):
        seen.append((plant, dynamics))
        return real(plant, controller, substeps, meas_names, quanta, backend, dynamics)
    monkeypatch.setattr(sampled_loop, "build_program", recording)
    from compliantctl.verify.engine.sampled_loop import plants_of_their_own
    values = sweep_samples(_legs_spec(), legs_target.model, 1)[0]
    with plants_of_their_own():  # prepared again even when an earlier test ran this plant
        run_scenario(legs_target.model, legs_target.controller,
                     swept_definition(legs_target, "stance-hip-push", values), linear=False)
    monkeypatch.undo()
    assert seen, "the legs run prepared a program"
    return seen[0]


def test_the_legs_values_only_pass_registers_what_the_symbolic_one_does(legs_target, monkeypatch):
    # was: the multibody split took casadi itself, so a values-only pack could not run it and
    # every legs sweep run built its whole graph (the rigid-body terms' symbolic solve included)
    import casadi as ca
    from compliantctl.verify.legs.simulation import legs_multibody_split
    plant, dynamics = _legs_plant(legs_target, monkeypatch)
    assert dynamics is legs_multibody_split, "the single-support hip push runs the full nonlinear multibody"
    symbolic, values_only = ParameterPack(), ParameterPack(symbolic=False)
    nx, nu, nd = len(plant.state_names), len(plant.model.command_names), len(plant.model.disturbance_names)
    legs_multibody_split(plant, symbolic, ca.SX.sym("x", nx), ca.SX.sym("u", nu), ca.SX.sym("d", nd))
    vo = values_only.ca
    legs_multibody_split(plant, values_only, vo.SX.sym("x"), vo.SX.sym("u"), vo.SX.sym("d"))
    assert values_only.signature == symbolic.signature, "same structure (names, shapes, non-zero patterns, flags)"
    assert values_only.numeric().size > 50, "the legs register their values"
    assert np.array_equal(values_only.numeric(), symbolic.numeric()), "same values in the same order, bit for bit"


def test_a_legs_sweep_gives_the_same_runs_with_and_without_rebuilding_the_graph(legs_target, monkeypatch):
    spec = _legs_spec()
    samples = sweep_samples(spec, legs_target.model, 2)
    runs = {}
    for reuse in (False, True):
        monkeypatch.setattr(compiled_run, "REUSE_COMPILED_STEP", reuse)
        runs[reuse] = [run_scenario(legs_target.model, legs_target.controller,
                                    swept_definition(legs_target, "stance-hip-push", values), linear=False)
                       for values in samples]
    for i, (old, new) in enumerate(zip(runs[False], runs[True])):
        assert not _same_trajectory(old.trajectory, new.trajectory), \
            f"legs run {i}: trajectories differ in {_same_trajectory(old.trajectory, new.trajectory)}"
        assert _every_number(old.metrics) == _every_number(new.metrics), f"legs run {i}: metrics differ"
        assert _every_check(old.verdict) == _every_check(new.verdict), f"legs run {i}: verdicts differ"


def test_a_legs_sweep_run_after_the_first_builds_no_casadi_graph(legs_target, monkeypatch):
    # was: every legs run made the multibody split's symbols again (SX.sym ~ hundreds of calls)
    import casadi as ca
    spec = _legs_spec()
    run_sweep(legs_target, replace(spec, seed=spec.seed + 1), runs=1, executor=SerialExecutor(), progress=False)
    calls = []
    real_sym = ca.SX.sym

    def counting_sym(*args, **kwargs):
        calls.append(args[0] if args else "")
        return real_sym(*args, **kwargs)
    monkeypatch.setattr(ca.SX, "sym", staticmethod(counting_sym))
    result = run_sweep(legs_target, spec, runs=1, executor=SerialExecutor(), progress=False)
    assert result.total_runs == 1 and all(r.worst_check != "error" for r in result.runs), result.summary_text()
    assert calls == [], f"a legs sweep run made CasADi symbols {sorted(set(calls))[:8]}"


# ---------------------------------------------------------------------- per-run costs
def test_the_runs_of_one_scenario_draw_its_sensor_noise_once(monkeypatch):
    # was: every run drew the same noise again (one seeded generator per run)
    from compliantctl.verify.engine import sensors
    model = sensors.SensorModel(("a", "b", "c"), np.zeros(3), np.array([1e-3, 0.0, 2.5]))
    made = []
    real = np.random.default_rng

    def counting(seed):
        made.append(seed)
        return real(seed)
    monkeypatch.setattr(np.random, "default_rng", counting)
    first = sensors.draw_noise(model, 400, 123456789)
    again = sensors.draw_noise(model, 400, 123456789)
    assert made == [123456789], f"the noise was drawn {len(made)} times for one (seed, size, levels)"
    expected = real(123456789).standard_normal((400, 3)) * np.array([1e-3, 0.0, 2.5])  # numpy's stream itself
    assert np.array_equal(first, expected) and np.array_equal(again, expected), "the seeded draw, scaled per column"
    assert not first.flags.writeable, "the kept draw is read-only (no run can change another's noise)"
    other = sensors.draw_noise(model, 400, 123456790)
    assert not np.array_equal(other, first), "another seed draws other noise"


def test_the_runs_of_one_scenario_compute_its_references_and_loads_once(waist_target, monkeypatch):
    # was: every run evaluated the references and the 16-point load means again (its plant
    # is the only thing a sweep's runs of one scenario do not share)
    from compliantctl.verify.engine import sampled_loop
    from compliantctl.verify.scenarios.scenario import Scenario
    spec = _spec(("load_a.inertia", "actuator1.cable_stiffness"), runs=4, seed=61, scenario="lateral-push")
    name = spec.scenarios[0]
    samples = sweep_samples(spec, waist_target.model, 4)
    first = run_scenario(waist_target.model, waist_target.controller, swept_definition(waist_target, name, samples[0]),
                         linear=False).trajectory  # keeps the scenario's inputs
    calls = []
    for method in ("reference", "disturbance"):
        real = getattr(Scenario, method)

        def counting(self, *args, _real=real, _method=method, **kwargs):
            calls.append(_method)
            return _real(self, *args, **kwargs)
        monkeypatch.setattr(Scenario, method, counting)
    kept = [run_scenario(waist_target.model, waist_target.controller, swept_definition(waist_target, name, values),
                         linear=False).trajectory for values in samples]
    assert calls == [], \
        f"later runs of the scenario evaluated its inputs again: {calls}"
    monkeypatch.undo()
    for i, values in enumerate(samples):
        sampled_loop._INPUTS.clear()  # this run computes its inputs afresh: the reference
        fresh = run_scenario(waist_target.model, waist_target.controller,
                             swept_definition(waist_target, name, values), linear=False).trajectory
        assert not _same_trajectory(fresh, kept[i]), f"run {i} differs in {_same_trajectory(fresh, kept[i])}"
    assert not _same_trajectory(first, kept[0]), "the first plant again, the same run"
    loads = [n for n in waist_target.model.disturbance_names if np.any(kept[0][n] != 0)]
    assert loads, "the impact scenario applies a load (the loads' cache is exercised)"


def test_the_dead_zone_inverse_is_the_bisection_on_the_dead_zone():
    # the bisection evaluates z(x) with math.sqrt (was numpy's, per scalar): the same IEEE roots
    from compliantctl.verify.engine.nonlinear_plant import _dead_zone_inverse, dead_zone
    rng = np.random.default_rng(7)
    for _ in range(200):
        h, eps = rng.uniform(1e-5, 1e-2), rng.uniform(1e-7, 1e-3)
        z = float(rng.normal() * 10 ** rng.uniform(-6, 0))
        x = _dead_zone_inverse(z, h, eps)
        lo, hi = 0.0, abs(z) + h + eps  # the reference: the bisection on numpy's dead_zone
        for _ in range(64):
            mid = 0.5 * (lo + hi)
            lo, hi = (mid, hi) if dead_zone(mid, h, eps) < abs(z) else (lo, mid)
        assert x == float(np.copysign(0.5 * (lo + hi), z)), f"z={z!r}, h={h!r}, eps={eps!r}"
        # and it is an inverse: z(x) = z to a few ulps of the bracket
        assert abs(float(dead_zone(x, h, eps)) - z) <= 1e-12 * (abs(z) + h + eps), f"z(x) != z at z={z!r}"
    assert _dead_zone_inverse(0.3, 0.01, 0.0) == pytest.approx(0.31, rel=1e-12), "a sharp corner: |z| + h"


# ---------------------------------------------------------------------- the fast path of a sweep run
def _spec(paths, runs=3, seed=21, scenario="pitch-step"):
    """A Monte Carlo sweep of one scenario over ``paths``, each ±10 % uniform (every run draws a new plant)."""
    from compliantctl.verify.scenarios.sweep_spec import SweepSpec, Uncertainty
    return SweepSpec(method="monte_carlo", runs=runs, seed=seed, min_pass_rate=0.5, scenarios=(scenario,),
                     parameters=tuple(Uncertainty(path=p, distribution="uniform", low=0.9, high=1.1) for p in paths))


def _rebuilt_and_fast(target, spec, name, monkeypatch):
    """Each run of ``spec`` twice: the old path (graph rebuilt, plant caches on) and a sweep's fast path."""
    from compliantctl.verify.engine.sampled_loop import plants_of_their_own
    samples = sweep_samples(spec, target.model, spec.runs)
    assert len({tuple(s.values()) for s in samples}) == len(samples), "every run a new plant"
    monkeypatch.setattr(compiled_run, "REUSE_COMPILED_STEP", False)
    rebuilt = [run_scenario(target.model, target.controller, swept_definition(target, name, v), linear=False)
               for v in samples]
    monkeypatch.setattr(compiled_run, "REUSE_COMPILED_STEP", True)
    with plants_of_their_own():  # as a sweep runs them: in turn, in one process (groups replayed)
        fast = [run_scenario(target.model, target.controller, swept_definition(target, name, v), linear=False)
                for v in samples]
    for i, (old, new) in enumerate(zip(rebuilt, fast)):
        where = f"{[u.path for u in spec.parameters]} run {i}"
        differ = _same_trajectory(old.trajectory, new.trajectory)
        assert not differ, f"{where}: trajectories differ in {differ}"
        assert _every_number(old.metrics) == _every_number(new.metrics), f"{where}: metrics differ"
        assert _every_check(old.verdict) == _every_check(new.verdict), f"{where}: verdicts differ"
    return rebuilt


def _every_number(metrics) -> dict:
    """Every metric by its flat name, each as its repr (a float's repr is its shortest round trip: same bits)."""
    from compliantctl.verify.checks.metrics import metric_values
    values = metric_values(metrics)
    assert len(values) > 20, "the waist and the legs have many metrics"
    return {k: repr(v) for k, v in values.items()}


def _every_check(verdict) -> list:
    """Every check and skipped check of a verdict, fields as reprs."""
    return [tuple(repr(getattr(c, f.name)) for f in dataclasses.fields(c)) for c in verdict.checks + verdict.skipped]


WAIST_PATHS = {
    "load-inertias": ("load_a.inertia", "load_c.inertia"),  # the mass matrix only
    "cable-stiffness": ("actuator1.cable_stiffness",),  # a spring (and the linear part)
    "drive-values": ("actuator1.drive.resistance", "actuator2.drive.motor.static_friction"),  # drive groups only
    "every-group": ("load_b.inertia", "actuator3.cable_stiffness", "actuator2.gear_stiffness",
                    "actuator1.drive.resistance", "actuator3.drive.motor.static_friction",
                    "actuator2.drive.torque_constant"),
}


@pytest.mark.parametrize("paths", list(WAIST_PATHS.values()), ids=list(WAIST_PATHS))
def test_a_waist_sweep_run_on_the_fast_path_equals_the_rebuilt_run_bit_for_bit(waist_target, monkeypatch, paths):
    # the fast path replays the value groups a run's draw leaves unchanged (ParameterPack.group)
    # and skips the plant digests; the reference builds every run's graph and values afresh
    runs = _rebuilt_and_fast(waist_target, _spec(paths), "pitch-step", monkeypatch)
    assert len({tuple(_every_number(r.metrics).items()) for r in runs}) == len(runs), "the drawn plants differ"


def test_a_legs_sweep_run_on_the_fast_path_equals_the_rebuilt_run_bit_for_bit(legs_target, monkeypatch):
    # an ankle's series spring and a knee's motor (drive group): the springs and drives of the
    # other joints are replayed
    spec = _spec(("actuators[r_ankle_pitch].stiffness", "actuators[r_knee].drive.resistance",
                  "actuators[l_hip_roll].drive.rotor_inertia"), runs=2, scenario="stance-hip-push")
    _rebuilt_and_fast(legs_target, spec, "stance-hip-push", monkeypatch)


def _drive_registrations(monkeypatch):
    """Names of the drive values a values-only pass computes (not replays) from here on."""
    import re
    from compliantctl.verify.engine.dynamics import ParameterPack as Pack
    seen = []
    real = Pack.scalar
    own = re.compile(r"drive\d+_(NKt|ipeak|R|Vsup|NKb|L|Fc|vs|cogk|cog)$")  # registered by the drive's own terms

    def counting(self, name, value):
        if not self.symbolic and own.match(name):
            seen.append(name)
        return real(self, name, value)
    monkeypatch.setattr(Pack, "scalar", counting)
    return seen


def test_a_sweep_over_load_inertias_computes_no_drive_value_again(waist_target, monkeypatch):
    # was: every run's values-only pass registered every drive's constants again (~25 per drive)
    spec = _spec(WAIST_PATHS["load-inertias"], runs=1)
    run_sweep(waist_target, spec, executor=SerialExecutor(), progress=False)  # the groups' first build
    seen = _drive_registrations(monkeypatch)
    result = run_sweep(waist_target, replace(spec, seed=spec.seed + 1, runs=3), executor=SerialExecutor(),
                       progress=False)
    assert all(r.worst_check != "error" for r in result.runs), result.summary_text()
    assert seen == [], f"the drives' values were computed again: {sorted(set(seen))}"
    drives = _spec(("actuator2.drive.resistance",), runs=2)
    run_sweep(waist_target, drives, executor=SerialExecutor(), progress=False)
    assert {n for n in seen if n.startswith("drive1_")} >= {"drive1_R", "drive1_NKt"}, \
        "a drawn resistance builds the values of its drive (actuator2's) again"


def test_a_sweep_run_computes_no_digest_of_its_plant(waist_target, monkeypatch):
    # was: three SHA-256 digests of the whole plant per run (model, substeps, prepared run),
    # for caches a sweep never hits (every run draws a new plant)
    from compliantctl.verify.engine import sampled_loop
    digests = []
    real = sampled_loop._fingerprint

    def counting(*objs):
        digests.append(len(objs))
        return real(*objs)
    monkeypatch.setattr(sampled_loop, "_fingerprint", counting)
    result = run_sweep(waist_target, _spec(WAIST_PATHS["cable-stiffness"], runs=3, seed=5), executor=SerialExecutor(),
                       progress=False)
    assert all(r.worst_check != "error" for r in result.runs), result.summary_text()
    assert digests == [], f"{len(digests)} plant digests in a 3-run sweep"
    run_scenario(waist_target.model, waist_target.controller, waist_target.verify.scenario("pitch-step"), linear=False)
    assert digests, "outside a sweep the prepared-run cache still keys its runs by the plant's digest"


def test_file_digest_hashes_a_file_once_and_again_when_it_changes(tmp_path, monkeypatch):
    # was: every legs run read and hashed its URDF again (twice per run with the step's key)
    import hashlib
    import os
    from pathlib import Path as P
    from compliantctl import compile_cache
    urdf = tmp_path / "robot.urdf"
    urdf.write_bytes(b"<robot name='a'/>")
    reads = []
    real = P.read_bytes

    def counting(self):
        if self == urdf:
            reads.append(1)
        return real(self)
    monkeypatch.setattr(P, "read_bytes", counting)
    first = compile_cache.file_digest(urdf)
    assert first == hashlib.sha256(b"<robot name='a'/>").hexdigest(), "SHA-256 of the bytes"
    assert compile_cache.file_digest(urdf) == first and compile_cache.file_digest(str(urdf)) == first
    assert len(reads) <= 2, f"read {len(reads)} times for three digests of one unchanged file"
    urdf.write_bytes(b"<robot name='b'/>")  # same size, new content
    st = urdf.stat()
    os.utime(urdf, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))  # a later modification time, surely
    assert compile_cache.file_digest(urdf) == hashlib.sha256(b"<robot name='b'/>").hexdigest(), \
        "a changed file is hashed again (still verified)"


def test_a_legs_values_pass_reads_its_urdf_once(legs_target, monkeypatch):
    # was: each values-only pass read the URDF's bytes to digest them for the program's key
    from pathlib import Path as P
    from compliantctl.verify.legs.simulation import legs_multibody_split
    plant, _ = _legs_plant(legs_target, monkeypatch)
    urdf = P(plant.model.params.urdf)
    vo = ParameterPack(symbolic=False).ca
    legs_multibody_split(plant, ParameterPack(symbolic=False), vo.SX.sym("x"), vo.SX.sym("u"), vo.SX.sym("d"))
    reads = []
    real = P.read_bytes

    def counting(self):
        if P(self).resolve() == urdf.resolve():
            reads.append(1)
        return real(self)
    monkeypatch.setattr(P, "read_bytes", counting)
    signatures = []
    for _ in range(2):
        pack = ParameterPack(symbolic=False)
        legs_multibody_split(plant, pack, vo.SX.sym("x"), vo.SX.sym("u"), vo.SX.sym("d"))
        signatures.append(pack.signature)
    assert reads == [], f"the URDF was read {len(reads)} times in two values-only passes"
    assert signatures[0] == signatures[1], "the URDF's digest still keys the program"


def test_sweeping_the_stiffness_of_a_tangent_harmonic_drive_is_refused_naming_file_key_value_why(legs_target):
    # was: the sweep ran, each run on the nominal plant (the stiffness is not read), silently
    from compliantctl.errors import ScenarioError
    from compliantctl.plants.changes import ScaleValue
    from compliantctl.verify.engine.sampled_loop import model_digest
    from compliantctl.verify.scenarios.against_model import apply_parameter_changes
    from compliantctl.verify.sweep import check_sweep_parameters
    model = legs_target.model
    knee = next(a for a in model.params.actuators if a.joint == "r_knee")
    assert knee.kind == "harmonic" and knee.tangent_at_equilibrium, "the shipped knee takes its curve's tangent"
    stiffer = apply_parameter_changes(model, (ScaleValue("actuators[r_knee].stiffness", 1.3),), where="test")
    assert model_digest(stiffer) == model_digest(model), "the premise: that stiffness changes no plant"
    ankle = apply_parameter_changes(model, (ScaleValue("actuators[r_ankle_pitch].stiffness", 1.3),), where="test")
    assert model_digest(ankle) != model_digest(model), "a series-elastic ankle's stiffness does change it"
    spec = _spec(("actuators[r_ankle_pitch].stiffness", "actuators[r_knee].stiffness"), scenario="stance-hip-push")
    with pytest.raises(ScenarioError) as err:
        check_sweep_parameters(spec, model, where="designs/legs-verify.toml")
    text = str(err.value)
    for part in ("designs/legs-verify.toml", "[verify.sweep.parameters] 'actuators[r_knee].stiffness'",
                 'distribution = "uniform"', f"{knee.stiffness:.6g}", "tangent_at_equilibrium", "changes no plant"):
        assert part in text, f"{part!r} missing from: {text}"
    with pytest.raises(ScenarioError, match="changes no plant"):
        run_sweep(legs_target, spec, executor=SerialExecutor(), progress=False)  # before any run
    assert check_sweep_parameters(_spec(("actuators[r_ankle_pitch].stiffness",)), model)  # a read one passes


def test_a_sweeps_runs_share_their_scenario_and_a_changed_definition_gets_its_own(waist_target, monkeypatch):
    # the simulated scenario reads every field of the definition but its parameter changes: a
    # sweep's runs (which differ in their changes) build it once; another seed or name, another
    from compliantctl.verify import runner
    from compliantctl.verify.scenarios.scenario import Scenario
    built, simulated = [], []
    real_build, real_simulate = Scenario.from_definition, runner.simulate
    monkeypatch.setattr(Scenario, "from_definition",
                        classmethod(lambda cls, d, model=None: built.append(d.name) or real_build(d, model)))
    monkeypatch.setattr(runner, "simulate", lambda m, c, s, **kw: simulated.append(s) or real_simulate(m, c, s, **kw))
    monkeypatch.setattr(runner, "_LAST_SCENARIO", [])
    spec = _spec(("load_a.inertia",), runs=3)
    run_sweep(waist_target, spec, runs=3, executor=SerialExecutor(), progress=False)
    assert built == ["pitch-step"], f"one scenario for the sweep's three runs, built {built}"
    assert len({id(s) for s in simulated}) == 1 and simulated[0].parameter_changes == ()
    base = swept_definition(waist_target, "pitch-step", {"load_a.inertia": 0.01})
    for other in (replace(base, seed=base.seed + 1), replace(base, name="pitch-step-again")):
        run_scenario(waist_target.model, waist_target.controller, other, linear=False)
        assert (simulated[-1].seed, simulated[-1].name) == (other.seed, other.name), "the changed definition's own"
    assert len(built) == 3, f"each changed definition built its scenario: {built}"
