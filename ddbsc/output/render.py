"""Pictures of a run's output folder: PNG frames, an animated GIF, an energy plot and SVGs.

Style of the paper's figures: pink region, green outline, white skeleton and red control
circles on a dark background. A sweep (a folder with ``sweep.json``) is drawn as side-by-side
panels, one per run. Frames are drawn with pyvista off-screen; where that is impossible (no
OpenGL) matplotlib draws them instead, with a warning.

Everything goes to ``DIR/render/``: ``frame_0000.png`` ..., ``animation.gif``,
``energy.png`` and ``svg/[run/]frame_0000.svg`` (the outline of each frame).
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import DDBSCError
from .export import SERIES, atomic_write, read_pvd, svg_outline
from .folder import FolderLock, is_safe_component, safe_component

if TYPE_CHECKING:
    import meshio

BACKGROUND = "#1b1b1f"
REGION = "#f4a6c0"
OUTLINE = "#35d04f"
SKELETON = "#ffffff"
DISKS = "#ff3030"
PANEL_PIXELS = 640


class RenderError(DDBSCError):
    """An output folder that cannot be rendered (missing or unreadable files)."""


@dataclass
class Series:
    """The frames of one run: per frame, one meshio mesh per series."""

    label: str
    folder: Path
    times: list[float]
    frames: list[dict]
    summary: dict


def load_run(folder: Path, label: str = "") -> Series:
    """Read the completed frames of one run folder (as listed by its ``.pvd`` files).

    Raises
    ------
    RenderError
        If a collection, a frame or the summary is missing or unreadable.
    """
    lists = {}
    for name in SERIES:
        pvd = folder / f"{name}.pvd"
        if not pvd.is_file():
            raise RenderError(f"{folder}: no {pvd.name}; is this the output folder of `ddbsc run`?")
        try:
            lists[name] = read_pvd(pvd)
        except (ET.ParseError, TypeError, ValueError) as err:
            raise RenderError(f"{pvd}: not a readable .pvd collection ({err})") from None
    n = min(len(v) for v in lists.values())
    if n == 0:
        raise RenderError(f"{folder}: the run has no completed frame")
    frames = [{name: read_frame(folder / lists[name][k][1]) for name in SERIES} for k in range(n)]
    times = [t for t, _ in lists["region"][:n]]
    summary_path = folder / "summary.json"
    summary = {}
    if summary_path.is_file():
        try:
            summary = json.loads(summary_path.read_text())
        except (ValueError, UnicodeDecodeError) as err:
            raise RenderError(f"{summary_path}: not readable JSON ({err})") from None
        if not isinstance(summary, dict):
            raise RenderError(f"{summary_path}: not a summary written by `ddbsc run`")
        problem = _energy_problem(summary.get("energies", {}))
        if problem:
            raise RenderError(f"{summary_path}: not a summary written by `ddbsc run` ({problem})")
    return Series(label, folder, times, frames, summary)


#: The energy series of a summary that the energy plot draws, against ``time``.
PLOTTED = ("kinetic", "potential", "total", "dissipated", "work")


def _energy_problem(energies) -> str | None:
    """What keeps a summary's ``energies`` from being plotted, or None."""
    if not isinstance(energies, dict):
        return "energies is not a table"
    if not energies.get("time"):
        return None  # nothing to plot: no energy plot
    for key in ("time", *PLOTTED):
        values = energies.get(key)
        if not isinstance(values, list):
            return f"energies has no list {key!r}"
        if len(values) != len(energies["time"]):
            return f"energies.{key} has {len(values)} values for {len(energies['time'])} times"
        if not all(isinstance(x, int | float) and not isinstance(x, bool) for x in values):
            return f"energies.{key} holds values that are not numbers"
    return None


