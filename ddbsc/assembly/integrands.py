"""The pointwise integrands of the Gauss assembly, written once.

Every function here is ordinary Python on numbers *or* numpy arrays, and is also
registered with numba (:func:`numba.extending.register_jitable`): the compiled kernels
(:mod:`ddbsc.assembly.backends.gauss_numba`) call it on scalars, point by point, and the
numpy reference backend (:mod:`ddbsc.assembly.backends.gauss_numpy`) calls the very same
code on arrays of all points at once. So the two backends cannot disagree about what is
integrated; they differ only in how the sums are organised (``tests/assembly/test_kernels.py``
holds them together to 1e-12).

The closed form of J is written in jet arithmetic (:mod:`ddbsc.geometry.jets`), which
carries exact (u, v)-derivatives along, so that ``J_u, J_v, J_uu, J_uv, J_vv`` come out
exactly: no finite differences, no symbolic algebra.

The closed form is that of ``DiskBSpline.jacobian_coefficients`` (see ``docs/math.md``,
"The Jacobian in closed form"); ``tests/assembly/test_gauss.py`` checks the value components
against it and the derivatives against sympy and complex steps.
"""

from __future__ import annotations

import numpy as np

from ..geometry.jets import (  # noqa: F401 - COMPONENTS is part of this module's API
    COMPONENTS,
    jet_add,
    jet_mul,
    jet_mul_u,
    jet_recip,
    jet_scale,
    jet_sqrt,
    one_minus,
)
from ..jit import register_jitable
from .tangent_code import rotated_lambda_hessian, rotated_load_hessian, rotated_rest_terms

#: ``INDEX[a, b]``: component of the derivative of order (a, b) in (u, v), -1 if none.
INDEX = np.array([[0, 2, 5], [1, 4, -1], [3, -1, -1]], dtype=np.int64)
#: ``COMB[a, i]``: binomial coefficient C(a, i) for a <= 2.
COMB = np.array([[1, 0, 0, 0], [1, 1, 0, 0], [1, 2, 1, 0]], dtype=np.float64)


# -- the integrands -------------------------------------------------------------------
@register_jitable
def u_factors(d):
    """Jets of the factors of ``A0, A1`` that depend on u alone.

    Parameters
    ----------
    d : array, shape (4, 3, ...)
        ``[x, y, r]`` and their u-derivatives of orders 0..3 at the u-points.

    Returns
    -------
    tuple
        ``t, n, nn_tt, nt, tn, r_a, dr_a, r_dr_a2``: the unit tangent and normal, the
        products ``N_i N_k - T_i T_k``, ``N_i T_k``, ``T_i N_k`` (index ``2 i + k``),
        ``r / a``, ``r' / a`` and ``r r' / a^2`` (``a = |c'|``).
    """
    zero = 0.0
    dcx = (d[1, 0], d[2, 0], zero, d[3, 0], zero, zero)
    dcy = (d[1, 1], d[2, 1], zero, d[3, 1], zero, zero)
    r = (d[0, 2], d[1, 2], zero, d[2, 2], zero, zero)
    dr = (d[1, 2], d[2, 2], zero, d[3, 2], zero, zero)
    inv_a = jet_recip(jet_sqrt(jet_add(jet_mul(dcx, dcx), jet_mul(dcy, dcy))))
    t0, t1 = jet_mul(dcx, inv_a), jet_mul(dcy, inv_a)
    n0, n1 = jet_scale(t1, -1.0), t0
    nn_tt = (
        jet_add(jet_mul(n0, n0), jet_scale(jet_mul(t0, t0), -1.0)),
        jet_add(jet_mul(n0, n1), jet_scale(jet_mul(t0, t1), -1.0)),
        jet_add(jet_mul(n1, n0), jet_scale(jet_mul(t1, t0), -1.0)),
        jet_add(jet_mul(n1, n1), jet_scale(jet_mul(t1, t1), -1.0)),
    )
    nt = (jet_mul(n0, t0), jet_mul(n0, t1), jet_mul(n1, t0), jet_mul(n1, t1))
    tn = (jet_mul(t0, n0), jet_mul(t0, n1), jet_mul(t1, n0), jet_mul(t1, n1))
    r_a = jet_mul(r, inv_a)
    dr_a = jet_mul(dr, inv_a)
    return (t0, t1), (n0, n1), nn_tt, nt, tn, r_a, dr_a, jet_mul(r_a, dr_a)


