"""Reference quadrature of the rest-shape energy, its gradient and its Hessian.

With a rest curve (same knots and degree as the current one), the elastic energy is

.. math::

    E(p) = \\int_u \\int_{-1}^{1} \\Big[\\frac{\\alpha_{11}}{2} (a - a_0)^2
        + \\frac{\\alpha_{22}}{2} (r - r_0)^2
        + \\frac{\\beta_{11}}{2} a_0^4 (\\kappa - \\kappa_0)^2
        + \\frac{\\beta_{12}}{2} (r' - r_0')^2\\Big]\\, dv\\, du,

with the speed ``a = |c'(u)|``, the signed curvature ``kappa = (c' x c'') / |c'|^3`` of the
skeleton, the radius ``r`` and its u-derivative ``r'`` at the current ``p``, and ``a0, kappa0,
r0, r0'`` the same quantities of the rest curve at the same ``u``. The densities are the
material's (``beta22``, ``mu`` and ``gamma`` are not used). It is zero for every proper rigid
motion (translation and rotation) of the rest shape, and only for those: ``a`` and ``kappa``
determine a plane curve up to a proper rigid motion. A reflection changes the sign of
``kappa`` and is *not* free.

The energy density depends on ``p`` through the local jet ``q = (c'_x, c'_y, c''_x, c''_y, r,
r')``, which is linear in ``p`` through the basis (``q = Q p``), so

.. math:: \\frac{\\partial E}{\\partial p} = \\iint Q^T \\nabla_q e, \\qquad
    \\frac{\\partial^2 E}{\\partial p^2} = \\iint Q^T \\nabla_q^2 e\\, Q,

with the exact gradients and Hessians of ``a`` and ``kappa`` from sympy
(:func:`fem_reference.symbolic.skeleton_measures`). The integrals use the knot-aligned mesh and
scikit-fem Gauss rule of :func:`fem_reference.quadrature`, built from the *rest* curve, so that
the rule does not change with ``p``; the integrand does not depend on ``v`` except through the
densities, and ``v`` is integrated anyway with the densities' values.
"""

from __future__ import annotations

import numpy as np

from ddbsc.material import Material

from .assembly import (
    DEFAULT_ORDER,
    DEFAULT_REFINE,
    DEFAULT_V_ELEMENTS,
    _is_zero,
    _LocalJacobians,
    basis_derivatives,
    density_values,
    quadrature,
)
from .symbolic import skeleton_measures

#: Densities the rest-shape energy uses, and the quantity each one weighs.
REST_TERMS = (
    ("alpha11", "a"),
    ("alpha22", "r"),
    ("beta11", "kappa"),
    ("beta12", "dr"),
)

#: Local jet variables ``q`` of the energy density: (basis derivative, coordinate) of each.
_JET = ((1, 0), (1, 1), (2, 0), (2, 1), (0, 2), (1, 2))


def skeleton_invariants(curve, u, disks=None) -> dict[str, np.ndarray]:
    """Speed, signed curvature, radius and radius derivative of a curve at ``u``.

    Parameters
    ----------
    curve : DiskBSpline
        Reads ``knots``, ``degree``, ``n_disks`` and ``disks``.
    u : array_like, shape (...)
    disks : array_like, shape (N, 3), optional
        Replaces ``curve.disks``; may be complex.

    Returns
    -------
    dict of str to ndarray, each of shape (...)
        ``"a"`` (``|c'|``), ``"kappa"`` (``(c' x c'') / |c'|^3``), ``"r"`` and ``"dr"``
        (``r'``).
    """
    u = np.asarray(u, dtype=float)
    disks = np.asarray(curve.disks if disks is None else disks)
    jet = basis_derivatives(curve, u, 2) @ disks  # (3, ..., 3)
    return _invariants(jet)


def _invariants(jet: np.ndarray, derivatives: bool = False) -> dict:
    """Invariants from a jet ``(>= 3, ..., 3)``; with ``derivatives`` also gradients and
    Hessians of ``a`` and ``kappa`` in ``(c'_x, c'_y, c''_x, c''_y)``."""
    (a, da, ha), (kappa, dk, hk) = skeleton_measures()(
        jet[1, ..., 0], jet[1, ..., 1], jet[2, ..., 0], jet[2, ..., 1]
    )
    out = {"a": a, "kappa": kappa, "r": jet[0, ..., 2], "dr": jet[1, ..., 2]}
    if derivatives:
        out |= {"grad_a": da, "hess_a": ha, "grad_kappa": dk, "hess_kappa": hk}
    return out


def _check_pair(curve, rest) -> None:
    same = (
        curve.degree == rest.degree
        and curve.n_disks == rest.n_disks
        and np.array_equal(np.asarray(curve.knots), np.asarray(rest.knots))
    )
    if not same:
        raise ValueError("the rest curve must have the same degree, knots and number of disks")


