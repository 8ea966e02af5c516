"""Gauss grids in numpy: every point at once; the reference of the compiled kernels."""

from __future__ import annotations

import numpy as np

from ..integrands import COMB, INDEX, derivative_row, point_coefficients, u_factors
from ..terms import DAMPING, MASS
from .base import Backend, Blocks


class NumpyGauss(Backend):
    """The Gauss assembly as array code over all points (see :mod:`ddbsc.assembly.backends`).

    One dense block per knot span: every point of a span has the same active disks.
    """

    name = "numpy"

    def __init__(self, plan):
        super().__init__(plan)
        self.per_span = plan.grid.per_span

    def jets(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``A0, A1`` and their exact derivatives in (u, v) at every point.

        Returns
        -------
        A0, A1 : ndarray, shape (6, S, nu, nv, 2, 3)
            Derivative of order (a, b) at index ``integrands.INDEX[a, b]``.
        """
        a0, a1 = self._jets(self._jet_inputs(p))
        return np.moveaxis(a0, (1, 2), (-2, -1)), np.moveaxis(a1, (1, 2), (-2, -1))

    def _jet_inputs(self, p: np.ndarray) -> np.ndarray:
        """The local jets X at the u-points, shape (4, 3, S, nu, 1)."""
        return np.moveaxis(self.derivatives(p, 3), (2, 3), (0, 1))[..., None]

    def _jets(self, d: np.ndarray):
        """``A0, A1`` jets (6, 2, 3, S, nu, nv) of local jets d (4, 3, S, nu, 1), real or
        complex."""
        v = self.plan.grid.v
        shape = (6, 2, 3) + d.shape[2:4] + v.shape
        a0, a1 = np.zeros(shape, dtype=d.dtype), np.zeros(shape, dtype=d.dtype)
        point_coefficients(u_factors(d), v, a0, a1)
        return a0, a1

    def geometric(self, p: np.ndarray, loads=None) -> np.ndarray:
        """Span blocks of the geometric stiffness G (H = K + G), shape (S, spans, m, m).

        At every point, the Hessian in the local jet X of ``Lambda = sum_t w_t F_t . D_t s
        - load . s`` (``F_t = D_t s`` held fixed) by complex steps through the jets: an
        independent derivation of what the compiled kernel takes from the generated code.

        Parameters
        ----------
        loads : ndarray, shape (S or 1, nu, nv, 2), optional
            A distributed load times the weights (its stiffness is included, as in H).
        """
        plan = self.plan
        d = self._jet_inputs(p)
        a0, a1 = self._jets(d)
        s, nu, nv = d.shape[2], d.shape[3], plan.grid.v.size
        lam = np.zeros((6, 2, s, nu, nv))
        for term in plan.terms:
            a, b = term.derivative
            w = plan.densities[term.density]
            for r in range(2):
                f = sum(
                    derivative_row(a0, a1, a, b, r, i, c) * d[i, c]
                    for i in range(a + 2)
                    for c in range(3)
                )
                lam[INDEX[a, b], r] += w * f
        if loads is not None:
            lam[0] -= np.moveaxis(np.broadcast_to(loads, (s, nu, nv, 2)), -1, 0)
        step = 1e-30
        hessian = np.zeros((s, nu, 12, 12))
        for m in range(2, 12):  # the skeleton point (i = 0, c = x, y) enters s linearly
            dc = d.astype(complex)
            dc[m // 3, m % 3] += 1j * step
            c0, c1 = self._jets(dc)
            for a, b in ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)):
                slot = INDEX[a, b]
                if not lam[slot].any():
                    continue
                for r in range(2):
                    for i in range(a + 2):
                        for c in range(3):
                            row = derivative_row(c0, c1, a, b, r, i, c).imag / step
                            hessian[..., 3 * i + c, m] += np.sum(lam[slot, r] * row, axis=-1)
        # T^T G T per point, T[(i, c), (c', j)] = N_j^(i) delta(c, c'), summed per span
        g = hessian.reshape(s, nu, 4, 3, 4, 3)
        blocks = np.einsum("pij,spicIC,pIJ->spcjCJ", plan.ders, g, plan.ders)
        m = 3 * (self.degree + 1)
        return blocks.reshape(s, nu // self.per_span, self.per_span, m, m).sum(axis=2)

    def rows(self, a0: np.ndarray, a1: np.ndarray, terms) -> np.ndarray:
        """Weighted rows of J's derivatives by basis order, shape (S, nu, R, 3, 4).

        Row block t holds the ``B_i`` (``integrands.derivative_row``) of ``terms[t]`` times
        the root of its weighted density.
        """
        s, nu, nv = a0.shape[1:4]
        x = np.zeros((s, nu, len(terms), nv, 2, 3, 4))
        for t, term in enumerate(terms):
            a, b = term.derivative
            root = self.plan.roots[term.density]
            for i in range(a + 2):
                part = 0
                if i <= a:
                    part = COMB[a, i] * a0[INDEX[a - i, b]]
                if i >= 1:
                    part = part + COMB[a, i - 1] * a1[INDEX[a - i + 1, b]]
                x[:, :, t, ..., i] = part * root
        return x.reshape(s, nu, -1, 3, 4)

    def gram(self, x: np.ndarray) -> np.ndarray:
        """Span blocks ``sum w (D J)^T (D J)`` of rows x (S, nu, R, 3, 4): (S, spans, m, m).

        Columns are ordered (coordinate, disk).
        """
        s, nu, rows = x.shape[:3]
        jac = np.matmul(x.reshape(s, nu, rows * 3, 4), self.plan.ders)  # (S, nu, 3 R, k + 1)
        jac = jac.reshape(s, nu // self.per_span, -1, 3 * (self.degree + 1))
        return np.matmul(jac.transpose(0, 1, 3, 2), jac)

    def _chunk(self, p: np.ndarray):
        a0, a1 = self.jets(p)
        plan = self.plan
        m = self.gram(self.rows(a0, a1, [MASS]))
        if plan.damping_ratio is not None:
            d = m * plan.damping_ratio
        else:
            d = self.gram(self.rows(a0, a1, [DAMPING]))
        k = self.gram(self.rows(a0, a1, plan.terms)) if plan.terms else 0 * m
        return np.stack([m, d, k]), np.stack([a0[0], a1[0]])

    def coefficients(self, p: np.ndarray) -> np.ndarray:
        n = 3 * self.n_disks
        p = np.asarray(p).reshape(-1, n)
        parts = []
        for sl in self.plan.chunks():
            a0, a1 = self.jets(p[sl])
            parts.append(np.stack([a0[0], a1[0]]))
        return np.concatenate(parts, axis=1)

    def matrices(self, p: np.ndarray, tangent: bool = False, loads=None) -> Blocks:
        n = 3 * self.n_disks
        p = np.asarray(p).reshape(-1, n)
        parts = [self._chunk(p[sl]) for sl in self.plan.chunks()]
        cells = np.concatenate([part[0] for part in parts], axis=1)
        coefficients = np.concatenate([part[1] for part in parts], axis=1)
        if tangent:
            cells = np.concatenate([cells, (cells[2] + self.geometric(p, loads))[None]])
        return Blocks(coefficients, cells=cells)
