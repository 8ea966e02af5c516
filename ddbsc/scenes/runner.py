"""Run a loaded scene: step every body in lockstep, write frames, energies and a summary.

Output of one run (``outdir``)::

    frame_0000_region.vtu ... frame_0000_disks.vtu   one file per series and saved frame
    region.pvd outline.pvd skeleton.pvd disks.pvd    ParaView collections (completed frames)
    summary.json                                     energies, parameters, timings, versions
    checkpoint.npz                                   state at the last saved frame (resume)

A sweep writes one such folder per value, named by the value (``alpha=40``), and a
``sweep.json`` listing them.

``checkpoint.npz`` is rewritten (atomically) after every saved frame. It holds
:meth:`~ddbsc.Simulation.checkpoint` of every simulation (batch), the step, the frame list,
the energies so far and a hash of the run's validated scene document, so that
``run_scene(..., resume=True)`` (``ddbsc run SCENE --resume DIR``) continues an interrupted
run and ends with the same files and the same final state as an uninterrupted one.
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
from ..output.export import SERIES, FrameWriter, atomic_write, json_default, write_json
from ..output.folder import HOLDER, FolderLock, is_temporary, safe_component
from .gridspec import grid_record
from .loader import Run, Scene

ENERGIES = ("kinetic", "potential", "dissipated", "work")

log = logging.getLogger(__name__)

#: Seconds between rewrites of ``summary.json`` while a run goes on (it is always written
#: when the run completes, fails or is interrupted).
SUMMARY_EVERY_S = 2.0

CHECKPOINT = "checkpoint.npz"
CHECKPOINT_FORMAT = 2

#: ``summary.json`` and ``checkpoint.npz`` grow with the run; each is rewritten only when
#: this many times its last write's duration has passed since, so that writing them costs
#: at most about 1/RATIO of the run however long it gets (short runs write the checkpoint
#: with every frame).
REWRITE_RATIO = 20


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
    "|".join([FRAME_FILE.pattern, *(rf"{s}\.pvd" for s in SERIES), *map(re.escape, RUN_FILES)])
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


def checkpoint_arrays(run: Run, saved: list[dict], step: int, frames, energies) -> dict:
    """The entries of a checkpoint at ``step`` (``saved``: ``Simulation.checkpoint()`` each),
    with their digest (see the module docstring)."""
    arrays = {
        "format": np.array(CHECKPOINT_FORMAT),
        "scene_hash": np.array(scene_hash(run)),
        "step": np.array(int(step)),
        "batches": np.array(len(saved)),
        # binary arrays, not JSON: cheap to write, and exact
        "frame_steps": np.array([f["step"] for f in frames], dtype=np.int64),
        "frame_times": np.array([f["time"] for f in frames], dtype=float),
    }
    arrays |= {
        f"energies.{key}": np.array(values, dtype=np.int64 if key == "step" else float)
        for key, values in energies.items()
    }
    for i, checkpoint in enumerate(saved):
        arrays |= {f"batch{i}.{key}": value for key, value in checkpoint.items()}
    arrays["digest"] = np.array(_digest(arrays))
    return arrays


def write_checkpoint(path: Path, run: Run, sims, step: int, frames, energies) -> Path:
    """Atomically write the checkpoint of a run at ``step`` (see the module docstring)."""
    return _write_arrays(
        path, checkpoint_arrays(run, [sim.checkpoint() for sim in sims], step, frames, energies)
    )


def _write_arrays(path: Path, arrays: dict) -> Path:
    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)

    return atomic_write(path, write)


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
    bounds |= {f"energies.{key}": run.steps + 1 for key in ("step", "time", "total", *ENERGIES)}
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
        ``step`` (int), ``frames`` (list of frame records), ``energies`` (dict of lists) and
        ``batches`` (one dict of arrays per simulation, for :meth:`Simulation.restore`).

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
        energies = {}
        for key in ("step", "time", "total", *ENERGIES):
            values = contents[f"energies.{key}"]
            if values.ndim != 1:
                raise ValueError(f"energies.{key} has shape {values.shape}, expected (steps,)")
            energies[key] = values.tolist()
        if len({len(v) for v in energies.values()}) != 1:
            raise ValueError("energy lists of different lengths")
        out = {"step": int(contents["step"]), "frames": frames, "energies": energies}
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
    step, frames, energies = checkpoint["step"], checkpoint["frames"], checkpoint["energies"]
    if step < 0:
        return f"negative step {step}"
    if len(energies["step"]) != step + 1:
        return f"{len(energies['step'])} energy records for {step + 1} states"
    times = [f["time"] for f in frames] + energies["time"]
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
                scene, scene.runs[0], outdir, progress=progress, on_frame=on_frame, resume=resume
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
            )
            for run, d in zip(scene.runs, dirs, strict=True)
        ]


def run_one(
    scene: Scene,
    run: Run,
    outdir: Path,
    *,
    progress: bool | None = False,
    on_frame: Callable[[dict], None] | None = None,
    resume: bool = False,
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
        return _run_one(scene, run, outdir, start, progress, on_frame, resume)


def _run_one(scene, run, outdir, start, progress, on_frame, resume) -> dict:
    from ..dynamics.simulation import HINT
    from ..errors import CurveError, SimulationError

    batches = run.batches()
    sims = [sim for sim, _ in batches]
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
    _clean(outdir, keep=len(checkpoint["frames"]) if checkpoint else 0)
    order = [i for _, members in batches for i in members]
    inverse = np.argsort(order)  # strand position -> body order
    writer = FrameWriter(outdir, run.export_grid or (81, 21))
    if checkpoint is not None:
        writer.frames.extend(checkpoint["frames"])
        writer.write_collections()  # drop frames written after the checkpoint
    materials = [b.material for b in run.bodies]
    summary = {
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
        "curves": [b.name for b in run.bodies],
        "energy_note": "sums over all curves; total = kinetic + potential",
        "energies": checkpoint["energies"]
        if checkpoint
        else {"step": [], "time": [], "total": []} | {k: [] for k in ENERGIES},
        "frames": writer.frames,
        "timings": {},
        "versions": versions(),
    }
    timing = {"steps": 0.0, "writing": 0.0}
    # when each growing file was last written and how long that took (see REWRITE_RATIO)
    rewrites = {"summary": [-math.inf, 0.0], "checkpoint": [-math.inf, 0.0]}
    # the checkpoint of the last saved frame, written now or later (see REWRITE_RATIO)
    pending: dict = {}

    def due(name):
        at, cost = rewrites[name]
        return time.perf_counter() - at >= REWRITE_RATIO * cost

    def write_pending():
        if not pending:
            return
        t0 = time.perf_counter()
        arrays = checkpoint_arrays(
            run,
            pending["saved"],
            pending["step"],
            writer.frames[: pending["frames"]],
            {k: v[: pending["records"]] for k, v in summary["energies"].items()},
        )
        _write_arrays(outdir / CHECKPOINT, arrays)
        pending.clear()
        rewrites["checkpoint"] = [time.perf_counter(), time.perf_counter() - t0]

    def record(states):
        e = summary["energies"]
        e["step"].append(int(states[0].step))
        e["time"].append(float(states[0].time))
        for key in ENERGIES:
            e[key].append(float(sum(getattr(s, key) for s in states)))
        e["total"].append(e["kinetic"][-1] + e["potential"][-1])

    def save(states):
        t0 = time.perf_counter()
        curves = [c for s in states for c in s.curves]
        velocities = [v for s in states for v in s.velocity.reshape(len(s.curves), -1)]
        frame = writer.write(
            states[0].time,
            [curves[j] for j in inverse],
            [velocities[j] for j in inverse],
            materials,
            step=states[0].step,
        )
        pending.update(
            saved=[sim.checkpoint() for sim in sims],
            step=states[0].step,
            frames=len(writer.frames),
            records=len(summary["energies"]["step"]),
        )
        if due("checkpoint"):
            write_pending()
        if due("summary") and time.perf_counter() - rewrites["summary"][0] > SUMMARY_EVERY_S:
            finish("running")
        timing["writing"] += time.perf_counter() - t0
        if on_frame is not None:
            on_frame(frame)

    def finish(status, message=""):
        t0 = time.perf_counter()
        if status != "running":
            write_pending()
        wall = time.perf_counter() - start
        summary["status"], summary["message"] = status, message
        n = len(summary["energies"]["step"]) - 1
        summary["timings"] = {
            "wall_s": wall,
            "steps_s": timing["steps"],
            "writing_s": timing["writing"],
            "steps_done": n,
            "steps_per_s": n / timing["steps"] if timing["steps"] > 0 else None,
        }
        write_json(outdir / "summary.json", summary)
        rewrites["summary"] = [time.perf_counter(), time.perf_counter() - t0]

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
    if checkpoint is None:
        record(states)
    try:
        if checkpoint is None:
            save(states)
        for k in range(first, run.steps + 1):
            t0 = time.perf_counter()
            states = [sim.step() for sim in sims]
            timing["steps"] += time.perf_counter() - t0
            record(states)
            if k % run.every == 0 or k == run.steps:
                save(states)
            bar.update(k, states[0].time)
    except KeyboardInterrupt as err:
        bar.close()
        with deferred_signals():  # a second Ctrl-C must not cut the summary short
            writer.write_collections()
            how = "terminated (SIGTERM)" if isinstance(err, Terminated) else "interrupted"
            finish("interrupted", f"{how} after {len(writer.frames)} frames")
        raise
    except SimulationError as err:
        bar.close()
        with deferred_signals():
            finish("failed", str(err))
        raise
    except CurveError as err:
        # The frame's curve check is stricter than the step's (it covers whole knot spans,
        # not only the grid nodes): the region was lost between nodes.
        message = (
            f"simulation failed at step {k} (t = {k * run.dt:.6g}): region lost: {err}; {HINT}"
        )
        bar.close()
        with deferred_signals():
            finish("failed", message)
        raise SimulationError(message, step=k, time=k * run.dt) from None
    except (RuntimeError, ArithmeticError, np.linalg.LinAlgError, MemoryError) as err:
        # e.g. a singular matrix: the engine could not take the step
        bar.close()
        message = f"simulation failed at step {k} ({type(err).__name__}: {err})"
        with deferred_signals():
            finish("failed", message)
        raise SimulationError(message, step=k, time=k * run.dt) from err
    bar.close()
    with deferred_signals():
        finish("completed")
    log.info(
        "%scompleted %d steps in %.2f s, %d frames",
        label,
        len(summary["energies"]["step"]) - 1,
        summary["timings"]["wall_s"],
        len(writer.frames),
    )
    return summary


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
