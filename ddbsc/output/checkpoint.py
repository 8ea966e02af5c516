"""The run folder's checkpoint: what ``ddbsc run --resume`` continues from.

``checkpoint.npz`` (:data:`~ddbsc.output.layout.CHECKPOINT`) is an ``np.savez`` archive
of plain arrays: its ``format``, the :func:`scene_hash` of the run it belongs to, the
``step``, the number of ``batches``, the saved frames (``frame_steps`` (F,),
``frame_times`` (F,)) and, for each simulation ``i``, the entries of its
:meth:`~ddbsc.Simulation.checkpoint` as ``batch{i}.{key}``; a ``digest`` over all of them
tells an edited or pieced-together file. What each simulation's entries hold is the
engine's; this module writes and reads the file around them.

Reading is bounded (:func:`read_checkpoint`): only the entries a checkpoint of the run has
are read, each only when its declared size fits what the run can produce, so a forged
archive costs no more than a real one. A ``run`` here is a :class:`ddbsc.scenes.Run` (its
``document``, ``steps``, ``every``, ``source``, ``label`` and ``batches()``).
"""

from __future__ import annotations

import hashlib
import io
import json
import zipfile
from pathlib import Path

import numpy as np

from ..errors import CheckpointError
from ..limits import frame_count
from .export import atomic_write, json_default
from .layout import frame_files

#: 3: the energies moved to ``energies.csv`` (2 held them, every step, with a digest).
CHECKPOINT_FORMAT = 3


