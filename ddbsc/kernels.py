"""Compiled (numba) kernels of the Gauss assembly; the numpy kernels in ``assembly`` are the
reference they are tested against (``tests/test_kernels.py``).

:func:`gauss_blocks` computes, for every strand and knot span, the dense blocks
``sum w J_t^T J_t`` of M, D and K on a :meth:`ddbsc.assembly.Grid.gauss` grid (or adds them
straight into each strand's full matrices): the same arithmetic as
``AssemblyPlan.exact_coefficients``, ``_exact_rows`` and ``_exact_gram``, but point by point
in scalar code, with the jets of :mod:`ddbsc.jets` written out as 6-tuples
``(f, f_u, f_v, f_uu, f_uv, f_vv)``. It skips the temporaries of the numpy path, which
dominate its cost for one strand (hundreds of small array operations per step).
:func:`inertia`, :func:`integrate_jt`, :func:`tangent_and_radius_rate` and
:func:`dense_blocks` do the same for the inertia term, ``int J^T f``, the envelope check and
the scatter of span blocks.

numba is optional: without it (or with ``DDBSC_KERNEL=numpy`` in the environment)
:data:`AVAILABLE` is False and the plans use the numpy kernels.
"""

from __future__ import annotations

import math
import os
import threading

import numpy as np

try:
    if os.environ.get("DDBSC_KERNEL", "").lower() == "numpy":
        raise ImportError("DDBSC_KERNEL=numpy")
    import numba
except ImportError:  # pragma: no cover - exercised where numba is absent
    numba = None

_PARALLEL_LOCK = threading.Lock()

#: True when the compiled kernel can be used.
AVAILABLE = numba is not None
#: numba options: IEEE arithmetic kept (no fastmath), but numpy's error model, so that a
#: division is not a branch (a zero divisor gives inf/nan: the state checks of a step find
#: non-finite coordinates and energies, and a solve refuses non-finite matrices).
OPTIONS = {"cache": True, "error_model": "numpy"}


