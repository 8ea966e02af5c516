"""Linear constraints and the reduction p = G q + q0 (paper, section 5.3)."""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from conftest import valid_curves
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from ddbsc import DiskBSpline
from ddbsc.dynamics.constraints import (
    ConstantRadii,
    Constraint,
    FixDisks,
    FixEnds,
    FixMiddle,
    LinearConstraint,
    PinPoint,
    Reduction,
    reduce,
)
from ddbsc.errors import ConstraintError


def wavy(n: int, degree: int = 3, knots=None) -> DiskBSpline:
    x = np.arange(n, dtype=float)
    disks = np.c_[x, np.sin(0.7 * x), 0.2 + 0.02 * np.cos(x)]
    return DiskBSpline(disks, degree, knots)


def nonuniform(n: int = 9, degree: int = 3) -> DiskBSpline:
    inner = np.sort(np.random.default_rng(5).uniform(0.05, 1.95, n - degree - 1))
    knots = np.r_[np.zeros(degree + 1), inner, np.full(degree + 1, 2.0)]
    return wavy(n, degree, knots)


CURVES = {
    "odd7": lambda: wavy(7),
    "even8": lambda: wavy(8),
    "quadratic6": lambda: wavy(6, degree=2),
    "nonuniform9": nonuniform,
}

HELPERS = {
    "ends": lambda: [FixEnds()],
    "ends_xyr": lambda: [FixEnds("xyr")],
    "radii": lambda: [ConstantRadii()],
    "ends_radii": lambda: [FixEnds(), ConstantRadii()],
    "middle": lambda: [FixMiddle()],
    "middle_xyr": lambda: [FixMiddle("xyr")],
    "disks": lambda: [FixDisks([1, -2], "yr")],
    "pin": lambda: [PinPoint(0.37)],
    "pin_moved": lambda: [PinPoint(0.61, position=[2.5, -1.0])],
    "ends_middle_radii": lambda: [FixEnds(), FixMiddle(), ConstantRadii()],
    "pins_and_fixes": lambda: [PinPoint(0.2), FixEnds("xyr"), PinPoint(0.8), ConstantRadii()],
}


def scaled(constraints, curve):
    """PinPoint parameters given on [0, 1] mapped to the curve's domain."""
    lo, hi = curve.domain
    out = []
    for c in constraints:
        if isinstance(c, PinPoint):
            c = PinPoint(lo + c.u0 * (hi - lo), c.position)
        out.append(c)
    return out


def stacked_equations(constraints, curve):
    """The equations straight from the constraint objects, independently of reduce()."""
    blocks = [c.equations(curve) for c in constraints]
    return sp.vstack([a for a, _ in blocks]).toarray(), np.concatenate([b for _, b in blocks])


def check_reduction(red: Reduction, constraints, curve) -> None:
    n = 3 * curve.n_disks
    A, b = stacked_equations(constraints, curve)
    G = red.G.toarray()
    assert isinstance(red.G, sp.csr_array)
    assert G.shape == (n, red.free)
    # Rows repeat only where coordinate fixes overlap (merged on purpose).
    rank_a = np.linalg.matrix_rank(A)
    assert red.free == n - rank_a
    assert np.linalg.matrix_rank(G) == red.free
    tol = 1e-12 * np.abs(A).max(axis=1)
    assert np.all(np.abs(A @ G).max(axis=1) <= tol)
    assert np.all(np.abs(A @ red.q0 + b) <= tol * max(1.0, np.abs(red.q0).max()))
    np.testing.assert_allclose(red.A.toarray(), A)
    np.testing.assert_allclose(red.b, b)


