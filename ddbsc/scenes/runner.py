"""Run a loaded scene: step every body in lockstep, write frames, energies and a summary.

Output of one run (``outdir``)::

    frame_0000_region.vtu ... frame_0000_disks.vtu   one file per series and saved frame
    run.pvd                                          ParaView collection of every series
    region.pvd outline.pvd skeleton.pvd disks.pvd    ParaView collections, one per series
    energies.csv                                     energies, one row per step
    summary.json                                     parameters, final energies, timings
    checkpoint.npz                                   state at the last saved frame (resume)

(:mod:`ddbsc.output.meshes` describes the meshes and their fields,
:mod:`ddbsc.output.energies` the columns of ``energies.csv``.) The files are written by
:mod:`ddbsc.output.writer`, in a process of its own where it can: the stepping loop hands
each frame over and goes on.

A sweep writes one such folder per value, named by the value (``alpha=40``), and a
``sweep.json`` listing them.

``checkpoint.npz`` is rewritten (atomically) with a saved frame at most every
:data:`CHECKPOINT_EVERY_S`, and when the run ends however it ends (completed, failed,
interrupted), after the frames and energy rows before it. It holds
:meth:`~ddbsc.Simulation.checkpoint` of every simulation (batch), the step, the frame
list and a hash of the run's validated scene document, so that ``run_scene(...,
resume=True)`` (``ddbsc run SCENE --resume DIR``) continues an interrupted run (from the
checkpoint's frames and the rows of ``energies.csv`` up to its step) and ends with the
same files and the same final state as an uninterrupted one.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import math
import os
import platform
import re
import signal
import sys
import threading
import time
import zipfile
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..errors import CheckpointError, Terminated
from ..limits import frame_count
from ..output.export import COLLECTION, SERIES, json_default, write_collections, write_json
from ..output.folder import HOLDER, FolderLock, is_temporary, safe_component
from .gridspec import grid_record
from .loader import Run, Scene

ENERGIES = ("kinetic", "potential", "dissipated", "work")

log = logging.getLogger(__name__)

#: Seconds between rewrites of ``summary.json`` with a checkpoint while a run goes on (it is
#: always written when the run completes, fails or is interrupted).
SUMMARY_EVERY_S = 1.0
#: Seconds between checkpoints while a run goes on: the state of every saved frame is kept,
#: and written at most this often (replacing a file is the slowest part of writing a frame)
#: and when the run ends, however it ends. A killed run resumes from at most this far back.
CHECKPOINT_EVERY_S = 0.5

CHECKPOINT = "checkpoint.npz"
#: 3: the energies moved to ``energies.csv`` (2 held them, every step, with a digest).
CHECKPOINT_FORMAT = 3
#: Version of the layout of ``summary.json``.
SUMMARY_FORMAT = 2


class Progress:
    """The progress of a run: a tqdm bar on a terminal, log lines otherwise.

    Parameters
    ----------
    total : int
        Steps of the run.
    label : str
        Put before the bar (the scene and the run).
    stream : file, optional
        Where the bar goes (default: stderr).
    enabled : bool or None
        True: a bar on ``stream``, terminal or not; None: a bar only if ``stream`` is a
        terminal; False: no bar. Without a bar, the progress is logged (``logging.INFO``
        of ``ddbsc.scenes.runner``) once per quarter of the run.
    """

    def __init__(self, total: int, label: str = "", stream=None, enabled: bool | None = True):
        self.total, self.label = total, label
        self.stream = stream if stream is not None else sys.stderr
        if enabled is None:
            enabled = hasattr(self.stream, "isatty") and self.stream.isatty()
        self.bar = None
        if enabled:
            from tqdm import tqdm

            self.bar = tqdm(
                total=total,
                desc=label.rstrip(": "),
                unit="step",
                file=self.stream,
                mininterval=0.1,
            )
        self.start = time.perf_counter()
        self.quarter = 0

    @property
    def tty(self) -> bool:
        """True while a bar is shown (a failure message then starts on a new line)."""
        return self.bar is not None

    def update(self, step: int, sim_time: float) -> None:
        """Record that ``step`` of the run is done, at simulated time ``sim_time``."""
        if self.bar is not None:
            self.bar.set_postfix_str(f"t = {sim_time:.4g} s", refresh=False)
            self.bar.update(step - self.bar.n)
            if step >= self.total:
                self.close()
            return
        if (4 * step) // max(self.total, 1) > self.quarter:
            self.quarter = (4 * step) // max(self.total, 1)
            elapsed = max(time.perf_counter() - self.start, 1e-9)
            log.info(
                "%s%d/%d steps, %.1f steps/s, t = %.4g s",
                self.label,
                step,
                self.total,
                step / elapsed,
                sim_time,
            )

    def close(self) -> None:
        """End the bar (its line stays)."""
        if self.bar is not None:
            self.bar.close()
            self.bar = None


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


#: Files of a run folder that ddbsc writes (besides the frames): cleaning touches no other.
RUN_FILES = ("summary.json", CHECKPOINT, "energies.csv", HOLDER)
FRAME_FILE = re.compile(rf"frame_(\d{{4,}})_({'|'.join(SERIES)})\.vtu")
OWNED = re.compile(
    "|".join(
        [
            FRAME_FILE.pattern,
            *(rf"{s}\.pvd" for s in SERIES),
            *map(re.escape, (COLLECTION, *RUN_FILES)),
        ]
    )
)


def _clean(outdir: Path, keep: int = 0) -> None:
    """Remove frames (from index ``keep`` on) and collections of an earlier run in the folder.

    Temporary files that a killed ddbsc process left go too. Only files named as ddbsc
    names its output are touched (:data:`OWNED`): a user's ``frame_notes.vtu`` or editor
    swap file stays.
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
            (outdir / f"{series}.pvd").unlink(missing_ok=True)
        (outdir / COLLECTION).unlink(missing_ok=True)
        (outdir / CHECKPOINT).unlink(missing_ok=True)


