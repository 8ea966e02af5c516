"""The disk B-spline curve (DBSC): skeleton, radius, region (eq. 4) and its Jacobian.

The formulas here are written so that they also accept complex control disks: that lets
tests and the inertia term differentiate them with the complex step, to round-off.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import CurveError, ParameterError
from .bspline import (
    basis_derivatives,
    basis_rows,
    clamped_uniform_knots,
    real_array,
    validate_knots,
)

#: Largest coordinate magnitude accepted: the geometry squares coordinates (|c'|^2).
MAX_COORDINATE = 1e150


def _is_positive_integer(value) -> bool:
    if isinstance(value, bool | np.bool_):
        return False
    if isinstance(value, int | np.integer):
        return value >= 1
    return isinstance(value, float) and value.is_integer() and value >= 1


#: Sample points per knot span used to check that the envelope exists everywhere.
CHECK_POINTS_PER_SPAN = 33

#: Halvings of a knot span after which a margin that neither stays positive nor turns
#: negative counts as touching zero (a piece ``2**-40`` of the span wide).
ENVELOPE_MAX_DEPTH = 40


def bernstein_matrix(m: int) -> np.ndarray:
    """Values ``B_k^m(tau_j)`` of the degree-``m`` Bernstein basis at the nodes
    ``tau_j = (j + 1/2) / (m + 1)``, shape (m + 1, m + 1) (row j, column k)."""
    tau = (np.arange(m + 1) + 0.5) / (m + 1)
    k = np.arange(m + 1)
    binom = np.array([math.comb(m, i) for i in k], dtype=float)
    return binom * tau[:, None] ** k * (1.0 - tau[:, None]) ** (m - k)


def _bernstein_from_values(g):
    """Bernstein coefficients, shape (n, m + 1), of the degree-``m`` polynomials on [0, 1]
    whose values at the nodes ``(j + 1/2) / (m + 1)`` are the rows of ``g`` (n, m + 1)."""
    return np.linalg.solve(bernstein_matrix(g.shape[-1] - 1), g.T).T


def _halve(coef):
    """De Casteljau split at 1/2 of Bernstein coefficients (..., m + 1) into two halves."""
    left, right = [coef[..., 0]], [coef[..., -1]]
    c = coef
    for _ in range(coef.shape[-1] - 1):
        c = 0.5 * (c[..., :-1] + c[..., 1:])
        left.append(c[..., 0])
        right.append(c[..., -1])
    return np.stack(left, axis=-1), np.stack(right[::-1], axis=-1)


def region_point(c, dc, r, dr, v):
    """Point of the region, eq. (4).

    Parameters
    ----------
    c, dc : ndarray, shape (..., 2)
        Skeleton point and its u-derivative.
    r, dr : ndarray, shape (...)
        Radius and its u-derivative.
    v : ndarray, shape (...)
        Cross parameter in [-1, 1].

    Returns
    -------
    ndarray, shape (..., 2)
    """
    a = np.sqrt(dc[..., 0] ** 2 + dc[..., 1] ** 2)
    t = dc / a[..., None]
    n = np.stack([-t[..., 1], t[..., 0]], axis=-1)
    w = v * dr / a
    root = np.sqrt(1.0 - w**2)
    return c + (-(v**2) * r * dr / a)[..., None] * t + (v * r * root)[..., None] * n


def jacobian_coefficients(dc, r, dr, v):
    """Per-disk Jacobian coefficients ``A0, A1`` with ``J_i = A0 N_i(u) + A1 N_i'(u)``.

    The closed form is derived in ``docs/math.md``, "The Jacobian in closed form".

    Parameters
    ----------
    dc : ndarray, shape (..., 2)
        Skeleton tangent ``c'(u)``.
    r, dr : ndarray, shape (...)
        Radius and its u-derivative.
    v : ndarray, shape (...)

    Returns
    -------
    A0, A1 : ndarray, shape (..., 2, 3)
        Column ``k`` multiplies coordinate ``k`` (x, y, r) of a disk.
    """
    ds_dr, ds_ddr, ds_ddc = coefficient_entries(dc[..., 0], dc[..., 1], r, dr, v)
    shape = np.broadcast_shapes(*(x.shape for x in ds_dr + ds_ddr + ds_ddc[0] + ds_ddc[1]))
    dtype = np.result_type(*ds_dr, *ds_ddr, *ds_ddc[0], *ds_ddc[1])
    a0 = np.zeros(shape + (2, 3), dtype=dtype)
    a1 = np.empty(shape + (2, 3), dtype=dtype)
    for i in range(2):
        a0[..., i, i] = 1.0
        a0[..., i, 2] = ds_dr[i]
        a1[..., i, 2] = ds_ddr[i]
        for k in range(2):
            a1[..., i, k] = ds_ddc[i][k]
    return a0, a1


def coefficient_entries(dcx, dcy, r, dr, v):
    """Entries of ``ds/dr``, ``ds/dr'`` (2 each) and ``ds/dc'`` (2 x 2), as separate arrays.

    The matrix form (``docs/math.md``, "The Jacobian in closed form") written out entry by
    entry on arrays of the leading shape: the same arithmetic, but much faster than
    broadcasting over (..., 2, 2) blocks. Tuples, no lists: the compiled kernels take this
    function for one point (``numba_gauss._point_jacobian``).
    ``ds/dc' = alpha (outer(N, N) - outer(T, T)) + beta (gamma outer(N, T) - S outer(T, N))``.
    The jets of the Gauss assembly (``ddbsc.assembly.integrands.point_coefficients``) are
    the same formula with derivatives carried along; a test holds the two together.
    """
    a = np.sqrt(dcx**2 + dcy**2)
    t = (dcx / a, dcy / a)
    n = (-t[1], t[0])
    w = v * dr / a
    root = np.sqrt(1.0 - w**2)
    alpha = -(v**2) * r * dr / a**2
    beta = v * r / a
    gamma = w**2 / root
    f_dr_t, f_dr_n = -(v**2) * dr / a, v * root
    f_ddr_t, f_ddr_n = -(v**2) * r / a, -(v**2 * r * w / (a * root))
    ds_dr = (f_dr_t * t[0] + f_dr_n * n[0], f_dr_t * t[1] + f_dr_n * n[1])
    ds_ddr = (f_ddr_t * t[0] + f_ddr_n * n[0], f_ddr_t * t[1] + f_ddr_n * n[1])

    def entry(i, k):
        return alpha * (n[i] * n[k] - t[i] * t[k]) + beta * (
            gamma * (n[i] * t[k]) - root * (t[i] * n[k])
        )

    ds_ddc = ((entry(0, 0), entry(0, 1)), (entry(1, 0), entry(1, 1)))
    return ds_dr, ds_ddr, ds_ddc


def local_jacobian(basis, dbasis, a0, a1):
    """Assemble the compact Jacobian block from basis values and coefficients.

    Parameters
    ----------
    basis, dbasis : ndarray, shape (..., m)
        Values and u-derivatives of ``m`` basis functions.
    a0, a1 : ndarray, shape (..., 2, 3)

    Returns
    -------
    ndarray, shape (..., 2, 3 m)
        Columns ordered ``x, y, r`` per disk.
    """
    block = (
        basis[..., None, :, None] * a0[..., :, None, :]
        + dbasis[..., None, :, None] * a1[..., :, None, :]
    )
    return block.reshape(block.shape[:-3] + (2, -1))


def _real_array(x, name: str) -> np.ndarray:
    """``x`` as a float array, or a :class:`ParameterError` naming the argument."""
    try:
        out = np.asarray(x, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(
            f"{name} must be a number or an array of numbers, got {x!r:.60}"
        ) from None
    return out


def _broadcast_uv(u, v) -> tuple[np.ndarray, np.ndarray]:
    """``u`` and ``v`` as float arrays of one shape; ``v`` checked to lie in [-1, 1].

    The region of eq. (4) is ``v`` from -1 (one envelope side) to 1 (the other); beyond,
    the formula gives points outside the region.
    """
    u, v = _real_array(u, "u"), _real_array(v, "v")
    if not np.all(np.abs(v) <= 1.0 + 1e-12):  # NaN fails too
        raise ParameterError("v must lie in [-1, 1] (from one envelope side to the other)")
    try:
        return tuple(np.broadcast_arrays(u, v))
    except ValueError:
        raise ParameterError(
            f"u and v must broadcast to one shape, got {u.shape} and {v.shape}"
        ) from None


class DiskBSpline:
    """A disk B-spline curve: control disks ``[x, y, r]`` on a clamped B-spline basis.

    Parameters
    ----------
    disks : array_like, shape (N, 3)
        Control disks, one ``[x, y, r]`` row each, with ``r > 0``.
    degree : int, default 3
        Polynomial degree of the basis, ``1 <= degree < N``.
    knots : array_like, shape (N + degree + 1,), optional
        Clamped, non-decreasing knot vector. Default: clamped uniform on [0, 1].

    Raises
    ------
    CurveError
        For wrong shapes, non-finite values, radii ``<= 0``, too few disks, bad knots, or a
        curve whose envelope does not exist somewhere (``|r'(u)| >= |c'(u)|``).

    Notes
    -----
    The region is eq. (4) of the paper,

    .. math:: s(u, v) = c - v^2 \\frac{r r'}{|c'|} T + v r \\sqrt{1 - (v r' / |c'|)^2} N,

    whose sides ``v = +-1`` are the envelope of the disk family. Generalized coordinates
    are ordered ``p = [x0, y0, r0, x1, y1, r1, ...]``.

    Examples
    --------
    >>> import numpy as np
    >>> from ddbsc import DiskBSpline
    >>> curve = DiskBSpline([[0, 0, 0.1], [1, 1, 0.2], [2, 0, 0.2], [3, 1, 0.1]])
    >>> curve.evaluate(0.5, 1.0).shape
    (2,)
    >>> J = curve.jacobian(0.5, 1.0)
    >>> bool(np.allclose(J @ curve.p, curve.evaluate(0.5, 1.0)))
    True
    """

    def __init__(self, disks, degree: int = 3, knots=None):
        disks = real_array(disks, "disks must be an (N, 3) array of numbers [x, y, r]")
        if disks.ndim != 2 or disks.shape[1] != 3:
            raise CurveError(f"disks must be an (N, 3) array of [x, y, r], got shape {disks.shape}")
        if not _is_positive_integer(degree):
            raise CurveError(f"degree must be a positive integer, got {degree!r}")
        degree = int(degree)
        n = disks.shape[0]
        if n < degree + 1:
            raise CurveError(f"a degree-{degree} curve needs at least {degree + 1} disks, got {n}")
        bad = np.flatnonzero(~np.all(np.isfinite(disks), axis=1))
        if bad.size:
            raise CurveError(f"disk {bad[0]} has non-finite values {disks[bad[0]].tolist()}")
        bad = np.flatnonzero(disks[:, 2] <= 0)
        if bad.size:
            raise CurveError(f"radius must be > 0, but disk {bad[0]} has r = {disks[bad[0], 2]}")
        big = np.flatnonzero(np.abs(disks).max(axis=1) > MAX_COORDINATE)
        if big.size:
            raise CurveError(
                f"disk {big[0]} has a coordinate beyond {MAX_COORDINATE:g} "
                f"({disks[big[0]].tolist()}): its squares overflow; rescale the curve"
            )
        if knots is None:
            knots = clamped_uniform_knots(n, degree)
        knots = validate_knots(knots, n, degree)
        disks.setflags(write=False)
        knots.setflags(write=False)
        self._disks = disks
        self._knots = knots
        self._degree = degree
        self.check_region()

    # -- construction -------------------------------------------------------------------
    @property
    def disks(self) -> np.ndarray:
        """Control disks, read-only array of shape (N, 3)."""
        return self._disks

    @property
    def degree(self) -> int:
        return self._degree

    @property
    def knots(self) -> np.ndarray:
        """Knot vector, read-only array of shape (N + degree + 1,)."""
        return self._knots

    @property
    def n_disks(self) -> int:
        return self._disks.shape[0]

    @property
    def domain(self) -> tuple[float, float]:
        """Parameter interval ``(u_min, u_max)``."""
        return float(self._knots[0]), float(self._knots[-1])

    @property
    def p(self) -> np.ndarray:
        """Generalized coordinates ``[x0, y0, r0, x1, ...]``, a new array of shape (3N,)."""
        return self._disks.ravel().copy()

    @classmethod
    def construct_fast(cls, disks: np.ndarray, degree: int, knots: np.ndarray) -> DiskBSpline:
        """A curve from arrays already known to be valid, without any check.

        Like scipy's ``BSpline.construct_fast``: for code that has checked the state itself
        (the time loop does, with :class:`ddbsc.geometry.validity.StateCheck`, which accepts exactly
        what ``__init__`` accepts). Nothing is copied or validated: ``disks`` (N, 3) float,
        ``knots`` (N + degree + 1,) float and ``degree`` must be what ``__init__`` would
        have made of them, or the curve's methods give wrong results.
        """
        curve = object.__new__(cls)
        curve._disks, curve._degree, curve._knots = disks, int(degree), knots
        return curve

    @classmethod
    def fit(cls, points, radii, degree: int = 3, tol: float | None = None) -> DiskBSpline:
        """Least-squares fit to sampled disks of a stroke, within ``tol``, with an envelope.

        ``points`` (m, 2) along the stroke, ``radii`` (m,); see
        :func:`ddbsc.geometry.fit.fit`, which also returns the fit's error.
        """
        from .fit import fit

        return fit(cls, points, radii, degree, tol).curve

    def with_p(self, p) -> DiskBSpline:
        """The same basis with new coordinates ``p`` of shape (3N,); validated like ``__init__``."""
        p = np.asarray(p, dtype=float)
        if p.shape != (3 * self.n_disks,):
            raise CurveError(f"p must have shape ({3 * self.n_disks},), got {p.shape}")
        return DiskBSpline(p.reshape(-1, 3), self._degree, self._knots)

    def __repr__(self) -> str:
        return f"DiskBSpline(n_disks={self.n_disks}, degree={self.degree}, domain={self.domain})"

    # -- evaluation ---------------------------------------------------------------------
    def _check_u(self, u) -> np.ndarray:
        u = _real_array(u, "u")
        lo, hi = self.domain
        tol = 1e-12 * (hi - lo)
        if np.any(~np.isfinite(u)) or np.any(u < lo - tol) or np.any(u > hi + tol):
            raise CurveError(f"u must lie in the domain [{lo}, {hi}]")
        return np.clip(u, lo, hi)

    def basis(self, u, nderiv: int = 1):
        """Active basis functions at ``u``.

        Returns
        -------
        first : ndarray of int, shape (...)
            Index of the first active disk; disks ``first .. first + degree`` are active.
        ders : ndarray, shape (..., nderiv + 1, degree + 1)
            Basis values (``ders[..., 0, :]``) and u-derivatives.
        """
        span, ders = basis_derivatives(self._knots, self._degree, self._check_u(u), nderiv)
        return span - self._degree, ders

    def _derivatives(self, u, nderiv: int, disks=None):
        """Values and u-derivatives of ``[x, y, r](u)``, shape (..., nderiv + 1, 3)."""
        first, ders = self.basis(u, nderiv)
        disks = self._disks if disks is None else disks
        local = disks[first[..., None] + np.arange(self._degree + 1)]
        return np.einsum("...dj,...jk->...dk", ders, local)

    def skeleton(self, u, nu: int = 0) -> np.ndarray:
        """Skeleton ``c(u)`` or its ``nu``-th u-derivative, shape (..., 2)."""
        return self._derivatives(u, nu)[..., nu, :2]

    def radius(self, u, nu: int = 0) -> np.ndarray:
        """Radius ``r(u)`` or its ``nu``-th u-derivative, shape (...)."""
        return self._derivatives(u, nu)[..., nu, 2]

    def evaluate(self, u, v, disks=None) -> np.ndarray:
        """Region point ``s(u, v)`` of eq. (4), shape ``broadcast(u, v).shape + (2,)``.

        ``disks`` (shape (N, 3), possibly complex) replaces the control disks without
        validation; it exists for differentiation.
        """
        u, v = _broadcast_uv(u, v)
        d = self._derivatives(u, 1, disks)
        return region_point(d[..., 0, :2], d[..., 1, :2], d[..., 0, 2], d[..., 1, 2], v)

    def jacobian_local(self, u, v, disks=None):
        """Compact Jacobian: only the ``degree + 1`` active disks.

        Returns
        -------
        first : ndarray of int, shape (...)
            First active disk; the block's columns ``3j .. 3j + 2`` belong to disk
            ``first + j``.
        block : ndarray, shape (..., 2, 3 (degree + 1))
        """
        u, v = _broadcast_uv(u, v)
        shape, p = u.shape, self._degree
        # The same arithmetic as ``basis`` + ``jacobian_coefficients`` + ``local_jacobian``,
        # done on flat arrays with the points axis last (contiguous, so fast) and transposed
        # once at the end; for real disks the result is the same to the last bit.
        span, rows = basis_rows(self._knots, p, self._check_u(u).ravel(), 1)
        first = span - p
        coords = (self._disks if disks is None else np.asarray(disks)).T  # x, y, r rows
        local = [[coords[k][first + j] for k in range(3)] for j in range(p + 1)]
        r = dx = dy = dr = 0.0
        for j in range(p + 1):
            r = r + rows[0, j] * local[j][2]
            dx = dx + rows[1, j] * local[j][0]
            dy = dy + rows[1, j] * local[j][1]
            dr = dr + rows[1, j] * local[j][2]
        ds_dr, ds_ddr, ds_ddc = coefficient_entries(dx, dy, r, dr, v.ravel())
        dtype = np.result_type(rows, *ds_dr, *ds_ddr)
        out = np.empty((2, p + 1, 3, first.size), dtype=dtype)
        for j in range(p + 1):
            b, db = rows[0, j], rows[1, j]
            for i in range(2):
                for k in range(2):
                    np.multiply(db, ds_ddc[i][k], out=out[i, j, k])
                out[i, j, i] += b
                out[i, j, 2] = b * ds_dr[i] + db * ds_ddr[i]
        block = np.ascontiguousarray(out.transpose(3, 0, 1, 2))
        return first.reshape(shape), block.reshape(shape + (2, 3 * (p + 1)))

    def derivatives(self, u, v) -> np.ndarray:
        """``s`` and its exact first and second derivatives in (u, v), by jets.

        Returns
        -------
        ndarray, shape ``broadcast(u, v).shape + (6, 2)``
            ``s, s_u, s_v, s_uu, s_uv, s_vv`` (:data:`ddbsc.geometry.jets.COMPONENTS`).

        Examples
        --------
        >>> from ddbsc import DiskBSpline
        >>> curve = DiskBSpline([[0, 0, 0.1], [1, 1, 0.2], [2, 0, 0.2], [3, 1, 0.1]])
        >>> d = curve.derivatives(0.3, 0.5)
        >>> bool(abs(d[0] - curve.evaluate(0.3, 0.5)).max() < 1e-15)
        True
        """
        from .jets import region_jet

        u, v = _broadcast_uv(u, v)
        d = np.moveaxis(self._derivatives(u, 3), (-2, -1), (0, 1))  # (4, 3, ...)
        sx, sy = region_jet(d, v)
        out = np.stack([np.stack(np.broadcast_arrays(*c, u), 0)[:6] for c in (sx, sy)], -1)
        return np.moveaxis(out, 0, -2)

    def jacobian(self, u, v) -> np.ndarray:
        """Jacobian ``J = ds/dp`` of eq. (8), dense, shape (..., 2, 3N)."""
        first, block = self.jacobian_local(u, v)
        m = 3 * (self._degree + 1)
        out = np.zeros(block.shape[:-1] + (3 * self.n_disks,))
        cols = 3 * first[..., None] + np.arange(m)
        np.put_along_axis(out, np.broadcast_to(cols[..., None, :], block.shape), block, axis=-1)
        return out

    # -- validity -----------------------------------------------------------------------
    def check_points(self) -> np.ndarray:
        """Parameters at which :meth:`check_region` tests the envelope, shape (n,)."""
        breaks = np.unique(self._knots)
        t = np.linspace(0.0, 1.0, CHECK_POINTS_PER_SPAN)
        u = breaks[:-1, None] + (breaks[1:] - breaks[:-1])[:, None] * t
        return np.unique(u.ravel())

    def check_region(self, u=None) -> None:
        """Raise :class:`CurveError` where the envelope of eq. (4) does not exist.

        Parameters
        ----------
        u : array_like, optional
            Parameters to test. By default, :meth:`check_points` (a dense sample of every
            knot span including its ends, which gives the first failing sample), and then
            a proof that ``|r'| < |c'|`` holds between the samples as well.
        """
        exact = u is None
        u = self.check_points() if u is None else np.ravel(u)
        d = self._derivatives(u, 1)
        speed = np.hypot(d[:, 1, 0], d[:, 1, 1])
        scale = max(np.ptp(self._disks[:, :2], axis=0).max(), self._disks[:, 2].max())
        flat = np.flatnonzero(speed <= 1e-12 * scale)
        if flat.size:
            raise CurveError(f"zero-length tangent |c'(u)| = 0 at u = {u[flat[0]]:.6g}")
        lost = np.flatnonzero(np.abs(d[:, 1, 2]) >= speed)
        if lost.size:
            i = lost[0]
            raise CurveError(
                f"the envelope does not exist at u = {u[i]:.6g}: |r'(u)| = {abs(d[i, 1, 2]):.6g} "
                f">= |c'(u)| = {speed[i]:.6g} (the radius changes faster than the skeleton moves)"
            )
        if exact:
            self._check_envelope_between_samples()

    def _check_envelope_between_samples(self) -> None:
        """Prove ``g = |c'|^2 - r'^2 > 0`` on every knot span, not only at samples.

        On a span ``g`` is a polynomial of degree ``2 (degree - 1)``; it is positive where all
        its Bernstein coefficients are. Pieces whose coefficients are not all positive are
        halved (de Casteljau) until they are, or until a piece end has ``g <= 0`` (the
        envelope is lost there), or until :data:`ENVELOPE_MAX_DEPTH` halvings (``g`` touches
        zero, as at a cusp where ``c'`` and ``r'`` both vanish between two samples).
        """
        m = 2 * (self._degree - 1)
        breaks = np.unique(self._knots)
        lo, width = breaks[:-1], np.diff(breaks)
        tau = (np.arange(m + 1) + 0.5) / (m + 1)
        d = self._derivatives(lo[:, None] + width[:, None] * tau, 1)[..., 1, :]
        coef = _bernstein_from_values(d[..., 0] ** 2 + d[..., 1] ** 2 - d[..., 2] ** 2)
        typical = np.sqrt(np.max(d[..., 0] ** 2 + d[..., 1] ** 2))
        u_bad = None
        for _ in range(ENVELOPE_MAX_DEPTH):
            keep = coef.min(axis=-1) <= 0
            if not keep.any():
                return
            lo, width, coef = lo[keep], width[keep], coef[keep]
            ends = coef[:, [0, -1]] <= 0
            if ends.any():
                at = lo[:, None] + width[:, None] * np.array([0.0, 1.0])
                u_bad = at[ends].min()
                break
            if lo.size > 4096:  # g is round-off noise around zero on a long stretch
                break
            left, right = _halve(coef)
            lo = np.concatenate([lo, lo + 0.5 * width])
            width = np.concatenate([0.5 * width, 0.5 * width])
            coef = np.concatenate([left, right])
        if u_bad is None:
            i = np.argmin(lo)
            u_bad = lo[i] + 0.5 * width[i]
        dc = self.skeleton(u_bad, 1)
        speed, slope = float(np.hypot(*dc)), abs(float(self.radius(u_bad, 1)))
        if speed <= 1e-6 * typical:  # the round-off floor of g is about 1e-8 typical
            raise CurveError(
                f"zero-length tangent: |c'(u)| = {speed:.3g} nearly vanishes at u = {u_bad:.6g} "
                "(a cusp of the skeleton)"
            )
        raise CurveError(
            f"the envelope does not exist at u = {u_bad:.6g}: |r'(u)| = {slope:.6g} "
            f"is not below |c'(u)| = {speed:.6g} (the radius changes faster than the skeleton "
            "moves)"
        )
