"""External forces and their time profiles.

Every force turns into a generalized force on ``p`` through ``generalized(curve, assembly, t)``,
where ``assembly`` is the :class:`~ddbsc.assembly.Assembly` of the current instant and
``curve`` the current curve (a tuple of curves for a batch of strands; the built-in forces
need only the assembly, and apply the same force to every strand of a batch):

- :class:`Distributed`: a field ``f(u, v, t)`` on the region, ``int J^T f du dv``;
- :class:`Gravity`: a distributed force proportional to the mass density, ``int mu J^T g``;
- :class:`PointForce`: a force at one region point ``(u, v)``, ``J(u, v)^T F``;
- :class:`DiskForce`: a force applied directly to control-disk coordinates (x, y and r);
- :class:`NormalLoad`: a follower load along the current skeleton normal.

Table 1 of the paper gives its force as ``[0, -1e5, 0]``: a distributed force is a 2-vector,
so the third entry reads as a generalized force on a radius (``docs/math.md``, errata).
Both readings can be built from these classes.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .assembly import Assembly
from .errors import ParameterError

Profile = Callable[[float], float]


def constant(t: float) -> float:
    """The constant profile, 1 at every time."""
    return 1.0


def ramp(duration: float) -> Profile:
    """Profile rising linearly from 0 at ``t = 0`` to 1 at ``t = duration``, then 1."""
    if not duration > 0:
        raise ParameterError(f"ramp duration must be > 0, got {duration}")
    return lambda t: min(max(t / duration, 0.0), 1.0)


def sinusoid(frequency: float, amplitude: float = 1.0, offset: float = 0.0, phase: float = 0.0):
    """Profile ``offset + amplitude sin(2 pi frequency t + phase)``: a gust of wind."""
    return lambda t: offset + amplitude * np.sin(2.0 * np.pi * frequency * t + phase)


def _vector(value, size: int, what: str) -> np.ndarray:
    out = np.asarray(value, dtype=float)
    if out.shape != (size,) or not np.all(np.isfinite(out)):
        raise ParameterError(f"{what} must be {size} finite numbers, got {value!r}")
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

    def generalized(self, curve, asm: Assembly, t: float) -> np.ndarray:
        return self.scale(t) * asm.distributed_force(self.field, t)


@dataclass(frozen=True)
class Gravity:
    """Gravity-like load: acceleration ``g`` (shape (2,)) times the mass density."""

    g: object
    scale: Profile = constant

    def __post_init__(self):
        object.__setattr__(self, "g", _vector(self.g, 2, "gravity"))

    def generalized(self, curve, asm: Assembly, t: float) -> np.ndarray:
        return self.scale(t) * asm.mass_projection(self.g)  # a uniform field: shape (2,)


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
            raise ParameterError(f"a point force needs v in [-1, 1], got {self.v}")

    def generalized(self, curve, asm: Assembly, t: float) -> np.ndarray:
        return self.scale(t) * asm.point_force(self.u, self.v, self.force)


@dataclass(frozen=True)
class DiskForce:
    """Generalized force ``[fx, fy, fr]`` on the coordinates of control disk ``disk``."""

    disk: int
    force: object
    scale: Profile = constant

    def __post_init__(self):
        object.__setattr__(self, "force", _vector(self.force, 3, "a disk force"))

    def generalized(self, curve, asm: Assembly, t: float) -> np.ndarray:
        n = asm.plan.n_disks
        if not -n <= self.disk < n:
            raise ParameterError(f"disk force on disk {self.disk}, but the curve has {n}")
        out = np.zeros((asm.plan.strands, n, 3))
        out[:, self.disk % n] = self.scale(t) * self.force
        return out.ravel()


@dataclass(frozen=True)
class NormalLoad:
    """Follower load ``m(u) N(u)`` along the normal of the *current* skeleton.

    ``m`` interpolates the values ``along_u`` (force per unit parameter area) linearly
    over the domain; ``N`` is the left normal, so positive values push to the left of the
    direction of travel. It straightens a helix (Fig. 5 of the paper).
    """

    along_u: object
    scale: Profile = constant

    def __post_init__(self):
        values = np.atleast_1d(np.asarray(self.along_u, dtype=float))
        if values.ndim != 1 or values.size < 1 or not np.all(np.isfinite(values)):
            raise ParameterError(f"a normal load needs finite values along u, got {self.along_u!r}")
        object.__setattr__(self, "along_u", values)

    def generalized(self, curve, asm: Assembly, t: float) -> np.ndarray:
        u = asm.grid.u
        m = np.interp(u, np.linspace(u[0], u[-1], self.along_u.size), self.along_u)
        tangent = asm.tangents()  # (S, nu, 2)
        normal = np.stack([-tangent[..., 1], tangent[..., 0]], axis=-1) * m[:, None]
        values = np.broadcast_to(normal[:, :, None, :], tangent.shape[:2] + asm.grid.v.shape + (2,))
        return self.scale(t) * asm.field_force(values)


def total_force(forces, curve, asm: Assembly, t: float) -> np.ndarray:
    """Sum of the generalized forces of ``forces`` at time ``t``, same shape as ``asm.p``."""
    out = np.zeros(asm.plan.size)
    for force in forces:
        out += force.generalized(curve, asm, t)
    return out
