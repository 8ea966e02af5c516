"""The ``ddbsc`` command: list and run scenes, render their output, run the validation.

Exit codes: 0 success, 1 the simulation failed (what was written is kept), 2 bad input
(scene file, arguments, folder), 130 interrupted with Ctrl-C (finished frames are kept).

Each command is a module of this package (:data:`COMMANDS`) with ``HELP`` (its line in
``ddbsc --help``), ``add_arguments(parser)`` and ``run(args) -> int`` (the exit code); the
shared pieces are in :mod:`ddbsc.cli.common`. This module only wires the commands into
argparse and turns the errors they raise into exit codes.
"""

from __future__ import annotations

import argparse
import sys

from ..errors import DDBSCError
from . import bench, render, run, scenes, sweep, validate
from .common import EXIT_INTERRUPTED, EXIT_USAGE, error

#: The commands in the order of ``ddbsc --help``.
COMMANDS = {
    "scenes": scenes,
    "run": run,
    "render": render,
    "validate": validate,
    "sweep": sweep,
    "bench": bench,
}


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``ddbsc`` with one sub-parser per command of :data:`COMMANDS`."""
    parser = argparse.ArgumentParser(
        prog="ddbsc", description="Dynamic disk B-spline curves: run scenes and render them."
    )
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    for name, command in COMMANDS.items():
        command.add_arguments(sub.add_parser(name, help=command.HELP))
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ddbsc``; returns the exit code.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name; default ``sys.argv[1:]``.
    """
    try:
        args = build_parser().parse_args(argv)
    except SystemExit as exc:  # argparse: --help (0) or a usage error (2)
        return int(exc.code or 0)
    try:
        return COMMANDS[args.command].run(args)
    except DDBSCError as err:  # SceneError included: bad input, one line
        error(str(err))
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


__all__ = ["COMMANDS", "build_parser", "main"]
