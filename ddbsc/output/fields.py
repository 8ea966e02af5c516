"""Fields of the region for output: velocity and energy densities, from exact derivatives.

The energy densities are those of the paper's functional (``docs/math.md``), per unit
parameter area ``du dv``:

- tension ``1/2 (alpha11 |s_u|^2 + alpha22 |s_v|^2)``,
- rigidity ``1/2 (beta11 |s_uu|^2 + beta12 |s_uv|^2 + beta22 |s_vv|^2)``,
- kinetic ``1/2 mu |s_dot|^2`` with ``s_dot = J p_dot``,

with ``potential = tension + rigidity`` and ``total = potential + kinetic``. The derivatives
of ``s`` are exact (the jets of :mod:`ddbsc.geometry.jets`, as in
:meth:`DiskBSpline.derivatives`). :func:`densities` is the one place where the formula is
written: a rest shape, for instance, would change it there.

Two ways in: :func:`energy_densities` for one curve at any points (the engine-facing
reference), and :class:`Sampler` for many curves that share their knots, on a fixed
tensor grid of (u, v) (the frame writer and the per-curve energies of ``energies.csv``):
the basis is evaluated once, the jets of eq. (4) in a compiled loop and ``s_dot = J p_dot``
from the closed form of J.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from ..geometry.bspline import basis_derivatives
from ..geometry.curve import DiskBSpline, jacobian_coefficients
from ..geometry.jets import region_jet
from ..jit import register_jitable
from ..material import Material

#: The material densities the fields need.
COEFFICIENTS = ("mu", "alpha11", "alpha22", "beta11", "beta12", "beta22")
#: The energy densities of :func:`densities`, in output order.
ENERGIES = ("kinetic", "tension", "rigidity", "potential", "total")


def coefficients(material: Material | None, u, v) -> dict[str, np.ndarray | float]:
    """Material densities at parameters ``u, v`` (all zero without a material).

    A density given as values on the assembly grid (an ``(nu, nv)`` array) is defined only
    there; elsewhere its mean over the grid stands in for it.

    Returns
    -------
    dict
        ``name -> float or ndarray of u's shape`` for every name of :data:`COEFFICIENTS`.
    """
    if material is None:
        return dict.fromkeys(COEFFICIENTS, 0.0)
    out = {}
    for name in COEFFICIENTS:
        value = getattr(material, name)
        if isinstance(value, np.ndarray) and value.shape != np.shape(u):
            out[name] = float(np.mean(value))
        else:
            value = material.density(name, u, v)
            out[name] = value if np.ndim(value) else float(value)
    return out


@register_jitable
def point_densities(sq, sq_dot, mu, a11, a22, b11, b12, b22):
    """The formula: kinetic, tension and rigidity densities from squared norms.

    ``sq`` holds ``|s|^2, |s_u|^2, |s_v|^2, |s_uu|^2, |s_uv|^2, |s_vv|^2`` (a sequence of
    numbers or of arrays), ``sq_dot`` is ``|s_dot|^2``; the material densities broadcast
    against them. Compiled into the frame writer's loop as it is (:mod:`ddbsc.jit`).
    """
    kinetic = 0.5 * mu * sq_dot
    tension = 0.5 * (a11 * sq[1] + a22 * sq[2])
    rigidity = 0.5 * (b11 * sq[3] + b12 * sq[4] + b22 * sq[5])
    return kinetic, tension, rigidity


def densities(
    d: np.ndarray, sdot: np.ndarray, coef: Mapping[str, np.ndarray | float]
) -> dict[str, np.ndarray]:
    """The energy densities from the derivatives of ``s`` and its velocity.

    Parameters
    ----------
    d : ndarray, shape (..., 6, 2)
        ``s, s_u, s_v, s_uu, s_uv, s_vv`` (as :meth:`DiskBSpline.derivatives` returns them).
    sdot : ndarray, shape (..., 2)
        Velocity ``J p_dot`` of the same points.
    coef : mapping
        The densities of :data:`COEFFICIENTS`, numbers or arrays broadcasting to ``(...)``.

    Returns
    -------
    dict
        ``name -> ndarray (...)`` for every name of :data:`ENERGIES`.
    """
    sq = np.moveaxis(np.einsum("...ki,...ki->...k", d, d), -1, 0)  # |s|^2, |s_u|^2, ...
    kinetic, tension, rigidity = point_densities(
        sq, np.einsum("...i,...i->...", sdot, sdot), *(coef[k] for k in COEFFICIENTS)
    )
    return _complete(kinetic, tension, rigidity, d.shape[:-2])


def _complete(kinetic, tension, rigidity, shape) -> dict[str, np.ndarray]:
    out = {"kinetic": kinetic, "tension": tension, "rigidity": rigidity}
    out["potential"] = tension + rigidity
    out["total"] = out["potential"] + kinetic
    return {k: np.broadcast_to(v, shape) for k, v in out.items()}


def region_velocity(curve: DiskBSpline, pdot, u, v) -> np.ndarray:
    """Velocity ``J(u, v) pdot`` of region points, shape ``broadcast(u, v).shape + (2,)``."""
    first, block = curve.jacobian_local(u, v)
    local = np.asarray(pdot, dtype=float).reshape(-1, 3)[
        first[..., None] + np.arange(curve.degree + 1)
    ]
    return np.einsum("...ij,...j->...i", block, local.reshape(local.shape[:-2] + (-1,)))


def energy_densities(
    curve: DiskBSpline, material: Material | None, pdot, u, v
) -> dict[str, np.ndarray]:
    """Energy densities of one curve at region points ``(u, v)``.

    Parameters
    ----------
    curve : DiskBSpline
    material : Material or None
        None gives zero densities.
    pdot : array_like, shape (3N,)
        Generalized velocity.
    u, v : array_like
        Parameters, broadcasting to a common shape ``(...)``.

    Returns
    -------
    dict
        ``name -> ndarray (...)`` for every name of :data:`ENERGIES`.
    """
    u, v = np.broadcast_arrays(np.asarray(u, dtype=float), np.asarray(v, dtype=float))
    d = curve.derivatives(u, v)
    sdot = region_velocity(curve, pdot, u, v)
    return densities(d, sdot, coefficients(material, u, v))


# -- many curves on one tensor grid ---------------------------------------------------------
def _tensor_jets_loop(d, v, out):  # pragma: no cover - compiled by numba
    for s in range(d.shape[0]):
        for i in range(d.shape[1]):
            di = d[s, i]
            for j in range(v.size):
                sx, sy = region_jet(di, v[j])
                for k in range(6):
                    out[s, i, j, k, 0] = sx[k]
                    out[s, i, j, k, 1] = sy[k]


@register_jitable
def point_velocity(d, rates, v):
    """``s_dot = J p_dot`` at one point: ``A0 [c, r]' + A1 [c', r']'``.

    ``d`` and ``rates`` are (>= 2, 3): ``[x, y, r]`` and their u-derivative, of the curve
    and of its velocity. The entries of A0 and A1 are written out as
    :func:`ddbsc.geometry.curve._coefficient_entries` has them (``docs/math.md``, "The
    Jacobian in closed form"), on numbers, so that they compile to a tight loop.
    """
    dcx, dcy, r, dr = d[1, 0], d[1, 1], d[0, 2], d[1, 2]
    a = np.sqrt(dcx * dcx + dcy * dcy)
    tx, ty = dcx / a, dcy / a
    nx, ny = -ty, tx
    w = v * dr / a
    root = np.sqrt(1.0 - w * w)
    alpha = -(v * v) * r * dr / (a * a)
    beta = v * r / a
    gamma = w * w / root
    c_r, c_n = -(v * v) * dr / a, v * root
    c_t2, c_n2 = -(v * v) * r / a, -(v * v) * r * w / (a * root)
    # ds/dc' = alpha (N N^T - T T^T) + beta (gamma N T^T - S T N^T), entry by entry
    m00 = alpha * (nx * nx - tx * tx) + beta * (gamma * nx * tx - root * tx * nx)
    m01 = alpha * (nx * ny - tx * ty) + beta * (gamma * nx * ty - root * tx * ny)
    m10 = alpha * (ny * nx - ty * tx) + beta * (gamma * ny * tx - root * ty * nx)
    m11 = alpha * (ny * ny - ty * ty) + beta * (gamma * ny * ty - root * ty * ny)
    r_dot, dr_dot = rates[0, 2], rates[1, 2]
    vx = (
        rates[0, 0]
        + (c_r * tx + c_n * nx) * r_dot
        + m00 * rates[1, 0]
        + m01 * rates[1, 1]
        + (c_t2 * tx + c_n2 * nx) * dr_dot
    )
    vy = (
        rates[0, 1]
        + (c_r * ty + c_n * ny) * r_dot
        + m10 * rates[1, 0]
        + m11 * rates[1, 1]
        + (c_t2 * ty + c_n2 * ny) * dr_dot
    )
    return vx, vy


def _tensor_velocity_loop(d, rates, v, out):  # pragma: no cover - compiled by numba
    for s in range(d.shape[0]):
        for i in range(d.shape[1]):
            for j in range(v.size):
                out[s, i, j, 0], out[s, i, j, 1] = point_velocity(d[s, i], rates[s, i], v[j])


def _fields_loop(d, rates, v, coef, jets, sdot, dens):  # pragma: no cover - compiled
    # jets, velocity and the kinetic, tension and rigidity densities of every point, in
    # one pass; coef is (6, Sc, nu, nv) (COEFFICIENTS) with Sc 1 (shared by all) or S
    sq = np.empty(6)
    for s in range(d.shape[0]):
        c = s if coef.shape[1] > 1 else 0
        for i in range(d.shape[1]):
            di = d[s, i]
            for j in range(v.size):
                sx, sy = region_jet(di, v[j])
                for k in range(6):
                    jets[s, i, j, k, 0] = sx[k]
                    jets[s, i, j, k, 1] = sy[k]
                    sq[k] = sx[k] * sx[k] + sy[k] * sy[k]
                vx, vy = point_velocity(di, rates[s, i], v[j])
                sdot[s, i, j, 0], sdot[s, i, j, 1] = vx, vy
                kinetic, tension, rigidity = point_densities(
                    sq,
                    vx * vx + vy * vy,
                    coef[0, c, i, j],
                    coef[1, c, i, j],
                    coef[2, c, i, j],
                    coef[3, c, i, j],
                    coef[4, c, i, j],
                    coef[5, c, i, j],
                )
                dens[s, i, j, 0], dens[s, i, j, 1], dens[s, i, j, 2] = kinetic, tension, rigidity


_KERNELS: dict = {}


def _compiled(loop):
    """The numba-compiled ``loop``, or None without numba."""
    if loop not in _KERNELS:
        try:
            import numba

            _KERNELS[loop] = numba.njit(cache=True)(loop)
        except ImportError:  # pragma: no cover - numba is a core dependency
            _KERNELS[loop] = None
    return _KERNELS[loop]


def warm_kernels() -> None:
    """Compile (or load from numba's cache) the compiled loops now: before a fork, so that
    the writer process only runs them."""
    d = np.zeros((1, 1, 4, 3))
    d[0, 0, 1, 0] = 1.0
    v = np.zeros(1)
    tensor_jets(d, v)
    tensor_velocity(d, np.zeros((1, 1, 2, 3)), v)
    out = np.empty((1, 1, 1, 6, 2)), np.empty((1, 1, 1, 2)), np.empty((1, 1, 1, 3))
    _compiled(_fields_loop)(d, np.zeros((1, 1, 2, 3)), v, np.zeros((6, 1, 1, 1)), *out)


def tensor_jets(d: np.ndarray, v: np.ndarray, compiled: bool = True) -> np.ndarray:
    """``s`` and its exact (u, v)-derivatives on a tensor grid, for many curves at once.

    The jets of eq. (4) (:func:`~ddbsc.geometry.jets.region_jet`, as in
    :meth:`DiskBSpline.derivatives`), point by point in a compiled loop.

    Parameters
    ----------
    d : ndarray, shape (S, nu, 4, 3)
        ``[x, y, r]`` and their u-derivatives of orders 0..3 at the u-points of each curve.
    v : ndarray, shape (nv,)
    compiled : bool
        Run the numba loop; False runs the same jets on numpy arrays.

    Returns
    -------
    ndarray, shape (S, nu, nv, 6, 2)
        ``s, s_u, s_v, s_uu, s_uv, s_vv`` at every (curve, u, v).
    """
    d = np.ascontiguousarray(d, dtype=float)
    v = np.ascontiguousarray(v, dtype=float)
    kernel = _compiled(_tensor_jets_loop) if compiled else None
    shape = d.shape[:2] + (v.size,)
    if kernel is not None:
        out = np.empty(shape + (6, 2))
        kernel(d, v, out)
        return out
    sx, sy = region_jet(np.moveaxis(d, (2, 3), (0, 1))[..., None], v)
    return np.stack(
        [np.stack([np.broadcast_to(c, shape) for c in jet], -1) for jet in (sx, sy)], -1
    )


def tensor_velocity(
    d: np.ndarray, rates: np.ndarray, v: np.ndarray, compiled: bool = True
) -> np.ndarray:
    """``s_dot = J p_dot`` on a tensor grid: ``A0 [c, r]' + A1 [c', r']'`` with the closed
    form of J (:func:`~ddbsc.geometry.curve.jacobian_coefficients`; compiled, point by
    point, or on numpy arrays).

    Parameters
    ----------
    d : ndarray, shape (S, nu, >=2, 3)
        ``[x, y, r]`` and their first u-derivative at the u-points.
    rates : ndarray, shape (S, nu, >=2, 3)
        The same of the velocities ``p_dot``.
    v : ndarray, shape (nv,)
    compiled : bool

    Returns
    -------
    ndarray, shape (S, nu, nv, 2)
    """
    kernel = _compiled(_tensor_velocity_loop) if compiled else None
    if kernel is not None:
        out = np.empty(d.shape[:2] + (np.size(v), 2))
        kernel(
            np.ascontiguousarray(d, dtype=float),
            np.ascontiguousarray(rates, dtype=float),
            np.ascontiguousarray(v, dtype=float),
            out,
        )
        return out
    x = d[:, :, None]
    a0, a1 = jacobian_coefficients(x[..., 1, :2], x[..., 0, 2], x[..., 1, 2], v)
    r = rates[:, :, None]
    return np.einsum("...ij,...j->...i", a0, r[..., 0, :]) + np.einsum(
        "...ij,...j->...i", a1, r[..., 1, :]
    )


class Sampler:
    """Curves that share degree and knots, sampled at fixed u-points: the basis kept once.

    Parameters
    ----------
    degree : int
    knots : ndarray
    u : ndarray, shape (nu,)
        Parameters in the domain.
    spans : ndarray of int, shape (nu,), optional
        Knot span of each point (a one-sided limit at a knot; see
        :func:`~ddbsc.geometry.bspline.basis_derivatives`).
    """

    def __init__(self, degree: int, knots: np.ndarray, u: np.ndarray, spans=None):
        self.degree, self.knots = int(degree), np.asarray(knots, dtype=float)
        self.u = np.asarray(u, dtype=float)
        span, ders = basis_derivatives(self.knots, self.degree, self.u, 3, spans)
        n = self.knots.size - self.degree - 1
        # Dense (order, point, disk) matrices: one matrix product per order for all curves.
        self.matrix = np.zeros((4, self.u.size, n))
        rows = np.arange(self.u.size)[:, None]
        for k in range(4):
            self.matrix[k, rows, span[:, None] - self.degree + np.arange(self.degree + 1)] = ders[
                :, k
            ]

    def derivatives(self, disks: np.ndarray, order: int = 3) -> np.ndarray:
        """``[x, y, r]`` and u-derivatives up to ``order``: (S, N, 3) -> (S, nu, order + 1, 3).

        Also for velocities: ``disks`` may be the rates ``p_dot`` as (S, N, 3).
        """
        out = self.matrix[: order + 1] @ np.asarray(disks, dtype=float)[:, None]
        return np.moveaxis(out, 1, 2)  # (S, nu, order + 1, 3)

    def fields(self, disks, pdot, v, coef=None, compiled: bool = True):
        """Derivatives, velocity and (with ``coef``) energy densities on the grid ``u x v``.

        Parameters
        ----------
        disks, pdot : ndarray, shape (S, N, 3)
            Coordinates and generalized velocities of the S curves.
        v : ndarray, shape (nv,)
        coef : mapping or ndarray, optional
            Material densities as for :func:`densities`, arrays broadcasting to (S, nu, nv),
            or as :func:`coefficient_array` returns them.
        compiled : bool
            One compiled pass over the points; False: the same on numpy arrays.

        Returns
        -------
        d : ndarray, shape (S, nu, nv, 6, 2)
        sdot : ndarray, shape (S, nu, nv, 2)
        energies : dict of ndarray (S, nu, nv), or None without ``coef``
        """
        return tensor_fields(self.derivatives(disks), self.derivatives(pdot, 1), v, coef, compiled)


def tensor_fields(du, rates, v, coef=None, compiled: bool = True):
    """:func:`tensor_jets`, :func:`tensor_velocity` and (with ``coef``) :func:`densities`
    on a tensor grid, in one compiled pass (the arguments as :meth:`Sampler.fields` has them,
    ``du`` (S, nu, 4, 3) and ``rates`` (S, nu, >=2, 3) its derivatives)."""
    v = np.ascontiguousarray(v, dtype=float)
    kernel = _compiled(_fields_loop) if compiled and coef is not None else None
    if kernel is None:
        d = tensor_jets(du, v, compiled)
        sdot = tensor_velocity(du, rates, v, compiled)
        if coef is not None and not isinstance(coef, Mapping):
            coef = {
                k: np.asarray(c)[:, None] if c.shape[0] == 1 else c
                for k, c in zip(COEFFICIENTS, coef, strict=True)
            }
        return d, sdot, (None if coef is None else densities(d, sdot, coef))
    if isinstance(coef, Mapping):
        coef = coefficient_array(coef, du.shape[0], du.shape[1], v.size)
    shape = du.shape[:2] + (v.size,)
    d, sdot, dens = np.empty(shape + (6, 2)), np.empty(shape + (2,)), np.empty(shape + (3,))
    kernel(
        np.ascontiguousarray(du, dtype=float),
        np.ascontiguousarray(rates[:, :, :2], dtype=float),
        v,
        coef,
        d,
        sdot,
        dens,
    )
    return d, sdot, _complete(dens[..., 0], dens[..., 1], dens[..., 2], shape)


def coefficient_array(coef: Mapping, n: int, nu: int, nv: int) -> np.ndarray:
    """Material densities (numbers or arrays broadcasting to (n, nu, nv)) as one array
    (6, Sc, nu, nv) in the order of :data:`COEFFICIENTS`, Sc 1 where all curves share them."""
    shared = all(np.ndim(coef[k]) < 3 for k in COEFFICIENTS)
    shape = (1 if shared else n, nu, nv)
    return np.ascontiguousarray(
        np.stack([np.broadcast_to(np.asarray(coef[k], dtype=float), shape) for k in COEFFICIENTS])
    )


def integrate(energies: Mapping[str, np.ndarray], weights: np.ndarray) -> dict[str, np.ndarray]:
    """Energies per curve: densities (S, nu, nv) summed with quadrature weights (nu, nv)."""
    return {k: np.einsum("suv,uv->s", np.asarray(v), weights) for k, v in energies.items()}
