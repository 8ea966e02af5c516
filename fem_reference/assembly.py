"""Quadrature assembly of M, D, K, the distributed force and the energy with scikit-fem.

The parameter rectangle ``[u_min, u_max] x [-1, 1]`` is meshed with a scikit-fem
:class:`~skfem.MeshQuad` (``MeshQuad.init_tensor``) whose vertical edges are the distinct
knots, each knot span split into ``2**refine`` equal parts, so that every element lies inside
one polynomial piece of the B-spline basis, and whose horizontal edges are
:func:`v_breakpoints`. Refinement acts in u only: the integrand carries ``1/|c'(u)|``,
whose complex singularities (zeros of ``c'_x^2 + c'_y^2``) lie close to the real axis for
strongly curved skeletons and make Gauss convergence in u slow on a whole span. In v the
integrand is a polynomial times powers of ``sqrt(1 - (v w)^2)``, ``w = r'/|c'|``, whose branch
points ``v = +-1/w`` approach ``v = +-1`` as the envelope comes close to being lost
(``|r'|`` close to ``|c'|``); by default the v-elements are graded geometrically towards
``v = +-1`` by an amount set from ``max |w|`` (one element when ``max |w| <= 1/2``).
Close to the loss of the envelope (``max |w|`` above about 0.8) the branch points also come
close to the real u-axis and the default accuracy degrades; raise ``refine`` there (measured
for K: ``max |w| = 0.86``: 1e-8 at the defaults, 4e-13 with ``refine=5``; ``max |w| = 0.96``:
3e-3 and 1e-7), and check with :func:`convergence`.
The integrals use scikit-fem's tensor Gauss
rule of ``intorder = order`` (``ceil((order + 1) / 2)`` points per direction, exact for
polynomials of degree ``order`` in each variable): the points and the weights
``|det DF| w_q`` come from a :class:`~skfem.Basis`, and the energy is integrated with a
:class:`~skfem.Functional`.

The B-spline basis is evaluated with :class:`scipy.interpolate.BSpline`, and ``J`` and its
derivatives come from :mod:`fem_reference.symbolic`; nothing of the engine's discretisation
is used.

Densities given as grid arrays of shape ``(nu, nv)`` are read as values on the uniform grid
``linspace(u_min, u_max, nu) x linspace(-1, 1, nv)`` and interpolated bilinearly
(:class:`scipy.interpolate.RegularGridInterpolator`, ``method="linear"``) to the quadrature
points; the result is then only as accurate as that interpolation. This matches the engine
only when the engine assembles on that uniform grid (``grid=(nu, nv)``, the paper's
finite-difference grid): the engine reads such an array as values at the nodes of whatever
grid it assembles on, and its default grid is a Gauss rule, whose points are not uniform.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sps
from scipy.interpolate import BSpline, RegularGridInterpolator
from skfem import Basis, ElementQuad1, Functional, MeshQuad

from ddbsc.material import DENSITIES

from .symbolic import DERIVATIVES, REGION_DERIVATIVES, jacobian_coefficients, offset_derivatives

#: Default Gauss order (scikit-fem ``intorder``) per direction.
DEFAULT_ORDER = 16
#: Default number of halvings of every knot span in u (``2**refine`` elements per span).
DEFAULT_REFINE = 3
#: Default v-elements: None grades them automatically (:func:`v_breakpoints`).
DEFAULT_V_ELEMENTS = None
#: Most geometric layers towards ``v = +-1`` the automatic v-mesh uses.
MAX_V_LAYERS = 8

#: Terms of the stiffness matrix, eq. (17): density name and derivative of J.
STIFFNESS_TERMS = (
    ("alpha11", "Ju"),
    ("alpha22", "Jv"),
    ("beta11", "Juu"),
    ("beta12", "Juv"),
    ("beta22", "Jvv"),
)

#: Highest u-derivative of the basis any quantity here needs (J_uu uses N''').
_MAX_BASIS_DERIVATIVE = 3


# -- B-spline basis and geometry ---------------------------------------------------------------
def basis_derivatives(curve, u, nmax: int = _MAX_BASIS_DERIVATIVE) -> np.ndarray:
    """All B-spline basis functions of ``curve`` and their u-derivatives at ``u``.

    Parameters
    ----------
    curve : DiskBSpline
        Only ``curve.knots``, ``curve.degree`` and ``curve.n_disks`` are read.
    u : array_like, shape (...)
        Parameters in the domain. At an interior knot the right-hand piece is used.
    nmax : int
        Highest derivative.

    Returns
    -------
    ndarray, shape (nmax + 1, ..., N)
        ``out[m, ..., i]`` is ``N_i^(m)(u)``; derivatives above the degree are zero.
    """
    u = np.asarray(u, dtype=float)
    n, k = curve.n_disks, curve.degree
    spline = BSpline(np.asarray(curve.knots, dtype=float), np.eye(n), k, extrapolate=True)
    out = np.zeros((nmax + 1,) + u.shape + (n,))
    flat = u.ravel()
    for m in range(min(nmax, k) + 1):
        # spline(x, nu=m) rather than spline.derivative(m): the latter refuses repeated knots
        out[m] = spline(flat, nu=m).reshape(u.shape + (n,))
    return out


def _geometry_arguments(ders: np.ndarray, disks: np.ndarray, v) -> tuple:
    """Arguments of the symbolic functions from basis derivatives ``(4, ..., N)``."""
    g = ders @ disks  # (4, ..., 3): [x, y, r] and u-derivatives
    return (
        g[1, ..., 0],
        g[1, ..., 1],
        g[2, ..., 0],
        g[2, ..., 1],
        g[3, ..., 0],
        g[3, ..., 1],
        g[0, ..., 2],
        g[1, ..., 2],
        g[2, ..., 2],
        g[3, ..., 2],
        v,
    ), g


def region_derivatives(curve, u, v, disks=None) -> dict[str, np.ndarray]:
    """The region ``s(u, v)`` of eq. (4) and its exact parameter derivatives.

    Parameters
    ----------
    curve : DiskBSpline
    u, v : array_like, shape (...)
        Parameters (broadcast together).
    disks : array_like, shape (N, 3), optional
        Replaces ``curve.disks``; may be complex (for complex-step differentiation).

    Returns
    -------
    dict of str to ndarray, each of shape (..., 2)
        Keys ``"s", "su", "sv", "suu", "suv", "svv"``.
    """
    u, v = np.broadcast_arrays(np.asarray(u, dtype=float), np.asarray(v, dtype=float))
    disks = np.asarray(curve.disks if disks is None else disks)
    ders = basis_derivatives(curve, u)
    args, g = _geometry_arguments(ders, disks, v)
    f = offset_derivatives()(*args)
    out = {name: f[..., k, :] for k, name in enumerate(REGION_DERIVATIVES)}
    out["s"] = out["s"] + g[0, ..., :2]
    out["su"] = out["su"] + g[1, ..., :2]
    out["suu"] = out["suu"] + g[2, ..., :2]
    return out


def jacobian(curve, u, v, name: str = "J") -> np.ndarray:
    """The Jacobian ``J = ds/dp`` or one of its exact parameter derivatives, dense.

    Parameters
    ----------
    curve : DiskBSpline
    u, v : array_like, shape (...)
    name : str
        ``"J", "Ju", "Jv", "Juu", "Juv"`` or ``"Jvv"``.

    Returns
    -------
    ndarray, shape (..., 2, 3N)
        Columns ordered like ``p = [x0, y0, r0, x1, ...]``.
    """
    if name not in DERIVATIVES:
        raise ValueError(f"name must be one of {tuple(DERIVATIVES)}, got {name!r}")
    u, v = np.broadcast_arrays(np.asarray(u, dtype=float), np.asarray(v, dtype=float))
    ders = basis_derivatives(curve, u)
    args, _ = _geometry_arguments(ders, np.asarray(curve.disks, dtype=float), v)
    coefficients, nterms = jacobian_coefficients(name)
    b = coefficients(*args)  # (..., m, 2, 3)
    out = np.einsum("...mak,m...i->...aik", b, ders[:nterms])
    return out.reshape(out.shape[:-2] + (-1,))


# -- quadrature ---------------------------------------------------------------------------------
@dataclass(frozen=True)
class Quadrature:
    """Quadrature points and weights on the knot-aligned scikit-fem mesh.

    Attributes
    ----------
    mesh : skfem.MeshQuad
    basis : skfem.CellBasis
        ``ElementQuad1`` basis with ``intorder = order``; only its quadrature is used.
    u, v : ndarray, shape (n_elements, n_points)
        Global quadrature points.
    dx : ndarray, shape (n_elements, n_points)
        Weights times ``|det DF|`` (scikit-fem's ``basis.dx``).
    first : ndarray of int, shape (n_elements,)
        First disk whose basis function is nonzero on each element; disks
        ``first .. first + degree`` are the active ones.
    order, refine : int
    v_breaks : ndarray, shape (n_v + 1,)
        Element edges in v.
    """

    mesh: MeshQuad
    basis: Basis
    u: np.ndarray
    v: np.ndarray
    dx: np.ndarray
    first: np.ndarray
    order: int
    refine: int
    v_breaks: np.ndarray

    @property
    def n_elements(self) -> int:
        return self.u.shape[0]

    @property
    def n_points(self) -> int:
        return self.u.size


def refined_breaks(knots, refine: int) -> np.ndarray:
    """Distinct knots with every span split into ``2**refine`` equal parts, shape (m,)."""
    breaks = np.unique(np.asarray(knots, dtype=float))
    t = np.linspace(0.0, 1.0, 2**refine + 1)[:-1]
    inner = breaks[:-1, None] + (breaks[1:] - breaks[:-1])[:, None] * t
    return np.append(inner.ravel(), breaks[-1])


def envelope_ratio(curve, samples: int = 65) -> float:
    """``max |r'(u)| / |c'(u)|`` sampled at ``samples`` points per knot span (ends included).

    Below 1 wherever the envelope of eq. (4) exists.
    """
    breaks = np.unique(np.asarray(curve.knots, dtype=float))
    t = np.linspace(0.0, 1.0, samples)
    u = (breaks[:-1, None] + (breaks[1:] - breaks[:-1])[:, None] * t).ravel()
    ders = basis_derivatives(curve, u, 1) @ np.asarray(curve.disks, dtype=float)
    speed = np.hypot(ders[1, :, 0], ders[1, :, 1])
    return float(np.max(np.abs(ders[1, :, 2]) / speed))


def v_breakpoints(curve, v_elements: int | None = DEFAULT_V_ELEMENTS) -> np.ndarray:
    """Element edges across ``v in [-1, 1]``.

    Parameters
    ----------
    curve : DiskBSpline
    v_elements : int or None
        An int gives that many equal elements. None grades automatically: with
        ``w = max |r'|/|c'|`` (:func:`envelope_ratio`) and ``d = 1/w - 1`` the distance of the
        branch points ``v = +-1/w`` of ``sqrt(1 - (v w)^2)`` beyond ``+-1``, one element if
        ``d >= 1``, else edges ``+-(1 - 2^-k)``, ``k = 0 .. L``, with
        ``L = ceil(log2(1/d))`` (at most :data:`MAX_V_LAYERS`), so that the last elements
        are no longer than ``d``.

    Returns
    -------
    ndarray, shape (n_v + 1,)
    """
    if v_elements is not None:
        if isinstance(v_elements, bool) or int(v_elements) != v_elements or v_elements < 1:
            raise ValueError(f"v_elements must be None or an integer >= 1, got {v_elements!r}")
        return np.linspace(-1.0, 1.0, int(v_elements) + 1)
    ratio = envelope_ratio(curve)
    distance = 1.0 / ratio - 1.0 if ratio > 0 else np.inf
    if distance >= 1.0:
        return np.array([-1.0, 1.0])
    layers = int(min(MAX_V_LAYERS, max(1, np.ceil(np.log2(1.0 / distance)))))
    half = np.append(1.0 - 2.0 ** -np.arange(layers + 1), 1.0)
    return np.unique(np.concatenate([-half, half]))


def quadrature(
    curve,
    order: int = DEFAULT_ORDER,
    refine: int = DEFAULT_REFINE,
    v_elements: int | None = DEFAULT_V_ELEMENTS,
) -> Quadrature:
    """Build the knot-aligned mesh and scikit-fem's quadrature on it.

    Parameters
    ----------
    curve : DiskBSpline
    order : int
        scikit-fem ``intorder`` (Gauss rule exact for degree ``order`` per direction).
    refine : int
        Every knot span is split into ``2**refine`` equal elements in u.
    v_elements : int or None
        Elements across ``v in [-1, 1]``; None grades them (:func:`v_breakpoints`).

    Returns
    -------
    Quadrature
    """
    checks = (("order", order, 1), ("refine", refine, 0))
    for label, value, low in checks:
        if isinstance(value, bool) or int(value) != value or value < low:
            raise ValueError(f"{label} must be an integer >= {low}, got {value!r}")
    knots = np.asarray(curve.knots, dtype=float)
    v_breaks = v_breakpoints(curve, v_elements)
    mesh = MeshQuad.init_tensor(refined_breaks(knots, int(refine)), v_breaks)
    basis = Basis(mesh, ElementQuad1(), intorder=int(order))
    x = np.asarray(basis.global_coordinates())
    # Span of each element from its centre: t[l] <= u_c < t[l + 1], first = l - degree.
    centre = mesh.p[0, mesh.t].mean(axis=0)
    span = np.searchsorted(knots, centre, side="right") - 1
    span = np.clip(span, curve.degree, curve.n_disks - 1)
    return Quadrature(
        mesh=mesh,
        basis=basis,
        u=x[0],
        v=x[1],
        dx=np.asarray(basis.dx),
        first=span - curve.degree,
        order=int(order),
        refine=int(refine),
        v_breaks=v_breaks,
    )


def density_values(material, name: str, curve, u: np.ndarray, v: np.ndarray) -> np.ndarray:
    """Density ``name`` of ``material`` at points ``u, v``.

    Scalars and callables go through ``material.density``; a grid array ``(nu, nv)`` is
    interpolated bilinearly from the engine's uniform grid over
    ``[u_min, u_max] x [-1, 1]`` (see the module docstring).

    Returns
    -------
    ndarray, shape u.shape
    """
    if name not in DENSITIES:
        raise ValueError(f"unknown density {name!r}; expected one of {DENSITIES}")
    value = getattr(material, name)
    if isinstance(value, np.ndarray):
        lo, hi = curve.domain
        grid = (np.linspace(lo, hi, value.shape[0]), np.linspace(-1.0, 1.0, value.shape[1]))
        interp = RegularGridInterpolator(grid, value, method="linear")
        pts = np.stack([np.clip(u, lo, hi), np.clip(v, -1.0, 1.0)], axis=-1)
        return interp(pts)
    return np.broadcast_to(np.asarray(material.density(name, u, v), dtype=float), u.shape)


def _is_zero(material, name: str) -> bool:
    value = getattr(material, name)
    return not callable(value) and not isinstance(value, np.ndarray) and float(value) == 0.0


class _LocalJacobians:
    """Compact Jacobians at the quadrature points: only the active disks of each element."""

    def __init__(self, curve, quad: Quadrature, disks=None):
        self.quad = quad
        self.n = curve.n_disks
        self.width = curve.degree + 1
        ders = basis_derivatives(curve, quad.u)  # (4, ne, nq, N)
        idx = quad.first[:, None] + np.arange(self.width)  # (ne, p + 1)
        self.local = np.take_along_axis(
            ders, np.broadcast_to(idx[None, :, None, :], ders.shape[:3] + (self.width,)), axis=-1
        )  # (4, ne, nq, p + 1)
        disks = np.asarray(curve.disks, dtype=float) if disks is None else np.asarray(disks)
        self.disks = disks
        self.args, self.jet = _geometry_arguments(ders, disks, quad.v)  # jet: (4, ne, nq, 3)
        self.columns = (3 * quad.first[:, None] + np.arange(3 * self.width)).astype(np.intp)

    def block(self, name: str) -> np.ndarray:
        """Local ``name`` ("J", "Ju", ...) of shape (ne, nq, 2, 3 (p + 1))."""
        coefficients, nterms = jacobian_coefficients(name)
        b = coefficients(*self.args)  # (ne, nq, m, 2, 3)
        out = np.einsum("eqmak,meqj->eqajk", b, self.local[:nterms])
        return out.reshape(out.shape[:3] + (-1,))

    def matrix(self, weight: np.ndarray, name: str) -> sps.csr_array:
        """``sum_q weight_q B_q^T B_q`` scattered into a sparse (3N, 3N) matrix."""
        b = self.block(name)
        local = np.einsum("eq,eqai,eqaj->eij", weight, b, b)
        return self.scatter_matrix(0.5 * (local + local.transpose(0, 2, 1)))

    def scatter_matrix(self, local: np.ndarray) -> sps.csr_array:
        cols = self.columns
        rows = np.broadcast_to(cols[:, :, None], local.shape)
        colm = np.broadcast_to(cols[:, None, :], local.shape)
        size = 3 * self.n
        out = sps.coo_array((local.ravel(), (rows.ravel(), colm.ravel())), shape=(size, size))
        return out.tocsr()

    def scatter_vector(self, local: np.ndarray) -> np.ndarray:
        out = np.zeros(3 * self.n, dtype=local.dtype)
        np.add.at(out, self.columns.ravel(), local.ravel())
        return out


# -- public assembly ---------------------------------------------------------------------------
@dataclass(frozen=True)
class FEMAssembly:
    """Matrices of the energy functional assembled by quadrature.

    Attributes
    ----------
    M, D, K : scipy.sparse.csr_array, shape (3N, 3N)
        ``int mu J^T J``, ``int gamma J^T J`` and eq. (17), layout ``p = [x0, y0, r0, ...]``.
    K_terms : dict of str to scipy.sparse.csr_array
        The five terms of K by density name ("alpha11", ..., "beta22"); a term whose
        density is the scalar 0 is absent.
    quadrature : Quadrature
        Mesh and quadrature used.
    """

    M: sps.csr_array
    D: sps.csr_array
    K: sps.csr_array
    K_terms: dict = field(repr=False)
    quadrature: Quadrature = field(repr=False)

    def potential(self, p) -> float:
        """``1/2 p^T K p`` for coordinates ``p`` of shape (3N,)."""
        p = np.asarray(p, dtype=float)
        return 0.5 * float(p @ (self.K @ p))


def assemble(
    curve,
    material,
    order: int = DEFAULT_ORDER,
    refine: int = DEFAULT_REFINE,
    v_elements: int | None = DEFAULT_V_ELEMENTS,
) -> FEMAssembly:
    """Assemble ``M``, ``D`` and ``K`` of the D-DBSC energy functional by quadrature.

    .. math::

        M = \\iint \\mu J^T J, \\quad D = \\iint \\gamma J^T J, \\quad
        K = \\iint \\alpha_{11} J_u^T J_u + \\alpha_{22} J_v^T J_v + \\beta_{11} J_{uu}^T J_{uu}
            + \\beta_{12} J_{uv}^T J_{uv} + \\beta_{22} J_{vv}^T J_{vv}

    over ``[u_min, u_max] x [-1, 1]``, with exact (symbolic) derivatives of ``J``.

    Parameters
    ----------
    curve : DiskBSpline
        Reads ``disks``, ``degree``, ``knots``, ``domain``, ``n_disks``.
    material : Material
        Densities: scalars, callables ``f(u, v)`` or grid arrays ``(nu, nv)`` (interpolated
        bilinearly, see the module docstring).
    order : int, default DEFAULT_ORDER
        scikit-fem ``intorder`` of the Gauss rule.
    refine : int, default DEFAULT_REFINE
        Every knot span is split into ``2**refine`` elements in u.
    v_elements : int or None, default DEFAULT_V_ELEMENTS
        Elements across ``v``; None (default) grades them from the curve
        (:func:`v_breakpoints`).

    Returns
    -------
    FEMAssembly
        ``.M, .D, .K`` sparse ``(3N, 3N)``.
    """
    quad = quadrature(curve, order, refine, v_elements)
    loc = _LocalJacobians(curve, quad)
    size = 3 * curve.n_disks
    empty = sps.csr_array((size, size))

    def weighted(name: str) -> np.ndarray:
        return density_values(material, name, curve, quad.u, quad.v) * quad.dx

    mass = empty if _is_zero(material, "mu") else loc.matrix(weighted("mu"), "J")
    damping = empty if _is_zero(material, "gamma") else loc.matrix(weighted("gamma"), "J")
    terms = {}
    for density, derivative in STIFFNESS_TERMS:
        if not _is_zero(material, density):
            terms[density] = loc.matrix(weighted(density), derivative)
    stiffness = sum(terms.values(), empty.copy())
    return FEMAssembly(
        M=mass, D=damping, K=sps.csr_array(stiffness), K_terms=terms, quadrature=quad
    )


def distributed_force(
    curve,
    f,
    order: int = DEFAULT_ORDER,
    refine: int = DEFAULT_REFINE,
    v_elements: int | None = DEFAULT_V_ELEMENTS,
) -> np.ndarray:
    """Generalized force ``int J^T f du dv`` of a distributed load.

    Parameters
    ----------
    curve : DiskBSpline
    f : array_like, shape (2,), or callable
        A constant force density, or ``f(u, v)`` taking arrays of shape (...) and returning
        shape (..., 2).
    order, refine, v_elements
        As in :func:`assemble`.

    Returns
    -------
    ndarray, shape (3N,)
    """
    quad = quadrature(curve, order, refine, v_elements)
    loc = _LocalJacobians(curve, quad)
    if callable(f):
        values = np.asarray(f(quad.u, quad.v), dtype=float)
    else:
        values = np.asarray(f, dtype=float)
        if values.shape != (2,):
            raise ValueError(f"a constant force density must have shape (2,), got {values.shape}")
    values = np.broadcast_to(values, quad.u.shape + (2,))
    b = loc.block("J")
    local = np.einsum("eq,eqai,eqa->ei", quad.dx, b, values)
    return loc.scatter_vector(local)


def energy(
    curve,
    material,
    order: int = DEFAULT_ORDER,
    refine: int = DEFAULT_REFINE,
    v_elements: int | None = DEFAULT_V_ELEMENTS,
) -> float:
    """Potential energy ``U`` integrated directly from the derivatives of ``s``.

    .. math::

        U = \\frac12 \\iint \\alpha_{11} |s_u|^2 + \\alpha_{22} |s_v|^2 + \\beta_{11} |s_{uu}|^2
            + \\beta_{12} |s_{uv}|^2 + \\beta_{22} |s_{vv}|^2 \\, du\\, dv,

    with a scikit-fem :class:`~skfem.Functional` on the same mesh and quadrature as
    :func:`assemble`. It does not use ``J``, so ``U = 1/2 p^T K p`` is a check.

    Parameters
    ----------
    curve : DiskBSpline
    material : Material
    order, refine, v_elements
        As in :func:`assemble`.

    Returns
    -------
    float
    """
    quad = quadrature(curve, order, refine, v_elements)

    def integrand(w) -> np.ndarray:
        u, v = w.x[0], w.x[1]  # plain arrays (n_elements, n_points)
        ds = region_derivatives(curve, u, v)
        total = np.zeros(u.shape)
        keys = ("su", "sv", "suu", "suv", "svv")
        for (density, _), key in zip(STIFFNESS_TERMS, keys, strict=True):
            if not _is_zero(material, density):
                rho = density_values(material, density, curve, u, v)
                total += rho * np.sum(ds[key] ** 2, axis=-1)
        return 0.5 * total

    return float(Functional(integrand).assemble(quad.basis))


# -- convergence --------------------------------------------------------------------------------
def _relative(a, b) -> float:
    """``||a - b||_F / ||b||_F`` (0 when both vanish)."""
    a = a.toarray() if sps.issparse(a) else np.asarray(a)
    b = b.toarray() if sps.issparse(b) else np.asarray(b)
    nb = np.linalg.norm(b)
    diff = np.linalg.norm(a - b)
    if nb == 0.0:
        return 0.0 if diff == 0.0 else np.inf
    return float(diff / nb)


def convergence(
    curve,
    material,
    order: int = DEFAULT_ORDER,
    refine: int = DEFAULT_REFINE,
    v_elements: int | None = DEFAULT_V_ELEMENTS,
) -> dict[str, float]:
    """Relative Frobenius difference of ``M, D, K`` at ``(order, refine)`` against
    ``(order + 4, refine + 1)``.

    Both use the same v-elements, so the v-direction is probed through the order only. This is
    the self-convergence check that the defaults are chosen by: below 1e-8 for smooth curves.

    Parameters
    ----------
    curve : DiskBSpline
    material : Material
    order, refine, v_elements
        As in :func:`assemble`.

    Returns
    -------
    dict
        Keys ``"M", "D", "K"``.
    """
    a = assemble(curve, material, order, refine, v_elements)
    b = assemble(curve, material, order + 4, refine + 1, v_elements)
    return {key: _relative(getattr(a, key), getattr(b, key)) for key in ("M", "D", "K")}


def order_study(
    curve,
    material,
    orders: Sequence[int] = (2, 4, 6, 8, 10, 12),
    refine: int = DEFAULT_REFINE,
    v_elements: int | None = DEFAULT_V_ELEMENTS,
    reference: tuple[int, int] | None = None,
) -> dict[str, list]:
    """Relative error of ``M, D, K`` against the quadrature order (a self-convergence study).

    Parameters
    ----------
    curve : DiskBSpline
    material : Material
    orders : sequence of int
        Gauss orders to try, at fixed ``refine``.
    refine, v_elements
        As in :func:`assemble`.
    reference : (order, refine), optional
        Reference assembly; default ``(max(orders) + 4, refine + 1)``.

    Returns
    -------
    dict
        ``"orders"`` (list of int), ``"M"``, ``"D"``, ``"K"`` (lists of relative Frobenius
        errors, one per order) and ``"reference"`` (the reference ``(order, refine)``).
    """
    orders = [int(o) for o in orders]
    if reference is None:
        reference = (max(orders) + 4, refine + 1)
    ref = assemble(curve, material, reference[0], reference[1], v_elements)
    out: dict[str, list] = {"orders": orders, "M": [], "D": [], "K": [], "reference": reference}
    for o in orders:
        a = assemble(curve, material, o, refine, v_elements)
        for key in ("M", "D", "K"):
            out[key].append(_relative(getattr(a, key), getattr(ref, key)))
    return out
