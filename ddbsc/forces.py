"""External forces and their time profiles.

Every force turns into a generalized force on ``p`` (shape (3N,)) through
``generalized(curve, assembly, t)``:

- :class:`Distributed`: a field ``f(u, v, t)`` on the region, ``int J^T f du dv``;
- :class:`Gravity`: a distributed force proportional to the mass density, ``int mu J^T g``;
- :class:`PointForce`: a force at one region point ``(u, v)``, ``J(u, v)^T F``;
- :class:`DiskForce`: a force applied directly to control-disk coordinates (x, y and r).

Table 1 of the paper gives its force as ``[0, -1e5, 0]``: a distributed force is a 2-vector,
so the third entry reads as a generalized force on a radius (``shared/notes/math.md``).
Both readings can be built from these classes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .assembly import Assembly
from .curve import DiskBSpline

Profile = Callable[[float], float]


def constant(t: float) -> float:
    """The constant profile, 1 at every time."""
    return 1.0


def ramp(duration: float) -> Profile:
    """Profile rising linearly from 0 at ``t = 0`` to 1 at ``t = duration``, then 1."""
    if not duration > 0:
        raise ValueError(f"ramp duration must be > 0, got {duration}")
    return lambda t: min(max(t / duration, 0.0), 1.0)


def sinusoid(frequency: float, amplitude: float = 1.0, offset: float = 0.0, phase: float = 0.0):
    """Profile ``offset + amplitude sin(2 pi frequency t + phase)``: a gust of wind."""
    return lambda t: offset + amplitude * np.sin(2.0 * np.pi * frequency * t + phase)


def _vector(value, size: int, what: str) -> np.ndarray:
    out = np.asarray(value, dtype=float)
    if out.shape != (size,) or not np.all(np.isfinite(out)):
        raise ValueError(f"{what} must be {size} finite numbers, got {value!r}")
    return out


@dataclass(frozen=True)
class Distributed:
    """Distributed force per unit parameter area.

    Parameters
    ----------
    field : array_like, shape (2,), or callable ``f(u, v, t) -> (..., 2)``
    scale : callable ``t -> float``, optional
        Time profile multiplying the field.
    """

    field: object
    scale: Profile = constant

    def __post_init__(self):
        if not callable(self.field):
            object.__setattr__(self, "field", _vector(self.field, 2, "a distributed force"))

    def generalized(self, curve: DiskBSpline, asm: Assembly, t: float) -> np.ndarray:
        return self.scale(t) * asm.distributed_force(self.field, t)


@dataclass(frozen=True)
class Gravity:
    """Gravity-like load: acceleration ``g`` (shape (2,)) times the mass density."""

    g: object
    scale: Profile = constant

    def __post_init__(self):
        object.__setattr__(self, "g", _vector(self.g, 2, "gravity"))

    def generalized(self, curve: DiskBSpline, asm: Assembly, t: float) -> np.ndarray:
        values = np.broadcast_to(self.g, asm.grid.shape + (2,))
        return self.scale(t) * asm.mass_projection(values)


@dataclass(frozen=True)
class PointForce:
    """A force ``F`` (shape (2,)) acting at the region point ``s(u, v)``."""

    u: float
    v: float
    force: object
    scale: Profile = constant

    def __post_init__(self):
        object.__setattr__(self, "force", _vector(self.force, 2, "a point force"))
        if not -1.0 <= self.v <= 1.0:
            raise ValueError(f"a point force needs v in [-1, 1], got {self.v}")

    def generalized(self, curve: DiskBSpline, asm: Assembly, t: float) -> np.ndarray:
        return self.scale(t) * (curve.jacobian(self.u, self.v).T @ self.force)


@dataclass(frozen=True)
class DiskForce:
    """Generalized force ``[fx, fy, fr]`` on the coordinates of control disk ``disk``."""

    disk: int
    force: object
    scale: Profile = constant

    def __post_init__(self):
        object.__setattr__(self, "force", _vector(self.force, 3, "a disk force"))

    def generalized(self, curve: DiskBSpline, asm: Assembly, t: float) -> np.ndarray:
        if not -curve.n_disks <= self.disk < curve.n_disks:
            raise ValueError(f"disk force on disk {self.disk}, but the curve has {curve.n_disks}")
        out = np.zeros(3 * curve.n_disks)
        i = self.disk % curve.n_disks
        out[3 * i : 3 * i + 3] = self.scale(t) * self.force
        return out


def total_force(forces, curve: DiskBSpline, asm: Assembly, t: float) -> np.ndarray:
    """Sum of the generalized forces of ``forces`` at time ``t``, shape (3N,)."""
    out = np.zeros(3 * curve.n_disks)
    for force in forces:
        out += force.generalized(curve, asm, t)
    return out
