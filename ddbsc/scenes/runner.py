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
import json
import math
import os
import platform
import sys
import time
import zipfile
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..errors import CheckpointError
from ..output.export import COLLECTION, SERIES, json_default, write_collections, write_json
from .loader import Run, Scene

ENERGIES = ("kinetic", "potential", "dissipated", "work")

#: Seconds between rewrites of ``summary.json`` with a checkpoint while a run goes on (it is
#: always written when the run completes, fails or is interrupted).
SUMMARY_EVERY_S = 1.0
#: Seconds between checkpoints while a run goes on: the state of every saved frame is kept,
#: and written at most this often (replacing a file is the slowest part of writing a frame)
#: and when the run ends, however it ends. A killed run resumes from at most this far back.
CHECKPOINT_EVERY_S = 0.5

CHECKPOINT = "checkpoint.npz"
#: 2: the energies moved to ``energies.csv`` (1 held them, every step, in the checkpoint).
CHECKPOINT_FORMAT = 2
#: Version of the layout of ``summary.json``.
SUMMARY_FORMAT = 2


class Progress:
    """A small progress bar on stderr: steps, steps/s and simulated time.

    On a terminal the line is redrawn at most ten times a second; otherwise one line is
    printed per quarter of the run.
    """

    def __init__(self, total: int, label: str = "", stream=None, enabled: bool = True):
        self.total, self.label = total, label
        self.stream = stream if stream is not None else sys.stderr
        self.enabled = enabled
        self.tty = enabled and hasattr(self.stream, "isatty") and self.stream.isatty()
        self.start = time.perf_counter()
        self.last = 0.0
        self.quarter = 0

    def update(self, step: int, sim_time: float) -> None:
        if not self.enabled:
            return
        now = time.perf_counter()
        elapsed = max(now - self.start, 1e-9)
        done = step == self.total
        if self.tty and (now - self.last >= 0.1 or done):
            width = 30
            fill = int(width * step / max(self.total, 1))
            self.stream.write(
                f"\r{self.label}[{'#' * fill}{'.' * (width - fill)}] {step}/{self.total} steps "
                f"{step / elapsed:6.1f} steps/s  t = {sim_time:.4g} s"
            )
            if done:
                self.stream.write("\n")
            self.stream.flush()
            self.last = now
        elif not self.tty and (4 * step) // max(self.total, 1) > self.quarter:
            self.quarter = (4 * step) // max(self.total, 1)
            self.stream.write(
                f"{self.label}{step}/{self.total} steps, {step / elapsed:.1f} steps/s, "
                f"t = {sim_time:.4g} s\n"
            )
            self.stream.flush()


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


def _clean(outdir: Path, keep: int = 0) -> None:
    """Remove frames (from index ``keep`` on) and collections of an earlier run in the folder.

    Temporary files left by a killed process go too.
    """
    for series in SERIES:
        for path in outdir.glob(f"frame_*_{series}.vtu"):
            index = path.name.split("_")[1]
            if not (index.isdigit() and int(index) < keep):
                path.unlink()
        if not keep:
            (outdir / f"{series}.pvd").unlink(missing_ok=True)
    if not keep:
        (outdir / COLLECTION).unlink(missing_ok=True)
        (outdir / CHECKPOINT).unlink(missing_ok=True)
    for path in outdir.glob(".*.tmp"):
        path.unlink(missing_ok=True)


def scene_hash(run: Run) -> str:
    """SHA-256 of a run's validated scene document: what a checkpoint must belong to."""
    text = json.dumps(run.document, sort_keys=True, default=json_default)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def checkpoint_arrays(digest: str, batches, step: int, frames) -> dict:
    """The checkpoint of a run at ``step`` (see the module docstring), as arrays for
    ``np.savez``: ``digest`` is :func:`scene_hash` of the run, ``batches`` the
    :meth:`~ddbsc.Simulation.checkpoint` of each simulation, ``frames`` (step, time) pairs."""
    arrays = {
        "format": np.array(CHECKPOINT_FORMAT),
        "scene_hash": np.array(digest),
        "step": np.array(int(step)),
        "batches": np.array(len(batches)),
        # binary arrays, not JSON: cheap to write after every frame, and exact
        "frame_steps": np.array([f[0] for f in frames], dtype=np.int64),
        "frame_times": np.array([f[1] for f in frames], dtype=float),
    }
    for i, batch in enumerate(batches):
        arrays |= {f"batch{i}.{key}": value for key, value in batch.items()}
    return arrays


