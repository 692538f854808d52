"""Benchmark: compliantctl.synthesis.dlqr against scipy and python-control (slycot) dlqr.

All three are timed in the same run on the same systems, alternately (one repeat of each in
turn, best of several repeats; one BLAS thread recommended)::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_dlqr.py

Systems: lightly damped chains of inertias (free-free, one rigid mode; inertias 1e-4..1e-1
kg m², springs 1e3..1e5 N m/rad, Rayleigh damping 1e-5 K), torque on the first body,
sampled with ZOH at Ts = 1 ms: 40 states (20 bodies) and 200 states (100 bodies); Q = I,
R = 1. For each method the time, the ratio to scipy's raw ``solve_discrete_are`` (the
baseline: no checks, no refinement) and the relative Riccati residual are printed; for
compliantctl also the Newton steps and the forward error estimate of S; slycot's failure
(``SlycotArithmeticError``) is printed as such.
"""

from __future__ import annotations

import argparse
import time

import control
import numpy as np
import scipy.linalg as sla

from compliantctl.synthesis import discretize, dlqr
from compliantctl.synthesis.riccati import _ric_residual


def chain(bodies: int, seed: int) -> control.StateSpace:
    """Free-free chain of inertias with Rayleigh damping, torque input at the first body."""
    rng = np.random.default_rng(seed)
    j = 10 ** rng.uniform(-4, -1, bodies)
    k = 10 ** rng.uniform(3, 5, bodies - 1)
    kk = np.zeros((bodies, bodies))
    for i, ki in enumerate(k):
        kk[i:i + 2, i:i + 2] += ki * np.array([[1, -1], [-1, 1]])
    jinv = np.diag(1 / j)
    a = np.block([[np.zeros((bodies, bodies)), np.eye(bodies)], [-jinv @ kk, -1e-5 * jinv @ kk]])
    b = np.vstack([np.zeros((bodies, 1)), jinv[:, :1]])
    return control.ss(a, b, np.eye(2 * bodies), np.zeros((2 * bodies, 1)))


def alternate(fns: dict, repeats: int) -> tuple[dict, dict]:
    """Best time of each callable [s], timed in turn (one call of each per round), and its last result."""
    best = {name: np.inf for name in fns}
    out = {}
    for _ in range(repeats):
        for name, fn in fns.items():
            t0 = time.perf_counter()
            try:
                out[name] = fn()
            except Exception as exc:  # noqa: BLE001 - reporting which failure slycot raises is the point
                out[name] = exc
            best[name] = min(best[name], time.perf_counter() - t0)
    return best, out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    for bodies in (20, 100):
        plant = discretize(chain(bodies, seed=0), 1e-3)
        a, b = np.array(plant.A), np.array(plant.B)
        n = a.shape[0]
        q, r, nn = np.eye(n), np.eye(1), np.zeros((n, 1))
        times, out = alternate({"scipy": lambda: sla.solve_discrete_are(a, b, q, r),
                                "ours": lambda: dlqr(plant, q, r),
                                "slycot": lambda: control.dlqr(a, b, q, r)}, args.repeats)
        s_scipy, design = out["scipy"], out["ours"]
        k_scipy = np.linalg.solve(r + b.T @ s_scipy @ b, b.T @ s_scipy @ a)
        rho_scipy = np.max(np.abs(np.linalg.eigvals(a - b @ k_scipy)))
        res_scipy = _ric_residual(a, b, q, r, nn, s_scipy)
        t_scipy, t_ours = times["scipy"], times["ours"]
        if isinstance(out["slycot"], Exception):
            slycot = f"failed: {type(out['slycot']).__name__}"
        else:
            t_slycot, s_slycot = times["slycot"], out["slycot"][1]
            slycot = (f"{t_slycot * 1e3:8.1f} ms  x{t_slycot / t_scipy:5.2f}  "
                      f"residual {_ric_residual(a, b, q, r, nn, s_slycot):.1e}")
        print(f"{n} states, Ts = 1 ms")
        print(f"  scipy solve_discrete_are (baseline): {t_scipy * 1e3:8.1f} ms  x 1.00  residual {res_scipy:.1e}  "
              f"rho {rho_scipy:.9f}")
        print(f"  compliantctl dlqr (balanced, refined, checked): {t_ours * 1e3:8.1f} ms  x{t_ours / t_scipy:5.2f}  "
              f"residual {design.residual:.1e}  rho {design.spectral_radius:.9f}  [{design.solver}, "
              f"{getattr(design, 'refinement_steps', 0)} steps, forward error estimate "
              f"{getattr(design, 'forward_error_estimate', float('nan')):.1e}]")
        print(f"  python-control dlqr (slycot): {slycot}")


if __name__ == "__main__":
    main()
