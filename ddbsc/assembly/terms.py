"""What is integrated: every matrix term and vector integral of the assembly, declared once.

The energy functional of the paper (eqs. 13-17) is a sum of terms ``1/2 int w |D s|^2`` over
the parameter rectangle, with ``D`` one of the derivatives ``d^a/du^a d^b/dv^b`` and ``w``
a density of the material; the kinetic energy and the dissipation have the same form with
``D = 1``. Since ``D s = (D J) p`` exactly (``docs/math.md``, "Propositions"), each term is
the Gram matrix ``int w (D J)^T (D J)`` of one derivative of the Jacobian:

======== =========== ========= ==========================
matrix   density     (a, b)    integrand
======== =========== ========= ==========================
M        ``mu``      (0, 0)    ``mu J^T J``
D        ``gamma``   (0, 0)    ``gamma J^T J``
K        ``alpha11`` (1, 0)    ``alpha11 J_u^T J_u``
K        ``alpha22`` (0, 1)    ``alpha22 J_v^T J_v``
K        ``beta11``  (2, 0)    ``beta11 J_uu^T J_uu``
K        ``beta12``  (1, 1)    ``beta12 J_uv^T J_uv``
K        ``beta22``  (0, 2)    ``beta22 J_vv^T J_vv``
======== =========== ========= ==========================

Every backend (:mod:`ddbsc.assembly.backends`) loops over :data:`TERMS` and asks only for
"the Gram matrix of derivative (a, b) of J with weights w": adding a term of this form is
adding a line here. The vector integrals have one form, ``int w J^T g``, with
:data:`VECTORS` saying what ``g`` and ``w`` are.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class Term:
    """One term ``int w (D J)^T (D J)`` of a matrix.

    Attributes
    ----------
    matrix : {"M", "D", "K"}
        The matrix it adds into.
    density : str
        Name of the material density ``w`` (:data:`ddbsc.material.DENSITIES`).
    a, b : int
        ``D = d^a/du^a d^b/dv^b``, with ``a + b <= 2``.
    """

    matrix: str
    density: str
    a: int
    b: int

    @property
    def derivative(self) -> tuple[int, int]:
        return self.a, self.b


MASS = Term("M", "mu", 0, 0)
DAMPING = Term("D", "gamma", 0, 0)
#: The stiffness terms of eq. (17), in the paper's order.
STIFFNESS = (
    Term("K", "alpha11", 1, 0),
    Term("K", "alpha22", 0, 1),
    Term("K", "beta11", 2, 0),
    Term("K", "beta12", 1, 1),
    Term("K", "beta22", 0, 2),
)
TERMS = (MASS, DAMPING) + STIFFNESS

#: (u-derivative order, v-derivative order, density) of the stiffness terms: the same
#: declarations as tuples, for callers that unpack them.
STIFFNESS_TERMS = tuple((t.a, t.b, t.density) for t in STIFFNESS)


@dataclass(frozen=True)
class Vector:
    """A generalized vector ``int w J^T g``.

    Attributes
    ----------
    name : str
    density : str or None
        Material density multiplying the quadrature weights (None: the weights alone).
    integrand : str
        What ``g`` is, in words.
    """

    name: str
    density: str | None
    integrand: str


#: ``int J^T f``: a distributed force ``f(u, v, t)`` per unit parameter area.
FORCE = Vector("force", None, "a force field f(u, v, t) on the region")
#: ``int mu J^T g``: a gravity-like field, or the paper's literal ``int mu J^T s(t - dt)``.
MASS_PROJECTION = Vector("mass projection", "mu", "a field g(u, v) times the mass density")
#: ``I p' = int mu J^T (J' p')``: the inertia term of eq. (19), ``J' p'`` the second
#: derivative of s along p' (``integrands.second_variation``).
INERTIA = Vector("inertia", "mu", "J' p', the second variation of s along the velocity")
VECTORS = (FORCE, MASS_PROJECTION, INERTIA)
