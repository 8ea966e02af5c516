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

Everything goes to ``DIR/render/``: ``frame_0000.png`` ..., ``animation.gif``,
``animation.svg`` (SMIL, plays in a browser; a vector editor opens its first frame),
``energy.png`` and ``svg/[run/]frame_0000.svg`` (each frame's filled outlines); the video
wherever ``video`` says.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import warnings
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import DDBSCError
from .energies import FILE as ENERGIES_FILE
from .energies import read_energies
from .export import SERIES, atomic_write, read_pvd, svg_animation, svg_outline
from .folder import FolderLock, is_safe_component, safe_component

if TYPE_CHECKING:
    import meshio

BACKGROUND = "#1b1b1f"
REGION = "#f4a6c0"
OUTLINE = "#35d04f"
SKELETON = "#ffffff"
DISKS = "#ff3030"
CLEAN_BACKGROUND = "#ffffff"
PANEL_PIXELS = 640
STYLES = ("debug", "clean")
#: Video containers and how they are encoded (codec, pixel format, pixel format with alpha).
VIDEO_FORMATS = {
    ".mp4": ("libx264", "yuv420p", None),
    ".webm": ("libvpx-vp9", "yuv420p", "yuva420p"),
    ".mov": ("prores_ks", "yuv422p10le", "yuva444p10le"),
}
#: Frame rate of a video when none is given, and the highest of a GIF (browsers slow down
#: GIF frames shorter than 20 ms).
VIDEO_FPS, GIF_MAX_FPS = 30.0, 50.0
#: Frames per second of playback time in ``animation.svg``, at most.
SVG_FPS = 25.0


class RenderError(DDBSCError):
    """An output folder that cannot be rendered (missing or unreadable files), or options
    that cannot be honoured (a size, a colour, a video format)."""


# -- colours and styles -----------------------------------------------------------------------
def parse_color(text: str, what: str = "colour") -> tuple[float, float, float, float]:
    """RGBA in [0, 1] of ``"#rrggbb"``, ``"#rgb"``, a matplotlib colour name or ``"transparent"``.

    Raises
    ------
    RenderError
        If the text is no colour.
    """
    if isinstance(text, str) and text.strip().lower() in ("transparent", "none"):
        return (0.0, 0.0, 0.0, 0.0)
    try:
        from matplotlib.colors import to_rgba

        return tuple(float(c) for c in to_rgba(text))
    except ImportError:  # pragma: no cover - matplotlib is part of the render extra
        value = str(text).lstrip("#")
        if len(value) == 3:
            value = "".join(2 * c for c in value)
        try:
            return tuple(int(value[i : i + 2], 16) / 255 for i in (0, 2, 4)) + (1.0,)
        except ValueError:
            pass
    except ValueError:
        pass
    raise RenderError(f"{what} {text!r}: not a colour (#rrggbb, a name, or transparent)")


def _hex(rgba) -> str:
    return "#" + "".join(f"{round(255 * c):02x}" for c in rgba[:3])


def _darker(color: str, amount: float = 0.45) -> str:
    rgba = parse_color(color)
    return _hex([c * (1 - amount) for c in rgba[:3]])


@dataclass(frozen=True)
class Style:
    """How frames are drawn.

    Attributes
    ----------
    name : {"debug", "clean"}
    background : str or None
        ``"#rrggbb"``; None is transparent.
    """

    name: str = "debug"
    background: str | None = BACKGROUND

    @property
    def debug(self) -> bool:
        return self.name == "debug"

    def fill(self, colors, curve: int) -> str:
        """Fill colour of curve ``curve`` (its scene colour, else the region pink)."""
        if colors and curve < len(colors) and colors[curve]:
            return _hex(parse_color(colors[curve], f"the colour of curve {curve}"))
        return REGION

    def stroke(self, colors, curve: int) -> str:
        """Outline colour: green (debug) or a darker shade of the fill (clean)."""
        return OUTLINE if self.debug else _darker(self.fill(colors, curve))

    @property
    def text(self) -> str:
        rgba = parse_color(self.background) if self.background else (0, 0, 0, 0)
        return "white" if self.background is None or sum(rgba[:3]) < 1.5 else "black"


def make_style(name: str = "debug", background: str | None = None) -> Style:
    """A :class:`Style` from the command's options (``background`` default per style).

    Raises
    ------
    RenderError
        For an unknown style or a background that is no colour.
    """
    if name not in STYLES:
        raise RenderError(f"style {name!r}: must be one of {', '.join(STYLES)}")
    if background is None:
        return Style(name, BACKGROUND if name == "debug" else CLEAN_BACKGROUND)
    rgba = parse_color(background, "background")
    return Style(name, None if rgba[3] == 0 else _hex(rgba))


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


# -- reading a run ------------------------------------------------------------------------------
@dataclass
class Series:
    """The frames of one run: per frame, one meshio mesh per series."""

    label: str
    folder: Path
    times: list[float]
    frames: list[dict]
    summary: dict
    energies: dict = field(default_factory=dict)

    @property
    def colors(self) -> list:
        """The scene colour of each curve (None where not given)."""
        colors = self.summary.get("colors")
        return list(colors) if isinstance(colors, list) else []


def load_run(folder: Path, label: str = "") -> Series:
    """Read the completed frames of one run folder (as listed by its ``.pvd`` files).

    Raises
    ------
    RenderError
        If a collection, a frame, the summary or ``energies.csv`` is missing or unreadable.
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
    energies = {}
    csv_path = folder / ENERGIES_FILE
    if csv_path.is_file():
        try:
            energies = read_energies(csv_path)
        except (ValueError, UnicodeDecodeError) as err:
            raise RenderError(f"{csv_path}: not an energies table ({err})") from None
    elif "energies" in summary:  # a folder written before energies.csv
        problem = _energy_problem(summary["energies"])
        if problem:
            raise RenderError(f"{summary_path}: not a summary written by `ddbsc run` ({problem})")
        energies = {k: np.asarray(v) for k, v in summary["energies"].items()}
    return Series(label, folder, times, frames, summary, energies)


#: The energy series of a summary that the energy plot draws, against ``time``.
PLOTTED = ("kinetic", "potential", "total", "dissipated", "work")


def _energy_problem(energies) -> str | None:
    """What keeps the ``energies`` of a summary of before ``energies.csv`` from being
    plotted, or None."""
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
    """One frame file of a run folder as a ``meshio.Mesh``: a VTU file, or a ``.vtm``
    multiblock over the pieces of a run in chunks (:mod:`ddbsc.distributed`), read as one
    mesh (:func:`read_multiblock`).

    Raises
    ------
    RenderError
        If the file is missing, unreadable or holds an empty mesh.
    """
    import meshio

    if not path.is_file():
        raise RenderError(f"{path}: frame file listed in the collection is missing")
    if path.suffix == ".vtm":
        return read_multiblock(path)
    mesh = _read_with_vtk(path)
    if mesh is not None:
        return mesh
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


def _read_with_vtk(path: Path):
    """A VTU file read by VTK's reader (through pyvista) as a ``meshio.Mesh``, or None where
    pyvista is missing or the file is not a plain one (then meshio reads it and names what
    is wrong). VTK's reader is 60-200 times faster than meshio's on large frames (a frame of
    10,000 blades: 0.1 s against 6 s for its outline)."""
    try:
        import meshio
        import pyvista as pv
        from meshio._vtk_common import vtk_to_meshio_type
    except ImportError:  # pragma: no cover - pyvista is in the render extra
        return None
    try:
        quiet = (
            contextlib.redirect_stdout(io.StringIO()),
            contextlib.redirect_stderr(io.StringIO()),
        )
        with quiet[0], quiet[1], warnings.catch_warnings():
            warnings.simplefilter("ignore")  # VTK's remarks on a plain file, as warnings
            _quiet_vtk()
            grid = pv.read(path)
    except Exception:  # noqa: BLE001 - any failure: meshio reads it and says what is wrong
        return None
    if not isinstance(grid, pv.UnstructuredGrid) or grid.n_points == 0 or grid.n_cells == 0:
        return None
    types = np.asarray(grid.celltypes)
    offset = np.asarray(grid.cell_offsets if hasattr(grid, "cell_offsets") else grid.offset)
    connectivity = np.asarray(grid.cell_connectivity)
    # the blocks of meshio: runs of one cell type, in the file's order
    starts = np.flatnonzero(np.r_[True, types[1:] != types[:-1]])
    ends = np.r_[starts[1:], types.size]
    cells, blocks = [], []
    for a, b in zip(starts.tolist(), ends.tolist(), strict=True):
        name = vtk_to_meshio_type.get(int(types[a]))
        sizes = np.diff(offset[a : b + 1])
        if name is None or np.any(sizes != sizes[0]):
            return None
        cells.append((name, connectivity[offset[a] : offset[b]].reshape(b - a, sizes[0])))
        blocks.append((a, b))
    cell_data = {k: [np.asarray(grid.cell_data[k])[a:b] for a, b in blocks] for k in grid.cell_data}
    return meshio.Mesh(
        np.asarray(grid.points),
        cells,
        point_data={k: np.asarray(grid.point_data[k]) for k in grid.point_data},
        cell_data=cell_data,
        field_data={k: np.asarray(grid.field_data[k]) for k in grid.field_data},
    )


def _chunk_members(folder: Path) -> dict[str, list[int]]:
    """Chunk folder name -> the scene's curve index of each of its curves, from the
    ``chunks.json`` of a run in chunks (empty where there is none, or it is unreadable)."""
    try:
        index = json.loads((folder / "chunks.json").read_text())
        out = {}
        for chunk in index["chunks"]:
            members = [int(i) for i in chunk["members"]]
            out[Path(str(chunk["dir"])).name] = members
        return out
    except (OSError, ValueError, KeyError, TypeError, UnicodeDecodeError):
        return {}


def read_multiblock(path: Path) -> meshio.Mesh:
    """A ``.vtm`` frame of a run in chunks as one mesh: its pieces' points, cells (of each
    type, in one block) and data put together, the ``curve`` numbers made the scene's
    (through ``chunks.json`` beside it; else each piece's curves after the previous
    piece's). Every piece must be a VTU file inside the run folder.

    Raises
    ------
    RenderError
        If the file or a piece is unreadable, outside the folder, or the pieces differ in
        their data.
    """
    import meshio

    folder = path.parent.resolve()
    try:
        blocks = [
            (d.get("name") or "", d.get("file")) for d in ET.parse(path).getroot().iter("DataSet")
        ]
    except ET.ParseError as err:
        raise RenderError(f"{path}: not a readable .vtm file ({err})") from None
    if not blocks or any(not f for _, f in blocks):
        raise RenderError(f"{path}: a .vtm without pieces")
    members = _chunk_members(folder)
    pieces = []
    offset = 0
    for name, file in blocks:
        piece = (folder / file).resolve()
        if not piece.is_relative_to(folder) or piece.suffix != ".vtu":
            raise RenderError(f"{path}: piece {file[:60]!r} is not a VTU file in the run folder")
        mesh = read_frame(piece)
        local = np.asarray(mesh.point_data.get("curve", np.zeros(1)), dtype=np.int64).ravel()
        n_local = int(local.max()) + 1 if local.size else 0
        order = members.get(name)
        if order is None or len(order) < n_local:
            order = list(range(offset, offset + n_local))
        pieces.append((mesh, np.asarray(order, dtype=np.int64)))
        offset += n_local
    first = pieces[0][0]
    try:
        points = np.concatenate([m.points for m, _ in pieces])
        point_data = {}
        for key in first.point_data:
            parts = [np.asarray(m.point_data[key]) for m, _ in pieces]
            if key == "curve":
                parts = [
                    order[p.astype(np.int64)].astype(p.dtype)
                    for p, (_, order) in zip(parts, pieces, strict=True)
                ]
            point_data[key] = np.concatenate(parts)
        types = list(dict.fromkeys(c.type for m, _ in pieces for c in m.cells))
        cells, cell_data = [], {key: [] for key in first.cell_data}
        for kind in types:
            data, base = [], 0
            per_key = {key: [] for key in cell_data}
            for mesh, order in pieces:
                for j, block in enumerate(mesh.cells):
                    if block.type != kind:
                        continue
                    data.append(block.data + base)
                    for key in per_key:
                        values = np.asarray(mesh.cell_data[key][j])
                        if key == "curve":
                            values = order[values.astype(np.int64)].astype(values.dtype)
                        per_key[key].append(values)
                base += len(mesh.points)
            cells.append((kind, np.concatenate(data)))
            for key in per_key:
                cell_data[key].append(np.concatenate(per_key[key]))
    except (KeyError, IndexError, ValueError) as err:
        raise RenderError(
            f"{path}: pieces that do not fit together ({type(err).__name__}: {err})"
        ) from None
    return meshio.Mesh(
        points, cells, point_data=point_data, cell_data=cell_data, field_data=first.field_data
    )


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


# -- frame geometry ---------------------------------------------------------------------------
_RING = np.linspace(0.0, 2 * np.pi, 49)


def disk_circles(mesh) -> list[np.ndarray]:
    """The control circles of a frame's disks mesh as closed polylines (49, 2) each.

    Reads the disks as vertices with a ``radius`` (and, for folders written before them,
    as the line loops of the circles).
    """
    pts = mesh.points[:, :2]
    if "vertex" not in {c.type for c in mesh.cells}:  # line loops of the old format
        segs = mesh.points[mesh.cells[0].data][:, :, :2]
        return list(segs)
    ring = np.stack([np.cos(_RING), np.sin(_RING)], -1)
    radius = np.asarray(mesh.point_data["radius"], dtype=float).ravel()
    return list(pts[:, None, :] + radius[:, None, None] * ring)


def bounds(runs: list[Series], margin: float = 0.06) -> tuple[float, float, float, float]:
    """``(xmin, xmax, ymin, ymax)`` enclosing every frame of every run, with a margin."""
    return frame_bounds([f for r in runs for f in r.frames], margin)


def frame_bounds(frames: list[dict], margin: float = 0.06) -> tuple[float, float, float, float]:
    """``(xmin, xmax, ymin, ymax)`` enclosing frames (meshio meshes by series), with a margin."""
    parts = []
    for f in frames:
        parts.append(f["region"].points[:, :2])
        d = f["disks"]
        if "radius" in d.point_data and "vertex" in {c.type for c in d.cells}:
            rad = np.asarray(d.point_data["radius"], dtype=float).ravel()[:, None]
            parts += [d.points[:, :2] - rad, d.points[:, :2] + rad]
        else:
            parts.append(d.points[:, :2])
    pts = np.concatenate(parts)
    (x0, y0), (x1, y1) = pts.min(axis=0), pts.max(axis=0)
    pad = margin * max(x1 - x0, y1 - y0, 1e-12)
    return x0 - pad, x1 + pad, y0 - pad, y1 + pad


def _frame(run: Series, k: int) -> dict:
    """Frame ``k`` of a run, holding its last frame if it has fewer."""
    return run.frames[min(k, len(run.frames) - 1)]


def _by_curve(points: np.ndarray, curve: np.ndarray) -> list[tuple[int, np.ndarray]]:
    """``points`` grouped by their ``curve`` index, in the order of the indices, each
    group in its points' order: (curve, points). One sort, not a pass per curve (a frame of
    10,000 blades took minutes that way)."""
    curve = np.asarray(curve).ravel()
    order = np.argsort(curve, kind="stable")
    ids, starts = np.unique(curve[order], return_index=True)
    groups = np.split(points[order], starts[1:])
    return [(int(c), g) for c, g in zip(ids, groups, strict=True)]


def _outlines(mesh) -> list[tuple[int, np.ndarray]]:
    """The closed outline polygons of a frame's outline mesh: (curve, points (n, 2))."""
    return _by_curve(mesh.points[:, :2], mesh.point_data["curve"])


