"""Compiled (numba) kernel of the Gauss assembly; the numpy kernels in ``assembly`` are the
reference it is tested against.

:func:`gauss_blocks` computes, for every strand and knot span, the dense blocks
``sum w J_t^T J_t`` of M, D and K on a :meth:`ddbsc.assembly.Grid.gauss` grid: the same
arithmetic as ``AssemblyPlan.exact_coefficients``, ``_exact_rows`` and ``_exact_gram``,
but point by point in scalar code, with the jets of :mod:`ddbsc.jets` written out as
6-tuples ``(f, f_u, f_v, f_uu, f_uv, f_vv)``. It skips the temporaries of the numpy path,
which dominate its cost for one strand (hundreds of small array operations per step).

numba is optional: without it (or with ``DDBSC_KERNEL=numpy`` in the environment)
:data:`AVAILABLE` is False and the plans use the numpy kernels.
"""

from __future__ import annotations

import math
import os

import numpy as np

try:
    if os.environ.get("DDBSC_KERNEL", "").lower() == "numpy":
        raise ImportError("DDBSC_KERNEL=numpy")
    import numba
except ImportError:  # pragma: no cover - exercised where numba is absent
    numba = None

#: True when the compiled kernel can be used.
AVAILABLE = numba is not None


def _jit(**options):
    if numba is None:  # pragma: no cover
        return lambda f: f
    return numba.njit(cache=True, fastmath=False, **options)


@_jit(inline="always")
def _mul(a, b):
    f, fu, fv, fuu, fuv, fvv = a
    g, gu, gv, guu, guv, gvv = b
    return (
        f * g,
        fu * g + f * gu,
        fv * g + f * gv,
        fuu * g + 2.0 * fu * gu + f * guu,
        fuv * g + fu * gv + fv * gu + f * guv,
        fvv * g + 2.0 * fv * gv + f * gvv,
    )


@_jit(inline="always")
def _add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5])


@_jit(inline="always")
def _scale(a, s):
    return (a[0] * s, a[1] * s, a[2] * s, a[3] * s, a[4] * s, a[5] * s)


@_jit(inline="always")
def _chain(a, d0, d1, d2):
    _, fu, fv, fuu, fuv, fvv = a
    return (
        d0,
        d1 * fu,
        d1 * fv,
        d2 * fu * fu + d1 * fuu,
        d2 * fu * fv + d1 * fuv,
        d2 * fv * fv + d1 * fvv,
    )


@_jit(inline="always")
def _recip(a):
    inv = 1.0 / a[0]
    return _chain(a, inv, -inv * inv, 2.0 * inv * inv * inv)


@_jit(inline="always")
def _sqrt(a):
    root = math.sqrt(a[0])
    half = 0.5 / root
    return _chain(a, root, half, -half / (2.0 * a[0]))


@_jit(inline="always")
def _entries(dcx, dcy, r, dr, v):
    """``curve._coefficient_entries`` on jets: ds/dr (2), ds/dr' (2), ds/dc' (2 x 2)."""
    a = _sqrt(_add(_mul(dcx, dcx), _mul(dcy, dcy)))
    inv_a = _recip(a)
    t0, t1 = _mul(dcx, inv_a), _mul(dcy, inv_a)
    n0, n1 = _scale(t1, -1.0), t0
    w = _mul(_mul(v, dr), inv_a)
    w2 = _mul(w, w)
    root = _sqrt((1.0 - w2[0], -w2[1], -w2[2], -w2[3], -w2[4], -w2[5]))
    v2 = _mul(v, v)
    alpha = _scale(_mul(_mul(_mul(v2, r), dr), _mul(inv_a, inv_a)), -1.0)
    beta = _mul(_mul(v, r), inv_a)
    gamma = _mul(_mul(w, w), _recip(root))
    c_dr = _scale(_mul(_mul(v2, dr), inv_a), -1.0)
    c_n = _mul(v, root)
    c_t2 = _scale(_mul(_mul(v2, r), inv_a), -1.0)
    c_n2 = _scale(_mul(_mul(_mul(v2, r), w), _recip(_mul(a, root))), -1.0)
    ds_dr = (_add(_mul(c_dr, t0), _mul(c_n, n0)), _add(_mul(c_dr, t1), _mul(c_n, n1)))
    ds_ddr = (_add(_mul(c_t2, t0), _mul(c_n2, n0)), _add(_mul(c_t2, t1), _mul(c_n2, n1)))
    beta_gamma = _mul(beta, gamma)
    beta_root = _scale(_mul(beta, root), -1.0)
    return (
        ds_dr,
        ds_ddr,
        (
            _ddc(alpha, beta_gamma, beta_root, t0, n0, t0, n0),
            _ddc(alpha, beta_gamma, beta_root, t0, n0, t1, n1),
            _ddc(alpha, beta_gamma, beta_root, t1, n1, t0, n0),
            _ddc(alpha, beta_gamma, beta_root, t1, n1, t1, n1),
        ),
    )


