"""``compliantctl verify GAIN_FILE [--scenario FILE] [--plant FILE] [--report DIR] [--sweep [N] [--scheduler ADDRESS] [--resume]]``.

The plant is the one the gain file records (plant file, checked against its SHA-256, plus the
recorded plant changes); a plant file changed since the design is refused (exit 2) unless
``--plant FILE`` names the plant to verify on, which the printout and the report then state.

``--sweep`` alone runs the file's ``[verify.sweep]`` as written; ``--sweep N`` (N a positive
integer) sets the Monte Carlo runs; a grid sweep runs every plant of its grid, so N must then
be the grid size (or be omitted). ``--scheduler ADDRESS`` runs the sweep on a Dask cluster
(``local:K``: a LocalCluster of K worker processes; see :mod:`compliantctl.verify.cluster` and
docs/sweeps.md), connected and checked before any run starts. With ``--report DIR`` a sweep
keeps its finished batches beside DIR until the report is written; ``--resume`` after an
interruption runs only the missing runs (:mod:`compliantctl.io.sweep_state`).

Runs the gain file's controller, sampled as on the robot, around the nonlinear plant through
the scenarios (``--scenario`` file, else the design's ``[verify]``, else
``designs/<design>-verify.toml``), prints one line per check and writes a report directory.
Exit code: 0 every spec passes, 1 a spec fails, 2 bad input (printed without traceback), 3 the
verdict could not be reached: sweep runs were lost (their worker died) and the finished runs
neither fail the sweep on their own nor may pass it (a lost run is not a pass). The report is
written in every case, with the lost runs listed.
"""

from __future__ import annotations

import argparse
import sys

from ..errors import ScenarioError
from ..io.sweep_state import SweepState
from ..verifier import load_target, sweep_identity, write_report
from ..verify.checks.report import overall_verdict
from ..verify.cluster import dask_executor
from ..verify.runner import verify_target
from ..verify.sweep import check_sweep_parameters, replay, run_sweep

#: ``--sweep`` without N: the file's Monte Carlo ``runs``, or every plant of a grid.
SWEEP_AS_FILED = 0


def sweep_runs(text: str) -> int:
    """``--sweep N``: N must be a positive integer (argparse type; an error exits 2).

    Parameters
    ----------
    text : str
        The command-line word after ``--sweep``.

    Returns
    -------
    int
        N >= 1, the number of Monte Carlo runs.
    """
    try:
        n = int(text)
    except ValueError:
        n = 0
    if n < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer number of runs, got {text!r}")
    return n


