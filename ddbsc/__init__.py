"""ddbsc: dynamic disk B-spline curves.

A disk B-spline curve is a B-spline skeleton whose control points carry radii; ddbsc
makes it a Lagrangian system with mass, damping, tension and rigidity, and deforms it
under forces and linear constraints.
"""

from __future__ import annotations

import importlib
import logging

# Not typing.TYPE_CHECKING: `python -m ddbsc` imports this module before the command can
# catch a Ctrl-C, so it imports nothing it does not need (type checkers read this name).
TYPE_CHECKING = False
if TYPE_CHECKING:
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
        RigidPath,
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
    from .output.notebook import RunFolder

#: Where each public name lives. They are imported when first asked for, so that
#: ``import ddbsc.cli`` costs no numpy, scipy or numba: the command sets its signal
#: handlers before the engine loads (Ctrl-C during start-up is one line, exit 130).
_WHERE = {
    "Assembly": "assembly",
    "assemble": "assembly",
    "Equilibrium": "dynamics.analysis",
    "Modes": "dynamics.analysis",
    "modes": "dynamics.analysis",
    "static_solve": "dynamics.analysis",
    "ConstantRadii": "dynamics.constraints",
    "Constraint": "dynamics.constraints",
    "FixDisks": "dynamics.constraints",
    "FixEnds": "dynamics.constraints",
    "FixMiddle": "dynamics.constraints",
    "LinearConstraint": "dynamics.constraints",
    "PinPoint": "dynamics.constraints",
    "Reduction": "dynamics.constraints",
    "RigidPath": "dynamics.constraints",
    "reduce": "dynamics.constraints",
    "DiskForce": "dynamics.forces",
    "Distributed": "dynamics.forces",
    "Gravity": "dynamics.forces",
    "NormalLoad": "dynamics.forces",
    "PointForce": "dynamics.forces",
    "ramp": "dynamics.forces",
    "sinusoid": "dynamics.forces",
    "gust": "dynamics.forces",
    "keyframes": "dynamics.forces",
    "product_of": "dynamics.forces",
    "sum_of": "dynamics.forces",
    "Simulation": "dynamics.simulation",
    "State": "dynamics.simulation",
    "CheckpointError": "errors",
    "ConstraintError": "errors",
    "CurveError": "errors",
    "DDBSCError": "errors",
    "MaterialError": "errors",
    "ParameterError": "errors",
    "SceneError": "errors",
    "SimulationError": "errors",
    "DiskBSpline": "geometry.curve",
    "outline": "geometry.region",
    "region_mesh": "geometry.region",
    "Material": "material",
    "RunFolder": "output.notebook",
}


def __getattr__(name: str):
    if name in _WHERE:
        value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
        globals()[name] = value
        return value
    try:  # a submodule, as ``ddbsc.material`` after ``import ddbsc``
        return importlib.import_module(f".{name}", __name__)
    except ModuleNotFoundError as err:
        if err.name != f"{__name__}.{name}":
            raise
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))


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
    "RigidPath",
    "RunFolder",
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
