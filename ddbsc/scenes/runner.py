"""Run a loaded scene: step every body in lockstep, write frames, energies and a summary.

Output of one run (``outdir``): frames of each series, their ParaView collections,
``energies.csv``, ``summary.json`` and ``checkpoint.npz`` (:mod:`ddbsc.output.layout` names
them and lists the folder, :mod:`ddbsc.output.meshes` describes the meshes
and their fields, :mod:`ddbsc.output.energies` the columns of ``energies.csv``,
:mod:`ddbsc.output.checkpoint` the checkpoint, :mod:`ddbsc.output.summary` the summary.)
:class:`RunSession` steps the run and hands its output over; the files are written by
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

import logging
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from ..errors import CheckpointError, Terminated
from ..output.checkpoint import checkpoint_arrays, layouts, read_checkpoint, scene_hash
from ..output.export import write_collections, write_json
from ..output.folder import FolderLock, safe_component
from ..output.layout import CHECKPOINT, ENERGIES, SWEEP, clean
from ..output.summary import frames_entry, summary_document, with_frames
from .gridspec import grid_record
from .loader import Run, Scene

#: The energies of a state that a row of ``energies.csv`` sums over the curves.
STATE_ENERGIES = ("kinetic", "potential", "dissipated", "work")

log = logging.getLogger(__name__)

#: Seconds between rewrites of ``summary.json`` with a checkpoint while a run goes on (it is
#: always written when the run completes, fails or is interrupted).
SUMMARY_EVERY_S = 1.0
#: Seconds between checkpoints while a run goes on: the state of every saved frame is kept,
#: and written at most this often (replacing a file is the slowest part of writing a frame)
#: and when the run ends, however it ends. A killed run resumes from at most this far back.
CHECKPOINT_EVERY_S = 0.5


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
        if resume and not (outdir / SWEEP).is_file():
            raise CheckpointError(f"{outdir}: no {SWEEP}, not the output folder of this sweep")
        dirs = [safe_component(r.label) for r in scene.runs]
        write_json(
            outdir / SWEEP,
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
        session = RunSession(scene, run, outdir, start, on_frame=on_frame, resume=resume,
                             writer=writer)  # fmt: skip
        return session.run(progress)


class RunSession:
    """One run of a scene into its folder: the simulations, their output and the summary.

    Built, it has read the checkpoint (``resume``), cleaned the folder and started the
    output (:func:`ddbsc.output.writer.open_output`); :meth:`run` steps the simulations to
    the end and hands the energy rows, frames, checkpoints and summaries to the output.

    Parameters
    ----------
    scene : Scene
    run : Run
        The run of ``scene`` to step.
    outdir : Path
        Its folder (held by the caller).
    start : float
        ``time.perf_counter()`` when the run was asked for (the summary's ``wall_s``).
    on_frame : callable, optional
        Called with each frame record once written.
    resume : bool
        Continue from the folder's checkpoint.
    writer : {"auto", "background", "inline"}

    Attributes
    ----------
    sims : list of Simulation
        One per batch of the run.
    summary : dict
        The summary document, as last handed to the output.
    sent : list of (int, float)
        (step, time) of each frame handed to the output.
    """

    def __init__(self, scene, run, outdir: Path, start: float, *, on_frame=None,
                 resume: bool = False, writer: str = "auto"):  # fmt: skip
        from ..output.energies import CurveEnergies
        from ..output.meshes import REGION_GRID, FrameGeometry, sampling
        from ..output.writer import WriterConfig, open_output

        self.scene, self.run_, self.outdir, self.start = scene, run, outdir, start
        self.batches = run.batches()
        self.sims = [sim for sim, _ in self.batches]
        self.order = [i for _, members in self.batches for i in members]
        self.inverse = np.argsort(self.order)  # body order -> strand position
        # The reference of displacement and stretch: the initial state (before a restore).
        initial = self.per_curve([sim.state.p for sim in self.sims])
        self.checkpoint = self._resume() if resume else None
        clean(outdir, keep=len(self.checkpoint["frames"]) if self.checkpoint else 0)
        if self.checkpoint is not None:
            write_collections(outdir, self.checkpoint["frames"])  # drop frames written after it
        grid = run.export_grid or REGION_GRID
        geometry = FrameGeometry(
            [b.curve for b in run.bodies], [b.material for b in run.bodies], grid, **sampling(grid)
        )
        geometry.set_reference(initial)
        config = WriterConfig(
            str(outdir),
            geometry,
            CurveEnergies(self.sims, self.order),
            [b.name for b in run.bodies],
            frames=self.checkpoint["frames"] if self.checkpoint else [],
            append=self.checkpoint is not None,
        )
        self.digest = scene_hash(run)
        frames = self.checkpoint["frames"] if self.checkpoint else []
        self.sent = [(f["step"], f["time"]) for f in frames]
        grids = [(sim, [run.bodies[i].name for i in m]) for sim, m in self.batches]
        self.summary = summary_document(scene, run, grid=grid_record(run.grid, grids))
        self.steps_s = self.writing_s = 0.0
        self.frame_s: list[float] = []  # seconds of handing over each frame
        self.summary_at = self.checkpoint_at = -np.inf
        self.latest = None  # (step, simulations' checkpoints, frames) of the last saved frame
        self.rows: list[tuple] = []
        self.output = open_output(config, on_frame, mode=writer)
        self.threads = _spare_a_core(self.output.mode == "background")

    def per_curve(self, arrays) -> list[np.ndarray]:
        """(S 3N,) arrays of the batches -> one (N, 3) array per body, in body order."""
        strands = [
            q.reshape(-1, 3)
            for a, sim in zip(arrays, self.sims, strict=True)
            for q in a.reshape(sim.n_strands, -1)
        ]
        return [strands[j] for j in self.inverse]

    def _resume(self) -> dict:
        """Read the folder's checkpoint, restore the simulations from it and cut
        ``energies.csv`` after its step; returns it (:func:`read_checkpoint`)."""
        from ..errors import SimulationError
        from ..output.energies import truncate_energies

        path = self.outdir / CHECKPOINT
        checkpoint = read_checkpoint(path, self.run_, layouts(self.sims))
        try:
            for sim, saved in zip(self.sims, checkpoint["batches"], strict=True):
                sim.restore(saved)
        except (SimulationError, CheckpointError) as err:
            raise CheckpointError(
                f"{path}: damaged checkpoint, cannot resume ({err}); run the "
                "scene again without --resume"
            ) from None
        try:  # the rows written after the checkpoint go, as its later frames do
            truncate_energies(self.outdir / ENERGIES, checkpoint["step"])
        except (OSError, ValueError) as err:
            raise CheckpointError(
                f"{self.outdir / ENERGIES}: cannot resume ({err}); run the scene again "
                "without --resume"
            ) from None
        return checkpoint

    # -- what a step hands over ----------------------------------------------------------
    def record(self, states, frame: int | None) -> None:
        """Keep the energy row of ``states`` (frame index ``frame``, None if not saved)."""
        s0 = states[0]
        totals = tuple(float(sum(getattr(s, key) for s in states)) for key in STATE_ENERGIES)
        self.rows.append(
            (
                int(s0.step),
                float(s0.time),
                frame,
                totals,
                tuple(s.p for s in states),
                tuple(s.velocity for s in states),
            )
        )
        self.summary["final"] = (
            {"step": int(s0.step), "time": float(s0.time)}
            | dict(zip(STATE_ENERGIES, totals, strict=True))
            | {"total": totals[0] + totals[1]}
        )

    def save(self, states) -> None:
        """Hand a frame of ``states`` over, with the rows before it; a checkpoint and a
        summary when they are due."""
        from ..output.writer import pack_rows

        t0 = time.perf_counter()
        s0 = states[0]
        self.output.frame(
            pack_rows(self.rows),
            s0.step,
            s0.time,
            self.per_curve([s.p for s in states]),
            self.per_curve([s.velocity for s in states]),
        )
        self.rows.clear()
        self.sent.append((int(s0.step), float(s0.time)))
        self.latest = (s0.step, [sim.checkpoint() for sim in self.sims], len(self.sent))
        if time.perf_counter() - self.checkpoint_at > CHECKPOINT_EVERY_S:
            self.write_latest()
            if time.perf_counter() - self.summary_at > SUMMARY_EVERY_S:
                self.finish("running")  # with a checkpoint, at most once a SUMMARY_EVERY_S
        self.output.poll()
        took = time.perf_counter() - t0
        self.writing_s += took
        self.frame_s.append(took)

    def send_rows(self) -> None:
        """Hand the rows kept so far over (between frames)."""
        from ..output.writer import pack_rows

        t0 = time.perf_counter()
        self.output.rows(pack_rows(self.rows))
        self.rows.clear()
        self.output.poll()
        self.writing_s += time.perf_counter() - t0

    def write_latest(self) -> None:
        """Hand the checkpoint of the last saved frame over (if not yet)."""
        if self.latest is not None:
            step, saved, n = self.latest
            arrays = checkpoint_arrays(self.digest, saved, step, self.sent[:n])
            self.output.checkpoint(self.outdir / CHECKPOINT, arrays)
            self.latest = None
            self.checkpoint_at = time.perf_counter()

    # -- the summary ---------------------------------------------------------------------
    def finish(self, status: str, message: str = "") -> None:
        """Hand the summary over with ``status``; a run that ends also hands over its last
        checkpoint and rows first."""
        from ..output.writer import pack_rows

        summary = self.summary
        wall = time.perf_counter() - self.start
        summary["status"], summary["message"] = status, message
        done = summary["final"].get("step", 0)
        n = done - (self.checkpoint["step"] if self.checkpoint else 0)  # taken by this process
        summary["frames"] = frames_entry(
            self.run_.every, len(self.sent), self.sent[-1] if self.sent else None
        )
        summary["timings"] = {
            "wall_s": wall,
            "steps_s": self.steps_s,
            "writing_s": self.writing_s,
            "frame_writing_median_s": float(np.median(self.frame_s)) if self.frame_s else None,
            "writer": self.output.mode,
            "steps_done": done,
            "steps_per_s": n / self.steps_s if self.steps_s > 0 else None,
        }
        if status != "running":
            self.write_latest()
            if self.rows:
                self.output.rows(pack_rows(self.rows))
                self.rows.clear()
        self.output.summary(summary)
        self.summary_at = time.perf_counter()

    def close(self) -> None:
        """Close the output; the summary then counts the frames as written."""
        summary = self.summary
        summary["timings"]["writer_busy_s"] = self.output.close()
        summary["timings"]["writer_wait_s"] = self.output.waited
        frames = self.output.frames  # as written (what summary.json says too)
        last = frames[-1] if frames else None
        summary["frames"] |= {
            "count": len(frames),
            "last_step": last["step"] if last else None,
            "last_time": last["time"] if last else None,
        }
        if summary["status"] == "interrupted":
            summary["message"] = with_frames(summary["message"], len(frames))

    def end(self, bar: Progress, status: str, message: str = "") -> None:
        """End the run with ``status``: the bar, the last files, the output closed (the
        signals held back meanwhile)."""
        bar.close()
        with deferred_signals():  # a second Ctrl-C must not cut the summary short
            self.finish(status, message)
            self.close()

    # -- the loop ------------------------------------------------------------------------
    def run(self, progress: bool | None = False) -> dict:
        """Step the run to its end; return the summary.

        Raises
        ------
        SimulationError, KeyboardInterrupt
            After the summary is written (``failed`` / ``interrupted``).
        """
        from ..dynamics.simulation import HINT
        from ..errors import CurveError, SimulationError
        from ..output.writer import ROWS_EVERY

        run, sims = self.run_, self.sims
        label = " ".join(filter(None, [self.scene.name, run.label])) + ": "
        states = [sim.state for sim in sims]
        first = states[0].step + 1
        log.info(
            "%s%d steps of dt = %g (%s, grid %s), from step %d, into %s",
            label,
            run.steps,
            run.dt,
            run.scheme,
            self.summary["parameters"]["grid"]["rule"],
            first - 1,
            self.outdir,
        )
        bar = Progress(run.steps, label, enabled=progress)
        k = first - 1
        try:
            try:
                if self.checkpoint is None:
                    self.record(states, 0)
                    self.save(states)
                for k in range(first, run.steps + 1):
                    t0 = time.perf_counter()
                    states = [sim.step() for sim in sims]
                    self.steps_s += time.perf_counter() - t0
                    saving = k % run.every == 0 or k == run.steps
                    self.record(states, len(self.sent) if saving else None)
                    if saving:
                        self.save(states)
                    elif len(self.rows) >= ROWS_EVERY:
                        self.send_rows()
                    bar.update(k, states[0].time)
            except KeyboardInterrupt as err:
                how = "terminated (SIGTERM)" if isinstance(err, Terminated) else "interrupted"
                self.end(bar, "interrupted", f"{how} after {len(self.sent)} frames")
                raise
            except SimulationError as err:
                self.end(bar, "failed", str(err))
                raise
            except CurveError as err:
                # A curve the step accepted and DiskBSpline did not (they check the same
                # since the step's StateCheck; kept for curves from elsewhere): the region
                # was lost.
                message = (
                    f"simulation failed at step {k} (t = {k * run.dt:.6g}): region lost: "
                    f"{err}; {HINT}"
                )
                self.end(bar, "failed", message)
                raise SimulationError(message, step=k, time=k * run.dt) from None
            except (RuntimeError, ArithmeticError, np.linalg.LinAlgError, MemoryError) as err:
                # e.g. a singular matrix: the engine could not take the step
                message = f"simulation failed at step {k} ({type(err).__name__}: {err})"
                self.end(bar, "failed", message)
                raise SimulationError(message, step=k, time=k * run.dt) from err
            self.end(bar, "completed")
        except BaseException:
            self.output.abort()  # a failure of the output itself (or a second Ctrl-C): stop it
            raise
        finally:
            _restore_threads(self.threads)
        log.info(
            "%scompleted %d steps in %.2f s, %d frames",
            label,
            self.summary["final"].get("step", 0),
            self.summary["timings"]["wall_s"],
            self.summary["frames"]["count"],
        )
        return self.summary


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