def _window(box) -> tuple[int, int]:
    x0, x1, y0, y1 = box
    aspect = (y1 - y0) / (x1 - x0)
    width = PANEL_PIXELS if aspect <= 1 else PANEL_PIXELS / aspect
    height = width * aspect
    return int(max(width, 240)) // 2 * 2, int(max(height, 240)) // 2 * 2


def _fit(box, w: int, h: int):
    """The box grown about its centre to the aspect of a ``w x h`` panel."""
    x0, x1, y0, y1 = box
    cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
    half_w, half_h = (x1 - x0) / 2, (y1 - y0) / 2
    if half_w / half_h < w / h:
        half_w = half_h * w / h
    else:
        half_h = half_w * h / w
    return cx - half_w, cx + half_w, cy - half_h, cy + half_h


def _shows(window, shape, panel, pixels: int = 4) -> bool:
    """True if the box ``shape`` covers at least ``pixels`` of the ``panel`` (w, h) that
    shows ``window`` (both (xmin, xmax, ymin, ymax)), in both directions."""
    (wx0, wx1, wy0, wy1), (sx0, sx1, sy0, sy1) = window, shape
    across = (min(wx1, sx1) - max(wx0, sx0)) / (wx1 - wx0) * panel[0]
    up = (min(wy1, sy1) - max(wy0, sy0)) / (wy1 - wy0) * panel[1]
    return bool(across >= pixels and up >= pixels)


