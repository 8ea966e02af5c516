"""Run a loaded scene: step every body in lockstep, write frames, energies and a summary.

Output of one run (``outdir``)::

    frame_0000_region.vtu ... frame_0000_disks.vtu   one file per series and saved frame
    region.pvd outline.pvd skeleton.pvd disks.pvd    ParaView collections (completed frames)
    summary.json                                     energies, parameters, timings, versions

A sweep writes one such folder per value, named by the value (``alpha=40``), and a
``sweep.json`` listing them.
"""

from __future__ import annotations

import math
import os
import platform
import sys
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from ..export import SERIES, FrameWriter, write_json
from .loader import Run, Scene

ENERGIES = ("kinetic", "potential", "dissipated", "work")

#: Seconds between rewrites of ``summary.json`` while a run goes on (it is always written
#: when the run completes, fails or is interrupted).
SUMMARY_EVERY_S = 2.0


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


def _clean(outdir: Path) -> None:
    """Remove frames and collections of an earlier run in the same folder."""
    for series in SERIES:
        for path in outdir.glob(f"frame_*_{series}.vtu"):
            path.unlink()
        (outdir / f"{series}.pvd").unlink(missing_ok=True)


def run_scene(
    scene: Scene,
    outdir: str | os.PathLike,
    *,
    progress: bool = True,
    on_frame: Callable[[dict], None] | None = None,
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

    Returns
    -------
    list of dict
        The summary of each run.

    Raises
    ------
    SimulationError, KeyboardInterrupt
        After writing the summary (status ``failed`` / ``interrupted``); completed frames
        and the collections listing them stay.
    """
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    if not scene.is_sweep:
        return [run_one(scene, scene.runs[0], outdir, progress=progress, on_frame=on_frame)]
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
        run_one(scene, run, outdir / run.label, progress=progress, on_frame=on_frame)
        for run in scene.runs
    ]


def run_one(
    scene: Scene,
    run: Run,
    outdir: Path,
    *,
    progress: bool = True,
    on_frame: Callable[[dict], None] | None = None,
) -> dict:
    """Run one simulation of a scene into ``outdir``; see :func:`run_scene`."""
    from ..errors import SimulationError

    start = time.perf_counter()
    outdir.mkdir(parents=True, exist_ok=True)
    _clean(outdir)
    batches = run.batches()
    order = [i for _, members in batches for i in members]
    inverse = np.argsort(order)  # strand position -> body order
    writer = FrameWriter(outdir, run.export_grid or (81, 21))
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
            "grid": run.grid,
            "scene": run.document,
        },
        "curves": [b.name for b in run.bodies],
        "energy_note": "sums over all curves; total = kinetic + potential",
        "energies": {"step": [], "time": [], "total": []} | {k: [] for k in ENERGIES},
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
    bar = Progress(run.steps, label, enabled=progress)
    sims = [sim for sim, _ in batches]
    states = [sim.state for sim in sims]
    record(states)
    k = 0
    try:
        save(states)
        for k in range(1, run.steps + 1):
            t0 = time.perf_counter()
            states = [sim.step() for sim in sims]
            timing["steps"] += time.perf_counter() - t0
            record(states)
            if k % run.every == 0 or k == run.steps:
                save(states)
            bar.update(k, states[0].time)
    except KeyboardInterrupt:
        writer.write_collections()
        finish("interrupted", f"interrupted after {len(writer.frames)} frames")
        raise
    except SimulationError as err:
        if bar.tty:
            sys.stderr.write("\n")
        finish("failed", str(err))
        raise
    except (RuntimeError, ArithmeticError, np.linalg.LinAlgError) as err:
        # e.g. a singular matrix: the engine could not take the step
        message = f"simulation failed at step {k} ({type(err).__name__}: {err})"
        finish("failed", message)
        raise SimulationError(message, step=k, time=k * run.dt) from err
    finish("completed")
    return summary
