"""Pictures of a run's output folder: PNG frames, an animated GIF, a video, an energy plot, SVGs.

Two styles:

- ``debug`` (the default): the paper's figures, pink region, green outline, white skeleton
  and red control circles on a dark background, with the time as a title;
- ``clean``: for animation, the filled shapes with their outline only, no title.

The region of each curve takes the ``color`` of its scene entry (``summary.json``'s
``colors``) where one is given. ``background`` is a colour or ``"transparent"`` (PNG
frames with alpha, a WebM or MOV video with alpha). A sweep (a folder with
``sweep.json``) is drawn as side-by-side panels, one per run. Frames are drawn with
pyvista off-screen; where that is impossible (no OpenGL) matplotlib draws them instead,
with a warning.

Playback is in real time by default: the GIF shows every frame for the simulated time
until the next one, the video resamples the frames at its frame rate; ``speed`` scales
both (2 plays twice as fast).

The parts: :mod:`~ddbsc.output.render.style` (styles and colours),
:mod:`~ddbsc.output.render.options` (the spellings of a size and a view),
:mod:`~ddbsc.output.render.draw` (pyvista and matplotlib, the energy plot),
:mod:`~ddbsc.output.render.encode` (timing, GIF, video, PNG) and
:mod:`~ddbsc.output.render.svg`; the folder is read by :mod:`ddbsc.output.reader`.

Everything goes to ``DIR/render/``: ``frame_0000.png`` ..., ``animation.gif``,
``animation.svg`` (SMIL, plays in a browser; a vector editor opens its first frame),
``energy.png`` and ``svg/[run/]frame_0000.svg`` (each frame's filled outlines); the video
wherever ``video`` says.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Sequence
from pathlib import Path

from ..folder import FolderLock, safe_component
from ..layout import RENDER, picture_file
from ..reader import (
    PLOTTED,
    RenderError,
    Series,
    load_output,
    load_run,
    read_frame,
    read_multiblock,
)
from .draw import (
    bounds,
    disk_circles,
    draw_frame,
    draw_matplotlib,
    draw_pyvista,
    energy_plot,
    frame_bounds,
    window,
)
from .encode import (
    GIF_MAX_FPS,
    VIDEO_FORMATS,
    VIDEO_FPS,
    check_video,
    playback,
    write_gif,
    write_png,
    write_video,
)
from .options import FPS_RANGE, VIEW_ASPECT, parse_size, parse_view
from .style import (
    BACKGROUND,
    CLEAN_BACKGROUND,
    DISKS,
    OUTLINE,
    PANEL_PIXELS,
    REGION,
    SKELETON,
    STYLES,
    Style,
    make_style,
    parse_color,
)
from .svg import SVG_FPS, svg_animation_file, svg_frame


def _folder(path: Path) -> Path:
    """Create ``path`` if needed; refuse one that is a symbolic link (it could lead anywhere).

    Raises
    ------
    RenderError
        If ``path`` is a symbolic link.
    """
    if path.is_symlink():
        raise RenderError(
            f"{path}: a symbolic link; ddbsc render writes only into a real folder (remove it)"
        )
    path.mkdir(exist_ok=True)
    return path


def render(
    folder: str | os.PathLike,
    backend: str = "auto",
    fps: float | None = None,
    *,
    speed: float = 1.0,
    size: tuple[int, int] | None = None,
    style: str = "debug",
    background: str | None = None,
    video: str | os.PathLike | None = None,
    view: str | Sequence[float] | None = None,
) -> dict[str, list[Path]]:
    """Render an output folder of ``ddbsc run``.

    Parameters
    ----------
    folder : path-like
        A run folder, or a sweep folder with ``sweep.json``.
    backend : {"auto", "pyvista", "matplotlib"}
        ``"auto"`` tries pyvista and falls back to matplotlib with a warning.
    fps : float, optional
        Frame rate of the GIF and the video (default: the GIF shows each frame for its
        simulated interval, the video is at :data:`VIDEO_FPS`); playback is real time at
        any rate.
    speed : float
        Playback speed (1: real time).
    size : (int, int), optional
        Width and height of the pictures in pixels (default: 640 for the longer side of a
        panel).
    style : {"debug", "clean"}
    background : str, optional
        A colour or ``"transparent"``; default dark (debug) or white (clean).
    video : path-like, optional
        Also write a video there (``.mp4``, ``.webm`` or ``.mov``).
    view : (xmin, xmax, ymin, ymax) or "xmin,xmax,ymin,ymax", optional
        The window to frame, in scene units (default: every frame of every run with a
        margin); its height / width within :data:`VIEW_ASPECT`. It grows about its centre
        to the pictures' aspect: ``size``'s, or without one its own (a side at least 240
        pixels).

    Returns
    -------
    dict
        Written files by kind: ``"png"``, ``"gif"``, ``"video"``, ``"energy"``, ``"svg"``
        (the per-frame outlines and ``animation.svg``).

    Raises
    ------
    RenderError
        If the folder holds no completed frames, an option cannot be honoured (``backend``,
        ``fps`` outside :data:`FPS_RANGE`, a size, a colour, a video format, a view), or
        ``DIR/render`` (or a folder in it) is a symbolic link.
    FolderInUseError
        If another process is rendering the same folder.
    """
    if backend not in ("auto", "pyvista", "matplotlib"):
        raise RenderError(f"render: backend must be auto, pyvista or matplotlib, got {backend!r}")
    lo, hi = FPS_RANGE
    if fps is not None and not (
        isinstance(fps, int | float) and not isinstance(fps, bool) and lo <= fps <= hi
    ):
        raise RenderError(f"render: fps must be a number from {lo:g} to {hi:g}, got {fps!r}")
    if not (isinstance(speed, int | float) and math.isfinite(speed) and speed > 0):
        raise RenderError(f"render: speed must be a number > 0, got {speed!r}")
    look = make_style(style, background)
    if video is not None:
        check_video(Path(video), look.background is None)
    box = None if view is None else parse_view(view)
    runs = load_output(folder)
    out = _folder(Path(folder) / RENDER)
    with FolderLock(out):
        return _render(runs, out, backend, fps, speed, size, look, video, box)


def _render(runs, out: Path, backend, fps, speed, size, look, video, box=None):
    """:func:`render` of loaded runs into ``out``; ``box`` the window (None: the runs')."""
    for old in out.glob("frame_*.png"):
        old.unlink()
    box = bounds(runs) if box is None else box
    n = max(len(r.frames) for r in runs)
    svg_width = 800.0  # pixels of a panel's SVG, unless a size is given
    if size is None:
        w, h = window(box)
        size = (w * len(runs), h)
    else:
        size = (int(size[0]), int(size[1]))
        svg_width = float(size[0] // len(runs))
    pngs = [out / picture_file(k, ".png") for k in range(n)]
    images = None
    if backend in ("auto", "pyvista"):
        try:
            images = draw_pyvista(runs, box, n, size, look)
        except Exception as err:
            if backend == "pyvista":
                raise
            warnings.warn(
                f"pyvista cannot render here ({type(err).__name__}: {err}); "
                "drawing the frames with matplotlib instead",
                RuntimeWarning,
                stacklevel=2,
            )
    if images is None:
        images = draw_matplotlib(runs, box, n, size, look)
    for png, image in zip(pngs, images, strict=True):
        write_png(png, image)
    times = max(runs, key=lambda r: len(r.times)).times
    indices, durations = playback(times, speed, fps)
    gif = write_gif(out / "animation.gif", [images[i] for i in indices], durations=durations)
    written = {"png": pngs, "gif": [gif], "video": []}
    if video is not None:
        vi, _ = playback(times, speed, fps or VIDEO_FPS)
        written["video"] = [write_video(Path(video), [images[i] for i in vi], fps or VIDEO_FPS)]
    energy = energy_plot(runs, out / "energy.png")
    written["energy"] = [energy] if energy else []
    written["svg"] = []
    width = svg_width
    for run in runs:
        svg_dir = _folder(out / "svg")
        if run.label:
            svg_dir = _folder(svg_dir / safe_component(run.label))
        for k, frame in enumerate(run.frames):
            path = svg_dir / picture_file(k, ".svg")
            written["svg"].append(svg_frame(path, frame, run, box, look, width))
    longest = max(runs, key=lambda r: len(r.frames))
    animation = svg_animation_file(out / "animation.svg", longest, box, look, speed, width)
    written["svg"].append(animation)
    return written


__all__ = [
    "BACKGROUND",
    "CLEAN_BACKGROUND",
    "DISKS",
    "FPS_RANGE",
    "GIF_MAX_FPS",
    "OUTLINE",
    "PANEL_PIXELS",
    "PLOTTED",
    "REGION",
    "SKELETON",
    "STYLES",
    "SVG_FPS",
    "VIDEO_FORMATS",
    "VIDEO_FPS",
    "VIEW_ASPECT",
    "RenderError",
    "Series",
    "Style",
    "bounds",
    "check_video",
    "disk_circles",
    "draw_frame",
    "energy_plot",
    "frame_bounds",
    "load_output",
    "load_run",
    "make_style",
    "parse_color",
    "parse_size",
    "parse_view",
    "playback",
    "read_frame",
    "read_multiblock",
    "render",
    "write_gif",
    "write_png",
    "write_video",
]
