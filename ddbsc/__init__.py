"""ddbsc: dynamic disk B-spline curves.

A disk B-spline curve is a B-spline skeleton whose control points carry radii; ddbsc
makes it a Lagrangian system with mass, damping, tension and rigidity, and deforms it
under forces and linear constraints.
"""

from .analysis import Equilibrium, Modes, modes, static_solve
from .assembly import Assembly, assemble
from .constraints import (
    ConstantRadii,
    Constraint,
    FixDisks,
    FixEnds,
    FixMiddle,
    LinearConstraint,
    PinPoint,
    Reduction,
    reduce,
)
from .curve import DiskBSpline
from .errors import (
    CheckpointError,
    ConstraintError,
    CurveError,
    DDBSCError,
    MaterialError,
    ParameterError,
    SceneError,
    SimulationError,
)
from .forces import DiskForce, Distributed, Gravity, NormalLoad, PointForce, ramp, sinusoid
from .material import Material
from .region import outline, region_mesh
from .simulation import Simulation, State

__version__ = "0.1.0"

__all__ = [
    "Assembly",
    "CheckpointError",
    "ConstantRadii",
    "Constraint",
    "ConstraintError",
    "CurveError",
    "DDBSCError",
    "DiskBSpline",
    "DiskForce",
    "Distributed",
    "Equilibrium",
    "FixDisks",
    "FixEnds",
    "FixMiddle",
    "Gravity",
    "LinearConstraint",
    "Material",
    "MaterialError",
    "Modes",
    "NormalLoad",
    "ParameterError",
    "PinPoint",
    "PointForce",
    "Reduction",
    "SceneError",
    "Simulation",
    "SimulationError",
    "State",
    "assemble",
    "modes",
    "outline",
    "ramp",
    "reduce",
    "region_mesh",
    "sinusoid",
    "static_solve",
]
