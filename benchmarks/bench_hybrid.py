"""Benchmark: the multi-step hybrid simulator of the legs (issue 13's speed goal), ratios in one run.

Run with one BLAS thread::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_hybrid.py

The issue's goal: hybrid walking on the 10-joint legs with every actuator effect at least 10×
faster than real time on one core. The walk: the **verified walk** of
designs/ccub-walk-tracking-verify.toml (the whole designs/ccub-walk.toml, 4 steps, from 0.5 s to
9.3 s): the per-joint servo of designs/ccub-walk-tracking.toml sampled at 1 ms with its one-sample
delay on quantised encoders, the drives with their stiffness curves, back-EMF, viscous and
Coulomb friction, the gearbox backlash, the motor cogging, the supply and the current limit
(compliantctl.verify.walking_run; the winding currents as states: docs/hybrid.md), RK4 at
0.5 ms; touchdowns located in the step, impacts, exchanges, every sample's wrenches and the
contact judgement. Only the simulation is timed (``WalkingTrajectory.wall_time`` and
``cpu_time``: not the pattern, its double-support split or the ZMP track). Timed in the same run,
alternately, best of ``--repeats``:

- **compiled**: ``dynamics="compiled"`` — the servo, the drive law and the support mode in one
  generated C chunk of many samples (:mod:`compliantctl.hybrid.compiled_servo`; compiled before
  timing: cached);
- **no loop**: the same with the double-support wrench loop off (the servo before the loop: its
  cost, in the same run);
- **compiled without backlash and cogging**: the same with the scenario's ``backlash`` and
  ``cogging`` switched off (the effects the hybrid simulator had before them: their cost);
- **compiled, quasi-static current**: the same with ``inductance`` switched off (the winding
  currents' states: their cost);
- **python**: ``dynamics="python"`` — the Pinocchio path with the servo and the drive effects in
  Python (``--python-repeats`` runs; slow);
- **MuJoCo** (baseline, rigid actuators): the same URDF with a free-floating pelvis, a box under
  each sole on a floor (μ = 0.8, elliptic cones), each joint a position servo on the rotor's
  reflected inertia (armature J_m, gains K_p = J_m ω², K_d = 2ζ J_m ω, the bearings', motor's and
  back-EMF damping as joint damping) with the pattern's joint torques and K_d θ'_ref as
  feed-forward, ``mj_step`` at the same step (implicitfast), the commands tabulated before
  timing. A benchmark-only scene: :func:`compliantctl.runtime.mjcf_legs.legs_mujoco_model` exports
  the welded single-support legs only.

The PatternPD walk (the continuous PD of docs/hybrid.md, no drive effects) runs compiled as well,
for reference. Each is reported as simulated seconds per second of wall time and of process CPU
time (the machine is shared: CPU time is what one core gives this process), with the load
(``os.getloadavg``) before the timings, and the runs' outcomes.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

# the checkout this file is in, not the one an editable install points at (a worktree measures its own code)
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
import compliantctl
from compliantctl import designer
from compliantctl.hybrid import HybridSettings, PatternPD, pattern_state, planned_lift_offs, simulate_hybrid
from compliantctl.hybrid.compiled_modes import compile_flags
from compliantctl.io.design_file import read_design
from compliantctl.io.gain_file import write_gains
from compliantctl.io.pattern_file import read_pattern
from compliantctl.legs.nonlinear import LegsDynamics
from compliantctl.legs.support import stance_basis, welded_configuration
from compliantctl.verifier import load_target
from compliantctl.verify.scenarios.scenario import HybridOptions
from compliantctl.verify.walking_run import run_walking
from compliantctl.walking.two_stage import generate_pattern

REPO = Path(__file__).resolve().parents[1]
START, END = 0.5, 9.3
BANDWIDTH, DAMPING_RATIO = 2 * np.pi * 20.0, 0.7
#: the scenario's effects without the gearbox backlash and the motor cogging (the hybrid simulator before them)
NO_GAP_NO_COGGING = {"backlash": False, "cogging": False}
#: the scenario's effects with the winding current quasi-static (the hybrid simulator before the current states)
NO_WINDINGS = {"inductance": False}


def hybrid_walk(pattern, params, step, dynamics, end=END):
    i0 = int(np.searchsorted(pattern.time, START))
    return simulate_hybrid(params, pattern_state(pattern, params, START), PatternPD(pattern, params),
                           start_time=START, end_time=end, lift_offs=planned_lift_offs(pattern.time, pattern.phase),
                           world_from_stance=(np.eye(3), pattern.right_foot[i0]),
                           settings=HybridSettings(step=step, dynamics=dynamics))


def verified_target(folder: Path):
    """The gain file of designs/ccub-walk-tracking.toml and the verified walk's scenario, loaded."""
    result = designer.design(read_design(REPO / "designs" / "ccub-walk-tracking.toml"))
    gains = folder / "ccub-walk-tracking-gains.json"
    write_gains(result.gains, gains, "json")
    return load_target(gains, REPO / "designs" / "ccub-walk-tracking-verify.toml")


