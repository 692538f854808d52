"""Thread CPU of a serial waist sweep run before its compiled simulation, this checkout against another revision.

Run (from the repository root)::

    OPENBLAS_NUM_THREADS=1 .venv/bin/python benchmarks/bench_values_pass.py [--against main] [--runs 200]
        [--repeat 5] [--gains out/waist-lqg-gains.json]

The sweep is the ``[verify.sweep]`` of ``designs/waist-lqg-verify.toml`` (as
``benchmarks/bench_sweep.py``), run serially in one process. Per run it reports, as thread CPU
time (``time.thread_time``: the other jobs of a shared machine do not count, the load average
is printed beside it):

- before the simulation: from the sweep asking for the run's scenario (its drawn values,
  :func:`~compliantctl.verify.sweep.swept_definition`) to the call of the compiled run (the
  changed plant, the nonlinear plant, the values-only pass with the re-discretised linear
  part, the output rows, the sensors, the run's inputs);
- the compiled run itself;
- the whole run (the events, metrics and verdict after the simulation included).

The baseline is the revision ``--against`` (``git archive`` into a temporary directory), timed
in the same run: each measurement is a fresh process of one checkout, the two checkouts
alternately, ``--repeat`` times, best of each; every measurement draws new plants (its own
seed), the same seeds for both checkouts.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tarfile
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _child(root: str, runs: int, seed: int, gains: str) -> None:
    """Time ``runs`` sweep runs of the checkout ``root`` in this process; print the per-run times [ms] as JSON."""
    os.chdir(root)
    sys.path.insert(0, root)  # this checkout's code, not an installed copy's
    from dataclasses import replace

    from compliantctl.verifier import load_target
    from compliantctl.verify import sweep
    from compliantctl.verify.engine import compiled_run

    target = load_target(gains, Path(root) / "designs" / "waist-lqg-verify.toml")
    spec = target.verify.sweep
    # warm-up: compile or load the step, fill the groups
    sweep.run_sweep(target, replace(spec, seed=spec.seed + 9999), runs=5, executor=sweep.SerialExecutor(),
                    progress=False)
    spent = {"before": 0.0, "compiled": 0.0}
    started = [0.0]
    real_definition, real_call = sweep.swept_definition, compiled_run._CompiledRun.__call__

    def definition(*args, **kwargs):
        started[0] = time.thread_time()
        return real_definition(*args, **kwargs)

    def call(self, *args):
        t0 = time.thread_time()
        spent["before"] += t0 - started[0]
        try:
            return real_call(self, *args)
        finally:
            spent["compiled"] += time.thread_time() - t0
    sweep.swept_definition, compiled_run._CompiledRun.__call__ = definition, call
    t0 = time.thread_time()
    sweep.run_sweep(target, replace(spec, seed=seed), runs=runs, executor=sweep.SerialExecutor(), progress=False)
    whole = time.thread_time() - t0
    print(json.dumps({"before": spent["before"] / runs * 1e3, "compiled": spent["compiled"] / runs * 1e3,
                      "whole": whole / runs * 1e3}))


def _checkout(rev: str, into: Path) -> Path:
    """The tree of revision ``rev`` of this repository, extracted below ``into``."""
    archive = into / "tree.tar"
    with open(archive, "wb") as out:
        subprocess.run(["git", "-C", str(ROOT), "archive", rev], stdout=out, check=True)
    tree = into / "tree"
    with tarfile.open(archive) as tar:
        tar.extractall(tree, filter="data")
    return tree


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--against", default="main", help="git revision of the baseline (default: main)")
    p.add_argument("--runs", type=int, default=200, help="sweep runs per measurement")
    p.add_argument("--repeat", type=int, default=5, help="best of this many, each checkout")
    p.add_argument("--gains", help="waist gain file (default: design designs/waist-lqg.toml into a temp dir)")
    p.add_argument("--child", nargs=4, metavar=("ROOT", "RUNS", "SEED", "GAINS"), help=argparse.SUPPRESS)
    args = p.parse_args()
    os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
    if args.child:
        _child(args.child[0], int(args.child[1]), int(args.child[2]), args.child[3])
        return 0
    tmp = tempfile.TemporaryDirectory()
    gains = Path(args.gains) if args.gains else Path(tmp.name) / "waist-lqg-gains.json"
    if not args.gains:
        sys.path.insert(0, str(ROOT))
        from compliantctl.cli.main import main as cli
        if cli(["design", str(ROOT / "designs" / "waist-lqg.toml"), "-o", str(gains)]) != 0:
            print("designing the waist failed; pass --gains", file=sys.stderr)
            return 2
    baseline = _checkout(args.against, Path(tmp.name))
    env = dict(os.environ, OPENBLAS_NUM_THREADS="1", MPLBACKEND="Agg")
    best: dict[str, dict[str, float]] = {}
    loads = []
    for k in range(args.repeat):
        for label, root in (("baseline", baseline), ("this checkout", ROOT)):
            done = subprocess.run([sys.executable, __file__, "--child", str(root), str(args.runs), str(100 + k),
                                   str(gains)], env=env, capture_output=True, text=True)
            if done.returncode:
                print(done.stderr[-4000:], file=sys.stderr)
                return 3
            got = json.loads(done.stdout.strip().splitlines()[-1])
            best[label] = {key: min(best.get(label, got)[key], got[key]) for key in got}
            loads.append(os.getloadavg()[0])
    print(f"serial waist sweep, {args.runs} runs per measurement, best of {args.repeat}, the two checkouts "
          f"alternately; load average {min(loads):.1f} to {max(loads):.1f}")
    print(f"  thread CPU per run [ms]     {args.against:>10s}  this checkout")
    for key, label in (("before", "before the simulation"), ("compiled", "compiled run"), ("whole", "whole run")):
        old, new = best["baseline"][key], best["this checkout"][key]
        print(f"  {label:26s} {old:10.3f}  {new:13.3f}  ({old / new:.2f}x, {new - old:+.3f} ms)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
