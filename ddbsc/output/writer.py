"""Writing a run's files, in the stepping process or beside it in a writer process.

:class:`RunWriter` does the work: the frames (one VTU file per series, see
:mod:`ddbsc.output.meshes`), the ParaView collections, ``energies.csv``, the checkpoint and
``summary.json``, in the order they are asked for. What it is given are plain arrays (the
disks and velocities of the curves, energies, checkpoint arrays), so that it can run in a
process of its own: :func:`open_output` starts one where it safely can (Linux, a process
running no other Python thread and allowed children: not a Dask worker nor a notebook
kernel; see :func:`background_available`) and the stepping loop then only hands snapshots
over, while the writer builds and writes the files on another core. Elsewhere, or with
``mode="inline"``, the same writer runs in the stepping process.

Order is kept in both modes: a checkpoint is written after the frames and energy rows sent
before it, so that it never lists a frame or a row that is not on disk. Every file is
written atomically (:func:`ddbsc.output.export.atomic_write`).

Collections: ``{series}.pvd`` for each series of :data:`~ddbsc.output.meshes.SERIES`, and
``run.pvd``, which lists the four as parts 0-3 of each time step, so that one file opens
everything in ParaView. They are rewritten after the first frame, then after a frame at most
every :data:`COLLECTIONS_EVERY_S` (or twenty of the last rewrite's durations, in long runs) or
when a quarter more frames than they list are written (:data:`COLLECTIONS_MIN_NEW`), and
always at the end: a collection lists only complete frames, possibly not yet the last few.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .checkpoint import write_checkpoint
from .energies import FILE as ENERGIES_FILE
from .energies import CurveEnergies, columns, format_row
from .export import FrameWriter, write_json
from .fields import warm_kernels
from .layout import SUMMARY
from .meshes import FrameGeometry
from .summary import with_frames

#: Frames handed to a writer process and not yet written, at most: then the stepping waits.
MAX_PENDING = 8
#: Steps whose energy rows are gathered before they are sent (when no frame comes sooner).
ROWS_EVERY = 64
#: Seconds between rewrites of the collections while a run goes on, at least, and at least
#: twenty times the last rewrite's own duration: they grow with the frames, and replacing a
#: file costs (ext4 writes the new file out before the rename).
COLLECTIONS_EVERY_S = 0.1
#: ... or when the frames not yet listed reach a quarter of those listed (at least this
#: many): a short or slowed-down run still shows its progress; a long one rewrites them a
#: number of times that grows with the logarithm of its frames only.
COLLECTIONS_MIN_NEW = 8


@dataclass
class WriterConfig:
    """What a :class:`RunWriter` needs, all picklable.

    Attributes
    ----------
    outdir : str
    geometry : FrameGeometry
        The meshes' sampling, material densities and reference frame.
    energies : CurveEnergies or None
        Per-curve energies of each row (None: those columns hold zeros).
    names : list of str
        Curve names (the per-curve columns of ``energies.csv``).
    frames : list of dict
        Frames already on disk (a resumed run), kept in the collections.
    append : bool
        Continue an existing ``energies.csv`` (a resumed run) instead of starting one.
    """

    outdir: str
    geometry: FrameGeometry
    energies: CurveEnergies | None
    names: list[str]
    frames: list[dict] = field(default_factory=list)
    append: bool = False


class RunWriter:
    """Writes the files of one run (see the module docstring)."""

    def __init__(self, config: WriterConfig):
        self.outdir = Path(config.outdir)
        self.geometry = config.geometry
        self.energies = config.energies
        self._frames = FrameWriter(self.outdir, config.geometry.grid, config.geometry)
        self._frames.frames.extend(config.frames)
        self.frames = self._frames.frames
        self.busy = 0.0
        self._last = {}  # step -> (totals, per-curve) of the latest rows
        self._collections = (-np.inf, 0.0, 0)  # when, how long, frames of the last rewrite
        path = self.outdir / ENERGIES_FILE
        self._csv = open(path, "a" if config.append else "w", encoding="utf-8")  # noqa: SIM115
        if not config.append:
            self._csv.write(",".join(columns(config.names)) + "\n")

    # -- messages -------------------------------------------------------------------------
    def rows(self, rows) -> None:
        """Append the rows of :func:`pack_rows` to ``energies.csv`` (buffered until the next
        frame or checkpoint)."""
        start = time.perf_counter()
        if rows is None:
            return
        steps, times, frames, totals, ps, pdots = rows
        n = self.geometry.n_curves
        if self.energies is not None:
            every = self.energies.many(ps, pdots)
        else:
            every = np.zeros((len(steps), n, 4))
        for step, t, frame, row, per in zip(steps, times, frames, totals, every, strict=True):
            kinetic, potential, dissipated, work = row
            values = (
                kinetic,
                potential,
                dissipated,
                work,
                kinetic + potential,
                per[:, 1].sum(),
                per[:, 2].sum(),
            )
            self._csv.write(format_row(step, t, frame, values, per))
            self._last = {step: (values, per)}
        self.busy += time.perf_counter() - start

    def frame(self, step: int, t: float, disks, pdot) -> dict:
        """Write frame ``len(frames)`` of the curves with these disks and velocities (one
        array per curve, output order); returns its record."""
        start = time.perf_counter()
        record = self._frames.write_disks(step, t, disks, pdot, self._field_data(step))
        self._csv.flush()
        when, took, listed = self._collections
        due = time.perf_counter() - when >= max(COLLECTIONS_EVERY_S, 20 * took)
        if due or len(self.frames) - listed >= max(COLLECTIONS_MIN_NEW, listed // 4):
            self.collections()
        self.busy += time.perf_counter() - start
        return record

    def _field_data(self, step: int) -> dict[str, np.ndarray]:
        values, per = self._last.get(step, (None, None))
        out = {}
        if values is not None:
            names = ("kinetic", "potential", "dissipated", "work", "total", "tension", "rigidity")
            out |= {f"{k}_energy": np.array([float(x)]) for k, x in zip(names, values, strict=True)}
            for j, k in enumerate(("kinetic", "tension", "rigidity", "potential")):
                out[f"curve_{k}_energy"] = np.ascontiguousarray(per[:, j])
        return out

    def collections(self) -> None:
        """Rewrite every collection from the frames written so far."""
        start = time.perf_counter()
        self._frames.write_collections()
        now = time.perf_counter()
        self._collections = (now, now - start, len(self.frames))

    def checkpoint(self, path: str, arrays: dict) -> None:
        """Write a checkpoint (``np.savez`` of ``arrays``) after the rows and frames so far."""
        start = time.perf_counter()
        self._csv.flush()
        write_checkpoint(path, arrays)
        self.busy += time.perf_counter() - start

    def summary(self, data: dict) -> None:
        """Write ``summary.json``, with the frames as written here (the stepping process
        may have counted one that an interruption kept from being handed over, or not one
        that was) and ``writer_busy_s`` in its timings."""
        self._csv.flush()
        data = dict(data)
        last = self.frames[-1] if self.frames else None
        data["frames"] = dict(
            data.get("frames", {}),
            count=len(self.frames),
            last_step=last and last["step"],
            last_time=last and last["time"],
        )
        if data.get("status") == "interrupted":  # "interrupted after 3 frames", "terminated ..."
            data["message"] = with_frames(data.get("message", ""), len(self.frames))
        data["timings"] = dict(data.get("timings", {}), writer_busy_s=self.busy)
        write_json(self.outdir / SUMMARY, data)

    def close(self) -> float:
        """Write the collections, close ``energies.csv``; returns the writer's busy seconds."""
        if not self._csv.closed:
            self._csv.flush()
            self.collections()
            self._csv.close()
        return self.busy

    def handle(self, message: tuple):
        """Run one message ``(name, *args)`` of :class:`BackgroundOutput`."""
        name, *args = message
        return getattr(self, name)(*args)