def verified_walk(target, dynamics, wrench_loop=True, nonlinear=None):
    """The verified walk's simulation: (HybridRun, wall [s], CPU [s]) of the simulation only.

    ``wrench_loop=False``: the same walk with the double-support wrench loop off (the servo of
    before the loop: the before/after of its cost). ``nonlinear``: the scenario's effects switches
    replaced (None: the scenario's own).
    """
    definition = target.verify.scenarios[0]
    if not wrench_loop:
        definition = replace(definition, hybrid={**dict(definition.hybrid), "wrench_bandwidth": 0.0})
    if nonlinear is not None:
        definition = replace(definition, nonlinear=nonlinear)
    _, trajectory = run_walking(target.model, target.controller, definition, dynamics=dynamics)
    return trajectory.hybrid, trajectory.wall_time, trajectory.cpu_time


def mujoco_walk(params, pattern, step):
    """The benchmark's MuJoCo scene (module docstring): (run() -> (pelvis track, soles at the end), steps)."""
    import mujoco
    text = Path(params.urdf).read_text()
    text = re.sub(r"(<robot[^>]*>)", r'\1<mujoco><compiler fusestatic="false" discardvisual="true"/></mujoco>', text,
                  count=1)
    spec = mujoco.MjSpec.from_string(text)
    spec.option.timestep = step
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    for body in spec.bodies:  # massless links between crossed axes: MuJoCo needs some mass on a moving body
        if body.name not in ("world", "r_sole", "l_sole", "imu_mount") and body.mass == 0:
            body.mass, body.inertia, body.explicitinertial = 1e-9, [1e-12] * 3, True
    spec.body("pelvis").add_freejoint()
    friction = [0.8, 0.005, 0.0001]
    spec.worldbody.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0, 0, 1], friction=friction)
    sole = HybridSettings().sole
    half = 0.5 * (np.max(sole.vertices, axis=0) - np.min(sole.vertices, axis=0))
    centre = 0.5 * (np.max(sole.vertices, axis=0) + np.min(sole.vertices, axis=0))
    for frame in (params.support.right_sole, params.support.left_sole):
        spec.body(frame).add_geom(name=f"{frame}_box", type=mujoco.mjtGeom.mjGEOM_BOX, size=[*half, 0.005],
                                  pos=[*centre, 0.005], friction=friction)
    kp = np.array([a.drive.rotor_inertia * BANDWIDTH ** 2 for a in params.actuators])
    kd = np.array([2 * DAMPING_RATIO * a.drive.rotor_inertia * BANDWIDTH for a in params.actuators])
    for a, p, d in zip(params.actuators, kp, kd):
        joint = spec.joint(a.joint)
        joint.armature = a.drive.rotor_inertia
        joint.damping = [a.joint_damping + a.drive.viscous_damping + a.drive.back_emf_damping, 0, 0]
        spec.add_actuator(name=f"{a.joint}_servo", target=a.joint, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gaintype=mujoco.mjtGain.mjGAIN_FIXED, gainprm=[p] + [0] * 9,
                          biastype=mujoco.mjtBias.mjBIAS_AFFINE, biasprm=[0, -p, -d] + [0] * 7)
    for a in params.actuators:
        spec.add_actuator(name=f"{a.joint}_feedforward", target=a.joint, trntype=mujoco.mjtTrn.mjTRN_JOINT,
                          gear=[1, 0, 0, 0, 0, 0])
    model = spec.compile()
    data = mujoco.MjData(model)
    names, n = tuple(params.joint_names), len(params.joint_names)
    x0 = pattern_state(pattern, params, START)
    eng = params.engine()
    q = welded_configuration(eng, x0[:n], params.support.stance_frame)
    v = stance_basis(eng, q, params.support.stance_frame) @ x0[2 * n:3 * n]
    qpos = [model.joint(j).qposadr[0] for j in names]
    dofs = [model.joint(j).dofadr[0] for j in names]
    data.qpos[:3] = q[:3] + pattern.right_foot[int(np.searchsorted(pattern.time, START))]
    data.qpos[3:7] = [q[6], q[3], q[4], q[5]]
    data.qpos[qpos] = x0[:n]
    data.qvel[:3] = eng.pin.Quaternion(q[6], q[3], q[4], q[5]).toRotationMatrix() @ v[:3]
    data.qvel[3:6] = v[3:6]
    data.qvel[dofs] = x0[2 * n:3 * n]
    qpos0, qvel0 = data.qpos.copy(), data.qvel.copy()
    dyn = LegsDynamics(params)
    cols = [tuple(pattern.joint_names).index(j) for j in names]
    th, thd, thm = (np.asarray(a)[:, cols] for a in (pattern.joint_angles, pattern.joint_velocities,
                                                     pattern.motor_angles))
    r = dyn.transmission
    torque = np.array([r.T @ dyn.spring_torques(a, b, c, r @ c) for a, b, c in zip(th, thm, thd)])
    steps = int(round((END - START) / step))
    times = START + step * (np.arange(steps) + 1)

    def table(values):
        return np.column_stack([np.interp(times, pattern.time, values[:, j]) for j in range(n)])
    ctrl = np.hstack([table(th), table(torque) + kd * table(thd)])
    pelvis_id = model.body("pelvis").id
    soles = [model.body(f).id for f in (params.support.right_sole, params.support.left_sole)]

    def run():
        data.qpos[:], data.qvel[:], data.time = qpos0, qvel0, 0.0
        mujoco.mj_forward(model, data)
        pelvis = np.empty((steps, 3))
        for i in range(steps):
            data.ctrl[:] = ctrl[i]
            mujoco.mj_step(model, data)
            pelvis[i] = data.xpos[pelvis_id]
        return pelvis, data.xpos[soles].copy()
    return run, steps


