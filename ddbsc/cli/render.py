"""``ddbsc render DIR``: PNG frames, a GIF, a video, the energy plot and SVGs of a run."""

from __future__ import annotations

import argparse
import warnings
from pathlib import Path

from .common import EXIT_OK, warning

HELP = "PNG frames, GIF, video, energy plot and SVGs of a run"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The run's folder, the backend, and how the pictures and animations look and play."""
    parser.add_argument("folder", metavar="DIR", help="output folder of `ddbsc run`")
    parser.add_argument("--backend", choices=("auto", "pyvista", "matplotlib"), default="auto")
    parser.add_argument(
        "--video",
        metavar="FILE",
        help="also write a video: .mp4 (H.264), .webm (VP9) or .mov (ProRes; alpha with "
        "--background transparent, as .webm)",
    )
    parser.add_argument(
        "--speed",
        type=float,
        default=1.0,
        metavar="S",
        help="playback speed of the GIF and the video: 1 is real time (default), 2 twice as fast",
    )
    parser.add_argument(
        "--fps",
        type=float,
        metavar="F",
        help="frame rate of the GIF and the video (default: the GIF shows each frame for its "
        "simulated interval, the video is at 30); playback stays at --speed",
    )
    parser.add_argument("--size", metavar="WxH", help="picture size in pixels, e.g. 1280x720")
    parser.add_argument(
        "--view",
        metavar="XMIN,XMAX,YMIN,YMAX",
        help="the window to frame, in scene units, e.g. -1,4,-2,2 (default: everything the "
        "run covers, with a margin)",
    )
    parser.add_argument(
        "--style",
        choices=("debug", "clean"),
        default="debug",
        help="debug: the paper's figures with skeleton and control circles (default); "
        "clean: the filled shapes and their outline only",
    )
    parser.add_argument(
        "--background",
        metavar="COLOR",
        help="#rrggbb, a colour name or 'transparent' (PNG frames with alpha); default dark "
        "(debug) or white (clean)",
    )


def run(args: argparse.Namespace) -> int:
    """Render the folder (see :func:`ddbsc.output.render.render`); its warnings go to stderr."""
    from ..output.render import parse_size, parse_view, render

    size = parse_size(args.size) if args.size is not None else None
    view = parse_view(args.view) if args.view is not None else None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", RuntimeWarning)
        written = render(
            args.folder,
            backend=args.backend,
            fps=args.fps,
            speed=args.speed,
            size=size,
            style=args.style,
            background=args.background,
            video=args.video,
            view=view,
        )
    for caught_warning in caught:
        warning(caught_warning.message)
    out = Path(args.folder) / "render"
    print(
        f"wrote {len(written['png'])} PNG frames, {out / 'animation.gif'}, "
        f"{len(written['svg']) - 1} SVG outlines and {out / 'animation.svg'}"
        + (f", {written['video'][0]}" if written["video"] else "")
        + (f" and {written['energy'][0]}" if written["energy"] else "")
    )
    return EXIT_OK
