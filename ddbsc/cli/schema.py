"""``ddbsc schema``: a JSON Schema of scene files, or the Markdown scene reference."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from ..errors import DDBSCError
from .common import EXIT_OK

HELP = "write a JSON Schema of scene files (or the scene reference in Markdown)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The output file and the format."""
    parser.add_argument("-o", "--output", metavar="FILE", help="write to FILE (default: stdout)")
    parser.add_argument(
        "--format",
        choices=("json", "markdown"),
        default="json",
        help="json: a JSON Schema (draft 2020-12); markdown: docs/scenes.md",
    )


def run(args: argparse.Namespace) -> int:
    """Write the schema or the reference.

    Raises
    ------
    DDBSCError
        If the file cannot be written (exit code 2).
    """
    from ..scenes import loader  # noqa: F401  (registers the built-in types)
    from ..scenes.reference import json_schema, markdown

    text = json.dumps(json_schema(), indent=2) + "\n" if args.format == "json" else markdown()
    if args.output is None:
        sys.stdout.write(text)
        return EXIT_OK
    try:
        Path(args.output).write_text(text)
    except OSError as err:
        raise DDBSCError(f"cannot write {args.output}: {err.strerror or err}") from None
    print(f"wrote {args.output}")
    return EXIT_OK