def _check_sweep_count(requested: int, spec, source: str) -> None:
    """A grid sweep runs every plant of its grid: N, if given, must be that number."""
    if spec.method == "grid" and requested != SWEEP_AS_FILED and requested != spec.grid_size:
        sizes = " x ".join(str(len(u.grid())) for u in spec.parameters)
        raise ScenarioError(f"{source}: --sweep {requested}: the [verify.sweep] grid has {spec.grid_size} plants "
                            f"({sizes}) and a grid sweep runs all of them; omit N or give --sweep {spec.grid_size}")


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``verify`` command to the command line.

    Parameters
    ----------
    sub : argparse._SubParsersAction
        The subparsers action of the ``compliantctl`` parser
        (:func:`compliantctl.cli.main.build_parser`); the command's parser sets ``func`` to
        :func:`run`.
    """
    p = sub.add_parser("verify", help="run a gain file's controller on the nonlinear plant through its scenarios",
                       description="Closed-loop verification on the nonlinear plant. Exit 0: every spec passes; "
                                   "1: a spec fails; 2: bad input; 3: inconclusive (sweep runs lost) or internal error.")
    p.add_argument("gain_file", help="gain file written by `compliantctl design`")
    p.add_argument("--scenario", metavar="FILE",
                   help="scenario file with a [verify] table (default: the design's [verify], else "
                        "designs/<design>-verify.toml beside the design)")
    p.add_argument("--plant", metavar="FILE",
                   help="verify on this plant file instead of the one the gain file records (needed when that file "
                        "changed since the design; the report says so)")
    p.add_argument("--report", metavar="DIR", help="write metrics.json, PNG plots and summary.md/.html here")
    p.add_argument("--sweep", nargs="?", const=SWEEP_AS_FILED, type=sweep_runs, metavar="N",
                   help="also run the [verify.sweep] robustness sweep: N (a positive integer) Monte Carlo runs, "
                        "default the file's runs; a grid sweep runs every plant of its grid, so N may be omitted "
                        "or must equal the grid size (put --sweep after the gain file)")
    p.add_argument("--workers", type=int, default=2, help="sweep worker processes (default 2)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="run the sweep on the Dask scheduler at ADDRESS (tcp://host:8786), or local:K for a "
                        "LocalCluster of K worker processes (needs the cluster extra: dask[distributed])")
    p.add_argument("--resume", action="store_true",
                   help="continue an interrupted sweep of the same command: run only the runs its --report "
                        "directory's partial state lacks (kept beside DIR as .DIR.sweep-partial until the report "
                        "is written)")
    p.add_argument("--no-plots", action="store_true", help="report without PNG plots (faster)")
    p.add_argument("--quiet", action="store_true", help="print the verdict only")
    p.set_defaults(func=run)


def _print_result(result, quiet: bool) -> None:
    for run in result.runs:
        print(f"scenario {run.definition.name}: {'pass' if run.passed else 'FAIL'}")
        if quiet:
            continue
        for c in run.verdict.checks:
            print(f"  {'ok  ' if c.passed else 'FAIL'} {c.name}: {c.reason}")
        for c in run.verdict.skipped:
            print(f"  skip {c.name}: {c.reason}")


def run(args: argparse.Namespace) -> int:
    """Verify a gain file's controller on the nonlinear plant through its scenarios (``compliantctl verify``).

    Loads the target (:func:`compliantctl.verifier.load_target`), runs every scenario
    (:func:`compliantctl.verify.runner.verify_target`) and prints one line per scenario and, unless
    ``quiet``, per check; with ``sweep`` runs the robustness sweep too; with ``report`` writes the
    report directory (the worst sweep run simulated again for its plots); prints the verdict.

    Parameters
    ----------
    args : argparse.Namespace
        The parsed command line: ``gain_file``; ``scenario`` (str or None) the scenario file;
        ``plant`` (str or None) the plant file to verify on instead of the recorded one;
        ``report`` (str or None) the report directory; ``sweep`` (int or None: None no sweep,
        :data:`SWEEP_AS_FILED` the file's ``[verify.sweep]`` as written, else the number of
        runs); ``workers`` (int >= 1) sweep worker processes; ``resume`` (bool) keep the runs an
        interrupted sweep with the same ``report`` finished (:class:`~compliantctl.io.sweep_state.SweepState`)
        and run the rest; ``no_plots`` (bool) a report without PNG plots; ``quiet`` (bool) print
        the verdicts only.

    Returns
    -------
    int
        0 every spec passes, 1 a spec fails, 3 inconclusive (sweep runs lost, and the finished
        ones do not decide). Bad input (``workers < 1``, ``--sweep`` without a ``[verify.sweep]``
        table or with a wrong grid count, a bad gain, plant or scenario file) raises a
        :class:`~compliantctl.errors.CompliantCtlError`, which
        :func:`compliantctl.cli.main.main` answers with exit 2.
    """
    if args.workers < 1:
        raise ScenarioError(f"--workers: expected an integer >= 1, got {args.workers}")
    target = load_target(args.gain_file, args.scenario, plant_file=args.plant)
    if args.sweep is not None and target.verify.sweep is None:
        raise ScenarioError(f"{target.verify.source}: --sweep needs a [verify.sweep] table naming the uncertain "
                            "parameters (see compliantctl.io.scenario_file)")
    if args.sweep is not None:
        _check_sweep_count(args.sweep, target.verify.sweep, target.verify.source)
        check_sweep_parameters(target.verify.sweep, target.model, where=target.verify.source)  # before any run
    if args.scheduler is not None and args.sweep is None:
        raise ScenarioError(f"--scheduler {args.scheduler}: only a sweep runs on a cluster; add --sweep [N]")
    if getattr(args, "resume", False) and (args.sweep is None or not args.report):
        raise ScenarioError("--resume continues an interrupted sweep from the partial state beside its report "
                            "directory; give the same --sweep [N] and --report DIR as the interrupted command")
    executor = dask_executor(args.scheduler) if args.scheduler is not None else None
    try:
        return _verify(args, target, executor)
    finally:
        if executor is not None:
            executor.shutdown()


def _verify(args: argparse.Namespace, target, executor) -> int:
    if not args.quiet:
        print(f"verifying {args.gain_file} on plant {target.model.name!r}; scenarios from {target.scenario_origin}")
        for note in target.notes:
            print(f"  note: {note}")
    result = verify_target(target)
    _print_result(result, args.quiet)
    sweep = state = None
    if args.sweep is not None:
        runs = None if args.sweep == SWEEP_AS_FILED else args.sweep
        done: tuple = ()
        if args.report:  # finished batches are kept beside the report directory until it is written
            state = SweepState(args.report, sweep_identity(target, target.verify.sweep, runs))
            if getattr(args, "resume", False):
                done = state.load()
                print(f"resuming the sweep: {len(done)} run(s) finished earlier are kept, the rest run now")
            if not done:
                state.start()
        sweep = run_sweep(target, runs=runs, workers=args.workers, executor=executor, progress=not args.quiet,
                          done=done, on_batch=state.save if state is not None else None)
        print(sweep.summary_text())
        if not args.quiet:
            print(f"sweep wall time {sweep.wall_time:.1f} s on {sweep.workers} worker(s)")
    if args.report:
        worst = None
        if sweep is not None and sweep.runs:
            worst = replay(target, sweep.worst(1)[0])  # the worst case, simulated again in full for its plots
        where = write_report(result, args.report, sweep=sweep, worst=worst, plots=not args.no_plots)
        print(f"report written to {where}")
        if state is not None and sweep.complete:
            state.remove()  # the report holds every run now; lost runs keep the state for a --resume
    verdict = overall_verdict(result, sweep)
    code = {"PASS": 0, "FAIL": 1, "INCONCLUSIVE": 3}[verdict]
    if verdict == "INCONCLUSIVE":
        verdict += (f" ({len(sweep.lost)} of {sweep.planned_runs} sweep runs lost; the finished "
                    f"{sweep.total_runs} do not decide)")
    print(f"verdict: {verdict}")
    sys.stdout.flush()
    return code
