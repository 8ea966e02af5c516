"""The spellings of ``ddbsc render``'s options that the library takes too: a picture size
(``"1280x720"``) and a window (``"-1,4,-2,2"``). The command's arguments are
:mod:`ddbsc.cli.render`'s; :func:`ddbsc.output.render.render` accepts the same view text.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from ..reader import RenderError


def parse_size(text: str) -> tuple[int, int]:
    """``"WxH"`` -> (W, H): even numbers of pixels from 16 to 8192 (what a video needs).

    Raises
    ------
    RenderError
    """
    try:
        w, h = (int(x) for x in str(text).lower().split("x"))
    except ValueError:
        raise RenderError(f"size {text!r}: not WIDTHxHEIGHT in pixels, e.g. 1280x720") from None
    if not (16 <= w <= 8192 and 16 <= h <= 8192) or w % 2 or h % 2:
        raise RenderError(
            f"size {text!r}: width and height must be even numbers from 16 to 8192 pixels"
        )
    return w, h


#: The height / width a --view may have (a picture of a line is of no use).
VIEW_ASPECT = (1e-3, 1e3)


def parse_view(text: str | Sequence[float]) -> tuple[float, float, float, float]:
    """``"XMIN,XMAX,YMIN,YMAX"`` (or four numbers) -> the window to frame, in scene units.

    Raises
    ------
    RenderError
        Unless four finite numbers with ``XMIN < XMAX`` and ``YMIN < YMAX``.
    """
    what = f"view {text!r}"
    try:
        parts = text.split(",") if isinstance(text, str) else list(text)
        x0, x1, y0, y1 = (float(x) for x in parts)
    except (TypeError, ValueError):
        raise RenderError(f"{what}: not XMIN,XMAX,YMIN,YMAX, e.g. -1,4,-2,2") from None
    if not all(math.isfinite(x) for x in (x0, x1, y0, y1)):
        raise RenderError(f"{what}: the four numbers must be finite")
    if not (x0 < x1 and y0 < y1):
        raise RenderError(f"{what}: XMIN must be below XMAX and YMIN below YMAX")
    width, height = x1 - x0, y1 - y0
    if not (math.isfinite(width) and math.isfinite(height)):
        raise RenderError(f"{what}: too large a window (its width or height overflows)")
    if not (VIEW_ASPECT[0] <= height / width <= VIEW_ASPECT[1]):
        low, high = VIEW_ASPECT
        raise RenderError(f"{what}: its height / width must lie from {low:g} to {high:g}")
    return x0, x1, y0, y1


#: Frame rates a GIF can play (its frame delay is in hundredths of a second).
FPS_RANGE = (0.1, 100.0)