class _RestTerms:
    """Residuals, weights and their jet derivatives at the quadrature points of ``rest``."""

    def __init__(self, curve, rest, material, order, refine, v_elements, disks):
        _check_pair(curve, rest)
        quad = quadrature(rest, order, refine, v_elements)
        self.loc = _LocalJacobians(curve, quad, disks)
        now = _invariants(self.loc.jet, derivatives=True)
        ref = _invariants(basis_derivatives(rest, quad.u, 2) @ np.asarray(rest.disks, float))
        shape = quad.u.shape
        dtype = np.result_type(self.loc.disks, float)
        # e = sum_t w_t / 2 res_t^2, res_t = g_t - g0_t; gradient and Hessian in the jet q
        self.energy = np.zeros(shape, dtype=dtype)
        self.grad = np.zeros(shape + (6,), dtype=dtype)
        self.hess = np.zeros(shape + (6, 6), dtype=dtype)
        for density, key in REST_TERMS:
            if _is_zero(material, density):
                continue
            weight = density_values(material, density, rest, quad.u, quad.v) * quad.dx
            if key == "kappa":
                weight = weight * ref["a"] ** 4
            res = now[key] - ref[key]
            self.energy += 0.5 * weight * res**2
            if key in ("a", "kappa"):
                g, h = now[f"grad_{key}"], now[f"hess_{key}"]
                self.grad[..., :4] += (weight * res)[..., None] * g
                self.hess[..., :4, :4] += weight[..., None, None] * (
                    g[..., :, None] * g[..., None, :] + res[..., None, None] * h
                )
            else:
                k = 4 if key == "r" else 5
                self.grad[..., k] += weight * res
                self.hess[..., k, k] += weight
        # Q: (ne, nq, 6, 3 (p + 1)), q = Q p_local
        local, width = self.loc.local, self.loc.width
        q = np.zeros(shape + (6, width, 3))
        for row, (m, k) in enumerate(_JET):
            q[..., row, :, k] = local[m]
        self.q = q.reshape(shape + (6, 3 * width))


def rest_energy(
    curve,
    rest,
    material,
    order: int = DEFAULT_ORDER,
    refine: int = DEFAULT_REFINE,
    v_elements: int | None = DEFAULT_V_ELEMENTS,
    disks=None,
):
    """The rest-shape energy ``E(p)`` (see the module docstring).

    Parameters
    ----------
    curve : DiskBSpline
        The current curve (its disks are ``p``).
    rest : DiskBSpline
        The rest curve: same degree, knots and number of disks. The quadrature mesh is its.
    material : Material
        ``alpha11, alpha22, beta11, beta12``: scalars, callables ``f(u, v)`` or grid arrays.
    order, refine, v_elements
        As in :func:`fem_reference.assemble`.
    disks : array_like, shape (N, 3), optional
        Evaluate at these disks instead of ``curve.disks``; may be complex (complex steps).

    Returns
    -------
    float
        Complex if ``disks`` is.

    Raises
    ------
    ValueError
        If ``rest`` does not share the basis of ``curve``.

    Examples
    --------
    >>> from ddbsc import DiskBSpline, Material
    >>> import fem_reference
    >>> rest = DiskBSpline([[0, 0, 0.1], [1, 0.5, 0.1], [2, 0, 0.1], [3, 0.5, 0.1]])
    >>> material = Material(alpha=(1.0, 1.0), beta=(0.1, 0.1, 0.0))
    >>> fem_reference.rest_energy(rest, rest, material)
    0.0
    >>> turned = DiskBSpline(rest.disks @ [[0, 1, 0], [-1, 0, 0], [0, 0, 1]])  # by 90 degrees
    >>> fem_reference.rest_energy(turned, rest, material) < 1e-28
    True
    >>> stretched = DiskBSpline(rest.disks * [1.1, 1.1, 1.0])
    >>> fem_reference.rest_energy(stretched, rest, material) > 1e-3
    True
    """
    terms = _RestTerms(curve, rest, material, order, refine, v_elements, disks)
    total = terms.energy.sum()
    return complex(total) if np.iscomplexobj(total) else float(total)


def rest_force(
    curve,
    rest,
    material,
    order: int = DEFAULT_ORDER,
    refine: int = DEFAULT_REFINE,
    v_elements: int | None = DEFAULT_V_ELEMENTS,
    disks=None,
) -> np.ndarray:
    """The gradient ``dE/dp`` of :func:`rest_energy` (the elastic force is its negative).

    Parameters
    ----------
    curve, rest, material, order, refine, v_elements, disks
        As in :func:`rest_energy`.

    Returns
    -------
    ndarray, shape (3N,)
    """
    terms = _RestTerms(curve, rest, material, order, refine, v_elements, disks)
    local = np.einsum("eqm,eqmi->ei", terms.grad, terms.q)
    return terms.loc.scatter_vector(local)


