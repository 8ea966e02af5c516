"""DiskBSpline: eq. (4), its envelope, Prop. 1, and the closed-form Jacobian.

Every identity is checked numerically on random valid curves (see ``conftest.py``), against
references that do not share code with the formula under test: scipy for the skeleton and
radius, the complex step of ``evaluate`` for the Jacobian, plain geometry for eq. (4).
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import curve_and_points, polygon_disks, valid_curves
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from scipy.interpolate import BSpline

from ddbsc import CurveError, DDBSCError, DiskBSpline
from ddbsc.geometry.curve import jacobian_coefficients, local_jacobian

SETTINGS = settings(max_examples=50, deadline=None)


def frame(curve, u):
    """Skeleton, tangent, radius and its derivative from the public accessors."""
    return curve.skeleton(u), curve.skeleton(u, 1), curve.radius(u), curve.radius(u, 1)


def scale_of(curve):
    """Size of the coordinates, for relative tolerances."""
    return max(1.0, np.abs(curve.p).max())


# -- skeleton and radius --------------------------------------------------------------------


@SETTINGS
@given(curve_and_points())
def test_skeleton_and_radius_match_scipy(data):
    curve, u, _ = data
    for nu in range(curve.degree + 1):
        ref = BSpline(curve.knots, curve.disks, curve.degree)(u, nu=nu)
        # Round-off scales with the terms summed, sum_i |N_i^(nu)| |p_i|, not with the result
        # (a straight line's high derivatives cancel to zero).
        terms = np.abs(BSpline(curve.knots, np.eye(curve.n_disks), curve.degree)(u, nu=nu))
        size = max(1.0, terms.sum(-1).max() * np.abs(curve.disks).max())
        np.testing.assert_allclose(curve.skeleton(u, nu), ref[:, :2], rtol=0, atol=1e-13 * size)
        np.testing.assert_allclose(curve.radius(u, nu), ref[:, 2], rtol=0, atol=1e-13 * size)


# -- eq. (4) --------------------------------------------------------------------------------


@SETTINGS
@given(curve_and_points())
def test_region_point_geometry(data):
    """Eq. (4) is fixed by three facts about ``d = s - c``: ``|d| = |v| r``,
    ``d . c' = -v^2 r r'``, and ``d`` points to the side of the normal given by the sign of v.
    """
    curve, u, v = data
    c, dc, r, dr = frame(curve, u)
    d = curve.evaluate(u, v) - c
    tol = 1e-12 * scale_of(curve)
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1), np.abs(v) * r, rtol=0, atol=tol)
    a = np.linalg.norm(dc, axis=-1)
    np.testing.assert_allclose(np.sum(d * dc, -1) / a, -(v**2) * r * dr / a, rtol=0, atol=tol)
    side = dc[:, 0] * d[:, 1] - dc[:, 1] * d[:, 0]  # c' x d > 0: d is left of the tangent
    nonzero = np.abs(v) > 1e-3
    assert np.all(np.sign(side[nonzero]) == np.sign(v[nonzero]))


@SETTINGS
@given(curve_and_points())
def test_sides_are_the_envelope(data):
    """At v = +-1, ``|s - c| = r`` (on the disk) and ``(s - c) . c' = -r r'``: the derivative
    in u of ``|s - c(u)|^2 - r(u)^2`` vanishes, which is the envelope condition."""
    curve, u, _ = data
    c, dc, r, dr = frame(curve, u)
    tol = 1e-12 * scale_of(curve)
    for side in (-1.0, 1.0):
        d = curve.evaluate(u, side) - c
        np.testing.assert_allclose(np.linalg.norm(d, axis=-1), r, rtol=0, atol=tol)
        np.testing.assert_allclose(
            np.sum(d * dc, -1), -r * dr, rtol=0, atol=tol * (1 + np.abs(dc).max())
        )


def test_sides_bound_the_union_of_disks(cubic_curve):
    """The v = +-1 points lie on the boundary of the union of all disks of the family: no disk
    of the (densely sampled) family contains them."""
    curve = cubic_curve
    u = np.linspace(*curve.domain, 201)
    family = np.linspace(*curve.domain, 4001)
    c, r = curve.skeleton(family), curve.radius(family)
    for side in (-1.0, 1.0):
        s = curve.evaluate(u, side)
        gap = np.linalg.norm(s[:, None, :] - c[None, :, :], axis=-1) - r[None, :]
        assert gap.min() > -1e-9
        # ... and each touches its own disk: the gap is zero at the family member of its u.
        own = np.linalg.norm(s - curve.skeleton(u), axis=-1) - curve.radius(u)
        np.testing.assert_allclose(own, 0.0, atol=1e-14)


def test_evaluate_shapes_and_broadcasting(cubic_curve):
    curve = cubic_curve
    assert curve.evaluate(0.5, 1.0).shape == (2,)
    assert curve.evaluate(np.linspace(0, 1, 5), 0.0).shape == (5, 2)
    assert curve.evaluate(np.linspace(0, 1, 5)[:, None], np.linspace(-1, 1, 3)).shape == (5, 3, 2)
    assert curve.jacobian(0.5, 1.0).shape == (2, 3 * curve.n_disks)
    first, block = curve.jacobian_local(np.zeros((4, 2)), 0.5)
    assert first.shape == (4, 2) and block.shape == (4, 2, 2, 3 * (curve.degree + 1))
    np.testing.assert_allclose(curve.evaluate([0.3], [0.0])[0], curve.skeleton(0.3), atol=1e-15)


# -- Prop. 1 and homogeneity ---------------------------------------------------------------


@SETTINGS
@given(curve_and_points())
def test_prop1_s_equals_J_p(data):
    curve, u, v = data
    s = curve.evaluate(u, v)
    jp = curve.jacobian(u, v) @ curve.p
    np.testing.assert_allclose(jp, s, rtol=0, atol=1e-12 * scale_of(curve))
    first, block = curve.jacobian_local(u, v)
    local = curve.p[3 * first[:, None] + np.arange(3 * (curve.degree + 1))]
    np.testing.assert_allclose(
        np.einsum("nij,nj->ni", block, local), s, rtol=0, atol=1e-12 * scale_of(curve)
    )


@SETTINGS
@given(curve_and_points(), st.floats(0.05, 20.0))
def test_homogeneity(data, lam):
    """``s(lam p) = lam s(p)`` for ``lam > 0`` (degree 1), so ``J(lam p) = J(p)`` (degree 0)."""
    curve, u, v = data
    scaled = curve.with_p(lam * curve.p)
    tol = 1e-12 * lam * scale_of(curve)
    np.testing.assert_allclose(scaled.evaluate(u, v), lam * curve.evaluate(u, v), rtol=0, atol=tol)
    jac = curve.jacobian(u, v)
    np.testing.assert_allclose(
        scaled.jacobian(u, v), jac, rtol=0, atol=1e-12 * max(1.0, np.abs(jac).max())
    )


def test_homogeneity_fails_for_negative_scale(cubic_curve):
    """The check above can fail: a negative factor flips the radii, which is not a curve."""
    with pytest.raises(CurveError, match="radius must be > 0"):
        cubic_curve.with_p(-cubic_curve.p)


# -- the Jacobian ---------------------------------------------------------------------------


def complex_step_jacobian(curve, u, v, h=1e-30):
    """``ds/dp`` column by column: ``Im s(p + i h e_k) / h``, exact to round-off."""
    p = curve.p.astype(complex)
    cols = []
    for k in range(p.size):
        q = p.copy()
        q[k] += 1j * h
        cols.append(curve.evaluate(u, v, disks=q.reshape(-1, 3)).imag / h)
    return np.stack(cols, axis=-1)


def central_difference_jacobian(curve, u, v, h=1e-6):
    p = curve.p
    cols = []
    for k in range(p.size):
        e = np.zeros_like(p)
        e[k] = h
        plus = curve.evaluate(u, v, disks=(p + e).reshape(-1, 3))
        minus = curve.evaluate(u, v, disks=(p - e).reshape(-1, 3))
        cols.append((plus - minus) / (2 * h))
    return np.stack(cols, axis=-1)


@SETTINGS
@given(curve_and_points())
def test_jacobian_equals_complex_step(data):
    curve, u, v = data
    jac = curve.jacobian(u, v)
    ref = complex_step_jacobian(curve, u, v)
    np.testing.assert_allclose(jac, ref, rtol=0, atol=1e-12 * max(1.0, np.abs(ref).max()))


@SETTINGS
@given(curve_and_points(n_points=6))
def test_jacobian_close_to_central_difference(data):
    curve, u, v = data
    jac = curve.jacobian(u, v)
    ref = central_difference_jacobian(curve, u, v)
    np.testing.assert_allclose(jac, ref, rtol=0, atol=1e-6 * max(1.0, np.abs(ref).max()))


def test_complex_step_is_exact_on_a_fixed_curve(cubic_curve, rng):
    """The same on a fixed curve, with the sum of the rows checked against a known value:
    at v = 0, s = c, so J = [N_i e_x, N_i e_y, 0] per disk exactly."""
    curve = cubic_curve
    u = rng.uniform(*curve.domain, 50)
    jac = curve.jacobian(u, 0.0)
    basis = BSpline(curve.knots, np.eye(curve.n_disks), curve.degree)(u)
    np.testing.assert_allclose(jac[:, 0, 0::3], basis, atol=1e-15)
    np.testing.assert_allclose(jac[:, 1, 1::3], basis, atol=1e-15)
    assert np.all(jac[:, 0, 1::3] == 0) and np.all(jac[:, 1, 0::3] == 0)
    assert np.all(jac[:, :, 2::3] == 0)
    np.testing.assert_allclose(jac, complex_step_jacobian(curve, u, 0.0), atol=1e-15)


@SETTINGS
@given(curve_and_points())
def test_jacobian_local_matches_dense(data):
    curve, u, v = data
    m = curve.degree + 1
    first, block = curve.jacobian_local(u, v)
    dense = curve.jacobian(u, v)
    assert block.shape == u.shape + (2, 3 * m)
    # The active disks are the ones whose basis function's support contains u: first..first+p.
    spans = np.searchsorted(curve.knots, u, side="right") - 1
    spans = np.clip(spans, curve.degree, curve.n_disks - 1)
    np.testing.assert_array_equal(first, spans - curve.degree)
    for n in range(u.size):
        cols = 3 * first[n] + np.arange(3 * m)
        np.testing.assert_array_equal(dense[n][:, cols], block[n])
        rest = np.delete(dense[n], cols, axis=-1)
        assert np.all(rest == 0.0)
    # Only degree + 1 disks can contribute: the basis functions of the others vanish at u,
    # so the complex step agrees that their columns are zero.
    ref = complex_step_jacobian(curve, u, v)
    outside = np.ones(ref.shape, dtype=bool)
    for n in range(u.size):
        outside[n, :, 3 * first[n] : 3 * (first[n] + m)] = False
    assert np.all(np.abs(ref[outside]) == 0.0)


@SETTINGS
@given(curve_and_points(n_points=12))
def test_coefficient_helpers_rebuild_jacobian_local(data):
    """``jacobian_coefficients`` and ``local_jacobian`` (what the assembly uses, with the
    u and v axes broadcast against each other) give the same blocks as ``jacobian_local``."""
    curve, u, v = data
    first, ders = curve.basis(u, 1)
    local = curve.disks[first[:, None] + np.arange(curve.degree + 1)]
    d = np.einsum("udj,ujk->udk", ders, local)
    vs = np.array([-1.0, -0.3, 0.0, 0.8, 1.0])
    a0, a1 = jacobian_coefficients(d[:, None, 1, :2], d[:, None, 0, 2], d[:, None, 1, 2], vs)
    assert a0.shape == a1.shape == (u.size, vs.size, 2, 3)
    block = local_jacobian(ders[:, None, 0, :], ders[:, None, 1, :], a0, a1)
    _, ref = curve.jacobian_local(u[:, None], vs[None, :])
    np.testing.assert_allclose(block, ref, rtol=0, atol=1e-14 * max(1.0, np.abs(ref).max()))


def test_jacobian_local_accepts_complex_disks(cubic_curve):
    curve = cubic_curve
    disks = curve.disks.astype(complex)
    disks[2, 2] += 1e-20j
    first, block = curve.jacobian_local(np.array([0.3, 0.6]), 0.7, disks=disks)
    assert np.iscomplexobj(block)
    _, real = curve.jacobian_local(np.array([0.3, 0.6]), 0.7)
    np.testing.assert_allclose(block.real, real, atol=1e-15)


# -- construction, immutability, errors ----------------------------------------------------


def test_with_p_round_trip_and_immutability(cubic_curve):
    curve = cubic_curve
    p = curve.p
    p[0] = 100.0  # p is a copy
    assert curve.disks[0, 0] == 0.0
    with pytest.raises(ValueError):
        curve.disks[0, 0] = 1.0
    with pytest.raises(ValueError):
        curve.knots[0] = 1.0
    other = curve.with_p(curve.p)
    np.testing.assert_array_equal(other.disks, curve.disks)
    np.testing.assert_array_equal(other.knots, curve.knots)
    assert other.degree == curve.degree and other.n_disks == 6 and other.domain == (0.0, 1.0)
    assert "n_disks=6" in repr(curve)


def test_disks_input_is_copied():
    disks = np.array([[0.0, 0, 0.1], [1, 1, 0.2], [2, 0, 0.2], [3, 1, 0.1]])
    curve = DiskBSpline(disks)
    disks[0, 0] = 50.0
    assert curve.disks[0, 0] == 0.0


GOOD = [[0.0, 0.0, 0.1], [1.0, 1.0, 0.2], [2.0, 0.0, 0.2], [3.0, 1.0, 0.1]]


def with_entry(i, k, value):
    disks = np.array(GOOD)
    disks[i, k] = value
    return disks


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"disks": with_entry(2, 2, 0.0)}, r"radius must be > 0, but disk 2 has r = 0"),
        ({"disks": with_entry(1, 2, -0.3)}, r"radius must be > 0, but disk 1 has r = -0\.3"),
        ({"disks": with_entry(1, 0, np.nan)}, r"disk 1 has non-finite values"),
        ({"disks": with_entry(3, 2, np.inf)}, r"disk 3 has non-finite values"),
        ({"disks": np.zeros((4, 2))}, r"\(N, 3\) array of \[x, y, r\], got shape \(4, 2\)"),
        ({"disks": np.zeros(12)}, r"\(N, 3\) array .* got shape \(12,\)"),
        ({"disks": np.zeros((4, 3, 1))}, r"\(N, 3\) array .* got shape \(4, 3, 1\)"),
        ({"disks": GOOD[:3]}, r"degree-3 curve needs at least 4 disks, got 3"),
        ({"disks": GOOD, "degree": 4}, r"degree-4 curve needs at least 5 disks, got 4"),
        ({"disks": GOOD, "degree": 0}, r"degree must be a positive integer, got 0"),
        ({"disks": GOOD, "degree": 2.5}, r"degree must be a positive integer, got 2\.5"),
        ({"disks": GOOD, "degree": True}, r"degree must be a positive integer, got True"),
        ({"disks": GOOD, "knots": [0, 0, 0, 0, 1, 1, 1]}, r"n_disks \+ degree \+ 1 = 8"),
        ({"disks": GOOD, "knots": [0, 0, 0, 0, 1, 1, 1, 1, 1]}, r"= 8 entries, got shape \(9,\)"),
        ({"disks": GOOD, "knots": [0, 0, 0, 1, 0, 1, 1, 1]}, r"decreases at index 4: 1\.0 > 0\.0"),
        ({"disks": GOOD, "knots": [0, 0, 0, 0.2, 1, 1, 1, 1]}, r"not clamped"),
        ({"disks": GOOD, "knots": [0, 0, 0, 0, 0.9, 1, 1, 1]}, r"not clamped"),
        ({"disks": GOOD, "knots": [0, 0, 0, 0, 1, 1, 1, np.inf]}, r"non-finite entries"),
    ],
)
def test_construction_errors(kwargs, match):
    with pytest.raises(CurveError, match=match) as info:
        DiskBSpline(**kwargs)
    assert isinstance(info.value, ValueError) and isinstance(info.value, DDBSCError)


def test_envelope_loss_names_u():
    # Degree 1: on the second half c' = (2, 0) and r' = 2 * 1.5 = 3 > 2.
    disks = [[0.0, 0.0, 0.5], [1.0, 0.0, 0.5], [2.0, 0.0, 2.0]]
    with pytest.raises(CurveError, match=r"envelope does not exist at u = 0\.5: \|r'\(u\)\| = 3 "):
        DiskBSpline(disks, degree=1)
    # Barely valid: r' = 2 * 0.99 < 2.
    DiskBSpline([[0.0, 0.0, 0.5], [1.0, 0.0, 0.5], [2.0, 0.0, 1.49]], degree=1)


def test_envelope_loss_at_the_boundary_value():
    """``|r'| = |c'|`` exactly is already lost (the square root vanishes at v = +-1)."""
    with pytest.raises(CurveError, match=r"envelope does not exist at u = 0:"):
        DiskBSpline([[0.0, 0.0, 0.5], [1.0, 0.0, 1.5]], degree=1)


@pytest.mark.parametrize(
    ("disks", "degree", "match"),
    [
        ([[1.0, 2.0, 0.1]] * 4, 3, r"zero-length tangent \|c'\(u\)\| = 0 at u = 0$"),
        ([[0.0, 0, 0.1], [0, 0, 0.1], [1, 1, 0.1], [2, 0, 0.1]], 3, r"zero-length .* at u = 0$"),
        ([[0.0, 0, 0.1], [1, 1, 0.1], [1, 1, 0.1], [2, 0, 0.1]], 1, r"zero-length .* u = 0\.33"),
        ([[0.0, 0, 0.1], [1, 1, 0.1], [2, 0, 0.1], [2, 0, 0.1]], 3, r"zero-length .* at u = 1$"),
    ],
)
def test_zero_tangent(disks, degree, match):
    with pytest.raises(CurveError, match=match):
        DiskBSpline(disks, degree=degree)


def test_with_p_errors(cubic_curve):
    with pytest.raises(CurveError, match=r"p must have shape \(18,\), got \(17,\)"):
        cubic_curve.with_p(np.zeros(17))
    with pytest.raises(CurveError, match=r"p must have shape \(18,\), got \(6, 3\)"):
        cubic_curve.with_p(cubic_curve.disks)
    p = cubic_curve.p
    p[7] = np.nan
    with pytest.raises(CurveError, match="disk 2 has non-finite"):
        cubic_curve.with_p(p)


@pytest.mark.parametrize("u", [-0.01, 1.01, np.nan, np.inf])
def test_u_outside_domain(cubic_curve, u):
    with pytest.raises(CurveError, match=r"u must lie in the domain \[0\.0, 1\.0\]"):
        cubic_curve.evaluate(u, 0.0)
    with pytest.raises(CurveError, match="u must lie in the domain"):
        cubic_curve.jacobian_local(np.array([0.5, u]), 0.0)


def test_u_at_the_ends_within_round_off(cubic_curve):
    end = cubic_curve.evaluate(1.0 + 1e-15, 0.0)
    np.testing.assert_allclose(end, cubic_curve.disks[-1, :2], atol=1e-14)


def test_polygon_strategy_bounds_matter():
    """The strategy's bounds are what make its curves valid: radii that change faster than
    the legs are long break it, which shows the validity check is not vacuous."""
    disks = polygon_disks([0.0, 0.0], 0.0, [1.0] * 3, [0.2, -0.2], [0.2, 1.5, 0.2, 1.5])
    with pytest.raises(CurveError, match="envelope does not exist"):
        DiskBSpline(disks, degree=2)


@pytest.mark.parametrize(
    ("last_radius", "match"),
    [
        (0.2, r"zero-length tangent: .* at u = 0\.666667 \(a cusp"),
        (0.2001, r"envelope does not exist at u = 0\.6666"),
    ],
)
def test_envelope_loss_between_check_samples_is_found(last_radius, match):
    """A polygon that folds back gives ``c' = 0`` inside a span, at u = 2/3 here (c' on the
    last span runs linearly from (2, 0) to (-4, 0)), which none of the check samples hits.
    With constant radii ``r' = 0`` there as well; with a slightly growing last radius,
    ``|r'| > |c'|`` on a window about 1e-5 wide around it. Both must be found."""
    disks = polygon_disks([0.0, 0.0], 0.0, [1.0] * 3, [0.0, np.pi], [0.2, 0.2, 0.2, last_radius])
    curve = DiskBSpline.construct_fast(disks, 2, np.array([0, 0, 0, 0.5, 1, 1, 1.0]))
    curve.check_region(curve.check_points())  # the samples alone miss it
    with pytest.raises(CurveError, match=match):
        DiskBSpline(disks, degree=2)


def test_nearly_folded_polygon_is_still_valid():
    """The exact check does not reject a sharp turn whose tangent does not vanish."""
    disks = polygon_disks([0.0, 0.0], 0.0, [1.0] * 3, [0.0, 0.99 * np.pi], [0.2] * 4)
    DiskBSpline(disks, degree=2)


@SETTINGS
@given(valid_curves(degrees=(1, 2, 3, 4, 5)))
def test_random_curves_are_valid_and_dense_check_agrees(curve):
    """The construction in conftest is valid on a much denser sample than check_region's."""
    u = np.linspace(*curve.domain, 4001)
    speed = np.linalg.norm(curve.skeleton(u, 1), axis=-1)
    assert np.all(np.abs(curve.radius(u, 1)) < 0.6 * speed)
    assert np.all(curve.radius(u) > 0)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    curve=valid_curves(),
    seed=st.integers(0, 2**32 - 1),
    size=st.sampled_from([0.0, 0.1, 0.3, 1.0, 3.0]),
    strands=st.integers(1, 3),
)
def test_state_check_accepts_exactly_what_the_curve_accepts(curve, seed, size, strands):
    """The one validity check of the time step, the solvers and export is the constructor's:
    a state is accepted by ``StateCheck`` if and only if ``DiskBSpline`` accepts its curves."""
    from ddbsc.errors import CurveError
    from ddbsc.geometry.validity import StateCheck

    rng = np.random.default_rng(seed)
    ps = [curve.p + size * rng.standard_normal(curve.p.size) for _ in range(strands)]
    accepted = []
    for p in ps:
        try:
            DiskBSpline(p.reshape(-1, 3), curve.degree, curve.knots)
            accepted.append(True)
        except CurveError:
            accepted.append(False)
    problem = StateCheck(curve.knots, curve.degree, strands).problem(np.concatenate(ps))
    assert (problem is None) == all(accepted), problem
    if problem is not None and strands > 1 and "region lost" in problem:
        assert f"strand {accepted.index(False)}" in problem


