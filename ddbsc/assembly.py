"""Finite-difference assembly of the mass, damping and stiffness matrices (section 6.1).

J is evaluated analytically at the nodes of a uniform grid over ``[u_min, u_max] x [-1, 1]``;
its derivatives ``J_u, J_v, J_uu, J_uv, J_vv`` are central differences inside and
second-order one-sided differences on the boundary, with the *correct* mixed stencil
(``shared/notes/math.md``, erratum 1), and the integrals use trapezoid weights on the nodes,
which keeps the scheme second order.

Local support does the work: at a node only ``degree + 1`` disks are active, so each node
contributes one small dense block over a window of disks, and the blocks are summed into a
sparse matrix whose pattern is computed once per (knot vector, grid).

Two kinds of grid are supported. The finite-difference grids above (:meth:`Grid.uniform`,
:meth:`Grid.knot_aligned`) are the paper's scheme. :meth:`Grid.gauss`, the default, puts
Gauss-Legendre points in every knot span and takes the derivatives of J exactly, by
second-order jets (:mod:`ddbsc.jets`): on the strands of the scale benchmark its 80 points
reach a K error of 6e-6 against the exact-integrand reference where the finite-difference
default's 1785 nodes reach 3e-3 (``ddbsc validate`` reports both).

Notes
-----
Since ``J = A0 N_i(u) + A1 N_i'(u)`` per disk (``curve.jacobian_coefficients``), a
difference in v acts on the coefficients ``A0, A1`` only, and a difference in u mixes the
neighbouring nodes' basis values, which are fixed for the whole simulation. Both are
precomputed by :class:`AssemblyPlan`.
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import kernels
from .batched import BlockDiagonal
from .bspline import basis_derivatives, find_span
from .curve import (
    DiskBSpline,
    _coefficient_entries,
    jacobian_coefficients,
    local_jacobian,
    region_point,
)
from .errors import CurveError, ParameterError
from .jets import INDEX, Jet
from .material import DENSITIES, Material

#: Minimum u-intervals over the domain, and the nodes along v, of :func:`finite_difference_grid`.
MIN_INTERVALS, DEFAULT_NV = 80, 21
#: Minimum u-intervals per knot span of :func:`finite_difference_grid`.
NODES_PER_SPAN = 8
#: Gauss points per knot span along u, and across v, of :func:`default_grid` (at least).
GAUSS_U, GAUSS_V = 4, 4
#: Gauss points along the whole domain of :func:`default_grid` (at least).
GAUSS_TOTAL = 20
#: Gauss points per radian that the skeleton's tangent turns within a knot span, and the
#: most points per span that this asks for, in :func:`default_grid`.
GAUSS_PER_RADIAN, GAUSS_MAX_U = 4, 16
#: (largest |r'|/|c'| of the curve, Gauss points across v) of :func:`default_grid`.
GAUSS_V_STEPS = ((0.5, GAUSS_V), (0.75, 6), (np.inf, 8))
#: Most coordinates a strand may have for its matrices to be kept as dense blocks too.
DENSE_MAX = 96


def default_grid(curve) -> Grid:
    """Default grid: :meth:`Grid.gauss` with the derivatives of J exact.

    ``curve`` is a DiskBSpline, or a sequence of them on one knot vector (a batch of
    strands), which then gets the largest of their rules.

    Along u, ``max(4, ceil(20 / spans), min(16, ceil(4 turn)))`` points per knot span, where
    ``turn`` (:func:`span_turning`) bounds the angle in radians that the skeleton's tangent
    turns within one span (a curve of few spans, or one that turns fast, bends more within
    each); across v, 4 points, or 6 and 8 for fat curves whose largest ``|r'| / |c'|``
    passes 0.5 and 0.75 (the integrand's branch points ``v = +-|c'|/|r'|`` then come close to
    ``v = +-1``). A simulation keeps the grid of its initial curve. The errors of this rule
    against the exact-integrand reference, beside the finite-difference default's, are in
    the validation report (``ddbsc validate``).
    """
    curves = (curve,) if isinstance(curve, DiskBSpline) else tuple(curve)
    n_spans = np.unique(curves[0].knots).size - 1
    turn = max(span_turning(c) for c in curves)
    turning = min(GAUSS_MAX_U, math.ceil(GAUSS_PER_RADIAN * turn))
    per_span = max(GAUSS_U, -(-GAUSS_TOTAL // n_spans), turning)
    ratio = max(envelope_ratio(c) for c in curves)
    nv = next(n for bound, n in GAUSS_V_STEPS if ratio < bound)
    return Grid.gauss(curves[0].knots, per_span, nv)


def span_turning(curve: DiskBSpline) -> float:
    """Largest ``max |c' x c''| / |c'|^2`` over a knot span times the span's length.

    An upper bound of the angle (radians) the tangent turns within one span, sampled at the
    nodes of :func:`finite_difference_grid`.
    """
    grid = finite_difference_grid(curve)
    d1, d2 = curve.skeleton(grid.u, 1), curve.skeleton(grid.u, 2)
    rate = np.abs(d1[:, 0] * d2[:, 1] - d1[:, 1] * d2[:, 0]) / np.sum(d1 * d1, axis=1)
    out = 0.0
    for start, stop in grid.runs:
        out = max(out, float(rate[start:stop].max()) * (grid.u[stop - 1] - grid.u[start]))
    return out


def envelope_ratio(curve: DiskBSpline) -> float:
    """Largest ``|r'| / |c'|`` at the nodes of :func:`finite_difference_grid` (< 1)."""
    u = finite_difference_grid(curve).u
    dc, dr = curve.skeleton(u, 1), curve.radius(u, 1)
    return float(np.max(np.abs(dr) / np.hypot(dc[:, 0], dc[:, 1])))


def finite_difference_grid(curve: DiskBSpline) -> Grid:
    """The paper's scheme at a matching resolution: knot-aligned, ``max(8, ceil(80 / spans))``
    intervals per span, 21 nodes in v.
    """
    n_spans = np.unique(curve.knots).size - 1
    per_span = max(NODES_PER_SPAN, -(-MIN_INTERVALS // n_spans))
    return Grid.knot_aligned(curve.knots, per_span, DEFAULT_NV)


def difference_stencil(n: int, h: float, order: int):
    """Finite-difference stencil for the ``order``-th derivative on ``n`` uniform nodes.

    Central differences inside; second-order one-sided differences at the two ends.

    Returns
    -------
    offsets : ndarray of int, shape (n, 4)
        Node offsets of the stencil of each node (unused slots carry coefficient 0).
    coef : ndarray, shape (n, 4)
    """
    if order not in (0, 1, 2):
        raise ParameterError(f"order must be 0, 1 or 2, got {order}")
    if n < 4:
        raise ParameterError(f"difference stencils need at least 4 nodes, got {n}")
    # Every order uses the same nodes, so that one window of disks serves all of them.
    offsets = np.tile(np.array([-1, 0, 1, 0]), (n, 1))  # the last slot is unused inside
    offsets[0], offsets[-1] = [0, 1, 2, 3], [0, -1, -2, -3]
    inner, end = {
        0: ([0.0, 1.0, 0.0, 0.0], [1.0, 0.0, 0.0, 0.0]),
        1: ([-0.5, 0.0, 0.5, 0.0], [-1.5, 2.0, -0.5, 0.0]),
        2: ([1.0, -2.0, 1.0, 0.0], [2.0, -5.0, 4.0, -1.0]),
    }[order]
    coef = np.tile(np.array(inner), (n, 1))
    coef[0] = end
    coef[-1] = np.array(end) * (-1) ** order
    return offsets, coef / h**order


def difference_matrix(n: int, h: float, order: int) -> np.ndarray:
    """Dense ``(n, n)`` matrix of :func:`difference_stencil`."""
    offsets, coef = difference_stencil(n, h, order)
    out = np.zeros((n, n))
    rows = np.repeat(np.arange(n), 4)
    cols = np.clip((np.arange(n)[:, None] + offsets).ravel(), 0, n - 1)
    np.add.at(out, (rows, cols), coef.ravel())
    return out


def trapezoid_weights(n: int, h: float) -> np.ndarray:
    """Trapezoid weights on ``n`` uniform nodes of spacing ``h``, shape (n,)."""
    w = np.full(n, h)
    w[[0, -1]] = 0.5 * h
    return w


@dataclass(frozen=True)
class Grid:
    """Nodes or quadrature points over the parameter rectangle, with their weights.

    Three kinds are built. :meth:`gauss` (the default through :func:`default_grid`):
    Gauss-Legendre points in every knot span and across v, where J's derivatives are
    taken exactly. Two finite-difference grids, uniform along v: :meth:`uniform`, one run
    over the whole domain (section 6.1 as printed), and :meth:`knot_aligned`, one uniform
    run per knot span whose end nodes sit on the knots. At an interior knot the latter has
    two nodes, one for each side's polynomial piece: J_uu of a cubic jumps there, and
    treating the sides apart keeps the bending term second order (across a jump, the
    uniform grid's trapezoid sum is only first order).

    Attributes
    ----------
    u : ndarray, shape (nu,)
    v : ndarray, shape (nv,)
    weights : ndarray, shape (nu, nv)
        Tensor-product weights: trapezoid (per run along u) or Gauss-Legendre.
    runs : tuple of (int, int)
        ``(start, stop)`` node ranges of the uniform runs along u; differences along u
        stay inside a run.
    spans : ndarray of int, shape (nu,), or None
        Knot span whose polynomial piece is evaluated at each node (None: the span that
        contains the node, right-continuous at knots).
    exact : bool
        True for :meth:`gauss`: the derivatives of J are exact, not differences (``runs``
        is empty).
    """

    u: np.ndarray
    v: np.ndarray
    weights: np.ndarray
    runs: tuple[tuple[int, int], ...]
    spans: np.ndarray | None = None
    exact: bool = False

    @classmethod
    def uniform(cls, domain: tuple[float, float], nu: int, nv: int) -> Grid:
        """Uniform ``nu x nv`` nodes over ``domain x [-1, 1]``."""
        _check_counts(nu, nv)
        u = np.linspace(domain[0], domain[1], int(nu))
        return cls(
            u,
            *_v_nodes_and_weights(nv, trapezoid_weights(u.size, u[1] - u[0])),
            runs=((0, u.size),),
        )

    @classmethod
    def knot_aligned(cls, knots: np.ndarray, per_span: int, nv: int) -> Grid:
        """``per_span`` uniform intervals in every nonempty knot span, ``nv`` nodes in v."""
        _check_counts(per_span + 1, nv)
        knots = np.asarray(knots, dtype=float)
        breaks = np.unique(knots)
        u, wu, spans, runs = [], [], [], []
        for a, b in zip(breaks[:-1], breaks[1:], strict=True):
            nodes = np.linspace(a, b, int(per_span) + 1)
            runs.append((sum(x.size for x in u), sum(x.size for x in u) + nodes.size))
            u.append(nodes)
            wu.append(trapezoid_weights(nodes.size, nodes[1] - nodes[0]))
            spans.append(np.full(nodes.size, np.searchsorted(knots, a, side="right") - 1))
        return cls(
            np.concatenate(u),
            *_v_nodes_and_weights(nv, np.concatenate(wu)),
            runs=tuple(runs),
            spans=np.concatenate(spans),
        )

    @classmethod
    def gauss(cls, knots: np.ndarray, per_span: int = GAUSS_U, nv: int = GAUSS_V) -> Grid:
        """Gauss-Legendre points: ``per_span`` in every nonempty knot span, ``nv`` across v.

        The rule with n points is exact for polynomials of degree 2n - 1 per direction;
        the derivatives of J are taken exactly at the points (:mod:`ddbsc.jets`).
        """
        for label, n in (("per_span", per_span), ("nv", nv)):
            number = isinstance(n, numbers.Real) and not isinstance(n, bool)
            if not (number and 2 <= n <= MAX_GAUSS and int(n) == n):
                raise ParameterError(
                    f"a Gauss grid needs 2 to {MAX_GAUSS} points per direction, got {label} = {n!r}"
                )
        knots = np.asarray(knots, dtype=float)
        breaks = np.unique(knots)
        a, half = breaks[:-1, None], 0.5 * np.diff(breaks)[:, None]
        x, w = np.polynomial.legendre.leggauss(int(per_span))
        xv, wv = np.polynomial.legendre.leggauss(int(nv))
        spans = np.searchsorted(knots, breaks[:-1], side="right") - 1
        return cls(
            (a + half * (1.0 + x)).ravel(),
            xv,
            np.outer((half * w).ravel(), wv),
            runs=(),
            spans=np.repeat(spans, int(per_span)),
            exact=True,
        )

    @property
    def shape(self) -> tuple[int, int]:
        return self.u.size, self.v.size

    @property
    def du(self) -> float:
        """Node spacing along u of the first run (finite-difference grids)."""
        return float(self.u[1] - self.u[0])

    @property
    def dv(self) -> float:
        return float(self.v[1] - self.v[0])


#: Most Gauss points per direction of :meth:`Grid.gauss` (a 64-point rule is exact to degree 127).
MAX_GAUSS = 64


def _check_counts(nu, nv) -> None:
    if int(nu) != nu or int(nv) != nv or nu < 5 or nv < 5:
        raise ParameterError(
            "the grid needs at least 5 nodes along u (in each knot span for a knot-aligned "
            f"grid) and 5 along v for its difference stencils, got ({nu}, {nv})"
        )


def _v_nodes_and_weights(nv: int, wu: np.ndarray):
    v = np.linspace(-1.0, 1.0, int(nv))
    return v, np.outer(wu, trapezoid_weights(v.size, v[1] - v[0]))


# (u-derivative order, v-derivative order, density) of the stiffness terms of eq. (17).
STIFFNESS_TERMS = (
    (1, 0, "alpha11"),
    (0, 1, "alpha22"),
    (2, 0, "beta11"),
    (1, 1, "beta12"),
    (0, 2, "beta22"),
)


class AssemblyPlan:
    """Everything about an assembly that does not depend on the control disks.

    Built once per (knot vector, degree, grid, material) and reused at every time step.
    A plan may serve a batch of ``strands`` curves that share the basis and the material:
    their coordinates are stacked as ``p = [p_0, p_1, ...]`` (shape (S 3N,)) and their
    matrices form one block-diagonal system, assembled by the same vectorised kernels.

    Parameters
    ----------
    curve : DiskBSpline
        Supplies the knot vector and degree, and the shape that :func:`default_grid` (and
        the envelope check's nodes) are chosen for.
    material : Material
    grid : (int, int) or Grid, optional
        Default :func:`default_grid`.
    strands : int, default 1
        Number of curves assembled together.
    kernel : {"auto", "numba", "numpy"}, default "auto"
        Kernel of a Gauss grid's matrices: the compiled one of :mod:`ddbsc.kernels`
        ("auto" takes it when numba is installed) or the numpy reference.
    """

    #: Upper bound on the floats of one strand chunk's temporaries (about 64 MB).
    CHUNK_FLOATS = 8_000_000

    def __init__(
        self,
        curve: DiskBSpline,
        material: Material,
        grid=None,
        strands: int = 1,
        kernel: str = "auto",
    ):
        if kernel not in ("auto", "numba", "numpy"):
            raise ParameterError(f"kernel must be 'auto', 'numba' or 'numpy', got {kernel!r}")
        if kernel == "numba" and not kernels.AVAILABLE:
            raise ParameterError("kernel='numba' needs numba: pip install numba")
        if grid is None:
            grid = default_grid(curve)
        if not isinstance(grid, Grid):
            nu, nv = grid
            grid = Grid.uniform(curve.domain, nu, nv)
        _check_grid_knots(grid, curve.knots)
        self.grid = grid
        self.degree = k = curve.degree
        self.knots = curve.knots
        self.n_disks = n = curve.n_disks
        self.strands = int(strands)
        self.material = material
        nu, nv = grid.shape
        span, ders = basis_derivatives(curve.knots, k, grid.u, 3 if grid.exact else 1, grid.spans)
        self.first = span - k  # (nu,) first active disk at each node
        self.basis = np.ascontiguousarray(ders[:, :2])  # (nu, 2, k + 1)

        uu, vv = np.meshgrid(grid.u, grid.v, indexing="ij")
        self.densities = {
            name: np.broadcast_to(material.density(name, uu, vv), (nu, nv)) * grid.weights
            for name in DENSITIES
        }
        self._roots = {name: np.sqrt(w)[:, :, None, None] for name, w in self.densities.items()}
        self._terms = [t for t in STIFFNESS_TERMS if not material.is_zero(t[2])]
        # Uniform damping proportional to uniform mass: D = (gamma / mu) M, one product less.
        mu, gamma = material.mu, material.gamma
        scalars = isinstance(mu, float) and isinstance(gamma, float)
        self._damping_ratio = gamma / mu if scalars and mu > 0 else None
        if material.is_zero("gamma"):
            self._damping_ratio = 0.0

        if grid.exact:
            # One dense block per knot span: every point of a span has the same disks.
            self._per_cell = int(np.count_nonzero(grid.spans == grid.spans[0]))
            self._ders = ders  # (nu, 4, k + 1): derivatives 0..3 of the active disks' basis
            width, lo = k + 1, self.first[:: self._per_cell]
            # The envelope is checked as densely as on the finite-difference default.
            self._check_u = np.union1d(grid.u, finite_difference_grid(curve).u)
        else:
            self._per_cell = 1
            lo, width = self._init_differences(grid, ders, nv)
            self._check_u = grid.u
        self.window, self.lo = width, lo
        self.kernel = "numpy"
        self._uniform = {}  # weighted uniform force fields, see _weighted
        if grid.exact and kernel != "numpy" and kernels.AVAILABLE:
            self.kernel = "numba"
            self._terms_array = np.array([t[:2] for t in self._terms], dtype=np.int64)
            self._terms_array = self._terms_array.reshape(-1, 2)
            self._w_terms = np.array([self.densities[t[2]] for t in self._terms]).reshape(
                (-1,) + grid.shape
            )
            self._w_mu = np.ascontiguousarray(self.densities["mu"])
            self._w_gamma = np.ascontiguousarray(
                np.zeros((0, nv)) if self._damping_ratio is not None else self.densities["gamma"]
            )
        _, check_ders = basis_derivatives(curve.knots, k, self._check_u, 1)
        self._check_basis = (check_ders, find_span(curve.knots, k, self._check_u) - k)
        self._check_dbasis = np.ascontiguousarray(check_ders[:, 1])
        # The pattern of one strand; a batch's matrix is block-diagonal, so strand s owns
        # the data slice [s nnz, (s + 1) nnz) of the CSR arrays.
        self._pattern = _sparsity(3 * n, 3 * lo, 3 * width)
        self._indices, self._indptr = _block_diagonal(self._pattern, self.strands)
        inverse, flat = self._pattern[2], self._pattern[4]
        if grid.exact:  # the exact kernels order a block's columns (coordinate, disk)
            order = np.arange(3 * width).reshape(width, 3).T.ravel()
            inverse = inverse.reshape(-1, 3 * width, 3 * width)[:, order[:, None], order]
            flat = flat.reshape(-1, 3 * width, 3 * width)[:, order[:, None], order]
        self._scatter, self._dense_scatter = inverse.ravel(), flat.ravel()
        self._csr_keys = np.unique(self._pattern[4])  # flat positions, in CSR order
        #: True if the matrices are also kept as dense per-strand blocks (the fast path).
        self.dense = bool(grid.exact and 3 * n <= DENSE_MAX)
        per_strand = nu * nv * 2 * 3 * width * (40 if grid.exact else 4)
        self.chunk = max(1, min(self.strands, self.CHUNK_FLOATS // per_strand))

    def _init_differences(self, grid: Grid, ders: np.ndarray, nv: int):
        """Stencils of the finite-difference kernels; returns the node windows (lo, width)."""
        k, n, nu = self.degree, self.n_disks, grid.shape[0]
        # One window of disks per node, wide enough for every u-stencil at that node.
        stencil_nodes, coefs = _run_stencils(grid)
        firsts = self.first[stencil_nodes]
        width = int((firsts.max(1) - firsts.min(1)).max()) + k + 1
        lo = np.minimum(firsts.min(1), n - width)
        self.stencil_nodes = stencil_nodes

        # Basis values of the window's disks at the stencil nodes, times the coefficients.
        pos = firsts - lo[:, None]  # (nu, 4) offset of each stencil node's first disk
        b = np.zeros((nu, 4, 2, width))
        rows = np.arange(nu)[:, None, None]
        cols = pos[:, :, None] + np.arange(k + 1)
        for d in (0, 1):
            b[rows, np.arange(4)[None, :, None], d, cols] = ders[stencil_nodes][:, :, d, :]
        # (nu, W, 8): column 2 t + d multiplies the d-th coefficient at stencil node t.
        self._ubasis = [
            (coef[:, :, None, None] * b).transpose(0, 3, 1, 2).reshape(nu, width, 8)
            for coef in coefs
        ]
        self._vdiff = [difference_matrix(nv, grid.dv, order) for order in (0, 1, 2)]
        return lo, width

    @property
    def size(self) -> int:
        """Number of coordinates of the whole batch, ``S 3N``."""
        return 3 * self.n_disks * self.strands

    def chunks(self):
        """Slices of strands processed together, bounding the kernels' temporaries."""
        return [
            slice(i, min(i + self.chunk, self.strands)) for i in range(0, self.strands, self.chunk)
        ]

    def _csr_data(self, blocks: np.ndarray) -> np.ndarray:
        """CSR data of the blocks (S_chunk, cells, m, m) of a chunk of strands."""
        nnz = self._pattern[3]
        count = blocks.shape[0]
        index = (self._scatter[None, :] + nnz * np.arange(count)[:, None]).ravel()
        return np.bincount(index, weights=blocks.ravel(), minlength=count * nnz)

    def _csr(self, data: np.ndarray) -> sp.csr_array:
        return sp.csr_array((data, self._indices, self._indptr), shape=(self.size, self.size))

    # -- per-step kernels: leading axis = strands -----------------------------------------
    def local_disks(self, p: np.ndarray) -> np.ndarray:
        """Active disks at each node, shape (S, nu, degree + 1, 3)."""
        disks = np.asarray(p).reshape(-1, self.n_disks, 3)
        return disks[:, self.first[:, None] + np.arange(self.degree + 1)]

    def fields(self, p: np.ndarray):
        """``c, c', r, r'`` at the u-nodes, shapes (S, nu, 2), (S, nu, 2), (S, nu), (S, nu)."""
        d = np.matmul(self.basis, self.local_disks(p))
        return d[..., 0, :2], d[..., 1, :2], d[..., 0, 2], d[..., 1, 2]

    def check(self, p: np.ndarray) -> None:
        """Raise :class:`CurveError` if the envelope is lost at a grid node.

        On a Gauss grid the nodes of :func:`finite_difference_grid` are checked too.
        """
        basis, first = self._check_basis
        disks = np.asarray(p, dtype=float).reshape(-1, self.n_disks, 3)
        if self.kernel == "numba":
            dbasis = self._check_dbasis
            found = kernels.tangent_and_radius_rate(np.ascontiguousarray(disks), first, dbasis)
            speed, dr, first_bad = found
            if first_bad < 0:
                return
        else:
            local = disks[:, first[:, None] + np.arange(self.degree + 1)]
            d = np.matmul(basis, local)
            dc, dr = d[..., 1, :2], d[..., 1, 2]
            speed = np.hypot(dc[..., 0], dc[..., 1])
        bad = np.argwhere(~(np.abs(dr) < speed))
        if bad.size:
            s, i = bad[0]
            strand = f"strand {s}: " if self.strands > 1 else ""
            raise CurveError(
                f"{strand}the envelope does not exist at u = {self._check_u[i]:.6g}: "
                f"|r'| = {abs(dr[s, i]):.6g} >= |c'| = {speed[s, i]:.6g}"
            )

    def coefficients(self, p: np.ndarray):
        """Jacobian coefficients ``A0, A1`` at every node, each shape (S, nu, nv, 2, 3)."""
        _, dc, r, dr = self.fields(p)
        v = self.grid.v
        return jacobian_coefficients(dc[:, :, None, :], r[..., None], dr[..., None], v)

    def v_derivative(self, a: np.ndarray, order: int) -> np.ndarray:
        """Difference of node coefficients along v; shape (S, nu, nv, 2, 3) kept."""
        if order == 0:
            return a
        s, nu, nv = a.shape[:3]
        return np.matmul(self._vdiff[order], a.reshape(s, nu, nv, 6)).reshape(a.shape)

    def windowed(self, a0, a1, u_order: int) -> np.ndarray:
        """A u-difference of J on each node's window of disks, shape (S, nu, nv, 2, 3 W).

        ``a0, a1`` are the node coefficients, already differenced along v if wanted.
        """
        s, nu, nv = a0.shape[:3]
        stencil = np.stack([a0, a1], axis=2)[:, self.stencil_nodes]  # (S, nu, 4, 2, nv, 2, 3)
        out = np.matmul(self._ubasis[u_order], stencil.reshape(s, nu, 8, nv * 6))
        out = out.reshape(s, nu, self.window, nv, 2, 3).transpose(0, 1, 3, 4, 2, 5)
        return out.reshape(s, nu, nv, 2, 3 * self.window)

    def _gram(self, blocks: np.ndarray, name: str) -> np.ndarray:
        """``sum_v w J^T J`` per node: (S, nu, nv, 2, m) -> (S, nu, m, m)."""
        x = blocks * self._roots[name]
        x = x.reshape(x.shape[:2] + (-1, x.shape[-1]))
        return np.matmul(x.transpose(0, 1, 3, 2), x)

    def _local_matrices(self, a0, a1):
        """Node blocks of M, D and K for one chunk of strands, each (S, nu, 3W, 3W)."""
        j0 = self.windowed(a0, a1, 0)
        m = self._gram(j0, "mu")
        d = m * self._damping_ratio if self._damping_ratio is not None else self._gram(j0, "gamma")
        k = np.zeros_like(m)
        dv = {}
        for u_order, v_order, name in self._terms:
            if v_order not in dv:
                dv[v_order] = (self.v_derivative(a0, v_order), self.v_derivative(a1, v_order))
            k += self._gram(self.windowed(*dv[v_order], u_order), name)
        return m, d, k

    def exact_coefficients(self, p: np.ndarray):
        """``A0, A1`` and their exact derivatives in (u, v) at every point.

        Returns
        -------
        A0, A1 : ndarray, shape (6, S, nu, nv, 2, 3)
            Derivative of order (a, b) at index ``jets.INDEX[(a, b)]``.
        """
        d = np.matmul(self._ders, self.local_disks(p))[:, :, None]
        dcx, dcy = (Jet(d[..., 1, i], d[..., 2, i], 0, d[..., 3, i]) for i in (0, 1))
        r = Jet(d[..., 0, 2], d[..., 1, 2], 0, d[..., 2, 2])
        dr = Jet(d[..., 1, 2], d[..., 2, 2], 0, d[..., 3, 2])
        ds_dr, ds_ddr, ds_ddc = _coefficient_entries(dcx, dcy, r, dr, Jet(self.grid.v, 0, 1.0))
        shape = (6,) + d.shape[:2] + (self.grid.v.size, 2, 3)
        a0, a1 = np.zeros(shape), np.empty(shape)
        a0[0, ..., 0, 0] = a0[0, ..., 1, 1] = 1.0
        for c in range(6):
            for i in range(2):
                a0[c, ..., i, 2] = ds_dr[i][c]
                a1[c, ..., i, 2] = ds_ddr[i][c]
                for k in range(2):
                    a1[c, ..., i, k] = ds_ddc[i][k][c]
        return a0, a1

    def _exact_rows(self, a0, a1, terms):
        """Weighted rows of J's exact derivatives by basis order, shape (S, nu, R, 3, 4).

        ``d^a/du^a d^b/dv^b J_j = sum_i N_j^(i) B_i`` with
        ``B_i = C(a, i) A0^(a-i, b) + C(a, i-1) A1^(a-i+1, b)``; row block t holds the
        ``B_i`` of ``terms[t] = (a, b, density)`` times the root of its weighted density.
        """
        s, nu, nv = a0.shape[1:4]
        x = np.zeros((s, nu, len(terms), nv, 2, 3, 4))
        for t, (a, b, name) in enumerate(terms):
            root = self._roots[name]
            for i in range(a + 2):
                part = 0
                if i <= a:
                    part = math.comb(a, i) * a0[INDEX[(a - i, b)]]
                if i >= 1:
                    part = part + math.comb(a, i - 1) * a1[INDEX[(a - i + 1, b)]]
                x[:, :, t, ..., i] = part * root
        return x.reshape(s, nu, -1, 3, 4)

    def _exact_gram(self, x: np.ndarray) -> np.ndarray:
        """Span blocks ``sum w J_t^T J_t`` of rows x (S, nu, R, 3, 4): (S, spans, m, m).

        Columns are ordered (coordinate, disk); ``_scatter`` maps them.
        """
        s, nu, rows = x.shape[:3]
        jac = np.matmul(x.reshape(s, nu, rows * 3, 4), self._ders)  # (S, nu, 3 R, k + 1)
        jac = jac.reshape(s, nu // self._per_cell, -1, 3 * (self.degree + 1))
        return np.matmul(jac.transpose(0, 1, 3, 2), jac)

    def _exact_matrices(self, p):
        """Span blocks of M, D and K for one chunk of strands at coordinates p."""
        a0, a1 = self.exact_coefficients(p)
        m = self._exact_gram(self._exact_rows(a0, a1, [(0, 0, "mu")]))
        if self._damping_ratio is not None:
            d = m * self._damping_ratio
        else:
            d = self._exact_gram(self._exact_rows(a0, a1, [(0, 0, "gamma")]))
        k = self._exact_gram(self._exact_rows(a0, a1, self._terms)) if self._terms else 0 * m
        return m, d, k

    def _compiled_matrices(self, p: np.ndarray, dense: bool = False):
        """:meth:`_exact_matrices` by the compiled kernel; p has shape (S_chunk, 3N).

        With ``dense`` the blocks are each strand's full matrices (3, S, 3N, 3N).
        """
        disks = np.ascontiguousarray(p.reshape(p.shape[0], self.n_disks, 3), dtype=float)
        blocks, coef = kernels.gauss_blocks(
            disks,
            self.first,
            self._ders,
            self.grid.v,
            self._w_mu,
            self._w_gamma,
            self._terms_array,
            self._w_terms,
            self._per_cell,
            dense,
        )
        if self._damping_ratio is not None:
            np.multiply(blocks[0], self._damping_ratio, out=blocks[1])
        return blocks, coef  # blocks: one array (3, S, spans, m, m), unpacks as M, D, K

    def exact_blocks(self, p: np.ndarray):
        """Span blocks of M, D and K on a Gauss grid, and the point coefficients.

        Returns
        -------
        blocks : sequence of 3 ndarrays, each shape (S, spans, m, m)
            Columns ordered (coordinate, disk), see ``_scatter``.
        coefficients : (A0, A1), each shape (S, nu, nv, 2, 3)
            From the compiled kernel one array of shape (2, S, nu, nv, 2, 3), which
            unpacks alike.
        """
        n = 3 * self.n_disks
        p = np.asarray(p).reshape(-1, n)
        if self.kernel == "numba":  # one pass: its temporaries are per point
            return self._compiled_matrices(p)
        parts = [self._exact_matrices(p[sl].ravel()) for sl in self.chunks()]
        blocks = [np.concatenate([part[i] for part in parts]) for i in range(3)]
        return blocks, self.coefficients(p.ravel())

    def sparse(self, blocks: np.ndarray) -> sp.csr_array:
        """The sparse (S 3N, S 3N) matrix of span blocks (S, spans, m, m)."""
        return self._csr(self._csr_data(blocks))

    def sparse_from_dense(self, dense: np.ndarray) -> sp.csr_array:
        """The sparse (S 3N, S 3N) matrix of per-strand matrices (S, 3N, 3N)."""
        return self._csr(dense.reshape(dense.shape[0], -1)[:, self._csr_keys].ravel())

    def block_diagonals(self, blocks) -> tuple[BlockDiagonal, ...]:
        """:meth:`block_diagonal` of several matrices' span blocks at once."""
        if self.kernel == "numba":
            stacked = blocks if isinstance(blocks, np.ndarray) else np.stack(blocks)
            dense = kernels.dense_blocks(stacked, self.lo, self.n_disks)
            return tuple(BlockDiagonal(d) for d in dense)
        return tuple(self.block_diagonal(b) for b in blocks)

    def block_diagonal(self, blocks: np.ndarray) -> BlockDiagonal:
        """The dense per-strand matrices (S, 3N, 3N) of span blocks (S, spans, m, m)."""
        if self.kernel == "numba":
            return BlockDiagonal(kernels.dense_blocks(blocks[None], self.lo, self.n_disks)[0])
        size = (3 * self.n_disks) ** 2
        count = blocks.shape[0]
        index = (self._dense_scatter[None, :] + size * np.arange(count)[:, None]).ravel()
        dense = np.bincount(index, weights=blocks.ravel(), minlength=count * size)
        return BlockDiagonal(dense.reshape(count, 3 * self.n_disks, 3 * self.n_disks))

    def matrices(self, p: np.ndarray):
        """Assemble ``M, D, K`` (sparse, (S 3N, S 3N)) at coordinates ``p`` (S 3N,).

        Returns the three matrices and the node coefficients ``(A0, A1)`` (see
        :meth:`exact_blocks`).
        """
        if self.grid.exact:
            blocks, coefficients = self.exact_blocks(p)
            m, d, k = (self.sparse(b) for b in blocks)
            return m, d, k, coefficients
        nnz = self._pattern[3]
        a0, a1 = self.coefficients(p)
        data = np.empty((3, self.strands * nnz))
        for sl in self.chunks():
            blocks = self._local_matrices(a0[sl], a1[sl])
            for out, b in zip(data, blocks, strict=True):
                out[sl.start * nnz : sl.stop * nnz] = self._csr_data(b)
        m, d, k = (self._csr(x) for x in data)
        return m, d, k, (a0, a1)

    def _to_disks(self, g0: np.ndarray, g1: np.ndarray) -> np.ndarray:
        """``sum_nodes N_j g0 + N_j' g1`` per disk coordinate: (S, nu, 3) twice -> (S 3N,)."""
        b = self.basis  # (nu, 2, k + 1)
        per = (
            b[None, :, 0, :, None] * g0[:, :, None, :] + b[None, :, 1, :, None] * g1[:, :, None, :]
        )
        disks = self.first[:, None] + np.arange(self.degree + 1)  # (nu, k + 1)
        count = g0.shape[0]
        cols = 3 * (self.n_disks * np.arange(count)[:, None, None] + disks)
        cols = cols[..., None] + np.arange(3)
        return np.bincount(cols.ravel(), weights=per.ravel(), minlength=3 * self.n_disks * count)

    def integrate_jt(self, coefficients, values: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``sum w J^T f`` over the nodes: a generalized vector of shape (S 3N,).

        Since ``J_j = A0 N_j + A1 N_j'`` for disk j, ``J^T f`` needs only ``A0^T f`` and
        ``A1^T f`` at each node, spread over the active disks by the basis values.

        Parameters
        ----------
        coefficients : (A0, A1), each ndarray of shape (S, nu, nv, 2, 3)
        values : ndarray, shape (S, nu, nv, 2) or (nu, nv, 2)
        weights : ndarray, shape (nu, nv)
        """
        a0, a1 = coefficients
        s, nu, nv = a0.shape[:3]
        if self.kernel == "numba" and isinstance(coefficients, np.ndarray):
            fw = self._weighted(values, weights, a0.shape[:-1])
            out = kernels.integrate_jt(coefficients, fw, self._ders, self.first, self.n_disks)
            return out.ravel()
        fw = (np.broadcast_to(values, a0.shape[:-1]) * weights[:, :, None]).reshape(s, nu, 1, -1)
        g0 = np.matmul(fw, a0.reshape(s, nu, 2 * nv, 3)).reshape(s, nu, 3)
        g1 = np.matmul(fw, a1.reshape(s, nu, 2 * nv, 3)).reshape(s, nu, 3)
        return self._to_disks(g0, g1)

    def _weighted(self, values, weights: np.ndarray, shape) -> np.ndarray:
        """``values * weights`` broadcast to ``shape``; a uniform field's is kept."""
        values = np.asarray(values, dtype=float)
        if values.shape != (2,):
            return np.broadcast_to(values * weights[:, :, None], shape)
        key = (values.tobytes(), id(weights))
        if key not in self._uniform:
            if len(self._uniform) > 16:
                self._uniform.clear()
            self._uniform[key] = (weights, np.broadcast_to(values * weights[:, :, None], shape))
        return self._uniform[key][1]

    def region_points(self, p: np.ndarray) -> np.ndarray:
        """``s(u, v)`` at every node, shape (S, nu, nv, 2)."""
        c, dc, r, dr = self.fields(p)
        v = self.grid.v
        return region_point(c[:, :, None, :], dc[:, :, None, :], r[..., None], dr[..., None], v)

    def jdot_pdot(self, p: np.ndarray, pdot: np.ndarray, step: float = 1e-20) -> np.ndarray:
        """``J' p'`` at every node (the second directional derivative of s along p').

        ``J' p' = d/de [J(p + e p') p']`` at ``e = 0``, by the complex step (exact to
        round-off because the geometry formulas are analytic in ``p``). Only the
        coefficients depend on p: ``J' p' = A0' [x, y, r]'(u) + A1' [x, y, r]'_u(u)``.

        Returns
        -------
        ndarray, shape (S, nu, nv, 2)
        """
        pc = np.asarray(p, dtype=complex) + 1j * step * np.asarray(pdot)
        a0, a1 = self.coefficients(pc)
        rates = np.matmul(self.basis, self.local_disks(pdot))  # (S, nu, 2, 3)
        out = np.matmul(a0.imag, rates[:, :, None, 0, :, None])
        out += np.matmul(a1.imag, rates[:, :, None, 1, :, None])
        return out[..., 0] / step


def _check_grid_knots(grid: Grid, knots: np.ndarray) -> None:
    """Refuse a grid built for another knot vector (its points outside their spans)."""
    if grid.spans is None:
        return
    spans = np.asarray(grid.spans)
    tol = 1e-12 * max(1.0, float(np.max(np.abs(knots))))
    ok = spans.max() < knots.size - 1 and spans.min() >= 0
    if ok:
        ok = bool(np.all(knots[spans] - tol <= grid.u) and np.all(grid.u <= knots[spans + 1] + tol))
    if not ok:
        raise ParameterError(
            "the grid was built for another knot vector: build it from this curve's knots "
            "(Grid.gauss(curve.knots, ...) or Grid.knot_aligned(curve.knots, ...))"
        )


def _run_stencils(grid: Grid):
    """Stencil nodes (nu, 4) and coefficients of orders 0, 1, 2 (each (nu, 4)) along u."""
    nodes, coefs = [], [[], [], []]
    for start, stop in grid.runs:
        n, h = stop - start, grid.u[start + 1] - grid.u[start]
        for order in (0, 1, 2):
            offsets, coef = difference_stencil(n, h, order)
            coefs[order].append(coef)
        nodes.append(start + np.clip(np.arange(n)[:, None] + offsets, 0, n - 1))
    return np.concatenate(nodes), [np.concatenate(c) for c in coefs]


def _sparsity(size: int, starts: np.ndarray, width: int):
    """CSR pattern and scatter map for dense blocks ``[s, s + width)^2`` at each start.

    Returns ``indices, indptr``, the CSR position of every block entry, the number of
    nonzeros, and every block entry's flat position ``row * size + col``.
    """
    idx = starts[:, None] + np.arange(width)
    rows = np.broadcast_to(idx[:, :, None], (starts.size, width, width)).ravel()
    cols = np.broadcast_to(idx[:, None, :], (starts.size, width, width)).ravel()
    flat = rows * size + cols
    keys, inverse = np.unique(flat, return_inverse=True)
    indptr = np.searchsorted(keys // size, np.arange(size + 1))
    return keys % size, indptr, inverse, keys.size, flat


def _block_diagonal(pattern, copies: int):
    """CSR ``indices, indptr`` of ``copies`` diagonal copies of one block's pattern."""
    indices, indptr, _, nnz, _ = pattern
    size = indptr.size - 1
    shift = np.arange(copies)[:, None]
    return (
        (indices + size * shift).ravel(),
        np.concatenate([indptr[:-1] + nnz * shift, [[nnz * copies]]], axis=None),
    )


class Assembly:
    """Matrices and generalized vectors of one curve (or one batch) at one instant.

    Attributes
    ----------
    M, D, K : scipy.sparse.csr_array, shape (3N, 3N)
        Mass, damping and stiffness matrices (symmetric, positive semi-definite);
        block-diagonal of shape (S 3N, S 3N) for a batch of S strands.
    blocks : (M, D, K) as :class:`ddbsc.batched.BlockDiagonal`, or None
        The same matrices as dense per-strand blocks, when the plan keeps them
        (``plan.dense``: a Gauss grid and at most ``DENSE_MAX`` coordinates a strand).
    grid : Grid
    p : ndarray, shape (3N,) or (S 3N,)
        Coordinates the matrices were assembled at.
    """

    def __init__(self, plan: AssemblyPlan, p: np.ndarray):
        self.plan = plan
        self.grid = plan.grid
        self.p = np.array(p, dtype=float)
        if self.p.shape != (plan.size,):
            raise ParameterError(f"p must have shape ({plan.size},), got {self.p.shape}")
        self.blocks, self._spans, self._sparse = None, None, None
        direct = plan.kernel == "numba" and plan.strands >= kernels.PARALLEL_JOBS
        if plan.grid.exact and plan.dense and direct:
            # The kernel writes each strand's full matrices (a thread per strand); sparse
            # ones only when asked. Fewer strands: span blocks, a thread per span.
            full, self._coefficients = plan._compiled_matrices(
                self.p.reshape(plan.strands, -1), dense=True
            )
            self.blocks = tuple(BlockDiagonal(x) for x in full)
        elif plan.grid.exact:
            self._spans, self._coefficients = plan.exact_blocks(self.p)
            if plan.dense:
                self.blocks = plan.block_diagonals(self._spans)
        else:
            *self._sparse, self._coefficients = plan.matrices(self.p)

    def _matrices(self):
        if self._sparse is None and self._spans is None:  # built when first asked for
            self._sparse = [self.plan.sparse_from_dense(b.blocks) for b in self.blocks]
        elif self._sparse is None:
            self._sparse = [self.plan.sparse(b) for b in self._spans]
        return self._sparse

    @property
    def M(self) -> sp.csr_array:
        return self._matrices()[0]

    @property
    def D(self) -> sp.csr_array:
        return self._matrices()[1]

    @property
    def K(self) -> sp.csr_array:
        return self._matrices()[2]

    def inertia(self, pdot: np.ndarray) -> np.ndarray:
        """The inertia term ``I p'`` of eq. (19), ``I = int mu J^T J'``; same shape as p."""
        plan, n = self.plan, 3 * self.plan.n_disks
        if plan.kernel == "numba":
            shape = (plan.strands, plan.n_disks, 3)
            rates = np.ascontiguousarray(np.asarray(pdot, dtype=float).reshape(shape))
            args = (plan._ders, plan.first, plan.grid.v, plan._w_mu)
            return kernels.inertia(self.p.reshape(shape), rates, self._coefficients, *args).ravel()
        p, pdot = self.p.reshape(-1, n), np.asarray(pdot).reshape(-1, n)
        parts = []
        for sl in plan.chunks():  # the complex step doubles the coefficients' memory
            jdp = plan.jdot_pdot(p[sl].ravel(), pdot[sl].ravel())
            coefficients = (self._coefficients[0][sl], self._coefficients[1][sl])
            parts.append(plan.integrate_jt(coefficients, jdp, plan.densities["mu"]))
        return np.concatenate(parts)

    def mass_projection(self, s: np.ndarray) -> np.ndarray:
        """``int mu J^T s`` for values ``s`` on the grid, shape ((S,) nu, nv, 2), or (2,).

        This is the literal last term of eqs. (22)-(25) when ``s`` is ``s(t - dt)``, and the
        generalized force of a gravity-like field ``s = g``.
        """
        return self.plan.integrate_jt(self._coefficients, s, self.plan.densities["mu"])

    def distributed_force(self, f, t: float = 0.0) -> np.ndarray:
        """Generalized force ``int J^T f`` of a distributed force field; same shape as p.

        Parameters
        ----------
        f : array_like, shape (2,), or callable ``f(u, v, t) -> (..., 2)``
            Force per unit parameter area (the same field on every strand).
        t : float
            Time passed to a callable ``f``.
        """
        nu, nv = self.grid.shape
        if callable(f):
            uu, vv = np.meshgrid(self.grid.u, self.grid.v, indexing="ij")
            values = np.broadcast_to(np.asarray(f(uu, vv, t), dtype=float), (nu, nv, 2))
        else:  # a uniform field, kept as shape (2,)
            values = np.broadcast_to(np.asarray(f, dtype=float), (2,))
        return self.field_force(values)

    def field_force(self, values: np.ndarray) -> np.ndarray:
        """``int J^T f`` for force values on the grid, shape ((S,) nu, nv, 2) or (2,); same
        shape as p."""
        return self.plan.integrate_jt(self._coefficients, values, self.grid.weights)

    def point_force(self, u: float, v: float, force) -> np.ndarray:
        """``J(u, v)^T F`` on every strand for a force ``F`` (2,) at region point (u, v)."""
        plan = self.plan
        span, ders = basis_derivatives(plan.knots, plan.degree, np.array([u]), 1)
        first = int(span[0]) - plan.degree
        disks = self.p.reshape(plan.strands, plan.n_disks, 3)[:, first : first + plan.degree + 1]
        d = np.einsum("dj,sjk->sdk", ders[0], disks)
        a0, a1 = jacobian_coefficients(d[:, 1, :2], d[:, 0, 2], d[:, 1, 2], np.asarray(v, float))
        jac = local_jacobian(ders[0, 0], ders[0, 1], a0, a1)  # (S, 2, 3 (degree + 1))
        out = np.zeros((plan.strands, 3 * plan.n_disks))
        out[:, 3 * first : 3 * (first + plan.degree + 1)] = np.einsum("sim,i->sm", jac, force)
        return out.ravel()

    def tangents(self) -> np.ndarray:
        """Unit skeleton tangents at the u-nodes, shape (S, nu, 2)."""
        _, dc, _, _ = self.plan.fields(self.p)
        return dc / np.hypot(dc[..., 0], dc[..., 1])[..., None]

    def kinetic_energy(self, pdot: np.ndarray) -> float:
        """``1/2 p'^T M p'``."""
        m = self.M if self.blocks is None else self.blocks[0]
        return 0.5 * float(pdot @ (m @ pdot))

    def potential_energy(self) -> float:
        """``U = 1/2 p^T K p`` (exact for the discrete functional, see math.md)."""
        k = self.K if self.blocks is None else self.blocks[2]
        return 0.5 * float(self.p @ (k @ self.p))


def assemble(curve: DiskBSpline, material: Material, grid=None) -> Assembly:
    """Assemble mass, damping and stiffness matrices of ``curve`` (section 6.1).

    Parameters
    ----------
    curve : DiskBSpline
    material : Material
    grid : (int, int) or Grid, optional
        Nodes ``(nu, nv)`` of the uniform grid; default :func:`default_grid`.

    Returns
    -------
    Assembly
        With ``.M``, ``.D``, ``.K`` (sparse, 3N x 3N), ``.inertia(pdot)`` and
        ``.distributed_force(f, t)``.

    Examples
    --------
    >>> from ddbsc import DiskBSpline, Material, assemble
    >>> curve = DiskBSpline([[0, 0, 0.1], [1, 0.5, 0.1], [2, 0, 0.1], [3, 0.5, 0.1]])
    >>> asm = assemble(curve, Material(mu=1, alpha=1, beta=0.1), grid=(41, 11))
    >>> asm.K.shape
    (12, 12)
    """
    plan = AssemblyPlan(curve, material, grid)
    return Assembly(plan, curve.p)
