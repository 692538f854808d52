"""Benchmark: walking patterns (compliantctl.walking), each against a baseline timed in the same run.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_walking.py

1. Preview gains for N = 320 (z_c = 0.814 m, T = 5 ms, 1.6 s; Kajita et al. 2003):
   ``preview_control`` (checked, refined Riccati solution) against a plain
   ``scipy.linalg.solve_discrete_are`` on the same error system plus the Katayama recursion in
   Python; best of 9, timed alternately.
2. A 10 s two-stage walking pattern on the 10-joint legs at 5 ms (designs/ccub-walk.toml with the
   final standing stretched to 10 s): ``generate_pattern`` (the compiled IK iteration, warm-started
   by a linear predictor; the compile itself is done before timing and cached), best of 3, with
   where its time goes; against (a) the Python inverse kinematics cold-started from the plant's
   posture at every sample, timed on every 10th sample of the stage-1 plan and scaled to the
   pattern (a full cold run takes minutes), and (b) the whole pattern with the warm-started
   Python inverse kinematics (``compiled=False``), once, with the largest joint-angle and ZMP
   differences. The issue's target is 2 s on one core.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np
import scipy.linalg as sla

from compliantctl.io.pattern_file import read_pattern
from compliantctl.io.plant_file import read_plant
from compliantctl.legs.engine import load_engine
from compliantctl.legs.ik import IKTarget, solve_posture
from compliantctl.walking.preview import cart_table_matrices, preview_control
from compliantctl.walking.multibody import configuration_rates, multibody_zmps
from compliantctl.walking.reference import zmp_reference
from compliantctl.walking.stage1 import pattern_controller, plan_com, plan_com_for_reference
from compliantctl.walking.two_stage import generate_pattern
from compliantctl.walking.whole_body import SUPPORTS, drive_loads, whole_body_motion

ROOT = Path(__file__).resolve().parents[1]


def scipy_preview(zc: float, ts: float, n: int) -> np.ndarray:
    a, b, c = cart_table_matrices(zc, ts)
    aa = np.zeros((4, 4))
    aa[0, 0], aa[0, 1:], aa[1:, 1:] = 1.0, c @ a, a
    bb = np.concatenate([[c @ b], b])[:, None]
    q, r = np.diag([1.0, 0, 0, 0]), np.array([[1e-6]])
    p = sla.solve_discrete_are(aa, bb, q, r)
    gram = float(r[0, 0] + bb[:, 0] @ p @ bb[:, 0])
    k = (bb.T @ p @ aa)[0] / gram
    ac = aa - bb @ k[None, :]
    gp = np.empty(n)
    gp[0] = -k[0]
    x = -ac.T @ p[:, 0]
    for j in range(1, n):
        gp[j] = float(bb[:, 0] @ x) / gram
        x = ac.T @ x
    return gp


def preview_gains() -> None:
    fns = {"preview_control": lambda: preview_control(0.814, 0.005),
           "scipy DARE + recursion": lambda: scipy_preview(0.814, 0.005, 320)}
    best = {k: np.inf for k in fns}
    for _ in range(9):
        for k, fn in fns.items():
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t0)
    gap = np.max(np.abs(preview_control(0.814, 0.005).Gp - scipy_preview(0.814, 0.005, 320)))
    print("1. preview gains, N = 320")
    for k, t in best.items():
        print(f"   {k:<26}{t * 1e3:9.3f} ms")
    print(f"   ratio preview_control / baseline: {best['preview_control'] / best['scipy DARE + recursion']:.2f} "
          f"(largest gain difference {gap:.2e})")


def _stretched_walk():
    spec = read_pattern(ROOT / "designs" / "ccub-walk.toml")
    stretch = 10.0 - (spec.motion.duration - spec.motion.stop_standing)
    return dataclasses.replace(spec, motion=dataclasses.replace(spec.motion, stop_standing=stretch))


def _where_the_time_goes(spec, legs, engine) -> dict[str, float]:
    """Seconds of each part of one compiled two-stage run (as generate_pattern does them)."""
    spent: dict[str, float] = {}

    def timed(part, fn, *args, **kwargs):
        t0 = time.perf_counter()
        out = fn(*args, **kwargs)
        spent[part] = spent.get(part, 0.0) + time.perf_counter() - t0
        return out
    posture = dict(legs.posture)
    start = np.array([posture[j] for j in engine.joint_names])
    reference = timed("ZMP reference", zmp_reference, spec.motion, spec.foot, spec.preview.sample_time)
    controller = timed("preview gains", pattern_controller, spec)
    plan = timed("cart-table plans", plan_com_for_reference, reference, controller)
    first = timed("IK + ZMP, stage 1", whole_body_motion, engine, plan, start)
    corrected = timed("cart-table plans", plan_com_for_reference, reference, controller,
                      reference.zmp - (first.zmp - plan.cart_zmp))
    second = timed("IK + ZMP, stage 2", whole_body_motion, engine, corrected, first.joint_angles[0])
    timed("drive loads", drive_loads, engine, legs.actuators, second, reference.phase)
    t0 = time.perf_counter()
    vel, acc = configuration_rates(engine, second.configurations, spec.preview.sample_time)
    spent["of which rates (per stage)"] = time.perf_counter() - t0
    t0 = time.perf_counter()
    multibody_zmps(engine, second.configurations, vel, acc)
    spent["of which multibody ZMP (per stage)"] = time.perf_counter() - t0
    return spent


def walking_pattern() -> None:
    spec = _stretched_walk()
    legs = read_plant(spec.plant).params
    engine = load_engine(legs.urdf, legs.joint_names, dict(legs.locked_joints), legs.lock_unlisted)
    generate_pattern(dataclasses.replace(spec, motion=dataclasses.replace(spec.motion, stop_standing=0.1)),
                     legs)  # compiles (or loads) the IK library
    fast = np.inf
    for _ in range(3):
        t0 = time.perf_counter()
        traj = generate_pattern(spec, legs)
        fast = min(fast, time.perf_counter() - t0)
    t0 = time.perf_counter()
    python = generate_pattern(spec, legs, compiled=False)
    warm_python = time.perf_counter() - t0
    n = traj.time.size
    plan = plan_com(spec)
    ref = plan.reference
    posture = dict(legs.posture)
    start = np.array([posture[j] for j in engine.joint_names])
    picked = range(0, n, 10)
    t0 = time.perf_counter()
    for k in picked:
        phase = str(ref.phase[k])
        stance, other = (ref.left_foot[k], ref.right_foot[k]) if phase == "single_left" else \
            (ref.right_foot[k], ref.left_foot[k])
        solve_posture(engine, SUPPORTS[phase], IKTarget(com=plan.com[k] - stance, foot_position=other - stance,
                                                        foot_rotation=np.eye(3), base_rotation=np.eye(3)), start)
    cold = (time.perf_counter() - t0) / len(picked) * n * spec.stages
    print(f"2. two-stage walking pattern, {traj.time[-1]:.1f} s at {traj.sample_time * 1e3:g} ms ({n} samples, "
          f"{spec.stages} stages)")
    print(f"   generate_pattern, compiled IK (best of 3)          {fast:8.2f} s   (target 2 s)")
    print(f"   generate_pattern, Python IK warm-started (once)    {warm_python:8.2f} s")
    print(f"   cold-started Python IK per sample, IK alone (scaled from {len(picked)} samples) {cold:8.2f} s")
    print(f"   ratio compiled / cold-started: {fast / cold:.3f}; compiled / Python warm-started: {fast / warm_python:.3f}")
    print(f"   largest differences compiled - Python: joint angles "
          f"{np.max(np.abs(traj.joint_angles - python.joint_angles)):.1e} rad, multibody ZMP "
          f"{np.max(np.abs(traj.multibody_zmp - python.multibody_zmp)):.1e} m; "
          f"peak ZMP errors {np.round(traj.peak_zmp_errors * 1e3, 2)} mm")
    print("   where the compiled run's time goes:")
    for part, seconds in _where_the_time_goes(spec, legs, engine).items():
        print(f"     {part:<36}{seconds:7.3f} s")


if __name__ == "__main__":
    preview_gains()
    walking_pattern()
