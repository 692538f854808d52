"""The hybrid simulator's compiled modes (compliantctl.hybrid.compiled_modes) against the Python path.

- Each mode's generated functions against Pinocchio (a second rigid-body library): the rates
  against ``LegsDynamics.accelerations`` (the closure projection in double support), the soles'
  wrenches against ``hybrid.wrenches`` (RNEA and the Jacobians), the positions and the guard
  against Pinocchio's forward kinematics, at states off the equilibrium.
- CasADi's virtual machine (no compiler) gives the compiled C's numbers; a chunk of steps gives
  what the same steps one by one give.
- PatternPD's affine law is the controller itself.
- The same walk, compiled (chunks of steps with the PD's law in the stages) and on the Python
  path: joint angles and rates, touchdown times, exchange states and contact events agree to
  round-off; a held-command controller's chunks stop for the early lift-off on tension as the
  Python path does.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

pin = pytest.importorskip("pinocchio")
pytest.importorskip("adam.casadi")

import compliantctl  # noqa: E402
from compliantctl.errors import ParameterError  # noqa: E402
from compliantctl.hybrid import HybridSettings, LiftOff, PatternPD, pattern_state, planned_lift_offs, \
    simulate_hybrid  # noqa: E402
from compliantctl.hybrid.compiled_modes import mode_functions  # noqa: E402
from compliantctl.hybrid.wrenches import full_acceleration, sole_wrenches  # noqa: E402
from compliantctl.io.pattern_file import read_pattern  # noqa: E402
from compliantctl.legs.hybrid_events import touchdown_guard  # noqa: E402
from compliantctl.legs.nonlinear import LegsDynamics  # noqa: E402
from compliantctl.legs.support import Support, welded_configuration  # noqa: E402
from compliantctl.walking.two_stage import generate_pattern  # noqa: E402

from conftest import REPO  # noqa: E402
from hybrid_scenes import single_support_drop  # noqa: E402

LEGS = REPO / "plants" / "ccub-legs.toml"
WALK = REPO / "designs" / "ccub-walk.toml"
CORNERS = np.column_stack([HybridSettings().sole.vertices, np.zeros(4)])


@pytest.fixture(scope="module")
def params():
    return compliantctl.load_plant(LEGS).params


def _state(params, rng):
    op = params.operating_point()
    n = len(params.joint_names)
    scale = np.concatenate([np.full(2 * n, 2e-2), np.full(2 * n, 0.5)])
    return np.concatenate([op.joint_angles, op.motor_angles, np.zeros(2 * n)]) + scale * rng.standard_normal(4 * n)


@pytest.mark.parametrize("double, electrical", [(False, "voltage"), (True, "voltage"), (False, "torque")])
def test_mode_functions_match_pinocchio(params, double, electrical):
    params = replace(params, electrical=electrical)
    fast = mode_functions(params, double, CORNERS)
    dyn_params = params if not double else replace(params, support=Support(mode="double", right_sole="r_sole",
                                                                           left_sole="l_sole"),
                                                   independent=None, saved_operating_point=None)
    dyn = LegsDynamics(dyn_params)
    eng, n = dyn.engine, dyn.n
    at = fast.layout
    rng = np.random.default_rng(7)
    for _ in range(3):
        x, u = _state(params, rng), rng.standard_normal(n)
        th, thm, thd, thmd = np.split(x, 4)
        thdd, thmdd = dyn.accelerations(th, thm, thd, thmd, u)
        f = fast.rate(x, u)
        assert np.array_equal(f[:2 * n], x[2 * n:])
        assert np.abs(f[2 * n:3 * n] - thdd).max() < 1e-10 * np.abs(thdd).max(), "joint accelerations"
        assert np.abs(f[3 * n:] - thmdd).max() < 1e-10 * np.abs(thmdd).max(), "motor accelerations"
        sample = fast.sample(x, u)
        spring = dyn.spring_torques(th, thm, thd, thmd)
        assert np.abs(sample[at["spring"]] - spring).max() < 1e-12 * np.abs(spring).max()
        q = welded_configuration(eng, th, "r_sole")
        tau = dyn.transmission.T @ spring - np.array([a.joint_damping for a in params.actuators]) * thd
        v, a = full_acceleration(eng, q, thd, thdd, "r_sole")
        holding = ("r_sole", "l_sole") if double else ("r_sole",)
        expected = [np.concatenate([w.force, w.moment]) for w in sole_wrenches(eng, q, v, a, tau, holding)]
        got = [sample[at["stance_wrench"]]] + ([sample[at["other_wrench"]]] if double else [])
        for e, g in zip(expected, got):
            assert np.abs(g - e).max() < 1e-9 * np.abs(e).max(), f"wrench {g} against Pinocchio's {e}"
        for key, frame in (("pelvis", "pelvis"), ("stance_sole", "r_sole"), ("other_sole", "l_sole")):
            assert np.abs(sample[at[key]] - eng.frame_placement(q, frame)[1]).max() < 1e-12, key
        if not double:
            g = touchdown_guard(params, CORNERS)(x)
            assert fast.guard(x) == pytest.approx(g, abs=1e-12)
            assert sample[at["guard"]][0] == pytest.approx(g, abs=1e-12)


def test_virtual_machine_and_chunks_match_the_compiled_steps(params):
    compiled = mode_functions(params, False, CORNERS)
    if not compiled.compiled:
        pytest.skip("no C compiler: the VM is the only path")
    vm = mode_functions(params, False, CORNERS, compile_c=False)
    assert not vm.compiled
    n = len(params.joint_names)
    rng = np.random.default_rng(3)
    x, u = _state(params, rng), rng.standard_normal(n)
    assert np.abs(vm.rate(x, u) - compiled.rate(x, u)).max() < 1e-9
    gain = 0.1 * rng.standard_normal((n, 4 * n))
    piece = (0.0, 0.004, rng.standard_normal(n), rng.standard_normal(n))
    later = (0.004, 0.008, piece[3], rng.standard_normal(n))
    law = ([0.004, 0.008], [piece, later, later], gain)
    h, f = 5e-4, compiled.rate(x, piece[2] + gain @ x)
    xs, fs, us, samples = compiled.chunk(x, f, 0.0, 0, 0.0, h, law, 13)
    xv, fv, uv, sv = vm.chunk(x, f, 0.0, 0, 0.0, h, law, 13)
    assert np.abs(xv - xs).max() < 1e-9 and np.abs(sv - samples).max() < 1e-6

    def offset(time):  # the law by hand: piece by piece, linear in time
        p = piece if time < 0.004 else later
        return p[2] + min(max((time - p[0]) / (p[1] - p[0]), 0.0), 1.0) * (p[3] - p[2])
    xk, fk, t = x, f, 0.0
    for k in range(13):
        t1 = (k + 1) * h
        step = t1 - t
        xk, fk, uk, sk = compiled.step(xk, fk, tuple((offset(tt), gain) for tt in (t + step / 2, t + step, t1)), step)
        t = t1
        assert np.abs(xk - xs[k]).max() < 1e-12 and np.abs(uk - us[k]).max() < 1e-9, f"step {k}"
    # the chunk crossed the switch at 4 ms (steps 8 on): the second piece was used
    assert np.abs(us[-1] - (offset(13 * h) + gain @ xs[-1])).max() < 1e-9


@pytest.fixture(scope="module")
def pattern(params):
    return generate_pattern(read_pattern(WALK), params)


def test_pattern_pd_affine_segment_is_the_controller(params, pattern):
    pd = PatternPD(pattern, params)
    rng = np.random.default_rng(5)
    times = np.concatenate([rng.uniform(-0.1, pattern.time[-1] + 0.1, 20), pattern.time[[0, 1, 200, -2, -1]]])
    for time in times:
        until, s0, s1, a_lo, a_hi, gain = pd.affine_segment(float(time))
        assert until > time
        x = _state(params, rng)
        last = [np.nextafter(until, -np.inf)] if np.isfinite(until) else []
        for tau in [time, 0.5 * (time + min(until, time + 1.0))] + last:
            frac = min(max((tau - s0) / (s1 - s0), 0.0), 1.0)
            law = a_lo + frac * (a_hi - a_lo) + gain @ x
            command = pd(float(tau), x)
            assert np.abs(law - command).max() < 1e-11 * max(1.0, np.abs(command).max()), (time, tau)


def _walk(params, pattern, dynamics, start, end, step=5e-4):
    i0 = int(np.searchsorted(pattern.time, start))
    return simulate_hybrid(params, pattern_state(pattern, params, start), PatternPD(pattern, params),
                           start_time=start, end_time=end, lift_offs=planned_lift_offs(pattern.time, pattern.phase),
                           world_from_stance=(np.eye(3), pattern.right_foot[i0]),
                           settings=HybridSettings(step=step, dynamics=dynamics))


def _same_run(a, b, *, angle, rate, instant):
    assert [(p.phase, p.stance) for p in a.phases] == [(p.phase, p.stance) for p in b.phases]
    assert a.time.shape == b.time.shape, "the same samples (events split the same steps)"
    assert np.abs(a.time - b.time).max() < instant
    assert np.abs(a.theta - b.theta).max() < angle and np.abs(a.theta_m - b.theta_m).max() < angle
    assert np.abs(a.theta_dot - b.theta_dot).max() < rate and np.abs(a.theta_m_dot - b.theta_m_dot).max() < rate
    for x, y in zip(a.touchdowns, b.touchdowns):
        assert x.sole == y.sole and abs(x.time - y.time) < instant
        assert np.abs(x.state_after - y.state_after).max() < rate
    assert len(a.touchdowns) == len(b.touchdowns) and len(a.exchanges) == len(b.exchanges)
    for x, y in zip(a.exchanges, b.exchanges):
        assert abs(x.time - y.time) < instant
        assert np.abs(x.state_after - y.state_after).max() < rate, "exchange state"
    assert [(e.body, e.kind) for e in a.events] == [(e.body, e.kind) for e in b.events]
    assert max((abs(x.time - y.time) for x, y in zip(a.events, b.events)), default=0.0) < 1e3 * instant
    for name in ("right_force", "left_force"):
        fa, fb = getattr(a, name), getattr(b, name)
        assert np.array_equal(np.isnan(fa), np.isnan(fb))
        assert np.nanmax(np.abs(fa - fb)) < 1e-5, name


def test_compiled_walk_is_the_python_walk(params, pattern):
    """From the first lift-off (1.3 s) through the touchdown (2.48 s) and the exchange (2.8 s) into
    single support on the left sole: the compiled chunks with the PD's law evaluated in the RK4
    stages and the Pinocchio path agree to round-off (measured 7e-11 rad, 7e-10 rad/s, 8e-11 s)."""
    compiled = _walk(params, pattern, "compiled", 1.25, 2.9)
    python = _walk(params, pattern, "python", 1.25, 2.9)
    assert [p.phase for p in compiled.phases] == ["double", "single_right", "double", "single_left"]
    _same_run(compiled, python, angle=1e-9, rate=1e-8, instant=1e-9)


class HeldCommand:
    """A constant command that offers its (trivial) affine law: the simulator chunks its steps."""

    def __init__(self, command, n):
        self.command, self.gain = np.asarray(command, dtype=float), np.zeros((n, 4 * n))

    def __call__(self, time, state):
        return self.command

    def affine_segment(self, time):
        return np.inf, time, time + 1.0, self.command, self.command, self.gain


class SampledHold(HeldCommand):
    """As a sampled controller: its command known only until its next sample (every 1.3 ms), the
    segments after it not yet (None): the chunks end at each sample instant."""

    period = 1.3e-3

    asked = None
    chunked = 0

    def affine_segment(self, time):
        if time == self.asked:
            return None  # the segment after the one just given: not known before its sample
        until = (np.floor(time / self.period) + 1) * self.period
        self.asked, self.chunked = until, self.chunked + 1
        return until, time, until, self.command, self.command, self.gain


@pytest.mark.parametrize("controller", [HeldCommand, SampledHold])
def test_held_command_chunks_stop_for_an_early_lift_off_as_the_python_path(drop, controller):
    """The landing rocks the legs so that the right sole pulls before its planned lift-off: the
    chunks must stop at the first sample with tension, as the step-by-step Python path does."""
    params, x0, command = drop
    runs, controllers = {}, {}
    for dynamics in ("compiled", "python"):
        controllers[dynamics] = controller(command, len(x0) // 4)
        runs[dynamics] = simulate_hybrid(params, x0, controllers[dynamics], start_time=0.0, end_time=0.02,
                                         initial_double=False, lift_offs=(LiftOff(0.018, "right"),),
                                         settings=HybridSettings(step=4e-4, arm_height=1e-3, load_window=0.005,
                                                                 early_lift_off=0.01, dynamics=dynamics))
    compiled, python = runs["compiled"], runs["python"]
    assert compiled.exchanges[0].time < 0.018, "the lift-off came early"
    assert controller is HeldCommand or controllers["compiled"].chunked > 10, "the law was asked for"
    _same_run(compiled, python, angle=1e-10, rate=1e-8, instant=1e-12)


@pytest.fixture(scope="module")
def drop():
    """As tests/test_hybrid_walk.py: single support on the right sole, the left sole 3 mm up coming
    down at 0.3 m/s, the holding commands."""
    return single_support_drop()


def test_bad_dynamics_setting_is_a_named_error():
    with pytest.raises(ParameterError, match="hybrid dynamics.*'auto', 'compiled' or 'python'.*'fast'"):
        HybridSettings(dynamics="fast")



# ---------------------------------------------------------------------- the verified walk's servo in C
VERIFIED_SCENARIO = """schema = "compliantctl-verify/1"
design = "{design}"
[verify]
duration = "1.65 s"
seed = 5
nonlinear = "all"
trajectory = "{walk}"
[verify.hybrid]
simulator = "hybrid"
step = "{step}"
start = "1.25 s"
wrench_bandwidth = "2.5 Hz"
wrench_period = "32 ms"
light_sole_wrench_bandwidth = "10 Hz"
[verify.sensors]
quantization = false
angle_noise_std = 1e-5
[verify.spec]
stable = false
friction_coefficient = 0.8
[[verify.scenario]]
name = "step"
"""


@pytest.fixture(scope="module")
def verified(tmp_path_factory):
    """The verified walk's servo (designs/ccub-walk-tracking.toml, sampled at 1 ms with its delay,
    noisy encoders, every drive effect) from 1.25 s through the lift-off, the touchdown and the
    exchange: the target, and the scenario at the walk's step and at half of it.

    The encoders are not quantised here: a count boundary is a discontinuity, and a reading within
    round-off of one rounds either way (on the whole walk one does, at 4.621 s: 3e-11 rad from the
    boundary, the two paths 5e-10 rad apart; from there the walks differ by that count's effect).
    The quantisation in C is checked against the servo's own update in
    test_servo_chunk_is_the_servo_update_between_held_chunks (the same states in: no such flip)."""
    from compliantctl import designer
    from compliantctl.io.design_file import read_design
    from compliantctl.io.gain_file import write_gains
    from compliantctl.verifier import load_target
    folder = tmp_path_factory.mktemp("verified")
    grid, designer.GRID_POINTS = designer.GRID_POINTS, 60   # the margins' grid only: the controller is the same
    try:
        result = designer.design(read_design(REPO / "designs" / "ccub-walk-tracking.toml"))
    finally:
        designer.GRID_POINTS = grid
    gains = folder / "gains.json"
    write_gains(result.gains, gains, "json")
    targets = {}
    for step in ("0.5 ms", "0.25 ms"):
        scenario = folder / f"walk-{step.split()[0]}.toml"
        scenario.write_text(VERIFIED_SCENARIO.format(design=(REPO / "designs" / "ccub-walk-tracking.toml").as_posix(),
                                                     walk=WALK.as_posix(), step=step))
        targets[step] = load_target(gains, scenario)
    return targets


def _verified_walk(target, dynamics, monkeypatch=None, corrections=None):
    from compliantctl.verify.walking_run import JointServo, run_walking
    calls = []
    if monkeypatch is not None:
        update = JointServo.update
        monkeypatch.setattr(JointServo, "update", lambda self, time, state: calls.append(time) or update(self, time,
                                                                                                          state))
        observe = JointServo.observe_wrenches

        def spy(self, time, double, right, left):
            observe(self, time, double, right, left)
            corrections.append((time, double, self.wrench_correction(time + self.wrench_sample_time)[1].copy()))
        monkeypatch.setattr(JointServo, "observe_wrenches", spy)
    _, trajectory = run_walking(target.model, target.controller, target.verify.scenarios[0], dynamics=dynamics)
    return trajectory.hybrid, len(calls)


def test_verified_walk_servo_in_c_is_the_python_walk(verified, monkeypatch):
    """The sampled per-joint servo and every drive effect inside the compiled chunks (many samples
    per call: the servo's ``update`` runs in Python only where the chunks hand over) give the walk of
    the Pinocchio path with the servo and the drive effects in Python — with the double-support
    wrench loop (``observe_wrenches`` every 32 ms on the recorded sole wrenches: the compiled
    sample's and Pinocchio's, and every 8 ms where the light-sole loop asks, its
    ``next_wrench_instant``) moving the servo's references and feed-forward in both.

    The tolerances come from the integrator's error: the walk at half the step differs from the
    walk at the step by what RK4 gets wrong (measured 5e-4 rad, 0.08 rad/s, the touchdown 0.5 ms);
    the two paths evaluate the same equations (adam and Pinocchio, C and numpy), so they must agree
    a million times closer than that (measured 1e-13 rad, 1e-10 rad/s, 2e-14 s), at the same
    touchdown, exchange and contact-event times; the commands within the servo's largest gain
    times the angle tolerance (measured 2e-10 V)."""
    corrections = []
    compiled, updates = _verified_walk(verified["0.5 ms"], "compiled", monkeypatch, corrections)
    python, _ = _verified_walk(verified["0.5 ms"], "python")
    # the double-support wrench loop acted (its 32 ms instants, the compiled chunks cut there), in
    # double support only, and nothing of it is left in single support
    assert len(corrections) >= round((compiled.time[-1] - compiled.time[0]) / 0.032) - 1
    # the light-sole loop's 8 ms instants only where a sole carries under 20 % of the plan (the chunks
    # are cut there only): some gaps of 8 ms, far fewer calls than every 8 ms
    # (the spy stays on for the Python walk: its calls follow the compiled walk's in the list)
    instants = np.array([c[0] for c in corrections])
    first = instants[:int(np.argmax(np.diff(instants) < 0)) + 1] if np.any(np.diff(instants) < 0) else instants
    gaps = np.round(np.diff(first) / 0.008).astype(int)
    assert set(gaps) <= {1, 2, 3, 4} and np.sum(gaps == 1) > 10, gaps
    assert len(first) < 0.5 * (compiled.time[-1] - compiled.time[0]) / 0.008
    assert np.array_equal(first, instants[len(first):2 * len(first)]), "the Python walk's instants are the same"
    acting = [np.abs(ff).max() for _, double, ff in corrections if double]
    assert max(acting) > 1e-3, "the loop moved the feed-forward [V]"
    # nothing left in single support once the light-sole loop's release (32 ms after the lift-off) is over
    lifted = [p.start for p in compiled.phases if p.phase != "double"]
    settled = [ff for t, double, ff in corrections[:len(first)] if not double
               and t - max(s for s in lifted if s <= t + 1e-12) > 0.032 + 1e-9]
    assert settled and all(np.abs(ff).max() == 0 for ff in settled)
    halved, _ = _verified_walk(verified["0.25 ms"], "compiled")
    assert [p.phase for p in compiled.phases] == ["double", "single_right", "double", "single_left"]
    samples = round((compiled.time[-1] - compiled.time[0]) / 1e-3)
    assert updates < 0.05 * samples, f"{updates} updates in Python of {samples} samples: the servo runs in C"
    on_grid = np.isin(np.round(compiled.time / 5e-4), np.round(halved.time / 5e-4)) & \
        (np.abs(compiled.time / 5e-4 - np.round(compiled.time / 5e-4)) < 1e-6)
    grid = compiled.time[on_grid]
    coarse = np.searchsorted(compiled.time, grid, side="right") - 1  # the later sample of an instant
    fine = np.searchsorted(halved.time, grid, side="right") - 1
    rk4_angle = np.abs(compiled.theta[coarse] - halved.theta[fine]).max()
    rk4_rate = np.abs(compiled.theta_dot[coarse] - halved.theta_dot[fine]).max()
    rk4_instant = abs(compiled.touchdowns[0].time - halved.touchdowns[0].time)
    assert rk4_angle > 1e-7 and rk4_instant > 1e-7, "the step halving shows RK4's error"
    _same_run(compiled, python, angle=1e-6 * rk4_angle, rate=1e-6 * rk4_rate, instant=1e-6 * rk4_instant)
    gain = np.abs(verified["0.5 ms"].controller.D).max()  # [V/rad]
    assert np.abs(compiled.commands - python.commands).max() < gain * 1e-6 * rk4_angle


def test_servo_chunk_is_the_servo_update_between_held_chunks(verified):
    """One compiled servo chunk over four samples against the same steps one sample at a time: a held
    chunk (the command through the drive law) and the servo's own ``update`` in Python between them."""
    from compliantctl.hybrid.compiled_servo import servo_constants, servo_functions
    from compliantctl.verify.hybrid_drives import drive_effects
    from compliantctl.verify.scenarios.scenario import NonlinearOptions, SensorOptions
    from compliantctl.verify.walking_run import JointServo
    target = verified["0.5 ms"]
    model, definition = target.model, target.verify.scenarios[0]
    params = model.params
    n = len(params.joint_names)
    pattern = definition.walking_pattern
    servo = JointServo(target.controller, model, pattern, SensorOptions.from_mapping(definition.sensors, "sensors"), 5,
                       100)
    twin = JointServo(target.controller, model, pattern, SensorOptions.from_mapping(definition.sensors, "sensors"), 5,
                      100)
    law = drive_effects(model, NonlinearOptions.from_mapping(definition.nonlinear, "nonlinear"), 5e-4).law_parameters
    x0 = pattern_state(pattern, params, 1.25)
    x0[3 * n:] += 0.3   # the motors moving: the Coulomb friction and back-EMF act
    h, t0 = 5e-4, 1.25
    u0 = servo.update(t0, x0)
    twin.update(t0, x0)
    linear = servo.linear_servo()
    fast = servo_functions(params, True, CORNERS, linear.A.shape[0], len(linear.rows))
    held = mode_functions(params, True, CORNERS)
    slots = np.arange(n)
    columns = np.arange(4 * n)
    steps = 8
    index = 1 + np.arange(steps)
    flags = (index % 2 == 0).astype(float)
    noise, refs, ff = servo.servo_signals(t0 + index[flags > 0] * h)
    step_noise, step_refs, step_ff = (np.zeros((steps, a.shape[1])) for a in (noise, refs, ff))
    step_noise[flags > 0], step_refs[flags > 0], step_ff[flags > 0] = noise, refs, ff
    z, p = servo.servo_state()
    xs, fs, us, samples, zs, ps = fast.chunk(x0, t0, 0, t0, h, u0, law, (z, p), servo_constants(linear, slots, columns),
                                             flags, step_noise, step_refs, step_ff)
    if fast.compiled:  # CasADi's virtual machine (no compiler) computes the same chunk
        vm = servo_functions(params, True, CORNERS, linear.A.shape[0], len(linear.rows), compile_c=False)
        out = vm.chunk(x0, t0, 0, t0, h, u0, law, (z, p), servo_constants(linear, slots, columns), flags, step_noise,
                       step_refs, step_ff)
        assert np.abs(out[0] - xs).max() < 1e-12 * np.abs(xs).max() and np.abs(out[2] - us).max() < 1e-9
    x, u = x0, u0
    for j in range(0, steps, 2):
        xh, fh, sh = held.held_chunk(x, t0 + j * h, j, t0, h, u, law, 2)
        assert np.abs(xh - xs[j:j + 2]).max() < 1e-12 * np.abs(xh).max(), f"steps {j}, {j + 1}"
        assert np.abs(sh - samples[j:j + 2]).max() < 1e-9 * np.abs(sh).max()
        x = xh[-1]
        u = twin.update(t0 + (j + 2) * h, x)
        assert np.abs(us[j + 1] - u).max() < 1e-9 * np.abs(u).max(), f"the update at step {j + 1}"
        assert np.array_equal(us[j], us[j - 1] if j else u0), "no update between samples"
        z_twin, p_twin = twin.servo_state()
        assert np.abs(zs[j + 1] - z_twin).max() <= 1e-9 * max(np.abs(z_twin).max(), 1e-12)
        assert np.abs(ps[j + 1] - p_twin).max() <= 1e-9 * np.abs(p_twin).max()
    assert np.abs(fs[-1] - held.rate(xs[-1], drive_effects(model, NonlinearOptions.from_mapping(
        definition.nonlinear, "nonlinear"), 5e-4)(us[-1], xs[-1][3 * n:]))).max() < 1e-9 * np.abs(fs[-1]).max(), \
        "the rate after the update is the new command's"


def test_drive_law_identity_and_the_motor_equation():
    """hybrid.drive_law: its identity parameters give the commands back exactly; with a supply, a
    current limit and friction, V_eq through the legs' voltage drive (N K_t / R_m V − N² K_t K_b / R_m θm')
    gives T_m = N K_t i − F_c tanh(θm'/v_s) computed by hand with the limits."""
    from compliantctl.hybrid.drive_law import equivalent_commands, identity_parameters, motor_torques
    rng = np.random.default_rng(11)
    u, w = 30 * rng.standard_normal(6), 50 * rng.standard_normal(6)
    for torque_drive in (False, True):
        assert np.array_equal(equivalent_commands(u, w, identity_parameters(6), torque_drive=torque_drive), u)
    v_sup, i_pk, kt, kb, r, fc, vs = 24.0, 2.0, 0.8, 0.7, 3.0, 0.4, 0.05
    parameters = [np.full(6, value) for value in (v_sup, i_pk, kt, kb, r, fc, vs)]
    volts = equivalent_commands(u, w, parameters, torque_drive=False)
    by_hand = []
    for uj, wj in zip(u, w):
        va = max(-v_sup, min(v_sup, uj))
        i = max(-i_pk, min(i_pk, (va - kb * wj) / r))
        by_hand.append(kt * i - fc * np.tanh(wj / vs))
    assert np.allclose(kt / r * volts - kt / r * kb * w, by_hand, rtol=1e-12, atol=1e-12)
    assert np.allclose(motor_torques(u, w, parameters, torque_drive=False), by_hand, rtol=1e-12, atol=1e-12)
    assert np.any(np.abs(u) > v_sup) and np.any(np.abs(np.array(by_hand) + fc * np.tanh(w / vs)) >= kt * i_pk - 1e-12)


def test_contact_events_are_the_judgement_of_every_sample(verified):
    """The run's contact events skip the samples inside runs of equal, certain conditions (the
    screen's ``keep``); judged instead on every sample of each stretch a sole holds by the contact
    room's welded_contact_events, the events are the same, to the bit."""
    from compliantctl.contact import welded_contact_events
    run, _ = _verified_walk(verified["0.5 ms"], "compiled")
    sole = HybridSettings().sole
    expected = []
    for side, frame in (("right", "r_sole"), ("left", "l_sole")):
        force, moment = getattr(run, f"{side}_force"), getattr(run, f"{side}_moment")
        holds = np.isfinite(force[:, 2])
        edges = np.flatnonzero(np.diff(np.concatenate([[0], holds.astype(int), [0]])))
        for i, j in zip(edges[::2], edges[1::2]):
            idx = np.arange(i, j)
            idx = idx[np.append(np.diff(run.time[idx]) > 0, True)]  # an instant twice: the later sample
            named = replace(sole, name=frame)     # the run's events name the foot's sole
            expected.extend(welded_contact_events(run.time[idx], force[idx], moment[idx], named, 0.8, body=frame))
    expected.sort(key=lambda e: e.time)
    assert len(expected) > 3, "the walk's double supports squeeze the soles: events to find"
    assert [(e.time, e.body, e.kind, e.cause) for e in run.events] == \
        [(e.time, e.body, e.kind, e.cause) for e in expected]
