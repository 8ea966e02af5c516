"""The reduction ``p = G q + q0`` of a list of constraints (section 5.3).

:func:`reduce` turns the constraints of one curve into the affine parametrisation whose
columns span exactly the feasible directions; :func:`reduce_like` reuses the elimination of
another strand with the same fixes; :func:`stack` joins the strands of a batch.
"""

from __future__ import annotations

from collections.abc import Iterable

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from ...errors import ConstraintError
from ...reduction import ReductionProtocol
from .types import Constraint

#: Relative size below which a reduced equation counts as zero (linearly dependent).
RANK_TOL = 1e-10

#: Relative tolerance for agreeing values of a coordinate fixed twice, and for consistency.
VALUE_TOL = 1e-9


class Reduction(ReductionProtocol):
    """The affine parametrisation ``p = G q + q0`` of the coordinates allowed by constraints.

    Built by :func:`reduce`; not meant to be constructed directly.

    Attributes
    ----------
    G : scipy.sparse.csr_array, shape (3N, free)
        Full column rank, ``A G = 0``. Column ``k`` belongs to the free coordinate
        ``free_indices[k]`` (``G[free_indices[k], k] = 1``). For coordinate fixes only it is a
        column selection of the identity.
    q0 : ndarray, shape (3N,)
        A feasible point: ``A q0 + b = 0``, zero at the free coordinates.
    A : scipy.sparse.csr_array, shape (m, 3N)
        All the equations, coordinate fixes included, stacked in the order given.
    b : ndarray, shape (m,)
    free_indices : ndarray of int, shape (free,)
        Coordinates kept as generalized coordinates ``q``.
    fixed_indices : ndarray of int
        Coordinates held at a value by a coordinate fix.
    pivot_indices : ndarray of int
        Coordinates eliminated by general equations (expressed through the free ones).
    constraints : tuple of Constraint
    """

    def __init__(self, G, q0, A, b, free_indices, fixed_indices, pivot_indices, constraints):
        self.G = G
        self.q0 = q0
        self.A = A
        self.b = b
        self.free_indices = free_indices
        self.fixed_indices = fixed_indices
        self.pivot_indices = pivot_indices
        self.constraints = constraints
        self._gram_solve = None
        #: ``(indices, values(t))`` of coordinates driven along a path (``FixDisks(path=)``).
        self.driven: list = []

    @property
    def free(self) -> int:
        """Number of free generalized coordinates ``q``."""
        return self.G.shape[1]

    @property
    def n(self) -> int:
        """Number of full coordinates ``3N``."""
        return self.G.shape[0]

    @property
    def is_selection(self) -> bool:
        """True if ``G`` is a column selection of the identity (no general equation)."""
        return self.pivot_indices.size == 0

    def _check(self, x, size: int, what: str) -> np.ndarray:
        x = np.asarray(x, dtype=float)
        if x.shape != (size,):
            raise ConstraintError(f"{what} must have shape ({size},), got {x.shape}")
        return x

    def expand(self, q) -> np.ndarray:
        """Full coordinates ``p = G q + q0``, shape (3N,), from ``q`` of shape (free,)."""
        return self.G @ self._check(q, self.free, "q") + self.q0

    def expand_velocity(self, qdot) -> np.ndarray:
        """Full velocity ``G qdot``, shape (3N,)."""
        return self.G @ self._check(qdot, self.free, "qdot")

    def _least_squares(self, rhs: np.ndarray) -> np.ndarray:
        if self.is_selection:
            return rhs[self.free_indices].copy()
        if self._gram_solve is None:
            self._gram_solve = spla.factorized(sp.csc_matrix(self.G.T @ self.G))
        return self._gram_solve(self.G.T @ rhs)

    def project(self, p) -> np.ndarray:
        """Generalized coordinates ``q`` of ``p``, shape (free,).

        The least-squares solution of ``G q + q0 = p``: exact (``expand(project(p)) == p``)
        when ``p`` satisfies the constraints, the nearest feasible point otherwise.
        """
        return self._least_squares(self._check(p, self.n, "p") - self.q0)

    def project_velocity(self, pdot) -> np.ndarray:
        """Least-squares ``qdot`` with ``G qdot = pdot``, shape (free,)."""
        return self._least_squares(self._check(pdot, self.n, "pdot"))

    def residual(self, p) -> np.ndarray:
        """Constraint residual ``A p + b``, shape (m,)."""
        return self.A @ self._check(p, self.n, "p") + self.b

    def reduce_matrix(self, M) -> sp.csr_array:
        """``G^T M G`` for a (3N, 3N) matrix ``M`` (sparse or dense), as csr_array."""
        return sp.csr_array(self.G.T @ sp.csr_array(M) @ self.G)

    def reduce_vector(self, f) -> np.ndarray:
        """``G^T f``, shape (free,), for a generalized force ``f`` of shape (3N,)."""
        return self.G.T @ self._check(f, self.n, "f")

    def reduce_system(self, A, b: np.ndarray) -> tuple[sp.csr_array, np.ndarray]:
        """``(G^T A G, G^T (b - A q0))``: ``A p = b`` in the free coordinates (``p = G q +
        q0`` makes it ``G^T A G q = G^T (b - A q0)``), shapes (free, free) and (free,)."""
        return self.reduce_matrix(A), self.reduce_vector(b - A @ self.q0)

    def __repr__(self) -> str:
        return (
            f"Reduction(n={self.n}, free={self.free}, fixed={self.fixed_indices.size}, "
            f"eliminated={self.pivot_indices.size})"
        )


