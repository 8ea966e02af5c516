"""What every backend is: :class:`Backend` (the questions a plan asks) and :class:`Blocks`
(the dense blocks of M, D and K one instant gives)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Blocks:
    """M, D and K of one instant as dense blocks, and the point coefficients.

    Exactly one of ``cells``, ``full`` and ``csr`` is set.

    Attributes
    ----------
    cells : ndarray, shape (3, S, cells, m, m), or None
        One block per cell (knot span or node) over the cell's window of disks, in the
        column order of the plan's :class:`~ddbsc.assembly.scatter.Scatter`.
    full : ndarray, shape (3, S, 3N, 3N), or None
        Each strand's whole matrices.
    csr : ndarray, shape (3, S nnz), or None
        The data arrays of the sparse matrices (in the pattern of the plan's scatter).
    coefficients : ndarray, shape (2, S, nu, nv, 2, 3)
        ``A0, A1`` at the points (``J_i = A0 N_i + A1 N_i'``).
    damping_ratio : float, optional
        Set where ``full[1]`` was left unwritten: D is this times M (proportional damping).
    """

    coefficients: np.ndarray
    cells: np.ndarray | None = None
    full: np.ndarray | None = None
    csr: np.ndarray | None = None
    damping_ratio: float | None = None


class Backend:
    """What every backend shares: the plan's tables and the numpy vector integral.

    Parameters
    ----------
    plan : AssemblyPlan
        Supplies the grid, the basis tables (``first``, ``ders``), the weighted densities
        and the active stiffness terms.
    """

    #: Column order of the cell blocks (see :class:`~ddbsc.assembly.scatter.Scatter`).
    order = "coordinate"
    name = ""

    def __init__(self, plan):
        self.plan = plan
        self.degree, self.n_disks = plan.degree, plan.n_disks

    # -- shared numpy helpers -----------------------------------------------------------
    def local_disks(self, p: np.ndarray, first: np.ndarray | None = None) -> np.ndarray:
        """Active disks at each u-point, shape (S, nu, degree + 1, 3)."""
        first = self.plan.first if first is None else first
        disks = np.asarray(p).reshape(-1, self.n_disks, 3)
        return disks[:, first[:, None] + np.arange(self.degree + 1)]

    def derivatives(self, p: np.ndarray, order: int) -> np.ndarray:
        """``[x, y, r]`` and u-derivatives to ``order`` at the u-points, (S, nu, order + 1, 3)."""
        return np.matmul(self.plan.ders[:, : order + 1], self.local_disks(p))

    def _to_disks(self, g0: np.ndarray, g1: np.ndarray) -> np.ndarray:
        """``sum_points N_j g0 + N_j' g1`` per disk coordinate: (S, nu, 3) twice -> (S 3N,)."""
        b = self.plan.ders[:, :2]  # (nu, 2, k + 1)
        per = (
            b[None, :, 0, :, None] * g0[:, :, None, :] + b[None, :, 1, :, None] * g1[:, :, None, :]
        )
        disks = self.plan.first[:, None] + np.arange(self.degree + 1)  # (nu, k + 1)
        count = g0.shape[0]
        cols = 3 * (self.n_disks * np.arange(count)[:, None, None] + disks)
        cols = cols[..., None] + np.arange(3)
        return np.bincount(cols.ravel(), weights=per.ravel(), minlength=3 * self.n_disks * count)

    def integrate(self, coefficients, values: np.ndarray, weights: np.ndarray) -> np.ndarray:
        """``sum w J^T g`` over the points: a generalized vector of shape (S 3N,).

        Since ``J_j = A0 N_j + A1 N_j'`` for disk j, ``J^T g`` needs only ``A0^T g`` and
        ``A1^T g`` at each point, spread over the active disks by the basis values.

        Parameters
        ----------
        coefficients : ndarray, shape (2, S, nu, nv, 2, 3)
        values : ndarray, shape (S, nu, nv, 2), (nu, nv, 2) or (2,)
        weights : ndarray, shape (nu, nv)
        """
        a0, a1 = coefficients
        s, nu, nv = a0.shape[:3]
        fw = (np.broadcast_to(values, a0.shape[:-1]) * weights[:, :, None]).reshape(s, nu, 1, -1)
        g0 = np.matmul(fw, a0.reshape(s, nu, 2 * nv, 3)).reshape(s, nu, 3)
        g1 = np.matmul(fw, a1.reshape(s, nu, 2 * nv, 3)).reshape(s, nu, 3)
        return self._to_disks(g0, g1)

    def second_variation(self, p: np.ndarray, pdot: np.ndarray) -> np.ndarray:
        """``J' p'`` at every point, shape (S, nu, nv, 2) (see ``integrands``)."""
        from ..integrands import second_variation, variation_factors

        d = np.moveaxis(self.derivatives(p, 1), (2, 3), (0, 1))[..., None]  # (2, 3, S, nu, 1)
        e = np.moveaxis(self.derivatives(pdot, 1), (2, 3), (0, 1))[..., None]
        sx, sy = second_variation(variation_factors(d, e), self.plan.grid.v)
        return np.stack(np.broadcast_arrays(sx, sy), axis=-1)

    def point_values(self, x: np.ndarray, coefficients) -> np.ndarray:
        """``J x`` at every point, shape (S, nu, nv, 2), for a generalized vector x."""
        e = self.derivatives(x, 1)  # (S, nu, 2, 3): x's jets, as J_j = A0 N_j + A1 N_j'
        a0, a1 = coefficients
        return np.einsum("snvrc,snc->snvr", a0, e[:, :, 0]) + np.einsum(
            "snvrc,snc->snvr", a1, e[:, :, 1]
        )

    def inertia(self, p: np.ndarray, pdot: np.ndarray, coefficients, acc=None) -> np.ndarray:
        """``I p' = int mu J^T (J' p')``, shape (S 3N,); with ``acc`` (S 3N,) the mass term
        too, ``int mu J^T (J acc + J' p') = M acc + I p'`` (M not assembled)."""
        plan = self.plan
        n = 3 * self.n_disks
        p, pdot = np.asarray(p).reshape(-1, n), np.asarray(pdot).reshape(-1, n)
        parts = []
        for sl in plan.chunks():
            jdp = self.second_variation(p[sl], pdot[sl])
            if acc is not None:
                x = np.asarray(acc).reshape(-1, n)[sl]
                jdp = jdp + self.point_values(x, coefficients[:, sl])
            parts.append(self.integrate(coefficients[:, sl], jdp, plan.densities["mu"]))
        return np.concatenate(parts)

    def coefficients(self, p: np.ndarray) -> np.ndarray:
        """The point coefficients ``A0, A1`` at p, shape (2, S, nu, nv, 2, 3): the same as
        :meth:`matrices` returns (here computed by it; backends override it cheaper)."""
        return self.matrices(p).coefficients

    def dense(self, cells: np.ndarray) -> tuple:
        """Per-strand dense matrices (:class:`~ddbsc.batched.BlockDiagonal`) of cell blocks
        (K, S, cells, m, m)."""
        return tuple(self.plan.scatter.block_diagonal(b) for b in cells)


__all__ = ["Backend", "Blocks"]
