"""The constraint types: coordinate fixes and general linear equations ``A p + b = 0``.

Each type declares its scene file table next to its class (name, fields, builder, example),
in the order the scene reference and the error messages list them.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ...declarations import (
    Field,
    coordinate_letters,
    disk_indices,
    finite,
    matrix,
    numbers,
    one_of,
    scene_type,
)
from ...errors import ConstraintError, CurveError
from .path import RigidPath

_COORD = {"x": 0, "y": 1, "r": 2}


def _parse_coords(coords, who: str) -> tuple[int, ...]:
    """Offsets (0, 1, 2 for x, y, r) of a coordinate string such as ``"xy"``."""
    if not isinstance(coords, str) or not coords:
        raise ConstraintError(f"{who}: coords must be a non-empty string of 'x', 'y', 'r'")
    bad = sorted(set(coords) - set(_COORD))
    if bad:
        raise ConstraintError(f"{who}: unknown coordinate(s) {bad} in coords={coords!r}")
    if len(set(coords)) != len(coords):
        raise ConstraintError(f"{who}: coords={coords!r} repeats a coordinate")
    return tuple(_COORD[c] for c in coords)


def _disk_indices(disks, n: int, who: str) -> np.ndarray:
    """Normalise disk indices (negative ones count from the end) and check their range."""
    idx = np.asarray(disks)
    if idx.ndim == 0:
        idx = idx[None]
    if idx.ndim != 1 or idx.size == 0:
        raise ConstraintError(f"{who}: disks must be a non-empty list of indices")
    if idx.dtype.kind not in "iu":
        raise ConstraintError(f"{who}: disk indices must be integers, got {idx.tolist()}")
    out = np.where(idx < 0, idx + n, idx).astype(int)
    bad = np.flatnonzero((out < 0) | (out >= n))
    if bad.size:
        raise ConstraintError(
            f"{who}: disk index {int(idx[bad[0]])} is out of range for a curve of {n} disks"
        )
    if np.unique(out).size != out.size:
        raise ConstraintError(f"{who}: disk indices {idx.tolist()} repeat a disk")
    return out


class Constraint:
    """Base class: a set of linear equations ``A p + b = 0`` on the coordinates of a curve.

    Subclasses implement :meth:`equations`; coordinate fixes implement :meth:`fixed` as well
    (its result defines :meth:`equations`), which lets :func:`reduce` eliminate them by a
    plain column selection.
    """

    def fixed(self, curve) -> tuple[np.ndarray, np.ndarray] | None:
        """Fixed coordinates, or ``None`` if this is not a pure coordinate fix.

        Returns
        -------
        indices : ndarray of int, shape (k,)
            Indices into ``p`` (3N entries).
        values : ndarray, shape (k,)
            Values those coordinates are held at.
        """
        return None

    def equations(self, curve) -> tuple[sp.csr_array, np.ndarray]:
        """The equations ``A p + b = 0``.

        Returns
        -------
        A : scipy.sparse.csr_array, shape (m, 3N)
        b : ndarray, shape (m,)
        """
        fixed = self.fixed(curve)
        if fixed is None:
            raise NotImplementedError
        idx, val = fixed
        n = 3 * curve.n_disks
        a = sp.csr_array((np.ones(idx.size), (np.arange(idx.size), idx)), shape=(idx.size, n))
        return a, -np.asarray(val, dtype=float)


@scene_type(
    "constraint",
    "fix_ends",
    fields={
        "coords": Field(
            "str",
            default="xy",
            check=coordinate_letters,
            doc="coordinates held of the first and the last disk: any of x, y, r",
        )
    },
    build=lambda spec, body: FixEnds(coords=spec["coords"]),
    example={"coords": "xyr"},
)
class FixEnds(Constraint):
    """Hold chosen coordinates of the first and the last control disk at their current values.

    For a clamped basis these are the two end points (and end radii) of the curve.

    Parameters
    ----------
    coords : str, default "xy"
        Any of ``"x"``, ``"y"``, ``"r"``.
    """

    def __init__(self, coords: str = "xy"):
        self._offsets = _parse_coords(coords, "FixEnds")
        self.coords = coords

    def fixed(self, curve):
        return FixDisks([0, curve.n_disks - 1], self.coords).fixed(curve)

    def __repr__(self) -> str:
        return f"FixEnds(coords={self.coords!r})"


@scene_type(
    "constraint",
    "fix_middle",
    fields={
        "coords": Field(
            "str",
            default="xy",
            check=coordinate_letters,
            doc="coordinates held of the middle of the curve: any of x, y, r",
        )
    },
    build=lambda spec, body: FixMiddle(coords=spec["coords"]),
    example={"coords": "x"},
)
class FixMiddle(Constraint):
    """Hold the middle of the curve (Figs. 4 and 6 of the paper fix the centre of a pole).

    For an odd number of disks N this fixes the chosen coordinates of the middle disk
    ``N // 2``, a pure coordinate fix. For even N there is no middle disk, so it holds the
    skeleton point ``c(u_mid)`` (and the radius ``r(u_mid)`` if ``"r"`` is in ``coords``) at
    the middle ``u_mid`` of the parameter domain at its current value: a general equation on
    the ``degree + 1`` disks active there.

    Parameters
    ----------
    coords : str, default "xy"
        Any of ``"x"``, ``"y"``, ``"r"``.
    """

    def __init__(self, coords: str = "xy"):
        self._offsets = _parse_coords(coords, "FixMiddle")
        self.coords = coords

    def fixed(self, curve):
        if curve.n_disks % 2 == 0:
            return None
        return FixDisks([curve.n_disks // 2], self.coords).fixed(curve)

    def equations(self, curve):
        if curve.n_disks % 2:
            return super().equations(curve)
        lo, hi = curve.domain
        return _point_equations(curve, 0.5 * (lo + hi), self._offsets, None, repr(self))

    def __repr__(self) -> str:
        return f"FixMiddle(coords={self.coords!r})"


def _fix_disks_check(spec: dict, body) -> tuple[str, str] | None:
    path = spec.get("path")
    if path is None:
        return None
    times = path["times"]
    if any(b <= a for a, b in zip(times, times[1:], strict=False)):
        return "path", "times must be strictly increasing"
    for key in ("x", "y", "angle"):
        if key in path and len(path[key]) != len(times):
            return (
                "path",
                f"{key} must have as many entries as times ({len(times)}), got {len(path[key])}",
            )
    return None


def _path_table(spec):
    if spec is None:
        return None
    return RigidPath(
        spec["times"],
        spec.get("x"),
        spec.get("y"),
        spec.get("angle"),
        spec.get("center"),
        spec["interpolation"],
    )


@scene_type(
    "constraint",
    "fix_disks",
    fields={
        "disks": Field(
            "list",
            required=True,
            check=disk_indices,
            doc="indices of the disks held (negative: from the end)",
        ),
        "coords": Field(
            "str",
            default="xyr",
            check=coordinate_letters,
            doc="coordinates held of each of them: any of x, y, r",
        ),
        "path": Field(
            "table",
            table={
                "times": Field(
                    "list", required=True, check=numbers(), doc="keyframe times", unit="s"
                ),
                "x": Field("list", check=numbers(), doc="translation x at each time"),
                "y": Field("list", check=numbers(), doc="translation y at each time"),
                "angle": Field("list", check=numbers(), doc="rotation at each time", unit="degree"),
                "center": Field(
                    "list", check=numbers(2), doc="centre of the rotation (default: centroid)"
                ),
                "interpolation": Field(
                    "str",
                    default="smooth",
                    check=one_of("smooth", "linear"),
                    doc="between keyframes: a smooth monotone curve that starts and stops at "
                    "rest, or straight lines (a blow at every keyframe)",
                ),
            },
            doc="drive the held disks along a rigid motion over time (a head that turns, a "
            "pole carried); their x and y follow it",
        ),
    },
    build=lambda spec, body: FixDisks(
        [d % body.curve.n_disks for d in spec["disks"]],
        coords=spec["coords"],
        path=_path_table(spec.get("path")),
    ),
    check=_fix_disks_check,
    example={"disks": [0, -1], "coords": "xy"},
)
class FixDisks(Constraint):
    """Hold chosen coordinates of chosen control disks.

    Parameters
    ----------
    disks : int or sequence of int
        Disk indices; negative ones count from the end (``-1`` is the last disk).
    coords : str, default "xyr"
        Which coordinates of each disk to fix, any of ``"x"``, ``"y"``, ``"r"``.
    values : array_like, shape (len(disks), len(coords)), optional
        Values to hold them at. Default: their values on the curve given to :func:`reduce`.
    path : RigidPath, optional
        Drive the held disks' x and y along a rigid motion over time (from their values
        above at rest); the radii stay. The work the driving does is counted in the
        simulation's energy balance.
    """

    def __init__(self, disks, coords: str = "xyr", values=None, path=None):
        if path is not None and not isinstance(path, RigidPath):
            raise ConstraintError(f"FixDisks: path must be a RigidPath, got {path!r}")
        self.path = path
        self._offsets = _parse_coords(coords, "FixDisks")
        self.coords = coords
        self.disks = disks
        if values is not None:
            values = np.array(values, dtype=float)
            n_disks = np.asarray(disks).size
            if values.shape != (n_disks, len(coords)):
                raise ConstraintError(
                    f"FixDisks: values must have shape ({n_disks}, {len(coords)}) "
                    f"(disks x coords), got {values.shape}"
                )
            if not np.all(np.isfinite(values)):
                raise ConstraintError(f"FixDisks: values must be finite, got {values.tolist()}")
        self.values = values

    def fixed(self, curve):
        idx = _disk_indices(self.disks, curve.n_disks, repr(self))
        cols = (3 * idx[:, None] + np.array(self._offsets)).ravel()
        if self.values is None:
            return cols, curve.p[cols]
        return cols, self.values.ravel()

    def driven(self, curve):
        """With a path: the held coordinates and ``values(t, order=0)``, their values (or
        velocities, accelerations for ``order`` 1, 2) at time t; else None."""
        if self.path is None:
            return None
        cols, values = self.fixed(curve)
        values = values.reshape(-1, len(self._offsets))
        n_held = values.shape[0]
        rest = np.zeros((n_held, 2))
        # x and y of each held disk at rest (from the held values where held, else the curve)
        idx = _disk_indices(self.disks, curve.n_disks, repr(self))
        rest[:] = curve.disks[idx, :2]
        for k, off in enumerate(self._offsets):
            if off < 2:
                rest[:, off] = values[:, k]

        def at(t, order=0):
            moved = self.path.positions(rest, t, order)
            out = values.copy() if order == 0 else np.zeros_like(values)
            for k, off in enumerate(self._offsets):
                if off < 2:
                    out[:, k] = moved[:, off]
            return out.ravel()

        return cols, at

    def __repr__(self) -> str:
        disks = np.asarray(self.disks).tolist()
        extra = "" if self.values is None else f", values={self.values.tolist()}"
        return f"FixDisks({disks}, coords={self.coords!r}{extra})"


@scene_type(
    "constraint",
    "constant_radii",
    fields={},
    build=lambda spec, body: ConstantRadii(),
    example={},
)
class ConstantRadii(Constraint):
    """Hold every control radius at its current value (Experiment 2 of the paper)."""

    def fixed(self, curve):
        return FixDisks(list(range(curve.n_disks)), "r").fixed(curve)

    def __repr__(self) -> str:
        return "ConstantRadii()"


@scene_type(
    "constraint",
    "pin_point",
    fields={
        "u": Field(
            "number",
            required=True,
            check=finite,
            doc="parameter of the pinned skeleton point (in the domain)",
        ),
        "position": Field(
            "list", check=numbers(2), doc="where to hold it, [x, y] (default: where it is)"
        ),
    },
    build=lambda spec, body: PinPoint(
        spec["u"], position=None if spec.get("position") is None else np.array(spec["position"])
    ),
    example={"u": 0.5, "position": [2.0, 0.5]},
)
class PinPoint(Constraint):
    """Pin the skeleton point ``c(u0) = sum_i N_i(u0) [x_i, y_i]`` (linear in ``p``).

    The equation involves only the ``degree + 1`` disks active at ``u0``, so the reduction
    stays sparse.

    Parameters
    ----------
    u0 : float
        Parameter in the curve's domain.
    position : array_like, shape (2,), optional
        Where to hold ``c(u0)``. Default: its current position.
    """

    def __init__(self, u0: float, position=None):
        try:
            self.u0 = float(u0)
        except (TypeError, ValueError):
            raise ConstraintError(f"PinPoint: u0 must be a number, got {u0!r}") from None
        if not np.isfinite(self.u0):
            raise ConstraintError(f"PinPoint: u0 must be finite, got {u0!r}")
        if position is not None:
            position = np.array(position, dtype=float)
            if position.shape != (2,):
                raise ConstraintError(
                    f"PinPoint: position must have shape (2,), got {position.shape}"
                )
            if not np.all(np.isfinite(position)):
                raise ConstraintError(f"PinPoint: position must be finite, got {position}")
        self.position = position

    def equations(self, curve):
        return _point_equations(curve, self.u0, (0, 1), self.position, repr(self))

    def __repr__(self) -> str:
        pos = "" if self.position is None else f", position={self.position.tolist()}"
        return f"PinPoint({self.u0!r}{pos})"


def _linear_sizes(spec: dict, body) -> tuple[str, str] | None:
    """A ``linear`` table's sizes against the curve: 3 columns per disk, one b per row."""
    n = body.curve.n_disks
    a, b = spec["A"], spec["b"]
    if len(a[0]) != 3 * n:
        return "A", f"needs {3 * n} columns (3 per disk)"
    if len(b) != len(a):
        return "b", f"needs {len(a)} entries (rows of A)"
    return None


