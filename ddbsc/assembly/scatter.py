"""From small dense blocks to the global matrices: the sparsity pattern, computed once.

A backend returns one dense block per *cell* (a knot span of a Gauss grid, a node of a
finite-difference grid) over a window of consecutive disks ``[lo, lo + width)``. The
:class:`Scatter` of a plan knows where every block entry goes, in the CSR arrays of the
(block-diagonal, for a batch) sparse matrix and in each strand's dense matrix.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..batched import BlockDiagonal


class Scatter:
    """Where the entries of the cell blocks of one strand go.

    Parameters
    ----------
    n_disks : int
    lo : ndarray of int, shape (cells,)
        First disk of each cell's window.
    width : int
        Disks per window.
    strands : int
        Strands of the batch (the matrix is block-diagonal over them).
    order : {"disk", "coordinate"}
        Order of a block's columns: disk-major ``3 j + c`` (the finite-difference
        backend) or coordinate-major ``c width + j`` (the Gauss backends).
    """

    def __init__(self, n_disks: int, lo: np.ndarray, width: int, strands: int, order: str):
        self.n_disks, self.strands, self.lo, self.width = n_disks, strands, lo, width
        size = 3 * n_disks
        idx = 3 * lo[:, None] + np.arange(3 * width)
        cells, m = lo.size, 3 * width
        rows = np.broadcast_to(idx[:, :, None], (cells, m, m)).ravel()
        cols = np.broadcast_to(idx[:, None, :], (cells, m, m)).ravel()
        flat = rows * size + cols
        keys, inverse = np.unique(flat, return_inverse=True)
        indptr = np.searchsorted(keys // size, np.arange(size + 1))
        indices, self.nnz = keys % size, keys.size
        if order == "coordinate":  # block column c width + j is disk column 3 j + c
            perm = np.arange(m).reshape(width, 3).T.ravel()
            inverse = inverse.reshape(cells, m, m)[:, perm[:, None], perm]
            flat = flat.reshape(cells, m, m)[:, perm[:, None], perm]
        #: CSR position of every block entry (one strand), and its flat dense position.
        self.to_csr, self.to_dense = inverse.ravel(), flat.ravel()
        #: Flat dense positions of the CSR entries, in CSR order.
        self.csr_keys = keys
        shift = np.arange(strands)[:, None]
        self.indices = (indices + size * shift).ravel()
        self.indptr = np.concatenate([indptr[:-1] + self.nnz * shift, [[self.nnz * strands]]], None)

    @property
    def size(self) -> int:
        return 3 * self.n_disks * self.strands

    def csr_data(self, blocks: np.ndarray) -> np.ndarray:
        """CSR data of cell blocks (S_chunk, cells, m, m) of a chunk of strands."""
        count = blocks.shape[0]
        index = (self.to_csr[None, :] + self.nnz * np.arange(count)[:, None]).ravel()
        return np.bincount(index, weights=blocks.ravel(), minlength=count * self.nnz)

    def csr(self, data: np.ndarray) -> sp.csr_array:
        """The sparse (S 3N, S 3N) matrix of CSR data (S nnz,)."""
        return sp.csr_array((data, self.indices, self.indptr), shape=(self.size, self.size))

    def sparse(self, blocks: np.ndarray) -> sp.csr_array:
        """The sparse (S 3N, S 3N) matrix of cell blocks (S, cells, m, m)."""
        return self.csr(self.csr_data(blocks))

    def sparse_from_dense(self, dense: np.ndarray) -> sp.csr_array:
        """The sparse (S 3N, S 3N) matrix of per-strand matrices (S, 3N, 3N)."""
        return self.csr(dense.reshape(dense.shape[0], -1)[:, self.csr_keys].ravel())

    def block_diagonal(self, blocks: np.ndarray) -> BlockDiagonal:
        """The dense per-strand matrices (S, 3N, 3N) of cell blocks (S, cells, m, m)."""
        size = (3 * self.n_disks) ** 2
        count = blocks.shape[0]
        index = (self.to_dense[None, :] + size * np.arange(count)[:, None]).ravel()
        dense = np.bincount(index, weights=blocks.ravel(), minlength=count * size)
        return BlockDiagonal(dense.reshape(count, 3 * self.n_disks, 3 * self.n_disks))
