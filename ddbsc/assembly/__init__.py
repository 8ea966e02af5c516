"""Assembly of the mass, damping and stiffness matrices and of the generalized vectors.

The energy functional of the paper is a sum of integrals over the parameter rectangle
``[u_min, u_max] x [-1, 1]`` of products of the Jacobian ``J = ds/dp`` and its derivatives
(:mod:`~ddbsc.assembly.terms` declares them). Assembling them takes three pieces:

1. a **grid** (:mod:`~ddbsc.assembly.grids`): where the integrands are evaluated, with
   weights. The default, :func:`default_grid`, is Gauss-Legendre points in every knot span,
   where J's derivatives are exact (jets); :meth:`Grid.uniform` and
   :meth:`Grid.knot_aligned` are the paper's finite differences (section 6.1);
2. a **plan** (:class:`AssemblyPlan`): everything that does not depend on the control
   disks, built once (basis tables, weighted densities, the backend that computes, the
   sparsity pattern);
3. an **assembly** (:class:`Assembly`): the matrices and vectors at one instant.

>>> import numpy as np
>>> from ddbsc import DiskBSpline, Material
>>> from ddbsc.assembly import Assembly, AssemblyPlan, Grid, default_grid
>>> curve = DiskBSpline([[0, 0, 0.1], [1, 0.5, 0.12], [2, 0, 0.1], [3, 0.5, 0.1]])
>>> grid = default_grid(curve)                     # Gauss points, exact derivatives of J
>>> grid.shape, grid.rule
((20, 4), 'gauss:20,4')
>>> plan = AssemblyPlan(curve, Material(mu=1, alpha=1, beta=0.1), grid)
>>> plan.kernel                                    # the backend chosen for this grid
'numba'
>>> asm = Assembly(plan, curve.p)                  # M, D, K at these coordinates
>>> asm.K.shape
(12, 12)
>>> bool(np.isclose(asm.potential_energy(), 0.5 * curve.p @ asm.K @ curve.p))
True
>>> fd = Assembly(AssemblyPlan(curve, plan.material, Grid.uniform(curve.domain, 41, 11)),
...               curve.p)                         # the paper's finite differences
>>> rel = abs(fd.potential_energy() - asm.potential_energy()) / asm.potential_energy()
>>> bool(rel < 1e-2)
True

:func:`assemble` does the three steps in one call. A simulation keeps one plan and
assembles at every step.

Backends (:mod:`~ddbsc.assembly.backends`): the compiled kernels on Gauss grids (the
default), the numpy reference they are tested against, and the finite differences. All
three take what is integrated from :mod:`~ddbsc.assembly.terms` and the pointwise code of
:mod:`~ddbsc.assembly.integrands`.
"""

from .assembled import Assembly
from .defaults import GridAccuracy, assemble, default_grid, grid_accuracy, held_radius_grid
from .grids import (
    DEFAULT_NV,
    GAUSS_MAX_U,
    GAUSS_PER_RADIAN,
    GAUSS_TOTAL,
    GAUSS_U,
    GAUSS_V,
    GAUSS_V_STEPS,
    GRID_MAX_POINTS,
    GRID_TOLERANCE,
    MAX_GAUSS,
    MIN_INTERVALS,
    NODES_PER_SPAN,
    DifferenceGrid,
    GaussGrid,
    Grid,
    difference_matrix,
    difference_stencil,
    envelope_ratio,
    finite_difference_grid,
    heuristic_grid,
    span_turning,
    trapezoid_weights,
)
from .plan import DENSE_MAX, AssemblyPlan
from .terms import STIFFNESS, STIFFNESS_TERMS, TERMS, Term

__all__ = [
    "DEFAULT_NV",
    "DENSE_MAX",
    "GAUSS_MAX_U",
    "GAUSS_PER_RADIAN",
    "GAUSS_TOTAL",
    "GAUSS_U",
    "GAUSS_V",
    "GAUSS_V_STEPS",
    "GRID_MAX_POINTS",
    "GRID_TOLERANCE",
    "MAX_GAUSS",
    "MIN_INTERVALS",
    "NODES_PER_SPAN",
    "STIFFNESS",
    "STIFFNESS_TERMS",
    "TERMS",
    "Assembly",
    "AssemblyPlan",
    "DifferenceGrid",
    "GaussGrid",
    "Grid",
    "GridAccuracy",
    "Term",
    "assemble",
    "default_grid",
    "difference_matrix",
    "difference_stencil",
    "envelope_ratio",
    "finite_difference_grid",
    "grid_accuracy",
    "held_radius_grid",
    "heuristic_grid",
    "span_turning",
    "trapezoid_weights",
]
