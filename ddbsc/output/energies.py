"""``energies.csv``: one row per step, appended as a run goes, and the per-curve energies.

Columns, in order:

- ``step``, ``time``, ``frame`` (the frame index of a saved step, empty otherwise);
- the sums over all curves, from the engine: ``kinetic`` (``1/2 p'^T M p'``), ``potential``
  (``1/2 p^T K p``), ``dissipated`` and ``work`` since the start, ``total`` (kinetic +
  potential);
- the potential split into its terms, ``tension`` and ``rigidity`` (sums over the curves);
- per curve ``kinetic[NAME]``, ``tension[NAME]``, ``rigidity[NAME]``, ``potential[NAME]``.

The split and the per-curve values are the energy densities of :mod:`ddbsc.output.fields`
integrated with the weights of each simulation's assembly grid. On the default (Gauss)
grid that is the engine's own quadrature, so they add up to ``kinetic`` and ``potential``
to round-off; on the paper's finite-difference grid the engine differentiates by stencils
and the two differ by the discretisation error.

Numbers are written with ``repr`` (the shortest text that reads back to the same double).
"""

from __future__ import annotations

import csv
import io
import os
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from .fields import Sampler, coefficient_array, coefficients, integrate
from .layout import ENERGIES

FILE = ENERGIES
#: The sums over all curves, in column order after ``step, time, frame``.
TOTALS = ("kinetic", "potential", "dissipated", "work", "total", "tension", "rigidity")
#: The per-curve quantities, in column order for each curve.
PER_CURVE = ("kinetic", "tension", "rigidity", "potential")


def columns(names: Sequence[str]) -> list[str]:
    """The header of ``energies.csv`` for curves of these names (repeated names numbered)."""
    seen: dict[str, int] = {}
    unique = []
    for name in names:
        seen[name] = seen.get(name, 0) + 1
        unique.append(name if seen[name] == 1 else f"{name}#{seen[name]}")
    return ["step", "time", "frame", *TOTALS] + [f"{q}[{n}]" for n in unique for q in PER_CURVE]


class CurveEnergies:
    """Kinetic, tension and rigidity energy of every curve, by quadrature on the assembly grid.

    Built from the simulations of a run (in the parent process), it holds only arrays, so
    that it can be sent to a writer process.

    Parameters
    ----------
    sims : sequence of Simulation
        The run's simulations (batches of strands).
    order : sequence of int
        ``order[j]`` is the output position of strand ``j`` of the batches taken in turn.
    """

    def __init__(self, sims, order: Sequence[int]):
        self.batches = []
        for sim in sims:
            plan = sim.plan
            grid = plan.grid
            sampler = Sampler(plan.degree, plan.knots, grid.u, grid.spans)
            uu, vv = np.meshgrid(grid.u, grid.v, indexing="ij")
            coef = coefficient_array(coefficients(plan.material, uu, vv), 1, *uu.shape)
            self.batches.append(
                (sampler, np.asarray(grid.v), np.asarray(grid.weights), coef, plan.strands)
            )
        self.order = np.asarray(order)
        self.n_curves = len(self.order)

    def __call__(self, ps: Sequence[np.ndarray], pdots: Sequence[np.ndarray]) -> np.ndarray:
        """Energies of the curves of one instant.

        Parameters
        ----------
        ps, pdots : sequence of ndarray (S 3N,)
            Coordinates and velocities of each simulation.

        Returns
        -------
        ndarray, shape (n_curves, 4)
            ``kinetic, tension, rigidity, potential`` of each curve, in output order.
        """
        return self.many([np.asarray(p)[None] for p in ps], [np.asarray(q)[None] for q in pdots])[0]

    def many(self, ps, pdots) -> np.ndarray:
        """:meth:`__call__` for R instants at once (one pass of the kernels over all).

        Parameters
        ----------
        ps, pdots : sequence of ndarray (R, S 3N)
            Per simulation, the coordinates and velocities of the R instants.

        Returns
        -------
        ndarray, shape (R, n_curves, 4)
        """
        n_rows = len(ps[0])
        out = np.empty((n_rows, self.n_curves, len(PER_CURVE)))
        columns = []
        for (sampler, v, weights, coef, s), p, q in zip(self.batches, ps, pdots, strict=True):
            x = np.asarray(p, dtype=float).reshape(n_rows, s, -1, 3)
            xdot = np.asarray(q, dtype=float).reshape(n_rows, s, -1, 3)
            shape = x.shape
            _, _, dens = sampler.fields(
                x.reshape(-1, *shape[2:]), xdot.reshape(-1, *shape[2:]), v, coef
            )
            e = integrate({k: dens[k] for k in ("kinetic", "tension", "rigidity")}, weights)
            columns.append(
                np.stack([e["kinetic"], e["tension"], e["rigidity"]], -1).reshape(n_rows, s, 3)
            )
        out[:, self.order, :3] = np.concatenate(columns, axis=1)
        out[..., 3] = out[..., 1] + out[..., 2]
        return out


