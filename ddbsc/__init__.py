"""ddbsc: dynamic disk B-spline curves.

A disk B-spline curve is a B-spline skeleton whose control points carry radii; ddbsc
makes it a Lagrangian system with mass, damping, tension and rigidity, and deforms it
under forces and linear constraints.
"""

from .curve import DiskBSpline
from .errors import (
    ConstraintError,
    CurveError,
    DDBSCError,
    MaterialError,
    SceneError,
    SimulationError,
)
from .material import Material
from .region import outline, region_mesh

__version__ = "0.1.0"

__all__ = [
    "ConstraintError",
    "CurveError",
    "DDBSCError",
    "DiskBSpline",
    "Material",
    "MaterialError",
    "SceneError",
    "SimulationError",
    "outline",
    "region_mesh",
]
