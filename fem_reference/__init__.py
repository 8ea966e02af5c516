"""Independent scikit-fem quadrature of the D-DBSC energy functional.

This package re-derives the mass, damping and stiffness matrices of the paper,

    M = int mu J^T J,  D = int gamma J^T J,
    K = int a11 Ju^T Ju + a22 Jv^T Jv + b11 Juu^T Juu + b12 Juv^T Juv + b22 Jvv^T Jvv,

over ``[u_min, u_max] x [-1, 1]``, without any of the engine's discretisation: the region and
the exact derivatives of its Jacobian are derived symbolically (:mod:`fem_reference.symbolic`),
the B-spline basis comes from scipy, and the integrals use scikit-fem's Gauss quadrature on a
knot-aligned quad mesh (:mod:`fem_reference.assembly`). It is the yardstick for both of the
engine's integrations: at its defaults (a fine rule, converged to about 1e-15) it measures the
error of the engine's default Gauss grid and of the paper's finite-difference grids, and at the
engine's own Gauss rule (``order = 2 q - 1, refine = 0, v_elements = 1``) it must agree with the
engine to round-off, which checks the engine's code rather than its rule.

Beyond the matrices of the paper (:mod:`fem_reference.geometric`): the elastic force
``K(p) p``, its exact Jacobian ``H = K + G`` (the tangent stiffness, with the geometric part
``G`` from the symbolic second derivatives of eq. 4 in ``p``) and the load stiffness of
distributed forces and gravity. All of them take complex disks, so that complex steps check
them to round-off.

And the reference of a functional the paper does not have (:mod:`fem_reference.rest`): the
rest-shape energy, which measures stretch ``|c'| - |c0'|``, curvature ``kappa - kappa0``, radius
and radius slope against a rest curve, with its exact gradient and Hessian, and the densities
that make it a rod of given ``rho_A, EA, EI`` (:func:`rod_densities`).

Examples
--------
>>> from ddbsc import DiskBSpline, Material
>>> import fem_reference
>>> curve = DiskBSpline([[0, 0, 0.1], [1, 0.5, 0.15], [2, 0, 0.15], [3, 0.5, 0.1]])
>>> asm = fem_reference.assemble(curve, Material(mu=1, alpha=1, beta=0.1))
>>> asm.K.shape
(12, 12)
"""

from .assembly import (
    DEFAULT_ORDER,
    DEFAULT_REFINE,
    DEFAULT_V_ELEMENTS,
    MAX_V_LAYERS,
    STIFFNESS_TERMS,
    FEMAssembly,
    Quadrature,
    assemble,
    basis_derivatives,
    convergence,
    density_values,
    distributed_force,
    energy,
    envelope_ratio,
    jacobian,
    order_study,
    quadrature,
    region_derivatives,
    v_breakpoints,
)
from .geometric import (
    LOAD_KINDS,
    elastic_force,
    geometric_stiffness,
    load_force,
    load_stiffness,
    tangent,
    tangent_convergence,
)
from .rest import (
    REST_TERMS,
    rest_energy,
    rest_force,
    rest_tangent,
    rod_densities,
    skeleton_invariants,
)

__all__ = [
    "DEFAULT_ORDER",
    "DEFAULT_REFINE",
    "DEFAULT_V_ELEMENTS",
    "LOAD_KINDS",
    "MAX_V_LAYERS",
    "REST_TERMS",
    "STIFFNESS_TERMS",
    "FEMAssembly",
    "Quadrature",
    "assemble",
    "basis_derivatives",
    "convergence",
    "density_values",
    "distributed_force",
    "elastic_force",
    "energy",
    "envelope_ratio",
    "geometric_stiffness",
    "jacobian",
    "load_force",
    "load_stiffness",
    "order_study",
    "quadrature",
    "region_derivatives",
    "rest_energy",
    "rest_force",
    "rest_tangent",
    "rod_densities",
    "skeleton_invariants",
    "tangent",
    "tangent_convergence",
    "v_breakpoints",
]