def read_checkpoint(path: Path, run: Run) -> dict:
    """The checkpoint of ``run`` at ``path``, checked against the run's scene.

    Returns
    -------
    dict
        ``step`` (int), ``frames`` (list of frame records) and ``batches`` (one dict of
        arrays per simulation, for :meth:`Simulation.restore`).

    Raises
    ------
    CheckpointError
        If the file is missing, damaged, or was written for another scene or other options.
    """
    if not path.is_file():
        raise CheckpointError(
            f"{path}: no checkpoint to resume from (is {path.parent} the output folder of "
            "`ddbsc run`? a run writes its checkpoint with its first frame); run the scene "
            "again without --resume"
        )
    try:
        if not zipfile.is_zipfile(path):
            raise ValueError("not a .npz archive")
        with np.load(path, allow_pickle=False) as data:
            contents = {key: data[key] for key in data.files}
        if int(contents["format"]) != CHECKPOINT_FORMAT:
            raise ValueError(f"format {int(contents['format'])}, expected {CHECKPOINT_FORMAT}")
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
        present = {k.split(".", 1)[0] for k in contents if k.startswith("batch") and "." in k}
        if present != {f"batch{i}" for i in range(n)}:  # also bounds the loop below
            raise ValueError(f"batches = {n}, but the file holds {len(present)} batch entries")
        out["batches"] = [
            {k.split(".", 1)[1]: v for k, v in contents.items() if k.startswith(f"batch{i}.")}
            for i in range(n)
        ]
    except Exception as err:  # zip, npy, JSON or key errors: all mean a damaged file
        raise CheckpointError(
            f"{path}: damaged checkpoint, cannot resume ({type(err).__name__}: {err}); "
            "run the scene again without --resume"
        ) from None
    problem = _inconsistency(out, path.parent)
    if problem:
        raise CheckpointError(
            f"{path}: damaged checkpoint, cannot resume ({problem}); run the scene again "
            "without --resume"
        )
    if digest != scene_hash(run):
        raise CheckpointError(
            f"{path}: the checkpoint belongs to another scene or other options than "
            f"{run.source or 'this scene'}{f' ({run.label})' if run.label else ''}; resume "
            "with the same scene file and the same --steps, --dt and --every as the "
            "interrupted run"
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
    progress: bool = True,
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
    progress : bool
        Show a progress bar on stderr.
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
    if resume and not (outdir / "sweep.json").is_file():
        raise CheckpointError(f"{outdir}: no sweep.json, not the output folder of this sweep")
    write_json(
        outdir / "sweep.json",
        {
            "scene": scene.name,
            "description": scene.description,
            "keys": list(scene.sweep),
            "runs": [{"label": r.label, "values": r.values, "dir": r.label} for r in scene.runs],
        },
    )
    return [
        run_one(
            scene,
            run,
            outdir / run.label,
            progress=progress,
            on_frame=on_frame,
            resume=resume and (outdir / run.label / CHECKPOINT).is_file(),
            writer=writer,
        )
        for run in scene.runs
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
    progress: bool = True,
    on_frame: Callable[[dict], None] | None = None,
    resume: bool = False,
    writer: str = "auto",
) -> dict:
    """Run one simulation of a scene into ``outdir``; see :func:`run_scene`."""
    from ..dynamics.simulation import HINT
    from ..errors import CurveError, SimulationError
    from ..output.energies import FILE as ENERGIES_FILE
    from ..output.energies import CurveEnergies, truncate_energies
    from ..output.meshes import REGION_GRID, FrameGeometry
    from ..output.writer import ROWS_EVERY, WriterConfig, open_output

    start = time.perf_counter()
    outdir.mkdir(parents=True, exist_ok=True)
    checkpoint = read_checkpoint(outdir / CHECKPOINT, run) if resume else None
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
    if checkpoint is not None:
        if len(checkpoint["batches"]) != len(sims):
            raise CheckpointError(
                f"{outdir / CHECKPOINT}: {len(checkpoint['batches'])} simulations saved, the "
                f"scene has {len(sims)}"
            )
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
    geometry = FrameGeometry(
        [b.curve for b in run.bodies],
        [b.material for b in run.bodies],
        run.export_grid or REGION_GRID,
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
            "grid": run.grid,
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

    def write_latest():
        if latest[0] is not None:
            step, batches, n = latest[0]
            arrays = checkpoint_arrays(digest, batches, step, sent[:n])
            output.checkpoint(outdir / CHECKPOINT, arrays)
            latest[0] = None
            timing["checkpoint"] = time.perf_counter()

    rows = []
    output = open_output(config, on_frame, mode=writer)
    threads = _spare_a_core(output.mode == "background")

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
            list(rows),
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
                output.rows(list(rows))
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
            summary["message"] = f"interrupted after {len(frames)} frames"

    label = " ".join(filter(None, [scene.name, run.label])) + ": "
    bar = Progress(run.steps, label, enabled=progress)
    states = [sim.state for sim in sims]
    first = states[0].step + 1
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
                    output.rows(list(rows))
                    rows.clear()
                    output.poll()
                    timing["writing"] += time.perf_counter() - t0
                bar.update(k, states[0].time)
        except KeyboardInterrupt:
            finish("interrupted", f"interrupted after {len(sent)} frames")
            close()
            raise
        except SimulationError as err:
            if bar.tty:
                sys.stderr.write("\n")
            finish("failed", str(err))
            close()
            raise
        except CurveError as err:
            message = (
                f"simulation failed at step {k} (t = {k * run.dt:.6g}): region lost: {err}; {HINT}"
            )
            finish("failed", message)
            close()
            raise SimulationError(message, step=k, time=k * run.dt) from None
        except (RuntimeError, ArithmeticError, np.linalg.LinAlgError) as err:
            # e.g. a singular matrix: the engine could not take the step
            message = f"simulation failed at step {k} ({type(err).__name__}: {err})"
            finish("failed", message)
            close()
            raise SimulationError(message, step=k, time=k * run.dt) from err
        finish("completed")
        close()
    except BaseException:
        output.abort()  # a failure of the output itself (or a second Ctrl-C): stop it
        raise
    finally:
        _restore_threads(threads)
    return summary
