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