def _has_colour(image: np.ndarray, colour: str, tol: int = 40) -> bool:
    """True if some pixel of an RGB(A) image is within ``tol`` of ``colour`` (``"#rrggbb"``)."""
    rgb = np.array([int(colour[i : i + 2], 16) for i in (1, 3, 5)])
    return bool(np.any(np.all(np.abs(image[..., :3].astype(int) - rgb) < tol, axis=-1)))


def _rgb255(color: str) -> np.ndarray:
    return np.array([int(color[i : i + 2], 16) for i in (1, 3, 5)], dtype=np.uint8)


# -- pyvista --------------------------------------------------------------------------------
def _quiet_vtk() -> None:
    try:
        from vtkmodules.vtkCommonCore import vtkLogger

        vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    except Exception:  # pragma: no cover - cosmetic only
        pass


def _polylines(pv, loops: list[np.ndarray], closed: bool, z: float = 0.0):
    """Polylines through the given point lists (closed: back to the first point) at height
    ``z`` (lines above the region, towards the camera, are never hidden by it)."""
    pts, cells, offset = [], [], 0
    for loop in loops:
        n = len(loop)
        pts.append(loop[:, :2])
        ids = list(range(offset, offset + n)) + ([offset] if closed else [])
        cells += [len(ids), *ids]
        offset += n
    points = np.column_stack([np.concatenate(pts), np.full(offset, z)])
    return pv.PolyData(points, lines=np.array(cells))