def pack_rows(rows) -> tuple | None:
    """Energy rows ``(step, time, frame, (kinetic, potential, dissipated, work), ps, pdots)``
    (``ps``, ``pdots``: one array (S 3N,) per simulation) as a few arrays, which cross to a
    writer process faster than many small ones; None for no rows."""
    if not rows:
        return None
    steps, times, frames, totals, ps, pdots = zip(*rows, strict=True)
    return (
        list(steps),
        list(times),
        list(frames),
        np.array(totals, dtype=float),
        [np.stack(b) for b in zip(*ps, strict=True)],
        [np.stack(b) for b in zip(*pdots, strict=True)],
    )


# -- where the writer runs --------------------------------------------------------------------
class InlineOutput:
    """A :class:`RunWriter` called directly by the stepping loop."""

    mode = "inline"
    waited = 0.0

    def __init__(self, config: WriterConfig, on_frame: Callable[[dict], None] | None = None):
        self.writer = RunWriter(config)
        self.on_frame = on_frame
        self.frames = self.writer.frames
        self._done: list[dict] = []

    def rows(self, rows) -> None:
        self.writer.rows(rows)

    def frame(self, rows, step, t, disks, pdot) -> None:
        self.writer.rows(rows)
        self._done.append(self.writer.frame(step, t, disks, pdot))

    def checkpoint(self, path, arrays) -> None:
        self.writer.checkpoint(path, arrays)

    def summary(self, data) -> None:
        self.writer.summary(data)

    def poll(self) -> None:
        """Call ``on_frame`` with the frames written since the last call."""
        while self._done:
            record = self._done.pop(0)
            if self.on_frame is not None:
                self.on_frame(record)

    def close(self) -> float:
        busy = self.writer.close()
        self.poll()
        return busy

    def abort(self) -> None:
        self.writer.close()