@_jit(inline="always")
def _ddc(alpha, beta_gamma, beta_root, ti, ni, tk, nk):
    """Entry (i, k) of ds/dc': ``alpha (n_i n_k - t_i t_k) + beta (gamma n_i t_k - S t_i n_k)``."""
    nn_tt = _add(_mul(ni, nk), _scale(_mul(ti, tk), -1.0))
    mixed = _add(_mul(beta_gamma, _mul(ni, tk)), _mul(beta_root, _mul(ti, nk)))
    return _add(_mul(alpha, nn_tt), mixed)


@_jit(parallel=False)
def _point_coefficients(d, v, a0, a1):
    """Fill a0, a1 (6, 2, 3) at one point from the u-derivatives ``d`` (4, 3) and ``v``."""
    zero = 0.0
    dcx = (d[1, 0], d[2, 0], zero, d[3, 0], zero, zero)
    dcy = (d[1, 1], d[2, 1], zero, d[3, 1], zero, zero)
    r = (d[0, 2], d[1, 2], zero, d[2, 2], zero, zero)
    dr = (d[1, 2], d[2, 2], zero, d[3, 2], zero, zero)
    vj = (v, zero, 1.0, zero, zero, zero)
    ds_dr, ds_ddr, ds_ddc = _entries(dcx, dcy, r, dr, vj)
    for c in range(6):
        for i in range(2):
            a0[c, i, 0] = 0.0
            a0[c, i, 1] = 0.0
            a0[c, i, 2] = ds_dr[i][c]
            a1[c, i, 2] = ds_ddr[i][c]
            a1[c, i, 0] = ds_ddc[2 * i][c]
            a1[c, i, 1] = ds_ddc[2 * i + 1][c]
    a0[0, 0, 0] = 1.0
    a0[0, 1, 1] = 1.0


# Component index of the derivative of order (a, b), as jets.INDEX.
_INDEX = np.array([[0, 2, 5], [1, 4, -1], [3, -1, -1]], dtype=np.int64)
_COMB = np.array([[1, 0, 0, 0], [1, 1, 0, 0], [1, 2, 1, 0]], dtype=np.float64)


@_jit(inline="always")
def _accumulate(block, jac, a0, a1, a, b, w, basis, m1):
    """``block += w J^T J`` for the derivative (a, b) of J at one point.

    ``basis`` (4, k + 1) holds N^(i) of the active disks; columns are (coordinate, disk);
    ``jac`` (2, 3 (k + 1)) is work space.
    """
    size = 3 * m1
    jac[:] = 0.0
    for i in range(a + 2):
        for r in range(2):
            for c in range(3):
                value = 0.0
                if i <= a:
                    value += _COMB[a, i] * a0[_INDEX[a - i, b], r, c]
                if i >= 1:
                    value += _COMB[a, i - 1] * a1[_INDEX[a - i + 1, b], r, c]
                if value != 0.0:
                    for j in range(m1):
                        jac[r, c * m1 + j] += value * basis[i, j]
    for r in range(2):
        for p in range(size):
            x = w * jac[r, p]
            if x != 0.0:
                for q in range(p, size):
                    block[p, q] += x * jac[r, q]


