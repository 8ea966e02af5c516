"""Turn validated constraint and force tables into the engine's objects.

The engine modules are imported here, lazily, so that scene files can be validated without
building a simulation.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .schema import SchemaError, join


def check_references(body) -> None:
    """Check disk indices, parameters and matrix sizes of a body's constraints and forces.

    Raises
    ------
    SchemaError
        With the key path relative to the body.
    """
    n = body.curve.n_disks
    lo, hi = body.curve.domain
    for group in ("constraints", "forces"):
        for i, spec in enumerate(getattr(body, group)):
            where = join(group, i)
            for d in spec.get("disks", []) + ([spec["disk"]] if "disk" in spec else []):
                if not -n <= d < n:
                    raise SchemaError(where, f"disk index {d} out of range for {n} disks")
            if "u" in spec and not isinstance(spec["u"], list) and not lo <= spec["u"] <= hi:
                raise SchemaError(join(where, "u"), f"must lie in the curve's domain [{lo}, {hi}]")
            if "v" in spec and not -1.0 <= spec["v"] <= 1.0:
                raise SchemaError(join(where, "v"), f"must lie in [-1, 1], got {spec['v']}")
            if spec["type"] == "linear":
                a, b = spec["A"], spec["b"]
                if len(a[0]) != 3 * n:
                    raise SchemaError(join(where, "A"), f"needs {3 * n} columns (3 per disk)")
                if len(b) != len(a):
                    raise SchemaError(join(where, "b"), f"needs {len(a)} entries (rows of A)")


def _disks(indices, n: int) -> list[int]:
    return [d % n for d in indices]


def build_constraint(spec: dict, body):
    """An engine constraint from a validated table."""
    from .. import constraints as C

    kind = spec["type"]
    if kind == "fix_ends":
        return C.FixEnds(coords=spec["coords"])
    if kind == "fix_middle":
        return C.FixMiddle(coords=spec["coords"])
    if kind == "fix_disks":
        return C.FixDisks(_disks(spec["disks"], body.curve.n_disks), coords=spec["coords"])
    if kind == "constant_radii":
        return C.ConstantRadii()
    if kind == "pin_point":
        position = spec.get("position")
        return C.PinPoint(spec["u"], position=None if position is None else np.array(position))
    if kind == "linear":
        return C.LinearConstraint(np.array(spec["A"], dtype=float), np.array(spec["b"], float))
    raise AssertionError(kind)


def build_profile(spec: dict | None) -> Callable[[float], float] | None:
    """The time profile ``scale(t)`` of a force, or None for a constant force."""
    from .. import forces as F

    if spec is None:
        return None
    kind = spec["type"]
    if kind == "constant":
        value = spec["value"]
        return lambda t: value
    if kind == "ramp":
        return F.ramp(spec["duration"])
    if kind == "sinusoid":
        return F.sinusoid(
            spec["frequency"],
            amplitude=spec["amplitude"],
            offset=spec["offset"],
            phase=spec["phase"],
        )
    raise AssertionError(kind)


def build_force(spec: dict, body):
    """An engine force from a validated table."""
    from .. import forces as F

    kind = spec["type"]
    profile = build_profile(spec.get("profile"))
    kw = {} if profile is None else {"scale": profile}
    if kind == "distributed":
        return F.Distributed(np.array(spec["value"], dtype=float), **kw)
    if kind == "gravity":
        return F.Gravity(np.array(spec["g"], dtype=float), **kw)
    if kind == "normal":
        return F.NormalLoad(np.array(spec["along_u"], dtype=float), **kw)
    if kind == "point":
        return F.PointForce(spec["u"], spec["v"], np.array(spec["force"], float), **kw)
    if kind == "disk":
        disk = spec["disk"] % body.curve.n_disks
        return F.DiskForce(disk, np.array(spec["force"], dtype=float), **kw)
    raise AssertionError(kind)
