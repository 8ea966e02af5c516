"""Rest shapes: an elastic energy measured from the shape a curve was drawn in.

The paper's energy measures ``s_u, s_v, s_uu, ...`` from zero, so tension pulls every curve
toward a point and rigidity toward a straight line. With a rest curve (same knots and
degree) the elastic energy becomes, per unit parameter area (``docs/rest-shapes.md``)::

    alpha11/2 (a - a0)^2 + alpha22/2 (r - r0)^2 + beta11/2 a0^4 (kappa - kappa0)^2
        + beta12/2 (r' - r0')^2

with ``a = |c'|`` the skeleton's parameter speed, ``kappa = (c' x c'')/a^3`` its signed
curvature, ``r, r'`` the radius and its slope, and ``a0, kappa0, r0, r0'`` those of the rest
curve at the same u: the paper's tension and rigidity terms on the skeleton, measured in a
frame that turns with the curve at every point. They are intrinsic, so any rigid motion of
the rest shape costs nothing and large rotations are exact; stretch is measured on the
skeleton (no coupling of bending to the width's stretch), so a rod's EA and EI are what
:meth:`ddbsc.material.Material.rod` is given. ``beta22`` is not used.

The integrand depends on u only; it is integrated with the weights of the plan's grid
(the densities, summed across v), at the grid's u-points.
"""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..geometry.curve import DiskBSpline
from .integrands import rest_terms

#: The material densities of the four terms, in the kernels' order.
REST_DENSITIES = ("alpha11", "alpha22", "beta11", "beta12")


class RestShape:
    """The rest curves of a plan's strands, sampled at its u-points.

    Parameters
    ----------
    plan : AssemblyPlan
    curves : sequence of DiskBSpline
        One rest curve per strand, on the plan's knots and degree.

    Attributes
    ----------
    values : ndarray, shape (S, nu, 4)
        ``a0, kappa0, r0, r0'`` at the u-points.
    weights : ndarray, shape (4, nu)
        Weighted densities of the four terms (:data:`REST_DENSITIES`), summed across v.
    """

    def __init__(self, plan, curves):
        curves = tuple(curves)
        if len(curves) != plan.strands:
            raise ParameterError(f"{len(curves)} rest curves for {plan.strands} strands")
        for i, c in enumerate(curves):
            if not isinstance(c, DiskBSpline):
                raise ParameterError(f"rest curve {i} is not a DiskBSpline: {c!r}")
            if c.degree != plan.degree or not np.array_equal(c.knots, plan.knots):
                raise ParameterError(
                    f"rest curve {i} has another basis (degree {c.degree}, "
                    f"{c.n_disks} disks) than the simulated curve (degree {plan.degree}, "
                    f"{plan.n_disks} disks): draw it on the same knots"
                )
        self.plan = plan
        p = np.concatenate([c.p for c in curves])
        d = plan.backend.derivatives(p, 2)  # (S, nu, 3, 3)
        speed = np.hypot(d[..., 1, 0], d[..., 1, 1])
        cross = d[..., 1, 0] * d[..., 2, 1] - d[..., 1, 1] * d[..., 2, 0]
        self.values = np.ascontiguousarray(
            np.stack([speed, cross / speed**3, d[..., 0, 2], d[..., 1, 2]], axis=-1)
        )
        self.weights = np.ascontiguousarray(
            np.stack([plan.densities[name].sum(axis=1) for name in REST_DENSITIES])
        )

    def evaluate(self, p: np.ndarray, compiled: bool = True):
        """Energy, force and tangent of the rest-shape terms at coordinates p (S 3N,).

        Returns
        -------
        energy : ndarray, shape (S,)
        force : ndarray, shape (S 3N,)
            ``dE/dp``.
        tangent : ndarray, shape (S, 3N, 3N)
            ``d^2 E/dp^2`` per strand.
        """
        plan = self.plan
        disks = np.asarray(p, dtype=float).reshape(plan.strands, plan.n_disks, 3)
        if compiled:
            from .backends.numba_gauss import AVAILABLE, rest_kernel

            if AVAILABLE:
                energy, force, tangent = rest_kernel(
                    disks, plan.first, plan.ders, self.values, self.weights
                )
                return energy, force.ravel(), tangent
        return self._numpy(disks)

    def _numpy(self, disks: np.ndarray):
        """The same on arrays of all points (the reference of the compiled kernel)."""
        plan = self.plan
        s, nu = disks.shape[0], plan.grid.u.size
        d = np.moveaxis(plan.backend.derivatives(disks.ravel(), 2), (2, 3), (0, 1))  # (3, 3, S, nu)
        grad, hess = np.zeros((12, s, nu)), np.zeros((12, 12, s, nu))
        rest = np.moveaxis(self.values, -1, 0)  # (4, S, nu)
        energy = rest_terms(d, *rest, *self.weights, grad, hess)
        k1 = plan.degree + 1
        b = plan.ders[:, :3]  # (nu, 3, k + 1)
        g = grad.reshape(4, 3, s, nu)[:3]
        h = hess.reshape(4, 3, 4, 3, s, nu)[:3, :, :3]
        local_f = np.einsum("pij,icsp->spjc", b, g)  # (S, nu, k + 1, 3)
        local_h = np.einsum("pij,icIDsp,pIJ->spjcJD", b, h, b).reshape(s, nu, 3 * k1, 3 * k1)
        n = plan.n_disks
        force = np.zeros((s, n, 3))
        tangent = np.zeros((s, 3 * n, 3 * n))
        for point, first in enumerate(plan.first):
            force[:, first : first + k1] += local_f[:, point]
            sl = slice(3 * first, 3 * (first + k1))
            tangent[:, sl, sl] += local_h[:, point]
        return np.broadcast_to(energy, (s, nu)).sum(axis=1), force.ravel(), tangent
