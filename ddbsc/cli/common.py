"""Pieces shared by the ``ddbsc`` commands: exit codes, the error printer, run overrides."""

from __future__ import annotations

import argparse
import sys

#: Exit codes of every command: success, the simulation failed (what was written is kept),
#: bad input (scene file, arguments, folder, a limit), interrupted with Ctrl-C, terminated
#: by SIGTERM (128 + the signal's number, as a shell reports it).
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143


def error(message: str) -> None:
    """Print ``ddbsc: error: message`` on stderr (one line per error, no traceback)."""
    print(f"ddbsc: error: {message}", file=sys.stderr)


def warning(message: object) -> None:
    """Print ``ddbsc: warning: message`` on stderr."""
    print(f"ddbsc: warning: {message}", file=sys.stderr)


def run_overrides(args: argparse.Namespace) -> dict:
    """Scene overrides of the ``--steps``, ``--dt`` and ``--every`` options that were given.

    Parameters
    ----------
    args : argparse.Namespace
        With ``steps``, ``dt`` and ``every`` (None when not given).

    Returns
    -------
    dict
        Key path -> value, for :func:`ddbsc.scenes.load_scene`.
    """
    pairs = (
        ("simulation.steps", args.steps),
        ("simulation.dt", args.dt),
        ("output.every", args.every),
    )
    return {key: value for key, value in pairs if value is not None}