def _label(i: int, c: Constraint) -> str:
    return f"#{i} {c!r}"


def _coord_name(j: int) -> str:
    return f"{'xyr'[j % 3]}{j // 3}"


def reduce(constraints: Constraint | Iterable[Constraint], curve) -> Reduction:
    """Eliminate linear constraints: ``p = G q + q0``.

    Coordinate fixes are removed first (their columns are dropped from ``G`` and their
    values go into ``q0``). The remaining general equations, with the fixed values
    substituted, are eliminated one by one in the order given: each picks as pivot the
    not-yet-eliminated coordinate with the largest coefficient and expresses it through the
    others (Gauss-Jordan restricted to the coordinates the equations touch). An equation on
    ``degree + 1`` disks therefore adds only ``O(degree)`` entries to ``G``.

    Parameters
    ----------
    constraints : Constraint or iterable of Constraint
    curve : DiskBSpline
        Supplies N, the basis and the current values that default constraints hold.

    Returns
    -------
    Reduction

    Raises
    ------
    ConstraintError
        For contradictory or redundant constraints (the message names them), constraints
        that leave nothing free, out-of-range indices, wrong shapes or non-finite values.

    Examples
    --------
    >>> from ddbsc import DiskBSpline
    >>> from ddbsc.dynamics.constraints import ConstantRadii, FixEnds, PinPoint, reduce
    >>> curve = DiskBSpline([[0, 0, 0.1], [1, 1, 0.1], [2, 1, 0.1], [3, 0, 0.1], [4, 0, 0.1]])
    >>> red = reduce([FixEnds(), ConstantRadii(), PinPoint(0.5)], curve)
    >>> red.G.shape, red.free
    ((15, 4), 4)
    >>> p = red.expand(red.project(curve.p))
    >>> bool(abs(red.residual(p)).max() < 1e-12)
    True
    >>> reduce([FixEnds(), FixEnds()], curve)
    Traceback (most recent call last):
    ...
    ddbsc.errors.ConstraintError: redundant constraint: #1 FixEnds(coords='xy') fixes nothing new; \
every coordinate it fixes is already fixed by #0 FixEnds(coords='xy')
    """
    if isinstance(constraints, Constraint):
        constraints = (constraints,)
    if isinstance(constraints, str | bytes) or not isinstance(constraints, Iterable):
        raise ConstraintError(
            f"constraints must be a Constraint or an iterable of them, got {constraints!r}"
        )
    constraints = tuple(constraints)
    for i, c in enumerate(constraints):
        if not isinstance(c, Constraint):
            raise ConstraintError(f"constraint #{i} is not a Constraint: {c!r}")
    n = 3 * curve.n_disks
    # Magnitude of the coordinates, for tolerances on values and residuals.
    scale = max(1.0, float(np.max(np.abs(curve.p))))

    # Coordinate fixes: merge equal values, reject conflicts and constraints adding nothing.
    fixed_value: dict[int, float] = {}
    fixed_by: dict[int, int] = {}
    general: list[tuple[int, sp.csr_array, np.ndarray]] = []
    all_a, all_b = [], []
    for i, c in enumerate(constraints):
        fix = c.fixed(curve)
        if fix is None:
            a, b = c.equations(curve)
            a = sp.csr_array(a, dtype=float)
            b = np.asarray(b, dtype=float).reshape(-1)
            if a.shape[1] != n or b.shape != (a.shape[0],):
                raise ConstraintError(
                    f"{_label(i, c)} gives equations of shapes {a.shape}, {b.shape}; "
                    f"expected (m, {n}) and (m,)"
                )
            if not (np.all(np.isfinite(a.data)) and np.all(np.isfinite(b))):
                raise ConstraintError(f"{_label(i, c)} has non-finite coefficients")
            general.append((i, a, b))
            if b.size:
                scale = max(scale, float(np.max(np.abs(b))))
        else:
            idx, val = np.asarray(fix[0]), np.asarray(fix[1], dtype=float)
            if idx.ndim != 1 or idx.dtype.kind not in "iu" or val.shape != idx.shape:
                raise ConstraintError(
                    f"{_label(i, c)} must fix a 1-D array of integer indices with one value "
                    f"each, got shapes {idx.shape} and {val.shape}"
                )
            if idx.size and (idx.min() < 0 or idx.max() >= n):
                raise ConstraintError(
                    f"{_label(i, c)} fixes coordinate indices outside [0, {n}): {idx.tolist()}"
                )
            if not np.all(np.isfinite(val)):
                raise ConstraintError(f"{_label(i, c)} fixes coordinates at non-finite values")
            new = 0
            for j, v in zip(idx.tolist(), val.tolist(), strict=True):
                if j in fixed_value:
                    if abs(fixed_value[j] - v) > VALUE_TOL * max(scale, abs(v)):
                        k = fixed_by[j]
                        raise ConstraintError(
                            f"contradictory constraints: {_label(i, c)} fixes {_coord_name(j)} "
                            f"= {v:.6g} but {_label(k, constraints[k])} fixes it at "
                            f"{fixed_value[j]:.6g}"
                        )
                else:
                    fixed_value[j] = float(v)
                    fixed_by[j] = i
                    new += 1
            if new == 0:
                earlier = sorted({fixed_by[j] for j in idx.tolist()})
                names = ", ".join(_label(k, constraints[k]) for k in earlier)
                raise ConstraintError(
                    f"redundant constraint: {_label(i, c)} fixes nothing new; every "
                    f"coordinate it fixes is already fixed by {names}"
                )
            a, b = c.equations(curve)
            a, b = sp.csr_array(a, dtype=float), np.asarray(b, dtype=float)
        all_a.append(a)
        all_b.append(b)

    fixed_idx = np.array(sorted(fixed_value), dtype=int)
    fixed_val = np.array([fixed_value[j] for j in fixed_idx.tolist()], dtype=float)
    is_fixed = np.zeros(n, dtype=bool)
    is_fixed[fixed_idx] = True
    q0 = np.zeros(n)
    q0[fixed_idx] = fixed_val

    pivots, pivot_rows, touched = _eliminate(general, constraints, is_fixed, q0, fixed_by, scale)

    is_free = ~is_fixed
    is_free[pivots] = False
    free_idx = np.flatnonzero(is_free)
    if free_idx.size == 0:
        names = ", ".join(_label(i, c) for i, c in enumerate(constraints))
        raise ConstraintError(f"the constraints leave no free coordinate: {names}")

    column = np.full(n, -1, dtype=int)
    column[free_idx] = np.arange(free_idx.size)
    rows = [free_idx]
    cols = [np.arange(free_idx.size)]
    vals = [np.ones(free_idx.size)]
    if pivots:
        # pivot_rows[k] is the reduced equation p_piv + sum_j R[k, j] p_j + d_k = 0 over
        # `touched`, with zeros at every pivot and fixed coordinate.
        coeff, d = pivot_rows[:, :-1], pivot_rows[:, -1]
        for k, piv in enumerate(pivots):
            nz = np.flatnonzero(coeff[k])
            nz = nz[touched[nz] != piv]
            rows.append(np.full(nz.size, piv))
            cols.append(column[touched[nz]])
            vals.append(-coeff[k, nz])
            q0[piv] = -d[k]
    G = sp.csr_array(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(n, free_idx.size),
    )
    A = sp.csr_array(sp.vstack(all_a)) if all_a else sp.csr_array((0, n))
    b = np.concatenate(all_b) if all_b else np.zeros(0)
    out = Reduction(
        G, q0, A, b, free_idx, fixed_idx, np.array(sorted(pivots), dtype=int), constraints
    )
    for i, c in enumerate(constraints):
        driven = c.driven(curve) if hasattr(c, "driven") else None
        if driven is None:
            continue
        used = [a.indices for _, a, _ in general]  # coordinates the general equations use
        if used and np.intersect1d(driven[0], np.concatenate(used)).size:
            raise ConstraintError(
                f"{_label(i, c)} drives coordinates that a general equation uses; a path "
                "moves only coordinates held by coordinate fixes alone"
            )
        out.driven.append(driven)
    return out