@scene_type(
    "constraint",
    "linear",
    fields={
        "A": Field(
            "list",
            required=True,
            check=matrix(),
            hint="rows of A in A p + b = 0",
            doc="rows of A in A p + b = 0, 3 columns per disk (x, y, r)",
        ),
        "b": Field("list", required=True, check=numbers(), doc="b in A p + b = 0, one per row"),
    },
    build=lambda spec, body: LinearConstraint(
        np.array(spec["A"], dtype=float), np.array(spec["b"], float)
    ),
    example={"A": [[0.0, 1.0, 0.0] + [0.0] * 9 + [0.0, -1.0, 0.0]], "b": [0.0]},
    check=_linear_sizes,
)
class LinearConstraint(Constraint):
    """General linear equations ``A p + b = 0``.

    Parameters
    ----------
    A : array_like or scipy.sparse matrix, shape (m, 3N)
    b : array_like, shape (m,), optional
        Default: zeros.
    name : str, optional
        Shown in error messages instead of a generic description.
    """

    def __init__(self, A, b=None, name: str | None = None):
        if sp.issparse(A):
            a = sp.csr_array(A, dtype=float)
        else:
            a = np.asarray(A, dtype=float)
            if a.ndim == 1:
                a = a[None, :]
            if a.ndim != 2:
                raise ConstraintError(f"LinearConstraint: A must be 2-D (m, 3N), got {a.shape}")
            a = sp.csr_array(a)
        m = a.shape[0]
        if m == 0:
            raise ConstraintError("LinearConstraint: A has no rows")
        b = np.zeros(m) if b is None else np.array(b, dtype=float).reshape(-1)
        if b.shape != (m,):
            raise ConstraintError(
                f"LinearConstraint: b must have shape ({m},) to match A {a.shape}, got {b.shape}"
            )
        if not (np.all(np.isfinite(a.data)) and np.all(np.isfinite(b))):
            raise ConstraintError("LinearConstraint: A and b must be finite")
        a.eliminate_zeros()
        self.A = a
        self.b = b
        self.name = name

    def equations(self, curve):
        n = 3 * curve.n_disks
        if self.A.shape[1] != n:
            raise ConstraintError(
                f"{self!r}: A has {self.A.shape[1]} columns but the curve has 3N = {n} coordinates"
            )
        return self.A, self.b

    def __repr__(self) -> str:
        if self.name is not None:
            return f"LinearConstraint({self.name!r})"
        return f"LinearConstraint(m={self.A.shape[0]})"


def _point_equations(curve, u0, offsets, position, who):
    """Rows ``sum_i N_i(u0) p[3 i + k] = value_k`` for the offsets ``k`` (x, y, r)."""
    try:
        first, ders = curve.basis(u0, 0)
    except CurveError as exc:
        raise ConstraintError(f"{who}: {exc}") from None
    basis = ders[0]
    first = int(first)
    keep = np.flatnonzero(basis != 0.0)
    n = 3 * curve.n_disks
    rows, cols, vals = [], [], []
    for row, k in enumerate(offsets):
        rows.extend([row] * keep.size)
        cols.extend(3 * (first + keep) + k)
        vals.extend(basis[keep])
    a = sp.csr_array((vals, (rows, cols)), shape=(len(offsets), n))
    if position is None:
        target = a @ curve.p
    else:
        target = np.asarray(position, dtype=float)
    return a, -target
