"""Writers for simulation output: VTU frames, PVD collections, JSON and SVG, all atomic.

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

from ..geometry.curve import DiskBSpline
from ..geometry.region import outline, region_mesh

#: The series written for every frame, in order; each has its own ``.pvd`` collection.
SERIES = ("region", "outline", "skeleton", "disks")

#: Resolution of exported geometry: region grid, outline samples, skeleton samples, circle points.
REGION_GRID = (81, 21)
OUTLINE_SAMPLES = 200
SKELETON_SAMPLES = 200
CIRCLE_POINTS = 48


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


def write_pvd(path: str | os.PathLike, entries: Sequence[tuple[float, str]]) -> Path:
    """Atomically write a ParaView collection.

    Parameters
    ----------
    path : path-like
    entries : sequence of (time, file name)
        File names relative to the ``.pvd``'s directory, in time order.
    """
    lines = [
        '<?xml version="1.0"?>',
        '<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">',
        "  <Collection>",
    ]
    for time, name in entries:
        lines.append(
            f'    <DataSet timestep="{float(time)!r}" group="" part="0" file={quoteattr(name)}/>'
        )
    lines += ["  </Collection>", "</VTKFile>", ""]
    return write_text(path, "\n".join(lines))


def read_pvd(path: str | os.PathLike) -> list[tuple[float, str]]:
    """Entries ``(time, file name)`` of a ``.pvd`` collection written by :func:`write_pvd`."""
    import xml.etree.ElementTree as ET

    root = ET.parse(path).getroot()
    return [(float(d.get("timestep")), d.get("file")) for d in root.iter("DataSet")]


# -- geometry as meshes -----------------------------------------------------------------------
def _merge(parts, cell_type: str):
    """Concatenate per-curve ``(points (n, 2), cells, point_data)`` into one meshio.Mesh."""
    import meshio

    points, cells, data = [], [], {}
    offset = 0
    for i, (pts, cl, pdata) in enumerate(parts):
        points.append(pts)
        cells.append(cl + offset)
        pdata = dict(pdata, curve=np.full(len(pts), i, dtype=np.int32))
        for key, value in pdata.items():
            data.setdefault(key, []).append(np.asarray(value))
        offset += len(pts)
    pts = np.concatenate(points)
    pts = np.column_stack([pts, np.zeros(len(pts))])
    return meshio.Mesh(
        pts,
        [(cell_type, np.concatenate(cells).astype(np.int64))],
        point_data={k: np.concatenate(v) for k, v in data.items()},
    )


def _closed_lines(n: int) -> np.ndarray:
    i = np.arange(n)
    return np.stack([i, (i + 1) % n], axis=-1)


def _open_lines(n: int) -> np.ndarray:
    i = np.arange(n - 1)
    return np.stack([i, i + 1], axis=-1)


def region_velocity(curve: DiskBSpline, pdot, u, v) -> np.ndarray:
    """Velocity ``J(u, v) pdot`` of region points, shape ``u.shape + (2,)``."""
    first, block = curve.jacobian_local(u, v)
    local = np.asarray(pdot, dtype=float).reshape(-1, 3)[
        first[..., None] + np.arange(curve.degree + 1)
    ]
    return np.einsum("...ij,...j->...i", block, local.reshape(local.shape[:-2] + (-1,)))


def _density(material, name: str, u, v):
    if material is None:
        return np.zeros(np.shape(u))
    try:
        value = material.density(name, u, v)
    except Exception:  # a density given on the assembly grid cannot be sampled elsewhere
        value = np.mean(getattr(material, name))
    return np.broadcast_to(np.asarray(value, dtype=float), np.shape(u))


def _tension_density(curve: DiskBSpline, material, u, v, h: float = 1e-6):
    """``1/2 (alpha11 |s_u|^2 + alpha22 |s_v|^2)`` by central differences (one-sided at ends)."""
    lo, hi = curve.domain
    up, um = np.minimum(u + h, hi), np.maximum(u - h, lo)
    vp, vm = np.minimum(v + h, 1.0), np.maximum(v - h, -1.0)
    su = (curve.evaluate(up, v) - curve.evaluate(um, v)) / (up - um)[..., None]
    sv = (curve.evaluate(u, vp) - curve.evaluate(u, vm)) / (vp - vm)[..., None]
    a11 = _density(material, "alpha11", u, v)
    a22 = _density(material, "alpha22", u, v)
    return 0.5 * (a11 * np.sum(su**2, axis=-1) + a22 * np.sum(sv**2, axis=-1))


def region_frame(curves, velocities=None, materials=None, grid=REGION_GRID):
    """Triangulated regions (with end caps) of several curves, merged into one mesh.

    Parameters
    ----------
    curves : sequence of DiskBSpline
    velocities : sequence of ndarray (3N,), optional
        Generalized velocities ``pdot``; zero if omitted.
    materials : sequence of Material or None, optional
        Used for the energy densities; zero densities if omitted.
    grid : (int, int)
        Region grid ``(nu, nv)`` of :func:`ddbsc.region_mesh`.

    Returns
    -------
    meshio.Mesh
        Triangles; point data ``u``, ``v``, ``curve`` (index), ``radius`` ``r(u)``,
        ``velocity`` (n, 2) ``= J pdot``, ``kinetic_energy_density`` ``1/2 mu |J pdot|^2``
        and ``tension_density`` ``1/2 (alpha11 |s_u|^2 + alpha22 |s_v|^2)``. End-cap points
        carry the ``(u, v)`` of the end column they continue, and so its velocity and
        densities.
    """
    velocities = velocities if velocities is not None else [None] * len(curves)
    materials = materials if materials is not None else [None] * len(curves)
    parts = []
    for curve, pdot, material in zip(curves, velocities, materials, strict=True):
        mesh = region_mesh(curve, *grid)
        u, v = mesh.point_data["u"], mesh.point_data["v"]
        pdot = np.zeros(3 * curve.n_disks) if pdot is None else pdot
        vel = region_velocity(curve, pdot, u, v)
        mu = _density(material, "mu", u, v)
        data = {
            "u": u,
            "v": v,
            "radius": curve.radius(u),
            "velocity": vel,
            "kinetic_energy_density": 0.5 * mu * np.sum(vel**2, axis=-1),
            "tension_density": _tension_density(curve, material, u, v),
        }
        parts.append((mesh.points[:, :2], mesh.cells[0].data, data))
    return _merge(parts, "triangle")


def outline_frame(curves, n_u: int = OUTLINE_SAMPLES):
    """Closed outlines (with end caps) as line cells; point data ``curve``."""
    parts = []
    for curve in curves:
        pts = outline(curve, n_u)
        parts.append((pts, _closed_lines(len(pts)), {}))
    return _merge(parts, "line")


def skeleton_frame(curves, n: int = SKELETON_SAMPLES):
    """Skeletons ``c(u)`` as line cells; point data ``curve``, ``u`` and ``radius``."""
    parts = []
    for curve in curves:
        u = np.linspace(*curve.domain, n)
        parts.append((curve.skeleton(u), _open_lines(n), {"u": u, "radius": curve.radius(u)}))
    return _merge(parts, "line")


def disks_frame(curves, n: int = CIRCLE_POINTS):
    """Control circles as closed line loops; point data ``curve``, ``disk`` and ``radius``."""
    angles = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    ring = np.stack([np.cos(angles), np.sin(angles)], axis=-1)
    parts = []
    for curve in curves:
        d = curve.disks
        pts = (d[:, None, :2] + d[:, None, 2:3] * ring).reshape(-1, 2)
        cells = np.concatenate([_closed_lines(n) + k * n for k in range(len(d))])
        data = {"disk": np.repeat(np.arange(len(d)), n), "radius": np.repeat(d[:, 2], n)}
        parts.append((pts, cells, data))
    return _merge(parts, "line")


# -- time series ----------------------------------------------------------------------------
class FrameWriter:
    """Writes the frames of one run and keeps a ``.pvd`` collection per series.

    Frame ``k`` is ``frame_{k:04d}_{series}.vtu`` for each series in :data:`SERIES`; the
    collections are ``{series}.pvd``. After every frame all collections are rewritten, each
    listing exactly the frames whose files are all complete.

    Parameters
    ----------
    outdir : path-like
        Created if missing.
    grid : (int, int)
        Region grid of the exported mesh.
    """

    def __init__(self, outdir: str | os.PathLike, grid=REGION_GRID):
        self.outdir = Path(outdir)
        self.outdir.mkdir(parents=True, exist_ok=True)
        self.grid = tuple(grid)
        self.frames: list[dict] = []

    def write(self, time: float, curves, velocities=None, materials=None, step: int = 0) -> dict:
        """Write one frame of all series, then the collections; return the frame record."""
        index = len(self.frames)
        meshes = {
            "region": region_frame(curves, velocities, materials, self.grid),
            "outline": outline_frame(curves),
            "skeleton": skeleton_frame(curves),
            "disks": disks_frame(curves),
        }
        files = {}
        for series in SERIES:
            name = f"frame_{index:04d}_{series}.vtu"
            write_mesh(self.outdir / name, meshes[series])
            files[series] = name
        record = {"index": index, "step": int(step), "time": float(time), "files": files}
        self.frames.append(record)
        self.write_collections()
        return record

    def write_collections(self) -> None:
        """Rewrite every ``{series}.pvd`` from the completed frames."""
        for series in SERIES:
            entries = [(f["time"], f["files"][series]) for f in self.frames]
            write_pvd(self.outdir / f"{series}.pvd", entries)


# -- SVG ------------------------------------------------------------------------------------
def svg_outline(
    path: str | os.PathLike,
    outlines: Sequence[np.ndarray],
    bounds: tuple[float, float, float, float] | None = None,
    fill: str = "#f4a6c0",
    stroke: str = "#2fbf4a",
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
    fill, stroke, background : str
        SVG colours; ``background=None`` leaves it transparent.
    width : float
        Picture width in pixels; the height keeps the aspect ratio.
    """
    if bounds is None:
        pts = np.concatenate(outlines)
        (x0, y0), (x1, y1) = pts.min(axis=0), pts.max(axis=0)
        pad = 0.05 * max(x1 - x0, y1 - y0, 1e-12)
        bounds = (x0 - pad, x1 + pad, y0 - pad, y1 + pad)
    x0, x1, y0, y1 = bounds
    height = width * (y1 - y0) / (x1 - x0)
    scale = width / (x1 - x0)
    out = [
        '<?xml version="1.0" encoding="UTF-8"?>',
        f'<svg xmlns="http://www.w3.org/2000/svg" width="{width:.0f}" height="{height:.0f}" '
        f'viewBox="0 0 {width:.3f} {height:.3f}">',
    ]
    if background:
        out.append(f'<rect width="100%" height="100%" fill="{background}"/>')
    for pts in outlines:
        sx = (pts[:, 0] - x0) * scale
        sy = (y1 - pts[:, 1]) * scale
        d = "M " + " L ".join(f"{a:.2f} {b:.2f}" for a, b in zip(sx, sy, strict=True)) + " Z"
        out.append(f'<path d="{d}" fill="{fill}" stroke="{stroke}" stroke-width="1.5"/>')
    out += ["</svg>", ""]
    return write_text(path, "\n".join(out))