def reduce_like(first: Reduction, curve) -> Reduction | None:
    """:func:`reduce` of ``curve`` under ``first``'s constraints, by their values alone,
    where that gives the same: every constraint a coordinate fix (none driven, none
    overlapping another) fixing the same coordinates as for ``first``'s curve. Then ``G``,
    ``A`` and the index sets are ``first``'s (shared) and only ``q0`` and ``b`` are this
    curve's; a batch of 100,000 strands reduces in seconds instead of minutes. None where
    it does not apply (:func:`reduce` then says what is wrong, if anything).
    """
    if first.driven or first.pivot_indices.size:
        return None
    rows, values = [], []
    for c in first.constraints:
        if hasattr(c, "driven") and c.driven(curve) is not None:
            return None
        fix = c.fixed(curve)
        if fix is None:
            return None
        idx, val = np.asarray(fix[0]), np.asarray(fix[1], dtype=float)
        if idx.ndim != 1 or idx.dtype.kind not in "iu" or val.shape != idx.shape:
            return None
        rows.append(idx)
        values.append(val)
    idx = np.concatenate(rows) if rows else np.zeros(0, dtype=int)
    val = np.concatenate(values) if values else np.zeros(0)
    if idx.size != first.fixed_indices.size or not np.all(np.isfinite(val)):
        return None  # overlapping fixes (merged by reduce), other coordinates, bad values
    if 3 * curve.n_disks != first.n or not np.array_equal(np.sort(idx), first.fixed_indices):
        return None
    q0 = np.zeros(first.n)
    q0[idx] = val
    return Reduction(first.G, q0, first.A, -val, first.free_indices, first.fixed_indices,
                     first.pivot_indices, first.constraints)  # fmt: skip


