"""Second-order jets in (u, v): values with their exact first and second derivatives.

A *jet* is a 6-tuple ``(f, f_u, f_v, f_uu, f_uv, f_vv)`` (:data:`COMPONENTS`). The
arithmetic here propagates the derivatives by the chain and Leibniz rules, so that a formula
written with it (eq. (4), the closed form of J) yields its derivatives exactly. Components
may be numbers or arrays of broadcastable shapes (a quantity of u alone has a length-1 v
axis). Every function is also compiled into the numba kernels (:mod:`ddbsc.jit`).
"""

from __future__ import annotations

import numpy as np

from ..jit import register_jitable

#: Names of the six jet components, in storage order.
COMPONENTS = ("f", "u", "v", "uu", "uv", "vv")


@register_jitable
def jet_mul(a, b):
    """Product of two jets."""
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


@register_jitable
def jet_mul_u(a, g):
    """``a * g`` for a jet ``g`` of u alone (its v components are zero): fewer terms."""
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


@register_jitable
def jet_add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2], a[3] + b[3], a[4] + b[4], a[5] + b[5])


@register_jitable
def jet_scale(a, s):
    """``s * a`` for a number (or array) ``s`` without derivatives."""
    return (a[0] * s, a[1] * s, a[2] * s, a[3] * s, a[4] * s, a[5] * s)


@register_jitable
def jet_chain(a, d0, d1, d2):
    """``phi(a)`` from ``phi, phi', phi''`` at the value of ``a``."""
    _, fu, fv, fuu, fuv, fvv = a
    return (
        d0,
        d1 * fu,
        d1 * fv,
        d2 * fu * fu + d1 * fuu,
        d2 * fu * fv + d1 * fuv,
        d2 * fv * fv + d1 * fvv,
    )


@register_jitable
def jet_recip(a):
    inv = 1.0 / a[0]
    return jet_chain(a, inv, -inv * inv, 2.0 * inv * inv * inv)


@register_jitable
def jet_sqrt(a):
    root = np.sqrt(a[0])
    half = 0.5 / root
    return jet_chain(a, root, half, -half / (2.0 * a[0]))


@register_jitable
def one_minus(a):
    """``1 - a``."""
    return (1.0 - a[0], -a[1], -a[2], -a[3], -a[4], -a[5])


@register_jitable
def region_jet(d, v):
    """The jets of ``s = (s_x, s_y)`` of eq. (4) at (u, v).

    Parameters
    ----------
    d : array, shape (4, 3, ...)
        ``[x, y, r]`` and their u-derivatives of orders 0..3 at the u-points.
    v : number or array

    Returns
    -------
    (sx, sy) : two jets
    """
    vj = (v, 0.0, 1.0, 0.0, 0.0, 0.0)
    cx = (d[0, 0], d[1, 0], 0.0, d[2, 0], 0.0, 0.0)
    cy = (d[0, 1], d[1, 1], 0.0, d[2, 1], 0.0, 0.0)
    dcx = (d[1, 0], d[2, 0], 0.0, d[3, 0], 0.0, 0.0)
    dcy = (d[1, 1], d[2, 1], 0.0, d[3, 1], 0.0, 0.0)
    r = (d[0, 2], d[1, 2], 0.0, d[2, 2], 0.0, 0.0)
    dr = (d[1, 2], d[2, 2], 0.0, d[3, 2], 0.0, 0.0)
    inv_a = jet_recip(jet_sqrt(jet_add(jet_mul(dcx, dcx), jet_mul(dcy, dcy))))
    tx, ty = jet_mul(dcx, inv_a), jet_mul(dcy, inv_a)
    w = jet_mul_u(vj, jet_mul(dr, inv_a))
    root = jet_sqrt(one_minus(jet_mul(w, w)))
    along = jet_scale(jet_mul(w, jet_mul_u(vj, r)), -1.0)  # -v^2 r r'/a
    across = jet_mul(jet_mul_u(vj, r), root)  # v r S
    sx = jet_add(cx, jet_add(jet_mul(along, tx), jet_scale(jet_mul(across, ty), -1.0)))
    sy = jet_add(cy, jet_add(jet_mul(along, ty), jet_mul(across, tx)))
    return sx, sy
