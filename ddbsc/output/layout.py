"""The run folder's names: every file ddbsc writes there, its patterns, and its cleaning.

A run folder (``ddbsc run SCENE -o DIR``)::

    frame_0000_region.vtu ... frame_0000_disks.vtu   one file per series and saved frame
    run.pvd                                          ParaView collection of every series
    region.pvd outline.pvd skeleton.pvd disks.pvd    ParaView collections, one per series
    energies.csv                                     energies, one row per step
    summary.json                                     parameters, final energies, timings
    checkpoint.npz                                   state at the last saved frame (resume)

A run in chunks adds ``chunks.json`` and ``pieces/chunk-0000/`` (one run folder per
chunk), and its frames are ``.vtm`` multiblocks over the pieces; a sweep writes
``sweep.json`` and one run folder per variant, named by :func:`run_label`. ``ddbsc
render`` writes into ``render/`` (``frame_0000.png``, ``svg/frame_0000.svg``, ...).
Everything here is a name; the files are written by :mod:`ddbsc.output.writer`,
:mod:`ddbsc.output.checkpoint` and :mod:`ddbsc.output.summary`, and read by
:mod:`ddbsc.output.reader`.
"""

from __future__ import annotations

import re
from collections.abc import Iterable
from pathlib import Path

#: The series of a frame: one mesh each (:class:`ddbsc.output.meshes.FrameGeometry`).
SERIES = ("region", "outline", "skeleton", "disks")
#: The lock file and the file naming its holder, in every folder a run writes
#: (:class:`ddbsc.output.folder.FolderLock`).
LOCK = ".ddbsc.lock"
HOLDER = ".ddbsc.holder.json"
#: The summary of a run (or of a run in chunks).
SUMMARY = "summary.json"
#: The chunks of a run in chunks: their curves, folders and status.
CHUNKS = "chunks.json"
#: The folder of the chunks' run folders.
PIECES = "pieces"
#: The variants of a sweep.
SWEEP = "sweep.json"
#: The collection of every series, as parts of each time step.
COLLECTION = "run.pvd"
#: One row of energies per step.
ENERGIES = "energies.csv"
#: What ``ddbsc run --resume`` continues from.
CHECKPOINT = "checkpoint.npz"
#: The folder ``ddbsc render`` writes into.
RENDER = "render"

#: Files of a run folder that ddbsc writes (besides the frames): cleaning touches no other.
RUN_FILES = (SUMMARY, CHECKPOINT, ENERGIES, HOLDER)
#: A frame file of a run: its index and series.
FRAME_FILE = re.compile(rf"frame_(\d{{4,}})_({'|'.join(SERIES)})\.vtu")
#: Every name of a run folder that ddbsc owns (its temporary files are named after them).
OWNED = re.compile(
    "|".join(
        [
            FRAME_FILE.pattern,
            *(rf"{s}\.pvd" for s in SERIES),
            *map(re.escape, (COLLECTION, *RUN_FILES)),
        ]
    )
)


def series_collection(series: str) -> str:
    """The collection of one series: ``{series}.pvd``."""
    return f"{series}.pvd"


def frame_files(index: int, suffix: str = ".vtu") -> dict[str, str]:
    """File names of frame ``index``, by series: ``frame_{index:04d}_{series}{suffix}``
    (``.vtu`` in a run folder, ``.vtm`` over the pieces of a run in chunks)."""
    return {series: f"frame_{index:04d}_{series}{suffix}" for series in SERIES}


def picture_file(index: int, suffix: str) -> str:
    """A picture of frame ``index`` (``ddbsc render``): ``frame_{index:04d}{suffix}``."""
    return f"frame_{index:04d}{suffix}"


def chunk_dir(index: int) -> str:
    """The folder of chunk ``index`` inside the output folder of a run in chunks."""
    return f"{PIECES}/chunk-{index:04d}"


def value_text(value) -> str:
    """A value as a run label spells it (``40.0`` as ``40``)."""
    if isinstance(value, float) and value.is_integer():
        return str(int(value))
    return str(value)


def run_label(pairs: Iterable[tuple[str, object]]) -> str:
    """``alpha=40,beta=2``: the label (and folder name) of a run with these (name, value)
    pairs, every character outside ``A-Za-z0-9_.,=+-`` replaced by ``_``."""
    text = ",".join(f"{name}={value_text(value)}" for name, value in pairs)
    return re.sub(r"[^A-Za-z0-9_.,=+-]", "_", text)


def is_temporary(name: str, owned: re.Pattern) -> bool:
    """True for a temporary file of ``atomic_write`` whose final name matches ``owned``.

    ``atomic_write(path)`` writes ``.{path.name}.{random}.tmp`` (``tempfile.mkstemp``'s 8
    random characters); an editor's ``.notes.txt.swp`` or a user's ``.x.tmp`` do not match.
    """
    match = re.fullmatch(r"\.(.+)\.[a-z0-9_]{8}\.tmp", name)
    return bool(match) and bool(owned.fullmatch(match.group(1)))


def clean(outdir: Path, keep: int = 0) -> None:
    """Remove frames (from index ``keep`` on) and collections of an earlier run in the folder.

    Temporary files that a killed ddbsc process left go too. Only files named as ddbsc
    names its output are touched (:data:`OWNED`): a user's ``frame_notes.vtu`` or editor
    swap file stays. With ``keep == 0`` the collections and the checkpoint go as well.
    """
    for path in outdir.iterdir():
        name = path.name
        frame = FRAME_FILE.fullmatch(name)
        if frame and int(frame.group(1)) >= keep and not path.is_dir():
            path.unlink(missing_ok=True)
        elif is_temporary(name, OWNED) and not path.is_dir():
            path.unlink(missing_ok=True)
    if not keep:
        for series in SERIES:
            (outdir / series_collection(series)).unlink(missing_ok=True)
        (outdir / COLLECTION).unlink(missing_ok=True)
        (outdir / CHECKPOINT).unlink(missing_ok=True)


def clean_chunked(outdir: Path) -> None:
    """:func:`clean`, and the files of a run in chunks over its pieces: the ``.vtm``
    frames, the collections and the summed ``energies.csv``."""
    clean(outdir)
    for path in outdir.glob("frame_*_*.vtm"):
        if path.stem.rsplit("_", 1)[-1] in SERIES:
            path.unlink(missing_ok=True)
    for series in SERIES:
        (outdir / series_collection(series)).unlink(missing_ok=True)
    (outdir / COLLECTION).unlink(missing_ok=True)
    (outdir / ENERGIES).unlink(missing_ok=True)


__all__ = [
    "CHECKPOINT",
    "CHUNKS",
    "COLLECTION",
    "ENERGIES",
    "FRAME_FILE",
    "HOLDER",
    "LOCK",
    "OWNED",
    "PIECES",
    "RENDER",
    "RUN_FILES",
    "SERIES",
    "SUMMARY",
    "SWEEP",
    "chunk_dir",
    "clean",
    "clean_chunked",
    "frame_files",
    "is_temporary",
    "picture_file",
    "run_label",
    "series_collection",
    "value_text",
]
