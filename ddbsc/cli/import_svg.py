"""``ddbsc import-svg FILE.svg``: the strokes of a vector drawing as a scene."""

from __future__ import annotations

import argparse
import re
from pathlib import Path

from ..errors import DDBSCError
from .common import EXIT_OK, warning

HELP = "turn the strokes of an SVG file into disk B-spline curves and write a scene"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The file, the scene to write, the tolerance and the degree."""
    parser.add_argument("file", metavar="FILE.svg", help="the drawing")
    parser.add_argument("-o", "--output", metavar="SCENE.toml", help="scene to write (FILE.toml)")
    parser.add_argument(
        "--tol",
        type=float,
        metavar="T",
        help="fit tolerance in the drawing's units: every drawn disk within T of a disk of "
        "the curve (default: 2%% of the median radius, at least 1/2000 of the drawing)",
    )
    parser.add_argument("--degree", type=int, default=3, metavar="K", help="curve degree (3)")
    parser.add_argument("--name", help="scene name (default: the file's name)")
    parser.add_argument("--force", action="store_true", help="overwrite an existing scene file")


def run(args: argparse.Namespace) -> int:
    """Fit the strokes, report the errors and write the scene.

    Raises
    ------
    DDBSCError
        For a bad file, tolerance or degree, or a scene file that exists (exit code 2).
    """
    from ..scenes.svg import import_svg, scene_text

    if args.tol is not None and not args.tol > 0:
        raise DDBSCError(f"import-svg: --tol must be > 0, got {args.tol}")
    if not 1 <= args.degree <= 5:
        raise DDBSCError(f"import-svg: --degree must be 1 to 5, got {args.degree}")
    source = Path(args.file)
    out = Path(args.output) if args.output else Path(f"{source.stem}.toml")
    if out.exists() and not args.force:
        raise DDBSCError(f"import-svg: {out} exists; give --force to overwrite it")
    imported = import_svg(source, args.tol, args.degree)
    for note in imported.warnings:
        warning(note)
    name = args.name or re.sub(r"[^A-Za-z0-9_.-]", "_", source.stem)
    try:
        out.write_text(scene_text(imported, name))
    except OSError as err:
        raise DDBSCError(f"import-svg: cannot write {out}: {err.strerror or err}") from None
    for stroke, fit in zip(imported.strokes, imported.fits, strict=True):
        print(
            f"{stroke.name}: {fit.curve.n_disks} disks, fit error {fit.error:.3g} "
            f"(tol {imported.tol:.3g})"
            + (f", radii lowered by {fit.radius_change:.3g}" if fit.radius_change else "")
        )
    print(f"wrote {out}: {len(imported.fits)} curves; run it with: ddbsc run {out}")
    return EXIT_OK
