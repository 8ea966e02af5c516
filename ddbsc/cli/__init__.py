"""The ``ddbsc`` command: list and run scenes, render their output, run the validation.

Exit codes: 0 success, 1 the simulation failed (what was written is kept), 2 bad input
(scene file, arguments, folder, a limit of :mod:`ddbsc.limits`), 130 interrupted with Ctrl-C,
143 terminated by SIGTERM (finished frames are kept either way).

Only the standard library and the command modules (which import the engine when they run)
are imported before :func:`main` has set its signal handlers, so that Ctrl-C at any moment,
even while numpy and numba load, ends with one line and exit code 130. Warnings (numpy's
RuntimeWarnings) are held back: after an error only its line is printed, otherwise each
distinct warning once as ``ddbsc: warning: ...``.

Each command is a module of this package (:data:`COMMANDS`) with ``HELP`` (its line in
``ddbsc --help``), ``add_arguments(parser)`` and ``run(args) -> int`` (the exit code); the
shared pieces are in :mod:`ddbsc.cli.common`. This module only wires the commands into
argparse and turns the errors they raise into exit codes.
"""

from __future__ import annotations

import argparse
import importlib
import re
import signal
import sys
import threading
import warnings
from types import ModuleType

from ..errors import DDBSCError, Terminated
from .common import (
    EXIT_FAILED,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_TERMINATED,
    EXIT_USAGE,
    add_logging_arguments,
    configure_logging,
    error,
    log_level,
    warning,
)

#: The commands in the order of ``ddbsc --help`` (modules of this package).
NAMES = (
    "scenes",
    "run",
    "render",
    "validate",
    "compare",
    "sweep",
    "bench",
    "new",
    "import-svg",
    "schema",
)


def commands() -> dict[str, ModuleType]:
    """The command modules by name (:data:`NAMES`), imported when first asked for: after
    :func:`main` has set its signal handlers."""
    return {name: importlib.import_module(f".{name.replace('-', '_')}", __name__) for name in NAMES}


def __getattr__(name: str):
    if name == "COMMANDS":  # every command module at once, for code that reads the mapping
        return commands()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def build_parser() -> argparse.ArgumentParser:
    """The parser of ``ddbsc`` with one sub-parser per command of :data:`NAMES`.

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
    for name, command in commands().items():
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
    with _signals() as signals, warnings.catch_warnings(record=True) as caught:
        try:
            code = _main(argv, signals)
        except KeyboardInterrupt as err:  # e.g. while the engine was still being imported
            terminated = isinstance(err, Terminated)
            print("\nterminated" if terminated else "\ninterrupted", file=sys.stderr)
            code = EXIT_TERMINATED if terminated else EXIT_INTERRUPTED
    if code in (EXIT_OK, EXIT_INTERRUPTED, EXIT_TERMINATED):
        for text in dict.fromkeys(str(w.message) for w in caught):
            warning(" ".join(text.split()))
    return code


#: Options whose value is a list of numbers that may start with a minus sign.
NUMBER_LISTS = ("--view",)


def _joined(argv: list[str]) -> list[str]:
    """``--view -1,4,-2,2`` as ``--view=-1,4,-2,2``: argparse takes a value that starts with
    ``-`` (and is not one number) for an option."""
    out, k = [], 0
    while k < len(argv):
        if argv[k] == "--":  # what follows is positional
            return out + argv[k:]
        value = argv[k + 1] if k + 1 < len(argv) else ""
        if argv[k] in NUMBER_LISTS and re.match(r"-?([\d.]|inf|nan)", value, re.IGNORECASE):
            out.append(f"{argv[k]}={argv[k + 1]}")
            k += 2
        else:
            out.append(argv[k])
            k += 1
    return out


def _load_engine(signals: _signals | None) -> None:
    """Import the numerical libraries (numpy, scipy, numba) under the signal handlers, then
    raise an interrupt that came while they loaded and was lost in them (:meth:`_signals.check`)."""
    try:
        import scipy  # noqa: F401  (numba imports scipy inside a try that swallows errors)

        from .. import jit  # noqa: F401  (numba)
    except ImportError:  # an interrupt turned into an import error is an interrupt
        if signals is not None:
            signals.check()
        raise
    if signals is not None:
        signals.check()


def _main(argv: list[str] | None, signals: _signals | None = None) -> int:
    parser = build_parser()
    argv = _joined(list(sys.argv[1:] if argv is None else argv))
    try:
        args, extra = parser.parse_known_args(argv)
        if extra:  # told under the command's usage, not the top level's
            parser.commands[args.command].error(f"unrecognized arguments: {' '.join(extra)}")
    except SystemExit as exc:  # argparse: --help, --version (0) or a usage error (2)
        return int(exc.code or 0)
    configure_logging(log_level(args))
    try:
        _load_engine(signals)
        return commands()[args.command].run(args)
    except DDBSCError as err:  # SceneError included: bad input, one line
        error(str(err))
        return EXIT_USAGE
    except MemoryError:
        error(
            "out of memory; use fewer disks or curves, a coarser grid or fewer frames "
            "(DDBSC_MAX_MEMORY_GB is the limit a run is checked against before it starts)"
        )
        return EXIT_FAILED
    except OSError as err:  # a folder that cannot be written (full disk, permissions)
        where = f"{err.filename}: " if err.filename else ""
        error(f"cannot write: {where}{err.strerror or err}")
        return EXIT_USAGE


class _signals:
    """SIGTERM raises :class:`Terminated`, SIGINT :class:`KeyboardInterrupt`, each once.

    A second signal is dropped, so that what the first one started (writing the summary
    and the collections of the frames so far) is not cut short. A SIGINT that was ignored
    when the process started (a background job without job control) stays ignored. The
    handlers are set only in the main thread and put back on exit.
    """

    def __enter__(self):
        self.previous = {}
        if threading.current_thread() is not threading.main_thread():
            return self
        self.fired = False
        for sig, kind in ((signal.SIGINT, KeyboardInterrupt), (signal.SIGTERM, Terminated)):
            current = signal.getsignal(sig)
            if sig == signal.SIGINT and current is not signal.default_int_handler:
                continue
            if sig == signal.SIGTERM and current is not signal.SIG_DFL:
                continue
            self.previous[sig] = signal.signal(sig, self._handler(kind))
        return self

    def _handler(self, kind):
        def handle(signum, frame):
            if self.fired:
                return
            self.fired = True
            self.pending = kind
            raise kind()

        return handle

    def check(self) -> None:
        """Raise again an interrupt that library code swallowed.

        The handler raises in whatever Python code runs when the signal comes; during an
        import that can be a callback of a C extension's initialisation, and C code that
        clears the error it sees there (a failed attribute lookup with a fallback) drops
        the interrupt without a trace. Called once the engine's libraries are loaded.
        """
        kind, self.pending = getattr(self, "pending", None), None
        if kind is not None:
            raise kind()

    def __exit__(self, *exc):
        for sig, handler in self.previous.items():
            signal.signal(sig, handler)


__all__ = ["NAMES", "build_parser", "commands", "main"]
