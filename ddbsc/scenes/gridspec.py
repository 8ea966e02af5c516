"""Assembly grids as they are spelled in scene files, sweeps and on the command line.

One spelling everywhere (``simulation.grid`` of a scene, ``--set simulation.grid=...`` of
``ddbsc sweep`` and ``ddbsc run``, ``ddbsc run --grid``):

=====================  ====================================================================
spelling               grid
=====================  ====================================================================
``"gauss"``            the default: :func:`ddbsc.assembly.default_grid`, Gauss points with
                       exact derivatives of J, its rule chosen per curve
``"gauss:Q,NV"``       :meth:`Grid.gauss(knots, Q, NV) <ddbsc.assembly.Grid.gauss>`: Q
                       Gauss points in every knot span, NV across v
``"NU,NV"``,           the paper's finite differences on its uniform grid,
``[NU, NV]``,          :meth:`Grid.uniform(domain, NU, NV) <ddbsc.assembly.Grid.uniform>`
``"uniform:NU,NV"``
``"aligned"``          :func:`ddbsc.assembly.finite_difference_grid`: the paper's finite
                       differences on a knot-aligned grid at a matching resolution
``"aligned:M,NV"``     :meth:`Grid.knot_aligned(knots, M, NV)
                       <ddbsc.assembly.Grid.knot_aligned>`: M intervals in every knot span
=====================  ====================================================================

Only the standard library is imported here: the schema checks spellings with
:func:`grid_problem`; :func:`ddbsc.scenes.build.build_grid` builds the grid of a spelling.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

#: Largest uniform grid (nodes along u, along v) a scene may ask for; also the most nodes
#: along u of a knot-aligned grid, all spans together (a larger one would exhaust memory).
MAX_NODES = (4001, 201)
#: Most Gauss points per direction (``ddbsc.assembly.MAX_GAUSS``).
MAX_GAUSS = 64

#: The spellings, for messages and the scene reference.
SPELLINGS = '"gauss", "gauss:Q,NV", "NU,NV" (or [NU, NV]), "aligned", "aligned:M,NV"'

_PATTERN = re.compile(r"\s*(?:(gauss|uniform|aligned)\s*(?::\s*(.*))?|(.*))\s*", re.S)


@dataclass(frozen=True)
class GridSpec:
    """A parsed grid spelling.

    Attributes
    ----------
    kind : str
        ``"gauss"``, ``"uniform"`` or ``"aligned"``.
    counts : (int, int) or None
        ``(Q, NV)``, ``(NU, NV)`` or ``(M, NV)``; None for the default of the kind
        (``"gauss"``, ``"aligned"``).
    """

    kind: str
    counts: tuple[int, int] | None = None

    @property
    def text(self) -> str:
        """The canonical spelling: ``"gauss"``, ``"gauss:6,4"``, ``"85,21"``, ``"aligned:8,21"``."""
        if self.counts is None:
            return self.kind
        pair = f"{self.counts[0]},{self.counts[1]}"
        return pair if self.kind == "uniform" else f"{self.kind}:{pair}"


def _pair(text: str) -> tuple[int, int] | None:
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 2 or not all(re.fullmatch(r"[0-9]{1,12}", p) for p in parts):
        return None
    return int(parts[0]), int(parts[1])


def parse_grid(value) -> GridSpec:
    """A :class:`GridSpec` from a spelling (see the module docstring) or a list ``[nu, nv]``.

    Raises
    ------
    ValueError
        With a message saying what is wrong (no key path: the caller adds it).
    """
    if isinstance(value, list):
        if len(value) != 2 or not all(
            isinstance(a, int) and not isinstance(a, bool) for a in value
        ):
            raise ValueError(f"must be two integers [nu, nv], got {value!r}")
        return _checked(GridSpec("uniform", (value[0], value[1])), value)
    if not isinstance(value, str):
        raise ValueError(f"must be [nu, nv] or one of {SPELLINGS}, got {value!r}")
    match = _PATTERN.fullmatch(value)
    kind, rest, bare = match.group(1), match.group(2), match.group(3)
    shown = value if len(value) <= 40 else value[:37] + "..."
    if kind is None:
        pair = _pair(bare)
        if pair is None:
            raise ValueError(f"must be one of {SPELLINGS}, got {shown!r}")
        return _checked(GridSpec("uniform", pair), value)
    if rest is None:
        if kind == "uniform":
            raise ValueError(f"'uniform' needs its nodes: 'uniform:NU,NV', got {shown!r}")
        return GridSpec(kind)
    pair = _pair(rest)
    if pair is None:
        letters = {"gauss": "Q,NV", "uniform": "NU,NV", "aligned": "M,NV"}[kind]
        raise ValueError(f"must be '{kind}:{letters}' with two integers, got {shown!r}")
    return _checked(GridSpec(kind, pair), value)


def _checked(spec: GridSpec, value) -> GridSpec:
    a, b = spec.counts
    if spec.kind == "uniform":
        if min(a, b) < 3:
            raise ValueError(f"needs nu, nv >= 3, got {value!r}")
        if a > MAX_NODES[0] or b > MAX_NODES[1]:
            raise ValueError(f"at most {list(MAX_NODES)} nodes, got {value!r}")
    elif spec.kind == "gauss":
        if not (2 <= a <= MAX_GAUSS and 2 <= b <= MAX_GAUSS):
            raise ValueError(f"needs 2 to {MAX_GAUSS} Gauss points per direction, got {value!r}")
    else:
        if a < 4 or b < 5:
            raise ValueError(
                f"needs at least 4 intervals per knot span and 5 nodes across v, got {value!r}"
            )
        if a >= MAX_NODES[0] or b > MAX_NODES[1]:
            raise ValueError(f"at most {list(MAX_NODES)} nodes, got {value!r}")
    return spec


def grid_problem(value) -> str | None:
    """The schema's check of a grid spelling: the message of :func:`parse_grid`, or None."""
    try:
        parse_grid(value)
    except ValueError as err:
        return str(err)
    return None


