"""Benchmark: the compass gait's fixed point and Poincaré Jacobian (issue 13), ratio in one run.

Run with one BLAS thread::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_compass_gait.py

Goswami's walker (a = b = 0.5 m, m = 5 kg, m_H = 10 kg, 3°) from the default guess:

- ``CompassGait.fixed_point``: Newton on the Poincaré map, each step a fixed-step Runge–Kutta
  of order 6 (Butcher's seven stages, 20 ms) of the state and its variational equation, the
  heel strike located inside the step, the saltation at impact (the goal: well under a second);
- the baseline: the same Newton with scipy ``solve_ivp`` (DOP853, rtol = atol = 1e-10) on the
  same augmented system (state + transition matrix, the same closed-form A(x)) with its event
  location, and the same saltation.

Both are timed alternately, best of ``--repeats``; the two fixed points are printed with their
difference (the baseline's accuracy is the reference for ours).
"""

from __future__ import annotations

import argparse
import math
import time

import numpy as np
from scipy.integrate import solve_ivp

from compliantctl.walking import CompassGait
from compliantctl.walking.poincare import impact_jacobian


def dop853_step(walker: CompassGait, state: np.ndarray, rtol: float) -> tuple[np.ndarray, np.ndarray, float]:
    """(P(state), ∂P/∂x, period) by DOP853 on the state and Φ with event location."""
    def rhs(t, y):
        f, a = walker.vector_field_and_jacobian(y[:4])
        return np.concatenate([f, (a @ y[4:].reshape(4, 4)).ravel()])

    def heel_strike(t, y):
        return walker.guard(y[:4]) if y[1] > y[0] else 1.0

    heel_strike.terminal, heel_strike.direction = True, -1
    sol = solve_ivp(rhs, (0.0, 5.0), np.concatenate([state, np.eye(4).ravel()]), method="DOP853",
                    rtol=rtol, atol=rtol, events=heel_strike)
    pre, phi = sol.y_events[0][0][:4], sol.y_events[0][0][4:].reshape(4, 4)
    post, d_impact = impact_jacobian(walker, pre)
    f, grad = walker.vector_field(pre), walker.guard_gradient(pre)
    saltation = np.eye(4) - np.outer(f, grad) / float(grad @ f)
    return post, d_impact @ saltation @ phi, float(sol.t_events[0][0])


def dop853_fixed_point(walker: CompassGait, guess: np.ndarray, rtol: float = 1e-10,
                       tolerance: float = 1e-9) -> tuple[np.ndarray, np.ndarray, float]:
    """The baseline: Newton on P(x) − x with DOP853 steps; (x*, ∂P/∂x, period)."""
    x = np.array(guess, dtype=float)
    for _ in range(25):
        post, jac, period = dop853_step(walker, x, rtol)
        if np.max(np.abs(post - x)) < tolerance:
            return x, jac, period
        x = x + np.linalg.solve(jac - np.eye(4), x - post)
    raise RuntimeError("the DOP853 baseline did not converge")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    walker = CompassGait(5.0, 10.0, 0.5, 0.5, math.radians(3.0))
    guess = walker.default_guess()
    ours, base = [], []
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        gait = walker.fixed_point(guess)
        ours.append(time.perf_counter() - t0)
        t0 = time.perf_counter()
        x_ref, jac_ref, period_ref = dop853_fixed_point(walker, guess)
        base.append(time.perf_counter() - t0)
    assert gait.converged, gait.reason
    print(f"fixed point + Jacobian, fixed-step RK6 (20 ms), located events:   {min(ours) * 1e3:8.1f} ms (best of {args.repeats})")
    print(f"baseline solve_ivp DOP853 (rtol 1e-10) with event location:  {min(base) * 1e3:8.1f} ms")
    print(f"speed-up: {min(base) / min(ours):.1f}x")
    print(f"x* = {np.array2string(gait.state, precision=8)}, period {gait.period:.9f} s")
    print(f"|x* - x*_DOP853| = {np.max(np.abs(gait.state - x_ref)):.2e}, "
          f"|T - T_DOP853| = {abs(gait.period - period_ref):.2e} s, "
          f"|J - J_DOP853| = {np.max(np.abs(gait.jacobian - jac_ref)):.2e}")
    print(f"eigenvalues: {np.array2string(gait.eigenvalues, precision=5)}")


if __name__ == "__main__":
    main()
