"""Benchmark: the design pipeline and the gain files, against the bare Riccati solves.

Run with one BLAS thread::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_design.py

For each shipped design (``designs/*.toml``) it times, best of ``--repeats``:

- ``baseline``: python-control's ``dlqr`` on the integrator-augmented design model plus
  ``dlqe`` for the observer, the two Riccati equations and nothing else, measured in the
  same run on the same matrices (the designer's weights and noise covariances);
- ``read_design``: parsing the design and plant files and building the model;
- ``design``: the whole checked pipeline (weights, servo LQR, Kalman, assembly, closed-loop
  poles, margins on 2000 frequencies, bandwidths, weakest modes);
- writing and loading the gain file in each encoding.

Each line prints the time and its ratio to the baseline. What a user waits for is
``read_design + design + write``; a simulator pays ``load``.
"""

from __future__ import annotations

import argparse
import tempfile
import time
import tomllib
from pathlib import Path

import control
import numpy as np

from compliantctl.designer import design, design_weights
from compliantctl.io.design_file import DESIGN_SCHEMA, read_design
from compliantctl.io.gain_file import GAIN_FORMATS, load_gains, write_gains
from compliantctl.synthesis import discretize

REPO = Path(__file__).resolve().parents[1]
SUFFIX = {"json": ".json", "npz": ".npz", "mat": ".mat", "yaml": ".yaml"}


def best(fn, repeats: int) -> float:
    """Best wall time of ``repeats`` calls [s]."""
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def baseline(spec) -> None:
    """python-control dlqr (integrator-augmented) + dlqe on the design's matrices."""
    sys_d = discretize(spec.model, spec.sample_time, delay_steps=spec.delay_steps)
    q, r, n = design_weights(spec, sys_d)
    commands = list(spec.model.command_names)
    inputs = list(sys_d.input_labels)
    a = np.array(sys_d.A)
    b = np.array(sys_d.B)[:, [inputs.index(c) for c in commands]]
    outs = list(sys_d.output_labels)
    integ = list(spec.regulator.integral)
    ci = np.array(sys_d.C)[[outs.index(o) for o in integ]]
    ni, nx = len(integ), a.shape[0]
    a_aug = np.block([[a, np.zeros((nx, ni))], [spec.sample_time * ci, np.eye(ni)]])
    b_aug = np.vstack([b, np.zeros((ni, b.shape[1]))])
    q_aug = np.zeros((nx + ni, nx + ni))
    q_aug[:nx, :nx] = q
    q_aug[nx:, nx:] = np.diag([1 / v ** 2 for v in spec.regulator.integral.values()])
    n_aug = np.vstack([n, np.zeros((ni, b.shape[1]))])
    control.dlqr(a_aug, b_aug, q_aug, r, n_aug)
    cs = np.array(sys_d.C)[[outs.index(s) for s in spec.sensors]]
    g = np.array(sys_d.B)
    w = np.zeros((g.shape[1], g.shape[1]))
    for name, std in spec.observer.process_noise.items():
        w[inputs.index(name), inputs.index(name)] = std ** 2
    # noise on a delayed command enters where the applied command does (as the designer models it)
    for j, c in enumerate(commands):
        if f"u_prev_{c}" in sys_d.state_labels:
            g[:, inputs.index(c)] = a[:, list(sys_d.state_labels).index(f"u_prev_{c}")]
            g[list(sys_d.state_labels).index(f"u_prev_{c}"), inputs.index(c)] = 0.0
    v = np.diag([s ** 2 for s in spec.sensors.values()])
    control.dlqe(a, g, cs, w, v)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    designs = [p for p in sorted((REPO / "designs").glob("*.toml"))
               if tomllib.loads(p.read_text()).get("schema", DESIGN_SCHEMA) == DESIGN_SCHEMA]
    with tempfile.TemporaryDirectory() as tmp:
        for path in designs:
            spec = read_design(path)
            try:
                t_base = best(lambda: baseline(spec), args.repeats)
            except Exception as exc:  # python-control may refuse what the checked solver handles
                print(f"{path.stem}: baseline failed ({type(exc).__name__}: {exc}); skipped")
                continue
            t_read = best(lambda: read_design(path), args.repeats)
            t_design = best(lambda: design(spec), args.repeats)
            gains = design(spec).gains
            n_states = len(gains.controller.states)
            print(f"{path.stem} ({n_states} controller states): baseline dlqr + dlqe {t_base * 1e3:8.2f} ms")
            print(f"  read_design        {t_read * 1e3:8.2f} ms  {t_read / t_base:6.2f} x baseline")
            print(f"  design (checked)   {t_design * 1e3:8.2f} ms  {t_design / t_base:6.2f} x baseline")
            for fmt in GAIN_FORMATS:
                target = Path(tmp) / f"{path.stem}{SUFFIX[fmt]}"
                t_write = best(lambda: write_gains(gains, target), args.repeats)
                t_load = best(lambda: load_gains(target), args.repeats)
                size = target.stat().st_size
                print(f"  {fmt:<5} write {t_write * 1e3:7.2f} ms ({t_write / t_base:5.2f} x), load "
                      f"{t_load * 1e3:7.2f} ms ({t_load / t_base:5.2f} x), {size / 1024:6.1f} KiB")


if __name__ == "__main__":
    main()
