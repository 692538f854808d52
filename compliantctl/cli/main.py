"""Entry point of the ``compliantctl`` command.

Each command lives in its own module with a ``register(subparsers)`` function that adds its
parser and sets ``func``; ``func(args)`` returns the exit code.

Exit codes, the same for every command:

- 0: done; every check or spec passes.
- 1: a check or spec fails (a verdict).
- 2: bad input: an error of the toolbox (:class:`~compliantctl.errors.CompliantCtlError`)
  or a bad command line, printed in one line without a traceback.
- 3: internal error: any other exception (a bug, or a result the toolbox could not reach, such
  as a sweep whose worker died), printed in one line; ``--debug`` or ``COMPLIANTCTL_DEBUG=1``
  prints the traceback too.
- 130: interrupted (Ctrl-C), as a shell reports SIGINT.
"""

from __future__ import annotations

import argparse
import importlib
import os
import sys
import traceback

from .. import __version__
from ..errors import CompliantCtlError

__all__ = ["EXIT_OK", "EXIT_FAILED", "EXIT_BAD_INPUT", "EXIT_INTERNAL", "EXIT_INTERRUPTED", "DEBUG_VARIABLE",
           "COMMANDS", "build_parser", "main"]

EXIT_OK, EXIT_FAILED, EXIT_BAD_INPUT, EXIT_INTERNAL, EXIT_INTERRUPTED = 0, 1, 2, 3, 130
#: Environment variable that, set to a non-empty value other than ``0``, prints tracebacks.
DEBUG_VARIABLE = "COMPLIANTCTL_DEBUG"

#: Every command, in the order ``--help`` lists them: (name, its module in compliantctl.cli, the
#: one-line help of ``--help``). A command's module is imported only when the command is run
#: (or by :func:`build_parser` without ``argv``), so ``compliantctl --help`` and the light commands
#: do not load python-control, matplotlib, CasADi or Pinocchio; the tests check that each line
#: here is the help its module registers.
COMMANDS = (
    ("plants", "plants_cmd", "list the shipped plant files"),
    ("parts", "parts_cmd", "list the component catalog (gearboxes, motors) with units and sources"),
    ("show", "show_cmd", "print a plant's joint-side parameters, signals and natural frequencies"),
    ("bode", "analysis_cmd", "plot a Bode grid of a plant's channels to an image file"),
    ("modes", "analysis_cmd", "print a plant's modes, resonances, anti-resonances and bandwidth guide"),
    ("decouple", "analysis_cmd", "tune the waist decoupling gain lambda (G_dec) over a frequency band"),
    ("legs", "legs_cmd", "a legs plant's operating point and unstable modes"),
    ("design", "design_cmd", "design a discrete controller from a design file and write its gain file"),
    ("gains", "gains_cmd", "inspect gain files"),
    ("analyze", "analyze_cmd", "closed-loop analysis of a gain file: loops, disk margins, S and T, Nichols"),
    ("verify", "verify_cmd", "run a gain file's controller on the nonlinear plant through its scenarios"),
    ("pattern", "pattern_cmd", "generate a walking or quasi-dancing pattern (ZMP preview control, two stages)"),
    ("impact", "impact_cmd", "worst impact configurations and joint-stiffness tuning of a compliant arm/leg"),
    ("export", "export_cmd", "write a gain file's runtime as C99, YARP or ROS 2 parameters, or a plant as a MuJoCo model"),
)


def _named_command(argv: list[str]) -> str | None:
    """The command ``argv`` names (its first argument that is not an option), or None."""
    return next((a for a in argv if not a.startswith("-")), None)


def build_parser(argv: list[str] | None = None) -> argparse.ArgumentParser:
    """The ``compliantctl`` argument parser with every command registered.

    Each command module's ``register(sub)`` adds its parser, in the order ``--help`` lists them
    (:data:`COMMANDS`). With ``argv``, only the module of the command it names is imported; the
    other commands are listed by ``--help`` with their one-line help and loaded when named. The
    modules are imported here, so that a Ctrl-C while they load is answered by :func:`main`
    with exit 130.

    Parameters
    ----------
    argv : list of str, optional
        The command line about to be parsed; default: import and register every command.

    Returns
    -------
    argparse.ArgumentParser
        The parser, with ``--version`` and ``--debug``; a parsed command carries ``command`` and
        ``func`` (the command's ``run(args)``, returning the exit code).
    """
    parser = argparse.ArgumentParser(prog="compliantctl",
                                     description="Design and verify controllers of robots with compliant joints. "
                                                 "Exit codes: 0 ok, 1 a check fails, 2 bad input, 3 internal "
                                                 "error, 130 interrupted.")
    parser.add_argument("--version", action="version", version=f"compliantctl {__version__}")
    parser.add_argument("--debug", action="store_true",
                        help=f"print the traceback of an internal error (or set {DEBUG_VARIABLE}=1)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    named = None if argv is None else _named_command(argv)
    wanted = {module for name, module, _ in COMMANDS if argv is None or name == named}
    loaded: set[str] = set()
    for name, module, help_line in COMMANDS:
        if module in loaded:
            continue  # registered with an earlier command of the same module
        if module in wanted:
            # imported here, inside main's try: a Ctrl-C while the rooms load is answered with exit 130
            importlib.import_module(f"{__package__}.{module}").register(sub)
            loaded.add(module)
        else:  # listed by --help; its module is loaded only when the command is named
            sub.add_parser(name, help=help_line, add_help=False)
    return parser


def _debug_requested(argv: list[str]) -> bool:
    env = os.environ.get(DEBUG_VARIABLE, "").strip()
    return (env not in ("", "0")) or "--debug" in argv


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit code.

    Parameters
    ----------
    argv : list of str, optional
        Arguments after the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        0 ok, 1 failed check or spec, 2 bad input, 3 internal error, 130 interrupted.
    """
    argv = list(sys.argv[1:] if argv is None else argv)
    debug = _debug_requested(argv)
    command = "compliantctl"
    try:
        parser = build_parser(argv)
        # --debug is accepted anywhere on the line (before or after the command)
        args = parser.parse_args([a for a in argv if a != "--debug"])
        if args.command:
            command = f"compliantctl {args.command}"
        if not getattr(args, "func", None):
            parser.print_help()
            return EXIT_BAD_INPUT
        return int(args.func(args) or 0)
    except CompliantCtlError as exc:
        print(f"{command}: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        print(f"\n{command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except SystemExit as exc:  # argparse (2 on a bad command line, 0 for --help/--version)
        code = exc.code
        return code if isinstance(code, int) else (0 if code is None else EXIT_BAD_INPUT)
    except Exception as exc:  # anything else is a bug or an unreachable result, never a verdict
        if debug:
            traceback.print_exc(file=sys.stderr)
        message = " ".join(str(exc).split()) or "(no message)"
        print(f"compliantctl: internal error: {type(exc).__name__}: {message} "
              f"(run with --debug or {DEBUG_VARIABLE}=1 for the traceback)", file=sys.stderr)
        return EXIT_INTERNAL


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
