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
import json
import logging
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
from ..output.export import SERIES, FrameWriter, atomic_write, json_default, write_json
from .gridspec import grid_record
from .loader import Run, Scene

ENERGIES = ("kinetic", "potential", "dissipated", "work")

log = logging.getLogger(__name__)

#: Seconds between rewrites of ``summary.json`` while a run goes on (it is always written
#: when the run completes, fails or is interrupted).
SUMMARY_EVERY_S = 2.0

CHECKPOINT = "checkpoint.npz"
CHECKPOINT_FORMAT = 1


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
        (outdir / CHECKPOINT).unlink(missing_ok=True)
    for path in outdir.glob(".*.tmp"):
        path.unlink(missing_ok=True)


def scene_hash(run: Run) -> str:
    """SHA-256 of a run's validated scene document: what a checkpoint must belong to."""
    text = json.dumps(run.document, sort_keys=True, default=json_default)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def write_checkpoint(path: Path, run: Run, sims, step: int, frames, energies) -> Path:
    """Atomically write the checkpoint of a run at ``step`` (see the module docstring)."""
    arrays = {
        "format": np.array(CHECKPOINT_FORMAT),
        "scene_hash": np.array(scene_hash(run)),
        "step": np.array(int(step)),
        "batches": np.array(len(sims)),
        # binary arrays, not JSON: cheap to write after every frame, and exact
        "frame_steps": np.array([f["step"] for f in frames], dtype=np.int64),
        "frame_times": np.array([f["time"] for f in frames], dtype=float),
    }
    arrays |= {
        f"energies.{key}": np.array(values, dtype=np.int64 if key == "step" else float)
        for key, values in energies.items()
    }
    for i, sim in enumerate(sims):
        arrays |= {f"batch{i}.{key}": value for key, value in sim.checkpoint().items()}

    def write(tmp):
        with open(tmp, "wb") as fh:
            np.savez(fh, **arrays)

    return atomic_write(path, write)


def read_checkpoint(path: Path, run: Run) -> dict:
    """The checkpoint of ``run`` at ``path``, checked against the run's scene.

    Returns
    -------
    dict
        ``step`` (int), ``frames`` (list of frame records), ``energies`` (dict of lists) and
        ``batches`` (one dict of arrays per simulation, for :meth:`Simulation.restore`).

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
        )
        for run in scene.runs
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
    """Run one simulation of a scene into ``outdir``; see :func:`run_scene`."""
    from ..dynamics.simulation import HINT
    from ..errors import CurveError, SimulationError

    start = time.perf_counter()
    outdir.mkdir(parents=True, exist_ok=True)
    checkpoint = read_checkpoint(outdir / CHECKPOINT, run) if resume else None
    batches = run.batches()
    sims = [sim for sim, _ in batches]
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
    timing = {"steps": 0.0, "writing": 0.0, "summary": -math.inf}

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
        write_checkpoint(
            outdir / CHECKPOINT, run, sims, states[0].step, writer.frames, summary["energies"]
        )
        if time.perf_counter() - timing["summary"] > SUMMARY_EVERY_S:
            finish("running")  # throttled: the summary grows with the number of steps
        timing["writing"] += time.perf_counter() - t0
        if on_frame is not None:
            on_frame(frame)

    def finish(status, message=""):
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
        timing["summary"] = time.perf_counter()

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
    except KeyboardInterrupt:
        bar.close()
        writer.write_collections()
        finish("interrupted", f"interrupted after {len(writer.frames)} frames")
        raise
    except SimulationError as err:
        bar.close()
        finish("failed", str(err))
        raise
    except CurveError as err:
        # The frame's curve check is stricter than the step's (it covers whole knot spans,
        # not only the grid nodes): the region was lost between nodes.
        message = (
            f"simulation failed at step {k} (t = {k * run.dt:.6g}): region lost: {err}; {HINT}"
        )
        bar.close()
        finish("failed", message)
        raise SimulationError(message, step=k, time=k * run.dt) from None
    except (RuntimeError, ArithmeticError, np.linalg.LinAlgError) as err:
        # e.g. a singular matrix: the engine could not take the step
        bar.close()
        message = f"simulation failed at step {k} ({type(err).__name__}: {err})"
        finish("failed", message)
        raise SimulationError(message, step=k, time=k * run.dt) from err
    bar.close()
    finish("completed")
    log.info(
        "%scompleted %d steps in %.2f s, %d frames",
        label,
        len(summary["energies"]["step"]) - 1,
        summary["timings"]["wall_s"],
        len(writer.frames),
    )
    return summary
