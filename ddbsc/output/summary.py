"""The summary document of a run folder (``summary.json``): one layout for a run and for a
run in chunks.

:func:`summary_document` builds it, with the parts that grow as the run goes (``final``,
``frames``, ``timings``) empty; the runner fills them in (:class:`ddbsc.scenes.runner.RunSession`),
the writer puts in the frames as written (:meth:`ddbsc.output.writer.RunWriter.summary`),
and a run in chunks builds the whole document over its chunks at the end
(:mod:`ddbsc.distributed`).
"""

from __future__ import annotations

import platform
import re

import numpy as np

from .layout import CHUNKS, COLLECTION, ENERGIES, SERIES, series_collection

#: Version of the layout of ``summary.json``.
SUMMARY_FORMAT = 2

#: The energies of ``final`` (sums over the curves), after its ``step`` and ``time``.
FINAL_ENERGIES = ("kinetic", "potential", "dissipated", "work", "total")


def versions() -> dict:
    """Versions of ddbsc, Python and the numerical libraries."""
    import meshio
    import scipy

    from .. import __version__

    return {
        "ddbsc": __version__,
        "python": platform.python_version(),
        "numpy": np.__version__,
        "scipy": scipy.__version__,
        "meshio": meshio.__version__,
        "platform": platform.platform(),
    }


def curve_colors(run) -> list[str | None]:
    """The ``color`` of each curve of the run's scene document (None where not given)."""
    return [c.get("color") for c in run.document.get("curves", [])]


def frames_entry(every: int, count: int, last: tuple | None) -> dict:
    """The ``frames`` entry: ``count``, ``every`` and the (step, time) of the ``last``."""
    return {
        "count": count,
        "every": every,
        "last_step": last[0] if last else None,
        "last_time": last[1] if last else None,
    }


def with_frames(message: str, n: int) -> str:
    """An interruption's message (``"interrupted after 3 frames"``) with ``n`` frames."""
    return re.sub(r"after \d+ frames", f"after {n} frames", message)


def summary_document(
    scene,
    run,
    *,
    status: str = "running",
    message: str = "",
    grid: dict | None = None,
    chunks: tuple[int, list[dict]] | None = None,
    final: dict | None = None,
    frames: dict | None = None,
    timings: dict | None = None,
) -> dict:
    """The document of ``summary.json``.

    Parameters
    ----------
    scene : Scene
    run : Run
        The run (of ``scene``) the folder holds.
    status : {"running", "completed", "failed", "interrupted"}
    message : str
        Why a run failed or stopped.
    grid : dict, optional
        The assembly grids of the run (:func:`ddbsc.scenes.gridspec.grid_record`); a run
        folder's summary has them.
    chunks : (int, list of dict), optional
        For a run in chunks: the most curves of a chunk and one record per chunk. Its
        summary has no run label, grid, scene document or versions (each chunk's own
        summary has them), and names ``chunks.json`` among its files.
    final, frames, timings : dict, optional
        The final energies (``step``, ``time`` and :data:`FINAL_ENERGIES`), the frames
        (:func:`frames_entry`) and the timings; empty by default.

    Returns
    -------
    dict
        In the order the file lists it.
    """
    doc = {
        "format": SUMMARY_FORMAT,
        "scene": scene.name,
        "description": scene.description,
        "source": str(scene.source),
    }
    if chunks is None:
        doc |= {"run": run.label, "sweep_values": run.values}
    doc |= {"status": status, "message": message}
    if chunks is not None:
        doc |= {"chunk": chunks[0], "chunks": chunks[1]}
    parameters = {
        "dt": run.dt,
        "steps": run.steps,
        "every": run.every,
        "scheme": run.scheme,
        "inertia": run.inertia,
        "mass": run.mass,
    }
    if chunks is None:
        parameters |= {"grid": grid, "scene": run.document}
    files = {
        "energies": ENERGIES,
        "collection": COLLECTION,
        "series": {s: series_collection(s) for s in SERIES},
    }
    if chunks is None:
        note = f"sums over all curves; total = kinetic + potential; every step in {ENERGIES}"
    else:
        files["chunks"] = CHUNKS
        note = (
            f"sums over all chunks (the steps every chunk has); total = kinetic + potential; "
            f"every step in {ENERGIES} (per curve: each chunk's {ENERGIES})"
        )
    doc |= {
        "parameters": parameters,
        "curves": [b.name for b in run.bodies],
        "colors": curve_colors(run),
        "files": files,
        "energy_note": note,
        "final": final or {},
        "frames": frames or {},
        "timings": timings or {},
    }
    if chunks is None:
        doc["versions"] = versions()
    return doc


__all__ = [
    "FINAL_ENERGIES",
    "SUMMARY_FORMAT",
    "curve_colors",
    "frames_entry",
    "summary_document",
    "versions",
    "with_frames",
]
