"""Writers for simulation output: VTU frames, PVD collections, JSON and SVG, all atomic.

The meshes of a frame are :mod:`ddbsc.output.meshes`'; a whole run's files (with
``energies.csv``, checkpoints and the summary, possibly in a writer process) are
:mod:`ddbsc.output.writer`'s.

Every file is first written to a temporary file in its own directory and then moved into
place with :func:`os.replace`, so a reader (ParaView, ``ddbsc render``, an interrupted run)
never sees half a file: a frame either exists completely or not at all, and a ``.pvd``
collection only lists frames that are complete.
"""

from __future__ import annotations

import json
import os
import tempfile
from collections.abc import Callable, Sequence
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from .fields import region_velocity
from .layout import COLLECTION, SERIES, frame_files, series_collection
from .meshes import OUTLINE_SAMPLES, REGION_GRID, SKELETON_SAMPLES
from .vtk import VTUFormat, multiblock

__all__ = [
    "COLLECTION",
    "SERIES",
    "FrameWriter",
    "atomic_write",
    "atomic_write_buffers",
    "disks_frame",
    "frame_files",
    "json_default",
    "outline_frame",
    "read_pvd",
    "region_frame",
    "region_velocity",
    "skeleton_frame",
    "svg_animation",
    "svg_outline",
    "write_json",
    "write_mesh",
    "write_multiblock",
    "write_collections",
    "write_pvd",
    "write_text",
]


def _file_mode() -> int:
    umask = os.umask(0)
    os.umask(umask)
    return 0o666 & ~umask


_FILE_MODE = _file_mode()


