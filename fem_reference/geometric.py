"""The exact tangent stiffness of the paper's energy and the load stiffness, by quadrature.

The elastic force is ``F(p) = K(p) p = dU/dp`` (``docs/math.md``), so its Jacobian is the
Hessian of ``U = 1/2 sum_t int w_t |D_t s|^2``:

.. math::

    H(p) = \\frac{\\partial (K(p) p)}{\\partial p} = K + G, \\qquad
    G_{ij} = \\sum_t \\iint w_t\\, (D_t s) \\cdot
        D_t \\frac{\\partial^2 s}{\\partial p_i \\partial p_j}\\, du\\, dv,

over the five terms ``t`` of eq. (17) (``D = d/du, d/dv, d2/du2, d2/dudv, d2/dv2``). ``s``
depends on ``p`` through the local jet ``(c', c'', c''', r, r', r'', r''')`` at ``u``, which is
linear in ``p`` through the basis, so ``D_t d^2 s / dp_i dp_j`` is a sum of symbolic
coefficients times ``N_i^(m) N_j^(n)`` (:func:`fem_reference.symbolic.hessian_coefficients`).
Configuration-dependent distributed loads contribute the *load stiffness*: the generalized
force ``f_p = int J^T f + int mu J^T g`` of a force field ``f`` per unit parameter area and of
gravity ``g`` (an acceleration, weighted by the mass density) has the Jacobian

.. math::

    L_{ij} = \\iint (f + \\mu g) \\cdot \\frac{\\partial^2 s}{\\partial p_i \\partial p_j}
        \\, du\\, dv,

the Hessian of the load's work ``int f . s + int mu g . s``.

Everything uses the same knot-aligned mesh and scikit-fem Gauss rule as
:func:`fem_reference.assemble`, and nothing of the engine. The functions that take ``disks``
accept complex control disks with the quadrature fixed by the real ``curve``, so that complex
steps differentiate them to round-off.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from .assembly import (
    DEFAULT_ORDER,
    DEFAULT_REFINE,
    DEFAULT_V_ELEMENTS,
    STIFFNESS_TERMS,
    _is_zero,
    _LocalJacobians,
    _relative,
    assemble,
    density_values,
    quadrature,
)
from .symbolic import REGION_DERIVATIVES, hessian_coefficients, offset_derivatives

#: The derivative of ``s`` of each stiffness term, by density name.
TERM_DERIVATIVES = {
    "alpha11": "su",
    "alpha22": "sv",
    "beta11": "suu",
    "beta12": "suv",
    "beta22": "svv",
}

#: Keys a ``loads`` mapping may have.
LOAD_KINDS = ("force", "gravity")


def _region_values(loc: _LocalJacobians) -> dict[str, np.ndarray]:
    """``s`` and its (u, v)-derivatives at the quadrature points, each (ne, nq, 2)."""
    f = offset_derivatives()(*loc.args)  # (ne, nq, 6, 2)
    out = {name: f[..., k, :] for k, name in enumerate(REGION_DERIVATIVES)}
    jet = loc.jet  # (4, ne, nq, 3)
    out["s"] = out["s"] + jet[0, ..., :2]
    out["su"] = out["su"] + jet[1, ..., :2]
    out["suu"] = out["suu"] + jet[2, ..., :2]
    return out


def _second_derivative_block(loc: _LocalJacobians, name: str, lam: np.ndarray) -> np.ndarray:
    """``sum_q lam_q . D d^2 s / dp dp`` per element, shape (ne, 3 (p + 1), 3 (p + 1)).

    ``lam`` (ne, nq, 2) carries the quadrature weights; ``name`` is the ``D s`` differentiated.
    """
    coefficients, pairs = hessian_coefficients(name)
    c = coefficients(*loc.args)  # (ne, nq, P, 2, 3, 3)
    contracted = np.einsum("eqa,eqpakl->eqpkl", lam, c)
    ne, width = loc.local.shape[1], loc.width
    out = np.zeros((ne, width, 3, width, 3), dtype=contracted.dtype)
    for index, (m, n) in enumerate(pairs):
        out += np.einsum("eqkl,eqi,eqj->eikjl", contracted[:, :, index], loc.local[m], loc.local[n])
    return out.reshape(ne, 3 * width, 3 * width)


def _scatter_dense(loc: _LocalJacobians, local: np.ndarray) -> np.ndarray:
    size = 3 * loc.n
    out = np.zeros((size, size), dtype=local.dtype)
    cols = loc.columns
    np.add.at(out, (cols[:, :, None], cols[:, None, :]), local)
    return out


def elastic_force(
    curve,
    material,
    order: int = DEFAULT_ORDER,
    refine: int = DEFAULT_REFINE,
    v_elements: int | None = DEFAULT_V_ELEMENTS,
    disks=None,
) -> np.ndarray:
    """The elastic force ``K(p) p = sum_t int w_t J_t^T (J_t p)`` at ``p``.

    Parameters
    ----------
    curve : DiskBSpline
        Its knots and degree, and its (real) disks for the quadrature mesh.
    material : Material
    order, refine, v_elements
        As in :func:`fem_reference.assemble`.
    disks : array_like, shape (N, 3), optional
        Evaluate at these disks instead of ``curve.disks``, on the quadrature of ``curve``;
        may be complex (complex-step differentiation: the result is analytic in ``p``).

    Returns
    -------
    ndarray, shape (3N,)
        Complex if ``disks`` is.
    """
    quad = quadrature(curve, order, refine, v_elements)
    loc = _LocalJacobians(curve, quad, disks)
    p_local = loc.disks.reshape(-1)[loc.columns]  # (ne, 3 (p + 1))
    local = np.zeros(p_local.shape, dtype=np.result_type(p_local, float))
    for density, derivative in STIFFNESS_TERMS:
        if _is_zero(material, density):
            continue
        weight = density_values(material, density, curve, quad.u, quad.v) * quad.dx
        b = loc.block(derivative)  # (ne, nq, 2, 3 (p + 1))
        ds = np.einsum("eqaj,ej->eqa", b, p_local)  # D_t s = J_t p
        local += np.einsum("eq,eqai,eqa->ei", weight, b, ds)
    return loc.scatter_vector(local)


def geometric_stiffness(
    curve,
    material,
    order: int = DEFAULT_ORDER,
    refine: int = DEFAULT_REFINE,
    v_elements: int | None = DEFAULT_V_ELEMENTS,
    disks=None,
) -> np.ndarray:
    """The geometric part ``G = H - K`` of the tangent stiffness.

    .. math:: G_{ij} = \\sum_t \\iint w_t\\, (D_t s) \\cdot
        D_t \\frac{\\partial^2 s}{\\partial p_i \\partial p_j}\\, du\\, dv

    with ``D_t s`` from the symbolic derivatives of eq. (4) (not from ``J_t p``) and the exact
    second derivatives of :func:`fem_reference.symbolic.hessian_coefficients`. Not
    symmetrised: it is symmetric because the coefficients are.

    Parameters
    ----------
    curve : DiskBSpline
    material : Material
    order, refine, v_elements
        As in :func:`fem_reference.assemble`.
    disks : array_like, shape (N, 3), optional
        As in :func:`elastic_force`.

    Returns
    -------
    ndarray, shape (3N, 3N)
        Dense, layout ``p = [x0, y0, r0, ...]``.
    """
    quad = quadrature(curve, order, refine, v_elements)
    loc = _LocalJacobians(curve, quad, disks)
    values = _region_values(loc)
    local = 0.0
    for density, _ in STIFFNESS_TERMS:
        if _is_zero(material, density):
            continue
        name = TERM_DERIVATIVES[density]
        weight = density_values(material, density, curve, quad.u, quad.v) * quad.dx
        local = local + _second_derivative_block(loc, name, weight[..., None] * values[name])
    if np.isscalar(local):
        return np.zeros((3 * curve.n_disks, 3 * curve.n_disks))
    return _scatter_dense(loc, local)


def _load_values(curve, quad, loads, material) -> np.ndarray | None:
    """``(f + mu g) dx`` at the quadrature points (ne, nq, 2), or None without loads."""
    if loads is None:
        return None
    if not isinstance(loads, Mapping):
        raise TypeError(f"loads must be a mapping with keys among {LOAD_KINDS}, got {loads!r}")
    unknown = set(loads) - set(LOAD_KINDS)
    if unknown:
        raise ValueError(f"unknown load kinds {sorted(unknown)}; expected among {LOAD_KINDS}")
    total = np.zeros(quad.u.shape + (2,))
    if loads.get("force") is not None:
        f = loads["force"]
        if callable(f):
            values = np.asarray(f(quad.u, quad.v), dtype=float)
        else:
            values = np.asarray(f, dtype=float)
            if values.shape != (2,):
                raise ValueError(
                    f"a constant force density must have shape (2,), got {values.shape}"
                )
        total = total + np.broadcast_to(values, total.shape)
    if loads.get("gravity") is not None:
        g = np.asarray(loads["gravity"], dtype=float)
        if g.shape != (2,):
            raise ValueError(f"gravity must have shape (2,), got {g.shape}")
        if material is None:
            raise ValueError("gravity needs a material (its mass density mu)")
        mu = density_values(material, "mu", curve, quad.u, quad.v)
        total = total + mu[..., None] * g
    return total * quad.dx[..., None]


def load_force(
    curve,
    loads: Mapping,
    material=None,
    order: int = DEFAULT_ORDER,
    refine: int = DEFAULT_REFINE,
    v_elements: int | None = DEFAULT_V_ELEMENTS,
    disks=None,
) -> np.ndarray:
    """Generalized force ``f_p = int J^T (f + mu g) du dv`` of distributed loads.

    Parameters
    ----------
    curve : DiskBSpline
    loads : mapping
        ``"force"``: a force per unit parameter area, shape (2,) or a callable ``f(u, v)``
        returning (..., 2) (a field fixed in the parameter domain); ``"gravity"``: an
        acceleration ``g`` of shape (2,), the force per unit area being ``mu g``.
    material : Material, optional
        Its ``mu`` weights gravity; needed only with ``"gravity"``.
    order, refine, v_elements
        As in :func:`fem_reference.assemble`.
    disks : array_like, shape (N, 3), optional
        As in :func:`elastic_force`.

    Returns
    -------
    ndarray, shape (3N,)
    """
    quad = quadrature(curve, order, refine, v_elements)
    loc = _LocalJacobians(curve, quad, disks)
    values = _load_values(curve, quad, loads, material)
    if values is None:
        return np.zeros(3 * curve.n_disks)
    local = np.einsum("eqai,eqa->ei", loc.block("J"), values)
    return loc.scatter_vector(local)


def load_stiffness(
    curve,
    loads: Mapping,
    material=None,
    order: int = DEFAULT_ORDER,
    refine: int = DEFAULT_REFINE,
    v_elements: int | None = DEFAULT_V_ELEMENTS,
    disks=None,
) -> np.ndarray:
    """The load stiffness ``L = d f_p / dp = int (dJ/dp)^T (f + mu g)``.

    .. math:: L_{ij} = \\iint (f + \\mu g) \\cdot
        \\frac{\\partial^2 s}{\\partial p_i \\partial p_j}\\, du\\, dv,

    the Hessian of the work ``int (f + mu g) . s``: the Jacobian of :func:`load_force`. Its
    sign is that of the force: the tangent of the static residual ``K(p) p - f_p(p)`` is
    ``K + G - L`` (what :func:`tangent` returns with ``loads``).

    Parameters
    ----------
    curve : DiskBSpline
    loads : mapping
        As in :func:`load_force`.
    material : Material, optional
        Needed only with ``"gravity"``.
    order, refine, v_elements
        As in :func:`fem_reference.assemble`.
    disks : array_like, shape (N, 3), optional
        As in :func:`elastic_force`.

    Returns
    -------
    ndarray, shape (3N, 3N)
    """
    quad = quadrature(curve, order, refine, v_elements)
    loc = _LocalJacobians(curve, quad, disks)
    values = _load_values(curve, quad, loads, material)
    if values is None:
        return np.zeros((3 * curve.n_disks, 3 * curve.n_disks))
    return _scatter_dense(loc, _second_derivative_block(loc, "s", values))


def tangent(
    curve,
    material,
    order: int = DEFAULT_ORDER,
    refine: int = DEFAULT_REFINE,
    v_elements: int | None = DEFAULT_V_ELEMENTS,
    loads: Mapping | None = None,
) -> np.ndarray:
    """The exact tangent stiffness ``H = d(K(p) p)/dp = K + G`` of the paper's energy.

    ``H`` is the Hessian of ``U = 1/2 p^T K(p) p``: ``K`` of eq. (17)
    (:func:`fem_reference.assemble`) plus the geometric stiffness ``G``
    (:func:`geometric_stiffness`). With ``loads`` it is the Jacobian of the static residual
    ``R(p) = K(p) p - f_p(p)``, i.e. ``K + G - L`` with the load stiffness ``L``
    (:func:`load_stiffness`); that is the matrix an implicit step or a Newton solve of
    ``M p'' + D p' + K p = f_p`` needs.

    Parameters
    ----------
    curve : DiskBSpline
    material : Material
    order, refine, v_elements
        As in :func:`fem_reference.assemble`.
    loads : mapping, optional
        ``{"force": f, "gravity": g}`` (either key optional), as in :func:`load_force`;
        gravity uses ``material.mu``.

    Returns
    -------
    ndarray, shape (3N, 3N)
        Dense, symmetric, layout ``p = [x0, y0, r0, ...]``.

    Examples
    --------
    >>> import numpy as np
    >>> from ddbsc import DiskBSpline, Material
    >>> import fem_reference
    >>> curve = DiskBSpline([[0, 0, 0.1], [1, 0.5, 0.15], [2, 0, 0.15], [3, 0.5, 0.1]])
    >>> material = Material(mu=1, alpha=1, beta=0.1)
    >>> H = fem_reference.tangent(curve, material, order=8, refine=1)
    >>> K = fem_reference.assemble(curve, material, order=8, refine=1).K
    >>> bool(np.allclose(H @ curve.p, K @ curve.p))  # Euler: U is homogeneous of degree 2
    True
    """
    k = assemble(curve, material, order, refine, v_elements).K.toarray()
    out = k + geometric_stiffness(curve, material, order, refine, v_elements)
    if loads is not None:
        out = out - load_stiffness(curve, loads, material, order, refine, v_elements)
    return out


def tangent_convergence(
    curve,
    material,
    order: int = DEFAULT_ORDER,
    refine: int = DEFAULT_REFINE,
    v_elements: int | None = DEFAULT_V_ELEMENTS,
    loads: Mapping | None = None,
) -> dict[str, float]:
    """Relative Frobenius difference of ``K, G, H`` (and ``L`` with loads) at
    ``(order, refine)`` against ``(order + 4, refine + 1)``, like
    :func:`fem_reference.convergence`.

    Parameters
    ----------
    curve : DiskBSpline
    material : Material
    order, refine, v_elements
        As in :func:`fem_reference.assemble`.
    loads : mapping, optional
        As in :func:`tangent`.

    Returns
    -------
    dict
        Keys ``"K", "G", "H"``, and ``"L"`` with loads.
    """

    def parts(o: int, r: int) -> dict[str, np.ndarray]:
        out = {
            "K": assemble(curve, material, o, r, v_elements).K.toarray(),
            "G": geometric_stiffness(curve, material, o, r, v_elements),
        }
        out["H"] = out["K"] + out["G"]
        if loads is not None:
            out["L"] = load_stiffness(curve, loads, material, o, r, v_elements)
            out["H"] = out["H"] - out["L"]
        return out

    a, b = parts(order, refine), parts(order + 4, refine + 1)
    return {key: _relative(a[key], b[key]) for key in a}
