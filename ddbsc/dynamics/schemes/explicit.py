"""The paper's explicit scheme (eqs. 24/25): second order, conditionally stable."""

from __future__ import annotations

from .base import linear_step


class Explicit:
    """Eq. (24) as ``A p+ = b``: central differences (Stormer-Verlet)."""

    name = "explicit"

    def step(self, sim):
        """One step (:func:`~ddbsc.dynamics.schemes.base.linear_step`)."""
        return linear_step(sim)