def read_frame(path: Path) -> meshio.Mesh:
    """One frame file (VTU) of a run folder as a ``meshio.Mesh``.

    Raises
    ------
    RenderError
        If the file is missing, unreadable or holds an empty mesh.
    """
    import meshio

    if not path.is_file():
        raise RenderError(f"{path}: frame file listed in the collection is missing")
    try:
        # meshio prints its own complaint and calls sys.exit on some broken files: keep
        # its output and exit out of ours, and say it in one line instead.
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            mesh = meshio.read(path, file_format="vtu")
    except (Exception, SystemExit) as err:
        raise RenderError(f"{path}: not a readable VTU file ({type(err).__name__})") from None
    if not len(mesh.points) or not mesh.cells:
        raise RenderError(f"{path}: empty mesh")
    return mesh


def load_output(folder: str | os.PathLike) -> list[Series]:
    """All runs of an output folder: one, or one per sweep value (``sweep.json``).

    Runs of a sweep that have no output yet (the sweep stopped before them) are left out
    with a warning.
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise RenderError(f"{folder}: no such folder")
    sweep = folder / "sweep.json"
    if not sweep.is_file():
        return [load_run(folder)]
    try:
        runs = json.loads(sweep.read_text())["runs"]
        entries = [(r["dir"], str(r["label"])) for r in runs]
    except (ValueError, KeyError, TypeError, UnicodeDecodeError) as err:
        raise RenderError(f"{sweep}: not a sweep index written by `ddbsc run` ({err})") from None
    for sub, _ in entries:  # the index is read, not trusted: each run is a folder in it
        if not is_safe_component(sub):
            raise RenderError(
                f"{sweep}: not a sweep index written by ddbsc (run folder {str(sub)[:60]!r} "
                "is not a plain folder name)"
            )
    out = []
    for sub, label in entries:
        if not (folder / sub / "region.pvd").is_file():
            warnings.warn(
                f"{folder / sub}: no output (yet); left out", RuntimeWarning, stacklevel=2
            )
            continue
        out.append(load_run(folder / sub, label))
    if not out:
        raise RenderError(f"{folder}: no run of the sweep has output")
    return out


def bounds(runs: list[Series], margin: float = 0.06) -> tuple[float, float, float, float]:
    """``(xmin, xmax, ymin, ymax)`` enclosing every frame of every run, with a margin."""
    pts = np.concatenate(
        [f[s].points[:, :2] for r in runs for f in r.frames for s in ("region", "disks")]
    )
    (x0, y0), (x1, y1) = pts.min(axis=0), pts.max(axis=0)
    pad = margin * max(x1 - x0, y1 - y0, 1e-12)
    return x0 - pad, x1 + pad, y0 - pad, y1 + pad


def _frame(run: Series, k: int) -> dict:
    """Frame ``k`` of a run, holding its last frame if it has fewer."""
    return run.frames[min(k, len(run.frames) - 1)]


def _outlines(mesh) -> list[np.ndarray]:
    """The closed outline polygons of a frame's outline mesh, one per curve."""
    curve = mesh.point_data["curve"]
    return [mesh.points[curve == c, :2] for c in np.unique(curve)]


def _window(box) -> tuple[int, int]:
    x0, x1, y0, y1 = box
    aspect = (y1 - y0) / (x1 - x0)
    width = PANEL_PIXELS if aspect <= 1 else PANEL_PIXELS / aspect
    height = width * aspect
    return int(max(width, 240)) // 2 * 2, int(max(height, 240)) // 2 * 2


def _has_colour(image: np.ndarray, colour: str, tol: int = 40) -> bool:
    """True if some pixel of an RGB(A) image is within ``tol`` of ``colour`` (``"#rrggbb"``)."""
    rgb = np.array([int(colour[i : i + 2], 16) for i in (1, 3, 5)])
    return bool(np.any(np.all(np.abs(image[..., :3].astype(int) - rgb) < tol, axis=-1)))


# -- pyvista --------------------------------------------------------------------------------
def _quiet_vtk() -> None:
    try:
        from vtkmodules.vtkCommonCore import vtkLogger

        vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    except Exception:  # pragma: no cover - cosmetic only
        pass


