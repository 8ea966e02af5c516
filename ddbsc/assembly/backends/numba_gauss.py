"""Gauss grids by compiled (numba) kernels: the default backend.

:func:`gauss_blocks` computes, for every strand and knot span, the dense blocks
``sum w (D J)^T (D J)`` of M, D and K (or adds them straight into each strand's full
matrices), point by point in scalar code. What is integrated comes from
:mod:`ddbsc.assembly.integrands` (the same functions the numpy reference runs on arrays)
and the terms from :mod:`ddbsc.assembly.terms`; only the loops are here. This skips the
temporaries of the numpy path, which dominate its cost for one strand (hundreds of small
array operations per step). :func:`inertia`, :func:`integrate_jt` and
:func:`dense_blocks` do the same for the inertia term, ``int J^T f`` and the scatter of span
blocks.

Without numba (or with ``DDBSC_KERNEL=numpy`` in the environment) :data:`AVAILABLE` is
False and plans use :class:`~ddbsc.assembly.backends.numpy_gauss.NumpyGauss`.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

import numpy as np

from ...batched import BlockDiagonal
from ...geometry.curve import coefficient_entries
from ...jit import NUMBA_CACHE, run_parallel, serial_and_threaded
from ..integrands import (
    INDEX,
    derivative_row,
    lambda_hessian,
    load_hessian,
    point_coefficients,
    rest_terms,
    second_variation,
    u_factors,
    variation_factors,
)
from .base import Backend, Blocks

try:
    if os.environ.get("DDBSC_KERNEL", "").lower() == "numpy":
        raise ImportError("DDBSC_KERNEL=numpy")
    import numba
except ImportError:  # pragma: no cover - exercised where numba is absent
    numba = None


def _drop_stale_cache() -> None:
    """Delete this module's numba cache if the integrands it compiles in have changed.

    numba keys a cached kernel on its own source file only: an edit of the files whose
    functions the kernels compile in (``integrands.py``, ``tangent_code.py``,
    ``geometry/jets.py``) would otherwise leave the old kernels in the cache. A digest of
    those files is kept beside the cache.
    """
    here = Path(__file__)
    cache = here.parent / "__pycache__"
    assembly = here.parent.parent
    sources = (here, assembly / "integrands.py", assembly / "tangent_code.py")
    sources += (assembly.parent / "geometry" / "jets.py",)
    digest = hashlib.sha256(b"".join(f.read_bytes() for f in sources)).hexdigest()
    stamp = cache / f"{here.stem}.sources"
    try:
        if stamp.read_text() == digest:
            return
    except OSError:
        pass
    try:  # where the package folder is not writable numba caches elsewhere; leave it
        for old in cache.glob(f"{here.stem}.*.nb[ic]"):
            old.unlink()
        cache.mkdir(exist_ok=True)
        stamp.write_text(digest)
    except OSError:
        pass


if numba is not None:
    _drop_stale_cache()

#: True when the compiled kernel can be used.
AVAILABLE = numba is not None
#: numba options: IEEE arithmetic kept (no fastmath), but numpy's error model, so that a
#: division is not a branch (a zero divisor gives inf/nan: the state checks of a step find
#: non-finite coordinates and energies, and a solve refuses non-finite matrices).
OPTIONS = {"cache": NUMBA_CACHE, "error_model": "numpy"}


def _jit(**options):
    if numba is None:  # pragma: no cover
        return lambda f: f
    return numba.njit(**OPTIONS, **options)


#: The closed form of :func:`ddbsc.geometry.curve.jacobian_coefficients`, for one point.
_entries = _jit()(coefficient_entries)


@_jit()
def _point_jacobian(dcx, dcy, r, dr, v, coef, s, point, iv):
    """``A0, A1`` at one point into ``coef[:, s, point, iv]`` (closed form, no jets)."""
    ds_dr, ds_ddr, ds_ddc = _entries(dcx, dcy, r, dr, v)
    for i in range(2):
        coef[0, s, point, iv, i, 0] = 1.0 if i == 0 else 0.0
        coef[0, s, point, iv, i, 1] = 1.0 if i == 1 else 0.0
        coef[0, s, point, iv, i, 2] = ds_dr[i]
        coef[1, s, point, iv, i, 0] = ds_ddc[i][0]
        coef[1, s, point, iv, i, 1] = ds_ddc[i][1]
        coef[1, s, point, iv, i, 2] = ds_ddr[i]


@_jit()
def _jets(out, basis, values, first):
    """``out[o] = sum_j N_j^(o) values[first + j]`` for the orders o of ``out`` (o, 3): the
    u-derivatives at a point of what the active disks carry (coordinates, a velocity)."""
    out[:] = 0.0
    for o in range(out.shape[0]):
        for j in range(basis.shape[1]):
            for c in range(3):
                out[o, c] += basis[o, j] * values[first + j, c]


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
                row[3 * i + c] = derivative_row(a0, a1, a, b, r, i, c)
        for p in range(size):
            x = w * row[p]
            if x != 0.0:
                for q in range(p, size):
                    gram[p, q] += x * row[q]


@_jit()
def _congruence(block, base, disk_major, gram, basis, orders, m1, z):
    """``block += T^T G T`` with ``T[(i, c), (c', j)] = N_j^(i) delta(c, c')``.

    ``gram`` (3 orders, 3 orders) holds its upper triangle; z (>= orders, >= m1) is work
    space. The result's entry for (c, j) goes to row ``c m1 + j`` of ``block``, or with
    ``disk_major`` to row ``base + 3 j + c`` (a strand's full matrix; columns alike).

    One coordinate pair (c, c') at a time, the block ``N^T G_cc' N`` of (orders, orders)
    Gram entries: the products and their order of the whole ``T^T G T`` (the same numbers
    to the last bit), without an index division in the inner loops (measured 1.1x on the
    kernel). Every pair is computed; the fixed-size congruences of cubics
    (:func:`_fixed_congruence`) take (c', c) as the transpose of (c, c').
    """
    size = 3 * orders
    for p in range(size):
        for q in range(p):
            gram[p, q] = gram[q, p]
    for c in range(3):
        for c2 in range(3):
            # z[i, j'] = sum_i' G[(i, c), (i', c')] N_j'^(i')
            for i in range(orders):
                for j2 in range(m1):
                    acc = 0.0
                    for i2 in range(orders):
                        acc += gram[3 * i + c, 3 * i2 + c2] * basis[i2, j2]
                    z[i, j2] = acc
            for j in range(m1):
                row = base + 3 * j + c if disk_major else c * m1 + j
                for j2 in range(m1):
                    acc = 0.0
                    for i in range(orders):
                        acc += basis[i, j] * z[i, j2]
                    col = base + 3 * j2 + c2 if disk_major else c2 * m1 + j2
                    block[row, col] += acc


def _fixed_congruence(orders: int, m1: int):
    """:func:`_congruence` compiled for ``orders`` and ``m1`` active disks, loops of constant
    length (numba takes a closure's numbers as constants), the sums over i' and i inner to
    the loops over j'. The pairs (c, c') with c' < c are taken as the transposes of (c',
    c), and the diagonal pairs' blocks are mirrored: the same T^T G T to round-off, its
    blocks exactly symmetric (measured 1.2x on the kernel of 1000 cubic strands)."""

    @_jit()
    def congruence(block, base, disk_major, gram, basis, z):
        for p in range(3 * orders):
            for q in range(p):
                gram[p, q] = gram[q, p]
        row_sum = z[orders]  # a spare row of the work space
        for c in range(3):
            for c2 in range(c, 3):
                for i in range(orders):
                    for j2 in range(m1):
                        z[i, j2] = 0.0
                    for i2 in range(orders):
                        g = gram[3 * i + c, 3 * i2 + c2]
                        for j2 in range(m1):
                            z[i, j2] += g * basis[i2, j2]
                for j in range(m1):
                    row = base + 3 * j + c if disk_major else c * m1 + j
                    for j2 in range(m1):
                        row_sum[j2] = 0.0
                    for i in range(orders):
                        b = basis[i, j]
                        for j2 in range(m1):
                            row_sum[j2] += b * z[i, j2]
                    for j2 in range(m1):
                        col = base + 3 * j2 + c2 if disk_major else c2 * m1 + j2
                        if c2 > c:  # the pair (c2, c) is this one's transpose
                            block[col, row] += row_sum[j2]
                        if c2 > c or j2 >= j:
                            block[row, col] += row_sum[j2]
                if c2 == c:  # a symmetric block: its lower triangle mirrored
                    for j in range(m1):
                        row = base + 3 * j + c if disk_major else c * m1 + j
                        for j2 in range(j):
                            col = base + 3 * j2 + c if disk_major else c * m1 + j2
                            block[row, col] = block[col, row]

    return congruence


#: Active disks of a cubic: the degree whose congruences are compiled with fixed sizes.
_CUBIC_M1 = 4
_cubic_mass = _fixed_congruence(2, _CUBIC_M1)
_cubic_stiffness = _fixed_congruence(4, _CUBIC_M1)
_cubic_rest = _fixed_congruence(3, _CUBIC_M1)  # the rest-shape terms: c'' at most


@_jit()
def _geometric(g_h, a0, a1, d, v, terms, w_t, load, lam, rotated, work):
    """``g_h += d^2 Lambda / dX^2`` (upper triangle) at one point: the geometric stiffness.

    ``Lambda = sum_t w_t F_t . D_t s - load . s`` with ``F_t = D_t s`` held fixed (``w_t``
    (T,) the weighted densities here; ``load`` (2,) a weighted distributed load, or empty).
    """
    if terms.shape[0] == 0:  # a load alone: its own, shorter Hessian (measured 2x on alpha)
        if load.size:
            load_hessian(d, v, -load[0], -load[1], work)
            for p in range(2, 6):
                for q in range(p, 6):
                    g_h[p, q] += work[p, q]
        return
    lam[:] = 0.0
    for t in range(terms.shape[0]):
        a, b = terms[t, 0], terms[t, 1]
        slot = INDEX[a, b]
        for r in range(2):
            f = 0.0
            for i in range(a + 2):
                for c in range(3):
                    f += derivative_row(a0, a1, a, b, r, i, c) * d[i, c]
            lam[2 * slot + r] += w_t[t] * f
    if load.size:
        lam[0] -= load[0]
        lam[1] -= load[1]
    lambda_hessian(d, v, lam, rotated, work)
    for p in range(12):
        for q in range(p, 12):
            g_h[p, q] += work[p, q]


@_jit()
def _job(
    s,
    cell,
    disks,
    first,
    ders,
    v,
    w_mu,
    w_gamma,
    terms,
    w_terms,
    per_cell,
    out,
    coef,
    disk_major,
    tangent,
    loads,
    ratio,
):
    """The blocks of strand s, knot span ``cell``; see :func:`gauss_blocks`."""
    m1 = ders.shape[2]
    damping = w_gamma.shape[0] > 0
    # out is (3 or 4, S spans, m, m) span blocks, or with disk_major (3 or 4, S, 3N, 3N)
    # matrices, which a strand's spans add into in turn; zeroed here, in the thread that
    # writes them (measured 1.3 ms a step of 1000 strands as np.zeros before the kernel).
    n_cells = ders.shape[0] // per_cell
    target = s if disk_major else s * n_cells + cell
    write_d = damping or not np.isnan(ratio)  # a nan ratio: D left to the caller
    if cell == 0 or not disk_major:
        for k in range(out.shape[0]):
            if k != 1 or write_d:
                out[k, target] = 0.0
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
    g_h = np.empty((12, 12))
    lam, rotated, work = np.empty(12), np.empty(12), np.empty((12, 12))
    w_t = np.empty(terms.shape[0])
    no_load = np.empty(0)
    for point in range(cell * per_cell, (cell + 1) * per_cell):
        basis = ders[point]
        _jets(d, basis, disks[s], first[point])
        factors = u_factors(d)
        g_m[:] = 0.0
        if terms.shape[0] > 0:
            g_k[:] = 0.0
        if damping:
            g_d[:] = 0.0
        if tangent:
            g_h[:] = 0.0
        for iv in range(v.size):
            point_coefficients(factors, v[iv], a0, a1)
            for r in range(2):  # element by element: a slice assignment costs more here
                for c in range(3):
                    coef[0, s, point, iv, r, c] = a0[0, r, c]
                    coef[1, s, point, iv, r, c] = a1[0, r, c]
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
            if tangent:
                for t in range(terms.shape[0]):
                    w_t[t] = w_terms[t, point, iv]
                load = loads[min(s, loads.shape[0] - 1), point, iv] if loads.shape[0] else no_load
                _geometric(g_h, a0, a1, d, v[iv], terms, w_t, load, lam, rotated, work)
        base = 3 * first[cell * per_cell] if disk_major else 0
        if m1 == _CUBIC_M1:
            _cubic_mass(out[0, target], base, disk_major, g_m, basis, z)
            if damping:
                _cubic_mass(out[1, target], base, disk_major, g_d, basis, z)
        else:
            _congruence(out[0, target], base, disk_major, g_m, basis, 2, m1, z)
            if damping:
                _congruence(out[1, target], base, disk_major, g_d, basis, 2, m1, z)
        if tangent and terms.shape[0] > 0:  # H = K + G; g_k's upper triangle before
            for p in range(12):  # _congruence mirrors it
                for q in range(p, 12):
                    g_h[p, q] += g_k[p, q]
            _congruence(out[3, target], base, disk_major, g_h, basis, 4, m1, z)
        elif tangent:  # a load's alone: c', r and r' only (basis orders 0 and 1)
            if m1 == _CUBIC_M1:
                _cubic_mass(out[3, target], base, disk_major, g_h, basis, z)
            else:
                _congruence(out[3, target], base, disk_major, g_h, basis, 2, m1, z)
        if orders == 4 and m1 == _CUBIC_M1:
            _cubic_stiffness(out[2, target], base, disk_major, g_k, basis, z)
        elif orders == 4:  # a literal, like the term orders above: measured 1.2x
            _congruence(out[2, target], base, disk_major, g_k, basis, 4, m1, z)
        elif terms.shape[0] > 0:
            _congruence(out[2, target], base, disk_major, g_k, basis, orders, m1, z)
    if not damping and write_d and (cell == n_cells - 1 or not disk_major):  # D = ratio M
        m, d = out[0, target], out[1, target]
        for i in range(m.shape[0]):
            for j in range(m.shape[1]):
                d[i, j] = ratio * m[i, j]


def _blocks(
    disks, first, ders, v, w_mu, w_gamma, terms, w_terms, per_cell, out, coef, disk_major, extra
):
    """The loop over (strand, span) jobs; ``extra`` is ``(tangent, loads, ratio)``.

    Span blocks: one job per (strand, span), each writing its own block. Full matrices
    (``disk_major``): one job per strand, its spans in turn, since neighbouring spans
    add into the same entries. Compiled serial and threaded (:data:`_blocks_parallel`).
    """
    n_cells = ders.shape[0] // per_cell
    per_job = n_cells if disk_major else 1
    tangent, loads, ratio = extra
    args = (disks, first, ders, v, w_mu, w_gamma, terms, w_terms, per_cell, out, coef)
    for job in numba.prange(disks.shape[0] * n_cells // per_job):
        for k in range(per_job):
            index = job * per_job + k
            _job(index // n_cells, index % n_cells, *args, disk_major, tangent, loads, ratio)


@_jit()
def _spread(out, g0, g1, basis, first, m1):
    """``out[first + j] += N_j g0 + N_j' g1`` for the active disks of one u-point."""
    for j in range(m1):
        for c in range(3):
            out[first + j, c] += basis[0, j] * g0[c] + basis[1, j] * g1[c]


@_jit()
def _integrate_jt_strand(s, coef, fw, ders, first, out):
    """Strand s of :func:`integrate_jt`."""
    nu, nv = fw.shape[1:3]
    m1 = ders.shape[2]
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


def _integrate_jt(coef, fw, ders, first, out):
    """Kernel body of :func:`integrate_jt`: a loop over the strands."""
    for s in numba.prange(fw.shape[0]):
        _integrate_jt_strand(s, coef, fw, ders, first, out)


@_jit()
def _inertia_strand(s, disks, rates, acc, coef, ders, first, v, w_mu, out):
    """Strand s of :func:`inertia`; ``acc`` of shape (0, N, 3) is none."""
    nu, _, m1 = ders.shape
    d = np.zeros((2, 3))
    e = np.zeros((2, 3))
    x = np.zeros((2, 3))
    g0 = np.empty(3)
    g1 = np.empty(3)
    with_acc = acc.shape[0] > 0
    for point in range(nu):
        basis = ders[point]
        _jets(d, basis, disks[s], first[point])
        _jets(e, basis, rates[s], first[point])
        if with_acc:
            _jets(x, basis, acc[s], first[point])
        factors = variation_factors(d, e)
        g0[:] = 0.0
        g1[:] = 0.0
        for iv in range(v.size):
            sx, sy = second_variation(factors, v[iv])
            for c in range(3):  # J acc = A0 x0 + A1 x1
                sx += coef[0, s, point, iv, 0, c] * x[0, c] + coef[1, s, point, iv, 0, c] * x[1, c]
                sy += coef[0, s, point, iv, 1, c] * x[0, c] + coef[1, s, point, iv, 1, c] * x[1, c]
            fx, fy = w_mu[point, iv] * sx, w_mu[point, iv] * sy
            for c in range(3):
                g0[c] += coef[0, s, point, iv, 0, c] * fx + coef[0, s, point, iv, 1, c] * fy
                g1[c] += coef[1, s, point, iv, 0, c] * fx + coef[1, s, point, iv, 1, c] * fy
        _spread(out[s], g0, g1, basis, first[point], m1)


def _inertia(disks, rates, acc, coef, ders, first, v, w_mu, out):
    """Kernel body of :func:`inertia`: a loop over the strands."""
    for s in numba.prange(disks.shape[0]):
        _inertia_strand(s, disks, rates, acc, coef, ders, first, v, w_mu, out)


@_jit()
def _coefficients_strand(s, disks, first, ders, v, coef):
    """Strand s of :func:`point_jacobians`."""
    nu = ders.shape[0]
    d = np.zeros((2, 3))
    for point in range(nu):
        _jets(d, ders[point], disks[s], first[point])
        for iv in range(v.size):
            _point_jacobian(d[1, 0], d[1, 1], d[0, 2], d[1, 2], v[iv], coef, s, point, iv)


def _coefficients(disks, first, ders, v, coef):
    """Kernel body of :func:`point_jacobians`: a loop over the strands."""
    for s in numba.prange(disks.shape[0]):
        _coefficients_strand(s, disks, first, ders, v, coef)


@_jit()
def _rest_strand(s, disks, first, ders, rest, weights, energy, force, full):
    """Strand s of :func:`rest_kernel`."""
    nu, _, m1 = ders.shape
    d = np.zeros((3, 3))
    grad, hess = np.empty(12), np.empty((12, 12))
    z = np.empty((12, 3 * m1))
    total = 0.0
    for point in range(nu):
        basis = ders[point]
        _jets(d, basis, disks[s], first[point])
        total += rest_terms(
            d,
            rest[s, point, 0],
            rest[s, point, 1],
            rest[s, point, 2],
            rest[s, point, 3],
            weights[0, point],
            weights[1, point],
            weights[2, point],
            weights[3, point],
            grad,
            hess,
        )
        for j in range(m1):
            for c in range(3):
                acc = 0.0
                for i in range(3):
                    acc += basis[i, j] * grad[3 * i + c]
                force[s, first[point] + j, c] += acc
        if m1 == _CUBIC_M1:
            _cubic_rest(full[s], 3 * first[point], True, hess, basis, z)
        else:
            _congruence(full[s], 3 * first[point], True, hess, basis, 3, m1, z)
    energy[s] = total


def _rest(disks, first, ders, rest, weights, energy, force, full):
    """Kernel body of :func:`rest_kernel`: a loop over the strands."""
    for s in numba.prange(disks.shape[0]):
        _rest_strand(s, disks, first, ders, rest, weights, energy, force, full)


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
    _dense_serial = numba.njit(**OPTIONS)(_dense)
    _blocks_serial, _blocks_parallel = serial_and_threaded(_blocks, **OPTIONS)
    _integrate_jt_serial, _integrate_jt_parallel = serial_and_threaded(_integrate_jt, **OPTIONS)
    _inertia_serial, _inertia_parallel = serial_and_threaded(_inertia, **OPTIONS)
    _coefficients_serial, _coefficients_parallel = serial_and_threaded(_coefficients, **OPTIONS)
    _rest_serial, _rest_parallel = serial_and_threaded(_rest, **OPTIONS)


def _run(serial, parallel, jobs: int, *args) -> None:
    """Run a kernel on numba's threads from :data:`PARALLEL_JOBS` jobs (see
    :func:`ddbsc.jit.run_parallel`)."""
    run_parallel(serial, parallel, jobs, PARALLEL_JOBS, *args)


def gauss_blocks(
    disks,
    first,
    ders,
    v,
    w_mu,
    w_gamma,
    terms,
    w_terms,
    per_cell,
    dense=False,
    tangent=False,
    loads=None,
    damping_ratio=0.0,
):
    """Span blocks of M, D and K (and the tangent stiffness H) on a Gauss grid.

    Parameters
    ----------
    disks : ndarray, shape (S, N, 3)
    first : ndarray of int, shape (nu,)
        First active disk at each u-point.
    ders : ndarray, shape (nu, 4, k + 1)
        Basis derivatives 0..3 of the active disks.
    v : ndarray, shape (nv,)
    w_mu, w_gamma : ndarray, shape (nu, nv)
        Weighted densities; ``w_gamma`` of shape (0, nv) means D is not integrated but
        written as ``damping_ratio`` M.
    terms : ndarray of int, shape (T, 2)
        Derivative orders (a, b) of the stiffness terms.
    w_terms : ndarray, shape (T, nu, nv)
    per_cell : int
        Points per knot span along u.
    dense : bool
        Write each strand's full matrices instead of span blocks.
    tangent : bool
        Also the tangent stiffness ``H = d(K(p) p)/dp`` (plus the load stiffness of
        ``loads``) as a fourth matrix.
    loads : ndarray, shape (S or 1, nu, nv, 2), optional
        A distributed load ``f`` times the weights: H is then the tangent of the residual
        ``K(p) p - int J^T f``, the load's own stiffness ``-d(int J^T f)/dp`` included.
    damping_ratio : float
        ``gamma / mu`` where it is constant (see ``w_gamma``); nan leaves D unwritten.

    Returns
    -------
    blocks : ndarray, shape (K, S, spans, 3 (k + 1), 3 (k + 1)), or (K, S, 3N, 3N) if dense
        M, D (unwritten for a nan ``damping_ratio``), K and with ``tangent`` H (K = 3 or
        4): span blocks with columns ordered (coordinate, disk), or full matrices.
    coefficients : ndarray, shape (2, S, nu, nv, 2, 3)
        ``A0, A1`` at the points (as ``curve.jacobian_coefficients``).
    """
    nu, _, m1 = ders.shape
    n_strands = disks.shape[0]
    n_cells = nu // per_cell
    count = 4 if tangent else 3
    if dense:  # zeroed by the jobs that write them
        out = np.empty((count, n_strands, 3 * disks.shape[1], 3 * disks.shape[1]))
    else:
        out = np.empty((count, n_strands * n_cells, 3 * m1, 3 * m1))
    if loads is None:
        loads = np.zeros((0, nu, v.size, 2))
    extra = (bool(tangent), np.ascontiguousarray(loads, dtype=float), float(damping_ratio))
    coef = np.empty((2, n_strands, nu, v.size, 2, 3))
    jobs = n_strands if dense else n_strands * n_cells
    args = (disks, first, ders, v, w_mu, w_gamma, terms, w_terms, per_cell, out, coef, dense)
    _run(_blocks_serial, _blocks_parallel, jobs, *args, extra)
    if not dense:
        out = out.reshape(count, n_strands, n_cells, 3 * m1, 3 * m1)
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
    args = (coef, fw, ders, first, out)
    _run(_integrate_jt_serial, _integrate_jt_parallel, fw.shape[0], *args)
    return out


def inertia(disks, rates, coef, ders, first, v, w_mu, acc=None):
    """The inertia term ``int mu J^T (J' p')`` per strand, shape (S, N, 3); with ``acc``
    also the mass term: ``int mu J^T (J acc + J' p') = M acc + I p'``.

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
    acc : ndarray, shape (S, N, 3), optional
        An acceleration (or any generalized vector) that M multiplies.
    """
    out = np.zeros_like(disks)
    acc = np.zeros((0,) + disks.shape[1:]) if acc is None else np.ascontiguousarray(acc)
    args = (disks, rates, acc, coef, ders, first, v, w_mu, out)
    _run(_inertia_serial, _inertia_parallel, disks.shape[0], *args)
    return out


def point_jacobians(disks, first, ders, v):
    """The point coefficients ``A0, A1`` alone (what :func:`gauss_blocks` returns beside
    the matrices, to round-off: from the closed form, not the jets), shape
    (2, S, nu, nv, 2, 3).

    Parameters
    ----------
    disks : ndarray, shape (S, N, 3)
    first : ndarray of int, shape (nu,)
    ders : ndarray, shape (nu, 4, k + 1)
    v : ndarray, shape (nv,)
    """
    coef = np.empty((2, disks.shape[0], ders.shape[0], v.size, 2, 3))
    args = (np.ascontiguousarray(disks), first, ders, v, coef)
    _run(_coefficients_serial, _coefficients_parallel, disks.shape[0], *args)
    return coef


def rest_kernel(disks, first, ders, rest, weights):
    """The rest-shape terms of every strand: energies, forces and tangents.

    Parameters
    ----------
    disks : ndarray, shape (S, N, 3)
    first : ndarray of int, shape (nu,)
    ders : ndarray, shape (nu, >= 3, k + 1)
    rest : ndarray, shape (S, nu, 4)
        The rest curve's ``a0, kappa0, r0, r0'`` at the u-points.
    weights : ndarray, shape (4, nu)
        The weights of the stretch, radius, bending and radius-gradient terms.

    Returns
    -------
    energy : ndarray, shape (S,)
    force : ndarray, shape (S, N, 3)
        ``dE/dp``.
    tangent : ndarray, shape (S, 3N, 3N)
        ``d^2 E/dp^2``.
    """
    n_strands, n_disks, _ = disks.shape
    energy, force = np.zeros(n_strands), np.zeros_like(disks)
    full = np.zeros((n_strands, 3 * n_disks, 3 * n_disks))
    ders3 = np.ascontiguousarray(ders[:, :3])
    args = (np.ascontiguousarray(disks), first, ders3, rest, weights, energy, force, full)
    _run(_rest_serial, _rest_parallel, n_strands, *args)
    return energy, force, full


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


#: Jobs from which a kernel runs on numba's threads (a job is a (strand, span) pair of
#: :func:`gauss_blocks`, or a strand when it writes full matrices, and a strand of the
#: other kernels). On a quiet two-core machine 2 threads gave 1.95x on 100 strands (500
#: jobs) and 1.4x on one strand of 5 spans; on :func:`inertia` 1.2x at 4 strands and 1.5x
#: at 32; nothing when the other core is busy.
PARALLEL_JOBS = 4


class NumbaGauss(Backend):
    """The Gauss assembly by the compiled kernels (see :mod:`ddbsc.assembly.backends`).

    With many strands of short ones (``plan.dense`` and at least :data:`PARALLEL_JOBS`
    strands) the kernel writes each strand's full matrices, a thread per strand; otherwise
    one block per (strand, knot span), a thread per span.
    """

    name = "numba"

    def __init__(self, plan):
        super().__init__(plan)
        grid, terms = plan.grid, plan.terms
        self.per_span = grid.per_span
        self.terms = np.array([t.derivative for t in terms], dtype=np.int64).reshape(-1, 2)
        self.w_terms = np.array([plan.densities[t.density] for t in terms]).reshape(
            (-1,) + grid.shape
        )
        self.w_mu = np.ascontiguousarray(plan.densities["mu"])
        self.w_gamma = np.ascontiguousarray(
            np.zeros((0, grid.shape[1]))
            if plan.damping_ratio is not None
            else plan.densities["gamma"]
        )
        self.ders = np.ascontiguousarray(plan.ders)
        self.direct = plan.dense and plan.strands >= PARALLEL_JOBS
        self._uniform = {}  # weighted uniform force fields, see weighted

    def compiled(
        self, p: np.ndarray, dense: bool = False, tangent: bool = False, loads=None, d=True
    ):
        """Blocks of M, D, K (and H) and the point coefficients; p has shape (S, 3N).

        Returns :func:`gauss_blocks`' arrays: span blocks (3 or 4, S, spans, m, m), or with
        ``dense`` each strand's full matrices (3 or 4, S, 3N, 3N), and (2, S, nu, nv, 2, 3).
        ``d=False`` with ``dense`` leaves D's slot of the full matrices unwritten where D
        is ``plan.damping_ratio`` M (for the caller to apply as that).
        """
        plan = self.plan
        disks = np.ascontiguousarray(p.reshape(p.shape[0], self.n_disks, 3), dtype=float)
        blocks, coef = gauss_blocks(
            disks,
            plan.first,
            self.ders,
            plan.grid.v,
            self.w_mu,
            self.w_gamma,
            self.terms,
            self.w_terms,
            self.per_span,
            dense,
            tangent,
            loads,
            np.nan if dense and not d else plan.damping_ratio or 0.0,
        )
        return blocks, coef

    def matrices(self, p: np.ndarray, tangent: bool = False, loads=None) -> Blocks:
        p = np.asarray(p).reshape(self.plan.strands, -1)
        if not self.direct:
            blocks, coef = self.compiled(p, False, tangent, loads)
            return Blocks(coef, cells=blocks)
        ratio = self.plan.damping_ratio  # D left to the assembly as ratio M
        blocks, coef = self.compiled(p, True, tangent, loads, d=ratio is None)
        return Blocks(coef, full=blocks, damping_ratio=ratio)

    def weighted(self, values, weights: np.ndarray, shape) -> np.ndarray:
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

    def integrate(self, coefficients, values, weights):
        fw = self.weighted(values, weights, coefficients.shape[1:-1])
        return integrate_jt(coefficients, fw, self.ders, self.plan.first, self.n_disks).ravel()

    def inertia(self, p, pdot, coefficients, acc=None):
        plan = self.plan
        shape = (plan.strands, self.n_disks, 3)
        rates = np.ascontiguousarray(np.asarray(pdot, dtype=float).reshape(shape))
        disks = np.asarray(p).reshape(shape)
        if acc is not None:
            acc = np.asarray(acc, dtype=float).reshape(shape)
        args = (self.ders, plan.first, plan.grid.v, self.w_mu)
        return inertia(disks, rates, coefficients, *args, acc=acc).ravel()

    def coefficients(self, p: np.ndarray) -> np.ndarray:
        disks = np.asarray(p, dtype=float).reshape(self.plan.strands, self.n_disks, 3)
        return point_jacobians(disks, self.plan.first, self.ders, self.plan.grid.v)

    def dense(self, cells: np.ndarray) -> tuple[BlockDiagonal, ...]:
        return tuple(
            BlockDiagonal(d) for d in dense_blocks(cells, self.plan.scatter.lo, self.n_disks)
        )
