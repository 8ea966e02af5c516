"""One scene in chunks of strands, each chunk a task: on a Dask cluster, or in this process.

``ddbsc run SCENE --scheduler ADDRESS | local[:WORKERS] [--chunk S]`` (and ``--chunk S``
alone: the chunks one after another in this process) splits the scene's curves into
chunks of at most ``S`` consecutive curves (:func:`partition`; curves coupled by a
constraint would stay in one chunk: no constraint couples two curves today). Each chunk is
run by the ordinary runner (:func:`ddbsc.scenes.runner.run_one`) as one
``dask.distributed`` task into its own folder, with its own frames, checkpoint and
summary; it is assembled on the grid of its whole batch group (:meth:`Run.grids`), so its
numbers are those of the single-process run (the arithmetic of a strand is its own). A
chunk that fails is reported with its curves; the others run on and are kept.

Output (``DIR``)::

    pieces/chunk-0000/ ...          one run folder per chunk (frames, collections,
                                    energies.csv, summary, checkpoint)
    frame_0000_region.vtm ...       each frame of each series: a multiblock over the pieces
    run.pvd                         ParaView collection of every series (.vtm frames)
    region.pvd ... disks.pvd        ParaView collections of the .vtm frames, one per series
    energies.csv                    the summed columns (kinetic ... rigidity) added up over
                                    the chunks, for the steps every chunk has
    chunks.json                     the chunks: their curves, folders and status
    summary.json                    status, failed chunks, final energies, frames (as a
                                    single run's)

A chunk's frames are read from its ``.pvd`` collections and their steps from its
``energies.csv``; ``ddbsc render DIR`` draws the whole scene (it reads the ``.vtm`` frames
over the pieces, :func:`ddbsc.output.render.read_frame`).

``--resume DIR`` resumes every chunk from its own checkpoint (completed chunks are kept).
Needs the ``sweep`` extra for a cluster (``pip install "ddbsc[sweep]"``).
"""

from __future__ import annotations

import json
import logging
import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .errors import CheckpointError, DDBSCError, SceneError
from .output.layout import CHECKPOINT, CHUNKS, ENERGIES, chunk_dir, clean_chunked, frame_files
from .output.reader import listed_frames as chunk_frames
from .output.reader import read_folder_totals, read_summary

log = logging.getLogger(__name__)

INDEX_FORMAT = 1
#: Default chunk: strands of one task (about 0.1 s a step for 8-disk strands here).
DEFAULT_CHUNK = 2048


# -- chunks ---------------------------------------------------------------------------------
def coupled(run) -> list[list[int]]:
    """The bodies of ``run`` in units that must be stepped together, in body order.

    A constraint or force table naming other curves (a ``curves`` key: none of today's
    types has one) couples its body with those; every other body is a unit of its own.
    """
    names = {b.name: i for i, b in enumerate(run.bodies)}
    parent = list(range(len(run.bodies)))

    def root(i: int) -> int:
        while parent[i] != i:
            parent[i] = parent[parent[i]]
            i = parent[i]
        return i

    for i, body in enumerate(run.bodies):
        for spec in (*body.constraints, *body.forces):
            for other in spec.get("curves", []) if isinstance(spec, dict) else []:
                if other in names:
                    parent[root(names[other])] = root(i)
    units: dict[int, list[int]] = {}
    for i in range(len(run.bodies)):
        units.setdefault(root(i), []).append(i)
    return sorted(units.values(), key=lambda u: u[0])


def partition(run, chunk: int) -> list[list[int]]:
    """Chunks of at most ``chunk`` bodies (a larger coupled unit is one chunk), in order.

    Raises
    ------
    SceneError
        If ``chunk`` is not a whole number >= 1.
    """
    if not (isinstance(chunk, int) and not isinstance(chunk, bool) and chunk >= 1):
        raise SceneError(f"--chunk must be a whole number >= 1, got {chunk!r}")
    out: list[list[int]] = []
    for unit in coupled(run):
        if out and len(out[-1]) + len(unit) <= chunk:
            out[-1].extend(unit)
        else:
            out.append(list(unit))
    return out


