"""Turn validated constraint and force tables into the engine's objects.

Each table's builder is the one its type declared in :mod:`ddbsc.scenes.registry`. The
engine modules are imported here lazily, so that scene files can be validated without
building a simulation.
"""

from __future__ import annotations

from collections.abc import Callable

from .gridspec import MAX_NODES, GridSpec
from .registry import lookup
from .schema import SchemaError, join


def check_references(body) -> None:
    """Check disk indices, parameters and matrix sizes of a body's constraints and forces.

    The keys ``disks``, ``disk``, ``u`` and ``v`` are checked against the curve whatever
    the type; then each type's own ``check`` (:class:`~ddbsc.scenes.registry.SceneType`),
    also of a force's time profile and its parts.

    Raises
    ------
    SchemaError
        With the key path relative to the body.
    """
    n = body.curve.n_disks
    lo, hi = body.curve.domain
    for group, kind in (("constraints", "constraint"), ("forces", "force")):
        for i, spec in enumerate(getattr(body, group)):
            where = join(group, i)
            for d in spec.get("disks", []) + ([spec["disk"]] if "disk" in spec else []):
                if not -n <= d < n:
                    raise SchemaError(where, f"disk index {d} out of range for {n} disks")
            if "u" in spec and not isinstance(spec["u"], list) and not lo <= spec["u"] <= hi:
                raise SchemaError(join(where, "u"), f"must lie in the curve's domain [{lo}, {hi}]")
            if "v" in spec and not -1.0 <= spec["v"] <= 1.0:
                raise SchemaError(join(where, "v"), f"must lie in [-1, 1], got {spec['v']}")
            check = lookup(kind, spec["type"]).check
            problem = None if check is None else check(spec, body)
            if problem is not None:
                key, message = problem
                raise SchemaError(join(where, key), message)
            if "profile" in spec:
                _check_profile(spec["profile"], body, join(where, "profile"))


def _check_profile(spec: dict, body, where: str) -> None:
    """A profile type's own ``check``, on the profile and on its parts (``of``)."""
    check = lookup("profile", spec["type"]).check
    problem = None if check is None else check(spec, body)
    if problem is not None:
        key, message = problem
        raise SchemaError(join(where, key), message)
    for i, part in enumerate(spec.get("of", [])):
        _check_profile(part, body, join(join(where, "of"), i))


def build_constraint(spec: dict, body):
    """An engine constraint from a validated table."""
    return lookup("constraint", spec["type"]).build(spec, body)


def build_profile(spec: dict | None) -> Callable[[float], float] | None:
    """The time profile ``scale(t)`` of a force, or None for a constant force."""
    if spec is None:
        return None
    return lookup("profile", spec["type"]).build(spec)


def build_force(spec: dict, body):
    """An engine force from a validated table."""
    from ..dynamics.forces import constant

    profile = build_profile(spec.get("profile"))
    return lookup("force", spec["type"]).build(spec, body, constant if profile is None else profile)


def build_grid(spec: GridSpec, curves, material=None, tolerance: float | None = 1e-6):
    """The :class:`ddbsc.assembly.Grid` of a grid spelling for a curve or a batch of them.

    Parameters
    ----------
    spec : GridSpec
        See :mod:`ddbsc.scenes.gridspec`.
    curves : DiskBSpline or sequence of DiskBSpline
        Curves on one knot vector (a batch of strands).
    material : Material, optional
        The batch's material, that the default grid's K is checked in.
    tolerance : float or None, default 1e-6
        The default grid's tolerance on K (``simulation.grid_tolerance``).

    Raises
    ------
    ddbsc.ParameterError
        If the grid cannot be built for these knots (too many nodes in all).
    """
    from ..assembly import Grid, default_grid, finite_difference_grid
    from ..errors import ParameterError
    from ..geometry.curve import DiskBSpline

    batch = (curves,) if isinstance(curves, DiskBSpline) else tuple(curves)
    first = batch[0]
    if spec.kind == "gauss":
        if spec.counts is None:
            return default_grid(batch if len(batch) > 1 else first, tolerance, material=material)
        return Grid.gauss(first.knots, *spec.counts)
    if spec.kind == "uniform":
        return Grid.uniform(first.domain, *spec.counts)
    if spec.counts is None:
        return finite_difference_grid(first)
    spans = len(set(first.knots.tolist())) - 1
    nodes = spans * (spec.counts[0] + 1)
    if nodes > MAX_NODES[0]:
        raise ParameterError(
            f"grid {spec.text!r}: {spans} knot spans x {spec.counts[0] + 1} nodes = {nodes} "
            f"nodes along u, more than {MAX_NODES[0]}"
        )
    return Grid.knot_aligned(first.knots, *spec.counts)
