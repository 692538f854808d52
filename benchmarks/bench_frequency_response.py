"""Benchmark: compliantctl.analysis.frequency_response against control.frequency_response.

All are timed in the same run on the same systems, in turns, best of ``--repeats``
(one BLAS thread recommended), with a plain modal evaluation as the second baseline: one
complex eigendecomposition, the residues, and one matrix product over the modes, unchecked
(the floor of any modal method; the checked evaluation should cost at most 1.3x it)::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_frequency_response.py

Systems: lightly damped mechanical systems (dense mass, stiffness and damping, modes
2–500 Hz, ζ 0.2–2 %), 10 force inputs, 10 outputs, 1000 log-spaced frequencies from 1 to
1e4 rad/s: a 40-state one (20 degrees of freedom) and a 200-state one (100). The accuracy of both against
each other (worst row-normwise relative difference) is printed next to the speed ratio.
"""

from __future__ import annotations

import argparse
import time

import control
import numpy as np

from compliantctl.analysis import frequency_response


def lightly_damped_system(n_dof: int, n_inputs: int, n_outputs: int, *, seed: int) -> control.StateSpace:
    """M q'' + C q' + K q = F u with dense M, K, C; modes 2–500 Hz, ζ 0.2–2 %.

    Outputs: random combinations of positions and (scaled) velocities.
    """
    rng = np.random.default_rng(seed)
    basis, _ = np.linalg.qr(rng.standard_normal((n_dof, n_dof)))
    mass = basis @ np.diag(rng.uniform(0.2, 5.0, n_dof)) @ basis.T
    omega_n = 2 * np.pi * np.geomspace(2.0, 500.0, n_dof) * rng.uniform(0.9, 1.1, n_dof)
    zeta = rng.uniform(0.002, 0.02, n_dof)
    # mass-normalised modes Φ (Φᵀ M Φ = I) of a non-diagonal modal matrix
    rotation, _ = np.linalg.qr(rng.standard_normal((n_dof, n_dof)))
    phi = np.linalg.solve(np.linalg.cholesky(mass).T, rotation)
    inv_phi = phi.T @ mass
    stiffness = inv_phi.T @ np.diag(omega_n ** 2) @ inv_phi
    damping = inv_phi.T @ np.diag(2 * zeta * omega_n) @ inv_phi
    a = np.block([[np.zeros((n_dof, n_dof)), np.eye(n_dof)],
                  [-np.linalg.solve(mass, stiffness), -np.linalg.solve(mass, damping)]])
    b = np.vstack([np.zeros((n_dof, n_inputs)), np.linalg.solve(mass, rng.standard_normal((n_dof, n_inputs)))])
    c = rng.standard_normal((n_outputs, 2 * n_dof)) * np.r_[np.ones(n_dof), np.full(n_dof, 1e-2)]
    return control.ss(a, b, c, np.zeros((n_outputs, n_inputs)), name=f"mech{2 * n_dof}",
                      inputs=[f"f{j}" for j in range(n_inputs)], outputs=[f"y{i}" for i in range(n_outputs)])


def plain_modal(sys: control.StateSpace, omega: np.ndarray) -> np.ndarray:
    """G(jω) from eig(A), residues C v_k w_k^T B and one product over the modes (no checks)."""
    a, b, c = (np.asarray(x, dtype=float) for x in (sys.A, sys.B, sys.C))
    lam, v = np.linalg.eig(a)
    residues = (c @ v)[:, None, :] * np.linalg.solve(v, b).T[None, :, :]     # (ny, nu, n)
    weights = 1.0 / (1j * omega[None, :] - lam[:, None])                    # (n, nw)
    return (residues.reshape(-1, lam.size) @ weights).reshape(c.shape[0], b.shape[1], omega.size) + \
        np.asarray(sys.D)[:, :, None]


def best_times(fns, repeats: int) -> list[float]:
    """Best wall time of each callable, timed in turns (a load spike hits all of them alike)."""
    best = [np.inf] * len(fns)
    for _ in range(repeats):
        for k, fn in enumerate(fns):
            t0 = time.perf_counter()
            fn()
            best[k] = min(best[k], time.perf_counter() - t0)
    return best


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=15)
    args = parser.parse_args()
    omega = np.logspace(0, 4, 1000)
    print(f"{'system':>8} {'states':>6} {'python-control':>15} {'plain modal':>12} {'compliantctl':>13} "
          f"{'vs p-c':>7} {'/ plain':>8} {'route':>10} {'max rel. diff':>13}")
    for n_dof, target in ((20, 15.0), (100, 10.0)):
        sys = lightly_damped_system(n_dof, 10, 10, seed=n_dof)
        ref = control.frequency_response(sys, omega)
        ours = frequency_response(sys, omega)
        fallback = frequency_response(sys, omega, method="hessenberg")
        t_ref, t_plain, t_ours, t_fb = best_times([lambda: control.frequency_response(sys, omega),
                                                   lambda: plain_modal(sys, omega),
                                                   lambda: frequency_response(sys, omega),
                                                   lambda: frequency_response(sys, omega, method="hessenberg")],
                                                  args.repeats)
        diff = (np.abs(ours.complex - ref.complex).max(axis=1) / np.abs(ref.complex).max(axis=1)).max()
        print(f"{sys.name:>8} {sys.nstates:>6} {t_ref * 1e3:>12.2f} ms {t_plain * 1e3:>9.2f} ms "
              f"{t_ours * 1e3:>10.2f} ms {t_ref / t_ours:>6.1f}x {t_ours / t_plain:>7.2f}x {ours.method:>10} "
              f"{diff:>13.1e}   (targets: >= {target:.0f}x python-control, <= 1.3x plain)")
        # the fallback route (taken only where the modal one fails its check), for reference
        diff = (np.abs(fallback.complex - ref.complex).max(axis=1) / np.abs(ref.complex).max(axis=1)).max()
        print(f"{'':>8} {'':>6} {'':>15} {'':>12} {t_fb * 1e3:>10.2f} ms {t_ref / t_fb:>6.1f}x "
              f"{t_fb / t_plain:>7.2f}x {'hessenberg':>10} {diff:>13.1e}   (fallback, no target)")


if __name__ == "__main__":
    main()