def scene_hash(run) -> str:
    """SHA-256 of a run's validated scene document: what a checkpoint must belong to."""
    text = json.dumps(run.document, sort_keys=True, default=json_default)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def _digest(arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 over every entry but ``digest``: names, dtypes, shapes and bytes, in order."""
    h = hashlib.sha256()
    for key in sorted(arrays):
        if key == "digest":
            continue
        value = np.ascontiguousarray(arrays[key])
        h.update(f"{key}\0{value.dtype.str}\0{value.shape}\0".encode())
        h.update(value.tobytes())
    return h.hexdigest()


def checkpoint_arrays(digest: str, saved: list[dict], step: int, frames) -> dict:
    """The entries of a checkpoint at ``step``, with their digest (see the module
    docstring): ``digest`` is :func:`scene_hash` of the run, ``saved`` the
    :meth:`~ddbsc.Simulation.checkpoint` of each simulation, ``frames`` (step, time) pairs.
    The writer (:meth:`ddbsc.output.writer.RunWriter.checkpoint`) writes them."""
    arrays = {
        "format": np.array(CHECKPOINT_FORMAT),
        "scene_hash": np.array(digest),
        "step": np.array(int(step)),
        "batches": np.array(len(saved)),
        # binary arrays, not JSON: cheap to write, and exact
        "frame_steps": np.array([f[0] for f in frames], dtype=np.int64),
        "frame_times": np.array([f[1] for f in frames], dtype=float),
    }
    for i, checkpoint in enumerate(saved):
        arrays |= {f"batch{i}.{key}": value for key, value in checkpoint.items()}
    arrays["digest"] = np.array(_digest(arrays))
    return arrays


#: Room for an ``.npy`` header (numpy writes 128 bytes for these arrays).
NPY_HEADER = 4096


def layouts(sims) -> list[dict[str, int]]:
    """The entries of each simulation's :meth:`~Simulation.checkpoint` and their sizes: what
    a checkpoint of a run with these simulations holds (the engine decides, by scheme)."""
    return [{key: value.size for key, value in sim.checkpoint().items()} for sim in sims]


def _entry_bounds(run, batches: list[dict[str, int]]) -> dict[str, int]:
    """The largest number of elements each known entry of the run's checkpoint may hold."""
    frames = frame_count(run.steps, run.every)
    bounds = {"format": 1, "scene_hash": 1, "digest": 1, "step": 1, "batches": 1}
    bounds |= {"frame_steps": frames, "frame_times": frames}
    for i, layout in enumerate(batches):
        bounds |= {f"batch{i}.{key}": size for key, size in layout.items()}
    return bounds


def _load_entries(path: Path, bounds: dict[str, int]) -> dict[str, np.ndarray]:
    """The known entries of the ``.npz`` at ``path``, each read only if its declared and its
    real size fit its bound (a ``<U64`` string or 8-byte numbers); others are not read.

    Raises
    ------
    ValueError
        For a missing entry, or one larger than its bound.
    """
    limit = (NPY_HEADER + 512) * len(bounds) + 8 * sum(bounds.values())
    if path.stat().st_size > 4 * limit:  # zip overhead is far smaller than the arrays
        raise ValueError(f"{path.stat().st_size} bytes, more than this scene's checkpoint holds")
    out = {}
    with zipfile.ZipFile(path) as archive:
        infos = {info.filename: info for info in archive.infolist()}
        for key, count in bounds.items():
            info = infos.get(f"{key}.npy")
            if info is None:
                raise ValueError(f"no entry {key!r}")
            # 8-byte numbers; the two hashes are strings of 64 four-byte characters
            bound = NPY_HEADER + (256 if key in ("scene_hash", "digest") else 8) * count
            if info.file_size > bound:
                raise ValueError(
                    f"entry {key!r} declares {info.file_size} bytes, more than the {bound} "
                    "it can hold for this scene"
                )
            with archive.open(info) as fh:
                raw = fh.read(bound + 1)
            if len(raw) > bound:
                raise ValueError(f"entry {key!r} holds more than the {bound} bytes it declares")
            out[key] = np.lib.format.read_array(io.BytesIO(raw), allow_pickle=False)
            if out[key].size > count:
                raise ValueError(f"entry {key!r} has {out[key].size} values, at most {count}")
    return out


def read_checkpoint(path: Path, run, batches: list[dict[str, int]] | None = None) -> dict:
    """The checkpoint of ``run`` at ``path``, checked against its digest and the run's scene.

    Reading is bounded: only the entries a checkpoint of this run has are read, each only
    when its declared size fits what the run can produce (its steps, frames and its
    simulations' entries), so a forged archive costs no more than a real one.

    Parameters
    ----------
    path : Path
    run : Run
    batches : list of dict, optional
        :func:`layouts` of the run's simulations; default: those of :meth:`Run.batches`
        (which builds them).

    Returns
    -------
    dict
        ``step`` (int), ``frames`` (list of frame records) and ``batches`` (one dict of
        arrays per simulation, for :meth:`Simulation.restore`).

    Raises
    ------
    CheckpointError
        If the file is missing, damaged, edited (its digest), or was written for another
        scene or other options.
    """
    if not path.is_file():
        raise CheckpointError(
            f"{path}: no checkpoint to resume from (is {path.parent} the output folder of "
            "`ddbsc run`? a run writes its checkpoint with its first frame); run the scene "
            "again without --resume"
        )
    if batches is None:
        batches = layouts([sim for sim, _ in run.batches()])
    try:
        if not zipfile.is_zipfile(path):
            raise ValueError("not a .npz archive")
        contents = _load_entries(path, _entry_bounds(run, batches))
        if contents["format"].shape != () or int(contents["format"]) != CHECKPOINT_FORMAT:
            raise ValueError(f"format {contents['format']}, expected {CHECKPOINT_FORMAT}")
        if str(contents["digest"]) != _digest(contents):
            raise ValueError(
                "its digest does not match its contents: it was edited, or pieced together "
                "from other checkpoints"
            )
        digest = str(contents["scene_hash"])
        steps, times = contents["frame_steps"], contents["frame_times"]
        if steps.shape != times.shape or steps.ndim != 1:
            raise ValueError("frame steps and times do not match")
        frames = [
            {
                "index": i,
                "step": int(step),
                "time": float(t),
                "files": frame_files(i),
            }
            for i, (step, t) in enumerate(zip(steps, times, strict=True))
        ]
        out = {"step": int(contents["step"]), "frames": frames}
        n = int(contents["batches"])
        if n != len(batches):
            raise ValueError(f"{n} simulations saved, the scene has {len(batches)}")
        out["batches"] = [
            {key: contents[f"batch{i}.{key}"] for key in layout} for i, layout in enumerate(batches)
        ]
    except Exception as err:  # zip, npy, JSON or key errors: all mean a damaged file
        raise CheckpointError(
            f"{path}: damaged checkpoint, cannot resume ({type(err).__name__}: {err}); "
            "run the scene again without --resume"
        ) from None
    if digest != scene_hash(run):
        raise CheckpointError(
            f"{path}: the checkpoint belongs to another scene or other options than "
            f"{run.source or 'this scene'}{f' ({run.label})' if run.label else ''}; resume "
            "with the same scene file and the same --steps, --dt and --every as the "
            "interrupted run"
        )
    problem = _inconsistency(out, path.parent)
    if problem:
        raise CheckpointError(
            f"{path}: damaged checkpoint, cannot resume ({problem}); run the scene again "
            "without --resume"
        )
    return out


def _inconsistency(checkpoint: dict, folder: Path) -> str | None:
    """What makes a checkpoint disagree with itself or with its folder, or None."""
    step, frames = checkpoint["step"], checkpoint["frames"]
    if step < 0:
        return f"negative step {step}"
    times = [f["time"] for f in frames]
    if not all(np.isfinite(times)):
        return "non-finite times"
    frame_steps = [f["step"] for f in frames]
    if any(b <= a for a, b in zip(frame_steps, frame_steps[1:], strict=False)) or any(
        not 0 <= k <= step for k in frame_steps
    ):
        return f"frame steps {frame_steps} do not increase within 0..{step}"
    missing = [n for f in frames for n in f["files"].values() if not (folder / n).is_file()]
    if missing:
        return f"{len(missing)} files of the frames it lists are missing, e.g. {missing[0]}"
    return None


def write_checkpoint(path: str | Path, arrays: dict[str, np.ndarray]) -> Path:
    """Atomically write a checkpoint: ``np.savez`` of ``arrays`` (:func:`checkpoint_arrays`)."""

    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)

    return atomic_write(path, write)


__all__ = [
    "CHECKPOINT_FORMAT",
    "checkpoint_arrays",
    "layouts",
    "read_checkpoint",
    "scene_hash",
    "write_checkpoint",
]
