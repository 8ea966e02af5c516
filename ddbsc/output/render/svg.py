"""The SVGs of ``ddbsc render``: each frame's filled outlines, and ``animation.svg`` (SMIL,
plays in a browser; a vector editor opens its first frame)."""

from __future__ import annotations

from pathlib import Path

from ..export import svg_animation, svg_outline
from ..reader import Series
from .draw import outlines
from .encode import GIF_MAX_FPS, playback
from .style import Style

SVG_FPS = 25.0


def svg_frame(path, frame, run: Series, box, style: Style, width) -> Path:
    loops = outlines(frame["outline"])
    return svg_outline(
        path,
        [p for _, p in loops],
        box,
        fill=[style.fill(run.colors, c) for c, _ in loops],
        stroke=[style.stroke(run.colors, c) for c, _ in loops],
        background=style.background,
        width=width,
    )


def svg_animation_file(path, run: Series, box, style: Style, speed: float, width) -> Path:
    indices, durations = playback(run.times, speed, min(SVG_FPS, GIF_MAX_FPS))
    if len(run.times) > 1:
        natural, dn = playback(run.times, speed)
        if len(natural) <= len(indices):  # fewer, uneven frames: keep them as they are
            indices, durations = natural, dn
    loops = [outlines(run.frames[i]["outline"]) for i in indices]
    curves = [c for c, _ in loops[0]]
    return svg_animation(
        path,
        [[p for _, p in frame] for frame in loops],
        durations,
        box,
        fill=[style.fill(run.colors, c) for c in curves],
        stroke=[style.stroke(run.colors, c) for c in curves],
        background=style.background,
        width=width,
    )
