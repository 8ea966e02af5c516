"""How a plan's integrals are computed: one backend per kind of grid and kernel.

A plan chooses its backend once (:func:`make_backend`):

- :class:`~.numba_gauss.NumbaGauss`: a Gauss grid, the compiled kernels (the default);
- :class:`~.numpy_gauss.NumpyGauss`: a Gauss grid, numpy on all points at once (the
  reference the compiled kernels are tested against; also where numba is missing);
- :class:`~.differences.Differences`: a finite-difference grid (the paper's section 6.1).

Every backend answers the same few questions, and takes what it integrates from the
declarations of :mod:`ddbsc.assembly.terms` and the pointwise code of
:mod:`ddbsc.assembly.integrands`:

``matrices(p, tangent=False, loads=None) -> Blocks``
    M, D and K at coordinates p, as dense blocks per cell (or per strand), with the
    point coefficients ``A0, A1`` that the vector integrals reuse; with ``tangent`` also
    the exact tangent ``H`` (``loads``: a load's share of it, per point).
``integrate(coefficients, values, weights) -> (S 3N,)``
    ``sum w J^T g`` over the points.
``inertia(p, pdot, coefficients, acc=None) -> (S 3N,)``
    ``I p' = int mu J^T (J' p')``, with ``acc`` plus ``M acc``: no matrix assembled.
``coefficients(p) -> (2, S, nu, nv, 2, 3)``
    The point coefficients alone (what an Assembly without matrices needs).
"""

from __future__ import annotations

from .base import Backend, Blocks


def make_backend(plan, kernel: str) -> Backend:
    """The backend of a plan: by its grid, and on a Gauss grid by ``kernel``."""
    from ..grids import GaussGrid
    from .differences import Differences

    if not isinstance(plan.grid, GaussGrid):
        return Differences(plan)
    from .numba_gauss import AVAILABLE, NumbaGauss
    from .numpy_gauss import NumpyGauss

    if kernel != "numpy" and AVAILABLE:
        return NumbaGauss(plan)
    return NumpyGauss(plan)


__all__ = ["Backend", "Blocks", "make_backend"]