def timed(fn):
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn()
    return out, time.perf_counter() - wall, time.process_time() - cpu


def _outcome(run) -> str:
    return (f"{len(run.touchdowns)} touchdowns at {', '.join(f'{td.time:.4f}' for td in run.touchdowns)} s, "
            f"{len(run.exchanges)} exchanges, fall: {run.fall}, {len(run.events)} contact events")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="runs of the compiled walks and MuJoCo")
    parser.add_argument("--python-repeats", type=int, default=1, help="runs of the Python path (0: skip)")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as folder:
        target = verified_target(Path(folder))
    definition = target.verify.scenarios[0]
    opts = HybridOptions.from_mapping(definition.hybrid, "designs/ccub-walk-tracking-verify.toml: hybrid")
    step, start, simulated = opts.step, opts.start, definition.duration
    if abs(start - START) > 1e-12 or abs(start + simulated - END) > 1e-12:
        raise SystemExit(f"the verified walk runs {start:g} .. {start + simulated:g} s; the MuJoCo scene expects "
                         f"{START:g} .. {END:g} s")
    params = target.model.params
    pattern = definition.walking_pattern
    verified_walk(target, "compiled")  # compile (cached) untimed
    verified_walk(target, "compiled", nonlinear=NO_GAP_NO_COGGING)
    verified_walk(target, "compiled", nonlinear=NO_WINDINGS)
    legs = compliantctl.load_plant(REPO / "plants" / "ccub-legs.toml").params
    pd_pattern = generate_pattern(read_pattern(REPO / "designs" / "ccub-walk.toml"), legs)
    hybrid_walk(pd_pattern, legs, step, "compiled", end=START + 10 * step)
    try:
        mujoco_run, _ = mujoco_walk(params, pattern, step)
    except ImportError:
        mujoco_run = None
    load = os.getloadavg()
    results: dict[str, list] = {}
    outcome = {}
    for i in range(max(args.repeats, args.python_repeats)):  # alternate
        if i < args.repeats:
            outcome["compiled"], *t = verified_walk(target, "compiled")
            results.setdefault("compiled", []).append(t)
            outcome["no_loop"], *t = verified_walk(target, "compiled", wrench_loop=False)
            results.setdefault("no_loop", []).append(t)
            outcome["compiled_before"], *t = verified_walk(target, "compiled", nonlinear=NO_GAP_NO_COGGING)
            results.setdefault("compiled_before", []).append(t)
            outcome["quasi_static"], *t = verified_walk(target, "compiled", nonlinear=NO_WINDINGS)
            results.setdefault("quasi_static", []).append(t)
            outcome["pattern_pd"], *t = timed(lambda: hybrid_walk(pd_pattern, legs, step, "compiled"))
            results.setdefault("pattern_pd", []).append(t)
            if mujoco_run is not None:
                outcome["mujoco"], *t = timed(mujoco_run)
                results.setdefault("mujoco", []).append(t)
        if i < args.python_repeats:
            outcome["python"], *t = verified_walk(target, "python")
            results.setdefault("python", []).append(t)
    best = {k: (min(w for w, _ in v), min(c for _, c in v)) for k, v in results.items()}
    print(f"load average before timing (1, 5, 15 min): {load[0]:.2f}, {load[1]:.2f}, {load[2]:.2f}; "
          f"after: {', '.join(f'{x:.2f}' for x in os.getloadavg())}; RK4 {step * 1e3:g} ms, from {start:g} s, "
          f"{simulated:.1f} s simulated; the chunks' C compiled with {' '.join(compile_flags())}")
    for name, label in (("compiled", "verified walk, compiled (servo + drive law in C; wrench loop in Python)"),
                        ("no_loop", "the same without the double-support wrench loop (before)"),
                        ("compiled_before", "verified walk, compiled, without backlash and cogging"),
                        ("quasi_static", "verified walk, compiled, the winding current quasi-static (inductance off)"),
                        ("python", "verified walk, Python path (Pinocchio, servo and drive effects in Python)"),
                        ("pattern_pd", "PatternPD walk, compiled (no drive effects)")):
        if name not in best:
            continue
        run, (wall, cpu) = outcome[name], best[name]
        print(f"{label}: {wall:.2f} s wall ({cpu:.2f} s CPU) -> {simulated / wall:.2f}x real time by wall, "
              f"{simulated / cpu:.2f}x by CPU; {_outcome(run)}")
    if "compiled" in best:
        wall, cpu = best["compiled"]
        print(f"the issue's goal, hybrid walking with every actuator effect at least 10x real time on one core: "
              f"{simulated / cpu:.2f}x by CPU, {simulated / wall:.2f}x by wall "
              f"({'met' if simulated / cpu >= 10 else 'not met'} by CPU)")
    if "compiled_before" in best:
        print(f"the backlash and the cogging cost: compiled with / without them {best['compiled'][0] / best['compiled_before'][0]:.2f} "
              f"by wall, {best['compiled'][1] / best['compiled_before'][1]:.2f} by CPU")
    if "quasi_static" in best:
        print(f"the winding currents cost: compiled with / without them {best['compiled'][0] / best['quasi_static'][0]:.2f} "
              f"by wall, {best['compiled'][1] / best['quasi_static'][1]:.2f} by CPU")
    if "python" in best:
        print(f"compiled / python: {best['python'][0] / best['compiled'][0]:.0f}x by wall, "
              f"{best['python'][1] / best['compiled'][1]:.0f}x by CPU")
        a, b = outcome["compiled"], outcome["python"]
        if a.time.shape == b.time.shape:
            print(f"  same walk: |Δθ| ≤ {np.abs(a.theta - b.theta).max():.1e} rad, "
                  f"|Δθ'| ≤ {np.abs(a.theta_dot - b.theta_dot).max():.1e} rad/s, touchdowns within "
                  f"{max(abs(x.time - y.time) for x, y in zip(a.touchdowns, b.touchdowns)):.1e} s")
    if mujoco_run is not None:
        (pelvis, soles), (wall, cpu) = outcome["mujoco"], best["mujoco"]
        print(f"baseline, MuJoCo (rigid actuators, position servos) at {step * 1e3:g} ms: {wall:.2f} s wall "
              f"({cpu:.2f} s CPU) -> {simulated / wall:.1f}x real time by wall, {simulated / cpu:.1f}x by CPU; "
              f"pelvis {pelvis[:, 2].min():.3f}-{pelvis[:, 2].max():.3f} m high, ends {pelvis[-1, 0]:.3f} m ahead; "
              f"soles end at {np.round(soles[:, :2], 4).tolist()} m (planned {pattern.right_foot[-1][:2].tolist()}, "
              f"{pattern.left_foot[-1][:2].tolist()})")
        print(f"verified walk compiled / MuJoCo: {best['mujoco'][0] / best['compiled'][0]:.2f} by wall, "
              f"{best['mujoco'][1] / best['compiled'][1]:.2f} by CPU (> 1: the hybrid simulator is faster)")


if __name__ == "__main__":
    main()