@pytest.mark.parametrize("curve_name", CURVES)
@pytest.mark.parametrize("helper", HELPERS)
def test_helpers_reduce_to_a_basis_of_the_feasible_set(curve_name, helper):
    curve = CURVES[curve_name]()
    constraints = scaled(HELPERS[helper](), curve)
    red = reduce(constraints, curve)
    check_reduction(red, constraints, curve)
    q = np.random.default_rng(0).normal(size=red.free)
    p = red.expand(q)
    np.testing.assert_allclose(red.project(p), q, atol=1e-12)
    np.testing.assert_allclose(red.expand(red.project(p)), p, atol=1e-12)
    np.testing.assert_allclose(red.residual(p), 0.0, atol=1e-12)


@pytest.mark.parametrize("seed", range(8))
def test_random_general_constraints(seed):
    rng = np.random.default_rng(seed)
    curve = wavy(int(rng.integers(5, 12)))
    n = 3 * curve.n_disks
    m = int(rng.integers(1, 6))
    dense = rng.normal(size=(m, n)) * (rng.uniform(size=(m, n)) < 0.3)
    dense[np.arange(m), rng.choice(n, m, replace=False)] += 3.0  # independent rows
    constraints = [LinearConstraint(dense[:2], rng.normal(size=min(m, 2)))]
    if m > 2:
        constraints.append(LinearConstraint(sp.csr_array(dense[2:]), rng.normal(size=m - 2)))
    if seed % 2:
        constraints.append(FixEnds())  # fixed values are substituted into the general rows
    try:
        red = reduce(constraints, curve)
    except ConstraintError:
        pytest.skip("random rows happened to depend on the fixed ends")
    check_reduction(red, constraints, curve)
    p = red.expand(rng.normal(size=red.free))
    np.testing.assert_allclose(red.expand(red.project(p)), p, atol=1e-10)


@settings(max_examples=60, deadline=None)
@given(
    curve=valid_curves(max_extra=5),
    fractions=st.lists(st.floats(0.02, 0.98), min_size=1, max_size=3),
    radii=st.booleans(),
)
def test_reduce_fails_exactly_when_the_equations_are_dependent(curve, fractions, radii):
    lo, hi = curve.domain
    constraints = [FixEnds(), *(PinPoint(lo + f * (hi - lo)) for f in fractions)]
    if radii:
        constraints.append(ConstantRadii())
    A, _ = stacked_equations(constraints, curve)
    sv = np.linalg.svd(A, compute_uv=False)
    assume(not np.any((sv > 1e-9) & (sv < 1e-4)))  # keep clear of numerically borderline sets
    rank = int(np.sum(sv > 1e-9))
    if rank < A.shape[0]:
        with pytest.raises(ConstraintError, match="redundant constraint: #[1-9]"):
            reduce(constraints, curve)
    elif rank == A.shape[1]:
        with pytest.raises(ConstraintError, match="no free coordinate"):
            reduce(constraints, curve)
    else:
        red = reduce(constraints, curve)
        check_reduction(red, constraints, curve)
        np.testing.assert_allclose(red.expand(red.project(curve.p)), curve.p, atol=1e-10)


def test_random_rows_over_fixed_coordinates_do_not_skip():
    # Guard for the skip above: a general row touching only free coordinates always reduces.
    curve = wavy(6)
    row = np.zeros((1, 18))
    row[0, [4, 7, 8]] = [1.0, -2.0, 0.5]
    red = reduce([FixEnds(), LinearConstraint(row, [0.3])], curve)
    check_reduction(red, [FixEnds(), LinearConstraint(row, [0.3])], curve)


@pytest.mark.parametrize(
    "constraints",
    [
        [FixEnds()],
        [FixEnds("xyr")],
        [ConstantRadii()],
        [FixEnds("xyr"), ConstantRadii()],
        [FixDisks([3], "x"), FixMiddle("xyr")],
    ],
    ids=repr,
)
def test_coordinate_fixes_are_a_column_selection(constraints):
    curve = wavy(7)
    red = reduce(constraints, curve)
    G = red.G.toarray()
    assert red.is_selection
    assert set(np.unique(G)) <= {0.0, 1.0}
    assert np.all(G.sum(axis=0) == 1)
    assert np.all(G.sum(axis=1) <= 1)
    np.testing.assert_array_equal(G, np.eye(21)[:, red.free_indices])
    np.testing.assert_array_equal(np.sort(np.r_[red.free_indices, red.fixed_indices]), range(21))
    np.testing.assert_array_equal(red.q0[red.fixed_indices], curve.p[red.fixed_indices])
    np.testing.assert_array_equal(red.q0[red.free_indices], 0.0)
    np.testing.assert_array_equal(red.project(curve.p), curve.p[red.free_indices])


