"""The default grid, checked: Gauss points raised until K meets a tolerance.

:func:`default_grid` starts from the heuristic rule of :func:`~ddbsc.assembly.grids.heuristic_grid`
and assembles K on it and on a richer rule (:class:`GridAccuracy` records what it found);
:func:`resolve_grid` is what a ``grid=None`` means wherever the engine takes a grid, and
:func:`assemble` the one-call assembly on it. This module sits above the plan and the
assembly (it assembles K to check a rule); :mod:`~ddbsc.assembly.grids` below them knows
only the heuristic.
"""

from __future__ import annotations

import math
import numbers
import time
import warnings
from dataclasses import dataclass, replace

import numpy as np

from ..errors import AccuracyWarning, ParameterError
from ..geometry.curve import DiskBSpline
from ..material import DENSITIES, Material
from .assembled import Assembly
from .grids import (
    GAUSS_V,
    GRID_MAX_POINTS,
    GRID_TOLERANCE,
    MAX_GAUSS,
    GaussGrid,
    Grid,
    _check_grid_knots,
    heuristic_grid,
)
from .grids import resolve_grid as _resolve_given
from .plan import AssemblyPlan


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
    ``validation.schemes_study`` (thin, fat and quartic):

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
    grid, turns, ratios = heuristic_grid(curves)
    per_span, nv = grid.per_span, grid.v.size
    if tolerance is None:
        return grid
    start = time.perf_counter()
    chosen = _demanding(turns, ratios)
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


#: Largest ``max |r'| / |c'|`` that counts as a constant radius (round-off of ``r'`` where
#: all control radii are equal) for :func:`held_radius_grid`.
FLAT_RADIUS = 1e-12
#: Points across v of :func:`held_radius_grid`.
HELD_RADIUS_V = 3


def held_radius_grid(grid, knots: np.ndarray, material: Material) -> GaussGrid:
    """The checked default ``grid`` with :data:`HELD_RADIUS_V` points across v, for strands
    whose radius is constant along each and held so (every control radius fixed).

    With ``r' = 0`` the region is ``s = c + v r N``, the square root of eq. (4) is 1, and
    J is a polynomial of degree 2 in v: the integrands of M, D, K, the tangent, the inertia
    term and a uniform load are polynomials of degree at most 5 in v, which 3 Gauss points
    integrate exactly, as 4 do. So this grid gives the numbers of ``grid`` (to round-off)
    at three quarters of the cost, as long as the radii stay fixed and the densities do
    not vary across v. ``grid`` itself is returned where that does not hold: not a checked
    default grid of 4 points across v, a curve with ``r' != 0`` (:attr:`GridAccuracy.ratio`
    above :data:`FLAT_RADIUS`), or densities that vary across v. The caller knows whether
    the radii are held and the loads uniform (:class:`ddbsc.Simulation` applies it then).
    """
    accuracy = getattr(grid, "accuracy", None)
    if not isinstance(grid, GaussGrid) or accuracy is None or grid.v.size != GAUSS_V:
        return grid
    if accuracy.ratio > FLAT_RADIUS:
        return grid
    uu, vv = np.meshgrid(grid.u, grid.v, indexing="ij")
    for name in DENSITIES:
        values = np.broadcast_to(material.density(name, uu, vv), uu.shape)
        if np.any(values != values[:, :1]):
            return grid
    return replace(Grid.gauss(knots, grid.per_span, HELD_RADIUS_V), accuracy=accuracy)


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


def _demanding(turns, ratios) -> list[int]:
    """The strands the check assembles: the widest and the one that turns most in a span."""
    return sorted({int(np.argmax(ratios)), int(np.argmax(turns))})


def demanding_strands(curves) -> list[int]:
    """Indices of the strands of a batch that :func:`default_grid` checks (the largest
    ``|r'|/|c'|`` and the fastest turning within a span), from the vectorised measures."""
    _, turns, ratios = heuristic_grid(curves)
    return _demanding(turns, ratios)


def resolve_grid(curve: DiskBSpline, grid, material=None, kernel: str = "auto") -> Grid:
    """``grid`` as a :class:`Grid` for ``curve``: None is :func:`default_grid` (checked in
    ``material``), a pair ``(nu, nv)`` the paper's uniform grid; a Grid built for other
    knots is refused."""
    if grid is None:
        grid = default_grid(curve, material=material, kernel=kernel)
    return _resolve_given(curve, grid)


def assemble(curve: DiskBSpline, material: Material, grid=None) -> Assembly:
    """Assemble mass, damping and stiffness matrices of ``curve``.

    Parameters
    ----------
    curve : DiskBSpline
    material : Material
    grid : Grid or (int, int), optional
        Default :func:`default_grid` (Gauss points, exact derivatives of J, K checked to
        its tolerance); a pair ``(nu, nv)`` is the paper's uniform finite-difference grid.

    Returns
    -------
    Assembly
        With ``.M``, ``.D``, ``.K`` (sparse, 3N x 3N), ``.inertia(pdot)`` and
        ``.distributed_force(f, t)``.

    Examples
    --------
    >>> from ddbsc import DiskBSpline, Material, assemble
    >>> curve = DiskBSpline([[0, 0, 0.1], [1, 0.5, 0.1], [2, 0, 0.1], [3, 0.5, 0.1]])
    >>> asm = assemble(curve, Material(mu=1, alpha=1, beta=0.1))
    >>> asm.K.shape
    (12, 12)
    """
    grid = resolve_grid(curve, grid, material)
    return Assembly(AssemblyPlan(curve, material, grid), curve.p)


__all__ = [
    "GridAccuracy",
    "assemble",
    "default_grid",
    "demanding_strands",
    "grid_accuracy",
    "resolve_grid",
]