# -- one task -------------------------------------------------------------------------------
def run_chunk(
    source: str,
    overrides: dict,
    members: list[int],
    grids: dict,
    outdir: str,
    resume: bool = False,
    threads: int | None = None,
) -> dict:
    """Run the bodies ``members`` of a scene into ``outdir`` (a Dask task); never raises.

    Returns
    -------
    dict
        ``status`` (``completed``, ``failed`` or ``interrupted``), ``error``, ``wall_s`` and
        ``steps_done``.
    """
    from .scenes import load_scene
    from .scenes.runner import run_one

    start = time.perf_counter()
    record = {"status": "failed", "error": "", "steps_done": 0}
    if threads is not None:
        try:
            import numba

            numba.set_num_threads(max(1, min(threads, numba.config.NUMBA_NUM_THREADS)))
        except ImportError:  # pragma: no cover - numba is a core dependency
            pass
    try:
        scene = load_scene(source, overrides, chunk=len(members))
        run = scene.runs[0].subset(members, grids)
        summary = run_one(scene, run, Path(outdir), progress=False, resume=resume)
        record["status"] = summary["status"]
    except KeyboardInterrupt:  # Ctrl-C in this process: its summary says so; stop all
        raise
    except Exception as err:  # reported with the chunk's curves, never lost
        record["error"] = (
            str(err) if isinstance(err, DDBSCError) else f"{type(err).__name__}: {err}"
        )
    record["steps_done"] = steps_done(Path(outdir))
    record["wall_s"] = time.perf_counter() - start
    return record


def steps_done(folder: Path) -> int:
    """The last step a chunk's folder has recorded: its summary's ``final`` step, or the
    last row of its ``energies.csv`` (0 for neither)."""
    final = (read_summary(folder) or {}).get("final")
    if isinstance(final, dict) and isinstance(final.get("step"), int):
        return final["step"]
    totals = read_folder_totals(folder)
    return int(totals["step"][-1]) if totals is not None and len(totals["step"]) else 0


# -- the run --------------------------------------------------------------------------------
def parse_scheduler(text: str | None) -> tuple[str | None, int]:
    """``"local"`` / ``"local:N"`` -> (None, N) (a new LocalCluster), an address -> (it, 0).

    Raises
    ------
    SceneError
        For ``local:`` without a whole number of workers from 1 to 64.
    """
    if text is None:
        return None, 0
    if text == "local" or text.startswith("local:"):
        count = text.partition(":")[2] or "2"
        if not (count.isdigit() and 1 <= int(count) <= 64):
            raise SceneError(f"--scheduler {text}: local:N needs N workers from 1 to 64")
        return None, int(count)
    return text, 0


def run_chunks(
    scene,
    outdir: str | Path,
    *,
    source: str,
    overrides: dict | None = None,
    chunk: int = DEFAULT_CHUNK,
    scheduler: str | None = None,
    n_workers: int = 0,
    resume: bool = False,
    client=None,
    report: Callable[[dict], None] | None = None,
) -> dict:
    """Run ``scene`` in chunks of ``chunk`` curves and write the collections over them.

    Parameters
    ----------
    scene : Scene
        Loaded from ``source`` with ``overrides`` (every task loads it again).
    outdir : path-like
    source : str
        The scene file or built-in name (the workers read it: a cluster needs a shared
        file system, for the scene and the output folder).
    overrides : dict, optional
        The scene overrides (``--set``, ``--steps``, ...).
    chunk : int
        Most curves of a chunk.
    scheduler : str, optional
        Address of a running Dask scheduler.
    n_workers : int
        Without ``scheduler``: 0 runs the chunks one after another in this process, N > 0
        on a new LocalCluster of N single-threaded workers.
    resume : bool
        Continue an interrupted run in ``outdir`` (same scene, options and chunk).
    client : dask.distributed.Client, optional
        Use this client (and leave it open).
    report : callable, optional
        Called with each chunk's record as it finishes.

    Returns
    -------
    dict
        The summary written to ``summary.json``.

    Raises
    ------
    SceneError
        For a sweep scene or a bad chunk.
    CheckpointError
        With ``resume``: no ``chunks.json``, or one of another scene or chunk.
    FolderInUseError
        If another process holds ``outdir``.
    """
    from .output.folder import FolderLock

    if scene.is_sweep:
        raise SceneError(f"{source}: a scene with a [sweep] table runs with ddbsc sweep")
    run = scene.runs[0]
    outdir = Path(outdir).resolve()
    if resume and not outdir.is_dir():
        raise CheckpointError(f"{outdir}: no such folder to resume")
    outdir.mkdir(parents=True, exist_ok=True)
    with FolderLock(outdir):
        return _run_chunks(
            scene, run, outdir, source, dict(overrides or {}), chunk, scheduler, n_workers,
            resume, client, report,
        )  # fmt: skip


def _scene_digest(run, chunk: int) -> str:
    from .output.checkpoint import scene_hash

    return f"{scene_hash(run)}:{chunk}"


