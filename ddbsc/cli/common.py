"""Pieces shared by the ``ddbsc`` commands: exit codes, the error printer, run overrides."""

from __future__ import annotations

import argparse
import logging
import sys

#: Exit codes of every command: success, the simulation failed (what was written is kept),
#: bad input (scene file, arguments, folder, a limit), interrupted with Ctrl-C, terminated
#: by SIGTERM (128 + the signal's number, as a shell reports it).
EXIT_OK, EXIT_FAILED, EXIT_USAGE, EXIT_INTERRUPTED, EXIT_TERMINATED = 0, 1, 2, 130, 143


def error(message: str) -> None:
    """Print ``ddbsc: error: message`` on stderr (one line per error, no traceback)."""
    print(f"ddbsc: error: {message}", file=sys.stderr)


def warning(message: object) -> None:
    """Log ``ddbsc: warning: message`` on stderr (silenced by ``-q``)."""
    logging.getLogger("ddbsc").warning("%s", message)


#: ``--log-level`` names and the levels of ``-q``, none, ``-v`` and ``-vv``.
LOG_LEVELS = ("debug", "info", "warning", "error")


class _Format(logging.Formatter):
    def format(self, record: logging.LogRecord) -> str:
        return f"ddbsc: {record.levelname.lower()}: {record.getMessage()}"


def add_logging_arguments(parser: argparse.ArgumentParser) -> None:
    """``-v``, ``-q`` and ``--log-level``, accepted before and after the command's name.

    Their defaults are left unset (``argparse.SUPPRESS``) so that a command's own parser
    does not undo what was given before the command.
    """
    group = parser.add_argument_group("messages")
    group.add_argument(
        "-v",
        "--verbose",
        action="count",
        default=argparse.SUPPRESS,
        help="more messages on stderr: -v what is done, -vv details",
    )
    group.add_argument(
        "-q",
        "--quiet",
        action="store_true",
        default=argparse.SUPPRESS,
        help="errors only: no progress bar, no warnings",
    )
    group.add_argument(
        "--log-level", choices=LOG_LEVELS, default=argparse.SUPPRESS, help="message level"
    )


def log_level(args: argparse.Namespace) -> int:
    """The logging level of ``--log-level``, else of ``-q`` / ``-v`` (default: warnings)."""
    if getattr(args, "log_level", None):
        return getattr(logging, args.log_level.upper())
    if getattr(args, "quiet", False):
        return logging.ERROR
    return {0: logging.WARNING, 1: logging.INFO}.get(getattr(args, "verbose", 0), logging.DEBUG)


def configure_logging(level: int) -> logging.Handler:
    """Send the ``ddbsc`` loggers' messages of ``level`` and above to the current stderr.

    Replaces the handler of an earlier call (``main`` may run several times in a process).
    """
    logger = logging.getLogger("ddbsc")
    for handler in list(logger.handlers):
        if getattr(handler, "_ddbsc_cli", False):
            logger.removeHandler(handler)
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(_Format())
    handler._ddbsc_cli = True
    logger.addHandler(handler)
    logger.setLevel(level)
    return handler


def show_progress(args: argparse.Namespace) -> bool | None:
    """``progress`` for the runner: None (a bar when stderr is a terminal), False with -q."""
    return False if getattr(args, "quiet", False) or log_level(args) > logging.WARNING else None


def add_override_arguments(parser: argparse.ArgumentParser) -> None:
    """``--grid`` and ``--scheme``, shared by ``run`` and ``sweep``."""
    parser.add_argument(
        "--grid",
        metavar="GRID",
        help="assembly grid: gauss (default), gauss:Q,NV, NU,NV (the paper's uniform "
        "grid), aligned or aligned:M,NV (knot-aligned finite differences)",
    )
    from ..scenes.schema import SCENE

    schemes = SCENE["simulation"].table["scheme"].check.json_schema["enum"]
    parser.add_argument("--scheme", choices=schemes, help="time integration scheme")


def run_overrides(args: argparse.Namespace) -> dict:
    """Scene overrides of the ``--steps``, ``--dt``, ``--every``, ``--grid``, ``--scheme``
    options that were given.

    Parameters
    ----------
    args : argparse.Namespace
        With ``steps``, ``dt`` and ``every`` (None when not given), and optionally
        ``grid`` and ``scheme``.

    Returns
    -------
    dict
        Key path -> value, for :func:`ddbsc.scenes.load_scene`.
    """
    pairs = (
        ("simulation.steps", args.steps),
        ("simulation.dt", args.dt),
        ("output.every", args.every),
        ("simulation.grid", getattr(args, "grid", None)),
        ("simulation.scheme", getattr(args, "scheme", None)),
    )
    return {key: value for key, value in pairs if value is not None}