def _eliminate(general, constraints, is_fixed, q0, fixed_by, scale):
    """Gauss-Jordan elimination of the general equations after substituting fixed values.

    Returns
    -------
    pivots : list of int
        Eliminated coordinate of each kept equation.
    rows : ndarray, shape (len(pivots), len(touched) + 1)
        Reduced equations over ``touched`` plus the constant; 1 at the own pivot, 0 at the
        other pivots.
    touched : ndarray of int
        Coordinates the general equations involve, fixed ones excluded.
    """
    if not general:
        return [], np.zeros((0, 1)), np.zeros(0, dtype=int)
    blocks, consts, origin = [], [], []
    for i, a, b in general:
        blocks.append(a)
        consts.append(b)
        origin.extend((i, r) for r in range(a.shape[0]))
    a_all = sp.csr_array(sp.vstack(blocks))
    b_all = np.concatenate(consts)
    # The coordinate constraints whose values each equation uses (for error messages).
    uses_fixed = [
        {fixed_by[j] for j in a_all.indices[a_all.indptr[r] : a_all.indptr[r + 1]] if is_fixed[j]}
        for r in range(a_all.shape[0])
    ]
    b_all = b_all + a_all @ q0
    touched = np.unique(a_all.indices[~is_fixed[a_all.indices]])
    m = a_all.shape[0]
    work = np.zeros((m, touched.size + 1))
    work[:, :-1] = a_all[:, touched].toarray()
    work[:, -1] = b_all
    # Track which original equations each working row combines, to name them on failure.
    mix = np.eye(m)
    kept: list[int] = []
    pivots: list[int] = []
    pivot_cols: list[int] = []
    for r in range(m):
        row = work[r]
        size = np.max(np.abs(row[:-1])) if touched.size else 0.0
        if size > 0:
            row /= size
            mix[r] /= size
        for k, pc in zip(kept, pivot_cols, strict=True):
            f = row[pc]
            if f != 0.0:
                row -= f * work[k]
                mix[r] -= f * mix[k]
        mags = np.abs(row[:-1])
        best = int(np.argmax(mags)) if touched.size else -1
        if best < 0 or mags[best] <= RANK_TOL * max(1.0, np.max(np.abs(mix[r]))):
            growth = max(1.0, float(np.max(np.abs(mix[r]))))
            _dependent(r, row[-1], mix[r], origin, uses_fixed, constraints, scale * growth)
        pivot = row[best]
        row /= pivot
        mix[r] /= pivot
        # Round-off left by cancellation would only add fill-in to G.
        coeffs = row[:-1]
        coeffs[np.abs(coeffs) <= RANK_TOL * 1e-3] = 0.0
        row[best] = 1.0
        for k in kept:
            f = work[k, best]
            if f != 0.0:
                work[k] -= f * row
                work[k, best] = 0.0
                mix[k] -= f * mix[r]
        kept.append(r)
        pivot_cols.append(best)
        pivots.append(int(touched[best]))
    return pivots, work[kept], touched