def _run_chunks(
    scene, run, outdir, source, overrides, chunk, scheduler, n_workers, resume, client, report
):
    start = time.perf_counter()
    chunks = partition(run, chunk)
    digest = _scene_digest(run, chunk)
    if resume:
        try:
            index = json.loads((outdir / CHUNKS).read_text())
        except (OSError, ValueError):
            raise CheckpointError(
                f"{outdir}: no readable {CHUNKS}: not the output folder of a run in chunks "
                "(resume it without --chunk and --scheduler)"
            ) from None
        if index.get("digest") != digest or [c.get("members") for c in index["chunks"]] != chunks:
            raise CheckpointError(
                f"{outdir / CHUNKS}: written for another scene, other options or another "
                "--chunk; resume with the same scene, options and --chunk"
            )
    else:
        clean_chunked(outdir)
    names = [b.name for b in run.bodies]
    records = [
        {
            "index": k,
            "dir": chunk_dir(k),
            "curves": [names[i] for i in members],
            "members": members,
            "status": "pending",
            "error": "",
        }
        for k, members in enumerate(chunks)
    ]
    todo = []
    for rec in records:
        folder = outdir / rec["dir"]
        done = read_summary(folder) if resume else None
        if done and done.get("status") == "completed":
            rec["status"] = "completed"
            continue
        todo.append((rec, resume and (folder / CHECKPOINT).is_file()))
    write_index(outdir, scene, digest, chunk, records)
    grids = run.grids()
    threads = 1 if scheduler is None and n_workers > 0 else None
    log.info(
        "%s: %d curves in %d chunks of at most %d, %d to run, on %s",
        scene.name,
        len(names),
        len(records),
        chunk,
        len(todo),
        scheduler or (f"a local cluster of {n_workers} workers" if n_workers else "this process"),
    )
    last = [-math.inf]

    def finished(rec: dict, result: dict) -> None:
        rec.update(status=result["status"], error=result.get("error", ""))
        rec["wall_s"] = result.get("wall_s")
        if report is not None:
            report(rec)
        if time.perf_counter() - last[0] > 1.0:
            write_collections(outdir, records)
            write_index(outdir, scene, digest, chunk, records)
            last[0] = time.perf_counter()

    args = [(source, overrides, rec["members"], grids, str(outdir / rec["dir"])) for rec, _ in todo]
    try:
        if scheduler is None and n_workers == 0 and client is None:
            for (rec, again), task in zip(todo, args, strict=True):
                finished(rec, run_chunk(*task, resume=again))
        else:
            _on_dask(todo, args, scheduler, n_workers, client, threads, finished)
    except KeyboardInterrupt:
        for rec, _ in todo:
            if rec["status"] == "pending":
                rec["status"] = "interrupted"
        _finish(outdir, scene, run, digest, chunk, records, start)
        raise
    return _finish(outdir, scene, run, digest, chunk, records, start)


def _on_dask(todo, args, scheduler, n_workers, client, threads, finished) -> None:
    from .sweep import dask_client

    own = client is None
    cluster = None
    if own:
        client, cluster = dask_client(scheduler, max(1, n_workers), True)
    try:
        from dask.distributed import as_completed

        futures = {}
        for (rec, again), task in zip(todo, args, strict=True):
            future = client.submit(
                run_chunk,
                *task,
                resume=again,
                threads=threads,
                key=f"ddbsc-chunk-{rec['index']}-{time.time_ns()}",
                pure=False,
            )
            futures[future] = rec
        for future in as_completed(futures):
            rec = futures[future]
            try:
                result = future.result()
            except Exception as err:  # the task itself was lost (worker died, cancelled)
                result = {"status": "failed", "error": f"{type(err).__name__}: {err}"}
            finished(rec, result)
    finally:
        if own:
            client.close()
            if cluster is not None:
                cluster.close()


def write_index(outdir: Path, scene, digest: str, chunk: int, records: list[dict]) -> None:
    """Write ``chunks.json``: the chunks, their curves, folders and status."""
    from .output.export import write_json

    write_json(
        outdir / CHUNKS,
        {
            "format": INDEX_FORMAT,
            "scene": scene.name,
            "source": str(scene.source),
            "digest": digest,
            "chunk": chunk,
            "chunks": records,
        },
    )


def write_collections(outdir: Path, records: list[dict]) -> list[dict]:
    """Write every frame of every series as a ``.vtm`` over the chunks' pieces, and the
    collections of them (``{series}.pvd`` and ``run.pvd``); return the frame records.

    Frame k lists the chunks that wrote frame k (a failed chunk stops early); a frame no
    chunk wrote is not listed.
    """
    from .output.export import write_collections as write_pvds
    from .output.export import write_multiblock

    pieces = [(rec, chunk_frames(outdir / rec["dir"])) for rec in records]
    count = max((len(frames) for _, frames in pieces), default=0)
    frames = []
    for k in range(count):
        having = [(rec, fr[k]) for rec, fr in pieces if len(fr) > k]
        if not having:
            continue
        first = having[0][1]
        files = frame_files(k, ".vtm")
        for series, name in files.items():
            blocks = [
                (Path(rec["dir"]).name, rec["dir"] + "/" + frame["files"][series])
                for rec, frame in having
            ]
            write_multiblock(outdir / name, blocks)
        frames.append({"index": k, "step": first["step"], "time": first["time"], "files": files})
    write_pvds(outdir, frames)
    return frames


