"""Where the integrands are evaluated: Gauss points or finite-difference nodes.

Two kinds of grid, each its own type:

- :class:`GaussGrid` (:meth:`Grid.gauss`; the default, through :func:`default_grid`):
  Gauss-Legendre points in every knot span and across v; J's derivatives are exact there.
- :class:`DifferenceGrid`: nodes on which J's derivatives are finite differences (the
  paper's section 6.1), either one uniform run over the domain (:meth:`Grid.uniform`, the
  paper as printed) or one uniform run per knot span (:meth:`Grid.knot_aligned`, which
  keeps the cubic bending term second order; see ``docs/math.md``).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field

import numpy as np

from ..errors import ParameterError
from ..geometry.curve import DiskBSpline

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
#: Most Gauss points per direction of :meth:`Grid.gauss` (a 64-point rule is exact to degree 127).
MAX_GAUSS = 64
#: Relative error of K (Frobenius) that :func:`default_grid` aims for, by default.
GRID_TOLERANCE = 1e-6
#: Most Gauss points per knot span, and across v, that :func:`default_grid` may raise its
#: rule to (by default, and at most): the estimate compares with twice as many.
GRID_MAX_POINTS = MAX_GAUSS // 2


class Grid:
    """Points over the parameter rectangle ``[u_min, u_max] x [-1, 1]`` with their weights.

    The constructors below build the two kinds, :class:`GaussGrid` and
    :class:`DifferenceGrid`; every grid has these attributes.

    Attributes
    ----------
    u : ndarray, shape (nu,)
    v : ndarray, shape (nv,)
    weights : ndarray, shape (nu, nv)
        Tensor-product weights: Gauss-Legendre, or trapezoid per run along u.
    spans : ndarray of int, shape (nu,), or None
        Knot span whose polynomial piece is evaluated at each point (None: the span that
        contains the point, right-continuous at knots).
    """

    u: np.ndarray
    v: np.ndarray
    weights: np.ndarray
    spans: np.ndarray | None

    @property
    def shape(self) -> tuple[int, int]:
        return self.u.size, self.v.size

    @property
    def exact(self) -> bool:
        """True on a :class:`GaussGrid`: the derivatives of J are exact, not differences."""
        return isinstance(self, GaussGrid)

    @staticmethod
    def gauss(knots: np.ndarray, per_span: int = GAUSS_U, nv: int = GAUSS_V) -> GaussGrid:
        """Gauss-Legendre points: ``per_span`` in every nonempty knot span, ``nv`` across v.

        The rule with n points is exact for polynomials of degree 2n - 1 per direction;
        the derivatives of J are taken exactly at the points (jets).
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
        return GaussGrid(
            (a + half * (1.0 + x)).ravel(),
            xv,
            np.outer((half * w).ravel(), wv),
            np.repeat(spans, int(per_span)),
            int(per_span),
        )

    @staticmethod
    def uniform(domain: tuple[float, float], nu: int, nv: int) -> DifferenceGrid:
        """Uniform ``nu x nv`` nodes over ``domain x [-1, 1]`` (the paper's section 6.1)."""
        _check_counts(nu, nv)
        u = np.linspace(domain[0], domain[1], int(nu))
        v, weights = _v_nodes_and_weights(nv, trapezoid_weights(u.size, u[1] - u[0]))
        return DifferenceGrid(u, v, weights, None, ((0, u.size),))

    @staticmethod
    def knot_aligned(knots: np.ndarray, per_span: int, nv: int) -> DifferenceGrid:
        """``per_span`` uniform intervals in every nonempty knot span, ``nv`` nodes in v.

        At an interior knot there are two nodes, one for each side's polynomial piece: J_uu
        of a cubic jumps there, and treating the sides apart keeps the bending term second
        order (across a jump, the uniform grid's trapezoid sum is only first order).
        """
        _check_counts(per_span + 1, nv)
        knots = np.asarray(knots, dtype=float)
        breaks = np.unique(knots)
        u, wu, spans, runs = [], [], [], []
        start = 0
        for a, b in zip(breaks[:-1], breaks[1:], strict=True):
            nodes = np.linspace(a, b, int(per_span) + 1)
            runs.append((start, start + nodes.size))
            start += nodes.size
            u.append(nodes)
            wu.append(trapezoid_weights(nodes.size, nodes[1] - nodes[0]))
            spans.append(np.full(nodes.size, np.searchsorted(knots, a, side="right") - 1))
        v, weights = _v_nodes_and_weights(nv, np.concatenate(wu))
        return DifferenceGrid(np.concatenate(u), v, weights, np.concatenate(spans), tuple(runs))


@dataclass(frozen=True)
class GaussGrid(Grid):
    """Gauss-Legendre points, ``per_span`` in every knot span (:meth:`Grid.gauss`).

    Attributes
    ----------
    per_span : int
        Points per knot span along u; the points of span ``k`` are
        ``u[k per_span : (k + 1) per_span]``.
    """

    u: np.ndarray
    v: np.ndarray
    weights: np.ndarray
    spans: np.ndarray
    per_span: int
    #: How accurate :func:`ddbsc.assembly.default_grid` estimated this grid to be (a
    #: :class:`ddbsc.assembly.GridAccuracy`; None when not estimated).
    accuracy: object | None = field(default=None, compare=False, repr=False)

    @property
    def rule(self) -> str:
        """``"gauss:Q,NV"``: points per span and across v."""
        return f"gauss:{self.per_span},{self.v.size}"


