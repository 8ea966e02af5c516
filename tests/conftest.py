"""Shared fixtures and hypothesis strategies: random valid disk B-spline curves.

Import the strategies in a test module with ``from conftest import valid_curves``.

The random curves are valid by construction, not by filtering: the control polygon has
legs of length in [1, 2] and turns by at most ``MAX_TURN`` per vertex, and consecutive
radii differ by at most 0.3. The derivative ``c'`` is a positive combination of at most
``degree`` consecutive legs (scaled per leg by the knot spacing), which lie in a cone of
half-angle ``(degree - 1) MAX_TURN / 2 <= 60 degrees``, so ``|c'| >= cos(60) sum w_i |q_i|``
while ``|r'| <= 0.3 sum w_i |q_i|``: the envelope exists everywhere, with margin.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st

from ddbsc import DiskBSpline

# No hypothesis test is timed: an example's deadline and the "too slow" health check measure
# how loaded the machine is. (Loaded here, before the test modules build their settings.)
settings.register_profile("ddbsc", deadline=None, suppress_health_check=[HealthCheck.too_slow])
settings.load_profile("ddbsc")

#: Largest turn of the control polygon per vertex, in radians (30 degrees).
MAX_TURN = np.pi / 6


def polygon_disks(start, heading, legs, turns, radii) -> np.ndarray:
    """Control disks ``(N, 3)`` from a start point, a heading, leg lengths and turns."""
    angles = heading + np.concatenate([[0.0], np.cumsum(turns)])
    steps = np.asarray(legs)[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
    xy = np.asarray(start, dtype=float) + np.concatenate([[[0.0, 0.0]], np.cumsum(steps, 0)])
    return np.column_stack([xy, radii])


@st.composite
def clamped_knots(draw, n_ctrl: int, degree: int, domain=(0.0, 1.0), repeats: bool = True):
    """Random clamped knot vector: uniform, or random spans whose lengths differ by at most 4x.

    With ``repeats``, one interior knot may be repeated up to ``degree`` times (the most
    :func:`ddbsc.geometry.bspline.validate_knots` allows; at ``degree`` repeats the curve is
    only C0).
    """
    lo, hi = domain
    n_inner = n_ctrl - degree - 1
    if n_inner == 0 or draw(st.booleans()):
        inner = np.linspace(lo, hi, n_inner + 2)[1:-1]
    else:
        gaps = np.array(
            draw(st.lists(st.floats(1.0, 4.0), min_size=n_inner + 1, max_size=n_inner + 1))
        )
        inner = lo + (hi - lo) * np.cumsum(gaps)[:-1] / gaps.sum()
        if repeats and degree >= 2 and n_inner >= 2 and draw(st.booleans()):
            i = draw(st.integers(0, n_inner - 2))
            mult = draw(st.integers(2, min(degree, n_inner - i)))
            inner[i : i + mult] = inner[i]
    return np.concatenate([np.full(degree + 1, lo), inner, np.full(degree + 1, hi)])


@st.composite
def valid_curves(draw, degrees=(2, 3, 4, 5), max_extra: int = 6, uniform: bool = False):
    """A random valid :class:`DiskBSpline` (see the module docstring for why it is valid).

    Parameters
    ----------
    degrees : sequence of int
        Degrees to draw from.
    max_extra : int
        The curve has between ``degree + 1`` and ``degree + 1 + max_extra`` disks.
    uniform : bool
        Only the default clamped uniform knots on [0, 1].
    """
    degree = draw(st.sampled_from(tuple(degrees)))
    n = degree + 1 + draw(st.integers(0, max_extra))
    finite = {"allow_nan": False, "allow_infinity": False}
    start = [draw(st.floats(-5.0, 5.0, **finite)) for _ in range(2)]
    heading = draw(st.floats(-np.pi, np.pi, **finite))
    legs = draw(st.lists(st.floats(1.0, 2.0), min_size=n - 1, max_size=n - 1))
    turns = draw(st.lists(st.floats(-MAX_TURN, MAX_TURN), min_size=n - 2, max_size=n - 2))
    r0 = draw(st.floats(0.4, 0.8))
    dr = draw(st.lists(st.floats(-0.3, 0.3), min_size=n - 1, max_size=n - 1))
    radii = np.clip(r0 + np.concatenate([[0.0], np.cumsum(dr)]), 0.05, None)
    # Clipping can only shrink a radius step, so |r_{i+1} - r_i| <= 0.3 still holds.
    disks = polygon_disks(start, heading, legs, turns, radii)
    if uniform:
        knots = None
    else:
        lo = draw(st.sampled_from([0.0, -1.0, 2.0]))
        width = draw(st.sampled_from([1.0, 0.5, 3.0]))
        knots = draw(clamped_knots(n, degree, (lo, lo + width)))
    return DiskBSpline(disks, degree, knots)


@st.composite
def curve_and_points(draw, n_points: int = 16, **kwargs):
    """A valid curve and parameters ``u, v`` of equal shape.

    ``u`` holds every distinct knot (so both domain ends) and ``n_points`` random values;
    ``v`` holds ``-1, 0, 1`` and random values in [-1, 1], in random order.
    """
    curve = draw(valid_curves(**kwargs))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    u = np.concatenate([np.unique(curve.knots), rng.uniform(*curve.domain, n_points)])
    v = rng.uniform(-1.0, 1.0, u.size)
    v[:3] = [-1.0, 0.0, 1.0]
    return curve, u, rng.permutation(v)


@pytest.fixture
def rng():
    """A seeded random generator, the same in every run."""
    return np.random.default_rng(20240601)


@pytest.fixture
def cubic_curve():
    """A reasonable 6-disk cubic stroke: a wave with varying radius."""
    x = np.linspace(0.0, 5.0, 6)
    disks = np.column_stack([x, 0.6 * np.sin(x), [0.3, 0.4, 0.5, 0.45, 0.35, 0.25]])
    return DiskBSpline(disks, degree=3)
