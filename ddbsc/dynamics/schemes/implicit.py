"""The paper's implicit scheme (eqs. 22/23): first order, strongly dissipative."""

from __future__ import annotations

from .base import linear_step


class Implicit:
    """Eq. (22) as ``A p+ = b``: matrices at ``t + dt`` taken as ``M(t)`` or extrapolated
    (``mass="extrapolate"``)."""

    name = "implicit"

    def step(self, sim):
        """One step (:func:`~ddbsc.dynamics.schemes.base.linear_step`)."""
        return linear_step(sim)
