"""``ddbsc render DIR``: PNG frames, a GIF, the energy plot and SVG outlines of a run."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

from .common import EXIT_OK, warning

HELP = "PNG frames, GIF, energy plot and SVGs of a run"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The run's folder, the backend and the GIF's frame rate."""
    parser.add_argument("folder", metavar="DIR", help="output folder of `ddbsc run`")
    parser.add_argument("--backend", choices=("auto", "pyvista", "matplotlib"), default="auto")
    parser.add_argument("--fps", type=float, default=10.0, help="GIF frame rate")


def run(args: argparse.Namespace) -> int:
    """Render the folder (see :func:`ddbsc.output.render.render`); its warnings go to stderr."""
    from ..output.render import render

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        written = render(args.folder, backend=args.backend, fps=args.fps)
    for caught_warning in caught:
        warning(caught_warning.message)
    out = Path(args.folder) / "render"
    print(
        f"wrote {len(written['png'])} PNG frames, {out / 'animation.gif'}, "
        f"{len(written['svg'])} SVG outlines"
        + (f" and {written['energy'][0]}" if written["energy"] else "")
    )
    return EXIT_OK