def scene_hash(run: Run) -> str:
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


def _entry_bounds(run: Run, batches: list[dict[str, int]]) -> dict[str, int]:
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


def read_checkpoint(path: Path, run: Run, batches: list[dict[str, int]] | None = None) -> dict:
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
                "files": {series: f"frame_{i:04d}_{series}.vtu" for series in SERIES},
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


def run_scene(
    scene: Scene,
    outdir: str | os.PathLike,
    *,
    progress: bool | None = False,
    on_frame: Callable[[dict], None] | None = None,
    resume: bool = False,
    writer: str = "auto",
) -> list[dict]:
    """Run every run of a scene and write its output.

    Parameters
    ----------
    scene : Scene
    outdir : path-like
        Output folder; a sweep writes one subfolder per run.
    progress : bool or None
        A progress bar (tqdm) on stderr: True always, None when stderr is a terminal, False
        (the default, for calls from Python) never. Without a bar, the progress is logged
        at ``logging.INFO`` (``ddbsc.scenes.runner``).
    on_frame : callable, optional
        Called with each frame record after the frame and its collections are written.
    resume : bool
        Continue an interrupted run in ``outdir`` from its ``checkpoint.npz`` (the frames
        written so far are kept). Runs of a sweep that had not started yet start from the
        beginning, completed ones are kept as they are.
    writer : {"auto", "background", "inline"}
        Where the files are written (:func:`ddbsc.output.writer.open_output`): ``"auto"``
        in a writer process where one can be started, otherwise in this one.

    Returns
    -------
    list of dict
        The summary of each run.

    Raises
    ------
    SimulationError, KeyboardInterrupt
        After writing the summary (status ``failed`` / ``interrupted``); completed frames
        and the collections listing them stay.
    CheckpointError
        With ``resume``: no checkpoint (a sweep: no ``sweep.json``), a damaged one, or one
        of another scene.
    """
    outdir = Path(outdir)
    if resume and not outdir.is_dir():
        raise CheckpointError(f"{outdir}: no such folder to resume")
    outdir.mkdir(parents=True, exist_ok=True)
    if not scene.is_sweep:
        return [
            run_one(
                scene,
                scene.runs[0],
                outdir,
                progress=progress,
                on_frame=on_frame,
                resume=resume,
                writer=writer,
            )
        ]
    with FolderLock(outdir):
        if resume and not (outdir / "sweep.json").is_file():
            raise CheckpointError(f"{outdir}: no sweep.json, not the output folder of this sweep")
        dirs = [safe_component(r.label) for r in scene.runs]
        write_json(
            outdir / "sweep.json",
            {
                "scene": scene.name,
                "description": scene.description,
                "keys": list(scene.sweep),
                "runs": [
                    {"label": r.label, "values": r.values, "dir": d}
                    for r, d in zip(scene.runs, dirs, strict=True)
                ],
            },
        )
        return [
            run_one(
                scene,
                run,
                outdir / d,
                progress=progress,
                on_frame=on_frame,
                resume=resume and (outdir / d / CHECKPOINT).is_file(),
                writer=writer,
            )
            for run, d in zip(scene.runs, dirs, strict=True)
        ]


