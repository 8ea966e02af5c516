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
import time
import warnings
from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import AccuracyWarning, ParameterError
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
    #: How accurate :func:`default_grid` estimated this grid to be (None when not estimated).
    accuracy: GridAccuracy | None = field(default=None, compare=False, repr=False)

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


def default_grid(
    curve,
    tolerance: float | None = GRID_TOLERANCE,
    max_points: int = GRID_MAX_POINTS,
    material=None,
    kernel: str = "auto",
) -> GaussGrid:
    """Default grid: :meth:`Grid.gauss`, its rule raised until K meets ``tolerance``.

    ``curve`` is a DiskBSpline, or a sequence of them on one knot vector (a batch of
    strands), which then gets one rule for all.

    **The heuristic rule.** Along u, ``max(4, ceil(20 / spans), min(16, ceil(4 turn)))``
    points per knot span, where ``turn`` (:func:`span_turning`) bounds the angle in radians
    that the skeleton's tangent turns within one span (a curve of few spans, or one that
    turns fast, bends more within each); across v, 4 points, or 6 and 8 for fat curves
    whose largest ``|r'| / |c'|`` passes 0.5 and 0.75 (the integrand's branch points
    ``v = +-|c'|/|r'|`` then come close to ``v = +-1``). On a batch, the largest of the
    strands' rules.

    **The accuracy check** (:func:`grid_accuracy`; skipped with ``tolerance=None``). K is
    assembled on the heuristic rule and on the rule with twice the points in both
    directions, for the most demanding strands only (the one with the largest
    ``|r'|/|c'|`` and the one whose tangent turns most within a span, so a batch of
    10,000 strands costs what one does); the relative difference (Frobenius) estimates the
    heuristic rule's error of K. Where it is within ``tolerance`` the heuristic grid is
    returned unchanged. Where not, the errors of each direction alone and at one more
    level (1.5 times the points) give the rate at which each converges, and the rule is
    raised to what that rate says meets the tolerance, then checked again the same way
    (at most four rounds), never beyond ``max_points`` per knot span and across v. If the
    tolerance is still not met, an :class:`~ddbsc.errors.AccuracyWarning` names the error
    reached and the curve's ``max |r'|/|c'|``: as it approaches 1, the branch points reach
    ``v = +-1`` and convergence across the width degrades without bound.

    Measured (``tests/test_grid_accuracy.py``): relative errors of K against
    ``Grid.gauss(knots, 48, 64)``, in ``validation.common.full_material``, on the curves of
    ``validation.common`` (the first three) and the release curves of
    ``validation.schemes_study`` (the issue-12 thin, fat and quartic):

    ===========================  =======  ==========  =========  ===========  =========
    curve                        r'/c'    heuristic   its error  default      its error
    ===========================  =======  ==========  =========  ===========  =========
    thin cubic, ``bent_curve``   0.09     gauss:7,4   2.2e-5     gauss:10,4   1.5e-7
    fat cubic, ``fat_curve``     0.88     gauss:7,8   3.0e-3     gauss:16,17  2.1e-7
    quartic, ``bent_curve(4)``   0.09     gauss:10,4  1.3e-6     gauss:12,4   7.6e-8
    release thin (radii const.)  0        gauss:7,4   4.0e-9     gauss:7,4    4.0e-9
    release fat                  0.31     gauss:10,4  2.9e-5     gauss:10,6   4.5e-8
    release quartic              0.02     gauss:7,4   1.3e-7     gauss:7,4    1.3e-7
    ===========================  =======  ==========  =========  ===========  =========

    On each, the estimate equalled the true error to 1 % (the doubled rule's own error is
    far smaller); tolerances 1e-4 and 1e-8 are met too. With ``max |r'|/|c'| = 0.99`` the
    cap (32 across v) reaches only 5e-2, and warns. Densities tabulated along u (linear
    between values, so kinks inside the spans) converge only as about ``q**-2``: the
    rest-shape scenes reach 2e-6 to 1e-4 at 32 points per span, and warn. The check
    costs 4-5 ms where the heuristic rule meets the tolerance (two assemblies of one
    strand) and 12-18 ms where it raises it (about eight), the compiled kernels loaded.

    Parameters
    ----------
    curve : DiskBSpline or sequence of DiskBSpline
    tolerance : float or None, default :data:`GRID_TOLERANCE` (1e-6)
        Relative error of K (Frobenius) to reach; None: the heuristic rule, unchecked
        (``grid.accuracy`` is then None).
    max_points : int, default :data:`GRID_MAX_POINTS` (32)
        Most Gauss points per knot span, and across v, the check may raise the rule to
        (2 to 32; the heuristic rule itself is never lowered).
    material : Material, optional
        The densities K is weighted by; default unit tension and rigidity
        (``Material(alpha=1, beta=1)``), also used for a material given as values on a grid.
    kernel : {"auto", "numba", "numpy"}
        Kernels of the check's assemblies.

    Returns
    -------
    GaussGrid
        With ``.accuracy``, a :class:`GridAccuracy` (the estimated error, the tolerance,
        whether it was met), or None with ``tolerance=None``.
    """
    curves = (curve,) if isinstance(curve, DiskBSpline) else tuple(curve)
    if tolerance is not None:
        number = isinstance(tolerance, numbers.Real) and not isinstance(tolerance, bool)
        if not (number and math.isfinite(tolerance) and tolerance > 0):
            raise ParameterError(f"tolerance must be a number > 0 or None, got {tolerance!r}")
    number = isinstance(max_points, numbers.Integral) and not isinstance(max_points, bool)
    if not (number and 2 <= max_points <= GRID_MAX_POINTS):
        raise ParameterError(
            f"max_points must be an integer from 2 to {GRID_MAX_POINTS}, got {max_points!r}"
        )
    n_spans = np.unique(curves[0].knots).size - 1
    if len(curves) > 1:
        turns, ratios = _batch_measures(curves)
    else:
        turns, ratios = [span_turning(curves[0])], [envelope_ratio(curves[0])]
    turning = min(GAUSS_MAX_U, math.ceil(GAUSS_PER_RADIAN * max(turns)))
    per_span = max(GAUSS_U, -(-GAUSS_TOTAL // n_spans), turning)
    nv = next(n for bound, n in GAUSS_V_STEPS if np.max(ratios) < bound)
    grid = Grid.gauss(curves[0].knots, per_span, nv)
    if tolerance is None:
        return grid
    start = time.perf_counter()
    chosen = sorted({int(np.argmax(ratios)), int(np.argmax(turns))})
    checks = [_RuleCheck(curves[i], _check_material(material), kernel) for i in chosen]
    rule = (per_span, nv)
    for check in checks:  # each strand's own rule, then the largest of them for all
        found = check.refine(rule, float(tolerance), int(max_points))
        rule = (max(rule[0], found[0]), max(rule[1], found[1]))
    errors = [check.error(rule) for check in checks]
    error = max(errors)
    split = (None, None)
    if error > tolerance:  # which direction limits, on the least accurate strand
        split = checks[int(np.argmax(errors))].directions(rule)
    accuracy = GridAccuracy(
        tolerance=float(tolerance),
        error=error,
        met=error <= tolerance,
        ratio=float(np.max(ratios)),
        rule=f"gauss:{rule[0]},{rule[1]}",
        heuristic=f"gauss:{per_span},{nv}",
        reference=f"gauss:{2 * rule[0]},{2 * rule[1]}",
        strands=tuple(chosen),
        max_points=int(max_points),
        seconds=time.perf_counter() - start,
        error_u=split[0],
        error_v=split[1],
    )
    if not accuracy.met:
        warnings.warn(accuracy.shortfall(), AccuracyWarning, stacklevel=2)
    if rule != (per_span, nv):
        grid = Grid.gauss(curves[0].knots, *rule)
    return replace(grid, accuracy=accuracy)


@dataclass(frozen=True)
class GridAccuracy:
    """What :func:`default_grid` estimated of its grid's accuracy.

    Attributes
    ----------
    tolerance : float
        The relative error of K asked for.
    error : float
        The estimated relative error of K (Frobenius): the difference from K on the rule
        with twice the points in both directions (:attr:`reference`), for the strands
        checked (the largest of them).
    met : bool
        ``error <= tolerance``.
    ratio : float
        The curves' largest ``|r'| / |c'|`` (:func:`envelope_ratio`).
    rule : str
        The rule chosen (``"gauss:Q,NV"``).
    heuristic : str
        The heuristic rule (``"gauss:Q,NV"``) before the check raised it.
    reference : str
        The rule the estimate compared with.
    strands : tuple of int
        Indices of the strands checked (0 for a single curve).
    max_points : int
        The cap on points per knot span and across v.
    seconds : float
        Wall time of the check.
    error_u, error_v : float or None
        Where the tolerance was not met: the error of the rule's points along u alone
        (against twice as many, with twice the points across v) and across v alone.
    """

    tolerance: float
    error: float
    met: bool
    ratio: float
    rule: str
    heuristic: str
    reference: str
    strands: tuple[int, ...]
    max_points: int
    seconds: float
    error_u: float | None = None
    error_v: float | None = None

    def shortfall(self) -> str:
        """The warning's text when the tolerance was not met."""
        text = (
            f"the default grid's estimated error of K is {self.error:.2g}, above the "
            f"tolerance {self.tolerance:g}, at the cap of {self.max_points} Gauss points per "
            f"knot span and across v (rule {self.rule}); "
            f"the curve's max |r'|/|c'| is {self.ratio:.3f}"
        )
        if self.error_u is not None and self.error_v is not None:
            if self.error_v >= self.error_u:
                text += (
                    f"; across v limits (error {self.error_v:.2g}, along u {self.error_u:.2g}): "
                    "as max |r'|/|c'| approaches 1 convergence across the width slows "
                    "without bound"
                )
            else:
                text += (
                    f"; along u limits (error {self.error_u:.2g}, across v {self.error_v:.2g}): "
                    "something not smooth within the knot spans, such as a density tabulated "
                    "along u, makes the Gauss rule converge slowly"
                )
        return text + "; give a larger max_points (at most 32), a larger tolerance, or a grid"

    def record(self) -> dict:
        """For ``summary.json``: ``tolerance``, ``error``, ``met``, ``ratio``, ``heuristic``,
        ``reference``, ``max_points``."""
        return {
            "tolerance": self.tolerance,
            "error": self.error,
            "met": self.met,
            "ratio": self.ratio,
            "heuristic": self.heuristic,
            "reference": self.reference,
            "max_points": self.max_points,
        } | ({} if self.error_u is None else {"error_u": self.error_u, "error_v": self.error_v})


def grid_accuracy(curve: DiskBSpline, grid: GaussGrid, material=None, kernel="auto") -> float:
    """Estimated relative error of K (Frobenius) of ``grid`` at ``curve``'s shape.

    The difference from K on the rule with twice the points in both directions (at most
    :data:`MAX_GAUSS`): the check of :func:`default_grid`, for any Gauss grid and any
    shape, e.g. a simulation's current one (:meth:`ddbsc.Simulation.grid_error`).
    """
    if not isinstance(grid, GaussGrid):
        raise ParameterError("grid_accuracy estimates the error of a Gauss grid only")
    _check_grid_knots(grid, curve.knots)
    return _RuleCheck(curve, _check_material(material), kernel).error((grid.per_span, grid.v.size))


def _check_material(material):
    """``material`` for the check: a unit one for None, or for densities given on a grid."""
    from ..material import DENSITIES, Material

    if material is None or any(
        isinstance(getattr(material, name), np.ndarray) for name in DENSITIES
    ):
        return Material(alpha=1.0, beta=1.0)
    return material


class _RuleCheck:
    """K of one curve on Gauss rules ``(q, nv)``, each assembled once, and their errors."""

    #: Rounds of :meth:`refine`; safety factor on the tolerance of a raised rule.
    ROUNDS, SAFETY = 4, 0.25

    def __init__(self, curve: DiskBSpline, material, kernel: str):
        self.curve, self.material, self.kernel = curve, material, kernel
        self._k: dict[tuple[int, int], np.ndarray] = {}

    def stiffness(self, q: int, nv: int) -> np.ndarray:
        key = (min(int(q), MAX_GAUSS), min(int(nv), MAX_GAUSS))
        if key not in self._k:
            from .assembled import Assembly
            from .plan import AssemblyPlan

            grid = Grid.gauss(self.curve.knots, *key)
            plan = AssemblyPlan(self.curve, self.material, grid, kernel=self.kernel)
            self._k[key] = Assembly(plan, self.curve.p).K.toarray()
        return self._k[key]

    def difference(self, rule, reference) -> float:
        """``||K(rule) - K(reference)|| / ||K(reference)||`` (0 where K is zero)."""
        ref = self.stiffness(*reference)
        norm = float(np.linalg.norm(ref))
        return float(np.linalg.norm(self.stiffness(*rule) - ref)) / norm if norm > 0 else 0.0

    def error(self, rule) -> float:
        """The estimated error of ``rule``: against twice its points in both directions."""
        q, nv = rule
        return self.difference(rule, (2 * q, 2 * nv))

    def directions(self, rule) -> tuple[float, float]:
        """The errors of ``rule`` along u alone and across v alone (the other direction at
        twice its points)."""
        q, nv = rule
        reference = (2 * q, 2 * nv)
        return self.difference((q, 2 * nv), reference), self.difference((2 * q, nv), reference)

    def refine(self, rule, tolerance: float, cap: int) -> tuple[int, int]:
        """The rule raised from ``rule`` until its :meth:`error` is within ``tolerance`` (or
        the cap is reached)."""
        q, nv = rule
        for _ in range(self.ROUNDS):
            if self.error((q, nv)) <= tolerance or (q >= cap and nv >= cap):
                break
            target = self.SAFETY * tolerance
            new_q = self._raise(q, cap, target, lambda n, nv=nv: (n, 2 * nv), (2 * q, 2 * nv))
            new_nv = self._raise(nv, cap, target, lambda n, q=q: (2 * q, n), (2 * q, 2 * nv))
            if (new_q, new_nv) == (q, nv):
                break
            q, nv = new_q, new_nv
        return q, nv

    def _raise(self, n: int, cap: int, target: float, rule_of, reference) -> int:
        """Points in one direction so that its error (the other direction at twice its
        points) falls to ``target``, from the rate between ``n`` and ``1.5 n`` points."""
        if n >= cap:
            return n
        e0 = self.difference(rule_of(n), reference)
        if e0 <= target:
            return n
        n1 = min(n + max(1, n // 2), 2 * n - 1)
        e1 = self.difference(rule_of(n1), reference)
        if 0 < e1 < e0:  # e(n) ~ C rate**n
            per_point = math.log(e0 / e1) / (n1 - n)
            wanted = n + math.ceil(math.log(e0 / target) / per_point)
        else:
            wanted = 2 * n
        return int(min(cap, max(n + 1, min(wanted, 4 * n))))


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


def resolve_grid(curve: DiskBSpline, grid, material=None, kernel: str = "auto") -> Grid:
    """``grid`` as a :class:`Grid` for ``curve``: None is :func:`default_grid` (checked with
    ``material``), a pair ``(nu, nv)`` the paper's uniform grid; a Grid built for other
    knots is refused."""
    if grid is None:
        grid = default_grid(curve, material=material, kernel=kernel)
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
