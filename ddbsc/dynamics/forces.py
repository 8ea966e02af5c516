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

The tangent of a configuration-dependent load (for Newton's method and small vibrations)
comes from ``load_tangent(plan, p, t)``: a :class:`LoadTangent` whose ``field`` the
assembly differentiates exactly (``d(int J^T f)/dp`` from the second derivatives of s) and
whose ``matrix`` holds the rest (a follower load's turning with the curve). A force without
the method counts as a dead load on the coordinates (no stiffness).

Each force type and time profile declares its scene file table next to it
(:func:`~ddbsc.scenes.registry.scene_type`: name, fields, builder, example), in the order
the scene reference and the error messages list them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..assembly import Assembly
from ..errors import ParameterError
from ..scenes.registry import scene_type
from ..scenes.schema import PROFILE_FIELD, Field, finite, numbers, positive

Profile = Callable[[float], float]


@dataclass(frozen=True)
class LoadTangent:
    """A force's share ``-d f / dp`` of the tangent of the residual ``K(p) p - f(p)``.

    Attributes
    ----------
    field : ndarray, shape (S or 1, nu, nv, 2), or None
        The load on the plan's grid times the weights, when the force is ``int J^T`` of it:
        the assembly adds ``-d(int J^T field)/dp`` exactly (``Assembly(..., loads=)``).
    matrix : ndarray, shape (S 3N, S 3N), or None
        The rest of ``-d f / dp``, dense (for a follower load, not symmetric).
    """

    field: np.ndarray | None = None
    matrix: np.ndarray | None = None


def load_tangent(forces, plan, p: np.ndarray, t: float) -> LoadTangent:
    """The summed :class:`LoadTangent` of ``forces`` at coordinates ``p`` (S 3N,), time t."""
    field, matrix = None, None
    for force in forces:
        method = getattr(force, "load_tangent", None)
        part = method(plan, p, t) if method is not None else LoadTangent()
        if part.field is not None:
            field = part.field if field is None else field + part.field
        if part.matrix is not None:
            matrix = part.matrix if matrix is None else matrix + part.matrix
    return LoadTangent(field, matrix)


def _constant_table(spec: dict) -> Profile:
    """The profile of a ``constant`` table: its ``value`` at every time."""
    value = spec["value"]
    return lambda t: value


@scene_type(
    "profile",
    "constant",
    fields={"value": Field("number", default=1.0, check=finite, doc="the factor at every time")},
    build=_constant_table,
    example={"value": 0.5},
    doc="a constant factor",
)
def constant(t: float) -> float:
    """The constant profile, 1 at every time."""
    return 1.0


@scene_type(
    "profile",
    "ramp",
    fields={
        "duration": Field(
            "number", required=True, check=positive, doc="time to rise from 0 to 1", unit="s"
        )
    },
    build=lambda spec: ramp(spec["duration"]),
    example={"duration": 0.1},
)
def ramp(duration: float) -> Profile:
    """Profile rising linearly from 0 at ``t = 0`` to 1 at ``t = duration``, then 1."""
    if not duration > 0:
        raise ParameterError(f"ramp duration must be > 0, got {duration}")
    return lambda t: min(max(t / duration, 0.0), 1.0)


@scene_type(
    "profile",
    "sinusoid",
    fields={
        "frequency": Field(
            "number", required=True, check=positive, hint="Hz", doc="frequency", unit="Hz"
        ),
        "amplitude": Field("number", default=1.0, check=finite, doc="amplitude of the swing"),
        "offset": Field("number", default=0.0, check=finite, doc="value the factor swings about"),
        "phase": Field("number", default=0.0, check=finite, doc="phase at t = 0", unit="rad"),
    },
    build=lambda spec: sinusoid(
        spec["frequency"], amplitude=spec["amplitude"], offset=spec["offset"], phase=spec["phase"]
    ),
    example={"frequency": 0.8, "amplitude": 0.5, "offset": 0.5, "phase": 0.25},
)
def sinusoid(frequency: float, amplitude: float = 1.0, offset: float = 0.0, phase: float = 0.0):
    """Profile ``offset + amplitude sin(2 pi frequency t + phase)``: a gust of wind."""
    return lambda t: offset + amplitude * np.sin(2.0 * np.pi * frequency * t + phase)


def _vector(value, size: int, what: str) -> np.ndarray:
    out = np.asarray(value, dtype=float)
    if out.shape != (size,) or not np.all(np.isfinite(out)):
        raise ParameterError(f"{what} must be {size} finite numbers, got {value!r}")
    return out


@scene_type(
    "force",
    "distributed",
    fields={
        "value": Field(
            "list",
            required=True,
            check=numbers(2),
            hint="[fx, fy] per unit area",
            doc="force [fx, fy] per unit parameter area of the region",
        ),
        "profile": PROFILE_FIELD,
    },
    build=lambda spec, body, scale: Distributed(np.array(spec["value"], dtype=float), scale),
    example={"value": [0.0, -1.0]},
)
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

    def load_tangent(self, plan, p, t: float) -> LoadTangent:
        grid = plan.grid
        if callable(self.field):
            uu, vv = np.meshgrid(grid.u, grid.v, indexing="ij")
            values = np.broadcast_to(np.asarray(self.field(uu, vv, t), float), grid.shape + (2,))
        else:
            values = self.field
        return LoadTangent(field=(self.scale(t) * values * grid.weights[:, :, None])[None])


@scene_type(
    "force",
    "gravity",
    fields={
        "g": Field(
            "list",
            required=True,
            check=numbers(2),
            hint="[gx, gy]; force = mu g",
            doc="acceleration [gx, gy]; the force per unit area is mu g",
        ),
        "profile": PROFILE_FIELD,
    },
    build=lambda spec, body, scale: Gravity(np.array(spec["g"], dtype=float), scale),
    example={"g": [0.0, -9.81]},
)
@dataclass(frozen=True)
class Gravity:
    """Gravity-like load: acceleration ``g`` (shape (2,)) times the mass density."""

    g: object
    scale: Profile = constant

    def __post_init__(self):
        object.__setattr__(self, "g", _vector(self.g, 2, "gravity"))

    def generalized(self, curve, asm: Assembly, t: float) -> np.ndarray:
        return self.scale(t) * asm.mass_projection(self.g)  # a uniform field: shape (2,)

    def load_tangent(self, plan, p, t: float) -> LoadTangent:
        weights = plan.densities["mu"][:, :, None]
        return LoadTangent(field=(self.scale(t) * self.g * weights)[None])


@scene_type(
    "force",
    "normal",
    fields={
        "along_u": Field(
            "list",
            required=True,
            check=numbers(),
            hint="magnitudes along u (interpolated)",
            doc="force per unit area along the current left normal, at evenly spaced u "
            "(linearly interpolated)",
        ),
        "profile": PROFILE_FIELD,
    },
    build=lambda spec, body, scale: NormalLoad(np.array(spec["along_u"], dtype=float), scale),
    example={"along_u": [1.0, 2.0, 1.0]},
)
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
        values = self._values(asm.plan, asm.p)
        return self.scale(t) * asm.field_force(values)

    def _values(self, plan, p) -> np.ndarray:
        """``m N`` at the grid's points, shape (S, nu, nv, 2)."""
        u = plan.grid.u
        m = np.interp(u, np.linspace(u[0], u[-1], self.along_u.size), self.along_u)
        _, dc, _, _ = plan.fields(p)
        tangent = dc / np.hypot(dc[..., 0], dc[..., 1])[..., None]  # (S, nu, 2)
        normal = np.stack([-tangent[..., 1], tangent[..., 0]], axis=-1) * m[:, None]
        return np.broadcast_to(normal[:, :, None, :], tangent.shape[:2] + plan.grid.v.shape + (2,))

    def load_tangent(self, plan, p, t: float) -> LoadTangent:
        """The dead part as a field; the follower part ``-int w m J^T dN/dp``, not symmetric.

        ``N`` turns with the skeleton: ``dN = -T (N . dc') / a``.
        """
        from ..geometry.curve import local_jacobian

        scale = self.scale(t)
        field = scale * self._values(plan, p) * plan.grid.weights[:, :, None]
        u = plan.grid.u
        m = np.interp(u, np.linspace(u[0], u[-1], self.along_u.size), self.along_u)
        _, dc, _, _ = plan.fields(p)
        a = np.hypot(dc[..., 0], dc[..., 1])
        tangent, normal = dc / a[..., None], np.stack([-dc[..., 1], dc[..., 0]], -1) / a[..., None]
        a0, a1 = plan.coefficients(p)  # (S, nu, nv, 2, 3)
        b = plan.ders[:, :2]  # (nu, 2, k + 1)
        jac = local_jacobian(b[:, None, 0], b[:, None, 1], a0, a1)  # (S, nu, nv, 2, 3 (k+1))
        k1 = b.shape[-1]
        dcp = np.zeros(b.shape[:1] + (2, 3 * k1))  # d c' / d (local disks)
        dcp[:, 0, 0::3], dcp[:, 1, 1::3] = b[:, 1], b[:, 1]
        # d f / dp = int w m J^T (-T N^T / a) dc'/dp; its negative is the tangent's share
        turn = (tangent[..., :, None] * normal[..., None, :]) / a[..., None, None]  # (S, nu, 2, 2)
        w = plan.grid.weights * m[:, None]  # (nu, nv)
        local = scale * np.einsum("uv,suvim,suij,ujn->sumn", w, jac, turn, dcp)
        n, strands = plan.n_disks, plan.strands
        out = np.zeros((strands, 3 * n, 3 * n))
        for point, first in enumerate(plan.first):
            sl = slice(3 * first, 3 * (first + k1))
            out[:, sl, sl] += local[:, point]
        return LoadTangent(field=field, matrix=_block_diagonal(out))


@scene_type(
    "force",
    "point",
    fields={
        "u": Field(
            "number", required=True, check=finite, doc="parameter of the point (in the domain)"
        ),
        "v": Field(
            "number",
            default=0.0,
            check=finite,
            doc="position across the region, in [-1, 1] (0: on the skeleton)",
        ),
        "force": Field("list", required=True, check=numbers(2), doc="force [fx, fy]"),
        "profile": PROFILE_FIELD,
    },
    build=lambda spec, body, scale: PointForce(
        spec["u"], spec["v"], np.array(spec["force"], float), scale
    ),
    example={"u": 0.5, "v": 0.5, "force": [0.0, -1.0]},
)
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

    def load_tangent(self, plan, p, t: float) -> LoadTangent:
        """``-d(J(u, v)^T F)/dp``: minus the Hessian of ``F . s(u, v)`` in p."""
        from ..assembly.integrands import lambda_hessian
        from ..geometry.bspline import basis_derivatives

        span, ders = basis_derivatives(plan.knots, plan.degree, np.array([self.u]), 3)
        first, ders = int(span[0]) - plan.degree, ders[0]  # ders (4, k + 1)
        k1 = ders.shape[-1]
        disks = np.asarray(p, dtype=float).reshape(plan.strands, plan.n_disks, 3)
        lam = np.zeros(12)
        lam[:2] = -self.scale(t) * self.force
        n = plan.n_disks
        out = np.zeros((plan.strands, 3 * n, 3 * n))
        work = np.zeros((12, 12))
        for s, strand in enumerate(disks):
            d = ders @ strand[first : first + k1]  # (4, 3) the local jet
            lambda_hessian(d, float(self.v), lam, np.empty(12), work)
            g = work.reshape(4, 3, 4, 3)
            local = np.einsum("ij,icIC,IJ->jcJC", ders, g, ders).reshape(3 * k1, 3 * k1)
            out[s, 3 * first : 3 * (first + k1), 3 * first : 3 * (first + k1)] = local
        return LoadTangent(matrix=_block_diagonal(out))


@scene_type(
    "force",
    "disk",
    fields={
        "disk": Field(
            "int", required=True, doc="index of the control disk (negative: from the end)"
        ),
        "force": Field(
            "list",
            required=True,
            check=numbers(3),
            hint="[fx, fy, fr]",
            doc="generalized force [fx, fy, fr] on the disk's x, y and radius",
        ),
        "profile": PROFILE_FIELD,
    },
    build=lambda spec, body, scale: DiskForce(
        spec["disk"] % body.curve.n_disks, np.array(spec["force"], dtype=float), scale
    ),
    example={"disk": -1, "force": [0.0, 0.0, 0.1]},
)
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


def _block_diagonal(blocks: np.ndarray) -> np.ndarray:
    """The dense (S n, S n) matrix of blocks (S, n, n)."""
    count, n, _ = blocks.shape
    out = np.zeros((count * n, count * n))
    for s, block in enumerate(blocks):
        out[s * n : (s + 1) * n, s * n : (s + 1) * n] = block
    return out


def total_force(forces, curve, asm: Assembly, t: float) -> np.ndarray:
    """Sum of the generalized forces of ``forces`` at time ``t``, same shape as ``asm.p``."""
    out = np.zeros(asm.plan.size)
    for force in forces:
        out += force.generalized(curve, asm, t)
    return out
