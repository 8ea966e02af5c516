"""Generators of many-strand scenes: hair, fur, grass."""

from __future__ import annotations

import numpy as np

from ..errors import ParameterError
from ..geometry.curve import DiskBSpline


def hair_strands(
    count: int,
    length: float = 1.0,
    disks: int = 8,
    spread: float = 0.5,
    radius: float = 0.004,
    *,
    root: tuple[float, float] = (0.0, 0.0),
    direction: float = -90.0,
    fan: float = 30.0,
    taper: float = 0.5,
    curl: float = 0.0,
    degree: int = 3,
    seed: int | None = 0,
) -> list[DiskBSpline]:
    """Strands rooted along a line segment, fanning out: a head of hair or a horse's mane.

    Parameters
    ----------
    count : int
        Number of strands.
    length : float
        Length of each strand (its chord, before curl).
    disks : int
        Control disks per strand (at least ``degree + 1``).
    spread : float
        Width of the segment the roots are spread over, centred at ``root``.
    radius : float
        Radius at the root; it tapers linearly to ``radius * taper`` at the tip.
    root : (float, float)
        Centre of the root segment.
    direction : float
        Mean growth direction in degrees (-90: hanging down).
    fan : float
        Total spread of growth directions in degrees across the strands.
    curl : float
        Amplitude of a sideways wave along each strand, relative to ``length``.
    degree : int
    seed : int or None
        Seed of the small random variations (length +-10 %, phase of the curl); the same
        seed gives the same strands.

    Returns
    -------
    list of DiskBSpline
        Strands sharing degree and knots, ready for a batched :class:`ddbsc.Simulation`.
        Disk 0 of each strand is its root.
    """
    if count < 1 or disks < degree + 1:
        raise ParameterError(f"hair needs count >= 1 and disks >= degree + 1, got {count}, {disks}")
    if not (length > 0 and radius > 0 and spread >= 0 and 0 < taper <= 1):
        raise ParameterError("hair needs length > 0, radius > 0, spread >= 0 and 0 < taper <= 1")
    rng = np.random.default_rng(seed)
    s = (np.arange(count) + 0.5) / count - 0.5 if count > 1 else np.zeros(1)
    roots = np.asarray(root, dtype=float) + np.c_[spread * s, np.zeros(count)]
    angles = np.radians(direction + fan * s)
    lengths = length * (1.0 + 0.1 * rng.uniform(-1, 1, count))
    phases = rng.uniform(0, 2 * np.pi, count)
    t = np.linspace(0.0, 1.0, disks)
    radii = radius * (1.0 - (1.0 - taper) * t)
    out = []
    for i in range(count):
        along = np.array([np.cos(angles[i]), np.sin(angles[i])])
        side = np.array([-along[1], along[0]])
        wave = curl * lengths[i] * np.sin(2 * np.pi * t + phases[i]) * t
        xy = roots[i] + np.outer(t * lengths[i], along) + np.outer(wave, side)
        out.append(DiskBSpline(np.c_[xy, radii], degree))
    return out


#: The ways a ``[[strands]]`` table places its roots (see :func:`grow_strands`).
ROOT_KINDS = ("line", "arc", "box")


def _root_numbers(kind: str, value) -> np.ndarray:
    """``roots[kind]`` as finite numbers of its shape: a line's points (n >= 2, 2), an arc's
    five numbers, a box's two corners (2, 2)."""
    shapes = {"line": "[[x, y], ...] of two points or more", "arc": "[cx, cy, radius, from, to]",
              "box": "two corners [[x0, y0], [x1, y1]]"}  # fmt: skip
    try:
        numbers = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        numbers = None
    if kind == "arc":
        good = numbers is not None and numbers.shape == (5,)
    else:
        good = numbers is not None and numbers.ndim == 2 and numbers.shape[1] == 2
        good = good and (numbers.shape[0] == 2 if kind == "box" else numbers.shape[0] >= 2)
    if not good:
        raise ParameterError(f"strands: roots.{kind} must be {shapes[kind]}, got {value!r}")
    if not np.all(np.isfinite(numbers)):
        raise ParameterError(f"strands: roots.{kind} must be finite numbers, got {value!r}")
    return numbers