@dataclass(frozen=True)
class DifferenceGrid(Grid):
    """Nodes of the finite-difference scheme (:meth:`Grid.uniform`, :meth:`Grid.knot_aligned`).

    Attributes
    ----------
    runs : tuple of (int, int)
        ``(start, stop)`` node ranges of the uniform runs along u; differences along u
        stay inside a run.
    """

    u: np.ndarray
    v: np.ndarray
    weights: np.ndarray
    spans: np.ndarray | None
    runs: tuple[tuple[int, int], ...]

    @property
    def du(self) -> float:
        """Node spacing along u of the first run."""
        return float(self.u[1] - self.u[0])

    @property
    def dv(self) -> float:
        return float(self.v[1] - self.v[0])

    @property
    def aligned(self) -> bool:
        """True for a knot-aligned grid (a run per knot span)."""
        return self.spans is not None


def heuristic_grid(curves) -> tuple[GaussGrid, np.ndarray, np.ndarray]:
    """The heuristic rule of :func:`ddbsc.assembly.defaults.default_grid` (see there), and
    every strand's :func:`span_turning` and :func:`envelope_ratio` (each (S,)).

    ``curves`` is a DiskBSpline or a sequence of them on one knot vector: the largest of
    their rules.
    """
    curves = (curves,) if isinstance(curves, DiskBSpline) else tuple(curves)
    n_spans = np.unique(curves[0].knots).size - 1
    if len(curves) > 1:
        turns, ratios = _batch_measures(curves)
    else:
        turns = np.array([span_turning(curves[0])])
        ratios = np.array([envelope_ratio(curves[0])])
    turning = min(GAUSS_MAX_U, math.ceil(GAUSS_PER_RADIAN * float(np.max(turns))))
    per_span = max(GAUSS_U, -(-GAUSS_TOTAL // n_spans), turning)
    nv = next(n for bound, n in GAUSS_V_STEPS if np.max(ratios) < bound)
    return Grid.gauss(curves[0].knots, per_span, nv), turns, ratios


def _batch_measures(curves, chunk: int = 4096) -> tuple[np.ndarray, np.ndarray]:
    """:func:`span_turning` and :func:`envelope_ratio` of every curve on one knot vector,
    each (S,), on arrays of ``chunk`` curves at a time (a batch of 100,000 strands in
    seconds, not minutes)."""
    first = curves[0]
    grid = finite_difference_grid(first)
    start, ders = first.basis(grid.u, 2)  # (nu,), (nu, 3, k + 1)
    active = start[:, None] + np.arange(first.degree + 1)
    lengths = np.array([grid.u[b - 1] - grid.u[a] for a, b in grid.runs])
    turn, ratio = [], []
    for lo in range(0, len(curves), chunk):
        disks = np.stack([c.p.reshape(-1, 3) for c in curves[lo : lo + chunk]])
        d = np.einsum("udj,sujk->sudk", ders, disks[:, active])  # (S, nu, 3, 3)
        d1, d2 = d[:, :, 1, :2], d[:, :, 2, :2]
        rate = np.abs(d1[..., 0] * d2[..., 1] - d1[..., 1] * d2[..., 0]) / np.sum(d1 * d1, -1)
        runs = np.array([rate[:, a:b].max(axis=1) for a, b in grid.runs]).T  # (S, runs)
        turn.append((runs * lengths).max(axis=1))
        speed = np.hypot(d1[..., 0], d1[..., 1])
        ratio.append((np.abs(d[:, :, 1, 2]) / speed).max(axis=1))
    return np.concatenate(turn), np.concatenate(ratio)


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


def finite_difference_grid(curve: DiskBSpline) -> DifferenceGrid:
    """The paper's scheme at a matching resolution: knot-aligned, ``max(8, ceil(80 / spans))``
    intervals per span, 21 nodes in v.
    """
    n_spans = np.unique(curve.knots).size - 1
    per_span = max(NODES_PER_SPAN, -(-MIN_INTERVALS // n_spans))
    return Grid.knot_aligned(curve.knots, per_span, DEFAULT_NV)


def as_grid(curve: DiskBSpline, grid) -> Grid:
    """``grid`` as a :class:`Grid` for ``curve``: None is the heuristic rule
    (:func:`heuristic_grid`; what the engine means by None is
    :func:`ddbsc.assembly.defaults.resolve_grid`, the checked default), a
    pair ``(nu, nv)`` the paper's uniform grid; a Grid built for other knots is refused."""
    if grid is None:
        grid = heuristic_grid(curve)[0]
    if not isinstance(grid, Grid):
        nu, nv = grid
        grid = Grid.uniform(curve.domain, nu, nv)
    _check_grid_knots(grid, curve.knots)
    return grid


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


# -- finite-difference tools ----------------------------------------------------------------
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


#: Most nodes of a finite-difference grid (per strand): the assembly keeps about 1.5 kB per
#: node, so this is about 3 GB; the scene schema's largest grid has 804201.
MAX_NODES = 2_000_000


def _check_counts(nu, nv) -> None:
    whole = all(
        isinstance(n, numbers.Real) and not isinstance(n, bool) and math.isfinite(n) and n == int(n)
        for n in (nu, nv)
    )
    if whole and nu >= 5 and nv >= 5 and nu * nv > MAX_NODES:
        raise ParameterError(
            f"a grid of {int(nu)} x {int(nv)} nodes is more than the {MAX_NODES} the assembly "
            "can hold; use fewer nodes (or the default Gauss grid)"
        )
    if not whole or nu < 5 or nv < 5:
        raise ParameterError(
            "the grid needs at least 5 nodes along u (in each knot span for a knot-aligned "
            f"grid) and 5 along v for its difference stencils, got ({nu}, {nv})"
        )


def _v_nodes_and_weights(nv: int, wu: np.ndarray):
    v = np.linspace(-1.0, 1.0, int(nv))
    return v, np.outer(wu, trapezoid_weights(v.size, v[1] - v[0]))