def _die_with_parent(parent: int) -> None:
    """Linux: have the kernel kill this process when its parent dies (a SIGKILLed run must
    not leave a writer behind that goes on writing into the folder)."""
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGKILL)  # PR_SET_PDEATHSIG
    except Exception:  # pragma: no cover - only where prctl is missing
        pass
    if os.getppid() != parent:  # the parent died before prctl
        os._exit(1)


def _serve(conn, other, config: WriterConfig, parent: int) -> None:  # runs in the child
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})  # blocked over the fork
    other.close()
    _die_with_parent(parent)
    writer = None
    try:
        writer = RunWriter(config)
        while True:
            try:
                message = conn.recv()
            except EOFError:  # the parent is gone
                break
            if message[0] == "close":
                conn.send(("closed", writer.close()))
                break
            if message[0] == "frame":
                _, rows, *args = message
                writer.rows(rows)
                conn.send(("frame", writer.frame(*args)))
            else:
                writer.handle(message)
    except BaseException as err:
        errno = getattr(err, "errno", None)
        text = getattr(err, "strerror", None) if errno is not None else None
        if getattr(err, "filename", None) and text:
            text = f"{text}: {err.filename}"
        detail = (type(err).__name__, errno, text or str(err))
        try:
            conn.send(("error", detail))
        except OSError:
            pass
    finally:
        if writer is not None and not writer._csv.closed:
            # closing flushes the last rows: on a full disk that fails again, and the
            # error is already on its way to the parent
            with contextlib.suppress(OSError):
                writer._csv.close()
        conn.close()


@contextlib.contextmanager
def _whole():
    """Hold a Ctrl-C back until the block is done: a message half sent or half read
    would leave the pipe unreadable. (KeyboardInterrupt is raised in the main thread
    only; elsewhere there is nothing to hold back.)"""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    caught = []
    previous = signal.signal(signal.SIGINT, lambda *args: caught.append(args))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if caught:
        if callable(previous):
            previous(*caught[0])
        elif previous == signal.SIG_DFL:
            os.kill(os.getpid(), signal.SIGINT)


class OutputError(OSError):
    """The writer process failed or stopped (raised in the stepping process)."""