# -- atomic files ---------------------------------------------------------------------------
def atomic_write(path: str | os.PathLike, write: Callable[[str], None]) -> Path:
    """Write a file through ``write(tmp_path)`` and move it to ``path`` only when complete.

    Parameters
    ----------
    path : path-like
        Final location.
    write : callable
        Called with the temporary path (same directory, so the final move is atomic).

    Returns
    -------
    Path
        ``path``. If ``write`` raises (including ``KeyboardInterrupt``) the temporary file is
        removed and ``path`` is left as it was.
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    os.close(fd)
    try:
        write(tmp)
        os.chmod(tmp, _FILE_MODE)  # mkstemp makes 0600 files; give the usual permissions
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def atomic_write_buffers(path: str | os.PathLike, buffers: Sequence) -> Path:
    """Atomically write the concatenation of ``buffers`` (bytes-like) to ``path``.

    As :func:`atomic_write`, but the data go through the temporary file's own descriptor in
    one ``writev``: no second open, and no truncation, which ext4 answers by writing the
    file out when it is closed (the frames of a run are written this way).
    """
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        try:
            views = [memoryview(b).cast("B") for b in buffers]
            while views:
                n = os.writev(fd, views[:1024])  # IOV_MAX
                while views and n >= len(views[0]):
                    n -= len(views[0])
                    views.pop(0)
                if n:
                    views[0] = views[0][n:]
            os.fchmod(fd, _FILE_MODE)
        finally:
            os.close(fd)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return path


def write_text(path: str | os.PathLike, text: str) -> Path:
    """Atomically write ``text`` (UTF-8) to ``path``."""
    return atomic_write(path, lambda tmp: Path(tmp).write_text(text, encoding="utf-8"))


def write_json(path: str | os.PathLike, data) -> Path:
    """Atomically write ``data`` as indented JSON (numpy scalars and arrays are converted)."""
    return write_text(path, json.dumps(data, indent=1, default=json_default) + "\n")


def json_default(obj: object) -> object:
    """``json.dumps``'s ``default``: numpy arrays and scalars and paths as JSON values.

    Raises
    ------
    TypeError
        For any other object.
    """
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    raise TypeError(f"cannot write {type(obj).__name__} to JSON")


def write_mesh(path: str | os.PathLike, mesh, compression: str | None = "zlib") -> Path:
    """Atomically write a ``meshio.Mesh`` as binary VTU (zlib-compressed by default)."""
    import meshio

    return atomic_write(
        path, lambda tmp: meshio.write(tmp, mesh, file_format="vtu", compression=compression)
    )


def write_pvd(path: str | os.PathLike, entries: Sequence[tuple]) -> Path:
    """Atomically write a ParaView collection.

    Parameters
    ----------
    path : path-like
    entries : sequence of (time, file name) or (time, file name, part)
        File names relative to the ``.pvd``'s directory, in time order; ParaView shows the
        parts of one time step (default 0) as the blocks of a multiblock dataset.
    """
    lines = [
        '<?xml version="1.0"?>',
        '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
        "  <Collection>",
    ]
    for time, name, *part in entries:
        part = int(part[0]) if part else 0
        lines.append(
            f'    <DataSet timestep="{float(time)!r}" group="" part="{part}" '
            f"file={quoteattr(name)}/>"
        )
    lines += ["  </Collection>", "</VTKFile>", ""]
    return write_text(path, "\n".join(lines))


def read_pvd(path: str | os.PathLike) -> list[tuple[float, str]]:
    """Entries ``(time, file name)`` of a ``.pvd`` collection written by :func:`write_pvd`."""
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


def write_multiblock(path: str | os.PathLike, blocks: Sequence[tuple[str, str]]) -> Path:
    """Atomically write a ``.vtm`` multiblock of other files: (name, file) per block, the
    files relative to its folder (:func:`ddbsc.output.vtk.multiblock`)."""
    return write_text(path, multiblock(blocks))


# -- geometry as meshes -----------------------------------------------------------------------
def _geometry(curves, materials=None, grid=REGION_GRID):
    from .meshes import FrameGeometry

    return FrameGeometry(curves, materials, grid)


def _pdot(curves, velocities):
    if velocities is None:
        return [np.zeros(3 * c.n_disks) for c in curves]
    return [
        np.zeros(3 * c.n_disks) if v is None else np.asarray(v, float)
        for c, v in zip(curves, velocities, strict=True)
    ]


def region_frame(curves, velocities=None, materials=None, grid=REGION_GRID):
    """The region mesh of several curves (see :mod:`ddbsc.output.meshes`) as a meshio.Mesh.

    Parameters
    ----------
    curves : sequence of DiskBSpline
    velocities : sequence of ndarray (3N,), optional
        Generalized velocities ``pdot``; zero if omitted.
    materials : sequence of Material or None, optional
        For the energy densities; zero densities if omitted.
    grid : (int, int)
        Region grid ``(nu, nv)``.

    Returns
    -------
    meshio.Mesh
        Quads and the caps' corner triangles; ``displacement`` and ``stretch`` are measured
        from these same curves (zero and one).
    """
    geometry = _geometry(curves, materials, grid)
    return geometry.region([c.disks for c in curves], _pdot(curves, velocities)).to_meshio()


def outline_frame(curves, n_u: int = OUTLINE_SAMPLES):
    """Closed outlines (with end caps) as line cells; point data ``curve``."""
    from .meshes import FrameGeometry

    geometry = FrameGeometry(curves, grid=(2, 2), outline_samples=n_u)
    return geometry.outline([c.disks for c in curves]).to_meshio()


def skeleton_frame(curves, n: int = SKELETON_SAMPLES):
    """Skeletons ``c(u)`` as line cells; point data ``curve``, ``u``, ``radius``, ``velocity``."""
    from .meshes import FrameGeometry

    geometry = FrameGeometry(curves, grid=(2, 2), skeleton_samples=n)
    return geometry.skeleton([c.disks for c in curves], _pdot(curves, None)).to_meshio()


def disks_frame(curves, velocities=None):
    """Control disks as vertices; point data ``curve``, ``disk``, ``radius``, ``diameter``,
    ``velocity``, ``radius_rate``, ``displacement``."""
    geometry = _geometry(curves, grid=(2, 2))
    return geometry.disks([c.disks for c in curves], _pdot(curves, velocities)).to_meshio()


# -- time series ----------------------------------------------------------------------------
def write_collections(outdir: Path, frames: Sequence[dict]) -> None:
    """Write ``{series}.pvd`` and ``run.pvd`` listing ``frames`` (records with time, files).

    ``region.pvd`` goes last: interrupted between two files, the collections that were
    rewritten list more frames than it does, none fewer.
    """
    entries = [(f["time"], f["files"][s], k) for f in frames for k, s in enumerate(SERIES)]
    write_pvd(outdir / COLLECTION, entries)
    for series in (*SERIES[1:], SERIES[0]):
        entries = [(f["time"], f["files"][series]) for f in frames]
        write_pvd(outdir / series_collection(series), entries)


class FrameWriter:
    """Writes the frames of one run and keeps its ParaView collections.

    Frame ``k`` is ``frame_{k:04d}_{series}.vtu`` for each series in :data:`SERIES`; the
    collections are ``{series}.pvd`` and ``run.pvd`` (every series, as parts). Each
    :meth:`write` rewrites the collections, which list exactly the frames whose files are
    all complete.

    Parameters
    ----------
    outdir : path-like
        Created if missing.
    grid : (int, int)
        Region grid of the exported mesh.
    geometry : FrameGeometry, optional
        The sampling of the run's curves; built from the first frame's curves otherwise
        (which are then the reference of ``displacement`` and ``stretch``).
    """

    def __init__(self, outdir: str | os.PathLike, grid=REGION_GRID, geometry=None):
        self.outdir = Path(outdir)
        self.outdir.mkdir(parents=True, exist_ok=True)
        self.grid = tuple(grid)
        self.geometry = geometry
        self.frames: list[dict] = []
        self._formats: dict = {}

    def write(self, time: float, curves, velocities=None, materials=None, step: int = 0) -> dict:
        """Write one frame of curves (DiskBSpline) and the collections; return its record."""
        if self.geometry is None:
            self.geometry = _geometry(curves, materials, self.grid)
        record = self.write_disks(step, time, [c.disks for c in curves], _pdot(curves, velocities))
        self.write_collections()
        return record

    def write_disks(self, step: int, time: float, disks, pdot, field_data=None) -> dict:
        """Write frame ``len(frames)`` from control disks and velocities (one array per curve,
        in the geometry's order), without the collections; return its record."""
        index = len(self.frames)
        meshes = self.geometry.frame(disks, pdot)
        fields = {"TimeValue": np.array([float(time)]), "step": np.array([int(step)])}
        fields |= field_data or {}
        files = frame_files(index)
        for series in SERIES:
            piece = meshes[series]
            piece.field_data = fields
            fmt = self._formats.get(series)
            if fmt is None:
                fmt = self._formats[series] = VTUFormat(piece)
            atomic_write_buffers(self.outdir / files[series], fmt.buffers(piece))
        record = {"index": index, "step": int(step), "time": float(time), "files": files}
        self.frames.append(record)
        return record

    def write_collections(self) -> None:
        """Rewrite every ``{series}.pvd`` and ``run.pvd`` from the completed frames."""
        write_collections(self.outdir, self.frames)


# -- SVG ------------------------------------------------------------------------------------
def _svg_frame(bounds, outlines, width):
    if bounds is None:
        pts = np.concatenate(outlines)
        (x0, y0), (x1, y1) = pts.min(axis=0), pts.max(axis=0)
        pad = 0.05 * max(x1 - x0, y1 - y0, 1e-12)
        bounds = (x0 - pad, x1 + pad, y0 - pad, y1 + pad)
    x0, x1, y0, y1 = bounds
    height = width * (y1 - y0) / (x1 - x0)
    return bounds, height, width / (x1 - x0)


def _svg_head(width, height, background) -> list[str]:
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0f}" height="{height:.0f}" '
        f'viewBox="0 0 {width:.3f} {height:.3f}">',
    ]
    if background:
        out.append(f'<rect width="100%" height="100%" fill="{background}"/>')
    return out


