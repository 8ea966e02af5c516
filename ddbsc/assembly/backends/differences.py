"""Finite-difference grids: the paper's section 6.1.

J is evaluated analytically at the nodes; its derivatives ``J_u, J_v, J_uu, J_uv, J_vv``
are central differences inside and second-order one-sided differences on the boundary,
with the *correct* mixed stencil (``docs/math.md``, erratum 1), and the integrals use
trapezoid weights on the nodes, which keeps the scheme second order.

Since ``J = A0 N_i(u) + A1 N_i'(u)`` per disk, a difference in v acts on the coefficients
``A0, A1`` only, and a difference in u mixes the neighbouring nodes' basis values, which are
fixed for the whole simulation; both are precomputed here. Each node contributes one
dense block over a window of disks wide enough for all its u-stencils.
"""

from __future__ import annotations

import numpy as np

from ...geometry.curve import jacobian_coefficients
from ..grids import difference_matrix, difference_stencil
from ..terms import DAMPING, MASS
from .base import Backend, Blocks


class Differences(Backend):
    """Finite differences of J on a :class:`~ddbsc.assembly.grids.DifferenceGrid`."""

    order = "disk"
    name = "differences"

    def __init__(self, plan):
        super().__init__(plan)
        grid, k, n = plan.grid, self.degree, self.n_disks
        nu, nv = grid.shape
        # One window of disks per node, wide enough for every u-stencil at that node.
        stencil_nodes, coefs = _run_stencils(grid)
        firsts = plan.first[stencil_nodes]
        width = int((firsts.max(1) - firsts.min(1)).max()) + k + 1
        self.lo = np.minimum(firsts.min(1), n - width)
        self.width = width
        self.stencil_nodes = stencil_nodes
        # Basis values of the window's disks at the stencil nodes, times the coefficients.
        pos = firsts - self.lo[:, None]  # (nu, 4) offset of each stencil node's first disk
        b = np.zeros((nu, 4, 2, width))
        rows = np.arange(nu)[:, None, None]
        cols = pos[:, :, None] + np.arange(k + 1)
        for d in (0, 1):
            b[rows, np.arange(4)[None, :, None], d, cols] = plan.ders[stencil_nodes][:, :, d, :]
        # (nu, W, 8): column 2 t + d multiplies the d-th coefficient at stencil node t.
        self.ubasis = [
            (coef[:, :, None, None] * b).transpose(0, 3, 1, 2).reshape(nu, width, 8)
            for coef in coefs
        ]
        self.vdiff = [difference_matrix(nv, grid.dv, order) for order in (0, 1, 2)]

    def coefficients(self, p: np.ndarray) -> np.ndarray:
        """``A0, A1`` at every node, shape (2, S, nu, nv, 2, 3)."""
        d = self.derivatives(p, 1)
        dc, r, dr = d[..., 1, :2], d[..., 0, 2], d[..., 1, 2]
        v = self.plan.grid.v
        return np.stack(jacobian_coefficients(dc[:, :, None, :], r[..., None], dr[..., None], v))

    def v_derivative(self, a: np.ndarray, order: int) -> np.ndarray:
        """Difference of node coefficients along v; shape (S, nu, nv, 2, 3) kept."""
        if order == 0:
            return a
        s, nu, nv = a.shape[:3]
        return np.matmul(self.vdiff[order], a.reshape(s, nu, nv, 6)).reshape(a.shape)

    def windowed(self, a0, a1, u_order: int) -> np.ndarray:
        """A u-difference of J on each node's window of disks, shape (S, nu, nv, 2, 3 W).

        ``a0, a1`` are the node coefficients, already differenced along v if wanted.
        """
        s, nu, nv = a0.shape[:3]
        stencil = np.stack([a0, a1], axis=2)[:, self.stencil_nodes]  # (S, nu, 4, 2, nv, 2, 3)
        out = np.matmul(self.ubasis[u_order], stencil.reshape(s, nu, 8, nv * 6))
        out = out.reshape(s, nu, self.width, nv, 2, 3).transpose(0, 1, 3, 4, 2, 5)
        return out.reshape(s, nu, nv, 2, 3 * self.width)

    def gram(self, blocks: np.ndarray, density: str) -> np.ndarray:
        """``sum_v w J^T J`` per node: (S, nu, nv, 2, m) -> (S, nu, m, m)."""
        x = blocks * self.plan.roots[density]
        x = x.reshape(x.shape[:2] + (-1, x.shape[-1]))
        return np.matmul(x.transpose(0, 1, 3, 2), x)

    def node_blocks(self, a0, a1):
        """Node blocks of M, D and K for one chunk of strands, each (S, nu, 3W, 3W)."""
        plan = self.plan
        j0 = self.windowed(a0, a1, 0)
        m = self.gram(j0, MASS.density)
        if plan.damping_ratio is not None:
            d = m * plan.damping_ratio
        else:
            d = self.gram(j0, DAMPING.density)
        k = np.zeros_like(m)
        dv = {}
        for term in plan.terms:
            if term.b not in dv:
                dv[term.b] = (self.v_derivative(a0, term.b), self.v_derivative(a1, term.b))
            k += self.gram(self.windowed(*dv[term.b], term.a), term.density)
        return m, d, k

    def matrices(self, p: np.ndarray, tangent: bool = False, loads=None) -> Blocks:
        plan, scatter = self.plan, self.plan.scatter
        coefficients = self.coefficients(p)
        nnz = scatter.nnz
        data = np.empty((4 if tangent else 3, plan.strands * nnz))
        for sl in plan.chunks():
            blocks = self.node_blocks(coefficients[0, sl], coefficients[1, sl])
            for out, b in zip(data[:3], blocks, strict=True):
                out[sl.start * nnz : sl.stop * nnz] = scatter.csr_data(b)
        if tangent:
            data[3] = data[2] + scatter.csr_data(self.geometric(p, loads))
        return Blocks(coefficients, csr=data)

    def operator(self, order: int, axis: str) -> np.ndarray:
        """The difference matrix of ``order`` along u (nu, nu; per run) or v (nv, nv)."""
        if axis == "v":
            return self.vdiff[order]
        nu = self.plan.grid.shape[0]
        out = np.zeros((nu, nu))
        nodes, coefs = _run_stencils(self.plan.grid)
        np.add.at(out, (np.repeat(np.arange(nu), 4), nodes.ravel()), coefs[order].ravel())
        return out

    def geometric(self, p: np.ndarray, loads=None) -> np.ndarray:
        """Node blocks (S, nu, 3W, 3W) of the geometric stiffness G (H = K + G).

        ``U_h = 1/2 sum_t sum_nodes w_t |D_t s|^2`` with ``D_t`` linear difference operators,
        so ``G = sum_nodes lambda . d^2 s / dp^2`` at the nodes, with the adjoint weights
        ``lambda = sum_t D_t^T (w_t D_t s)`` (minus a load's weighted values). The second
        derivatives of s come from complex steps of the closed form of ``A0, A1``.
        """
        plan, grid = self.plan, self.plan.grid
        s_nodes = plan.region_points(p)  # (S, nu, nv, 2)
        lam = np.zeros_like(s_nodes)
        for term in plan.terms:
            du, dv = self.operator(term.a, "u"), self.operator(term.b, "v")
            ds = np.einsum("ik,skjc,lj->silc", du, s_nodes, dv, optimize=True)
            w = plan.densities[term.density][None, :, :, None]
            lam += np.einsum("ik,silc,lj->skjc", du, w * ds, dv, optimize=True)
        if loads is not None:
            lam -= np.broadcast_to(loads, lam.shape)
        # d A_k[:, c] / d q for q = (c'x, c'y, r, r') at the nodes, by complex steps
        d = self.derivatives(p, 1)  # (S, nu, 2, 3)
        q = np.stack([d[..., 1, 0], d[..., 1, 1], d[..., 0, 2], d[..., 1, 2]], -1)[:, :, None]
        v = grid.v[None, None, :]
        step = 1e-30
        hx = np.zeros(lam.shape[:3] + (6, 4))  # rows (order i, coordinate c), columns q
        for k in range(4):
            qc = q.astype(complex)
            qc[..., k] += 1j * step
            a0, a1 = jacobian_coefficients(qc[..., :2], qc[..., 2], qc[..., 3], v)
            for i, a in enumerate((a0, a1)):
                hx[..., 3 * i : 3 * i + 3, k] = np.einsum("sunr,sunrc->sunc", lam, a.imag) / step
        hx = hx.sum(axis=2)  # (S, nu, 6, 4)
        # q in the (order, coordinate) table: c'x = (1, x), c'y = (1, y), r = (0, r), r' = (1, r)
        full = np.zeros(hx.shape[:2] + (6, 6))
        full[..., [3, 4, 2, 5]] = hx
        # T^T H T with T[(i, c), (c', j)] = N_j^(i), into each node's window (disk-major)
        b = plan.ders[:, :2]  # (nu, 2, k + 1)
        g = full.reshape(full.shape[:2] + (2, 3, 2, 3))
        local = np.einsum("pij,spicIC,pIJ->spjcJC", b, g, b)
        k1 = self.degree + 1
        local = local.reshape(local.shape[:2] + (3 * k1, 3 * k1))
        out = np.zeros(local.shape[:2] + (3 * self.width, 3 * self.width))
        offset = 3 * (plan.first - self.lo)
        for node in range(out.shape[1]):
            o = offset[node]
            out[:, node, o : o + 3 * k1, o : o + 3 * k1] = local[:, node]
        return out


def _run_stencils(grid):
    """Stencil nodes (nu, 4) and coefficients of orders 0, 1, 2 (each (nu, 4)) along u."""
    nodes, coefs = [], [[], [], []]
    for start, stop in grid.runs:
        n, h = stop - start, grid.u[start + 1] - grid.u[start]
        for order in (0, 1, 2):
            offsets, coef = difference_stencil(n, h, order)
            coefs[order].append(coef)
        nodes.append(start + np.clip(np.arange(n)[:, None] + offsets, 0, n - 1))
    return np.concatenate(nodes), [np.concatenate(c) for c in coefs]