def _jit(**options):
    if numba is None:  # pragma: no cover
        return lambda f: f
    return numba.njit(**OPTIONS, **options)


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
def _mul_u(a, g):
    """``a * g`` for a jet ``g`` that depends on u only (its v components are zero)."""
    f, fu, fv, fuu, fuv, fvv = a
    g0, gu, _, guu, _, _ = g
    return (
        f * g0,
        fu * g0 + f * gu,
        fv * g0,
        fuu * g0 + 2.0 * fu * gu + f * guu,
        fuv * g0 + fv * gu,
        fvv * g0,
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


@_jit()
def _u_factors(d):
    """Jets of the u-only factors of ``curve._coefficient_entries`` from d (4, 3)."""
    zero = 0.0
    dcx = (d[1, 0], d[2, 0], zero, d[3, 0], zero, zero)
    dcy = (d[1, 1], d[2, 1], zero, d[3, 1], zero, zero)
    r = (d[0, 2], d[1, 2], zero, d[2, 2], zero, zero)
    dr = (d[1, 2], d[2, 2], zero, d[3, 2], zero, zero)
    inv_a = _recip(_sqrt(_add(_mul(dcx, dcx), _mul(dcy, dcy))))
    t0, t1 = _mul(dcx, inv_a), _mul(dcy, inv_a)
    n0, n1 = _scale(t1, -1.0), t0
    t = (t0, t1)
    n = (n0, n1)
    # Entry (i, k) of ds/dc' is alpha nn_tt + beta gamma nt - beta S tn.
    nn_tt = (
        _add(_mul(n0, n0), _scale(_mul(t0, t0), -1.0)),
        _add(_mul(n0, n1), _scale(_mul(t0, t1), -1.0)),
        _add(_mul(n1, n0), _scale(_mul(t1, t0), -1.0)),
        _add(_mul(n1, n1), _scale(_mul(t1, t1), -1.0)),
    )
    nt = (_mul(n0, t0), _mul(n0, t1), _mul(n1, t0), _mul(n1, t1))
    tn = (_mul(t0, n0), _mul(t0, n1), _mul(t1, n0), _mul(t1, n1))
    r_a = _mul(r, inv_a)
    dr_a = _mul(dr, inv_a)
    r_dr_a2 = _mul(r_a, dr_a)
    return t, n, nn_tt, nt, tn, r_a, dr_a, r_dr_a2


@_jit()
def _point_coefficients(u_factors, v, a0, a1):
    """Fill a0, a1 (6, 2, 3): ``A0, A1`` and their derivatives at one point (u, v)."""
    t, n, nn_tt, nt, tn, r_a, dr_a, r_dr_a2 = u_factors
    vj = (v, 0.0, 1.0, 0.0, 0.0, 0.0)
    v2 = (v * v, 0.0, 2.0 * v, 0.0, 0.0, 2.0)
    w = _mul_u(vj, dr_a)
    w2 = _mul(w, w)
    root = _sqrt((1.0 - w2[0], -w2[1], -w2[2], -w2[3], -w2[4], -w2[5]))
    inv_root = _recip(root)
    alpha = _scale(_mul_u(v2, r_dr_a2), -1.0)
    beta = _mul_u(vj, r_a)
    beta_gamma = _mul(beta, _mul(w2, inv_root))
    beta_root = _scale(_mul(beta, root), -1.0)
    c_dr = _scale(_mul_u(v2, dr_a), -1.0)
    c_n = _mul(vj, root)
    c_t2 = _scale(_mul_u(v2, r_a), -1.0)
    c_n2 = _mul(c_t2, _mul(w, inv_root))
    for i in range(2):
        ds_dr = _add(_mul_u(c_dr, t[i]), _mul_u(c_n, n[i]))
        ds_ddr = _add(_mul_u(c_t2, t[i]), _mul_u(c_n2, n[i]))
        for k in range(2):
            e = 2 * i + k
            ddc = _add(
                _mul_u(alpha, nn_tt[e]), _add(_mul_u(beta_gamma, nt[e]), _mul_u(beta_root, tn[e]))
            )
            for c in range(6):
                a1[c, i, k] = ddc[c]
        for c in range(6):
            a0[c, i, 0] = 0.0
            a0[c, i, 1] = 0.0
            a0[c, i, 2] = ds_dr[c]
            a1[c, i, 2] = ds_ddr[c]
    a0[0, 0, 0] = 1.0
    a0[0, 1, 1] = 1.0


# Component index of the derivative of order (a, b), as jets.INDEX.
_INDEX = np.array([[0, 2, 5], [1, 4, -1], [3, -1, -1]], dtype=np.int64)
_COMB = np.array([[1, 0, 0, 0], [1, 1, 0, 0], [1, 2, 1, 0]], dtype=np.float64)


@_jit()
def _accumulate(gram, row, a0, a1, a, b, w):
    """``gram += w B^T B`` (upper triangle) for the derivative (a, b) of J at one point.

    ``d^a/du^a d^b/dv^b J_j = sum_i N_j^(i) B_i``; B's columns are (basis order i,
    coordinate c) at ``3 i + c``, ``i <= a + 1``. ``row`` (12,) is work space.
    """
    size = 3 * (a + 2)
    for r in range(2):
        for i in range(a + 2):
            for c in range(3):
                value = 0.0
                if i <= a:
                    value += _COMB[a, i] * a0[_INDEX[a - i, b], r, c]
                if i >= 1:
                    value += _COMB[a, i - 1] * a1[_INDEX[a - i + 1, b], r, c]
                row[3 * i + c] = value
        for p in range(size):
            x = w * row[p]
            if x != 0.0:
                for q in range(p, size):
                    gram[p, q] += x * row[q]


@_jit()
def _congruence(block, base, disk_major, gram, basis, orders, m1, z):
    """``block += T^T G T`` with ``T[(i, c), (c', j)] = N_j^(i) delta(c, c')``.

    ``gram`` (3 orders, 3 orders) holds its upper triangle; z is work space. The result's
    entry for (c, j) goes to row ``c m1 + j`` of ``block``, or with ``disk_major`` to row
    ``base + 3 j + c`` (a strand's full matrix; columns alike).
    """
    size = 3 * orders
    for p in range(size):
        for q in range(p):
            gram[p, q] = gram[q, p]
    # z[(i, c), (c', j)] = sum_i' G[(i, c), (i', c')] N_j^(i')
    for p in range(size):
        for c in range(3):
            for j in range(m1):
                acc = 0.0
                for i in range(orders):
                    acc += gram[p, 3 * i + c] * basis[i, j]
                z[p, c * m1 + j] = acc
    for c in range(3):
        for j in range(m1):
            out = base + 3 * j + c if disk_major else c * m1 + j
            for q in range(3 * m1):
                acc = 0.0
                for i in range(orders):
                    acc += basis[i, j] * z[3 * i + c, q]
                col = base + 3 * (q % m1) + q // m1 if disk_major else q
                block[out, col] += acc


@_jit()
def _job(
    s, cell, disks, first, ders, v, w_mu, w_gamma, terms, w_terms, per_cell, out, coef, disk_major
):
    """The blocks of strand s, knot span ``cell``; see :func:`gauss_blocks`."""
    m1 = ders.shape[2]
    damping = w_gamma.shape[0] > 0
    orders = 2
    for t in range(terms.shape[0]):
        orders = max(orders, terms[t, 0] + 2)
    d = np.zeros((4, 3))
    a0 = np.empty((6, 2, 3))
    a1 = np.empty((6, 2, 3))
    row = np.empty(12)
    z = np.empty((12, 3 * m1))
    g_m = np.empty((6, 6))
    g_d = np.empty((6, 6))
    g_k = np.empty((12, 12))
    for point in range(cell * per_cell, (cell + 1) * per_cell):
        basis = ders[point]
        d[:] = 0.0
        for o in range(4):
            for j in range(m1):
                for c in range(3):
                    d[o, c] += basis[o, j] * disks[s, first[point] + j, c]
        u_factors = _u_factors(d)
        g_m[:] = 0.0
        g_d[:] = 0.0
        g_k[:] = 0.0
        for iv in range(v.size):
            _point_coefficients(u_factors, v[iv], a0, a1)
            coef[0, s, point, iv] = a0[0]
            coef[1, s, point, iv] = a1[0]
            _accumulate(g_m, row, a0, a1, 0, 0, w_mu[point, iv])
            if damping:
                _accumulate(g_d, row, a0, a1, 0, 0, w_gamma[point, iv])
            for t in range(terms.shape[0]):
                # Literal orders, so that each term's loops are compiled for its sizes
                # (measured 1.6x against passing terms[t] through).
                w = w_terms[t, point, iv]
                a, b = terms[t, 0], terms[t, 1]
                if a == 1 and b == 0:
                    _accumulate(g_k, row, a0, a1, 1, 0, w)
                elif a == 0 and b == 1:
                    _accumulate(g_k, row, a0, a1, 0, 1, w)
                elif a == 2 and b == 0:
                    _accumulate(g_k, row, a0, a1, 2, 0, w)
                elif a == 1 and b == 1:
                    _accumulate(g_k, row, a0, a1, 1, 1, w)
                elif a == 0 and b == 2:
                    _accumulate(g_k, row, a0, a1, 0, 2, w)
                else:  # pragma: no cover - every term of STIFFNESS_TERMS is listed above
                    _accumulate(g_k, row, a0, a1, a, b, w)
        # out is (3, S spans, m, m) span blocks, or with disk_major (3, S, 3N, 3N) matrices.
        if disk_major:
            target, base = s, 3 * first[cell * per_cell]
        else:
            target, base = s * (ders.shape[0] // per_cell) + cell, 0
        _congruence(out[0, target], base, disk_major, g_m, basis, 2, m1, z)
        if damping:
            _congruence(out[1, target], base, disk_major, g_d, basis, 2, m1, z)
        if orders == 4:  # a literal, like the term orders above: measured 1.2x
            _congruence(out[2, target], base, disk_major, g_k, basis, 4, m1, z)
        elif terms.shape[0] > 0:
            _congruence(out[2, target], base, disk_major, g_k, basis, orders, m1, z)


def _blocks(disks, first, ders, v, w_mu, w_gamma, terms, w_terms, per_cell, out, coef, disk_major):
    """Serial loop over (strand, span) jobs."""
    n_cells = ders.shape[0] // per_cell
    for job in range(disks.shape[0] * n_cells):
        args = (disks, first, ders, v, w_mu, w_gamma, terms, w_terms, per_cell, out, coef)
        _job(job // n_cells, job % n_cells, *args, disk_major)


def _blocks_threads(
    disks, first, ders, v, w_mu, w_gamma, terms, w_terms, per_cell, out, coef, disk_major
):
    """The loop of :func:`_blocks` over numba's threads.

    Span blocks: one job per (strand, span), each writing its own block. Full matrices
    (``disk_major``): one job per strand, its spans in turn, since neighbouring spans
    add into the same entries.
    """
    n_cells = ders.shape[0] // per_cell
    per_job = n_cells if disk_major else 1
    args = (disks, first, ders, v, w_mu, w_gamma, terms, w_terms, per_cell, out, coef)
    for job in numba.prange(disks.shape[0] * n_cells // per_job):
        for k in range(per_job):
            index = job * per_job + k
            _job(index // n_cells, index % n_cells, *args, disk_major)


@_jit()
def _spread(out, g0, g1, basis, first, m1):
    """``out[first + j] += N_j g0 + N_j' g1`` for the active disks of one u-point."""
    for j in range(m1):
        for c in range(3):
            out[first + j, c] += basis[0, j] * g0[c] + basis[1, j] * g1[c]


def _integrate_jt(coef, fw, ders, first, out):
    """Kernel body of :func:`integrate_jt`."""
    n_strands, nu, nv = fw.shape[:3]
    m1 = ders.shape[2]
    for s in range(n_strands):
        g0 = np.empty(3)
        g1 = np.empty(3)
        for point in range(nu):
            g0[:] = 0.0
            g1[:] = 0.0
            for iv in range(nv):
                for c in range(3):
                    for i in range(2):
                        g0[c] += coef[0, s, point, iv, i, c] * fw[s, point, iv, i]
                        g1[c] += coef[1, s, point, iv, i, c] * fw[s, point, iv, i]
            _spread(out[s], g0, g1, ders[point], first[point], m1)


def _inertia(disks, rates, coef, ders, first, v, w_mu, out):
    """Kernel body of :func:`inertia`."""
    n_strands = disks.shape[0]
    nu, _, m1 = ders.shape
    for s in range(n_strands):
        d = np.zeros((2, 3))
        e = np.zeros((2, 3))
        g0 = np.empty(3)
        g1 = np.empty(3)
        for point in range(nu):
            basis = ders[point]
            d[:] = 0.0
            e[:] = 0.0
            for o in range(2):
                for j in range(m1):
                    for c in range(3):
                        d[o, c] += basis[o, j] * disks[s, first[point] + j, c]
                        e[o, c] += basis[o, j] * rates[s, first[point] + j, c]
            # Jets in the direction p' only (slot 1 first, slot 3 second derivative).
            dcx = (d[1, 0], e[1, 0], 0.0, 0.0, 0.0, 0.0)
            dcy = (d[1, 1], e[1, 1], 0.0, 0.0, 0.0, 0.0)
            r = (d[0, 2], e[0, 2], 0.0, 0.0, 0.0, 0.0)
            dr = (d[1, 2], e[1, 2], 0.0, 0.0, 0.0, 0.0)
            inv_a = _recip(_sqrt(_add(_mul(dcx, dcx), _mul(dcy, dcy))))
            t0, t1 = _mul(dcx, inv_a), _mul(dcy, inv_a)
            r_dr_a = _mul(_mul(r, dr), inv_a)
            dr_a = _mul(dr, inv_a)
            g0[:] = 0.0
            g1[:] = 0.0
            for iv in range(v.size):
                vv = v[iv]
                w = _scale(dr_a, vv)
                w2 = _mul(w, w)
                root = _sqrt((1.0 - w2[0], -w2[1], -w2[2], -w2[3], -w2[4], -w2[5]))
                along = _scale(r_dr_a, -vv * vv)
                across = _scale(_mul(r, root), vv)
                # s = c + along t + across n; c is linear in the direction, so s'' is:
                sx = _add(_mul(along, t0), _scale(_mul(across, t1), -1.0))[3]
                sy = _add(_mul(along, t1), _mul(across, t0))[3]
                fx, fy = w_mu[point, iv] * sx, w_mu[point, iv] * sy
                for c in range(3):
                    g0[c] += coef[0, s, point, iv, 0, c] * fx + coef[0, s, point, iv, 1, c] * fy
                    g1[c] += coef[1, s, point, iv, 0, c] * fx + coef[1, s, point, iv, 1, c] * fy
            _spread(out[s], g0, g1, basis, first[point], m1)


def _derivatives(disks, first, dbasis, speed, dr):
    """Kernel body of :func:`tangent_and_radius_rate`; returns the first flat index where
    ``|r'| < |c'|`` fails, or -1."""
    m1 = dbasis.shape[1]
    bad = -1
    for s in range(disks.shape[0]):
        for point in range(dbasis.shape[0]):
            x = y = r = 0.0
            for j in range(m1):
                b = dbasis[point, j]
                x += b * disks[s, first[point] + j, 0]
                y += b * disks[s, first[point] + j, 1]
                r += b * disks[s, first[point] + j, 2]
            speed[s, point] = math.hypot(x, y)  # no overflow of x^2 + y^2
            dr[s, point] = r
            if bad < 0 and not abs(r) < speed[s, point]:
                bad = s * dbasis.shape[0] + point
    return bad


def _dense(blocks, lo, out):
    """Kernel body of :func:`dense_blocks`."""
    n_mats, n_strands, n_cells, size, _ = blocks.shape
    m1 = size // 3
    for k in range(n_mats):
        for s in range(n_strands):
            for cell in range(n_cells):
                base = 3 * lo[cell]
                for p in range(size):
                    row = base + 3 * (p % m1) + p // m1  # (coordinate, disk) -> disk-major
                    for q in range(size):
                        out[k, s, row, base + 3 * (q % m1) + q // m1] += blocks[k, s, cell, p, q]


if numba is not None:
    _derivatives_serial = numba.njit(**OPTIONS)(_derivatives)
    _dense_serial = numba.njit(**OPTIONS)(_dense)
    _blocks_serial = numba.njit(**OPTIONS)(_blocks)
    # A function of its own, so that its compiled code has its own cache entry.
    _blocks_parallel = numba.njit(parallel=True, **OPTIONS)(_blocks_threads)
    _integrate_jt_serial = numba.njit(**OPTIONS)(_integrate_jt)
    _inertia_serial = numba.njit(**OPTIONS)(_inertia)


def gauss_blocks(disks, first, ders, v, w_mu, w_gamma, terms, w_terms, per_cell, dense=False):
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
    dense : bool
        Write each strand's full matrices instead of span blocks.

    Returns
    -------
    blocks : ndarray, shape (3, S, spans, 3 (k + 1), 3 (k + 1)), or (3, S, 3N, 3N) if dense
        M, D (zeros unless computed) and K: span blocks with columns ordered (coordinate,
        disk), or full matrices.
    coefficients : ndarray, shape (2, S, nu, nv, 2, 3)
        ``A0, A1`` at the points (as ``curve.jacobian_coefficients``).
    """
    nu, _, m1 = ders.shape
    n_strands = disks.shape[0]
    n_cells = nu // per_cell
    if dense:
        out = np.zeros((3, n_strands, 3 * disks.shape[1], 3 * disks.shape[1]))
    else:
        out = np.zeros((3, n_strands * n_cells, 3 * m1, 3 * m1))
    coef = np.empty((2, n_strands, nu, v.size, 2, 3))
    jobs = n_strands if dense else n_strands * n_cells
    kernel = (
        _blocks_parallel
        if jobs >= PARALLEL_JOBS and numba.get_num_threads() > 1
        else _blocks_serial
    )
    if kernel is _blocks_serial:
        kernel(disks, first, ders, v, w_mu, w_gamma, terms, w_terms, per_cell, out, coef, dense)
    else:
        # numba's fallback threading layer (workqueue) aborts on concurrent parallel calls
        # from several Python threads (a threaded Dask worker, say): one at a time.
        with _PARALLEL_LOCK:
            kernel(disks, first, ders, v, w_mu, w_gamma, terms, w_terms, per_cell, out, coef, dense)
    if not dense:
        out = out.reshape(3, n_strands, n_cells, 3 * m1, 3 * m1)
    return out, coef


def integrate_jt(coef, fw, ders, first, n_disks):
    """``sum w J^T f`` over the points, per strand.

    Parameters
    ----------
    coef : ndarray, shape (2, S, nu, nv, 2, 3)
        ``A0, A1`` at the points.
    fw : ndarray, shape (S, nu, nv, 2)
        Values times weights.
    ders : ndarray, shape (nu, >= 2, k + 1)
    first : ndarray of int, shape (nu,)
    n_disks : int

    Returns
    -------
    ndarray, shape (S, N, 3)
    """
    out = np.zeros((fw.shape[0], n_disks, 3))
    _integrate_jt_serial(coef, fw, ders, first, out)
    return out


def inertia(disks, rates, coef, ders, first, v, w_mu):
    """The inertia term ``int mu J^T (J' p')`` per strand, shape (S, N, 3).

    ``J' p' = d^2/de^2 s(p + e p')`` is taken exactly with jets in the direction p'.

    Parameters
    ----------
    disks, rates : ndarray, shape (S, N, 3)
        Coordinates p and velocities p'.
    coef : ndarray, shape (2, S, nu, nv, 2, 3)
    ders : ndarray, shape (nu, >= 2, k + 1)
    first : ndarray of int, shape (nu,)
    v : ndarray, shape (nv,)
    w_mu : ndarray, shape (nu, nv)
    """
    out = np.zeros_like(disks)
    _inertia_serial(disks, rates, coef, ders, first, v, w_mu, out)
    return out


def tangent_and_radius_rate(disks, first, dbasis):
    """``|c'|`` and ``r'`` at points, each shape (S, n), from u-derivative basis rows, and
    the first flat index where ``|r'| < |c'|`` fails (-1 if none).

    Parameters
    ----------
    disks : ndarray, shape (S, N, 3)
    first : ndarray of int, shape (n,)
    dbasis : ndarray, shape (n, k + 1)
        First derivatives of the active disks' basis functions.
    """
    shape = (disks.shape[0], dbasis.shape[0])
    speed, dr = np.empty(shape), np.empty(shape)
    bad = _derivatives_serial(disks, first, dbasis, speed, dr)
    return speed, dr, bad


def dense_blocks(blocks, lo, n_disks):
    """Per-strand dense matrices of span blocks at disks ``lo``.

    Parameters
    ----------
    blocks : ndarray, shape (K, S, spans, m, m)
        Span blocks of K matrices, columns ordered (coordinate, disk), as
        :func:`gauss_blocks` writes them.
    lo : ndarray of int, shape (spans,)
    n_disks : int

    Returns
    -------
    ndarray, shape (K, S, 3N, 3N)
    """
    out = np.zeros(blocks.shape[:2] + (3 * n_disks, 3 * n_disks))
    _dense_serial(np.ascontiguousarray(blocks), lo, out)
    return out


#: Jobs from which :func:`gauss_blocks` runs on numba's threads (a job is a (strand, span)
#: pair, or a strand when it writes full matrices). On a quiet
#: two-core machine 2 threads gave 1.95x on 100 strands (500 jobs) and 1.4x on one strand
#: of 5 spans; nothing when the other core is busy.
PARALLEL_JOBS = 4