def sum_energies(outdir: Path, records: list[dict], frames: list[dict]) -> dict:
    """Write ``energies.csv`` of the whole scene: the summed columns (:data:`TOTALS`) of the
    chunks' tables added up, for the steps every chunk has; return its columns.

    The per-curve columns stay in each chunk's own ``energies.csv``. ``frame`` marks the
    steps of the frames listed in the collections.
    """
    from .output.energies import TOTALS, format_row
    from .output.export import atomic_write

    tables = [read_folder_totals(outdir / rec["dir"]) for rec in records]
    common = min((0 if t is None else len(t["step"]) for t in tables), default=0)
    out = {"step": np.zeros(0, np.int64), "time": np.zeros(0), "frame": np.zeros(0, np.int64)}
    out |= {key: np.zeros(0) for key in TOTALS}
    if common:
        out["step"] = tables[0]["step"][:common]
        out["time"] = tables[0]["time"][:common]
        for key in TOTALS:
            stacked = np.stack([t[key][:common] for t in tables])
            out[key] = np.array([math.fsum(col) for col in stacked.T])
    saved = {f["step"]: f["index"] for f in frames}
    out["frame"] = np.array([saved.get(int(s), -1) for s in out["step"]], dtype=np.int64)

    def write(tmp):
        with open(tmp, "w", encoding="utf-8") as fh:
            fh.write(",".join(["step", "time", "frame", *TOTALS]) + "\n")
            for i in range(len(out["step"])):
                frame = int(out["frame"][i])
                fh.write(
                    format_row(
                        out["step"][i],
                        out["time"][i],
                        None if frame < 0 else frame,
                        [out[key][i] for key in TOTALS],
                        (),
                    )
                )

    atomic_write(outdir / ENERGIES, write)
    return out


def _finish(outdir, scene, run, digest, chunk, records, start) -> dict:
    """Write the collections, the index, ``energies.csv`` and the summary over the chunks."""
    from .output.export import write_json
    from .output.layout import SUMMARY
    from .output.summary import FINAL_ENERGIES, frames_entry, summary_document

    frames = write_collections(outdir, records)
    write_index(outdir, scene, digest, chunk, records)
    energies = sum_energies(outdir, records, frames)
    summaries = [read_summary(outdir / rec["dir"]) or {} for rec in records]
    failed = [r for r in records if r["status"] not in ("completed", "pending")]
    status = "completed"
    if any(r["status"] == "interrupted" for r in records):
        status = "interrupted"
    elif failed:
        status = "failed"
    message = "; ".join(
        f"chunk {r['index']} ({_curve_list(r['curves'])}) {r['status']}: {r['error']}"
        for r in failed
    )
    final = {}
    if len(energies["step"]):
        final = {"step": int(energies["step"][-1]), "time": float(energies["time"][-1])}
        final |= {key: float(energies[key][-1]) for key in FINAL_ENERGIES}
    steps = [s.get("timings", {}).get("steps_s") or 0.0 for s in summaries]
    chunks = [
        {k: r.get(k) for k in ("index", "dir", "status", "error", "wall_s")}
        | {"curves": len(r["curves"]), "steps_done": steps_done(outdir / r["dir"])}
        for r in records
    ]
    last = (frames[-1]["step"], frames[-1]["time"]) if frames else None
    summary = summary_document(
        scene,
        run,
        status=status,
        message=message,
        chunks=(chunk, chunks),
        final=final,
        frames=frames_entry(run.every, len(frames), last),
        timings={"wall_s": time.perf_counter() - start, "chunk_steps_s": steps},
    )
    write_json(outdir / SUMMARY, summary)
    return summary


def _curve_list(names: list[str], most: int = 4) -> str:
    """``"a, b, c and 97 more"``: the curves of a chunk, for one line."""
    shown = ", ".join(names[:most])
    return shown + (f" and {len(names) - most} more" if len(names) > most else "")


__all__ = [
    "DEFAULT_CHUNK",
    "chunk_dir",
    "coupled",
    "parse_scheduler",
    "partition",
    "run_chunk",
    "run_chunks",
    "chunk_frames",
    "steps_done",
    "sum_energies",
    "write_collections",
]