def _svg_path(pts, bounds, scale, digits: int = 2) -> str:
    x0, _, _, y1 = bounds
    xy = np.empty(2 * len(pts))
    xy[0::2] = (pts[:, 0] - x0) * scale
    xy[1::2] = (y1 - pts[:, 1]) * scale
    pair = f"%.{digits}f %.{digits}f"  # one %-format of all points: 3x a format per point
    return "M " + (" L ".join([pair] * len(pts)) % tuple(xy.tolist())) + " Z"


def _per_outline(value, n: int) -> list[str]:
    return [value] * n if isinstance(value, str) else list(value)


def svg_outline(
    path: str | os.PathLike,
    outlines: Sequence[np.ndarray],
    bounds: tuple[float, float, float, float] | None = None,
    fill: str | Sequence[str] = "#f4a6c0",
    stroke: str | Sequence[str] = "#2fbf4a",
    background: str | None = "#1e1e1e",
    width: float = 800.0,
) -> Path:
    """Write closed outlines as an SVG picture, one ``<path>`` each (y pointing up).

    Parameters
    ----------
    path : path-like
    outlines : sequence of ndarray, shape (n, 2)
        Closed polygons (first point not repeated).
    bounds : (xmin, xmax, ymin, ymax), optional
        Drawing area in model units; default the outlines' bounding box with a margin.
    fill, stroke : str or sequence of str
        SVG colours, one for all outlines or one per outline.
    background : str or None
        SVG colour; None leaves it transparent.
    width : float
        Picture width in pixels; the height keeps the aspect ratio.
    """
    bounds, height, scale = _svg_frame(bounds, outlines, width)
    fills, strokes = _per_outline(fill, len(outlines)), _per_outline(stroke, len(outlines))
    out = _svg_head(width, height, background)
    for pts, f, s in zip(outlines, fills, strokes, strict=True):
        d = _svg_path(pts, bounds, scale)
        out.append(f'<path d="{d}" fill="{f}" stroke="{s}" stroke-width="1.5"/>')
    out += ["</svg>", ""]
    return write_text(path, "\n".join(out))