def _dependent(r, residual, mix, origin, uses_fixed, constraints, scale):
    """Raise the error for equation ``r``, a combination of earlier ones (and fixed values)."""
    i, eq = origin[r]
    parts = np.flatnonzero(np.abs(mix) > RANK_TOL * np.max(np.abs(mix)))
    others = sorted(
        {origin[k][0] for k in parts if k != r} | set().union(*(uses_fixed[k] for k in parts))
    )
    others = [k for k in others if k != i] or []
    within = sorted(origin[k][1] for k in parts if k != r and origin[k][0] == i)
    what = f"{_label(i, constraints[i])} (equation {eq})"
    deps = []
    if within:
        deps.append(f"its own equations {within}")
    deps.extend(_label(k, constraints[k]) for k in others)
    dep_text = ", ".join(deps) if deps else "nothing (the equation is 0 = 0)"
    if abs(residual) > VALUE_TOL * scale:
        raise ConstraintError(
            f"contradictory constraints: {what} cannot hold together with {dep_text} "
            f"(after eliminating them the equation reads 0 = {-residual:.6g})"
        )
    raise ConstraintError(
        f"redundant constraint: {what} is implied by {dep_text}; remove it or the others"
    )


def stack(reductions) -> Reduction:
    """One block-diagonal :class:`Reduction` for independent curves (a batch of strands).

    The coordinates of the batch are the strands' coordinates one after another, so the
    batch's ``G`` is ``block_diag(G_0, G_1, ...)`` and its ``q0`` the concatenation.
    """
    reductions = tuple(reductions)
    if not reductions:
        raise ConstraintError("stack needs at least one reduction")
    n = np.cumsum([0] + [r.n for r in reductions])[:-1]

    def shifted(name):
        return np.concatenate([getattr(r, name) + o for r, o in zip(reductions, n, strict=True)])

    stacked = Reduction(
        G=sp.csr_array(sp.block_diag([r.G for r in reductions], format="csr")),
        q0=np.concatenate([r.q0 for r in reductions]),
        A=sp.csr_array(sp.block_diag([r.A for r in reductions], format="csr")),
        b=np.concatenate([r.b for r in reductions]),
        free_indices=shifted("free_indices"),
        fixed_indices=shifted("fixed_indices"),
        pivot_indices=shifted("pivot_indices"),
        constraints=tuple(c for r in reductions for c in r.constraints),
    )
    stacked.parts = reductions  # the strands' own reductions, for batched solvers
    for r, o in zip(reductions, n, strict=True):
        stacked.driven.extend((cols + o, values) for cols, values in r.driven)
    return stacked
