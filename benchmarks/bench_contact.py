"""Benchmark: the contact laws on a block scene against MuJoCo's mj_step, cost and accuracy in one run.

Run with one BLAS thread::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_contact.py

Cost: µs per step of ``RigidContact.step`` (the toolbox's law), ``CompliantContact.step`` and
MuJoCo's ``mj_step`` on the same scene (the block of docs/contact.md standing, rocking about an
edge, sliding under a push), timed alternately, best of ``--repeats``.

Accuracy (what the choice of the law in docs/contact.md rests on), per law and step:
- sliding: the displacement after 0.5 s under 1.5 μ m g against x = ½ (F/m − μ g) t²;
- holding: the slip after 0.5 s under 0.9 μ m g (the truth: none);
- resting: how far the sole sinks under the weight (the truth: not at all);
- tipping: the largest tilt error against the rigid-pivot pendulum up to 1.2 rad.
"""

from __future__ import annotations

import argparse
import time

import numpy as np
from scipy.integrate import solve_ivp

from compliantctl.contact import BodyState, CompliantContact, Push, RigidBody, RigidContact, simulate_contact
from compliantctl.contact.mjcf import MujocoSettings, contact_scene_mjcf, run_mujoco_scene

MASS, MU, G = 1.0, 0.8, 9.81
BLOCK = RigidBody.box("block", MASS, 0.1, 0.1, 0.3)       # tips about an edge
FOOT = RigidBody.box("foot", 2.0, 0.2, 0.1, 0.04)         # slides
SLIDE_MU = 0.5


def compliant_law(mu: float, body: RigidBody, *, sink: float = 1e-4, slip_velocity: float = 2.5e-3) -> CompliantContact:
    """Spring–damper per vertex sinking ``sink`` [m] under the weight, critically damped, v_s [m/s]."""
    n = body.contact_points.shape[0]
    k = body.mass * G / (n * sink)
    return CompliantContact(mu=mu, stiffness=k, damping=2.0 * np.sqrt(k * body.mass / n), slip_velocity=slip_velocity)


def rocking_state(omega: float) -> BodyState:
    """The block flat, rotating at ω [rad/s] about its front edge (x = +0.05 m)."""
    return BodyState(position=[0.0, 0.0, 0.15], rotation=np.eye(3), velocity=[0.15 * omega, 0.0, 0.05 * omega],
                     angular_velocity=[0.0, omega, 0.0])


def pendulum_tilt(omega: float, times: np.ndarray) -> np.ndarray:
    """Tilt [rad] of the block about a fixed front edge (the rigid-pivot pendulum)."""
    r, a0 = np.hypot(0.05, 0.15), np.arctan2(0.05, 0.15)
    inertia = BLOCK.inertia[1, 1] + MASS * r * r
    sol = solve_ivp(lambda t, y: [y[1], -(MASS * G * r / inertia) * np.sin(a0 - y[0])], (0, times[-1]),
                    [0.0, omega], rtol=1e-10, atol=1e-12, dense_output=True)
    return sol.sol(times)[0]


def time_steps(repeats: int, steps: int) -> dict[str, float]:
    """µs per step of each law and of mj_step (best of ``repeats``, timed alternately)."""
    import mujoco  # the optional mujoco extra (benchmark baseline)

    scenes = {"resting": (BodyState.resting(BLOCK), np.zeros(3)), "rocking": (rocking_state(1.5), np.zeros(3))}
    laws = {"rigid": RigidContact(mu=MU), "compliant": compliant_law(MU, BLOCK)}
    best: dict[str, float] = {}
    for scene, (state, push) in scenes.items():
        model = mujoco.MjModel.from_xml_string(contact_scene_mjcf(BLOCK, MU, MujocoSettings(timestep=1e-3)))
        data = mujoco.MjData(model)
        for _ in range(repeats):
            for name, law in laws.items():
                x, r, v, w = (np.array(state.position), np.array(state.rotation), np.array(state.velocity),
                              np.array(state.angular_velocity))
                force, torque = np.array([0.0, 0.0, -MASS * G]) + push, np.zeros(3)
                warm = None
                t0 = time.perf_counter()
                for _ in range(steps):
                    res = law.step(BLOCK, x, r, v, w, force, torque, 1e-3, warm)
                    x, r, v, w, warm = res.position, res.rotation, res.velocity, res.angular_velocity, res.forces
                key = f"{scene} {name}"
                best[key] = min(best.get(key, np.inf), (time.perf_counter() - t0) / steps * 1e6)
            mujoco.mj_resetData(model, data)
            data.qpos[:3] = state.position
            data.qvel[:3] = state.velocity
            data.qvel[3:] = state.angular_velocity
            t0 = time.perf_counter()
            for _ in range(steps):
                mujoco.mj_step(model, data)
            key = f"{scene} mujoco"
            best[key] = min(best.get(key, np.inf), (time.perf_counter() - t0) / steps * 1e6)
    return best


