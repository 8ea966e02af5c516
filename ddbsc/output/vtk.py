"""Meshes in VTK terms, and a fast writer of VTU files (raw binary appended data).

A :class:`Piece` is one unstructured grid: points, cells of VTK types (vertex, line,
triangle, quad), point, cell and field data. :class:`VTUFormat` writes pieces of one fixed
structure (same arrays, same cells) again and again, as the frames of a run are: the XML is
built once and a frame is its arrays' bytes after it. The files are ordinary VTU (version
1.0, UInt64 headers, ``<AppendedData encoding="raw">``) that ParaView, VTK, pyvista and
meshio read.
"""

from __future__ import annotations

import sys
from dataclasses import dataclass, field
from xml.sax.saxutils import quoteattr

import numpy as np

#: VTK cell type numbers, and the meshio names of the same cells.
VERTEX, LINE, TRIANGLE, QUAD = 1, 3, 5, 9
MESHIO_NAMES = {VERTEX: "vertex", LINE: "line", TRIANGLE: "triangle", QUAD: "quad"}

_VTK_TYPES = {
    np.dtype(np.float64): "Float64",
    np.dtype(np.float32): "Float32",
    np.dtype(np.int64): "Int64",
    np.dtype(np.int32): "Int32",
    np.dtype(np.int8): "Int8",
    np.dtype(np.uint8): "UInt8",
}


@dataclass
class Piece:
    """One unstructured grid.

    Attributes
    ----------
    points : ndarray, shape (n, 3)
    cells : list of (int, ndarray (m, k))
        Blocks of cells: VTK cell type and connectivity (point indices, k per cell).
    point_data : dict of ndarray, shape (n,) or (n, c)
    cell_data : dict of ndarray, shape (cells,) or (cells, c)
        Over all cells, block after block.
    field_data : dict of ndarray, shape (t,)
        Values of the whole piece (time, energies).
    """

    points: np.ndarray
    cells: list[tuple[int, np.ndarray]]
    point_data: dict[str, np.ndarray] = field(default_factory=dict)
    cell_data: dict[str, np.ndarray] = field(default_factory=dict)
    field_data: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n_cells(self) -> int:
        return sum(len(c) for _, c in self.cells)

    def to_meshio(self):
        """The piece as a ``meshio.Mesh`` (cell data split by block, as meshio keeps it)."""
        import meshio

        sizes = np.cumsum([0] + [len(c) for _, c in self.cells])
        cell_data = {
            k: [np.asarray(v)[a:b] for a, b in zip(sizes[:-1], sizes[1:], strict=True)]
            for k, v in self.cell_data.items()
        }
        return meshio.Mesh(
            self.points,
            [(MESHIO_NAMES[t], c) for t, c in self.cells],
            point_data=dict(self.point_data),
            cell_data=cell_data,
            field_data=dict(self.field_data),
        )

    def to_pyvista(self):
        """The piece as a ``pyvista.UnstructuredGrid`` (needs pyvista)."""
        import pyvista as pv

        cells = np.concatenate(
            [np.column_stack([np.full(len(c), c.shape[1]), c]).ravel() for _, c in self.cells]
        )
        types = np.concatenate([np.full(len(c), t, dtype=np.uint8) for t, c in self.cells])
        grid = pv.UnstructuredGrid(cells, types, np.asarray(self.points, dtype=float))
        for name, value in self.point_data.items():
            grid.point_data[name] = value
        for name, value in self.cell_data.items():
            grid.cell_data[name] = value
        for name, value in self.field_data.items():
            grid.field_data[name] = value
        return grid


def _array(value) -> np.ndarray:
    value = np.asarray(value)
    if value.dtype == np.bool_:
        value = value.astype(np.uint8)
    elif value.dtype.kind == "f" and value.dtype != np.float32:
        value = value.astype(np.float64, copy=False)
    elif value.dtype.kind in "iu" and value.dtype not in _VTK_TYPES:
        value = value.astype(np.int64)
    return np.ascontiguousarray(value)


