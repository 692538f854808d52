"""Benchmark: the multi-step hybrid simulator of the legs (issue 13's speed goal), ratios in one run.

Run with one BLAS thread::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_hybrid.py

The issue's goal: hybrid walking on the 10-joint legs with every actuator effect at least 10×
faster than real time on one core. Timed in the same run, best of ``--repeats``:

- the hybrid walk: 2 steps of designs/ccub-walk.toml (0.3 s standing either side), from 0.5 s
  to 3.6 s of the pattern, RK4 at ``--step`` (touchdowns, impacts, exchange, wrench judgement);
- baseline 1, the bare dynamics: the same RK4 step of ``LegsDynamics`` in single support with
  constant commands (no controller, no recording, no events): the cost of the model alone;
- baseline 2, MuJoCo: ``mj_step`` of the same legs exported by
  :func:`compliantctl.runtime.mjcf_legs.legs_mujoco_model` (single support welded, the drives'
  tangent springs as tendons, rotors as armature, sole boxes) at its own timestep, commands
  held: a compiled engine's cost for the same bodies and drives.

Each is reported as simulated seconds per wall second (> 1: faster than real time).
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

import numpy as np

import compliantctl
from compliantctl.hybrid import HybridSettings, PatternPD, pattern_state, planned_lift_offs, simulate_hybrid
from compliantctl.io.pattern_file import read_pattern
from compliantctl.legs.nonlinear import LegsDynamics
from compliantctl.walking.two_stage import generate_pattern

REPO = Path(__file__).resolve().parents[1]


def walk_pattern(params):
    spec = read_pattern(REPO / "designs" / "ccub-walk.toml")
    spec = dataclasses.replace(spec, motion=dataclasses.replace(spec.motion, steps=2, start_standing=0.3,
                                                                stop_standing=0.3))
    return generate_pattern(spec, params)


def hybrid_walk(pattern, params, step, start=0.5, end=3.6):
    i0 = int(np.searchsorted(pattern.time, start))
    return simulate_hybrid(params, pattern_state(pattern, params, start), PatternPD(pattern, params),
                           start_time=start, end_time=end, lift_offs=planned_lift_offs(pattern.time, pattern.phase),
                           world_from_stance=(np.eye(3), pattern.right_foot[i0]), settings=HybridSettings(step=step))


def bare_rk4(params, x0, command, step, steps):
    dyn, n = LegsDynamics(params), len(params.joint_names)

    def rate(x):
        thdd, thmdd = dyn.accelerations(x[:n], x[n:2 * n], x[2 * n:3 * n], x[3 * n:], command)
        return np.concatenate([x[2 * n:], thdd, thmdd])

    x = x0
    for _ in range(steps):
        k1 = rate(x)
        k2 = rate(x + step / 2 * k1)
        k3 = rate(x + step / 2 * k2)
        k4 = rate(x + step * k3)
        x = x + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return x


def best(fn, repeats):
    out = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        out.append(time.perf_counter() - t)
    return min(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--step", type=float, default=5e-4, help="RK4 step [s] (default 0.5 ms)")
    parser.add_argument("--repeats", type=int, default=2)
    args = parser.parse_args()
    model = compliantctl.load_plant(REPO / "plants" / "ccub-legs.toml")
    params = model.params
    pattern = walk_pattern(params)
    run = hybrid_walk(pattern, params, args.step)
    simulated = float(run.time[-1] - run.time[0])
    print(f"hybrid walk: {len(run.touchdowns)} touchdowns, {len(run.exchanges)} exchange(s), fall: {run.fall}, "
          f"{len(run.events)} contact events")
    op = params.operating_point()
    x0 = np.concatenate([op.joint_angles, op.motor_angles, np.zeros(20)])
    command = LegsDynamics(params).holding_commands(op)
    bare_steps = 400
    results = {}
    try:
        import mujoco

        from compliantctl.runtime.mjcf_legs import legs_mujoco_model
        exported = legs_mujoco_model(model)
        mj = mujoco.MjModel.from_xml_string(exported.xml)
        mj_steps = int(round(simulated / mj.opt.timestep))

        def mujoco_run():
            data = mujoco.MjData(mj)
            data.ctrl[:] = exported.command_trim
            for _ in range(mj_steps):
                mujoco.mj_step(mj, data)
    except ImportError:
        mujoco_run = None
    for _ in range(args.repeats):  # alternate the three
        results.setdefault("hybrid", []).append(best(lambda: hybrid_walk(pattern, params, args.step), 1))
        results.setdefault("bare", []).append(best(lambda: bare_rk4(params, x0, command, args.step, bare_steps), 1))
        if mujoco_run is not None:
            results.setdefault("mujoco", []).append(best(mujoco_run, 1))
    hybrid = simulated / min(results["hybrid"])
    bare = bare_steps * args.step / min(results["bare"])
    print(f"hybrid walk, RK4 {args.step * 1e3:g} ms: {simulated:.2f} s simulated in {min(results['hybrid']):.2f} s "
          f"wall -> {hybrid:.3f}x real time (goal 10x: {10 / hybrid:.0f}x short)")
    print(f"baseline, bare LegsDynamics RK4 (single support, no controller/recording): {bare:.3f}x real time "
          f"(hybrid machinery costs {bare / hybrid:.2f}x)")
    if mujoco_run is not None:
        mjr = simulated / min(results["mujoco"])
        print(f"baseline, MuJoCo mj_step of the exported legs at {mj.opt.timestep * 1e3:g} ms: {mjr:.1f}x real time "
              f"({mjr / hybrid:.0f}x the hybrid simulator)")


if __name__ == "__main__":
    main()
