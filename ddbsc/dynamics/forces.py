"""External forces and their time profiles.

Every force turns into a generalized force on ``p`` through ``generalized(curve, assembly, t)``,
where ``assembly`` is the :class:`~ddbsc.assembly.Assembly` of the current instant and
``curve`` the current curve (for a batch of strands a :class:`StrandCurves`, a sequence
whose curves are built when read; the built-in forces need only the assembly, and apply
the same force to every strand of a batch):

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

import math
import operator
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from numbers import Integral, Real

import numpy as np

from ..assembly import Assembly
from ..declarations import (
    PROFILE,
    PROFILE_FIELD,
    Field,
    described,
    finite,
    nonnegative,
    numbers,
    one_of,
    positive,
    scene_type,
)
from ..errors import ParameterError
from ..geometry.curve import DiskBSpline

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
    for name, x in (("frequency", frequency), ("amplitude", amplitude), ("offset", offset)):
        if not (_is_number(x) and np.isfinite(x)):
            raise ParameterError(f"sinusoid {name} must be a finite number, got {x!r:.40}")
    if not (_is_number(phase) and np.isfinite(phase)):
        raise ParameterError(f"sinusoid phase must be a finite number, got {phase!r:.40}")
    return lambda t: offset + amplitude * np.sin(2.0 * np.pi * frequency * t + phase)


def _raised_cosine(x: float) -> float:
    """0 for x <= 0, 1 for x >= 1, ``(1 - cos(pi x)) / 2`` between (continuous slope)."""
    return 0.5 - 0.5 * math.cos(math.pi * min(max(x, 0.0), 1.0))


@scene_type(
    "profile",
    "gust",
    fields={
        "start": Field("number", default=0.0, check=finite, doc="when the rise begins", unit="s"),
        "rise": Field(
            "number", required=True, check=nonnegative, doc="time to rise to the peak", unit="s"
        ),
        "hold": Field("number", default=0.0, check=nonnegative, doc="time at the peak", unit="s"),
        "fall": Field(
            "number", required=True, check=nonnegative, doc="time to fall back", unit="s"
        ),
        "amplitude": Field("number", default=1.0, check=finite, doc="height of the pulse"),
        "base": Field("number", default=0.0, check=finite, doc="the factor outside the pulse"),
    },
    build=lambda spec: gust(
        spec["start"], spec["rise"], spec["hold"], spec["fall"], spec["amplitude"], spec["base"]
    ),
    example={"start": 0.2, "rise": 0.3, "hold": 0.5, "fall": 0.8, "amplitude": 1.0},
)
def gust(
    start: float,
    rise: float,
    hold: float,
    fall: float,
    amplitude: float = 1.0,
    base: float = 0.0,
) -> Profile:
    """A smooth pulse: ``base`` until ``start``, up to ``base + amplitude`` over ``rise``,
    held for ``hold``, back to ``base`` over ``fall``.

    The rise and the fall are raised cosines, so the factor and its slope are continuous (a
    zero ``rise`` or ``fall`` is a jump).
    """
    for name, value in (("rise", rise), ("hold", hold), ("fall", fall)):
        if not (math.isfinite(value) and value >= 0):
            raise ParameterError(f"gust {name} must be >= 0, got {value}")
    top, end = start + rise + hold, start + rise + hold + fall

    def scale(t: float) -> float:
        if t < start or t >= end:
            return base
        if t < start + rise:
            return base + amplitude * _raised_cosine((t - start) / rise)
        if t <= top:
            return base + amplitude
        return base + amplitude * (1.0 - _raised_cosine((t - top) / fall))

    return scale


def _keyframes_table(spec: dict) -> Profile:
    return keyframes(spec["times"], spec["values"], spec["interpolation"])


def _keyframes_check(spec: dict, body) -> tuple[str, str] | None:
    times, values = spec["times"], spec["values"]
    if len(values) != len(times):
        return "values", f"must have as many entries as times ({len(times)}), got {len(values)}"
    if any(b <= a for a, b in zip(times, times[1:], strict=False)):
        return "times", "must be strictly increasing"
    return None


@scene_type(
    "profile",
    "keyframes",
    fields={
        "times": Field(
            "list",
            required=True,
            check=numbers(min_length=1),
            doc="strictly increasing times of the keyframes",
            unit="s",
        ),
        "values": Field(
            "list", required=True, check=numbers(min_length=1), doc="the factor at each time"
        ),
        "interpolation": Field(
            "str",
            default="linear",
            check=one_of("linear", "smooth"),
            doc="between keyframes: straight lines, or a smooth monotone cubic (PCHIP: no "
            "overshoot); before the first and after the last time the end values hold",
        ),
    },
    build=_keyframes_table,
    check=_keyframes_check,
    example={"times": [0.0, 0.5, 1.0, 2.0], "values": [0.0, 1.0, 0.3, 0.0]},
)
def keyframes(times, values, interpolation: str = "linear") -> Profile:
    """The factor through the points ``(times[i], values[i])``.

    Parameters
    ----------
    times : array_like, shape (k,)
        Strictly increasing.
    values : array_like, shape (k,)
    interpolation : {"linear", "smooth"}
        Straight lines, or a monotone cubic (:class:`scipy.interpolate.PchipInterpolator`,
        continuous slope, no overshoot). The end values hold outside ``[times[0], times[-1]]``.
    """
    t = np.asarray(times, dtype=float)
    y = np.asarray(values, dtype=float)
    if t.ndim != 1 or t.shape != y.shape or t.size < 1:
        raise ParameterError(
            f"keyframes need as many times as values (at least one), got {t.size} and {y.size}"
        )
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(y))):
        raise ParameterError("keyframes need finite times and values")
    if np.any(np.diff(t) <= 0):
        raise ParameterError(f"keyframe times must be strictly increasing, got {t.tolist()}")
    if interpolation not in ("linear", "smooth"):
        raise ParameterError(f"interpolation must be 'linear' or 'smooth', got {interpolation!r}")
    if interpolation == "linear" or t.size < 3:
        return lambda s: float(np.interp(s, t, y))
    from scipy.interpolate import PchipInterpolator

    cubic = PchipInterpolator(t, y, extrapolate=False)
    return lambda s: float(cubic(min(max(s, t[0]), t[-1])))


def _of_field(what: str) -> Field:
    return Field(
        "tables",
        required=True,
        table=PROFILE,
        check=described(
            lambda x: None if x else "must list at least one profile", "at least one", minItems=1
        ),
        hint="an array of profile tables",
        doc=f"the profiles to {what}, each a profile table",
    )


_PARTS = [{"type": "gust", "rise": 0.2, "fall": 0.5}, {"type": "sinusoid", "frequency": 2.0}]


@scene_type(
    "profile",
    "product",
    fields={"of": _of_field("multiply")},
    build=lambda spec: product_of(*(_built(p) for p in spec["of"])),
    example={"of": _PARTS},
)
def product_of(*profiles: Profile) -> Profile:
    """The product of time profiles: ``scale(t) = p1(t) p2(t) ...``."""
    parts = tuple(profiles)
    return lambda t: math.prod(float(p(t)) for p in parts)


@scene_type(
    "profile",
    "sum",
    fields={"of": _of_field("add")},
    build=lambda spec: sum_of(*(_built(p) for p in spec["of"])),
    example={"of": [{"type": "constant", "value": 0.5}, _PARTS[0]]},
)
def sum_of(*profiles: Profile) -> Profile:
    """The sum of time profiles: ``scale(t) = p1(t) + p2(t) + ...``."""
    parts = tuple(profiles)
    return lambda t: math.fsum(float(p(t)) for p in parts)


def _built(spec: dict) -> Profile:
    """The profile of a validated profile table (the parts of ``product`` and ``sum``)."""
    from ..declarations import lookup

    return lookup("profile", spec["type"]).build(spec)


def _is_number(x) -> bool:
    return isinstance(x, Real) and not isinstance(x, bool)


def _vector(value, size: int, what: str) -> np.ndarray:
    try:
        out = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ParameterError(f"{what} must be {size} finite numbers, got {value!r:.60}") from None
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
        try:
            values = np.atleast_1d(np.asarray(self.along_u, dtype=float))
        except (TypeError, ValueError):
            values = np.array([np.nan])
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
        for name in ("u", "v"):
            if not (_is_number(getattr(self, name)) and np.isfinite(getattr(self, name))):
                raise ParameterError(
                    f"a point force needs a finite number {name}, got {getattr(self, name)!r:.40}"
                )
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
        if not (isinstance(self.disk, Integral) and not isinstance(self.disk, bool)):
            raise ParameterError(f"a disk force needs a disk index, got {self.disk!r:.40}")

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


class StrandCurves(Sequence):
    """The curves of a batch of strands at one instant, each built when first read.

    What ``generalized`` receives for a batch: the built-in forces never read it, so a
    step of 1000 strands does not build 1000 curves (measured 1.4 ms a step).

    Parameters
    ----------
    disks : ndarray, shape (S, N, 3)
        The strands' control disks, already checked by the time loop.
    degree : int
    knots : ndarray, shape (N + degree + 1,)
    """

    def __init__(self, disks: np.ndarray, degree: int, knots: np.ndarray):
        self._disks, self._degree, self._knots = disks, degree, knots
        self._built: dict[int, DiskBSpline] = {}

    def __len__(self) -> int:
        return self._disks.shape[0]

    def __getitem__(self, index):
        if isinstance(index, slice):
            return tuple(self[i] for i in range(*index.indices(len(self))))
        i = operator.index(index)
        if not -len(self) <= i < len(self):
            raise IndexError(f"strand {i} of {len(self)}")
        i %= len(self)
        if i not in self._built:
            self._built[i] = DiskBSpline.construct_fast(self._disks[i], self._degree, self._knots)
        return self._built[i]


def total_force(forces, curve, asm: Assembly, t: float) -> np.ndarray:
    """Sum of the generalized forces of ``forces`` at time ``t``, same shape as ``asm.p``."""
    out = np.zeros(asm.plan.size)
    for force in forces:
        out += force.generalized(curve, asm, t)
    return out
