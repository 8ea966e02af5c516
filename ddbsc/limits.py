"""Limits on the work one command may start, estimated before it starts.

A run is refused (exit code 2) when its estimate passes a limit; each limit can be raised
(or lifted with ``inf``) by an environment variable:

=========================  =============================  =====================================
variable                   default                        what it bounds
=========================  =============================  =====================================
``DDBSC_MAX_FRAMES``       10000                          frames one run saves
``DDBSC_MAX_OUTPUT_GB``    10                             bytes one run (or sweep) writes
``DDBSC_MAX_MEMORY_GB``    80 % of the memory there is    memory one run needs
``DDBSC_MAX_VARIANTS``     10000                          variants of one sweep
``DDBSC_MAX_SCENE_MB``     16                             size of a scene file
=========================  =============================  =====================================

The estimates are deliberately simple: linear in the number of disks, assembly points,
exported points and saved frames, with coefficients measured on this code (see
:func:`run_estimate`). Only the standard library is imported here.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass

from .errors import DDBSCError

GB = 1e9

#: Measured costs (bytes): memory per disk (matrices, jets, sparse LU), per assembly point of
#: a finite-difference grid (J and its derivative stencils), per exported region point, per
#: recorded step (the energy history in memory, JSON and the checkpoint), and a fixed part
#: (the interpreter with numpy, scipy, numba and meshio).
MEMORY_PER_DISK = 30_000
#: The dense path's bytes per entry of a strand's (3N, 3N) matrix (M, D, K at two instants,
#: the step's system and its temporaries) and per disk, measured on 10,000 and 100,000 hair
#: strands of 8 disks (``benchmarks/bench_scale.py``).
MEMORY_PER_DENSE_ENTRY = 56
MEMORY_PER_DENSE_DISK = 2_000
#: Most coordinates a strand may have for its matrices to be kept as dense blocks too
#: (the dense path of :class:`ddbsc.assembly.AssemblyPlan`).
DENSE_MAX = 96
MEMORY_PER_GRID_POINT = 1_500
MEMORY_PER_EXPORT_POINT = 400
MEMORY_PER_STEP = 300
MEMORY_BASE = 500e6

#: Bytes written per frame: per exported region point (raw float64 fields and the cells),
#: per outline and skeleton sample, per disk (a vertex with its fields); and per step, the
#: row of energies.csv: a fixed part and a part per curve (measured on the hair scene).
OUTPUT_PER_REGION_POINT = 170
OUTPUT_PER_LINE_POINT = 85
OUTPUT_PER_DISK = 220
OUTPUT_PER_STEP = 250
OUTPUT_PER_CURVE_STEP = 90

DEFAULT_EXPORT_GRID = (81, 21)
LINE_POINTS = 200 + 200 + 64  # skeleton, outline, end caps


class LimitError(DDBSCError):
    """Work past a limit of :mod:`ddbsc.limits` (or a bad value of its variable)."""


@dataclass(frozen=True)
class Limit:
    """One limit: its environment variable, default, unit (for the messages) and scale."""

    variable: str
    default: float | Callable[[], float]
    unit: str = ""
    scale: float = 1.0

    def value(self) -> float:
        """The limit in force (the variable, else the default), in base units.

        Raises
        ------
        LimitError
            If the variable is set to something other than a number > 0 or ``inf``.
        """
        text = os.environ.get(self.variable, "").strip()
        if not text:
            return self.default() if callable(self.default) else self.default
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not value > 0:
            raise LimitError(f"{self.variable}={text!r}: must be a number > 0, or inf")
        return value * self.scale

    def describe(self, value: float) -> str:
        """``value`` in the limit's unit, e.g. ``'12.3 GB'`` (a count as a whole number)."""
        if not self.unit:
            return f"{value:.0f}"
        return f"{value / self.scale:.3g}{' ' + self.unit if self.unit else ''}"


