"""ddbsc: dynamic disk B-spline curves.

A disk B-spline curve is a B-spline skeleton whose control points carry radii; ddbsc
makes it a Lagrangian system with mass, damping, tension and rigidity, and deforms it
under forces and linear constraints.
"""

import logging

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
from .dynamics.forces import (
    DiskForce,
    Distributed,
    Gravity,
    NormalLoad,
    PointForce,
    gust,
    keyframes,
    product_of,
    ramp,
    sinusoid,
    sum_of,
)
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

__version__ = "0.1.0"

# A library logs, the application decides where to: nothing is printed unless it does
# (the ddbsc command does, by -v / -q / --log-level).
logging.getLogger(__name__).addHandler(logging.NullHandler())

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
    "gust",
    "keyframes",
    "modes",
    "outline",
    "product_of",
    "ramp",
    "reduce",
    "region_mesh",
    "sinusoid",
    "static_solve",
    "sum_of",
]