def test_which_coordinates_the_helpers_fix():
    curve = wavy(7)
    assert reduce(FixEnds(), curve).fixed_indices.tolist() == [0, 1, 18, 19]
    assert reduce(FixEnds("r"), curve).fixed_indices.tolist() == [2, 20]
    assert reduce(ConstantRadii(), curve).fixed_indices.tolist() == list(range(2, 21, 3))
    assert reduce(FixMiddle(), curve).fixed_indices.tolist() == [9, 10]
    assert reduce(FixDisks(-1, "y"), curve).fixed_indices.tolist() == [19]
    red = reduce(FixDisks([0, 2], "xr", values=[[5.0, 0.3], [6.0, 0.4]]), curve)
    assert red.fixed_indices.tolist() == [0, 2, 6, 8]
    np.testing.assert_array_equal(red.q0[red.fixed_indices], [5.0, 0.3, 6.0, 0.4])


@pytest.mark.parametrize("coords", ["xy", "xyr", "r"])
def test_fix_middle_for_even_n_holds_the_middle_of_the_domain(coords):
    curve = wavy(8)
    red = reduce(FixMiddle(coords), curve)
    assert not red.is_selection and red.free == 24 - len(coords)
    lo, hi = curve.domain
    mid = 0.5 * (lo + hi)
    rng = np.random.default_rng(1)
    moved = curve.with_p(red.expand(red.project(curve.p) + 0.01 * rng.normal(size=red.free)))
    assert not np.allclose(moved.p, curve.p)
    if "x" in coords:
        np.testing.assert_allclose(moved.skeleton(mid), curve.skeleton(mid), atol=1e-13)
    if "r" in coords:
        np.testing.assert_allclose(moved.radius(mid), curve.radius(mid), atol=1e-13)
    else:
        assert abs(moved.radius(mid) - curve.radius(mid)) > 1e-6


def test_pin_point_holds_the_skeleton_point():
    curve = wavy(10)
    for u0, position in [(0.0, None), (0.43, None), (0.43, [4.0, 2.0]), (1.0, [9.0, -1.0])]:
        red = reduce(PinPoint(u0, position), curve)
        target = curve.skeleton(u0) if position is None else position
        rng = np.random.default_rng(2)
        for _ in range(3):
            p = red.expand(rng.normal(size=red.free))
            disks = p.reshape(-1, 3)
            first, ders = curve.basis(u0, 0)
            point = ders[0] @ disks[first : first + 4, :2]
            np.testing.assert_allclose(point, target, atol=1e-12)


def test_pin_point_at_an_end_is_equivalent_to_fixing_the_end_disk():
    curve = wavy(7)
    pin = reduce(PinPoint(1.0), curve)
    fix = reduce(FixDisks([-1], "xy"), curve)
    assert pin.free == fix.free
    np.testing.assert_allclose(fix.A.toarray() @ pin.G.toarray(), 0.0, atol=1e-15)
    np.testing.assert_allclose(pin.q0[18:20], curve.p[18:20])


@pytest.mark.parametrize("n_pins", [1, 25])
def test_pin_points_keep_g_sparse_and_banded(n_pins):
    n_disks, degree = 200, 3
    curve = wavy(n_disks, degree)
    pins = [PinPoint(u) for u in np.linspace(0.013, 0.987, n_pins)]
    red = reduce(pins + [FixEnds()], curve)
    n = 3 * n_disks
    assert red.G.shape == (n, n - 4 - 2 * n_pins)
    # Identity part plus at most 2 (degree + 1) - 1 entries per eliminated coordinate.
    assert red.G.nnz <= red.free + 2 * n_pins * (2 * (degree + 1) - 1)
    G = red.G.toarray()
    rows, cols = np.nonzero(G)
    band = np.abs(rows - red.free_indices[cols])
    assert band.max() <= 3 * (degree + 1)
    check_reduction(red, pins + [FixEnds()], curve)


