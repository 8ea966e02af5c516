"""Clamped B-spline bases: knot vectors and vectorised basis functions with derivatives.

Only the ``degree + 1`` basis functions that are nonzero at a parameter are computed
(algorithm A2.3 of Piegl and Tiller, *The NURBS Book*, vectorised over points).
"""

from __future__ import annotations

import numpy as np

from ..errors import CurveError


def clamped_uniform_knots(n_ctrl: int, degree: int, domain: tuple[float, float] = (0.0, 1.0)):
    """Clamped uniform knot vector.

    Parameters
    ----------
    n_ctrl : int
        Number of control points, at least ``degree + 1``.
    degree : int
        Polynomial degree.
    domain : (float, float)
        Parameter interval ``(u_min, u_max)``.

    Returns
    -------
    ndarray, shape (n_ctrl + degree + 1,)
    """
    n_inner = n_ctrl - degree - 1
    inner = np.linspace(domain[0], domain[1], n_inner + 2)[1:-1]
    return np.concatenate([np.full(degree + 1, domain[0]), inner, np.full(degree + 1, domain[1])])


def real_array(value, message: str) -> np.ndarray:
    """``value`` as a new float array, or :class:`CurveError` starting with ``message``."""
    try:
        array = np.array(value)
        if not np.iscomplexobj(array):
            return array.astype(float)
    except (TypeError, ValueError, OverflowError) as exc:
        raise CurveError(f"{message}: {exc}") from None
    raise CurveError(f"{message}: complex values are not coordinates")


def validate_knots(knots, n_ctrl: int, degree: int) -> np.ndarray:
    """Check a clamped knot vector and return it as a float array.

    Raises
    ------
    CurveError
        If the vector has the wrong length, decreases, is not finite or is not clamped.
    """
    knots = real_array(knots, "knot vector must be a 1-D array of real numbers")
    expected = n_ctrl + degree + 1
    if knots.ndim != 1 or knots.size != expected:
        raise CurveError(
            f"knot vector must have n_disks + degree + 1 = {expected} entries, "
            f"got shape {knots.shape}"
        )
    if not np.all(np.isfinite(knots)):
        bad = np.flatnonzero(~np.isfinite(knots))
        raise CurveError(f"knot vector has non-finite entries at indices {bad.tolist()}")
    drops = np.flatnonzero(np.diff(knots) < 0)
    if drops.size:
        i = drops[0]
        raise CurveError(f"knot vector decreases at index {i + 1}: {knots[i]} > {knots[i + 1]}")
    if np.any(knots[: degree + 1] != knots[0]) or np.any(knots[-degree - 1 :] != knots[-1]):
        raise CurveError(
            f"knot vector is not clamped: its first and last {degree + 1} entries must repeat "
            f"(first {knots[: degree + 1]}, last {knots[-degree - 1 :]})"
        )
    if knots[-1] <= knots[0]:
        raise CurveError(f"knot vector spans an empty domain [{knots[0]}, {knots[-1]}]")
    inner = knots[degree + 1 : -degree - 1]
    mult = np.unique(inner, return_counts=True)[1] if inner.size else np.array([], dtype=int)
    if mult.size and mult.max() > degree:
        raise CurveError(
            f"an interior knot repeats {mult.max()} times; at most degree = {degree} keeps the "
            "curve connected"
        )
    return knots


def find_span(knots: np.ndarray, degree: int, u) -> np.ndarray:
    """Index ``s`` of the knot span ``knots[s] <= u < knots[s + 1]`` (last span closed).

    Returns
    -------
    ndarray of int, shape of ``u``
        The active basis functions at ``u`` are ``s - degree, ..., s``.
    """
    u = np.asarray(u)
    n_ctrl = knots.size - degree - 1
    span = np.searchsorted(knots, u.real, side="right") - 1
    return np.clip(span, degree, n_ctrl - 1)