@settings(max_examples=30, deadline=None)
@given(data=curve_and_points(n_points=8))
def test_derivatives_are_the_symbolic_derivatives_of_eq_4(data):
    """``derivatives`` (jets) against fem_reference's sympy derivation of eq. (4)."""
    import fem_reference

    curve, u, v = data
    got = curve.derivatives(u, v)
    want = fem_reference.region_derivatives(curve, u, v)
    scale = np.abs(got).max()
    for k, name in enumerate(("s", "su", "sv", "suu", "suv", "svv")):
        np.testing.assert_allclose(got[:, k], want[name], rtol=0, atol=1e-12 * scale, err_msg=name)


def test_state_check_proves_a_u_turn_within_one_span_without_the_full_check(monkeypatch):
    """A span whose tangent turns 180 degrees has a zero Bernstein coefficient of |c'|^2
    (positive everywhere nonetheless): the compiled check halves the span until its
    coefficients prove it, instead of sending the strand to the full check; a region lost
    in the same span is still found, with the curve's own message."""
    from ddbsc.errors import CurveError
    from ddbsc.geometry.validity import StateCheck

    u_turn = DiskBSpline([[0, 0, 0.05], [1, 0, 0.05], [1, 1, 0.05], [0, 1, 0.05]])
    check = StateCheck(u_turn.knots, u_turn.degree)
    full = DiskBSpline.check_region
    calls = []
    monkeypatch.setattr(DiskBSpline, "check_region", lambda self: calls.append(1) or full(self))
    assert check.problem(u_turn.p) is None and not calls
    lost = u_turn.p.copy()
    lost[5] = 2.5  # r' = 3 (r1 - r0) > |c'| near u = 0
    with pytest.raises(CurveError) as direct:
        DiskBSpline(lost.reshape(-1, 3))
    assert str(direct.value) in check.problem(lost) and calls
