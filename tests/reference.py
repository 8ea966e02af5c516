"""The slow, obviously-correct dense assembly that the engine's finite-difference grids are
held against (the Gauss default is held against ``fem_reference`` at the same rule instead).

Nothing here reuses the engine's stencils or weights: the finite differences are written
out node by node, the quadrature is the plain trapezoid rule, and J is the dense analytic
Jacobian ``curve.jacobian(u, v)`` evaluated at every node. Only the geometry (``curve``)
and the material densities are shared with the engine.

Finite differences (section 6.1 of the paper, with the *correct* mixed stencil:
``docs/math.md``, "Erratum 1"): central inside; second-order one-sided at the two ends::

    f'(x0)  ~ (-3 f0 + 4 f1 - f2) / (2 h)
    f''(x0) ~ (2 f0 - 5 f1 + 4 f2 - f3) / h^2

and the mixed derivative is the first difference in u of the first difference in v, which
inside is ``(f(u+,v+) - f(u+,v-) - f(u-,v+) + f(u-,v-)) / (4 du dv)``.
"""

from __future__ import annotations

import numpy as np

#: (u order, v order, density) of the stiffness terms, written out again on purpose.
TERMS = (
    (1, 0, "alpha11"),
    (0, 1, "alpha22"),
    (2, 0, "beta11"),
    (1, 1, "beta12"),
    (0, 2, "beta22"),
)


def fd(f: np.ndarray, h: float, order: int, axis: int) -> np.ndarray:
    """Derivative of ``order`` 0, 1 or 2 of samples ``f`` along ``axis``, node by node."""
    g = np.moveaxis(np.asarray(f), axis, 0)
    n = g.shape[0]
    out = np.empty(g.shape, dtype=g.dtype)
    if order == 0:
        out[...] = g
    elif order == 1:
        out[0] = (-3.0 * g[0] + 4.0 * g[1] - g[2]) / (2.0 * h)
        for i in range(1, n - 1):
            out[i] = (g[i + 1] - g[i - 1]) / (2.0 * h)
        out[n - 1] = (3.0 * g[n - 1] - 4.0 * g[n - 2] + g[n - 3]) / (2.0 * h)
    elif order == 2:
        out[0] = (2.0 * g[0] - 5.0 * g[1] + 4.0 * g[2] - g[3]) / h**2
        for i in range(1, n - 1):
            out[i] = (g[i - 1] - 2.0 * g[i] + g[i + 1]) / h**2
        out[n - 1] = (2.0 * g[n - 1] - 5.0 * g[n - 2] + 4.0 * g[n - 3] - g[n - 4]) / h**2
    else:
        raise ValueError(order)
    return np.moveaxis(out, 0, axis)


def trapezoid(n: int, h: float) -> np.ndarray:
    """Trapezoid weights of ``n`` uniform nodes."""
    return np.array([h / 2 if i in (0, n - 1) else h for i in range(n)])


def nodes(curve, nu: int, nv: int):
    """Grid nodes ``u (nu,), v (nv,)``, spacings and the meshgrid ``uu, vv (nu, nv)``."""
    u = np.linspace(*curve.domain, nu)
    v = np.linspace(-1.0, 1.0, nv)
    uu, vv = np.meshgrid(u, v, indexing="ij")
    return u, v, u[1] - u[0], v[1] - v[0], uu, vv


def weights(curve, nu: int, nv: int) -> np.ndarray:
    """Tensor trapezoid weights, shape (nu, nv)."""
    _, _, du, dv, _, _ = nodes(curve, nu, nv)
    return np.outer(trapezoid(nu, du), trapezoid(nv, dv))


def density(material, name: str, uu, vv) -> np.ndarray:
    return np.broadcast_to(np.asarray(material.density(name, uu, vv), dtype=float), uu.shape)


def derivative(x: np.ndarray, du: float, dv: float, a: int, b: int) -> np.ndarray:
    """``d^a/du^a d^b/dv^b`` of grid samples ``x`` of shape (nu, nv, ...)."""
    return fd(fd(x, dv, b, axis=1), du, a, axis=0)


def gram(x: np.ndarray, w: np.ndarray) -> np.ndarray:
    """``sum_nodes w x^T x`` for x of shape (nu, nv, 2, m): dense (m, m)."""
    out = np.zeros((x.shape[-1], x.shape[-1]))
    for i in range(x.shape[0]):
        for j in range(x.shape[1]):
            out += w[i, j] * (x[i, j].T @ x[i, j])
    return out


def dense_jacobian(curve, nu: int, nv: int) -> np.ndarray:
    """Dense analytic J at every node, shape (nu, nv, 2, 3N)."""
    *_, uu, vv = nodes(curve, nu, nv)
    return curve.jacobian(uu, vv)


def dense_reference(curve, material, nu: int, nv: int, terms=TERMS):
    """Dense ``M, D, K`` (each (3N, 3N)) by the formulas of section 6.1, node by node."""
    _, _, du, dv, uu, vv = nodes(curve, nu, nv)
    w = weights(curve, nu, nv)
    jac = dense_jacobian(curve, nu, nv)
    m = gram(jac, w * density(material, "mu", uu, vv))
    d = gram(jac, w * density(material, "gamma", uu, vv))
    k = np.zeros_like(m)
    for a, b, name in terms:
        k += gram(derivative(jac, du, dv, a, b), w * density(material, name, uu, vv))
    return m, d, k


def fd_energy(curve, material, nu: int, nv: int) -> float:
    """Discrete potential energy from the region points s themselves (not from J)::

    U_h = 1/2 sum w (alpha11 |s_u|^2 + alpha22 |s_v|^2 + beta11 |s_uu|^2
                     + beta12 |s_uv|^2 + beta22 |s_vv|^2)
    """
    _, _, du, dv, uu, vv = nodes(curve, nu, nv)
    w = weights(curve, nu, nv)
    s = curve.evaluate(uu, vv)  # (nu, nv, 2)
    total = 0.0
    for a, b, name in TERMS:
        ds = derivative(s, du, dv, a, b)
        total += np.sum(w * density(material, name, uu, vv) * np.sum(ds**2, axis=-1))
    return 0.5 * total


def distributed_force(curve, f, nu: int, nv: int) -> np.ndarray:
    """``sum w J^T f`` for a constant 2-vector ``f``, shape (3N,)."""
    w = weights(curve, nu, nv)
    jac = dense_jacobian(curve, nu, nv)
    return np.einsum("uv,uvkm,k->m", w, jac, np.asarray(f, dtype=float))


def rel(a, b) -> float:
    """Max-norm relative difference of ``a`` from ``b`` (arrays or sparse matrices); 0 if
    both vanish, inf if only ``b`` does."""
    a = a.toarray() if hasattr(a, "toarray") else np.asarray(a)
    b = b.toarray() if hasattr(b, "toarray") else np.asarray(b)
    scale = np.abs(b).max()
    diff = np.abs(a - b).max()
    if scale == 0:
        return 0.0 if diff == 0 else np.inf
    return float(diff / scale)