class VTUFormat:
    """The layout of pieces of one structure, and their bytes as VTU files.

    Parameters
    ----------
    piece : Piece
        A model: its array names, types and shapes and its cells fix the structure; the
        cells are assumed the same in every piece written with this format.

    Notes
    -----
    The arrays follow one another in the appended data in the reverse order of their
    ``<DataArray>`` tags. Any order is valid VTK; this one keeps meshio's reader (which
    looks tags up by offset while it rewrites the offsets it has read) from taking one
    array for another.
    """

    def __init__(self, piece: Piece):
        self.n_points = len(piece.points)
        self.n_cells = piece.n_cells
        # Int32 point indices: half the bytes of Int64, and enough for any frame of a run.
        conn = np.concatenate([c.ravel() for _, c in piece.cells]).astype(np.int32)
        sizes = np.concatenate([np.full(len(c), c.shape[1]) for _, c in piece.cells])
        offsets = np.cumsum(sizes).astype(np.int32)
        types = np.concatenate([np.full(len(c), t, dtype=np.uint8) for t, c in piece.cells])
        # (section, name, model array) in the order of the XML tags
        self._layout = [("field", k, _array(v)) for k, v in piece.field_data.items()]
        self._layout += [("point", k, _array(v)) for k, v in piece.point_data.items()]
        self._layout += [("cell", k, _array(v)) for k, v in piece.cell_data.items()]
        self._layout.append(("points", None, _array(piece.points)))
        static = [("cells", "connectivity", conn), ("cells", "offsets", offsets)]
        static.append(("cells", "types", types))
        self._layout += static
        position, start = {}, 0
        for section, name, value in reversed(self._layout):
            position[(section, name)] = start
            start += 8 + value.nbytes
        self._static = b"".join(
            np.uint64(a.nbytes).tobytes() + a.tobytes() for _, _, a in reversed(static)
        )
        self._sizes = [np.uint64(v.nbytes).tobytes() for _, _, v in self._layout[:-3]]

        def entry(section, name, value, extra=""):
            attrs = f" Name={quoteattr(name)}" if name is not None else ""
            if value.ndim == 2:  # scalars without the attribute: meshio keeps them 1-D
                attrs += f' NumberOfComponents="{value.shape[1]}"'
            return (
                f'<DataArray type="{_VTK_TYPES[value.dtype]}"{attrs}{extra} '
                f'format="appended" offset="{position[(section, name)]}"/>'
            )

        xml = [
            '<?xml version="1.0"?>',
            '<VTKFile type="UnstructuredGrid" version="1.0" byte_order="LittleEndian" '
            'header_type="UInt64">',
            "<UnstructuredGrid>",
        ]
        by = {s: [(n, v) for sec, n, v in self._layout if sec == s] for s in ("field", "point")}
        by["cell"] = [(n, v) for sec, n, v in self._layout if sec == "cell"]
        if by["field"]:
            xml.append("<FieldData>")
            xml += [entry("field", k, v, f' NumberOfTuples="{v.shape[0]}"') for k, v in by["field"]]
            xml.append("</FieldData>")
        xml.append(f'<Piece NumberOfPoints="{self.n_points}" NumberOfCells="{self.n_cells}">')
        for section, tag in (("point", "PointData"), ("cell", "CellData")):
            xml.append(f"<{tag}>")
            xml += [entry(section, k, v) for k, v in by[section]]
            xml.append(f"</{tag}>")
        xml += ["<Points>", entry("points", None, self._layout[-4][2]), "</Points>", "<Cells>"]
        xml += [entry(sec, name, value) for sec, name, value in static]
        xml += [
            "</Cells>",
            "</Piece>",
            "</UnstructuredGrid>",
            '<AppendedData encoding="raw">',
            "_",
        ]
        self._head = "\n".join(xml).encode("ascii")
        self._tail = b"\n</AppendedData>\n</VTKFile>\n"

    def buffers(self, piece: Piece) -> list:
        """The VTU file of ``piece`` (whose structure must be this format's) as a list of
        bytes-like pieces, the arrays without a copy where their type is already right."""
        if sys.byteorder != "little":  # pragma: no cover - every platform ddbsc runs on
            raise NotImplementedError("VTU output is written little-endian only")
        data = {"field": piece.field_data, "point": piece.point_data, "cell": piece.cell_data}
        out = [self._head, self._static]
        for (section, name, model), size in zip(
            reversed(self._layout[:-3]), reversed(self._sizes), strict=True
        ):
            value = piece.points if section == "points" else data[section][name]
            if not (
                isinstance(value, np.ndarray)
                and value.dtype == model.dtype
                and value.shape == model.shape
                and value.flags.c_contiguous
            ):
                value = _array(value)
                if value.size != model.size:
                    where = "points" if name is None else f"{section} data {name!r}"
                    raise ValueError(f"{where}: shape {value.shape}, the format's {model.shape}")
                value = np.ascontiguousarray(value.astype(model.dtype).reshape(model.shape))
            out += [size, value]
        out.append(self._tail)
        return out

    def tobytes(self, piece: Piece) -> bytes:
        """The VTU file of ``piece`` (whose structure must be this format's)."""
        return b"".join(
            bytes(b) if isinstance(b, bytes) else memoryview(b).tobytes()
            for b in self.buffers(piece)
        )


def multiblock(blocks) -> str:
    """The text of a ``.vtm`` file: a ``vtkMultiBlockDataSet`` of other VTK files.

    Parameters
    ----------
    blocks : sequence of (str, str)
        Name and file (relative to the ``.vtm``'s folder) of each block, in order; block
        ``i`` gets index ``i``.

    Returns
    -------
    str
        The XML (written atomically by :func:`ddbsc.output.export.write_multiblock`).
    """
    lines = "\n".join(
        f"    <DataSet index={quoteattr(str(i))} name={quoteattr(name)} file={quoteattr(file)}/>"
        for i, (name, file) in enumerate(blocks)
    )
    return (
        '<?xml version="1.0"?>\n'
        '<VTKFile type="vtkMultiBlockDataSet" version="1.0" byte_order="LittleEndian">\n'
        f"  <vtkMultiBlockDataSet>\n{lines}\n  </vtkMultiBlockDataSet>\n</VTKFile>\n"
    )