def test_matrices_reduced_by_coordinate_fixes_are_submatrices():
    curve = wavy(9)
    n = 27
    rng = np.random.default_rng(3)
    bands = [rng.uniform(0.1, 0.3, n - k) for k in (1, 2, 3)]
    M = sp.diags([4.0 + rng.uniform(size=n), *bands, *bands], [0, 1, 2, 3, -1, -2, -3])
    assert np.all(np.linalg.eigvalsh(M.toarray()) > 0)
    for constraints in ([FixEnds()], [FixEnds("xyr"), ConstantRadii()], [FixMiddle("xyr")]):
        red = reduce(constraints, curve)
        keep = np.setdiff1d(np.arange(n), red.fixed_indices)
        expected = M.toarray()[np.ix_(keep, keep)]
        np.testing.assert_array_equal((red.G.T @ M @ red.G).toarray(), expected)
        np.testing.assert_array_equal(red.reduce_matrix(M).toarray(), expected)
        f = rng.normal(size=n)
        np.testing.assert_array_equal(red.reduce_vector(f), f[keep])


def test_project_is_least_squares_for_infeasible_p():
    curve = wavy(8)
    red = reduce([FixEnds(), PinPoint(0.5, [3.0, 0.0])], curve)
    p = np.random.default_rng(4).normal(size=24)
    q = red.project(p)
    np.testing.assert_allclose(red.G.T @ (red.expand(q) - p), 0.0, atol=1e-12)
    v = red.expand_velocity(np.arange(red.free, dtype=float))
    np.testing.assert_allclose(red.project_velocity(v), np.arange(red.free), atol=1e-12)
    np.testing.assert_allclose(red.A @ v, 0.0, atol=1e-12)


def test_no_constraints_and_single_constraint():
    curve = wavy(5)
    red = reduce([], curve)
    np.testing.assert_array_equal(red.G.toarray(), np.eye(15))
    np.testing.assert_array_equal(red.q0, 0.0)
    assert red.free == 15 and red.n == 15 and red.A.shape == (0, 15)
    assert reduce(FixEnds(), curve).free == 11


def test_overlapping_coordinate_fixes_with_equal_values_are_merged():
    curve = wavy(7)
    red = reduce([FixEnds("xyr"), ConstantRadii(), FixDisks([0, 1])], curve)
    assert red.fixed_indices.tolist() == sorted({0, 1, 2, 18, 19, 20, 3, 4, *range(2, 21, 3)})
    assert red.free == 21 - red.fixed_indices.size


def test_badly_scaled_constraints_are_handled_relatively():
    curve = wavy(6)
    rows = np.zeros((2, 18))
    rows[0, [3, 4]] = [1e6, 2e6]
    rows[1, [3, 7]] = [1e-6, 1e-6]
    constraints = [LinearConstraint(rows[:1], [1e6]), LinearConstraint(rows[1:], [3e-6])]
    check_reduction(reduce(constraints, curve), constraints, curve)
    with pytest.raises(ConstraintError, match=r"redundant.*#1"):
        reduce([LinearConstraint(rows[:1]), LinearConstraint(rows[:1] * 1e-9)], curve)


# -- errors -------------------------------------------------------------------------------


def _lc(row_entries, b=0.0, n=21, name=None):
    row = np.zeros((1, n))
    for j, v in row_entries.items():
        row[0, j] = v
    return LinearConstraint(row, [b], name=name)