def describe(grid) -> dict:
    """What a built grid is, for ``summary.json``.

    Returns
    -------
    dict
        ``kind`` (``"gauss"``, ``"uniform"`` or ``"knot-aligned"``), ``shape`` ``[nu, nv]``,
        ``points`` and ``rule`` (the spelling that rebuilds it, e.g. ``"gauss:5,4"``); for
        the default grid ``"gauss"`` also ``accuracy``
        (:meth:`ddbsc.assembly.GridAccuracy.record`: the ``tolerance`` on K, the estimated
        ``error`` reached, ``met``, the curves' largest ``ratio`` ``|r'|/|c'|``, the
        ``heuristic`` rule it started from).
    """
    nu, nv = (int(n) for n in grid.shape)
    if getattr(grid, "exact", False):
        kind, rule = "gauss", str(grid.rule)
    elif getattr(grid, "spans", None) is not None:
        start, stop = grid.runs[0]
        kind, rule = "knot-aligned", f"aligned:{stop - start - 1},{nv}"
    else:
        kind, rule = "uniform", f"{nu},{nv}"
    out = {"kind": kind, "shape": [nu, nv], "points": nu * nv, "rule": rule}
    accuracy = getattr(grid, "accuracy", None)
    if accuracy is not None:
        out["accuracy"] = accuracy.record()
    return out


def grid_record(spec: GridSpec, batches) -> dict:
    """The ``grid`` entry of ``summary.json``: what was asked for and what was built.

    Parameters
    ----------
    spec : GridSpec
        The run's ``simulation.grid``.
    batches : list of (Simulation, list of str)
        Each simulation of the run with the names of the curves it steps.

    Returns
    -------
    dict
        ``requested`` (the spelling) and :func:`describe` of the first simulation's grid
        (its ``accuracy`` that of the least accurate batch); when the batches' grids
        differ (curves on other knots), also ``batches``, one :func:`describe` per
        simulation with its ``curves``.
    """
    described = [describe(sim.plan.grid) | {"curves": list(names)} for sim, names in batches]
    out = {"requested": spec.text} | {k: v for k, v in described[0].items() if k != "curves"}
    checked = [d["accuracy"] for d in described if "accuracy" in d]
    if checked:  # the least accurate batch's
        out["accuracy"] = max(checked, key=lambda a: a["error"])
    if any(
        (d["rule"], d["shape"]) != (described[0]["rule"], described[0]["shape"]) for d in described
    ):
        out["batches"] = described
    return out


__all__ = [
    "MAX_NODES",
    "SPELLINGS",
    "GridSpec",
    "describe",
    "grid_problem",
    "grid_record",
    "parse_grid",
]
