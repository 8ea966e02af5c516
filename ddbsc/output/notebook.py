"""States and run folders in memory and in a notebook: meshes, pictures, energies.

``State.to_meshio()``, ``State.to_pyvista()`` and ``State._repr_png_()`` (what Jupyter
shows for a state) call into this module, as does :class:`RunFolder`, a run's output
folder read back (``RunFolder("results/hair")`` shows its last frame in a notebook).
"""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from ..geometry.curve import DiskBSpline
from .meshes import REGION_GRID, SERIES, FrameGeometry
from .vtk import Piece

#: Width of the pictures shown in a notebook, in pixels.
PICTURE_WIDTH = 480


def state_meshes(state, material=None, grid=None) -> dict[str, Piece]:
    """The meshes of :data:`~ddbsc.output.meshes.SERIES` of a simulation state.

    Parameters
    ----------
    state : ddbsc.State
    material : Material, optional
        For the energy densities (zero without).
    grid : (int, int), optional
        Region grid, default :data:`~ddbsc.output.meshes.REGION_GRID`.

    Returns
    -------
    dict of Piece
        ``displacement`` is zero and ``stretch`` one: the state is its own reference.
    """
    curves = [
        DiskBSpline.construct_fast(q.reshape(-1, 3), state.degree, state.knots)
        for q in state.strands
    ]
    materials = None if material is None else [material] * len(curves)
    geometry = FrameGeometry(curves, materials, grid or REGION_GRID)
    pdot = list(np.asarray(state.velocity, dtype=float).reshape(len(curves), -1))
    return geometry.frame([c.disks for c in curves], pdot)


def multiblock(pieces: dict[str, Piece]):
    """A ``pyvista.MultiBlock`` with one block per series (needs pyvista)."""
    import pyvista as pv

    blocks = pv.MultiBlock()
    for name in SERIES:
        blocks[name] = pieces[name].to_pyvista()
    return blocks


def picture(frame: dict, colors=None, width: int = PICTURE_WIDTH, title: str = "") -> bytes:
    """PNG bytes of one frame (meshio meshes by series) in the debug style, or b"" without
    matplotlib."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        from matplotlib.figure import Figure
    except ImportError:  # pragma: no cover - matplotlib is part of the render extra
        return b""
    from .render import Style, draw_frame, frame_bounds

    x0, x1, y0, y1 = frame_bounds([frame])
    height = max(width * (y1 - y0) / (x1 - x0), 120)
    fig = Figure(figsize=(width / 100, height / 100), dpi=100)
    style = Style()
    fig.patch.set_facecolor(style.background)
    ax = fig.add_axes((0, 0, 1, 1))
    draw_frame(ax, frame, (x0, x1, y0, y1), style=style, colors=colors)
    if title:
        ax.text(0.02, 0.98, title, color=style.text, fontsize=9, va="top", transform=ax.transAxes)
    buf = io.BytesIO()
    fig.savefig(buf, format="png", facecolor=style.background)
    return buf.getvalue()


def state_png(state) -> bytes | None:
    """What Jupyter shows for a state: its curves with skeleton and control circles."""
    frame = {k: v.to_meshio() for k, v in state_meshes(state, grid=(41, 5)).items()}
    return picture(frame, title=f"step {state.step}  t = {state.time:.4g} s") or None


class RunFolder:
    """The output folder of ``ddbsc run``, read back.

    Parameters
    ----------
    path : path-like
        A run folder (not a sweep's: open one of its runs).

    Attributes
    ----------
    path : Path
    times : list of float
        Time of each saved frame.
    summary : dict
        ``summary.json``.
    energies : dict of ndarray
        The columns of ``energies.csv`` (see :mod:`ddbsc.output.energies`).

    Raises
    ------
    ddbsc.output.render.RenderError (:mod:`ddbsc.output.reader`)
        If the folder is not a readable run folder.
    """

    def __init__(self, path: str | os.PathLike):
        from .reader import load_run

        self.path = Path(path)
        self._run = load_run(self.path)
        self.times = self._run.times
        self.summary = self._run.summary
        self.energies = self._run.energies

    def __len__(self) -> int:
        return len(self._run.frames)

    def __repr__(self) -> str:
        name = self.summary.get("scene", self.path.name)
        return (
            f"RunFolder({str(self.path)!r}: {name}, {len(self)} frames, t <= {self.times[-1]:.4g})"
        )

    def frame(self, k: int = -1) -> dict:
        """Frame ``k`` (default the last) as one ``meshio.Mesh`` per series."""
        return self._run.frames[k]

    def to_pyvista(self, k: int = -1):
        """Frame ``k`` (default the last) as a ``pyvista.MultiBlock``, one block per series."""
        import pyvista as pv

        blocks = pv.MultiBlock()
        for name in SERIES:
            blocks[name] = pv.from_meshio(self._run.frames[k][name])
        return blocks

    def _repr_png_(self) -> bytes | None:
        title = f"{self.summary.get('scene', '')}  t = {self.times[-1]:.4g} s".strip()
        return picture(self.frame(-1), self._run.colors, title=title) or None