class BackgroundOutput:
    """A :class:`RunWriter` in a process of its own, fed through a pipe.

    At most :data:`MAX_PENDING` frames are in flight; ``on_frame`` is called in the stepping
    process with each frame's record once its files are written. An error of the writer
    (a full disk, a folder that became read-only) is raised in the stepping process as an
    :class:`OSError` at the next call.
    """

    mode = "background"

    def __init__(self, config: WriterConfig, on_frame: Callable[[dict], None] | None = None):
        warm_kernels()  # compiled here: the child then takes no lock of the compiler
        ctx = multiprocessing.get_context("fork")
        self._conn, child = ctx.Pipe()
        self.on_frame = on_frame
        self.frames = list(config.frames)
        self.pending = 0
        self.busy = 0.0
        self.waited = 0.0  # seconds the stepping waited for the writer to catch up
        self._closed = False
        self._deferred: list | None = None
        self._process = ctx.Process(
            target=_serve,
            args=(child, self._conn, config, os.getpid()),
            name="ddbsc-writer",
            daemon=True,
        )
        # SIGINT blocked over the fork: until the child ignores it, a Ctrl-C would raise
        # the parent's KeyboardInterrupt in the child (in the at-fork handlers of logging)
        signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
        try:
            self._process.start()
        finally:
            signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
        child.close()

    def _send(self, message) -> None:
        try:
            with _whole():
                self._conn.send(message)
        except OSError:  # BrokenPipeError: the writer stopped; its last reply says why
            while self._receive(False):
                pass
            raise self._stopped() from None

    def _stopped(self) -> OutputError:
        self._process.join(timeout=5)
        return OutputError(f"the output writer stopped (exit code {self._process.exitcode})")

    def _receive(self, block: bool) -> bool:
        """Handle one reply; False if there was none (``block=False``) or the pipe closed."""
        try:
            if not block and not self._conn.poll():
                return False
            while not self._conn.poll(0.1):  # a Ctrl-C while waiting is raised at once
                if not self._process.is_alive() and not self._conn.poll():
                    raise EOFError
            with _whole():
                kind, payload = self._conn.recv()
        except (EOFError, OSError):
            raise self._stopped() from None
        if kind == "error":
            name, errno, message = payload
            self._process.join(timeout=5)
            if errno is not None:
                raise OutputError(errno, message)
            raise OutputError(f"the output writer failed ({name}: {message})")
        if kind == "frame":
            self.pending -= 1
            self.frames.append(payload)
            if self.on_frame is not None:
                if self._deferred is None:
                    self.on_frame(payload)
                else:  # closing: finish writing first, raise what on_frame raised after
                    try:
                        self.on_frame(payload)
                    except BaseException as err:
                        self._deferred.append(err)
        elif kind == "closed":
            self.busy, self._closed = payload, True
        return True

    def rows(self, rows) -> None:
        self._send(("rows", rows))

    def frame(self, rows, step, t, disks, pdot) -> None:
        self._send(("frame", rows, step, t, disks, pdot))  # one message: one pickle, one write
        self.pending += 1
        if self.pending >= MAX_PENDING:
            start = time.perf_counter()
            while self.pending >= MAX_PENDING:
                self._receive(True)
            self.waited += time.perf_counter() - start

    def checkpoint(self, path, arrays) -> None:
        self._send(("checkpoint", str(path), arrays))

    def summary(self, data) -> None:
        self._send(("summary", data))

    def poll(self) -> None:
        """Handle the replies that arrived (frames written, errors)."""
        while self._receive(False):
            pass

    def close(self) -> float:
        """Wait until everything sent is written; returns the writer's busy seconds."""
        self._deferred = []
        self._send(("close",))
        while not self._closed:
            self._receive(True)
        self._process.join(timeout=10)
        self._conn.close()
        if self._deferred:
            raise self._deferred[0]
        return self.busy

    def abort(self) -> None:
        """Stop the writer without waiting (after an error of its own)."""
        if self._process.is_alive():
            self._process.kill()
        self._process.join(timeout=5)
        self._conn.close()


def background_available() -> bool:
    """True where a writer process can be started safely: fork exists (Linux), this process
    may have children (not a daemonic one, such as a Dask worker) and it runs no other
    Python thread (a thread-based Dask worker, a notebook kernel: a fork copies the locks
    such threads hold)."""
    if sys.platform != "linux" or "fork" not in multiprocessing.get_all_start_methods():
        return False
    if threading.current_thread() is not threading.main_thread() or threading.active_count() > 1:
        return False
    return not multiprocessing.current_process().daemon


def open_output(
    config: WriterConfig,
    on_frame: Callable[[dict], None] | None = None,
    mode: str = "auto",
) -> InlineOutput | BackgroundOutput:
    """A writer for a run: in a process of its own (``"background"``; ``"auto"`` where
    :func:`background_available`) or in this one (``"inline"``).

    With ``mode="auto"``, the environment variable ``DDBSC_WRITER`` (``inline`` or
    ``background``) decides instead, if set.
    """
    if mode not in ("auto", "background", "inline"):
        raise ValueError(f"mode must be auto, background or inline, got {mode!r}")
    if mode == "auto" and os.environ.get("DDBSC_WRITER") in ("inline", "background"):
        mode = os.environ["DDBSC_WRITER"]
    if mode == "background":
        return BackgroundOutput(config, on_frame)
    if mode == "auto" and background_available():
        try:
            return BackgroundOutput(config, on_frame)
        except OSError:  # no process to be had (a limit on processes or memory)
            pass
    return InlineOutput(config, on_frame)
