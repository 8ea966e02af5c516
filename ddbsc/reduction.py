"""The protocol of a constraint reduction ``p = G q + q0``, as the time steppers use it.

Two classes satisfy it: :class:`ddbsc.dynamics.constraints.Reduction` (a sparse ``G`` for
any constraints, any batch) and :class:`ddbsc.batched.BatchedReduction` (one dense ``G_s``
per strand of a batch of short strands, on :class:`ddbsc.batched.BlockDiagonal`
matrices). Both subclass :class:`ReductionProtocol` and so share its :meth:`~ReductionProtocol.at`.

Only the standard library and numpy are imported here: it sits below every folder.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from typing import Protocol, TypeVar

import numpy as np

R = TypeVar("R", bound="ReductionProtocol")

#: A driven coordinate set: its indices in ``p`` and ``values(t, order=0)`` of shape
#: (k,), the path's positions (order 0), velocities (1) or accelerations (2) at time t.
Driven = tuple[np.ndarray, Callable[..., np.ndarray]]


class ReductionProtocol(Protocol):
    """``p = G q + q0`` with some coordinates driven along paths.

    Attributes
    ----------
    q0 : ndarray, shape (S 3N,)
        A feasible point, zero at the free coordinates.
    driven : list of (ndarray, callable)
        :data:`Driven` entries: the coordinates that follow a path (``FixDisks(path=)``).
    """

    q0: np.ndarray
    driven: list[Driven]

    def reduce_matrix(self, A):
        """``G^T A G``, shape (free, free), for a matrix ``A`` of shape (S 3N, S 3N)."""
        ...

    def reduce_vector(self, f: np.ndarray) -> np.ndarray:
        """``G^T f``, shape (free,), for ``f`` of shape (S 3N,)."""
        ...

    def reduce_system(self, A, b: np.ndarray):
        """``(G^T A G, G^T (b - A q0))``: ``A p = b`` in the free coordinates."""
        ...

    def expand(self, q: np.ndarray) -> np.ndarray:
        """``G q + q0``, shape (S 3N,), from ``q`` of shape (free,)."""
        ...

    def expand_velocity(self, qdot: np.ndarray) -> np.ndarray:
        """``G qdot``, shape (S 3N,): an increment or a velocity in full coordinates."""
        ...

    def at(self: R, t: float) -> R:
        """This reduction with the driven coordinates' values at time ``t`` in ``q0``
        (itself if nothing is driven)."""
        if not self.driven:
            return self
        out = copy.copy(self)
        out.q0 = self.q0.copy()
        for cols, values in self.driven:
            out.q0[cols] = values(t)
        return out


__all__ = ["Driven", "ReductionProtocol"]