def _blocks(disks, first, ders, v, w_mu, w_gamma, terms, w_terms, per_cell, out, coef):
    """Kernel body; see :func:`gauss_blocks`."""
    n_strands = disks.shape[0]
    nu, _, m1 = ders.shape
    n_cells = nu // per_cell
    size = 3 * m1
    damping = w_gamma.shape[0] > 0
    for job in numba.prange(n_strands * n_cells):
        s = job // n_cells
        cell = job % n_cells
        d = np.zeros((4, 3))
        a0 = np.empty((6, 2, 3))
        a1 = np.empty((6, 2, 3))
        jac = np.empty((2, size))
        for point in range(cell * per_cell, (cell + 1) * per_cell):
            basis = ders[point]
            d[:] = 0.0
            for o in range(4):
                for j in range(m1):
                    for c in range(3):
                        d[o, c] += basis[o, j] * disks[s, first[point] + j, c]
            for iv in range(v.size):
                _point_coefficients(d, v[iv], a0, a1)
                coef[0, s, point, iv] = a0[0]
                coef[1, s, point, iv] = a1[0]
                _accumulate(out[0, s, cell], jac, a0, a1, 0, 0, w_mu[point, iv], basis, m1)
                if damping:
                    _accumulate(out[1, s, cell], jac, a0, a1, 0, 0, w_gamma[point, iv], basis, m1)
                for t in range(terms.shape[0]):
                    a, b = terms[t, 0], terms[t, 1]
                    w = w_terms[t, point, iv]
                    _accumulate(out[2, s, cell], jac, a0, a1, a, b, w, basis, m1)
        for k in range(3):
            blk = out[k, s, cell]
            for p in range(size):
                for q in range(p):
                    blk[p, q] = blk[q, p]


if numba is not None:
    _serial = numba.njit(cache=True)(_blocks)
    _parallel = numba.njit(cache=True, parallel=True)(_blocks)


def gauss_blocks(disks, first, ders, v, w_mu, w_gamma, terms, w_terms, per_cell):
    """Span blocks of M, D and K on a Gauss grid.

    Parameters
    ----------
    disks : ndarray, shape (S, N, 3)
    first : ndarray of int, shape (nu,)
        First active disk at each u-point.
    ders : ndarray, shape (nu, 4, k + 1)
        Basis derivatives 0..3 of the active disks.
    v : ndarray, shape (nv,)
    w_mu, w_gamma : ndarray, shape (nu, nv)
        Weighted densities; ``w_gamma`` of shape (0, nv) means D is not computed.
    terms : ndarray of int, shape (T, 2)
        Derivative orders (a, b) of the stiffness terms.
    w_terms : ndarray, shape (T, nu, nv)
    per_cell : int
        Points per knot span along u.

    Returns
    -------
    blocks : ndarray, shape (3, S, spans, 3 (k + 1), 3 (k + 1))
        M, D (zeros unless computed) and K blocks, columns ordered (coordinate, disk).
    coefficients : ndarray, shape (2, S, nu, nv, 2, 3)
        ``A0, A1`` at the points (as ``curve.jacobian_coefficients``).
    """
    nu, _, m1 = ders.shape
    n_strands = disks.shape[0]
    out = np.zeros((3, n_strands, nu // per_cell, 3 * m1, 3 * m1))
    coef = np.empty((2, n_strands, nu, v.size, 2, 3))
    kernel = _parallel if n_strands * (nu // per_cell) >= PARALLEL_JOBS else _serial
    kernel(disks, first, ders, v, w_mu, w_gamma, terms, w_terms, per_cell, out, coef)
    return out, coef


#: Jobs (strands x spans) from which the kernel runs on all cores.
PARALLEL_JOBS = 64