ERRORS = [
    ([FixEnds(), FixEnds()], r"redundant constraint: #1 FixEnds.*already fixed by #0 FixEnds"),
    ([FixDisks([0]), FixDisks([0])], r"redundant constraint: #1 FixDisks\(\[0\].*#0 FixDisks"),
    ([FixDisks([0]), PinPoint(0.0)], r"redundant constraint: #1 PinPoint\(0.0\).*#0 FixDisks"),
    (
        [FixDisks([0]), PinPoint(0.0, position=[7.0, 7.0])],
        r"contradictory constraints: #1 PinPoint\(0.0, position=\[7.0, 7.0\]\).*#0 FixDisks",
    ),
    (
        [PinPoint(0.4), PinPoint(0.4, position=[1.0, 1.0])],
        r"contradictory constraints: #1 PinPoint.*#0 PinPoint",
    ),
    ([PinPoint(0.4), PinPoint(0.4)], r"redundant constraint: #1 PinPoint.*#0 PinPoint"),
    (
        [_lc({3: 1.0, 5: 2.0}, 1.0, name="a"), _lc({3: 1.0, 5: 2.0}, 2.0, name="b")],
        r"contradictory constraints: #1 LinearConstraint\('b'\).*#0 LinearConstraint\('a'\)",
    ),
    (
        [
            _lc({3: 1.0, 4: 2.0}, 1.0, name="a"),
            FixEnds(),
            _lc({4: 1.0, 7: -1.0}, 0.5, name="b"),
            _lc({3: 1.0, 4: 4.0, 7: -2.0}, 2.0, name="a+2b"),
        ],
        r"redundant constraint: #3 LinearConstraint\('a\+2b'\).*implied by "
        r"#0 LinearConstraint\('a'\), #2 LinearConstraint\('b'\)",
    ),
    (
        [FixEnds(), _lc({0: 1.0, 1: 1.0}, 5.0, name="on fixed")],
        r"contradictory constraints: #1 LinearConstraint\('on fixed'\).*#0 FixEnds",
    ),
    (
        [LinearConstraint(np.array([[1.0, 2.0] + [0.0] * 19, [2.0, 4.0] + [0.0] * 19]))],
        r"redundant constraint: #0 LinearConstraint\(m=2\) \(equation 1\).*own equations \[0\]",
    ),
    ([LinearConstraint(np.zeros((1, 21)), [1.0])], r"contradictory.*#0 LinearConstraint"),
    ([LinearConstraint(np.zeros((1, 21)))], r"redundant.*0 = 0"),
    (
        [FixDisks([0], "x", values=[[1.5]]), FixEnds()],
        r"contradictory constraints: #1 FixEnds.*fixes x0 = 0.*#0 FixDisks.*at 1.5",
    ),
    ([FixDisks(range(7))], r"no free coordinate: #0 FixDisks"),
    ([ConstantRadii(), FixDisks(range(7), "xy")], r"no free coordinate: #0 ConstantRadii"),
    ([LinearConstraint(np.eye(21))], r"no free coordinate"),
    ([FixDisks([7])], r"disk index 7 is out of range for a curve of 7 disks"),
    ([FixDisks([-8])], r"disk index -8 is out of range"),
    ([FixDisks([1, 1])], r"repeat a disk"),
    ([FixDisks([0.5])], r"must be integers"),
    ([PinPoint(1.5)], r"PinPoint\(1.5\).*domain"),
    ([LinearConstraint(np.ones((2, 20)))], r"20 columns but the curve has 3N = 21"),
    ([FixEnds(), "ends"], r"#1 is not a Constraint"),
]


@pytest.mark.parametrize("constraints, message", ERRORS, ids=lambda x: None)
def test_errors_name_the_constraints(constraints, message):
    with pytest.raises(ConstraintError, match=message):
        reduce(constraints, wavy(7))