def basis_derivatives(knots: np.ndarray, degree: int, u, nderiv: int = 1, span=None):
    """Nonzero basis functions and their derivatives.

    Parameters
    ----------
    knots : ndarray, shape (n_ctrl + degree + 1,)
    degree : int
    u : array_like, shape (...)
        Parameters inside the domain.
    nderiv : int
        Highest derivative wanted.
    span : array_like of int, shape (...), optional
        Knot span whose polynomial piece to evaluate (default :func:`find_span`). At a knot
        this selects the one-sided limit: the span to the left gives the left limit.

    Returns
    -------
    span : ndarray of int, shape (...)
        Knot span; the active functions are ``span - degree + j`` for ``j = 0..degree``.
    ders : ndarray, shape (..., nderiv + 1, degree + 1)
        ``ders[..., d, j]`` is the ``d``-th derivative of basis function ``span - degree + j``.
    """
    u = np.asarray(u, dtype=float)
    if span is not None:
        span = np.broadcast_to(np.asarray(span, dtype=int), u.shape).ravel()
    span, rows = basis_rows(knots, degree, u.ravel(), nderiv, span)
    ders = np.ascontiguousarray(np.moveaxis(rows, -1, 0))
    return span.reshape(u.shape), ders.reshape(u.shape + ders.shape[1:])


def basis_rows(knots: np.ndarray, degree: int, x: np.ndarray, nderiv: int = 1, span=None):
    """:func:`basis_derivatives` for a flat array of points, with the points axis last.

    Returns
    -------
    span : ndarray of int, shape (m,)
    rows : ndarray, shape (nderiv + 1, degree + 1, m)
        ``rows[d, j]`` is the ``d``-th derivative of basis function ``span - degree + j``,
        a contiguous array over the points (the layout vectorised code wants).
    """
    p = degree
    n_out = nderiv
    nderiv = min(nderiv, p)
    span = find_span(knots, p, x) if span is None else span
    m = x.size
    # The arrays of the algorithm, indexed [row][column] as in the book, each entry a
    # contiguous array over the points (much faster than strided slices of one array).
    ndu = [[None] * (p + 1) for _ in range(p + 1)]
    ndu[0][0] = np.ones(m)
    left, right = [None] * (p + 1), [None] * (p + 1)
    for j in range(1, p + 1):
        left[j] = x - knots[span + 1 - j]
        right[j] = knots[span + j] - x
        saved = 0.0
        for r in range(j):
            ndu[j][r] = right[r + 1] + left[j - r]
            temp = ndu[r][j - 1] / ndu[j][r]
            ndu[r][j] = saved + right[r + 1] * temp
            saved = left[j - r] * temp
        ndu[j][j] = saved
    ders = np.zeros((n_out + 1, p + 1, m))
    for r in range(p + 1):
        ders[0, r] = ndu[r][p]
    a = [[0.0] * (p + 1), [0.0] * (p + 1)]
    for r in range(p + 1):
        s1, s2 = 0, 1
        a[0] = [1.0] + [0.0] * p
        for k in range(1, nderiv + 1):
            d = 0.0
            rk, pk = r - k, p - k
            if r >= k:
                a[s2][0] = a[s1][0] / ndu[pk + 1][rk]
                d = a[s2][0] * ndu[rk][pk]
            j1 = 1 if rk >= -1 else -rk
            j2 = k - 1 if r - 1 <= pk else p - r
            for j in range(j1, j2 + 1):
                a[s2][j] = (a[s1][j] - a[s1][j - 1]) / ndu[pk + 1][rk + j]
                d = d + a[s2][j] * ndu[rk + j][pk]
            if r <= pk:
                a[s2][k] = -a[s1][k - 1] / ndu[pk + 1][r]
                d = d + a[s2][k] * ndu[r][pk]
            ders[k, r] = d
            s1, s2 = s2, s1
    factor = float(p)
    for k in range(1, nderiv + 1):
        ders[k] *= factor
        factor *= p - k
    return span, ders