def _roots_line(points: np.ndarray, count: int, jitter: np.ndarray):
    """Roots evenly spaced by arc length along a polyline (centres of ``count`` equal
    parts, moved by ``jitter`` parts), and the polyline's left normal angle there."""
    seg = np.diff(points, axis=0)
    lengths = np.hypot(seg[:, 0], seg[:, 1])
    if not np.all(lengths > 0):
        raise ParameterError("strands: roots.line has two equal consecutive points")
    cum = np.concatenate([[0.0], np.cumsum(lengths)])
    s = np.clip((np.arange(count) + 0.5 + jitter) / count, 0.0, 1.0) * cum[-1]
    k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
    frac = (s - cum[k]) / lengths[k]
    roots = points[k] + frac[:, None] * seg[k]
    normal = np.arctan2(seg[k, 0], -seg[k, 1])  # the tangent turned by +90 degrees
    return roots, normal


def grow_strands(
    count: int,
    *,
    roots: dict,
    length: float,
    radius: float,
    disks: int = 8,
    degree: int = 3,
    direction: float | str = 90.0,
    fan: float = 0.0,
    direction_spread: float = 0.0,
    length_spread: float = 0.0,
    radius_spread: float = 0.0,
    taper: float = 1.0,
    bend: float = 0.0,
    bend_spread: float = 0.0,
    curl: float = 0.0,
    curl_spread: float = 0.0,
    waves: float = 1.0,
    jitter: float = 0.0,
    seed: int = 0,
) -> np.ndarray:
    """The control disks of ``count`` procedural strands: hair, fur, grass.

    Each strand grows from its root in a direction, bends by a constant curvature, waves
    sideways (curl) and tapers; every property has a random spread drawn from ``seed``.
    The control disks sit at the Greville abscissae of the clamped uniform knots
    (:func:`ddbsc.geometry.fit.greville_disks`), so a straight strand has a skeleton of
    constant parametric speed. Everything is computed on arrays of all strands at once.

    Parameters
    ----------
    count : int
        Number of strands (>= 1).
    roots : dict
        Exactly one of ``line = [[x, y], ...]`` (roots evenly spaced by arc length along the
        polyline), ``arc = [cx, cy, radius, from, to]`` (angles in degrees, evenly spaced)
        or ``box = [[x0, y0], [x1, y1]]`` (uniformly at random in the rectangle, in order of
        x).
    length, radius : float
        Mean length of a strand (of its straight skeleton before curl) and its root radius.
    disks, degree : int
        Control disks per strand (>= degree + 1) and the B-spline degree.
    direction : float or "normal"
        Growth direction at the root in degrees (90: up), or ``"normal"``: the root line's
        left normal (an arc's outward normal, a box's up).
    fan : float
        Directions spread linearly over the strands by this total, in degrees.
    direction_spread : float
        Random change of each direction, uniform in +-spread degrees.
    length_spread, radius_spread : float
        Random relative change of each length and radius, uniform in +-spread (< 1).
    taper : float
        Tip radius over root radius, in (0, 1].
    bend, bend_spread : float
        Total turn of the tangent from root to tip in degrees (positive: to the left), and
        its random change.
    curl, curl_spread : float
        Amplitude of a sideways wave, relative to the length, growing from the root, and
        its random relative change; the wave's phase is random.
    waves : float
        Wave periods along a strand.
    jitter : float
        Random move of each root along a line or an arc, in +-jitter of the spacing.
    seed : int
        The same seed gives the same strands.

    Returns
    -------
    ndarray, shape (count, disks, 3)
        Rows ``[x, y, r]`` of every strand; disk 0 is the root.

    Raises
    ------
    ParameterError
        For a count, length, radius, taper or spread out of range, or a bad root spec.
    """
    from ..geometry.bspline import clamped_uniform_knots
    from ..geometry.fit import greville_abscissae

    if count < 1 or disks < degree + 1:
        raise ParameterError(
            f"strands need count >= 1 and disks >= degree + 1, got {count}, {disks}"
        )
    if not (length > 0 and radius > 0 and 0 < taper <= 1):
        raise ParameterError("strands need length > 0, radius > 0 and 0 < taper <= 1")
    for name, value in (("length_spread", length_spread), ("radius_spread", radius_spread)):
        if not 0 <= value < 1:
            raise ParameterError(f"strands: {name} must lie in [0, 1), got {value}")
    kinds = [k for k in ROOT_KINDS if k in roots]
    if len(kinds) != 1:
        raise ParameterError(f"strands: roots needs exactly one of {', '.join(ROOT_KINDS)}")
    rng = np.random.default_rng(seed)
    # one draw of every random quantity, always in this order, whatever is used
    u_root = rng.uniform(-0.5, 0.5, (count, 2))
    u_dir, u_len, u_rad, u_bend, u_curl = rng.uniform(-1.0, 1.0, (5, count))
    phase = rng.uniform(0.0, 2.0 * np.pi, count)
    kind = kinds[0]
    spec = _root_numbers(kind, roots[kind])
    if kind == "line":
        origin, normal = _roots_line(spec, count, 2.0 * jitter * u_root[:, 0])
    elif kind == "arc":
        cx, cy, r, a0, a1 = spec
        if not r > 0:
            raise ParameterError(f"strands: roots.arc radius must be > 0, got {r}")
        t = (np.arange(count) + 0.5 + 2.0 * jitter * u_root[:, 0]) / count
        angle = np.radians(a0 + (a1 - a0) * np.clip(t, 0.0, 1.0))
        origin = np.c_[cx + r * np.cos(angle), cy + r * np.sin(angle)]
        normal = angle
    else:
        (x0, y0), (x1, y1) = spec
        origin = np.c_[x0 + (x1 - x0) * (u_root[:, 0] + 0.5), y0 + (y1 - y0) * (u_root[:, 1] + 0.5)]
        order = np.argsort(origin[:, 0], kind="stable")
        origin = origin[order]
        normal = np.full(count, np.pi / 2)
    s = (np.arange(count) + 0.5) / count - 0.5 if count > 1 else np.zeros(1)
    base = normal if direction == "normal" else np.full(count, np.radians(float(direction)))
    theta0 = base + np.radians(fan * s + direction_spread * u_dir)
    lengths = length * (1.0 + length_spread * u_len)
    turn = np.radians(bend + bend_spread * u_bend)  # total turn over the strand
    amp = curl * (1.0 + curl_spread * u_curl) * lengths
    # the skeleton at the Greville abscissae t in [0, 1]: the tangent angle turns linearly
    t = greville_abscissae(clamped_uniform_knots(disks, degree), degree)[None, :]
    th = theta0[:, None] + turn[:, None] * t
    small = np.abs(turn) < 1e-9
    safe = np.where(small, 1.0, turn)[:, None]
    ix = np.where(
        small[:, None], np.cos(theta0)[:, None] * t, (np.sin(th) - np.sin(theta0)[:, None]) / safe
    )
    iy = np.where(
        small[:, None], np.sin(theta0)[:, None] * t, (np.cos(theta0)[:, None] - np.cos(th)) / safe
    )
    wave = amp[:, None] * t * np.sin(2 * np.pi * waves * t + phase[:, None])
    x = origin[:, :1] + lengths[:, None] * ix - wave * np.sin(th)
    y = origin[:, 1:] + lengths[:, None] * iy + wave * np.cos(th)
    r = (radius * (1.0 + radius_spread * u_rad))[:, None] * (1.0 - (1.0 - taper) * t)
    return np.stack([x, y, np.broadcast_to(r, x.shape)], axis=-1)
