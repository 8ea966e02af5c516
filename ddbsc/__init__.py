"""ddbsc: dynamic disk B-spline curves.

A disk B-spline curve is a B-spline skeleton whose control points carry radii; ddbsc
makes it a Lagrangian system with mass, damping, tension and rigidity, and deforms it
under forces and linear constraints.
"""

from .assembly import Assembly, assemble
from .dynamics.analysis import Equilibrium, Modes, modes, static_solve
from .dynamics.constraints import (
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
from .dynamics.forces import DiskForce, Distributed, Gravity, NormalLoad, PointForce, ramp, sinusoid
from .dynamics.simulation import Simulation, State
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
from .geometry.curve import DiskBSpline
from .geometry.region import outline, region_mesh
from .material import Material
from .output.notebook import RunFolder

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
    "RunFolder",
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
