"""Animations of drawn frames: their timing (real time, scaled by a speed), animated GIF
and video (MP4, WebM, MOV through imageio-ffmpeg), and PNG files.

Playback is in real time by default: the GIF shows every frame for the simulated time
until the next one, the video resamples the frames at its frame rate; ``speed`` scales
both (2 plays twice as fast).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..export import atomic_write
from ..reader import RenderError

#: Video containers and how they are encoded (codec, pixel format, pixel format with alpha).
VIDEO_FORMATS = {
    ".mp4": ("libx264", "yuv420p", None),
    ".webm": ("libvpx-vp9", "yuv420p", "yuva420p"),
    ".mov": ("prores_ks", "yuv422p10le", "yuva444p10le"),
}
#: Frame rate of a video when none is given, and the highest of a GIF (browsers slow down
#: GIF frames shorter than 20 ms).
VIDEO_FPS, GIF_MAX_FPS = 30.0, 50.0


def playback(times, speed: float = 1.0, fps: float | None = None):
    """Which frame to show at each step of an animation, and for how long.

    Parameters
    ----------
    times : sequence of float
        Simulated time of each frame, increasing.
    speed : float
        Playback speed: 1 is real time, 2 twice as fast.
    fps : float, optional
        Resample at this frame rate (a video's); by default every frame is shown for the
        simulated time until the next one (the last for the mean interval), resampled at
        :data:`GIF_MAX_FPS` where frames are closer than that.

    Returns
    -------
    indices : list of int
        Frame shown at each step.
    durations : list of float
        Seconds each step is shown.
    """
    t = np.asarray(times, dtype=float)
    if not (np.isfinite(speed) and speed > 0):
        raise RenderError(f"speed must be a number > 0, got {speed}")
    if fps is not None and not (np.isfinite(fps) and fps > 0):
        raise RenderError(f"fps must be a number > 0, got {fps}")
    if len(t) == 1:
        return [0], [1.0 / (fps or VIDEO_FPS)]
    span = (t[-1] - t[0]) / speed
    gaps = np.diff(t) / speed
    if fps is None and gaps.min() >= 1.0 / GIF_MAX_FPS:
        return list(range(len(t))), [*gaps.tolist(), float(gaps.mean())]
    rate = fps or GIF_MAX_FPS
    count = int(math.floor(span * rate + 1e-9)) + 1
    clock = t[0] + np.arange(count) * speed / rate
    indices = np.searchsorted(t, clock + 1e-9 * (t[-1] - t[0]), side="right") - 1
    return indices.tolist(), [1.0 / rate] * count


def _centiseconds(durations) -> list[int]:
    """Durations in milliseconds on GIF's 10 ms grid, rounded without drifting."""
    ends = np.round(np.cumsum(durations) * 100.0).astype(int)
    cs = np.diff(np.concatenate([[0], ends]))
    return (np.maximum(cs, 2) * 10).tolist()


def write_gif(path: Path, images: list[np.ndarray], fps=None, durations=None) -> Path:
    """Animated GIF of equally sized RGB(A) frames, looping.

    Give ``durations`` (seconds per frame) or a frame rate ``fps``.
    """
    import imageio.v3 as iio

    if durations is None:
        durations = [1.0 / float(fps)] * len(images)
    ms = _centiseconds(durations)
    frames = np.stack(images)
    kwargs = {"duration": ms if len(ms) > 1 else ms[0], "loop": 0}
    if frames.shape[-1] == 4:
        kwargs["disposal"] = 2  # transparent frames: clear before drawing the next one
    return atomic_write(path, lambda tmp: iio.imwrite(tmp, frames, extension=".gif", **kwargs))


def check_video(path: Path, alpha: bool) -> None:
    """Raise :class:`RenderError` if a video cannot be written at ``path`` (its suffix, an
    alpha channel in MP4, imageio-ffmpeg missing), before any frame is drawn."""
    suffix = path.suffix.lower()
    if suffix not in VIDEO_FORMATS:
        raise RenderError(
            f"{path}: a video must end in {', '.join(VIDEO_FORMATS)} (MP4: H.264, WebM: VP9, "
            "MOV: ProRes)"
        )
    if alpha and VIDEO_FORMATS[suffix][2] is None:
        raise RenderError(
            f"{path}: MP4 (H.264) has no alpha channel; for a transparent background write "
            ".webm or .mov, or give the background a colour"
        )
    try:
        import imageio_ffmpeg  # noqa: F401
    except ImportError:
        raise RenderError('a video needs imageio-ffmpeg: pip install "ddbsc[render]"') from None
    if not path.parent.is_dir():
        raise RenderError(f"{path}: no folder {path.parent} to write the video to")


def write_video(path: Path, images: list[np.ndarray], fps: float) -> Path:
    """A video of equally sized frames: ``.mp4`` (H.264), ``.webm`` (VP9) or ``.mov``
    (ProRes); RGBA frames keep their alpha in WebM and MOV.

    Raises
    ------
    RenderError
        For another suffix, an alpha channel in MP4, or without ``imageio-ffmpeg``.
    """
    path = Path(path)
    alpha = images[0].shape[-1] == 4
    check_video(path, alpha)
    import imageio_ffmpeg

    codec, pixels, alpha_pixels = VIDEO_FORMATS[path.suffix.lower()]
    h, w = images[0].shape[:2]
    params = ["-profile:v", "4444"] if codec == "prores_ks" and alpha else []
    if codec == "libvpx-vp9":
        params += ["-b:v", "0", "-crf", "30"]
    params += ["-f", path.suffix.lower()[1:]]  # the temporary file's name has no suffix to go by

    def write(tmp):
        _encode(
            imageio_ffmpeg, tmp, images, (w, h), alpha, alpha_pixels, pixels, fps, codec, params
        )

    return atomic_write(path, write)


def _encode(imageio_ffmpeg, tmp, images, size, alpha, alpha_pixels, pixels, fps, codec, params):
    writer = imageio_ffmpeg.write_frames(
        str(tmp),
        size,
        pix_fmt_in="rgba" if alpha else "rgb24",
        pix_fmt_out=alpha_pixels if alpha else pixels,
        fps=fps,
        codec=codec,
        macro_block_size=1,
        output_params=params,
        quality=None if codec != "libx264" else 8,
    )
    writer.send(None)
    try:
        for image in images:
            writer.send(np.ascontiguousarray(image))
    finally:
        writer.close()


def write_png(path: Path, image: np.ndarray) -> Path:
    """Atomically write an RGB(A) image as a PNG (never through a link at ``path``)."""
    import imageio.v3 as iio

    return atomic_write(path, lambda tmp: iio.imwrite(tmp, image, extension=".png"))
