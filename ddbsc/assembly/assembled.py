"""The matrices and generalized vectors of one curve (or batch) at one instant."""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..batched import BlockDiagonal, ScaledBlockDiagonal, inner
from ..errors import ParameterError
from ..geometry.bspline import basis_derivatives
from ..geometry.curve import jacobian_coefficients, local_jacobian
from .plan import AssemblyPlan


class Assembly:
    """Matrices and generalized vectors of one curve (or one batch) at one instant.

    Parameters
    ----------
    plan : AssemblyPlan
    p : ndarray, shape (S 3N,)
        Coordinates to assemble at.
    tangent : bool, default False
        Also the tangent stiffness :attr:`H`.
    loads : ndarray, shape (nu, nv, 2) or (S, nu, nv, 2), optional
        A distributed load on the grid times the weights (``f w``, or ``g mu w`` for
        gravity); with ``tangent``, :attr:`H` is then the tangent of the residual
        ``K(p) p - int J^T f``, the load's own stiffness included.
    matrices : bool, default True
        False: the point coefficients (and a rest shape's terms) only, for what is computed
        from them (the built-in forces, :meth:`inertial_force`, and with a rest shape
        :attr:`elastic_force` and :meth:`potential_energy`); the matrices are then
        assembled when first asked for (a force that reads ``M``, say).

    Attributes
    ----------
    M, D, K : scipy.sparse.csr_array, shape (3N, 3N)
        Mass, damping and stiffness matrices (symmetric, positive semi-definite);
        block-diagonal of shape (S 3N, S 3N) for a batch of S strands. Built when first
        asked for if the plan keeps dense blocks.
    blocks : (M, D, K) as :class:`ddbsc.batched.BlockDiagonal`, or None
        The same matrices as dense per-strand blocks, when the plan keeps them
        (``plan.dense``).
    coefficients : ndarray, shape (2, S, nu, nv, 2, 3)
        ``A0, A1`` at the grid's points (``J_i = A0 N_i + A1 N_i'``).
    grid : Grid
    p : ndarray, shape (3N,) or (S 3N,)
    """

    def __init__(
        self,
        plan: AssemblyPlan,
        p: np.ndarray,
        tangent: bool = False,
        loads=None,
        matrices: bool = True,
    ):
        self.plan = plan
        self.grid = plan.grid
        self.p = np.array(p, dtype=float)
        if self.p.shape != (plan.size,):
            raise ParameterError(f"p must have shape ({plan.size},), got {self.p.shape}")
        self.tangent = bool(tangent)
        if loads is not None:
            loads = np.asarray(loads, dtype=float)
            loads = loads[None] if loads.ndim == 3 else loads
        self._rest = None
        if plan.rest is not None:
            compiled = plan.kernel != "numpy"  # the numpy backend: the numpy reference
            self._rest = plan.rest.evaluate(self.p, compiled=compiled)
        self._blocks: tuple[BlockDiagonal, ...] | None = None
        self._cells = self._sparse = None
        self._loads, self._built = loads, False
        if matrices:
            self._build()
        else:
            self.coefficients = plan.backend.coefficients(self.p)

    def _build(self) -> None:
        """Assemble the matrices (at construction, or first asked for without ``matrices``)."""
        plan = self.plan
        found = plan.backend.matrices(self.p, tangent=self.tangent, loads=self._loads)
        self._built = True
        self.coefficients = found.coefficients
        self._cells = found.cells
        if found.full is not None:
            self._blocks = tuple(BlockDiagonal(x) for x in found.full)
            if found.damping_ratio is not None:
                M = self._blocks[0]
                self._blocks = (M, ScaledBlockDiagonal(M, found.damping_ratio), *self._blocks[2:])
        elif found.csr is not None:
            self._sparse = [plan.scatter.csr(x) for x in found.csr]
        elif plan.dense:
            self._blocks = plan.backend.dense(found.cells)
        if self._rest is not None:  # the rest-shape tangent is H (with the loads' part)
            rest = self._rest[2]
            if self._blocks is not None:
                h = BlockDiagonal(rest)
                self._blocks = (*self._blocks[:3], self._blocks[3] + h if self.tangent else h)
            if self._sparse is not None:
                h = plan.scatter.sparse_from_dense(rest)
                self._sparse = [*self._sparse[:3], self._sparse[3] + h if self.tangent else h]

    @property
    def blocks(self) -> tuple[BlockDiagonal, ...] | None:
        if not self._built:
            self._build()
        return self._blocks

    def _matrices(self) -> list[sp.csr_array]:
        if not self._built:
            self._build()
        if self._sparse is None:  # built when first asked for
            scatter = self.plan.scatter
            if self.blocks is not None:
                self._sparse = [scatter.sparse_from_dense(b.blocks) for b in self.blocks]
            else:
                self._sparse = [scatter.sparse(b) for b in self._cells]
                if self._rest is not None:
                    h = scatter.sparse_from_dense(self._rest[2])
                    self._sparse = [*self._sparse[:3], self._sparse[3] + h if self.tangent else h]
        return self._sparse

    @property
    def M(self) -> sp.csr_array:
        return self._matrices()[0]

    @property
    def D(self) -> sp.csr_array:
        return self._matrices()[1]

    @property
    def K(self) -> sp.csr_array:
        return self._matrices()[2]

    @property
    def H(self) -> sp.csr_array:
        """The tangent stiffness ``d(K(p) p)/dp`` (with the stiffness of the loads given).

        Only when assembled with ``tangent=True``, or with a rest shape (then the tangent
        of the rest-shape force). ``H p = K p`` (U is homogeneous of degree 2 in p),
        ``H = K`` only where s is linear in p; see ``docs/math.md``, "Linearisation".
        """
        if not self.tangent and self._rest is None:
            raise ParameterError("H is assembled only with Assembly(..., tangent=True)")
        return self._matrices()[3]

    @property
    def rest_tangent(self) -> np.ndarray:
        """The rest-shape energy's Hessian per strand, shape (S, 3N, 3N) (with a rest
        shape only; :attr:`H` holds it with the loads' stiffness)."""
        if self._rest is None:
            raise ParameterError("rest_tangent: this plan has no rest shape")
        return self._rest[2]

    @property
    def elastic_force(self) -> np.ndarray:
        """``dU/dp``: ``K p`` (the paper's energy), or the rest-shape force; shape of p."""
        if self._rest is not None:
            return self._rest[1]
        return self._matrix(2) @ self.p

    def stiffness(self):
        """What the paper's schemes use as K: K itself, or with a rest shape its tangent
        (a BlockDiagonal where the plan keeps dense blocks, else sparse)."""
        return self._matrix(2) if self._rest is None else self._matrix(3)

    def _matrix(self, index: int):
        """The sparse matrix, or its dense blocks when kept (cheaper to apply)."""
        return self._matrices()[index] if self.blocks is None else self.blocks[index]

    def inertia(self, pdot: np.ndarray) -> np.ndarray:
        """The inertia term ``I p'`` of eq. (19), ``I = int mu J^T J'``; same shape as p."""
        return self.plan.backend.inertia(self.p, np.asarray(pdot), self.coefficients)

    def inertial_force(self, acc: np.ndarray, pdot: np.ndarray) -> np.ndarray:
        """``M acc + D p' + I(p, p') p'`` from the point coefficients, no matrix assembled
        (:meth:`AssemblyPlan.inertial_force`); same shape as p."""
        return self.plan.inertial_force(self.p, acc, pdot, self.coefficients)

    def mass_projection(self, s: np.ndarray) -> np.ndarray:
        """``int mu J^T s`` for values ``s`` on the grid, shape ((S,) nu, nv, 2), or (2,).

        This is the literal last term of eqs. (22)-(25) when ``s`` is ``s(t - dt)``, and the
        generalized force of a gravity-like field ``s = g``.
        """
        return self.plan.integrate_jt(self.coefficients, s, self.plan.densities["mu"])

    def distributed_force(self, f, t: float = 0.0) -> np.ndarray:
        """Generalized force ``int J^T f`` of a distributed force field; same shape as p.

        Parameters
        ----------
        f : array_like, shape (2,), or callable ``f(u, v, t) -> (..., 2)``
            Force per unit parameter area (the same field on every strand).
        t : float
            Time passed to a callable ``f``.
        """
        nu, nv = self.grid.shape
        if callable(f):
            uu, vv = np.meshgrid(self.grid.u, self.grid.v, indexing="ij")
            values = np.broadcast_to(np.asarray(f(uu, vv, t), dtype=float), (nu, nv, 2))
        else:  # a uniform field, kept as shape (2,)
            values = np.broadcast_to(np.asarray(f, dtype=float), (2,))
        return self.field_force(values)

    def field_force(self, values: np.ndarray) -> np.ndarray:
        """``int J^T f`` for force values on the grid, shape ((S,) nu, nv, 2) or (2,); same
        shape as p."""
        return self.plan.integrate_jt(self.coefficients, values, self.grid.weights)

    def point_force(self, u: float, v: float, force) -> np.ndarray:
        """``J(u, v)^T F`` on every strand for a force ``F`` (2,) at region point (u, v)."""
        plan = self.plan
        span, ders = basis_derivatives(plan.knots, plan.degree, np.array([u]), 1)
        first = int(span[0]) - plan.degree
        disks = self.p.reshape(plan.strands, plan.n_disks, 3)[:, first : first + plan.degree + 1]
        d = np.einsum("dj,sjk->sdk", ders[0], disks)
        a0, a1 = jacobian_coefficients(d[:, 1, :2], d[:, 0, 2], d[:, 1, 2], np.asarray(v, float))
        jac = local_jacobian(ders[0, 0], ders[0, 1], a0, a1)  # (S, 2, 3 (degree + 1))
        out = np.zeros((plan.strands, 3 * plan.n_disks))
        out[:, 3 * first : 3 * (first + plan.degree + 1)] = np.einsum("sim,i->sm", jac, force)
        return out.ravel()

    def tangents(self) -> np.ndarray:
        """Unit skeleton tangents at the u-points, shape (S, nu, 2)."""
        _, dc, _, _ = self.plan.fields(self.p)
        return dc / np.hypot(dc[..., 0], dc[..., 1])[..., None]

    def kinetic_energy(self, pdot: np.ndarray) -> float:
        """``1/2 p'^T M p'``."""
        return 0.5 * inner(pdot, self._matrix(0) @ pdot)

    def potential_energy(self) -> float:
        """``U = 1/2 p^T K p`` (exact for the discrete functional, see ``docs/math.md``), or
        the rest-shape energy."""
        if self._rest is not None:
            return float(self._rest[0].sum())
        return 0.5 * inner(self.p, self._matrix(2) @ self.p)