def _spare_a_core(writer_process: bool) -> int | None:
    """With a writer process, one numba thread fewer for the stepping (returns the number to
    restore, or None): its kernels' threads wait for each other, and with the writer on one
    of their cores every step is slowed (measured: 15 times on two cores), while a core of
    its own costs the stepping little. The numbers stay the same: each strand's sums are a
    single thread's at any thread count."""
    if not writer_process:
        return None
    try:
        import numba

        n = numba.get_num_threads()
        if n <= 1:
            return None
        numba.set_num_threads(n - 1)
        return n
    except Exception:  # pragma: no cover - no numba threading layer
        return None


def _restore_threads(n: int | None) -> None:
    if n is not None:
        import numba

        numba.set_num_threads(n)


def _colors(run: Run) -> list[str | None]:
    """The ``color`` of each curve of the scene document (None where not given)."""
    return [c.get("color") for c in run.document.get("curves", [])]


def run_one(
    scene: Scene,
    run: Run,
    outdir: Path,
    *,
    progress: bool | None = False,
    on_frame: Callable[[dict], None] | None = None,
    resume: bool = False,
    writer: str = "auto",
) -> dict:
    """Run one simulation of a scene into ``outdir``; see :func:`run_scene`.

    The folder is held (:class:`~ddbsc.output.folder.FolderLock`) from before its checkpoint
    is read or anything in it is cleaned until the summary is written.

    Raises
    ------
    FolderInUseError
        If another process holds ``outdir``.
    """
    start = time.perf_counter()
    outdir.mkdir(parents=True, exist_ok=True)
    with FolderLock(outdir):
        return _run_one(scene, run, outdir, start, progress, on_frame, resume, writer)


