"""Disk B-spline curves from sampled strokes: a least-squares fit, and Greville placement.

:func:`fit` turns points along a stroke and the radius at each into a
:class:`~ddbsc.DiskBSpline` (``DiskBSpline.fit`` calls it): the samples are parameterised by
chord length, and x, y and r are fitted together by scipy's smoothing spline (FITPACK's
``splprep``, which places the knots), its smoothing halved until every sample disk is within
``tol`` of the curve's disk at the sample's parameter: ``|c(u_i) - p_i| + |r(u_i) - r_i| <=
tol``. The union of disks of the curve is then within ``tol`` of the union of the sampled
disks (each disk moved by at most ``tol``), which bounds the distance between the two
outlines.

The fitted curve must have an envelope, ``|r'(u)| < |c'(u)|`` everywhere (eq. 4; otherwise a
disk swallows its neighbours and there is no region). A stroke whose width changes slower
than it advances (``|dr/ds| < 1`` along its length s) has one, and a close enough fit keeps
it; so a fit whose envelope fails is refitted closer (less smoothing). If none has one, the
*samples* are at fault: where the drawn radius changes faster than ``max_slope`` times the
length, it is lowered to the largest radius that changes at ``max_slope`` (the lower
Lipschitz envelope, which only thins a stroke where it bulges too fast), the fit is redone,
and :attr:`Fit.radius_change` says by how much radii were lowered. If that fails too, or
the change exceeds ``tol``, :func:`fit` raises :class:`~ddbsc.CurveError`.

:func:`greville_disks` is for disks written by hand: it places control disks along a
polyline so that the curve runs at constant speed (the disks at the Greville abscissae).
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import CurveError, ParameterError
from .bspline import clamped_uniform_knots

#: Smoothing values tried before the interpolating fit (each halves the one before).
MAX_ATTEMPTS = 60


@dataclass(frozen=True)
class Fit:
    """A fitted curve and how well it fits.

    Attributes
    ----------
    curve : DiskBSpline
        Of the class given to :func:`fit`.
    error : float
        ``max_i |c(u_i) - p_i| + |r(u_i) - r_i|`` over the samples (<= ``tol``): a bound of
        the distance between the outlines of the samples' disks and of the curve's.
    center_error, radius_error : float
        The largest ``|c(u_i) - p_i|`` and ``|r(u_i) - r_i|`` alone.
    tol : float
    parameters : ndarray, shape (m,)
        ``u_i`` of the samples (chord length over [0, 1]).
    radius_change : float
        How much the samples' radii were lowered to make an envelope possible (0: not).
    """

    curve: object  # DiskBSpline: this module is imported by curve.py, not the other way
    error: float
    center_error: float
    radius_error: float
    tol: float
    parameters: np.ndarray
    radius_change: float = 0.0


def _clean(points, radii) -> tuple[np.ndarray, np.ndarray]:
    pts = np.asarray(points, dtype=float)
    rad = np.asarray(radii, dtype=float)
    if pts.ndim != 2 or pts.shape[1] != 2:
        raise ParameterError(f"points must have shape (m, 2), got {pts.shape}")
    rad = np.broadcast_to(rad, pts.shape[:1]).copy() if rad.ndim == 0 else rad
    if rad.shape != pts.shape[:1]:
        raise ParameterError(f"radii must have shape ({len(pts)},), got {rad.shape}")
    if not (np.all(np.isfinite(pts)) and np.all(np.isfinite(rad))):
        raise ParameterError("points and radii must be finite")
    if np.any(rad <= 0):
        raise ParameterError(f"radii must be > 0, got a smallest radius of {rad.min():g}")
    step = np.hypot(*np.diff(pts, axis=0).T)
    scale = max(float(np.ptp(pts, axis=0).max()), float(rad.max()))
    keep = np.concatenate([[True], step > 1e-12 * scale])  # repeated points say nothing
    return pts[keep], rad[keep]


def chord_parameters(points: np.ndarray) -> np.ndarray:
    """Cumulative chord length of a polyline over [0, 1], shape (m,)."""
    step = np.hypot(*np.diff(points, axis=0).T)
    s = np.concatenate([[0.0], np.cumsum(step)])
    return s / s[-1]


def lipschitz_radii(radii: np.ndarray, lengths: np.ndarray, slope: float) -> np.ndarray:
    """The largest radii ``<= radii`` that change by at most ``slope`` per unit length.

    Parameters
    ----------
    radii : ndarray, shape (m,)
    lengths : ndarray, shape (m,)
        Arc length at each sample (increasing).
    slope : float
    """
    out = radii.copy()
    gaps = np.diff(lengths)
    for i in range(1, out.size):
        out[i] = min(out[i], out[i - 1] + slope * gaps[i - 1])
    for i in range(out.size - 2, -1, -1):
        out[i] = min(out[i], out[i + 1] + slope * gaps[i])
    return out


def _to_curve(curve_type, tck, degree: int):
    t, c, k = tck
    n = len(t) - k - 1
    disks = np.column_stack([np.asarray(ci, dtype=float)[:n] for ci in c])
    return curve_type(disks, degree=degree, knots=np.asarray(t, dtype=float))


def _errors(curve, u, pts, rad) -> tuple[float, float, float]:
    dc = np.hypot(*(curve.skeleton(u) - pts).T)
    dr = np.abs(curve.radius(u) - rad)
    return float(np.max(dc + dr)), float(dc.max()), float(dr.max())


def _fit_samples(curve_type, pts, rad, u, degree: int, tol: float):
    """The smoothest fit within ``tol`` that has an envelope, or None."""
    from scipy.interpolate import splprep

    m = len(pts)
    smoothing = m * tol**2  # an RMS residual of tol: the smoothest fit that may do
    for attempt in range(MAX_ATTEMPTS + 1):
        with warnings.catch_warnings():  # FITPACK's "s too small": the error is checked below
            warnings.simplefilter("ignore", RuntimeWarning)
            tck, _ = splprep([pts[:, 0], pts[:, 1], rad], u=u, k=degree, s=smoothing, quiet=1)
        try:
            curve = _to_curve(curve_type, tck, degree)
        except CurveError:
            curve = None
        if curve is not None:
            error, dc, dr = _errors(curve, u, pts, rad)
            if error <= tol:
                return curve, error, dc, dr
        if smoothing == 0.0:
            return None
        smoothing = smoothing / 2.0 if attempt < MAX_ATTEMPTS - 1 else 0.0
    return None


def fit(
    curve_type,
    points,
    radii,
    degree: int = 3,
    tol: float | None = None,
    max_slope: float = 0.9,
) -> Fit:
    """Fit a disk B-spline curve to sampled disks of a stroke by least squares.

    ``DiskBSpline.fit(points, radii, degree, tol)`` is ``fit(DiskBSpline, ...).curve``.

    Parameters
    ----------
    curve_type : type
        :class:`~ddbsc.DiskBSpline` (or a subclass): what is built and checked.
    points : array_like, shape (m, 2)
        Points along the stroke's skeleton, in order (at least ``degree + 1`` distinct).
    radii : array_like, shape (m,) or float
        The stroke's radius (half its width) at each point.
    degree : int
        Degree of the curve (1 to 5).
    tol : float, optional
        The largest ``|c(u_i) - p_i| + |r(u_i) - r_i|`` allowed (default: 1 % of the
        largest radius).
    max_slope : float
        When the samples themselves have no envelope: the largest ``|dr/ds|`` their radii
        are lowered to (see the module docstring).

    Returns
    -------
    Fit

    Raises
    ------
    ParameterError
        For samples of the wrong shape, non-finite, radii <= 0, too few distinct points.
    CurveError
        If no curve within ``tol`` has an envelope.
    """
    if isinstance(degree, bool) or not isinstance(degree, int) or not 1 <= degree <= 5:
        raise ParameterError(f"degree must be an integer from 1 to 5, got {degree!r}")
    pts, rad = _clean(points, radii)
    if len(pts) < degree + 1:
        raise ParameterError(
            f"a fit of degree {degree} needs at least {degree + 1} distinct points, got {len(pts)}"
        )
    if tol is None:
        tol = 0.01 * float(rad.max())
    if not (math.isfinite(tol) and tol > 0):
        raise ParameterError(f"tol must be > 0, got {tol}")
    if not 0 < max_slope < 1:
        raise ParameterError(f"max_slope must be in (0, 1), got {max_slope}")
    u = chord_parameters(pts)
    found = _fit_samples(curve_type, pts, rad, u, degree, tol)
    change = 0.0
    if found is None:
        lengths = u * float(np.sum(np.hypot(*np.diff(pts, axis=0).T)))
        lowered = lipschitz_radii(rad, lengths, max_slope)
        change = float(np.max(rad - lowered))
        if change > 0:
            found = _fit_samples(curve_type, pts, lowered, u, degree, tol)
        if found is not None:
            curve, error, dc, dr = found
            error, dc, dr = _errors(curve, u, pts, rad)
            if error > tol:
                found = None
        if found is None:
            where = ""
            if change > 0:
                i = int(np.argmax(rad - lowered))
                where = (
                    f"; the width changes faster than the stroke advances near point {i} "
                    f"({pts[i, 0]:.6g}, {pts[i, 1]:.6g}): lowering radii by {change:.3g} to "
                    f"make an envelope possible exceeds the tolerance"
                )
            raise CurveError(
                f"no disk B-spline of degree {degree} fits the {len(pts)} samples within "
                f"tol = {tol:.3g} with an envelope (|r'| < |c'|){where}"
            )
    curve, error, dc, dr = found
    return Fit(curve, error, dc, dr, float(tol), u, change)


def greville_abscissae(knots: np.ndarray, degree: int) -> np.ndarray:
    """``(t[i+1] + ... + t[i+degree]) / degree`` for each control point, shape (n,)."""
    knots = np.asarray(knots, dtype=float)
    n = knots.size - degree - 1
    return np.array([knots[i + 1 : i + 1 + degree].mean() for i in range(n)])


def greville_disks(disks, n_disks: int | None = None, degree: int = 3) -> np.ndarray:
    """Control disks placed along a hand-made polyline so that the curve has constant speed.

    The rows of ``disks`` are read as points ``[x, y, r]`` *on* the stroke, in order. The
    returned control disks sit at the Greville abscissae of the clamped uniform knots of
    ``n_disks`` disks, mapped onto the polyline by arc length (radii interpolated along it).
    A B-spline reproduces a linear function from its values at the Greville abscissae, so a
    straight polyline gives a skeleton of constant parametric speed, with no spurious pull of
    the tension at the first step (see ``docs/scenes.md``, "Place the disks at the Greville
    abscissae"); a bent one gives a smooth curve near it (use :func:`fit` for a tolerance).

    Parameters
    ----------
    disks : array_like, shape (m, 3)
        Points ``[x, y, r]`` along the stroke (m >= 2).
    n_disks : int, optional
        Control disks of the result (default m, at least ``degree + 1``).
    degree : int

    Returns
    -------
    ndarray, shape (n_disks, 3)
        For ``DiskBSpline(result, degree)`` (clamped uniform knots).
    """
    rows = np.asarray(disks, dtype=float)
    if rows.ndim != 2 or rows.shape[1] != 3 or len(rows) < 2:
        raise ParameterError(f"disks must have shape (m, 3) with m >= 2, got {rows.shape}")
    pts, rad = _clean(rows[:, :2], rows[:, 2])
    if len(pts) < 2:
        raise ParameterError("disks must have at least two distinct centres")
    n = max(degree + 1, len(rows) if n_disks is None else int(n_disks))
    xi = greville_abscissae(clamped_uniform_knots(n, degree), degree)
    s = chord_parameters(pts)
    return np.column_stack(
        [np.interp(xi, s, pts[:, 0]), np.interp(xi, s, pts[:, 1]), np.interp(xi, s, rad)]
    )


__all__ = ["Fit", "chord_parameters", "fit", "greville_abscissae", "greville_disks"]