def accuracy(law_name: str, h: float) -> dict[str, float]:
    """The four accuracy measures of one law at step h [s]."""
    foot_law = RigidContact(mu=SLIDE_MU) if law_name == "rigid" else compliant_law(SLIDE_MU, FOOT)
    block_law = RigidContact(mu=MU) if law_name == "rigid" else compliant_law(MU, BLOCK)
    weight = SLIDE_MU * FOOT.mass * G
    out = {}
    slide = simulate_contact(FOOT, foot_law, BodyState.resting(FOOT), step=h, duration=0.5,
                             pushes=(Push(force=[1.5 * weight, 0.0, 0.0]),))
    out["slide error [mm]"] = 1e3 * abs(slide.position[-1, 0] - 0.5 * (1.5 * weight / FOOT.mass - SLIDE_MU * G) * 0.25)
    hold = simulate_contact(FOOT, foot_law, BodyState.resting(FOOT), step=h, duration=0.5,
                            pushes=(Push(force=[0.9 * weight, 0.0, 0.0]),))
    out["creep under 0.9 mu m g [mm]"] = 1e3 * abs(hold.position[-1, 0])
    out["sink [mm]"] = 1e3 * (0.02 - hold.position[-1, 2])
    rock = simulate_contact(BLOCK, block_law, rocking_state(2.4), step=h, duration=0.6)
    ref = pendulum_tilt(2.4, rock.time)
    valid = ref < 1.2
    out["tip tilt error [mrad]"] = 1e3 * float(np.max(np.abs(rock.tilt[valid] - ref[valid])))
    return out


def mujoco_accuracy(h: float) -> dict[str, float]:
    """The same measures for MuJoCo (solref = (2 ms, 1), noslip on; docs/contact.md)."""
    settings = MujocoSettings(timestep=h, solref=(max(0.002, 2 * h), 1.0))
    weight = SLIDE_MU * FOOT.mass * G
    out = {}
    slide = run_mujoco_scene(FOOT, SLIDE_MU, BodyState.resting(FOOT), duration=0.5, settings=settings,
                             pushes=(Push(force=[1.5 * weight, 0.0, 0.0]),))
    out["slide error [mm]"] = 1e3 * abs(slide.position[-1, 0] - 0.5 * (1.5 * weight / FOOT.mass - SLIDE_MU * G) * 0.25)
    hold = run_mujoco_scene(FOOT, SLIDE_MU, BodyState.resting(FOOT), duration=0.5, settings=settings,
                            pushes=(Push(force=[0.9 * weight, 0.0, 0.0]),))
    out["creep under 0.9 mu m g [mm]"] = 1e3 * abs(hold.position[-1, 0])
    out["sink [mm]"] = 1e3 * (0.02 - hold.position[-1, 2])
    rock = run_mujoco_scene(BLOCK, MU, rocking_state(2.4), duration=0.6, settings=settings)
    ref = pendulum_tilt(2.4, rock.time)
    valid = ref < 1.2
    out["tip tilt error [mrad]"] = 1e3 * float(np.max(np.abs(rock.tilt[valid] - ref[valid])))
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--steps", type=int, default=300)
    args = parser.parse_args()
    cost = time_steps(args.repeats, args.steps)
    print("cost per step (h = 1 ms, best of %d x %d steps, timed alternately):" % (args.repeats, args.steps))
    for scene in ("resting", "rocking"):
        base = cost[f"{scene} mujoco"]
        print(f"  {scene:8s} mj_step {base:8.1f} us | rigid {cost[scene + ' rigid']:8.1f} us "
              f"({cost[scene + ' rigid'] / base:5.1f} x) | compliant {cost[scene + ' compliant']:8.1f} us "
              f"({cost[scene + ' compliant'] / base:5.1f} x)")
    print("accuracy (sliding displacement, creep when it should hold, sinking, tipping tilt):")
    for name, h in (("rigid", 1e-3), ("rigid", 2e-4), ("compliant", 1e-3), ("compliant", 2e-4)):
        acc = accuracy(name, h)
        print(f"  {name:9s} h = {h * 1e3:.1f} ms: " + ", ".join(f"{k} {v:.3g}" for k, v in acc.items()))
    for h in (1e-3, 2e-4):
        acc = mujoco_accuracy(h)
        print(f"  mujoco    h = {h * 1e3:.1f} ms: " + ", ".join(f"{k} {v:.3g}" for k, v in acc.items()))


if __name__ == "__main__":
    main()