@register_jitable
def point_coefficients(factors, v, a0, a1):
    """Fill ``a0, a1`` with the jets of ``A0, A1`` (``J_i = A0 N_i + A1 N_i'``) at (u, v).

    Parameters
    ----------
    factors : tuple
        :func:`u_factors` at the u-point(s).
    v : number or array
        Cross parameter(s), broadcastable against the u-points.
    a0, a1 : array, shape (6, 2, 3, ...)
        Output: component ``c`` (see :data:`COMPONENTS`), row (x, y of s), column (the
        disk coordinate x, y, r).

    Notes
    -----
    With ``w = v r'/a`` and ``S = sqrt(1 - w^2)``: ``ds/dr = -(v^2 r'/a) T + v S N``,
    ``ds/dr' = -(v^2 r/a) T - (v^2 r w/(a S)) N`` and
    ``ds/dc' = alpha (N N^T - T T^T) + beta (gamma N T^T - S T N^T)`` with
    ``alpha = -v^2 r r'/a^2``, ``beta = v r/a``, ``gamma = w^2/S``.
    """
    t, n, nn_tt, nt, tn, r_a, dr_a, r_dr_a2 = factors
    vj = (v, 0.0, 1.0, 0.0, 0.0, 0.0)
    v2 = (v * v, 0.0, 2.0 * v, 0.0, 0.0, 2.0)
    w = jet_mul_u(vj, dr_a)
    w2 = jet_mul(w, w)
    root = jet_sqrt(one_minus(w2))
    inv_root = jet_recip(root)
    alpha = jet_scale(jet_mul_u(v2, r_dr_a2), -1.0)
    beta = jet_mul_u(vj, r_a)
    beta_gamma = jet_mul(beta, jet_mul(w2, inv_root))
    beta_root = jet_scale(jet_mul(beta, root), -1.0)
    c_dr = jet_scale(jet_mul_u(v2, dr_a), -1.0)
    c_n = jet_mul(vj, root)
    c_t2 = jet_scale(jet_mul_u(v2, r_a), -1.0)
    c_n2 = jet_mul(c_t2, jet_mul(w, inv_root))
    for i in range(2):
        ds_dr = jet_add(jet_mul_u(c_dr, t[i]), jet_mul_u(c_n, n[i]))
        ds_ddr = jet_add(jet_mul_u(c_t2, t[i]), jet_mul_u(c_n2, n[i]))
        for k in range(2):
            e = 2 * i + k
            ddc = jet_add(
                jet_mul_u(alpha, nn_tt[e]),
                jet_add(jet_mul_u(beta_gamma, nt[e]), jet_mul_u(beta_root, tn[e])),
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


# Inlined in numba's IR, so that the kernels' literal orders (a, b) fold the tables below
# into constants (measured: 2x on the whole kernel against a call).
@register_jitable(inline="always")
def derivative_row(a0, a1, a, b, r, i, c):
    """Entry (row r, basis order i, coordinate c) of ``d^a/du^a d^b/dv^b J``.

    ``d^a/du^a d^b/dv^b J_j = sum_i N_j^(i) B_i`` (Leibniz on ``A0 N_j + A1 N_j'``) with
    ``B_i = C(a, i) A0^(a-i, b) + C(a, i-1) A1^(a-i+1, b)``, ``i = 0 .. a + 1``; this is
    ``B_i[r, c]``, from the jets ``a0, a1`` of :func:`point_coefficients`.
    """
    value = 0.0
    if i <= a:
        value = value + COMB[a, i] * a0[INDEX[a - i, b], r, c]
    if i >= 1:
        value = value + COMB[a, i - 1] * a1[INDEX[a - i + 1, b], r, c]
    return value


@register_jitable
def variation_factors(d, e):
    """The factors of :func:`second_variation` that depend on u alone.

    Parameters
    ----------
    d, e : array, shape (2, 3, ...)
        ``[x, y, r]`` and their u-derivative at the u-points, for the coordinates (``d``)
        and for the velocity (``e``).

    Notes
    -----
    Jets in the one direction p' (slot 1 the first, slot 3 the second derivative).
    """
    zero = 0.0
    dcx = (d[1, 0], e[1, 0], zero, zero, zero, zero)
    dcy = (d[1, 1], e[1, 1], zero, zero, zero, zero)
    r = (d[0, 2], e[0, 2], zero, zero, zero, zero)
    dr = (d[1, 2], e[1, 2], zero, zero, zero, zero)
    inv_a = jet_recip(jet_sqrt(jet_add(jet_mul(dcx, dcx), jet_mul(dcy, dcy))))
    return jet_mul(dcx, inv_a), jet_mul(dcy, inv_a), r, jet_mul(dr, inv_a)


@register_jitable
def second_variation(factors, v):
    """``J' p'``: the second derivative of s along the velocity, ``d^2/de^2 s(p + e p')``.

    Parameters
    ----------
    factors : tuple
        :func:`variation_factors` at the u-point(s).
    v : number or array

    Returns
    -------
    (sx, sy)
        The two components; the inertia term is ``I p' = int mu J^T (J' p')``.

    Notes
    -----
    The skeleton point is linear in p, so only ``-v^2 (r r'/a) T + v r S N`` contributes.
    """
    t0, t1, r, dr_a = factors
    w = jet_scale(dr_a, v)
    root = jet_sqrt(one_minus(jet_mul(w, w)))
    along = jet_scale(jet_mul(r, dr_a), -v * v)
    across = jet_scale(jet_mul(r, root), v)
    sx = jet_add(jet_mul(along, t0), jet_scale(jet_mul(across, t1), -1.0))[3]
    sy = jet_add(jet_mul(along, t1), jet_mul(across, t0))[3]
    return sx, sy


@register_jitable
def rotate_pairs(m, c, s):
    """``m <- B^T m B`` for ``m`` (12, 12) in the (basis order, coordinate) table, ``B`` the
    rotation ``(x, y) -> (c x + s y, -s x + c y)`` of every (x, y) pair."""
    for i in range(4):
        for p in range(12):  # columns: m B (both new values before either is written:
            mx, my = m[p, 3 * i], m[p, 3 * i + 1]  # on arrays these are views)
            nx, ny = c * mx - s * my, s * mx + c * my
            m[p, 3 * i], m[p, 3 * i + 1] = nx, ny
        for q in range(12):  # rows: B^T (m B)
            mx, my = m[3 * i, q], m[3 * i + 1, q]
            nx, ny = c * mx - s * my, s * mx + c * my
            m[3 * i, q], m[3 * i + 1, q] = nx, ny


@register_jitable
def lambda_hessian(d, v, lam, rotated, work):
    """``d^2 Lambda / dX^2`` at one point into ``work`` (12, 12): the geometric stiffness.

    Parameters
    ----------
    d : array, shape (4, 3)
        The local jet ``X``: ``[x, y, r]`` and their u-derivatives 0..3.
    v : float
    lam : array, shape (12,)
        ``lambda_J`` pairs (weighted ``D_J s``, or a load) for J = 1, u, v, uu, uv, vv.
    rotated : array, shape (12,)
        Work space.
    work : array, shape (12, 12)
        Output, indexed 3 i + c (basis order i, coordinate c); overwritten.

    Notes
    -----
    ``tangent_code.rotated_lambda_hessian`` (generated with sympy) works where
    ``c' = (a, 0)``; here the jet and the lambdas are rotated there and the Hessian back.
    """
    a = np.sqrt(d[1, 0] * d[1, 0] + d[1, 1] * d[1, 1])
    c, s = d[1, 0] / a, d[1, 1] / a
    x2, y2 = c * d[2, 0] + s * d[2, 1], -s * d[2, 0] + c * d[2, 1]
    x3, y3 = c * d[3, 0] + s * d[3, 1], -s * d[3, 0] + c * d[3, 1]
    for k in range(6):
        rotated[2 * k] = c * lam[2 * k] + s * lam[2 * k + 1]
        rotated[2 * k + 1] = -s * lam[2 * k] + c * lam[2 * k + 1]
    work[:, :] = 0.0
    rotated_lambda_hessian(a, d[0, 2], d[1, 2], x2, y2, d[2, 2], x3, y3, d[3, 2], v, rotated, work)
    rotate_pairs(work, c, s)


@register_jitable
def load_hessian(d, v, f0, f1, work):
    """:func:`lambda_hessian` for ``lambda_1 = (f0, f1)`` alone (the other lambdas zero):
    the stiffness of a distributed load where no stiffness term is integrated (a rest
    shape's). It involves only c', r and r': rows and columns 2..5 of ``work``, the only
    ones written."""
    a = np.sqrt(d[1, 0] * d[1, 0] + d[1, 1] * d[1, 1])
    c, s = d[1, 0] / a, d[1, 1] / a
    for p in range(2, 6):
        for q in range(2, 6):
            work[p, q] = 0.0
    rotated_load_hessian(a, d[0, 2], d[1, 2], v, c * f0 + s * f1, -s * f0 + c * f1, work)
    for p in range(2, 6):  # rotate_pairs on the block: only the pair (3, 4) of c' is in it
        mx, my = work[p, 3], work[p, 4]
        work[p, 3], work[p, 4] = c * mx - s * my, s * mx + c * my
    for q in range(2, 6):
        mx, my = work[3, q], work[4, q]
        work[3, q], work[4, q] = c * mx - s * my, s * mx + c * my


@register_jitable
def rest_terms(d, a0, k0, rb0, rb1, ws, wr, wb, wg, grad, hess):
    """The rest-shape terms at one u-point: energy (returned), gradient and Hessian in the
    local jet.

    ``ws/2 (a - a0)^2 + wr/2 (r - rb0)^2 + wb/2 a0^4 (kappa - k0)^2 + wg/2 (r' - rb1)^2``
    with ``a = |c'|`` and ``kappa = (c' x c'')/a^3`` of the current curve, ``a0, k0, rb0,
    rb1`` those of the rest curve at the same u (see ``docs/rest-shapes.md``).

    Parameters
    ----------
    d : array, shape (>= 3, 3)
        ``[x, y, r]`` and their u-derivatives 0..2.
    grad, hess : arrays (12,) and (12, 12)
        Outputs (set), indexed 3 i + c (basis order i, coordinate c).
    """
    a = np.sqrt(d[1, 0] * d[1, 0] + d[1, 1] * d[1, 1])
    c, s = d[1, 0] / a, d[1, 1] / a
    x2, y2 = c * d[2, 0] + s * d[2, 1], -s * d[2, 0] + c * d[2, 1]
    grad[:] = 0.0
    hess[:, :] = 0.0
    energy = rotated_rest_terms(
        a, x2, y2, d[0, 2], d[1, 2], a0, k0, rb0, rb1, ws, wr, wb, wg, grad, hess
    )
    for i in range(4):  # the gradient rotates back like the (x, y) pairs it belongs to
        gx, gy = grad[3 * i], grad[3 * i + 1]
        nx, ny = c * gx - s * gy, s * gx + c * gy
        grad[3 * i], grad[3 * i + 1] = nx, ny
    rotate_pairs(hess, c, s)
    return energy