def _draw_pyvista(runs: list[Series], box, n: int, size, style: Style) -> list[np.ndarray]:
    import pyvista as pv

    pv.OFF_SCREEN = True
    _quiet_vtk()
    w, h = size
    panel = (w // len(runs), h)
    plotter = pv.Plotter(off_screen=True, shape=(1, len(runs)), window_size=(w, h))
    transparent = style.background is None
    plotter.set_background(style.background or "black")
    plotter.enable_anti_aliasing("ssaa")  # smooth edges (and alpha for compositing)
    lw = 2.0  # supersampling draws lines at twice the resolution: twice the width
    x0, x1, y0, y1 = _fit(box, *panel)
    centre = ((x0 + x1) / 2, (y0 + y1) / 2, 0.0)
    lift = 1e-3 * (x1 - x0)
    fills = {(i, c) for i, r in enumerate(runs) for c in range(max(1, len(r.colors)))}
    fill_colours = {style.fill(runs[i].colors, c) for i, c in fills} | {REGION}
    # a broken OpenGL context can render nothing without raising: the first picture must
    # show a region, where one is in the window by at least a few pixels (a --view may
    # frame empty space)
    expected = any(_shows((x0, x1, y0, y1), frame_bounds([r.frames[0]], 0.0), panel)
                   for r in runs)  # fmt: skip
    images = []
    try:
        for k in range(n):
            for i, run in enumerate(runs):
                plotter.subplot(0, i)
                frame = _frame(run, k)
                region = pv.from_meshio(frame["region"])
                curve = np.asarray(region.point_data["curve"]).astype(int).ravel()
                colours = np.array(
                    [_rgb255(style.fill(run.colors, c)) for c in range(curve.max() + 1)]
                )
                region.point_data["rgb"] = colours[curve]
                plotter.add_mesh(
                    region, name="region", scalars="rgb", rgb=True, lighting=False, render=False
                )
                loops = _outlines(frame["outline"])
                outline = _polylines(pv, [p for _, p in loops], closed=True, z=lift)
                strokes = np.array([_rgb255(style.stroke(run.colors, c)) for c, _ in loops])
                outline.cell_data["rgb"] = strokes
                plotter.add_mesh(
                    outline,
                    name="outline",
                    scalars="rgb",
                    rgb=True,
                    line_width=lw * (3 if style.debug else 2),
                    render=False,
                )
                if style.debug:
                    skeleton = frame["skeleton"]
                    by_curve = _by_curve(skeleton.points, skeleton.point_data["curve"])
                    lines = [pts for _, pts in by_curve]
                    plotter.add_mesh(
                        _polylines(pv, lines, closed=False, z=2 * lift),
                        name="skeleton",
                        color=SKELETON,
                        line_width=lw * 2,
                        render=False,
                    )
                    plotter.add_mesh(
                        _polylines(pv, disk_circles(frame["disks"]), closed=False, z=3 * lift),
                        name="disks",
                        color=DISKS,
                        line_width=lw * 1.5,
                        render=False,
                    )
                    title = f"{run.label}  t = {run.times[min(k, len(run.times) - 1)]:.3f} s"
                    plotter.add_text(
                        title.strip(), font_size=9, color=style.text, name="title", render=False
                    )
                plotter.camera.focal_point = centre
                plotter.camera.position = (centre[0], centre[1], 10.0 * (x1 - x0))
                plotter.camera.up = (0.0, 1.0, 0.0)
                plotter.enable_parallel_projection()
                plotter.camera.parallel_scale = (y1 - y0) / 2
            plotter.render()
            image = plotter.screenshot(None, transparent_background=transparent, return_img=True)
            if k == 0 and expected and not any(_has_colour(image, c) for c in fill_colours):
                raise RuntimeError("pyvista rendered an empty picture")
            images.append(np.ascontiguousarray(image))
    finally:
        plotter.close()
    return images


# -- matplotlib -------------------------------------------------------------------------------
def draw_frame(
    ax, frame: dict, box, scale: float = 1.0, style: Style | None = None, colors=None
) -> None:
    """Draw one frame (meshes by series) on a matplotlib axis.

    ``box`` is ``(x0, x1, y0, y1)``; ``scale`` multiplies the line widths; ``style``
    (default debug, the paper's) and the curves' ``colors`` as in :class:`Style`.
    """
    from matplotlib.collections import LineCollection

    style = style or Style()
    ax.set_facecolor(style.background or (0, 0, 0, 0))
    for curve, poly in _outlines(frame["outline"]):
        ax.fill(poly[:, 0], poly[:, 1], color=style.fill(colors, curve), zorder=1, lw=0)
        closed = np.vstack([poly, poly[:1]])
        lw = (2 if style.debug else 1.5) * scale
        ax.plot(closed[:, 0], closed[:, 1], color=style.stroke(colors, curve), lw=lw, zorder=2)
    if style.debug:
        mesh = frame["skeleton"]
        segs = mesh.points[mesh.cells[0].data][:, :, :2]
        ax.add_collection(LineCollection(segs, colors=SKELETON, linewidths=1.5 * scale, zorder=3))
        circles = disk_circles(frame["disks"])
        ax.add_collection(LineCollection(circles, colors=DISKS, linewidths=1.0 * scale, zorder=3))
    ax.set_xlim(box[0], box[1])
    ax.set_ylim(box[2], box[3])
    ax.set_aspect("equal")
    ax.axis("off")


def _draw_matplotlib(runs: list[Series], box, n: int, size, style: Style) -> list[np.ndarray]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    w, h = size
    dpi = 100
    panel = _fit(box, w // len(runs), h)
    images = []
    for k in range(n):
        fig = plt.figure(figsize=(w / dpi, h / dpi), dpi=dpi)
        fig.patch.set_facecolor(style.background or (0, 0, 0, 0))
        for i, run in enumerate(runs):
            ax = fig.add_axes((i / len(runs), 0.0, 1.0 / len(runs), 1.0))
            draw_frame(ax, _frame(run, k), panel, style=style, colors=run.colors)
            ax.set_xlim(panel[0], panel[1])
            ax.set_ylim(panel[2], panel[3])
            if style.debug:
                t = run.times[min(k, len(run.times) - 1)]
                ax.text(
                    0.02,
                    0.98,
                    f"{run.label}  t = {t:.3f} s".strip(),
                    color=style.text,
                    fontsize=9,
                    transform=ax.transAxes,
                    va="top",
                )
        fig.canvas.draw()
        image = np.asarray(fig.canvas.buffer_rgba()).copy()
        plt.close(fig)
        images.append(image if style.background is None else image[..., :3].copy())
    return images


# -- timing -------------------------------------------------------------------------------------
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


# -- plots and files --------------------------------------------------------------------------
def energy_plot(runs: list[Series], path: Path) -> Path | None:
    """Energies against time from each run's ``energies.csv`` (one panel per run)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    runs = [r for r in runs if len(r.energies.get("time", ()))]
    if not runs:
        return None
    fig, axes = plt.subplots(1, len(runs), figsize=(5 * len(runs), 3.6), squeeze=False)
    for ax, run in zip(axes[0], runs, strict=True):
        e = run.energies
        for key in ("kinetic", "potential", "total", "dissipated", "work"):
            if key in e:
                ax.plot(e["time"], e[key], label=key, lw=2 if key == "total" else 1)
        for key in ("tension", "rigidity"):
            if key in e:
                ax.plot(e["time"], e[key], label=key, lw=1, ls="--")
        ax.set_xlabel("time [s]")
        ax.set_ylabel("energy")
        ax.set_title(f"{run.summary.get('scene', '')} {run.label}".strip())
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.tight_layout()
    atomic_write(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    return path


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
    out = _folder(Path(folder) / "render")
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
        w, h = _window(box)
        size = (w * len(runs), h)
    else:
        size = (int(size[0]), int(size[1]))
        svg_width = float(size[0] // len(runs))
    pngs = [out / f"frame_{k:04d}.png" for k in range(n)]
    images = None
    if backend in ("auto", "pyvista"):
        try:
            images = _draw_pyvista(runs, box, n, size, look)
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
        images = _draw_matplotlib(runs, box, n, size, look)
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
            path = svg_dir / f"frame_{k:04d}.svg"
            written["svg"].append(_svg_frame(path, frame, run, box, look, width))
    longest = max(runs, key=lambda r: len(r.frames))
    written["svg"].append(_svg_animation(out / "animation.svg", longest, box, look, speed, width))
    return written


def _svg_frame(path, frame, run: Series, box, style: Style, width) -> Path:
    loops = _outlines(frame["outline"])
    return svg_outline(
        path,
        [p for _, p in loops],
        box,
        fill=[style.fill(run.colors, c) for c, _ in loops],
        stroke=[style.stroke(run.colors, c) for c, _ in loops],
        background=style.background,
        width=width,
    )


def _svg_animation(path, run: Series, box, style: Style, speed: float, width) -> Path:
    indices, durations = playback(run.times, speed, min(SVG_FPS, GIF_MAX_FPS))
    if len(run.times) > 1:
        natural, dn = playback(run.times, speed)
        if len(natural) <= len(indices):  # fewer, uneven frames: keep them as they are
            indices, durations = natural, dn
    loops = [_outlines(run.frames[i]["outline"]) for i in indices]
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