def _physical_memory() -> float:
    try:
        return float(os.sysconf("SC_PHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):  # pragma: no cover - not POSIX
        return 16 * GB


def _address_space() -> float:
    """The soft address-space limit of this process (``ulimit -v``), or inf."""
    try:
        import resource

        soft, _ = resource.getrlimit(resource.RLIMIT_AS)
    except (ImportError, OSError, ValueError):  # pragma: no cover - not POSIX
        return math.inf
    return math.inf if soft == resource.RLIM_INFINITY else float(soft)


FRAMES = Limit("DDBSC_MAX_FRAMES", 10_000)
OUTPUT = Limit("DDBSC_MAX_OUTPUT_GB", 10 * GB, "GB", GB)
MEMORY = Limit(
    "DDBSC_MAX_MEMORY_GB", lambda: 0.8 * min(_physical_memory(), _address_space()), "GB", GB
)
VARIANTS = Limit("DDBSC_MAX_VARIANTS", 10_000)
SCENE_SIZE = Limit("DDBSC_MAX_SCENE_MB", 16e6, "MB", 1e6)


def check(limit: Limit, value: float, what: str, advice: str) -> None:
    """Raise :class:`LimitError` if ``value`` passes ``limit``.

    The message reads ``WHAT, more than the limit of LIMIT; ADVICE, or raise the limit
    (VARIABLE=...)``, where ``{value}`` in ``what`` is ``value`` in the limit's unit.
    """
    bound = limit.value()
    if value > bound:
        raise LimitError(
            f"{what.replace('{value}', limit.describe(value))}, more than the limit of "
            f"{limit.describe(bound)}; {advice}, or raise the limit ({limit.variable}=...)"
        )


@dataclass(frozen=True)
class Estimate:
    """What a run will cost: frames saved, bytes written, bytes of memory."""

    frames: int
    output: float
    memory: float


def frame_count(steps: int, every: int) -> int:
    """Frames a run of ``steps`` saves with ``every``: step 0, every k-th, and the last."""
    return steps // every + 1 + (1 if steps % every else 0)


def _assembly_points(grid, disks: int, degree: int) -> int:
    """Nodes of a curve's finite-difference grid (a Gauss grid's few points count as 0)."""
    from .scenes.gridspec import parse_grid

    try:
        spec = parse_grid(grid) if grid is not None else None
    except ValueError:
        return 0
    if spec is None or spec.counts is None or spec.kind == "gauss":
        return 0
    first, second = spec.counts
    if spec.kind == "uniform":
        return first * second
    spans = max(1, disks - degree)  # aligned: per span
    return spans * (first + 1) * second


def curve_groups(doc: dict) -> list[tuple[int, int, int]]:
    """``(count, disks, degree)`` of every ``[[curves]]`` entry and ``[[strands]]`` table of a
    validated scene document (a curve is a count of 1), without building any curve."""
    out = [(1, len(c["disks"]), int(c.get("degree", 3))) for c in doc.get("curves", [])]
    out += [
        (int(s["count"]), int(s.get("disks", 8)), int(s.get("degree", 3)))
        for s in doc.get("strands", [])
    ]
    return out


def strand_memory(disks: int, dense: bool = True) -> float:
    """Bytes one strand of ``disks`` control disks holds while a run steps it.

    On the dense path (a Gauss grid, at most ``DENSE_MAX`` coordinates: hair, grass) the
    per-strand matrices, ``MEMORY_PER_DENSE_ENTRY`` bytes per entry of a (3N, 3N) matrix,
    and ``MEMORY_PER_DENSE_DISK`` per disk (coordinates, states, point tables); otherwise
    ``MEMORY_PER_DISK`` (banded sparse matrices and their LU).
    """
    if dense:
        return MEMORY_PER_DENSE_ENTRY * (3 * disks) ** 2 + MEMORY_PER_DENSE_DISK * disks
    return MEMORY_PER_DISK * disks


def run_estimate(doc: dict, steps: int, strands: int | None = None) -> Estimate:
    """The cost of the run of a validated scene document.

    Parameters
    ----------
    doc : dict
        Validated by :func:`ddbsc.scenes.schema.validate` (``simulation`` and ``output``
        present, ``curves`` or ``strands``).
    steps : int
        Steps of the run (``simulation.steps`` or the duration's).
    strands : int, optional
        The memory of one process stepping at most this many curves at a time (a chunk
        of a run on a Dask cluster, see :mod:`ddbsc.distributed`); default all of them.
    """
    groups = curve_groups(doc)
    curves = sum(count for count, _, _ in groups)
    disks = sum(count * n for count, n, _ in groups)
    nu, nv = doc["output"].get("grid") or DEFAULT_EXPORT_GRID
    export_points = curves * (nu * nv + 64)
    grid = doc["simulation"].get("grid")
    grid_points = sum(count * _assembly_points(grid, n, k) for count, n, k in groups)
    frames = frame_count(steps, doc["output"]["every"])
    per_frame = (
        OUTPUT_PER_REGION_POINT * export_points
        + OUTPUT_PER_LINE_POINT * LINE_POINTS * curves
        + OUTPUT_PER_DISK * disks
    )
    output = frames * per_frame + (OUTPUT_PER_STEP + OUTPUT_PER_CURVE_STEP * curves) * (steps + 1)
    gauss = _assembly_points(grid, 8, 3) == 0
    engine = sum(count * strand_memory(n, gauss and 3 * n <= DENSE_MAX) for count, n, _ in groups)
    share = 1.0 if strands is None or curves <= strands else strands / curves
    memory = (
        MEMORY_BASE
        + share
        * (engine + MEMORY_PER_GRID_POINT * grid_points + MEMORY_PER_EXPORT_POINT * export_points)
        + MEMORY_PER_STEP * (steps + 1)
    )
    return Estimate(frames, output, memory)


def check_run(doc: dict, steps: int, strands: int | None = None) -> Estimate:
    """Refuse a run past the frame, output or memory limit; return its estimate.

    ``strands``: the memory is that of a process stepping at most this many curves (a
    chunk of a run on a Dask cluster); default all of them.

    Raises
    ------
    LimitError
        Naming the estimate, the limit and its variable.
    """
    estimate = run_estimate(doc, steps, strands)
    check(
        FRAMES,
        estimate.frames,
        f"the run would save {{value}} frames ({steps} steps, every {doc['output']['every']})",
        "save fewer frames (output.every, --every) or take fewer steps",
    )
    check(
        OUTPUT,
        estimate.output,
        "the run would write about {value}",
        "save fewer frames (output.every, --every), a coarser output.grid, or fewer steps",
    )
    check(
        MEMORY,
        estimate.memory,
        "the run would need about {value} of memory",
        "run it on a Dask cluster in chunks of strands (ddbsc run SCENE --scheduler ADDRESS "
        "--chunk S), use fewer disks or curves, a coarser grid or output.grid, or fewer steps",
    )
    return estimate


__all__ = [
    "FRAMES",
    "MEMORY",
    "OUTPUT",
    "SCENE_SIZE",
    "VARIANTS",
    "Estimate",
    "Limit",
    "LimitError",
    "check",
    "check_run",
    "curve_groups",
    "frame_count",
    "run_estimate",
    "strand_memory",
]
