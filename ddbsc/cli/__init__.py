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
from . import bench, compare, import_svg, new, render, run, scenes, schema, sweep, validate
from .common import (
    EXIT_INTERRUPTED,
    EXIT_USAGE,
    add_logging_arguments,
    configure_logging,
    error,
    log_level,
)

#: The commands in the order of ``ddbsc --help``.
COMMANDS = {
    "scenes": scenes,
    "run": run,
    "render": render,
    "validate": validate,
    "compare": compare,
    "sweep": sweep,
    "bench": bench,
    "new": new,
    "import-svg": import_svg,
    "schema": schema,
}


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``ddbsc`` with one sub-parser per command of :data:`COMMANDS`.

    The sub-parsers are ``parser.commands[name]``.
    """
    from .. import __version__

    parser = argparse.ArgumentParser(
        prog="ddbsc", description="Dynamic disk B-spline curves: run scenes and render them."
    )
    parser.add_argument("--version", action="version", version=f"ddbsc {__version__}")
    add_logging_arguments(parser)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")
    parser.commands = {}
    for name, command in COMMANDS.items():
        child = sub.add_parser(name, help=command.HELP, description=command.HELP)
        command.add_arguments(child)
        add_logging_arguments(child)
        parser.commands[name] = child
    return parser


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``ddbsc``; returns the exit code.

    Parameters
    ----------
    argv : list of str, optional
        Arguments without the program name; default ``sys.argv[1:]``.
    """
    parser = build_parser()
    try:
        args, extra = parser.parse_known_args(argv)
        if extra:  # told under the command's usage, not the top level's
            parser.commands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as exc:  # argparse: --help, --version (0) or a usage error (2)
        return int(exc.code or 0)
    configure_logging(log_level(args))
    try:
        return COMMANDS[args.command].run(args)
    except DDBSCError as err:  # SceneError included: bad input, one line
        error(str(err))
        return EXIT_USAGE
    except KeyboardInterrupt:
        print("\ninterrupted", file=sys.stderr)
        return EXIT_INTERRUPTED


__all__ = ["COMMANDS", "build_parser", "main"]
