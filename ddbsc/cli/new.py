"""``ddbsc new NAME``: write a commented starting scene that runs."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from ..errors import DDBSCError
from .common import EXIT_OK

HELP = "write a commented starting scene (new NAME --template stroke|hair|pole)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The name, the template, where to write and ``--force``."""
    from ..scenes.reference import TEMPLATES

    parser.add_argument("name", metavar="NAME", help="scene name, or a path ending in .toml")
    parser.add_argument(
        "--template",
        choices=tuple(TEMPLATES),
        default="stroke",
        help="; ".join(f"{k}: {v}" for k, v in TEMPLATES.items()) + " (default: stroke)",
    )
    parser.add_argument("-o", "--output", metavar="FILE", help="file to write (NAME.toml)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing file")


def run(args: argparse.Namespace) -> int:
    """Write the scene file.

    Raises
    ------
    DDBSCError
        For a name that is not a simple word, an existing file (without ``--force``) or a
        file that cannot be written (exit code 2).
    """
    from ..scenes.reference import new_scene

    given = Path(args.name)
    name = given.stem if given.suffix == ".toml" else args.name
    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9_.-]*", name):
        raise DDBSCError(
            f"new: {args.name!r}: a scene name is letters, digits, '_', '-' and '.' "
            "(give a path ending in .toml to choose the folder)"
        )
    path = (
        Path(args.output)
        if args.output
        else (given if given.suffix == ".toml" else Path(f"{name}.toml"))
    )
    if path.exists() and not args.force:
        raise DDBSCError(f"new: {path} exists; give --force to overwrite it")
    try:
        path.write_text(new_scene(name, args.template, str(path)))
    except OSError as err:
        raise DDBSCError(f"new: cannot write {path}: {err.strerror or err}") from None
    print(f"wrote {path} ({args.template}); run it with: ddbsc run {path}")
    return EXIT_OK
