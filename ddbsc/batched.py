"""Block-diagonal matrices of small dense blocks: the fast path of a batch of short strands.

A batch of S strands of N disks has block-diagonal M, D and K with S blocks of 3N x 3N.
When 3N is small (hair: 8 disks, 24 coordinates) a stack of dense blocks, with batched
matrix products and LU solves, costs a fraction of the general sparse path (whose per-call
overhead dominates at this size). :class:`BlockDiagonal` supports what the integrators
use (``+``, ``-``, scalar ``*``, ``@`` on stacked vectors, the constraint reduction
``G^T A G``, a solve), and ``.tocsr()`` gives the sparse matrix;
:class:`BatchedReduction` is :class:`ddbsc.dynamics.constraints.Reduction` on such blocks
(both satisfy :class:`ddbsc.reduction.ReductionProtocol`).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp

from .errors import SimulationError
from .jit import NUMBA_CACHE, run_parallel, serial_and_threaded
from .reduction import ReductionProtocol

try:
    import numba
except ImportError:  # pragma: no cover - numba is a core dependency
    numba = None


def _combine(out, a, x, b, y, c, z):
    """``out = a x + b y (+ c z)`` entry by entry, strand by strand (``z`` may be empty)."""
    three = z.shape[0] > 0
    for s in numba.prange(x.shape[0]):
        for i in range(x.shape[1]):
            for j in range(x.shape[2]):
                value = a * x[s, i, j] + b * y[s, i, j]
                if three:
                    value = value + c * z[s, i, j]
                out[s, i, j] = value


def _gather_system(out_a, out_b, a, b, free):
    """``out_a = A[free, free]``, ``out_b = b[free]`` strand by strand."""
    n, f = a.shape[1], free.size
    for s in numba.prange(a.shape[0]):
        for i in range(f):
            row = free[i]
            out_b[s, i] = b[s * n + row]
            for k in range(f):
                out_a[s, i, k] = a[s, row, free[k]]


def _gather_sum(out_a, out_b, c, x, y, z, b, q0, free):
    """:func:`_gather_system` of ``A = c0 X + c1 Y (+ c2 Z)`` (``z`` may be empty), its
    entries summed as :func:`_combine` sums them, and ``out_b = (b - A q0)[free]``."""
    n, f = x.shape[1], free.size
    three = z.shape[0] > 0
    for s in numba.prange(x.shape[0]):
        for i in range(f):
            row = free[i]
            acc = 0.0
            for j in range(n):
                value = c[0] * x[s, row, j] + c[1] * y[s, row, j]
                if three:
                    value = value + c[2] * z[s, row, j]
                acc += value * q0[s * n + j]
            out_b[s, i] = b[s * n + row] - acc
            for k in range(f):
                col = free[k]
                value = c[0] * x[s, row, col] + c[1] * y[s, row, col]
                if three:
                    value = value + c[2] * z[s, row, col]
                out_a[s, i, k] = value


def _lu_solve(lu, x, flags):
    """``x = A^{-1} x`` block by block in place, ``lu`` a copy of A (overwritten by its LU
    factors, partial pivoting); ``flags[s]`` 2 for a block with a non-finite entry, 1 for
    an exactly zero pivot (a singular block), else 0."""
    n = lu.shape[1]
    for s in numba.prange(lu.shape[0]):
        a, y = lu[s], x[s]
        flags[s] = 0
        for i in range(n):
            for j in range(n):
                # math's, not numpy's: np.isfinite here starts numba's OpenMP threads,
                # and a process forked after that aborts on its next parallel kernel
                if not math.isfinite(a[i, j]):
                    flags[s] = 2
        if flags[s]:
            continue
        for k in range(n):
            piv, big = k, abs(a[k, k])
            for i in range(k + 1, n):
                if abs(a[i, k]) > big:
                    piv, big = i, abs(a[i, k])
            if big == 0.0:
                flags[s] = 1
                break
            if piv != k:
                for j in range(n):
                    a[k, j], a[piv, j] = a[piv, j], a[k, j]
                y[k], y[piv] = y[piv], y[k]
            for i in range(k + 1, n):
                f = a[i, k] / a[k, k]
                a[i, k] = f
                for j in range(k + 1, n):
                    a[i, j] -= f * a[k, j]
                y[i] -= f * y[k]
        if flags[s]:
            continue
        for i in range(n - 1, -1, -1):
            acc = y[i]
            for j in range(i + 1, n):
                acc -= a[i, j] * y[j]
            y[i] = acc / a[i, i]


if numba is not None:
    _OPTIONS = {"cache": NUMBA_CACHE, "error_model": "numpy"}
    _lu_serial, _lu_parallel = serial_and_threaded(_lu_solve, **_OPTIONS)
    _sum_serial, _sum_parallel = serial_and_threaded(_gather_sum, **_OPTIONS)
    _gather_serial, _gather_parallel = serial_and_threaded(_gather_system, **_OPTIONS)
    _combine_serial, _combine_parallel = serial_and_threaded(_combine, **_OPTIONS)


#: Rows (strands times coordinates) from which :func:`combination` runs on numba's threads
#: (below it one thread: starting them costs more).
FUSED_FROM = 96


def combination(terms):
    """``sum c_k A_k`` of ``terms = ((c_0, A_0), (c_1, A_1), ...)``, summed left to right.

    On :class:`BlockDiagonal` matrices a :class:`Combination`, summed when its blocks are
    read (one pass over the blocks on numba's threads) or never, where the step's reduction
    reads the sum where it needs it (:meth:`BatchedReduction.reduce_system`). A
    :class:`ScaledBlockDiagonal` of another term's matrix joins that term (``c M + c' (r
    M)`` is ``(c + c' r) M``). Sparse matrices as written.
    """
    if all(isinstance(m, BlockDiagonal) for _, m in terms):
        return Combination(terms)
    (a, x), *rest = terms
    total = a * x
    for c, m in rest:
        total = total + c * m
    return total


def _summed(terms) -> np.ndarray:
    """The blocks of ``sum c_k A_k`` (joined terms): for two or three terms one pass on
    numba's threads (measured 7x on 1000 strands of 8 disks against a product and a sum
    each a pass), the same numbers to the last bit as the sum written out."""
    if len(terms) == 1:
        return terms[0][0] * terms[0][1].blocks
    (a, x), (b, y), *last = terms
    if numba is None or len(terms) > 3:
        total = a * x.blocks
        for c, m in terms[1:]:
            total = total + c * m.blocks
        return total
    c, z = (last[0][0], last[0][1].blocks) if last else (0.0, np.empty((0, 0, 0)))
    out = np.empty_like(x.blocks)
    args = (out, float(a), x.blocks, float(b), y.blocks, float(c), z)
    run_parallel(_combine_serial, _combine_parallel, x.shape[0], FUSED_FROM, *args)
    return out


def _joined(terms) -> list:
    """``terms`` of :func:`combination` (or :func:`applied`) with each scaled matrix
    written as its base, and the terms on one matrix (the same object) joined:
    coefficients added, or for ``(c, A, x)`` triples ``A (c x + c' x')``."""
    out = []
    for c, m, *x in terms:
        if isinstance(m, ScaledBlockDiagonal):
            c, m = c * m.factor, m.base
        for k, (c2, m2, *x2) in enumerate(out):
            if m2 is m:
                out[k] = (1.0, m, c2 * x2[0] + c * x[0]) if x else (c2 + c, m)
                break
        else:
            out.append((c, m, *x))
    return out


def applied(terms, start: np.ndarray | None = None) -> np.ndarray:
    """``start + sum c_k A_k x_k`` of ``terms = ((c_0, A_0, x_0), ...)``, summed left to
    right.

    On :class:`BlockDiagonal` matrices the terms on one matrix (or a
    :class:`ScaledBlockDiagonal` of it) are applied in one product: each product is a pass
    over the blocks in memory (on 1000 strands of 8 disks, 0.35 ms). Sparse matrices as
    written: ``((start + c_0 (A_0 x_0)) + c_1 (A_1 x_1)) + ...``; on blocks ``start`` is
    added to the sum of the joined products.
    """
    blocks = all(isinstance(m, BlockDiagonal) for _, m, _ in terms)
    total = None if blocks else start
    for c, m, x in _joined(terms) if blocks else terms:
        term = m @ x if c == 1.0 else c * (m @ x)
        total = term if total is None else total + term
    return total if not blocks or start is None else start + total


class BlockDiagonal:
    """``block_diag(B_0, ..., B_{S-1})`` stored as an array of shape (S, n, n).

    Parameters
    ----------
    blocks : ndarray, shape (S, n, n)
    """

    __array_ufunc__ = None  # numpy defers to the reflected operators

    def __init__(self, blocks: np.ndarray):
        self.blocks = blocks

    @property
    def shape(self) -> tuple[int, int]:
        s, n, m = self.blocks.shape
        return s * n, s * m

    def __matmul__(self, x):
        s, n, m = self.blocks.shape
        x = np.asarray(x)
        return np.matmul(self.blocks, x.reshape(s, m, 1)).reshape(s * n)

    def __add__(self, other) -> BlockDiagonal:
        return BlockDiagonal(self.blocks + other.blocks)

    def __sub__(self, other) -> BlockDiagonal:
        return BlockDiagonal(self.blocks - other.blocks)

    def __mul__(self, scalar) -> BlockDiagonal:
        return BlockDiagonal(self.blocks * float(scalar))

    __rmul__ = __mul__

    def tocsr(self) -> sp.csr_array:
        return sp.csr_array(sp.block_diag(list(self.blocks), format="csr"))

    def toarray(self) -> np.ndarray:
        return self.tocsr().toarray()

    def solve(self, b: np.ndarray) -> np.ndarray:
        """``A^{-1} b`` block by block (LU with partial pivoting), shape (S n,).

        A non-finite right-hand side gives a non-finite solution, returned as it is (the
        caller's state checks name it); a matrix with non-finite entries is an error.

        Raises
        ------
        SimulationError
            If a block is singular or not finite, naming the first one.
        """
        s, n, _ = self.blocks.shape
        if numba is None or self.blocks.dtype != np.float64:
            return self._solve_lapack(b)
        # LAPACK's batched solve takes a Python-level loop over the blocks: compiled LU on
        # numba's threads is 3x faster on 1000 blocks of 12 x 12 (the same factorisation,
        # to round-off; tests/assembly/test_kernels.py holds them together)
        lu, x = self.blocks.copy(), np.array(b, dtype=float).reshape(s, n)
        flags = np.empty(s, dtype=np.int8)
        run_parallel(_lu_serial, _lu_parallel, s, FUSED_FROM // n + 1, lu, x, flags)
        if flags.any():
            for flag, what in ((2, "has non-finite entries"), (1, "is singular")):
                if np.any(flags == flag):
                    raise self._error(int(np.flatnonzero(flags == flag)[0]), what)
        return x.reshape(s * n)

    def _solve_lapack(self, b: np.ndarray) -> np.ndarray:
        """:meth:`solve` by numpy's (LAPACK's) batched solve."""
        s, n, _ = self.blocks.shape
        finite = np.isfinite(self.blocks).all(axis=(1, 2))
        if not finite.all():
            raise self._error(int(np.flatnonzero(~finite)[0]), "has non-finite entries")
        try:
            x = np.linalg.solve(self.blocks, np.asarray(b).reshape(s, n, 1))
        except np.linalg.LinAlgError:
            raise self._error(_first_singular(self.blocks), "is singular") from None
        return x.reshape(s * n)

    def _error(self, block: int, what: str) -> SimulationError:
        s, n, _ = self.blocks.shape
        where = f" (block {block} of {s})" if s > 1 else ""
        return SimulationError(
            f"the {s * n} x {s * n} system of the step {what}{where}; is the mass density "
            "zero somewhere, or do the constraints leave a coordinate that no term acts on?"
        )


class ScaledBlockDiagonal(BlockDiagonal):
    """``factor * base`` for a :class:`BlockDiagonal` ``base``, its blocks computed only
    when read: the damping matrix ``D = (gamma / mu) M`` of proportional damping, which a
    step then neither writes nor reads (its products are ``factor * (base @ x)``, and
    :func:`combination` and :func:`applied` fold it into the base's own term).

    Parameters
    ----------
    base : BlockDiagonal
    factor : float
    """

    def __init__(self, base: BlockDiagonal, factor: float):
        self.base, self.factor = base, float(factor)
        self._blocks = None

    @property
    def blocks(self) -> np.ndarray:
        if self._blocks is None:
            self._blocks = self.base.blocks * self.factor
        return self._blocks

    @property
    def shape(self) -> tuple[int, int]:
        return self.base.shape

    def __matmul__(self, x):
        return self.factor * (self.base @ x)


class Combination(BlockDiagonal):
    """``sum c_k A_k`` of block-diagonal matrices (:func:`combination`), its blocks summed
    when first read; its products are the terms' (:func:`applied`).

    Parameters
    ----------
    terms : sequence of (float, BlockDiagonal)
    """

    def __init__(self, terms):
        self.terms = [(float(c), m) for c, m in _joined(terms)]
        self._blocks = None

    @property
    def blocks(self) -> np.ndarray:
        if self._blocks is None:
            self._blocks = _summed(self.terms)
        return self._blocks

    @property
    def shape(self) -> tuple[int, int]:
        return self.terms[0][1].shape

    def __matmul__(self, x):
        if self._blocks is not None:
            return super().__matmul__(x)
        return applied([(c, m, x) for c, m in self.terms])


def inner(a: np.ndarray, b: np.ndarray) -> float:
    """``a . b`` of two vectors of shape (n,), without BLAS.

    OpenBLAS runs a dot product of more than 10,000 entries (a batch of more than 416
    strands of 8 disks) on its threads, which then spin for a while after the call, on the
    cores where the compiled kernels' threads run next: measured 1.8x on the step of 1000
    strands. There einsum's own loop, which starts no thread, takes it (below, ``@`` is
    faster by a microsecond a call).
    """
    a, b = np.asarray(a).ravel(), np.asarray(b).ravel()
    return float(a @ b) if a.size <= 10_000 else float(np.einsum("i,i->", a, b))


def _selection(G: np.ndarray) -> np.ndarray | None:
    """The coordinates every ``G_s`` (n, f) selects, in order, if each of them is the same
    matrix of zeros and ones with a single one in every column and at most one in every
    row; else None."""
    first = G[0]
    if not np.all((first == 0.0) | (first == 1.0)):
        return None
    if not (np.all(first.sum(axis=0) == 1.0) and np.all(first.sum(axis=1) <= 1.0)):
        return None
    if not np.all(G == first):
        return None
    return np.argmax(first, axis=0)


def _first_singular(blocks: np.ndarray) -> int:
    """The first block whose LU fails (blocks are finite here)."""
    for i, block in enumerate(blocks):
        try:
            np.linalg.solve(block, np.ones(block.shape[0]))
        except np.linalg.LinAlgError:
            return i
    return 0


class BatchedReduction(ReductionProtocol):
    """``p = G q + q0`` with one dense ``G_s`` (n, f) per strand, all of the same size.

    The methods used by the time steppers, with the meaning of
    :class:`ddbsc.dynamics.constraints.Reduction`'s, on :class:`BlockDiagonal` matrices.
    """

    def __init__(self, G: np.ndarray, q0: np.ndarray, driven=()):
        self.G = G  # (S, n, f)
        self.q0 = q0  # (S n,)
        self._GT = np.ascontiguousarray(G.transpose(0, 2, 1))
        self.driven = list(driven)  # (indices, values(t)) of coordinates on a path
        #: The free coordinates (f,) where every G_s only selects them (coordinate fixes
        #: alone, the same in every strand): products with G are then gathers and
        #: scatters, the same numbers (a product by 1 and sums of zeros are exact).
        self._free = _selection(G)

    @classmethod
    def from_parts(cls, parts) -> BatchedReduction | None:
        """From per-strand reductions, or None if their reduced sizes differ."""
        if len({(r.n, r.free) for r in parts}) != 1:
            return None
        G = np.stack([r.G.toarray() for r in parts])
        offsets = np.cumsum([0] + [r.n for r in parts])[:-1]
        driven = [(c + o, v) for r, o in zip(parts, offsets, strict=True) for c, v in r.driven]
        return cls(G, np.concatenate([r.q0 for r in parts]), driven)

    def reduce_matrix(self, A: BlockDiagonal) -> BlockDiagonal:
        if self._free is not None:
            free = self._free
            return BlockDiagonal(A.blocks[:, free[:, None], free[None, :]])
        return BlockDiagonal(np.matmul(self._GT, np.matmul(A.blocks, self.G)))

    def reduce_system(self, A: BlockDiagonal, b: np.ndarray) -> tuple[BlockDiagonal, np.ndarray]:
        """``(G^T A G, G^T (b - A q0))``, as :meth:`reduce_matrix` and :meth:`reduce_vector`
        give them; where G only selects, one gathering pass on numba's threads, and for a
        :class:`Combination` not yet summed, that pass sums the entries it gathers (the
        whole sum is never written: on 1000 strands of 8 disks 1.6 ms a step less)."""
        if self._free is None or numba is None:
            return self.reduce_matrix(A), self.reduce_vector(b - A @ self.q0)
        s, f = self.G.shape[0], self._free.size
        out_a, out_b = np.empty((s, f, f)), np.empty((s, f))
        b = np.asarray(b, dtype=float)
        if isinstance(A, Combination) and A._blocks is None and 2 <= len(A.terms) <= 3:
            (c0, x), (c1, y), *last = A.terms
            c2, z = (last[0][0], last[0][1].blocks) if last else (0.0, np.empty((0, 0, 0)))
            coefs = np.array([c0, c1, c2])
            args = (out_a, out_b, coefs, x.blocks, y.blocks, z, b, self.q0, self._free)
            run_parallel(_sum_serial, _sum_parallel, s, FUSED_FROM, *args)
        else:
            args = (out_a, out_b, A.blocks, b - A @ self.q0, self._free)
            run_parallel(_gather_serial, _gather_parallel, s, FUSED_FROM, *args)
        return BlockDiagonal(out_a), out_b.ravel()

    def reduce_vector(self, f: np.ndarray) -> np.ndarray:
        s, n, _ = self.G.shape
        if self._free is not None:
            return np.asarray(f).reshape(s, n)[:, self._free].ravel()
        return np.matmul(self._GT, np.asarray(f).reshape(s, n, 1)).ravel()

    def expand(self, q: np.ndarray) -> np.ndarray:
        return self.expand_velocity(q) + self.q0

    def expand_velocity(self, qdot: np.ndarray) -> np.ndarray:
        """``G qdot``: an increment or velocity in full coordinates."""
        s, n, f = self.G.shape
        if self._free is not None:
            out = np.zeros((s, n))
            out[:, self._free] = np.asarray(qdot).reshape(s, f)
            return out.ravel()
        return np.matmul(self.G, np.asarray(qdot).reshape(s, f, 1)).ravel()