def _draw_pyvista(runs: list[Series], box, pngs: list[Path]) -> list[np.ndarray]:
    import pyvista as pv

    pv.OFF_SCREEN = True
    _quiet_vtk()
    w, h = _window(box)
    plotter = pv.Plotter(off_screen=True, shape=(1, len(runs)), window_size=(w * len(runs), h))
    plotter.set_background(BACKGROUND)
    x0, x1, y0, y1 = box
    centre = ((x0 + x1) / 2, (y0 + y1) / 2, 0.0)
    images = []
    try:
        for k, png in enumerate(pngs):
            for i, run in enumerate(runs):
                plotter.subplot(0, i)
                frame = _frame(run, k)
                meshes = {s: pv.from_meshio(frame[s]) for s in SERIES}
                plotter.add_mesh(
                    meshes["region"], name="region", color=REGION, lighting=False, render=False
                )
                plotter.add_mesh(
                    meshes["outline"], name="outline", color=OUTLINE, line_width=3, render=False
                )
                plotter.add_mesh(
                    meshes["skeleton"], name="skeleton", color=SKELETON, line_width=2, render=False
                )
                plotter.add_mesh(
                    meshes["disks"], name="disks", color=DISKS, line_width=1.5, render=False
                )
                title = f"{run.label}  t = {run.times[min(k, len(run.times) - 1)]:.3f} s"
                plotter.add_text(
                    title.strip(), font_size=9, color="white", name="title", render=False
                )
                plotter.camera.focal_point = centre
                plotter.camera.position = (centre[0], centre[1], 10.0 * (x1 - x0))
                plotter.camera.up = (0.0, 1.0, 0.0)
                plotter.enable_parallel_projection()
                plotter.camera.parallel_scale = max((y1 - y0) / 2, (x1 - x0) / 2 * h / w)
            plotter.render()
            image = plotter.screenshot(None, return_img=True)
            write_png(png, image)
            if k == 0 and not _has_colour(image, REGION):
                # a broken OpenGL context can render nothing without raising
                raise RuntimeError("pyvista rendered an empty picture")
            images.append(image)
    finally:
        plotter.close()
    return images


# -- matplotlib -------------------------------------------------------------------------------
def draw_frame(ax, frame: dict, box, scale: float = 1.0) -> None:
    """Draw one frame (meshes by series) on a matplotlib axis in the paper's style.

    ``box`` is ``(x0, x1, y0, y1)``; ``scale`` multiplies the line widths.
    """
    from matplotlib.collections import LineCollection

    ax.set_facecolor(BACKGROUND)
    for poly in _outlines(frame["outline"]):
        ax.fill(poly[:, 0], poly[:, 1], color=REGION, zorder=1)
        closed = np.vstack([poly, poly[:1]])
        ax.plot(closed[:, 0], closed[:, 1], color=OUTLINE, lw=2 * scale, zorder=2)
    for name, colour, lw in (("skeleton", SKELETON, 1.5), ("disks", DISKS, 1.0)):
        mesh = frame[name]
        segs = mesh.points[mesh.cells[0].data][:, :, :2]
        ax.add_collection(LineCollection(segs, colors=colour, linewidths=lw * scale, zorder=3))
    ax.set_xlim(box[0], box[1])
    ax.set_ylim(box[2], box[3])
    ax.set_aspect("equal")
    ax.axis("off")


def _draw_matplotlib(runs: list[Series], box, pngs: list[Path]) -> list[np.ndarray]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w, h = _window(box)
    x0, x1, y0, y1 = box
    images = []
    for k, png in enumerate(pngs):
        fig, axes = plt.subplots(1, len(runs), figsize=(w * len(runs) / 100, h / 100), dpi=100)
        fig.patch.set_facecolor(BACKGROUND)
        for ax, run in zip(np.atleast_1d(axes), runs, strict=True):
            draw_frame(ax, _frame(run, k), box)
            t = run.times[min(k, len(run.times) - 1)]
            ax.set_title(f"{run.label}  t = {t:.3f} s".strip(), color="white", fontsize=9)
        atomic_write(png, lambda tmp, fig=fig: fig.savefig(tmp, facecolor=BACKGROUND, format="png"))
        fig.canvas.draw()
        images.append(np.asarray(fig.canvas.buffer_rgba())[..., :3].copy())
        plt.close(fig)
    return images