def rest_tangent(
    curve,
    rest,
    material,
    order: int = DEFAULT_ORDER,
    refine: int = DEFAULT_REFINE,
    v_elements: int | None = DEFAULT_V_ELEMENTS,
    disks=None,
) -> np.ndarray:
    """The Hessian ``d^2 E / dp^2`` of :func:`rest_energy`, dense.

    At a rigid motion of the rest shape the residuals vanish and it reduces to the
    positive semi-definite ``int Q^T (sum_t w_t grad g_t grad g_t^T) Q``, whose null space
    holds the two translations and the rotation.

    Parameters
    ----------
    curve, rest, material, order, refine, v_elements, disks
        As in :func:`rest_energy`.

    Returns
    -------
    ndarray, shape (3N, 3N)
        Symmetric, layout ``p = [x0, y0, r0, ...]``.
    """
    terms = _RestTerms(curve, rest, material, order, refine, v_elements, disks)
    local = np.einsum("eqmi,eqmn,eqnj->eij", terms.q, terms.hess, terms.q)
    loc = terms.loc
    size = 3 * loc.n
    out = np.zeros((size, size), dtype=local.dtype)
    np.add.at(out, (loc.columns[:, :, None], loc.columns[:, None, :]), local)
    return out


def rod_densities(rest, mass, stretching, bending, damping=0.0) -> Material:
    """Densities that make the rest-shape energy and the kinetic energy those of a rod.

    For a rod with mass per length ``rho_A``, axial stiffness ``EA``, bending stiffness ``EI``
    and damping per length ``c`` (scalars or callables of ``u``), rest speed
    ``a0(u) = |c_rest'(u)|``:

    ===========  =====================  ===========================================
    density      value                  because (``int dv = 2``, ``ds = a0 du``)
    ===========  =====================  ===========================================
    ``mu``       ``rho_A a0 / 2``       ``int mu/2 |c_dot|^2 dv du = rho_A/2 |c_dot|^2 ds``
    ``gamma``    ``c a0 / 2``           the Rayleigh function ``c/2 |c_dot|^2 ds``
    ``alpha11``  ``EA / (2 a0)``        ``alpha11 (a - a0)^2 du = EA/2 ((a - a0)/a0)^2 ds``
    ``beta11``   ``EI / (2 a0^3)``      ``beta11 a0^4 (k - k0)^2 du = EI/2 (k - k0)^2 ds``
    ===========  =====================  ===========================================

    The last column derives each factor; none differs from the mapping it was specified by
    (``mu = rho_A a0/2, gamma = c a0/2, alpha11 = EA/(2 a0), beta11 = EI/(2 a0^3)``). The
    stretch and bending ones are exact for the rest-shape energy (checked against a scaled
    curved rod and a bent strand); the kinetic and damping ones hold for a thin strand, where
    ``s_dot ~ c_dot`` across the width (exactly for a rigid translation).
    ``alpha22``, ``beta12`` and ``beta22`` are 0: a rod says nothing about the radius, whose
    coordinates then have no stiffness of their own (add ``alpha22``/``beta12`` by building a
    :class:`~ddbsc.Material` from these callables if the radius must be held).

    Parameters
    ----------
    rest : DiskBSpline
        The rest curve.
    mass, stretching, bending : float or callable
        ``rho_A``, ``EA``, ``EI``; a callable takes ``u`` (array) and returns an array like it.
    damping : float or callable, default 0.0
        ``c``.

    Returns
    -------
    Material
        ``mu, gamma, alpha11, beta11`` as callables ``f(u, v)``, the other densities 0.
    """

    def per_u(value):
        return value if callable(value) else (lambda u, value=float(value): np.full_like(u, value))

    rho, ea, ei, c = (per_u(x) for x in (mass, stretching, bending, damping))

    def speed(u):
        u = np.asarray(u, dtype=float)
        jet = basis_derivatives(rest, u, 1) @ np.asarray(rest.disks, dtype=float)
        return np.hypot(jet[1, ..., 0], jet[1, ..., 1])

    def mu(u, v):
        return np.broadcast_to(rho(np.asarray(u, float)) * speed(u) / 2, np.shape(u))

    def gamma(u, v):
        return np.broadcast_to(c(np.asarray(u, float)) * speed(u) / 2, np.shape(u))

    def alpha11(u, v):
        return np.broadcast_to(ea(np.asarray(u, float)) / (2 * speed(u)), np.shape(u))

    def beta11(u, v):
        return np.broadcast_to(ei(np.asarray(u, float)) / (2 * speed(u) ** 3), np.shape(u))

    zero_damping = not callable(damping) and float(damping) == 0.0
    return Material(
        mu=mu, gamma=0.0 if zero_damping else gamma, alpha=(alpha11, 0.0), beta=(beta11, 0.0, 0.0)
    )