def format_row(step: int, time: float, frame: int | None, totals, per_curve) -> str:
    """One line of ``energies.csv`` (with its newline)."""
    values = [str(int(step)), repr(float(time)), "" if frame is None else str(int(frame))]
    values += map(repr, map(float, totals))
    values += map(repr, map(float, np.ravel(per_curve)))
    return ",".join(values) + "\n"


def read_energies(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The columns of an ``energies.csv`` as arrays (``frame`` is -1 on unsaved steps).

    Raises
    ------
    ValueError
        If the file is not an energies table (no header, ragged rows, non-numbers).
    """
    text = Path(path).read_text(encoding="utf-8")
    reader = csv.reader(io.StringIO(text))
    try:
        header = next(reader)
    except StopIteration:
        raise ValueError("empty file") from None
    if header[:3] != ["step", "time", "frame"]:
        raise ValueError("not an energies table (the header starts with step, time, frame)")
    rows = [r for r in reader if r]
    if any(len(r) != len(header) for r in rows):
        raise ValueError(f"rows of a different length than the header's {len(header)} columns")
    table = np.array(rows, dtype=object).reshape(len(rows), len(header))
    out = {}
    for k, name in enumerate(header):
        col = table[:, k]
        if name == "frame":
            out[name] = np.array([int(x) if x else -1 for x in col], dtype=np.int64)
        elif name == "step":
            out[name] = col.astype(np.int64)
        else:
            out[name] = col.astype(float)
    return out


def read_totals(path: str | os.PathLike) -> dict[str, np.ndarray]:
    """The columns ``step``, ``time``, ``frame`` and :data:`TOTALS` of an ``energies.csv``
    only (cheap for a run of many curves: the per-curve columns are not parsed); a
    half-written last line (a run still going) is left out.

    Raises
    ------
    ValueError
        If the file is not an energies table.
    """
    head = ["step", "time", "frame", *TOTALS]
    steps, times, frames, totals = [], [], [], []
    with open(path, encoding="utf-8") as fh:
        header = fh.readline().rstrip("\n").split(",", len(head))[: len(head)]
        if header != head:
            raise ValueError(f"not an energies table (the header starts with {', '.join(head)})")
        for line in fh:
            if not line.endswith("\n"):
                break
            values = line.split(",", len(head))[: len(head)]
            if len(values) < len(head):
                raise ValueError(f"a row of {len(values)} columns, fewer than {len(head)}")
            steps.append(int(values[0]))
            times.append(float(values[1]))
            frames.append(int(values[2]) if values[2] else -1)
            totals.append([float(x) for x in values[3:]])
    out = {
        "step": np.array(steps, dtype=np.int64),
        "time": np.array(times, dtype=float),
        "frame": np.array(frames, dtype=np.int64),
    }
    table = np.array(totals, dtype=float).reshape(len(steps), len(TOTALS))
    out |= {name: table[:, k] for k, name in enumerate(TOTALS)}
    return out


def truncate_energies(path: str | os.PathLike, step: int) -> int:
    """Cut ``energies.csv`` after the row of ``step`` (rows 0..step must all be there).

    A resumed run continues from its checkpoint's step: rows written after the checkpoint
    (by the interrupted run) go, as its later frames do.

    Returns
    -------
    int
        Rows kept (``step + 1``).

    Raises
    ------
    ValueError
        If the file is missing its header or a row of steps ``0..step``.
    """
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"no {path.name}")
    keep = 0
    with open(path, "rb") as fh:
        header = fh.readline()
        if not header.startswith(b"step,time,frame"):
            raise ValueError(f"{path.name} has no energies header")
        end = fh.tell()
        for line in fh:
            if not line.endswith(b"\n"):
                break  # a half-written last line
            if line.split(b",", 1)[0] != str(keep).encode():
                raise ValueError(f"{path.name}: row {keep + 1} is not step {keep}")
            end += len(line)
            keep += 1
            if keep == step + 1:
                break
    if keep != step + 1:
        raise ValueError(f"{path.name} has {keep} rows, the checkpoint is at step {step}")
    os.truncate(path, end)
    return keep