@pytest.mark.parametrize(
    "make, message",
    [
        (lambda: FixEnds("xz"), r"unknown coordinate"),
        (lambda: FixEnds("xx"), r"repeats a coordinate"),
        (lambda: FixDisks([0], ""), r"non-empty"),
        (lambda: FixDisks([0, 1], "xy", values=[1.0, 2.0]), r"shape \(2, 2\)"),
        (lambda: FixDisks([0], "x", values=[[np.nan]]), r"finite"),
        (lambda: PinPoint(np.nan), r"finite"),
        (lambda: PinPoint("left"), r"number"),
        (lambda: PinPoint(0.5, position=[1.0]), r"shape \(2,\)"),
        (lambda: PinPoint(0.5, position=[1.0, np.inf]), r"finite"),
        (lambda: LinearConstraint(np.ones((2, 6)), [1.0]), r"b must have shape \(2,\)"),
        (lambda: LinearConstraint(np.full((1, 6), np.nan)), r"finite"),
        (lambda: LinearConstraint(np.ones((2, 3, 4))), r"2-D"),
        (lambda: LinearConstraint(np.ones((0, 6))), r"no rows"),
    ],
)
def test_bad_constraint_arguments(make, message):
    with pytest.raises(ConstraintError, match=message):
        make()


def test_a_custom_constraint_with_wrong_shapes_is_rejected():
    class Bad(Constraint):
        def equations(self, curve):
            return sp.csr_array(np.ones((2, 3 * curve.n_disks))), np.zeros(3)

        def __repr__(self):
            return "Bad()"

    with pytest.raises(ConstraintError, match=r"#0 Bad\(\) gives equations of shapes"):
        reduce([Bad()], wavy(5))


def test_constraint_error_is_a_value_error():
    with pytest.raises(ValueError):
        reduce([FixEnds(), FixEnds()], wavy(5))


def test_a_custom_coordinate_fix_out_of_range_is_rejected():
    class Outside(Constraint):
        def fixed(self, curve):
            return np.array([0, 3 * curve.n_disks]), np.zeros(2)

        def __repr__(self):
            return "Outside()"

    with pytest.raises(ConstraintError, match=r"#0 Outside\(\) fixes coordinate indices outside"):
        reduce([Outside()], wavy(5))


def _strand(seed: int, n: int = 7) -> DiskBSpline:
    rng = np.random.default_rng(seed)
    x = np.linspace(0.0, 3.0, n)
    return DiskBSpline(np.c_[x, 0.3 * rng.standard_normal(n), 0.1 + 0.05 * rng.random(n)])


def test_reduce_like_is_reduce_for_the_same_coordinate_fixes():
    from ddbsc.dynamics.constraints import ConstantRadii, FixDisks, reduce_like

    fixes = (FixDisks([0, 1], "xy"), ConstantRadii(), FixDisks([6], "y"))
    first = reduce(fixes, _strand(0))
    for seed in (1, 2):
        curve = _strand(seed)
        fast, plain = reduce_like(first, curve), reduce(fixes, curve)
        assert fast is not None
        for name in ("q0", "b", "free_indices", "fixed_indices", "pivot_indices"):
            np.testing.assert_array_equal(getattr(fast, name), getattr(plain, name), err_msg=name)
        assert (fast.G != plain.G).nnz == 0 and (fast.A != plain.A).nnz == 0
        p = curve.p + 0.01
        np.testing.assert_array_equal(fast.residual(p), plain.residual(p))


def test_reduce_like_declines_what_it_cannot_copy():
    from ddbsc.dynamics.constraints import FixDisks, FixEnds, PinPoint, RigidPath, reduce_like

    curve, other = _strand(0), _strand(1)
    assert reduce_like(reduce([FixEnds(), PinPoint(0.5)], curve), other) is None  # general
    overlapping = [FixEnds(), FixDisks([0, 1], "x")]  # reduce merges the shared fix
    assert reduce_like(reduce(overlapping, curve), other) is None
    driven = [FixDisks([0], "xy", path=RigidPath([0.0, 1.0], x=[0.0, 1.0]))]
    assert reduce_like(reduce(driven, curve), other) is None
    assert reduce_like(reduce([FixEnds()], curve), _strand(1, n=9)) is None  # other size
