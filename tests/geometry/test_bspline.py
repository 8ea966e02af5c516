"""The vectorised B-spline basis against scipy and against a plain Cox-de Boor recursion."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.interpolate import BSpline

from ddbsc import CurveError
from ddbsc.geometry.bspline import (
    basis_derivatives,
    clamped_uniform_knots,
    find_span,
    validate_knots,
)

DEGREES = [1, 2, 3, 4, 5]


def cox_de_boor(knots, i, p, u):
    """``N_{i,p}(u)``, the textbook recursion, right-continuous, last span closed."""
    if p == 0:
        last = knots[i + 1] == knots[-1] and knots[i] < knots[i + 1]
        return 1.0 if knots[i] <= u < knots[i + 1] or (last and u == knots[-1]) else 0.0
    value = 0.0
    if knots[i + p] > knots[i]:
        value += (u - knots[i]) / (knots[i + p] - knots[i]) * cox_de_boor(knots, i, p - 1, u)
    if knots[i + p + 1] > knots[i + 1]:
        value += (
            (knots[i + p + 1] - u)
            / (knots[i + p + 1] - knots[i + 1])
            * cox_de_boor(knots, i + 1, p - 1, u)
        )
    return value


def knot_vectors(degree, rng):
    """Uniform, random non-uniform, and repeated-interior-knot clamped vectors."""
    n = degree + 6
    yield "uniform", clamped_uniform_knots(n, degree)
    yield "uniform-shifted", clamped_uniform_knots(n, degree, (-2.0, 3.5))
    inner = np.sort(rng.uniform(0.0, 1.0, n - degree - 1))
    yield "random", np.concatenate([np.zeros(degree + 1), inner, np.ones(degree + 1)])
    for mult in range(2, degree + 1):
        inner = np.sort(rng.uniform(-1.0, 2.0, n - degree - 1))
        inner[1 : 1 + mult] = inner[1]
        knots = np.concatenate([np.full(degree + 1, -1.0), inner, np.full(degree + 1, 2.0)])
        yield f"repeat{mult}", validate_knots(knots, n, degree)


def cases(degree, rng):
    for name, knots in knot_vectors(degree, rng):
        lo, hi = knots[0], knots[-1]
        # Random points, every knot (interior ones and the domain ends), and points just
        # beside the knots.
        breaks = np.unique(knots)
        near = np.concatenate([breaks[1:] - 1e-9 * (hi - lo), breaks[:-1] + 1e-9 * (hi - lo)])
        u = np.concatenate([rng.uniform(lo, hi, 40), breaks, near, [lo, hi]])
        yield name, knots, u


def dense_basis(knots, degree, u, nderiv):
    """All basis functions from :func:`basis_derivatives`, shape (n_u, nderiv + 1, n_ctrl)."""
    span, ders = basis_derivatives(knots, degree, u, nderiv)
    n_ctrl = knots.size - degree - 1
    out = np.zeros((u.size, nderiv + 1, n_ctrl))
    rows = np.arange(u.size)[:, None]
    for d in range(nderiv + 1):
        out[rows, d, span[:, None] - degree + np.arange(degree + 1)] = ders[:, d, :]
    return out


def scipy_basis(knots, degree, u, nderiv):
    n_ctrl = knots.size - degree - 1
    out = np.zeros((u.size, nderiv + 1, n_ctrl))
    for i in range(n_ctrl):
        spline = BSpline(knots, np.eye(n_ctrl)[i], degree)
        for d in range(nderiv + 1):
            out[:, d, i] = spline(u, nu=d)
    return out


@pytest.mark.parametrize("degree", DEGREES)
def test_basis_matches_scipy_values_and_all_derivatives(degree):
    rng = np.random.default_rng(degree)
    for name, knots, u in cases(degree, rng):
        ours = dense_basis(knots, degree, u, degree)
        ref = scipy_basis(knots, degree, u, degree)
        # The d-th derivatives scale like 1/h^d (h a knot spacing): compare relative to the
        # largest value of each derivative order.
        scale = np.maximum(np.abs(ref).max(axis=(0, 2)), 1.0)
        err = np.abs(ours - ref).max(axis=(0, 2)) / scale
        assert np.all(err <= 1e-14), (name, err)


@pytest.mark.parametrize("degree", DEGREES)
def test_basis_values_match_cox_de_boor(degree):
    rng = np.random.default_rng(100 + degree)
    for name, knots, u in cases(degree, rng):
        ours = dense_basis(knots, degree, u, 0)[:, 0, :]
        n_ctrl = knots.size - degree - 1
        ref = np.array([[cox_de_boor(knots, i, degree, x) for i in range(n_ctrl)] for x in u])
        np.testing.assert_allclose(ours, ref, rtol=0, atol=1e-14, err_msg=name)


@pytest.mark.parametrize("degree", DEGREES)
def test_derivatives_above_degree_are_zero_and_shapes_follow_u(degree):
    knots = clamped_uniform_knots(degree + 3, degree)
    u = np.linspace(0.0, 1.0, 12).reshape(3, 4)
    span, ders = basis_derivatives(knots, degree, u, degree + 2)
    assert span.shape == (3, 4)
    assert ders.shape == (3, 4, degree + 3, degree + 1)
    assert np.all(ders[..., degree + 1 :, :] == 0.0)
    np.testing.assert_allclose(ders[..., 0, :].sum(-1), 1.0, rtol=0, atol=1e-15)
    span0, ders0 = basis_derivatives(knots, degree, 0.25, 1)
    assert span0.shape == () and ders0.shape == (2, degree + 1)


def test_find_span_is_right_continuous_and_closes_the_last_span():
    knots = np.array([0, 0, 0, 0.3, 0.3, 0.7, 1, 1, 1.0])
    degree = 2
    # Active functions at a knot are the ones of the span to its right; at the end, the last.
    assert find_span(knots, degree, 0.0) == 2
    assert find_span(knots, degree, 0.3) == 4
    assert find_span(knots, degree, 0.2999) == 2
    assert find_span(knots, degree, 0.7) == 5
    assert find_span(knots, degree, 1.0) == 5


def test_clamped_uniform_knots():
    np.testing.assert_array_equal(
        clamped_uniform_knots(6, 3), [0, 0, 0, 0, 1 / 3, 2 / 3, 1, 1, 1, 1]
    )
    np.testing.assert_array_equal(clamped_uniform_knots(3, 2, (1.0, 2.0)), [1, 1, 1, 2, 2, 2])


@pytest.mark.parametrize(
    ("knots", "match"),
    [
        ([0, 0, 0, 0, 1, 1, 1], r"n_disks \+ degree \+ 1 = 8 entries"),
        ([0, 0, 0, 0, 0.5, 1, 1, 1, 1], r"n_disks \+ degree \+ 1 = 8 entries"),
        ([0, 0, 0, 0, 1, 1, 1, np.nan], r"non-finite entries at indices \[7\]"),
        ([0, 0, 0, 0.7, 0.3, 1, 1, 1], r"decreases at index 4: 0\.7 > 0\.3"),
        ([0, 0, 0, 0.5, 1, 1, 1, 1], "not clamped"),
        ([0, 0, 0, 0, 0.5, 1, 1, 1], "not clamped"),
        ([1, 1, 1, 1, 1, 1, 1, 1], "empty domain"),
    ],
)
def test_validate_knots_rejects(knots, match):
    # n_ctrl = 4, degree = 3 expects 8 knots.
    with pytest.raises(CurveError, match=match):
        validate_knots(knots, 4, 3)


def test_validate_knots_rejects_disconnecting_multiplicity():
    knots = [0, 0, 0, 0.5, 0.5, 0.5, 1, 1, 1]  # interior knot 3 times in degree 2
    with pytest.raises(CurveError, match="repeats 3 times; at most degree = 2"):
        validate_knots(knots, 6, 2)
    validate_knots([0, 0, 0, 0.5, 0.5, 1, 1, 1], 5, 2)  # twice is allowed