# -- plots and files --------------------------------------------------------------------------
def energy_plot(runs: list[Series], path: Path) -> Path | None:
    """Energies against time from each run's ``summary.json`` (one panel per run)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [r for r in runs if r.summary.get("energies", {}).get("time")]
    if not runs:
        return None
    fig, axes = plt.subplots(1, len(runs), figsize=(5 * len(runs), 3.6), squeeze=False)
    for ax, run in zip(axes[0], runs, strict=True):
        e = run.summary["energies"]
        for key in PLOTTED:
            ax.plot(e["time"], e[key], label=key, lw=2 if key == "total" else 1)
        ax.set_xlabel("time [s]")
        ax.set_ylabel("energy")
        ax.set_title(f"{run.summary.get('scene', '')} {run.label}".strip())
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    return path


def write_gif(path: Path, images: list[np.ndarray], fps: float) -> Path:
    """Animated GIF of equally sized RGB frames, looping."""
    import imageio.v3 as iio

    frames = np.stack(images)
    return atomic_write(
        path,
        lambda tmp: iio.imwrite(tmp, frames, extension=".gif", duration=1000.0 / fps, loop=0),
    )


def write_png(path: Path, image: np.ndarray) -> Path:
    """Atomically write an RGB(A) image as a PNG (never through a link at ``path``)."""
    import imageio.v3 as iio

    return atomic_write(path, lambda tmp: iio.imwrite(tmp, image, extension=".png"))


#: Frame rates a GIF can play (its frame delay is in hundredths of a second).
FPS_RANGE = (0.1, 100.0)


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
    folder: str | os.PathLike, backend: str = "auto", fps: float = 10.0
) -> dict[str, list[Path]]:
    """Render an output folder of ``ddbsc run``.

    Parameters
    ----------
    folder : path-like
        A run folder, or a sweep folder with ``sweep.json``.
    backend : {"auto", "pyvista", "matplotlib"}
        ``"auto"`` tries pyvista and falls back to matplotlib with a warning.
    fps : float
        Frame rate of the GIF.

    Returns
    -------
    dict
        Written files by kind: ``"png"``, ``"gif"``, ``"energy"``, ``"svg"``.

    Raises
    ------
    RenderError
        If the folder holds no completed frames, ``backend`` or ``fps`` is not one of those
        above, or ``DIR/render`` (or a folder in it) is a symbolic link.
    FolderInUseError
        If another process is rendering the same folder.
    """
    if backend not in ("auto", "pyvista", "matplotlib"):
        raise RenderError(f"render: backend must be auto, pyvista or matplotlib, got {backend!r}")
    lo, hi = FPS_RANGE
    if not (isinstance(fps, int | float) and lo <= fps <= hi):
        raise RenderError(f"render: fps must be a number from {lo:g} to {hi:g}, got {fps!r}")
    runs = load_output(folder)
    out = _folder(Path(folder) / "render")
    with FolderLock(out):
        return _render(runs, out, backend, fps)


def _render(runs: list[Series], out: Path, backend: str, fps: float) -> dict[str, list[Path]]:
    for old in out.glob("frame_*.png"):
        old.unlink()
    box = bounds(runs)
    n = max(len(r.frames) for r in runs)
    pngs = [out / f"frame_{k:04d}.png" for k in range(n)]
    images = None
    if backend in ("auto", "pyvista"):
        try:
            images = _draw_pyvista(runs, box, pngs)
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
        images = _draw_matplotlib(runs, box, pngs)
    written = {"png": pngs, "gif": [write_gif(out / "animation.gif", images, fps)]}
    energy = energy_plot(runs, out / "energy.png")
    written["energy"] = [energy] if energy else []
    written["svg"] = []
    for run in runs:
        svg_dir = _folder(out / "svg")
        if run.label:
            svg_dir = _folder(svg_dir / safe_component(run.label))
        for k, frame in enumerate(run.frames):
            path = svg_dir / f"frame_{k:04d}.svg"
            written["svg"].append(svg_outline(path, _outlines(frame["outline"]), box))
    return written