def _run_one(scene, run, outdir, start, progress, on_frame, resume, writer) -> dict:
    from ..dynamics.simulation import HINT
    from ..errors import CurveError, SimulationError
    from ..output.energies import FILE as ENERGIES_FILE
    from ..output.energies import CurveEnergies, truncate_energies
    from ..output.meshes import REGION_GRID, FrameGeometry, sampling
    from ..output.writer import ROWS_EVERY, WriterConfig, open_output, pack_rows

    batches = run.batches()
    sims = [sim for sim, _ in batches]
    order = [i for _, members in batches for i in members]
    inverse = np.argsort(order)  # body order -> strand position

    def per_curve(arrays):
        """(S 3N,) arrays of the batches -> one (N, 3) array per body, in body order."""
        strands = [
            q.reshape(-1, 3)
            for a, sim in zip(arrays, sims, strict=True)
            for q in a.reshape(sim.n_strands, -1)
        ]
        return [strands[j] for j in inverse]

    # The reference of displacement and stretch: the initial state (before a restore).
    initial = per_curve([sim.state.p for sim in sims])
    checkpoint = None
    if resume:
        checkpoint = read_checkpoint(outdir / CHECKPOINT, run, layouts(sims))
        try:
            for sim, saved in zip(sims, checkpoint["batches"], strict=True):
                sim.restore(saved)
        except (SimulationError, CheckpointError) as err:
            raise CheckpointError(
                f"{outdir / CHECKPOINT}: damaged checkpoint, cannot resume ({err}); run the "
                "scene again without --resume"
            ) from None
        try:  # the rows written after the checkpoint go, as its later frames do
            truncate_energies(outdir / ENERGIES_FILE, checkpoint["step"])
        except (OSError, ValueError) as err:
            raise CheckpointError(
                f"{outdir / ENERGIES_FILE}: cannot resume ({err}); run the scene again "
                "without --resume"
            ) from None
    _clean(outdir, keep=len(checkpoint["frames"]) if checkpoint else 0)
    if checkpoint is not None:
        write_collections(outdir, checkpoint["frames"])  # drop frames written after it
    grid = run.export_grid or REGION_GRID
    geometry = FrameGeometry(
        [b.curve for b in run.bodies], [b.material for b in run.bodies], grid, **sampling(grid)
    )
    geometry.set_reference(initial)
    names = [b.name for b in run.bodies]
    config = WriterConfig(
        str(outdir),
        geometry,
        CurveEnergies(sims, order),
        names,
        frames=checkpoint["frames"] if checkpoint else [],
        append=checkpoint is not None,
    )
    digest = scene_hash(run)
    sent = [(f["step"], f["time"]) for f in checkpoint["frames"]] if checkpoint else []
    summary = {
        "format": SUMMARY_FORMAT,
        "scene": scene.name,
        "description": scene.description,
        "source": str(scene.source),
        "run": run.label,
        "sweep_values": run.values,
        "status": "running",
        "message": "",
        "parameters": {
            "dt": run.dt,
            "steps": run.steps,
            "every": run.every,
            "scheme": run.scheme,
            "inertia": run.inertia,
            "mass": run.mass,
            "grid": grid_record(
                run.grid, [(sim, [run.bodies[i].name for i in m]) for sim, m in batches]
            ),
            "scene": run.document,
        },
        "curves": names,
        "colors": _colors(run),
        "files": {
            "energies": ENERGIES_FILE,
            "collection": COLLECTION,
            "series": {s: f"{s}.pvd" for s in SERIES},
        },
        "energy_note": "sums over all curves; total = kinetic + potential; every step in "
        "energies.csv",
        "final": {},
        "frames": {},
        "timings": {},
        "versions": versions(),
    }
    timing = {"steps": 0.0, "writing": 0.0, "summary": -math.inf, "frames": []}
    timing["checkpoint"] = -math.inf
    latest = [None]  # (step, simulations' checkpoints, frames) of the last saved frame
    rows = []
    output = open_output(config, on_frame, mode=writer)
    threads = _spare_a_core(output.mode == "background")

    def write_latest():
        if latest[0] is not None:
            step, saved, n = latest[0]
            output.checkpoint(outdir / CHECKPOINT, checkpoint_arrays(digest, saved, step, sent[:n]))
            latest[0] = None
            timing["checkpoint"] = time.perf_counter()

    def record(states, frame):
        s0 = states[0]
        totals = tuple(float(sum(getattr(s, key) for s in states)) for key in ENERGIES)
        rows.append(
            (
                int(s0.step),
                float(s0.time),
                frame,
                totals,
                tuple(s.p for s in states),
                tuple(s.velocity for s in states),
            )
        )
        summary["final"] = (
            {"step": int(s0.step), "time": float(s0.time)}
            | dict(zip(ENERGIES, totals, strict=True))
            | {"total": totals[0] + totals[1]}
        )

    def save(states):
        t0 = time.perf_counter()
        s0 = states[0]
        output.frame(
            pack_rows(rows),
            s0.step,
            s0.time,
            per_curve([s.p for s in states]),
            per_curve([s.velocity for s in states]),
        )
        rows.clear()
        sent.append((int(s0.step), float(s0.time)))
        latest[0] = (s0.step, [sim.checkpoint() for sim in sims], len(sent))
        if time.perf_counter() - timing["checkpoint"] > CHECKPOINT_EVERY_S:
            write_latest()
            if time.perf_counter() - timing["summary"] > SUMMARY_EVERY_S:
                finish("running")  # with a checkpoint, at most once a SUMMARY_EVERY_S
        output.poll()
        took = time.perf_counter() - t0
        timing["writing"] += took
        timing["frames"].append(took)

    def finish(status, message=""):
        wall = time.perf_counter() - start
        summary["status"], summary["message"] = status, message
        done = summary["final"].get("step", 0)
        n = done - (checkpoint["step"] if checkpoint else 0)  # steps taken by this process
        summary["frames"] = {
            "count": len(sent),
            "every": run.every,
            "last_step": sent[-1][0] if sent else None,
            "last_time": sent[-1][1] if sent else None,
        }
        summary["timings"] = {
            "wall_s": wall,
            "steps_s": timing["steps"],
            "writing_s": timing["writing"],
            "frame_writing_median_s": float(np.median(timing["frames"]))
            if timing["frames"]
            else None,
            "writer": output.mode,
            "steps_done": done,
            "steps_per_s": n / timing["steps"] if timing["steps"] > 0 else None,
        }
        if status != "running":
            write_latest()
            if rows:
                output.rows(pack_rows(rows))
                rows.clear()
        output.summary(summary)
        timing["summary"] = time.perf_counter()

    def close():
        busy = output.close()
        summary["timings"]["writer_busy_s"] = busy
        summary["timings"]["writer_wait_s"] = output.waited
        frames = output.frames  # as written (what summary.json says too)
        summary["frames"] |= {
            "count": len(frames),
            "last_step": frames[-1]["step"] if frames else None,
            "last_time": frames[-1]["time"] if frames else None,
        }
        if summary["status"] == "interrupted":
            summary["message"] = _with_frames(summary["message"], len(frames))

    label = " ".join(filter(None, [scene.name, run.label])) + ": "
    states = [sim.state for sim in sims]
    first = states[0].step + 1
    grid = summary["parameters"]["grid"]
    log.info(
        "%s%d steps of dt = %g (%s, grid %s), from step %d, into %s",
        label,
        run.steps,
        run.dt,
        run.scheme,
        grid["rule"],
        first - 1,
        outdir,
    )
    bar = Progress(run.steps, label, enabled=progress)
    k = first - 1
    try:
        try:
            if checkpoint is None:
                record(states, 0)
                save(states)
            for k in range(first, run.steps + 1):
                t0 = time.perf_counter()
                states = [sim.step() for sim in sims]
                timing["steps"] += time.perf_counter() - t0
                saving = k % run.every == 0 or k == run.steps
                record(states, len(sent) if saving else None)
                if saving:
                    save(states)
                elif len(rows) >= ROWS_EVERY:
                    t0 = time.perf_counter()
                    output.rows(pack_rows(rows))
                    rows.clear()
                    output.poll()
                    timing["writing"] += time.perf_counter() - t0
                bar.update(k, states[0].time)
        except KeyboardInterrupt as err:
            bar.close()
            with deferred_signals():  # a second Ctrl-C must not cut the summary short
                how = "terminated (SIGTERM)" if isinstance(err, Terminated) else "interrupted"
                finish("interrupted", f"{how} after {len(sent)} frames")
                close()
            raise
        except SimulationError as err:
            bar.close()
            with deferred_signals():
                finish("failed", str(err))
                close()
            raise
        except CurveError as err:
            # A curve the step accepted and DiskBSpline did not (they check the same since
            # the step's StateCheck; kept for curves from elsewhere): the region was lost.
            message = (
                f"simulation failed at step {k} (t = {k * run.dt:.6g}): region lost: {err}; {HINT}"
            )
            bar.close()
            with deferred_signals():
                finish("failed", message)
                close()
            raise SimulationError(message, step=k, time=k * run.dt) from None
        except (RuntimeError, ArithmeticError, np.linalg.LinAlgError, MemoryError) as err:
            # e.g. a singular matrix: the engine could not take the step
            bar.close()
            message = f"simulation failed at step {k} ({type(err).__name__}: {err})"
            with deferred_signals():
                finish("failed", message)
                close()
            raise SimulationError(message, step=k, time=k * run.dt) from err
        bar.close()
        with deferred_signals():
            finish("completed")
            close()
    except BaseException:
        output.abort()  # a failure of the output itself (or a second Ctrl-C): stop it
        raise
    finally:
        _restore_threads(threads)
    log.info(
        "%scompleted %d steps in %.2f s, %d frames",
        label,
        summary["final"].get("step", 0),
        summary["timings"]["wall_s"],
        summary["frames"]["count"],
    )
    return summary


def _with_frames(message: str, n: int) -> str:
    """An interruption's message with the number of frames as written."""
    return re.sub(r"after \d+ frames", f"after {n} frames", message)


@contextmanager
def deferred_signals():
    """Hold SIGINT and SIGTERM back while the block writes the run's last files.

    A signal that comes meanwhile is dropped (the run is ending anyway); outside the main
    thread, where handlers cannot be set, the block runs as it is.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = {}
    for sig in (signal.SIGINT, signal.SIGTERM):
        try:
            previous[sig] = signal.signal(sig, lambda signum, frame: caught.append(signum))
        except (ValueError, OSError):  # pragma: no cover - not settable here
            pass
    try:
        yield
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
