"""Reading a run folder: its frames (VTU, or ``.vtm`` over the pieces of a run in chunks),
summary, energies and collections; a sweep's folder as its runs.

Used by ``ddbsc render`` (:mod:`ddbsc.output.render`), :class:`~ddbsc.output.notebook.RunFolder`,
the sweep's comparison (:mod:`ddbsc.sweep`) and a run in chunks (:mod:`ddbsc.distributed`).
The names of the files are :mod:`ddbsc.output.layout`'s.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from ..errors import DDBSCError
from .energies import read_energies, read_totals
from .export import read_pvd
from .folder import is_safe_component
from .layout import CHUNKS, ENERGIES, SERIES, SUMMARY, SWEEP, series_collection

if TYPE_CHECKING:
    import meshio


class RenderError(DDBSCError):
    """An output folder that cannot be rendered (missing or unreadable files), or options
    that cannot be honoured (a size, a colour, a video format)."""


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
        pvd = folder / series_collection(name)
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
    summary_path = folder / SUMMARY
    summary = {}
    if summary_path.is_file():
        try:
            summary = json.loads(summary_path.read_text())
        except (ValueError, UnicodeDecodeError) as err:
            raise RenderError(f"{summary_path}: not readable JSON ({err})") from None
        if not isinstance(summary, dict):
            raise RenderError(f"{summary_path}: not a summary written by `ddbsc run`")
    energies = {}
    csv_path = folder / ENERGIES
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
            quiet_vtk()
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


def quiet_vtk() -> None:
    try:
        from vtkmodules.vtkCommonCore import vtkLogger

        vtkLogger.SetStderrVerbosity(vtkLogger.VERBOSITY_OFF)
    except Exception:  # pragma: no cover - cosmetic only
        pass


def _chunk_members(folder: Path) -> dict[str, list[int]]:
    """Chunk folder name -> the scene's curve index of each of its curves, from the
    ``chunks.json`` of a run in chunks (empty where there is none, or it is unreadable)."""
    try:
        index = json.loads((folder / CHUNKS).read_text())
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
    sweep = folder / SWEEP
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
        if not (folder / sub / series_collection(SERIES[0])).is_file():
            warnings.warn(
                f"{folder / sub}: no output (yet); left out", RuntimeWarning, stacklevel=2
            )
            continue
        out.append(load_run(folder / sub, label))
    if not out:
        raise RenderError(f"{folder}: no run of the sweep has output")
    return out


def read_collection(folder: Path, series: str) -> list[tuple[float, str]]:
    """The entries (time, file) of the collection of ``series`` in a run folder.

    Raises
    ------
    OSError, ValueError, SyntaxError
        If it is missing or unreadable (``xml.etree.ElementTree.ParseError`` is a
        ``SyntaxError``).
    """
    return read_pvd(folder / series_collection(series))


def read_summary(folder: Path) -> dict | None:
    """The summary of a run folder, or None where it is missing, unreadable or no object."""
    try:
        summary = json.loads((folder / SUMMARY).read_text())
    except (OSError, ValueError):
        return None
    return summary if isinstance(summary, dict) else None


def read_folder_totals(folder: Path) -> dict | None:
    """The summed columns of a run folder's ``energies.csv``
    (:func:`~ddbsc.output.energies.read_totals`), or None if it has none."""
    try:
        return read_totals(folder / ENERGIES)
    except (OSError, ValueError):
        return None


def listed_frames(folder: Path) -> list[dict]:
    """The completed frames of a run folder, as its ``.pvd`` collections list them (frame
    ``k`` is complete once every series lists it), with their steps from its
    ``energies.csv``: records ``index``, ``step``, ``time``, ``files`` (by series)."""
    lists = {}
    for series in SERIES:
        try:
            lists[series] = read_collection(folder, series)
        except (OSError, ValueError, SyntaxError):  # none yet (ParseError is a SyntaxError)
            return []
    count = min(len(v) for v in lists.values())
    totals = read_folder_totals(folder)
    steps = {}
    if totals is not None:
        pairs = zip(totals["frame"], totals["step"], strict=True)
        steps = {int(f): int(k) for f, k in pairs if f >= 0}
    return [
        {
            "index": k,
            "step": steps.get(k),
            "time": lists["region"][k][0],
            "files": {series: lists[series][k][1] for series in SERIES},
        }
        for k in range(count)
    ]


__all__ = [
    "PLOTTED",
    "RenderError",
    "Series",
    "listed_frames",
    "load_output",
    "load_run",
    "quiet_vtk",
    "read_collection",
    "read_folder_totals",
    "read_frame",
    "read_multiblock",
    "read_summary",
]