def svg_animation(
    path: str | os.PathLike,
    frames: Sequence[Sequence[np.ndarray]],
    durations: Sequence[float],
    bounds: tuple[float, float, float, float],
    fill: str | Sequence[str] = "#f4a6c0",
    stroke: str | Sequence[str] = "#2fbf4a",
    background: str | None = "#1e1e1e",
    width: float = 800.0,
) -> Path:
    """Write outlines that change from frame to frame as an animated SVG (SMIL, looping).

    Each outline is one ``<path>`` whose ``d`` steps through the frames (``<animate
    calcMode="discrete">``), each shown for its duration; browsers play it, vector editors
    open the first frame. Every frame must have the same outlines with the same numbers of
    points.

    Parameters
    ----------
    frames : sequence of sequence of ndarray (n, 2)
        Per frame, the closed outlines.
    durations : sequence of float
        Seconds each frame is shown.
    bounds, fill, stroke, background, width
        As for :func:`svg_outline`.
    """
    bounds, height, scale = _svg_frame(bounds, frames[0], width)
    n = len(frames[0])
    fills, strokes = _per_outline(fill, n), _per_outline(stroke, n)
    total = float(np.sum(durations))
    starts = np.concatenate([[0.0], np.cumsum(durations)[:-1]]) / total
    key_times = ";".join(f"{t:.6f}" for t in starts)
    out = _svg_head(width, height, background)
    for k in range(n):
        values = ";".join(_svg_path(frame[k], bounds, scale, 1) for frame in frames)
        first = _svg_path(frames[0][k], bounds, scale, 1)
        out.append(f'<path d="{first}" fill="{fills[k]}" stroke="{strokes[k]}" stroke-width="1.5">')
        out.append(
            f'<animate attributeName="d" dur="{total:.4f}s" repeatCount="indefinite" '
            f'calcMode="discrete" keyTimes="{key_times}" values="{values}"/>'
        )
        out.append("</path>")
    out += ["</svg>", ""]
    return write_text(path, "\n".join(out))
