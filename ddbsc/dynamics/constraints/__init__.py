"""Linear geometric constraints ``A p + b = 0`` and their reduction ``p = G q + q0`` (sec. 5.3).

Coordinates are ordered ``p = [x0, y0, r0, x1, y1, r1, ...]`` (3N entries). A constraint is
either a *coordinate fix* (some entries of ``p`` held at given values) or a set of general
linear equations. :func:`reduce` turns a list of them into the affine parametrisation

.. math:: p = G q + q_0,

whose columns span exactly the feasible directions, so that the constrained equations of
motion are ``G^T M G``, ``G^T D G``, ``G^T K G`` (eq. 20).

Policy on conflicts and repetitions
-----------------------------------
* Coordinate fixes are merged: a coordinate fixed by several constraints with the same value
  is fixed once (``FixEnds(coords="xyr")`` together with ``ConstantRadii()`` is fine). Two
  different values for one coordinate are contradictory (:class:`ConstraintError`).
* A coordinate constraint that adds nothing (every coordinate it fixes is already fixed by
  earlier ones, e.g. ``FixEnds()`` given twice) is redundant: :class:`ConstraintError`.
* A general equation that is a linear combination of the others (after substituting the fixed
  coordinates) is redundant if consistent and contradictory otherwise; both are
  :class:`ConstraintError`, naming the constraint and the constraints it depends on. The
  constraint reported is the later one in the list (coordinate fixes are applied first).
* Constraints that leave no free coordinate are an error too.

Each constraint type declares its scene file table next to its class
(:func:`~ddbsc.scenes.registry.scene_type`: name, fields, builder, example), in the order
the scene reference and the error messages list them.
"""

from __future__ import annotations

from .path import RigidPath
from .reduction import RANK_TOL, VALUE_TOL, Reduction, reduce, reduce_like, stack
from .types import (
    ConstantRadii,
    Constraint,
    FixDisks,
    FixEnds,
    FixMiddle,
    LinearConstraint,
    PinPoint,
)

__all__ = [
    "RANK_TOL",
    "VALUE_TOL",
    "ConstantRadii",
    "Constraint",
    "FixDisks",
    "FixEnds",
    "FixMiddle",
    "LinearConstraint",
    "PinPoint",
    "Reduction",
    "RigidPath",
    "reduce",
    "reduce_like",
    "stack",
]
