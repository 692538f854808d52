"""Entry point of the ``compliantctl`` command.

Each command lives in its own module with a ``register(subparsers)`` function that adds its
parser and sets ``func``; ``func(args)`` returns the exit code. Errors of the toolbox
(:class:`~compliantctl.errors.CompliantCtlError`) are printed without a traceback, exit 2.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from .. import __version__
from ..errors import CompliantCtlError

#: Command modules, in the order ``--help`` lists them.
COMMAND_MODULES = [
    "compliantctl.cli.plants_cmd",
    "compliantctl.cli.show_cmd",
    "compliantctl.cli.analysis_cmd",
    "compliantctl.cli.design_cmd",
    "compliantctl.cli.gains_cmd",
    "compliantctl.cli.verify_cmd",
]


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every available command registered."""
    parser = argparse.ArgumentParser(prog="compliantctl",
                                     description="Design and verify controllers of robots with compliant joints.")
    parser.add_argument("--version", action="version", version=f"compliantctl {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name in COMMAND_MODULES:
        try:
            module = importlib.import_module(name)
        except ModuleNotFoundError as exc:
            if exc.name == name:  # command not written yet
                continue
            raise
        module.register(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    """Run the CLI; returns the exit code (0 ok, 1 failed check, 2 bad input)."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except CompliantCtlError as exc:
        print(f"compliantctl {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
