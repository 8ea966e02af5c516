"""The Gauss assembly (``Grid.gauss``) and its second-order jets (``ddbsc.assembly.integrands``).

* the jet arithmetic of ``ddbsc.assembly.integrands`` against sympy's exact derivatives and
  against complex-step and central differences, on random expressions of ``+ - * / **2 sqrt``;
* ``AssemblyPlan.exact_coefficients`` against central differences of
  ``curve.jacobian_coefficients`` at shifted ``(u, v)``;
* the engine's Gauss ``M, D, K`` and distributed force, by both kernels (numpy and, where
  numba is installed, the compiled one), against ``fem_reference`` at the same rule
  (``order = 2 q - 1, refine = 0, v_elements = 1`` is the q-point Gauss rule);
* identities (symmetry, PSD, ``U = 1/2 p^T K p``, translations, rotations, scaling),
  convergence in q, batches and chunks, the envelope check and the argument checks.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
import sympy as sp
from conftest import valid_curves
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from reference import rel

import fem_reference as fr
from ddbsc import DiskBSpline, Gravity, Material, Simulation, assemble
from ddbsc.assembly import (
    GAUSS_U,
    GAUSS_V,
    MAX_GAUSS,
    Assembly,
    AssemblyPlan,
    GaussGrid,
    Grid,
    default_grid,
    finite_difference_grid,
)
from ddbsc.assembly.backends import numba_gauss as kernels
from ddbsc.assembly.integrands import INDEX
from ddbsc.errors import CurveError, ParameterError
from ddbsc.geometry import jets as J
from ddbsc.geometry.curve import jacobian_coefficients
from ddbsc.geometry.jets import COMPONENTS
from ddbsc.geometry.validity import StateCheck

SETTINGS = settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow])

#: (a, b) derivative orders in (u, v), in the storage order of a jet.
ORDERS = sorted(((a, b) for a in range(3) for b in range(3) if a + b <= 2), key=lambda k: INDEX[k])

#: The kernels of a Gauss plan; the compiled one only where numba is installed.
KERNELS = [
    "numpy",
    pytest.param("numba", marks=pytest.mark.skipif(not kernels.AVAILABLE, reason="no numba")),
]


def gauss_assembly(curve, material, q: int, nv: int | None = None, kernel: str = "numpy"):
    """Assembly of ``curve`` on ``Grid.gauss(knots, q, nv or q)`` by the given kernel."""
    plan = AssemblyPlan(curve, material, Grid.gauss(curve.knots, q, nv or q), kernel=kernel)
    assert plan.kernel == kernel
    return Assembly(plan, curve.p)


def frob(a, b) -> float:
    """Frobenius relative difference."""
    a = a.toarray() if hasattr(a, "toarray") else np.asarray(a)
    b = b.toarray() if hasattr(b, "toarray") else np.asarray(b)
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


# -- curves ------------------------------------------------------------------------------------
def wave(n: int = 6, degree: int = 3, knots=None) -> DiskBSpline:
    x = np.linspace(0.0, 5.0, n)
    return DiskBSpline(np.c_[x, 0.6 * np.sin(x), 0.3 + 0.05 * np.cos(x)], degree, knots)


def clamped(inner, degree: int, lo: float, hi: float) -> np.ndarray:
    """Clamped knots on [lo, hi] with the interior knots at fractions ``inner``."""
    inner = lo + (hi - lo) * np.asarray(inner, dtype=float)
    return np.concatenate([np.full(degree + 1, lo), inner, np.full(degree + 1, hi)])


def _curvy() -> DiskBSpline:
    """A cubic S-shaped curve with varying radius; |c''|/|c'| reaches about 40."""
    u = np.linspace(0.0, 1.0, 8)
    return DiskBSpline(np.c_[3 * u, 0.6 * np.sin(2.5 * np.pi * u), 0.15 + 0.08 * np.cos(3 * u)])


CURVES = {
    # degree 2, non-uniform knots
    "quadratic": DiskBSpline(
        [[0, 0, 0.1], [1, 1, 0.15], [2, 0.5, 0.2], [3, 1, 0.15], [4, 0, 0.1]],
        degree=2,
        knots=[0, 0, 0, 0.2, 0.7, 1, 1, 1],
    ),
    "cubic": wave(6, 3),
    "curvy": _curvy(),
    # a double interior knot, and a domain other than [0, 1]
    "repeated": wave(8, 3, clamped([0.25, 0.5, 0.5, 0.8], 3, -1.0, 2.0)),
    "quartic": wave(8, 4, clamped([0.15, 0.5, 0.6], 4, 2.0, 5.0)),
    "quintic": wave(9, 5, clamped([0.3, 0.45, 0.9], 5, 0.0, 0.5)),
    # max |r'|/|c'| = 0.67: v-integrand far from a polynomial
    "fat": DiskBSpline([[0, 0, 0.2], [1, 0.3, 0.5], [2, 0, 1.0], [3, 0.3, 0.3]]),
}


def test_fat_curve_is_fat_and_knots_are_as_intended():
    assert 0.6 < fr.envelope_ratio(CURVES["fat"]) < 0.75
    assert {c.degree for c in CURVES.values()} >= {2, 3, 4, 5}
    assert CURVES["repeated"].domain == (-1.0, 2.0)
    spans = np.diff(np.unique(CURVES["quartic"].knots))
    assert spans.max() > 2 * spans.min()  # really non-uniform


# == 1. jets ====================================================================================
#: Binary, unary and (scalar, operand) operations of the random expressions. Denominators and
#: sqrt arguments are kept >= 1/4, so every expression is smooth.
BINARY = ("add", "sub", "mul", "div")
UNARY = ("square", "sqrt")
SCALAR = ("radd", "rsub", "rmul", "rdiv", "divc", "subc")
POLY_BINARY = ("add", "sub", "mul")
POLY_UNARY = ("square",)
POLY_SCALAR = ("radd", "rsub", "rmul", "subc")


def evaluate(tree, x, y, sqrt):
    """Value of an expression tree for inputs ``x, y`` of any arithmetic type."""
    op = tree[0]
    if op == "x":
        return x
    if op == "y":
        return y
    if op == "c":
        return tree[1]
    if op in BINARY:
        a, b = evaluate(tree[1], x, y, sqrt), evaluate(tree[2], x, y, sqrt)
        if op == "add":
            return a + b
        if op == "sub":
            return a - b
        if op == "mul":
            return a * b
        return a / (b**2 + 0.5)
    if op in UNARY:
        a = evaluate(tree[1], x, y, sqrt)
        return a**2 if op == "square" else sqrt(a**2 + 0.25)
    c, a = tree[1], evaluate(tree[2], x, y, sqrt)
    return {
        "radd": lambda: c + a,
        "rsub": lambda: c - a,
        "rmul": lambda: c * a,
        "rdiv": lambda: c / (a**2 + 1.0),
        "divc": lambda: a / c,
        "subc": lambda: a - c,
    }[op]()


def has_variable(tree) -> bool:
    if tree[0] in ("x", "y"):
        return True
    return any(isinstance(t, tuple) and has_variable(t) for t in tree[1:])


def trees(polynomial: bool = False):
    binary, unary, scalar = (
        (POLY_BINARY, POLY_UNARY, POLY_SCALAR) if polynomial else (BINARY, UNARY, SCALAR)
    )
    constants = st.floats(0.5, 1.5)
    leaves = st.one_of(st.just(("x",)), st.just(("y",)), constants.map(lambda c: ("c", c)))

    def extend(kids):
        return st.one_of(
            st.tuples(st.sampled_from(binary), kids, kids),
            st.tuples(st.sampled_from(unary), kids),
            st.tuples(st.sampled_from(scalar), constants, kids),
        )

    return st.recursive(leaves, extend, max_leaves=7).filter(has_variable)


U, V = sp.symbols("u v")

#: Input functions of the random expressions, as sympy expressions in (u, v).
INPUTS = {
    "u-only": (0.3 + 0.8 * sp.sin(1.3 * U) + 0.2 * U**2, 0.5 * sp.exp(0.4 * U) - 0.3 * U),
    "v-only": (0.5 * sp.cos(0.9 * V) - 0.3 * V, 0.2 + 0.6 * V**2 - 0.1 * V**3),
    "separate": (0.3 + 0.8 * sp.sin(1.3 * U), 0.5 * sp.cos(0.9 * V) - 0.3 * V),
    "mixed": (
        0.4 * U * V + 0.3 * sp.exp(0.5 * U) * V**2 - 0.2 * sp.sin(U - V),
        0.3 + 0.8 * sp.sin(1.3 * U),
    ),
}
#: Polynomial inputs as functions of (u, v) of any arithmetic type (sympy symbols or Jets).
POLY_INPUTS = {
    "u-only": lambda u, v: (0.3 + 0.7 * u - 0.4 * u * u, -0.2 + 0.5 * u * u * u),
    "v-only": lambda u, v: (0.1 - 0.6 * v + 0.3 * v * v, 0.4 * v),
    "mixed": lambda u, v: (0.3 + 0.7 * u - 0.4 * u * v, 0.2 - 0.5 * v + 0.3 * u * v * v),
}


def sympy_derivatives(expr):
    """The six derivatives of ``expr`` (f, f_u, f_v, f_uu, f_uv, f_vv) as sympy expressions."""
    du, dv = sp.diff(expr, U), sp.diff(expr, V)
    return [expr, du, dv, sp.diff(du, U), sp.diff(du, V), sp.diff(dv, V)]


def values_at(exprs, u, v) -> list[np.ndarray]:
    """sympy expressions evaluated at points (u, v), each of shape u.shape (one lambdify)."""
    out = sp.lambdify((U, V), list(exprs), "numpy")(u, v)
    return [np.broadcast_to(np.asarray(x, dtype=float), u.shape) for x in out]


class Jet:
    """Operators over the jet functions of ``ddbsc.assembly.integrands`` (the code the
    kernels run), so that expression trees can be evaluated on jets."""

    __array_ufunc__ = None  # numpy defers to the reflected operators

    def __init__(self, *c):
        c = c + (0.0,) * (6 - len(c))
        self.c = tuple(np.asarray(x, dtype=float) for x in c)

    @staticmethod
    def lift(x):
        return x if isinstance(x, Jet) else Jet(x)

    def __getitem__(self, i):
        return self.c[i]

    def __add__(self, o):
        return Jet(*J.jet_add(self.c, Jet.lift(o).c))

    __radd__ = __add__

    def __neg__(self):
        return Jet(*J.jet_scale(self.c, -1.0))

    def __sub__(self, o):
        return self + (-Jet.lift(o))

    def __rsub__(self, o):
        return Jet.lift(o) + (-self)

    def __mul__(self, o):
        if not isinstance(o, Jet):
            return Jet(*J.jet_scale(self.c, o))
        return Jet(*J.jet_mul(self.c, o.c))

    __rmul__ = __mul__

    def __truediv__(self, o):
        if not isinstance(o, Jet):
            return self * (1.0 / o)
        return Jet(*J.jet_mul(self.c, J.jet_recip(o.c)))

    def __rtruediv__(self, o):
        return Jet(*J.jet_recip(self.c)) * o

    def __pow__(self, n):
        assert n == 2
        return self * self


def jet_sqrt(x):
    return Jet(*J.jet_sqrt(x.c)) if isinstance(x, Jet) else np.sqrt(x)


@functools.cache
def input_jet(case: str, which: int) -> Jet:
    """The Jet of input ``which`` of ``INPUTS[case]`` at POINTS."""
    u, v = POINTS
    values = values_at(sympy_derivatives(INPUTS[case][which]), u, v)
    return Jet(*values)


def numpy_function(expr):
    """``expr`` as a numpy function of (u, v) that also takes complex arrays."""
    f = sp.lambdify((U, V), expr, "numpy")
    return lambda u, v: np.broadcast_to(f(u, v), np.broadcast(u, v).shape)


POINTS = np.random.default_rng(7).uniform(-1.0, 1.0, (2, 9))


@SETTINGS
@given(tree=trees(), case=st.sampled_from(sorted(INPUTS)))
def test_jet_matches_sympy_derivatives(tree, case):
    u, v = POINTS
    xs, ys = INPUTS[case]
    jet = evaluate(tree, input_jet(case, 0), input_jet(case, 1), jet_sqrt)
    values = values_at(sympy_derivatives(evaluate(tree, xs, ys, sp.sqrt)), u, v)
    scale = max(np.abs(x).max() for x in values) + 1e-300
    for c, want in enumerate(values):
        got = np.broadcast_to(jet[c], u.shape)
        np.testing.assert_allclose(got, want, rtol=1e-11, atol=1e-12 * scale, err_msg=COMPONENTS[c])
    # The value is the expression evaluated on plain arrays.
    xv, yv = (numpy_function(e)(u, v) for e in (xs, ys))
    np.testing.assert_allclose(jet[0], evaluate(tree, xv, yv, np.sqrt), rtol=1e-13)


def _d4(func, x, h):
    """Fourth-order central first difference."""
    return (-func(x + 2 * h) + 8 * func(x + h) - 8 * func(x - h) + func(x - 2 * h)) / (12 * h)


@SETTINGS
@given(tree=trees(), case=st.sampled_from(sorted(INPUTS)))
def test_jet_matches_complex_step_and_central_differences(tree, case):
    """First derivatives by the complex step, second ones by central differences of those."""
    u, v = POINTS
    xs, ys = INPUTS[case]
    fx, fy = numpy_function(xs), numpy_function(ys)

    def f(uu, vv):
        return evaluate(tree, fx(uu, vv), fy(uu, vv), np.sqrt)

    step = 1e-30

    def cs_u(uu, vv):
        return f(uu + 1j * step, vv).imag / step

    def cs_v(uu, vv):
        return f(uu, vv + 1j * step).imag / step

    h = 1e-3
    want = [
        f(u, v),
        cs_u(u, v),
        cs_v(u, v),
        _d4(lambda x: cs_u(x, v), u, h),
        _d4(lambda y: cs_u(u, y), v, h),
        _d4(lambda y: cs_v(u, y), v, h),
    ]
    jet = evaluate(tree, input_jet(case, 0), input_jet(case, 1), jet_sqrt)
    scale = max(np.abs(np.real(w)).max() for w in want) + 1e-300
    for c, w in enumerate(want):
        got = np.broadcast_to(jet[c], u.shape)
        tol = 1e-12 if c < 3 else 1e-7  # complex step is exact; differences are not
        np.testing.assert_allclose(
            got, np.real(w), rtol=tol, atol=tol * scale, err_msg=COMPONENTS[c]
        )
    # the mixed derivative the other way round
    np.testing.assert_allclose(
        jet[INDEX[1, 1]] * np.ones(u.shape), _d4(lambda x: cs_v(x, v), u, h), atol=1e-7 * scale
    )


@SETTINGS
@given(tree=trees(polynomial=True), case=st.sampled_from(sorted(POLY_INPUTS)))
def test_jet_is_exact_for_polynomials_built_from_coordinate_jets(tree, case):
    """Inputs built from the jets of the coordinates u = Jet(u, 1.0), v = Jet(v, 0, 1.0)."""
    u, v = POINTS
    uj, vj = Jet(u, 1.0), Jet(v, 0, 1.0)
    xs, ys = POLY_INPUTS[case](U, V)
    xj, yj = POLY_INPUTS[case](uj, vj)
    jet = evaluate(tree, xj, yj, jet_sqrt)
    values = values_at(sympy_derivatives(evaluate(tree, xs, ys, sp.sqrt)), u, v)
    scale = max(np.abs(x).max() for x in values) + 1e-300
    for c, want in enumerate(values):
        got = np.broadcast_to(jet[c], u.shape)
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12 * scale, err_msg=COMPONENTS[c])


def test_jet_rules_by_hand():
    # the storage order that sympy_derivatives and the tests above assume
    assert ORDERS == [(0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2)]
    assert COMPONENTS == ("f", "u", "v", "uu", "uv", "vv")
    x = np.array([0.5, 1.0, 2.0])
    a = (x, 1.0, 0.0, 0.5, 0.0, 0.0)  # u-only
    b = (x + 1, 0.0, 2.0, 0.0, 0.0, -1.0)  # v-only
    prod = J.jet_mul(a, b)
    np.testing.assert_allclose(prod[INDEX[1, 1]], 1.0 * 2.0)  # a_u b_v
    np.testing.assert_allclose(prod[INDEX[2, 0]], 0.5 * (x + 1))
    np.testing.assert_allclose(prod[INDEX[0, 2]], -x)
    for c in range(6):  # the u-only product skips the v terms of its second factor
        np.testing.assert_array_equal(J.jet_mul_u(b, a)[c], J.jet_mul(b, a)[c])
    inv = J.jet_recip(a)
    np.testing.assert_allclose(inv[0], 1 / x)
    np.testing.assert_allclose(inv[1], -1 / x**2)
    np.testing.assert_allclose(inv[3], 2 / x**3 - 0.5 / x**2)
    root = J.jet_sqrt(a)
    np.testing.assert_allclose(root[1], 0.5 / np.sqrt(x))
    np.testing.assert_allclose(root[3], -0.25 * x**-1.5 + 0.25 / np.sqrt(x))
    assert all(not np.any(root[i]) for i in (2, 4, 5)) and all(
        not np.any(inv[i]) for i in (2, 4, 5)
    )
    np.testing.assert_allclose(J.one_minus(a)[0], 1 - x)


# == 2. exact coefficients ======================================================================
def _shifted_coefficients(curve, u, v, du=0.0, dv=0.0):
    """``jacobian_coefficients`` at (u + du, v + dv), each (nu, nv, 2, 3)."""
    uu = u + du
    dc = curve.skeleton(uu, 1)[:, None, :]
    r, dr = curve.radius(uu, 0)[:, None], curve.radius(uu, 1)[:, None]
    return jacobian_coefficients(dc, r, dr, (v + dv)[None, :])


@pytest.mark.parametrize("name", sorted(CURVES))
@pytest.mark.parametrize(("q", "nv"), [(3, 4), (5, 3)])
def test_exact_coefficients_are_derivatives_of_jacobian_coefficients(name, q, nv):
    curve = CURVES[name]
    plan = AssemblyPlan(curve, Material(), Grid.gauss(curve.knots, q, nv))
    u, v = plan.grid.u, plan.grid.v
    a0, a1 = plan.exact_coefficients(curve.p)
    assert a0.shape == a1.shape == (6, 1, u.size, v.size, 2, 3)
    hu = 2e-3 * np.diff(np.unique(curve.knots)).min()
    hv = 2e-3

    def coef(du, dv):
        return np.stack(_shifted_coefficients(curve, u, v, du, dv))  # (2, nu, nv, 2, 3)

    def d1(f, h):
        return (-f(2 * h) + 8 * f(h) - 8 * f(-h) + f(-2 * h)) / (12 * h)

    def d2(f, h):
        return (-f(2 * h) + 16 * f(h) - 30 * f(0.0) + 16 * f(-h) - f(-2 * h)) / (12 * h**2)

    fd = {
        (0, 0): coef(0.0, 0.0),
        (1, 0): d1(lambda h: coef(h, 0.0), hu),
        (0, 1): d1(lambda h: coef(0.0, h), hv),
        (2, 0): d2(lambda h: coef(h, 0.0), hu),
        (1, 1): d1(lambda h: d1(lambda k: coef(h, k), hv), hu),
        (0, 2): d2(lambda h: coef(0.0, h), hv),
    }
    exact = np.stack([a0[:, 0], a1[:, 0]], axis=1)  # (6, 2, nu, nv, 2, 3)
    np.testing.assert_allclose(exact[0], fd[(0, 0)], rtol=0, atol=1e-14 * np.abs(fd[(0, 0)]).max())
    np.testing.assert_allclose(exact[0], np.stack(plan.coefficients(curve.p))[:, 0], atol=1e-14)
    for order, want in fd.items():
        got = exact[INDEX[order]]
        for k, label in enumerate(("A0", "A1")):
            scale = np.abs(got[k]).max()
            if order != (0, 0) and k == 0:
                # A0's x, y columns are the identity: no derivatives at all
                assert not got[k][..., :2].any()
            assert scale > 0, (order, label)
            np.testing.assert_allclose(
                got[k], want[k], rtol=0, atol=1e-7 * scale, err_msg=f"{label} {order} {name}"
            )
    # and the complex step in v gives the first v-derivatives to round-off
    step = 1e-30
    dc = curve.skeleton(u, 1)[:, None, :]
    r, dr = curve.radius(u, 0)[:, None], curve.radius(u, 1)[:, None]
    cs = jacobian_coefficients(dc, r, dr, v[None, :] + 1j * step)
    for k in range(2):
        want = cs[k].imag / step
        got = exact[INDEX[0, 1], k]
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * np.abs(want).max())


def test_exact_coefficients_of_a_batch_are_per_strand():
    curves = [CURVES["cubic"], wave(6, 3).with_p(CURVES["cubic"].p * 1.3 + 0.1)]
    grid = Grid.gauss(curves[0].knots, 4, 3)
    plan = AssemblyPlan(curves[0], Material(), grid, strands=2)
    a0, a1 = plan.exact_coefficients(np.concatenate([c.p for c in curves]))
    for s, c in enumerate(curves):
        b0, b1 = AssemblyPlan(c, Material(), grid).exact_coefficients(c.p)
        np.testing.assert_array_equal(a0[:, s], b0[:, 0])
        np.testing.assert_array_equal(a1[:, s], b1[:, 0])


# == 3. engine Gauss matrices == fem_reference at the same rule =================================
def _dens(a: float, b: float):
    return lambda u, v: 1.0 + 0.4 * np.sin(a * u + b) * (1.0 + 0.5 * v) + 0.3 * v**2


MATERIALS = {
    "all terms": Material(mu=1.3, gamma=0.4, alpha=(1.0, 2.0), beta=(0.1, 0.2, 0.3)),
    "alpha11": Material(mu=1.0, alpha=(1.0, 0.0)),
    "alpha22": Material(mu=1.0, alpha=(0.0, 1.0)),
    "beta11": Material(mu=1.0, beta=(1.0, 0.0, 0.0)),
    "beta12": Material(mu=1.0, beta=(0.0, 1.0, 0.0)),
    "beta22": Material(mu=1.0, beta=(0.0, 0.0, 1.0)),
    "callable": Material(
        mu=_dens(3.0, 0.2),
        gamma=_dens(1.0, 1.0),
        alpha=(_dens(2.0, 0.5), 0.7),
        beta=(_dens(5.0, 0.1), 0.2, _dens(0.5, 2.0)),
    ),
    # D is not a multiple of M: a callable gamma, and a massless damped strand
    "damping": Material(mu=2.0, gamma=_dens(4.0, 0.3), alpha=1.0),
    "massless": Material(mu=0.0, gamma=0.7, alpha=(0.0, 1.0), beta=0.1),
}


SINGLE_TERMS = ("alpha11", "alpha22", "beta11", "beta12", "beta22")


@functools.cache
def same_rule_reference(name: str, material: str, q: int):
    """fem_reference at the q-point Gauss rule (shared by both kernels' tests)."""
    return fr.assemble(CURVES[name], MATERIALS[material], order=2 * q - 1, refine=0, v_elements=1)


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("material", sorted(MATERIALS))
@pytest.mark.parametrize("name", sorted(CURVES))
def test_gauss_matrices_match_fem_reference_at_the_same_rule(name, material, kernel):
    curve = CURVES[name]
    qs = {"all terms": (2, 3, 4, 5, 7), **dict.fromkeys(SINGLE_TERMS, (3,))}.get(material, (2, 4))
    for q in qs:
        engine = gauss_assembly(curve, MATERIALS[material], q, kernel=kernel)
        reference = same_rule_reference(name, material, q)
        assert engine.grid.shape == (q * (np.unique(curve.knots).size - 1), q)
        for key in "MDK":
            a, b = getattr(engine, key), getattr(reference, key)
            assert rel(a, b) <= 1e-12, (key, q, rel(a, b))
        if material in SINGLE_TERMS:
            assert set(reference.K_terms) == {material}
            assert np.abs(engine.K.toarray()).max() > 0


def test_the_comparison_sees_a_different_rule():
    """q points against the reference's q + 1 differ by far more than the tolerance."""
    curve = CURVES["cubic"]
    material = MATERIALS["all terms"]
    engine = assemble(curve, material, Grid.gauss(curve.knots, 3, 3))
    other = fr.assemble(curve, material, order=7, refine=0, v_elements=1)
    assert rel(engine.K, other.K) > 1e-6 and rel(engine.M, other.M) > 1e-6


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("name", sorted(CURVES))
@pytest.mark.parametrize("q", [2, 4, 6])
def test_gauss_distributed_force_matches_fem_reference(name, q, kernel):
    curve = CURVES[name]
    asm = gauss_assembly(curve, Material(mu=1.0), q, kernel=kernel)
    rule = dict(order=2 * q - 1, refine=0, v_elements=1)
    f = np.array([0.7, -2.0])
    want = fr.distributed_force(curve, f, **rule)
    np.testing.assert_allclose(
        asm.distributed_force(f), want, rtol=0, atol=1e-13 * np.abs(want).max()
    )

    def field(u, v):
        return np.stack([np.sin(3 * u) * v + 0.2, np.cos(u) + u * v**2], axis=-1)

    want = fr.distributed_force(curve, field, **rule)
    got = asm.distributed_force(lambda u, v, t: field(u, v) * t, 2.0)
    np.testing.assert_allclose(got, 2.0 * want, rtol=0, atol=1e-13 * np.abs(want).max())


@SETTINGS
@given(curve=valid_curves(degrees=(2, 3, 4, 5), max_extra=4), q=st.integers(2, 6))
def test_random_curves_match_fem_reference_at_the_same_rule(curve, q):
    """Random valid curves: non-uniform knots, repeated knots, domains other than [0, 1]."""
    material = MATERIALS["callable"]
    reference = fr.assemble(curve, material, order=2 * q - 1, refine=0, v_elements=1)
    for kernel in ("numpy", "numba") if kernels.AVAILABLE else ("numpy",):
        engine = gauss_assembly(curve, material, q, kernel=kernel)
        for key in "MDK":
            assert rel(getattr(engine, key), getattr(reference, key)) <= 1e-12, (kernel, key)


@pytest.mark.skipif(not kernels.AVAILABLE, reason="no numba")
@SETTINGS
@given(
    curve=valid_curves(degrees=(2, 3, 4, 5), max_extra=4),
    q=st.integers(2, 6),
    nv=st.integers(2, 5),
    seed=st.integers(0, 2**31),
)
def test_compiled_kernel_equals_numpy_kernel(curve, q, nv, seed):
    """M, D, K, the coefficients, forces and the inertia term of the two Gauss kernels."""
    grid = Grid.gauss(curve.knots, q, nv)
    material = MATERIALS["callable"] if seed % 2 else MATERIALS["damping"]
    fast, slow = (
        Assembly(AssemblyPlan(curve, material, grid, kernel=k), curve.p) for k in ("numba", "numpy")
    )
    for key in "MDK":
        assert rel(getattr(fast, key), getattr(slow, key)) <= 1e-13, key
    rng = np.random.default_rng(seed)
    pdot = rng.normal(size=curve.p.size)
    values = rng.normal(size=grid.shape + (2,))

    def field(u, v, t):
        return np.stack([np.sin(u) * v, t + u**2], axis=-1)

    for what in ("inertia", "constant force", "field force", "mass projection", "point force"):
        got, want = (
            {
                "inertia": lambda a: a.inertia(pdot),
                "constant force": lambda a: a.distributed_force([0.3, -1.0]),
                "field force": lambda a: a.distributed_force(field, 0.4),
                "mass projection": lambda a: a.mass_projection(values),
                "point force": lambda a: a.point_force(curve.domain[0] + 0.3, -0.4, [1.0, 2.0]),
            }[what](a)
            for a in (fast, slow)
        )
        assert got.shape == want.shape == curve.p.shape, what
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12 * np.abs(want).max(), err_msg=what)


# == 4. identities ==============================================================================
ALL = MATERIALS["all terms"]


def _grids(curve):
    return {
        "gauss": (default_grid(curve), "numpy"),
        "gauss numba": (default_grid(curve), "numba"),
        "gauss 7x5": (Grid.gauss(curve.knots, 7, 5), "numpy"),
        "fd": (finite_difference_grid(curve), "auto"),
        "uniform": (Grid.uniform(curve.domain, 41, 11), "auto"),
    }


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("name", sorted(CURVES))
def test_gauss_matrices_symmetric_positive_semidefinite(name, kernel):
    curve = CURVES[name]
    asm = gauss_assembly(curve, MATERIALS["callable"], GAUSS_U, GAUSS_V, kernel)
    assert asm.grid.exact
    for key in "MDK":
        a = getattr(asm, key).toarray()
        scale = np.abs(a).max()
        assert scale > 0
        assert np.abs(a - a.T).max() <= 1e-14 * scale, key
        lam = np.linalg.eigvalsh(a)
        assert lam.min() >= -1e-12 * lam.max(), (key, lam.min(), lam.max())
    # 4 x 4 points per span are enough for M to be positive definite
    lam = np.linalg.eigvalsh(asm.M.toarray())
    assert lam.min() > 1e-10 * lam.max()


@functools.cache
def same_rule_energy(name: str, material: str, q: int) -> float:
    return fr.energy(CURVES[name], MATERIALS[material], order=2 * q - 1, refine=0, v_elements=1)


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("name", sorted(CURVES))
@pytest.mark.parametrize("q", [2, 5])
def test_potential_energy_equals_fem_energy_of_s(name, q, kernel):
    """``1/2 p^T K p`` is the energy integrated from ``s_u, s_v, ...`` themselves (no J)."""
    curve = CURVES[name]
    for material in ("all terms", "callable"):
        asm = gauss_assembly(curve, MATERIALS[material], q, kernel=kernel)
        direct = same_rule_energy(name, material, q)
        assert asm.potential_energy() == pytest.approx(direct, rel=1e-12)


@pytest.mark.parametrize("name", sorted(CURVES))
@pytest.mark.parametrize(
    "grid",
    [
        "gauss",
        pytest.param(
            "gauss numba", marks=pytest.mark.skipif(not kernels.AVAILABLE, reason="no numba")
        ),
        "gauss 7x5",
        "fd",
        "uniform",
    ],
)
def test_stiffness_annihilates_translations(name, grid):
    """``J t = e_x`` for ``t = [1, 0, 0] * N`` at every (u, v): its derivatives vanish."""
    curve = CURVES[name]
    grid, kernel = _grids(curve)[grid]
    asm = Assembly(AssemblyPlan(curve, ALL, grid, kernel=kernel), curve.p)
    k = asm.K.toarray()
    for t in (np.tile([1.0, 0.0, 0.0], curve.n_disks), np.tile([0.0, 1.0, 0.0], curve.n_disks)):
        assert np.abs(k @ t).max() <= 1e-12 * np.abs(k).max() * curve.n_disks
        # ... and M t is the mass projection of the unit field, i.e. int mu J^T e
        e = t[:2]
        want = asm.mass_projection(np.broadcast_to(e, asm.grid.shape + (2,)))
        np.testing.assert_allclose(asm.M @ t, want, rtol=0, atol=1e-12 * np.abs(want).max())
        np.testing.assert_allclose(
            asm.M @ t, 1.3 * asm.distributed_force(e), rtol=0, atol=1e-12 * np.abs(want).max()
        )
    # the radius direction is not a rigid motion: K sees it
    assert np.abs(k @ np.tile([0.0, 0.0, 1.0], curve.n_disks)).max() > 1e-6 * np.abs(k).max()


def _rotation(n: int, angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    return np.kron(np.eye(n), np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]))


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("name", sorted(CURVES))
def test_gauss_matrices_under_rigid_motion_and_scaling(name, kernel):
    """J(R p + t) = R2 J(p) R^T and J(lambda p) = J(p): so M, D, K follow."""
    curve = CURVES[name]
    material = MATERIALS["callable"]
    plan = AssemblyPlan(curve, material, kernel=kernel)
    base = Assembly(plan, curve.p)
    rot = _rotation(curve.n_disks, 0.7)
    shift = np.tile([3.0, -2.0, 0.0], curve.n_disks)
    moved = Assembly(plan, rot @ curve.p + shift)
    scaled = Assembly(plan, 2.5 * curve.p)
    for key in "MDK":
        a = getattr(base, key).toarray()
        b = rot.T @ getattr(moved, key).toarray() @ rot
        assert rel(b, a) <= 1e-12, (key, rel(b, a))
        assert rel(getattr(scaled, key), a) <= 1e-12, key
    assert moved.potential_energy() == pytest.approx(base.potential_energy(), rel=1e-12)
    assert scaled.potential_energy() == pytest.approx(2.5**2 * base.potential_energy(), rel=1e-12)


# == 5. convergence in q =======================================================================
CONVERGENCE = sorted(CURVES)


@pytest.mark.parametrize("name", CONVERGENCE)
def test_gauss_error_decreases_with_q(name):
    """Against fem_reference's converged default (order 16, every span halved 3 times)."""
    curve = CURVES[name]
    reference = fr.assemble(curve, ALL)
    errors = {key: [] for key in "MK"}
    for q in range(2, 8):
        asm = assemble(curve, ALL, Grid.gauss(curve.knots, q, q))
        for key in errors:
            errors[key].append(frob(getattr(asm, key), getattr(reference, key)))
    for key, errs in errors.items():
        print(name, key, np.array2string(np.array(errs), precision=2))
        assert np.all(np.diff(errs) < 0), (key, errs)
        assert errs[-1] < 0.25 * errs[0], (key, errs)


BEATS_FD = {
    "quadratic": wave(7, 2),
    "cubic": CURVES["cubic"],
    "repeated": CURVES["repeated"],
    "quartic": CURVES["quartic"],
    "quintic": wave(9, 5),
}


@pytest.mark.parametrize("name", sorted(BEATS_FD))
def test_gauss_at_q4_beats_finite_difference_default(name):
    """On moderately curved curves 4 x 4 points per span beat the FD default's ~85 x 21.

    (Not on every curve: on "curvy", "fat" and the sharp "quadratic" of CURVES the FD
    default's K is 2 to 6 times closer to the reference than the 4-point Gauss rule's.)"""
    curve = BEATS_FD[name]
    reference = fr.assemble(curve, ALL)
    gauss = assemble(curve, ALL, Grid.gauss(curve.knots, 4, 4))
    fd = assemble(curve, ALL, finite_difference_grid(curve))
    for key in "MK":
        g = frob(getattr(gauss, key), getattr(reference, key))
        f = frob(getattr(fd, key), getattr(reference, key))
        print(name, key, f"gauss {g:.2e}", f"fd {f:.2e}")
        assert g < f, (key, g, f)
    # and a high-order rule is close to the reference
    fine = assemble(curve, ALL, Grid.gauss(curve.knots, 16, 16))
    assert frob(fine.K, reference.K) < 1e-6


@pytest.mark.parametrize("name", sorted(CURVES))
def test_default_grid_beats_finite_difference_default_on_every_curve(name):
    """default_grid adds points where 4 a span are not enough (few spans, a fast-turning
    tangent, a fat curve): on every curve here, including "curvy", "fat" and "quadratic",
    its M and K are closer to the reference than the FD default's."""
    curve = CURVES[name]
    reference = fr.assemble(curve, ALL)
    gauss = assemble(curve, ALL)  # default_grid
    fd = assemble(curve, ALL, finite_difference_grid(curve))
    assert gauss.grid.exact
    for key in "MK":
        g = frob(getattr(gauss, key), getattr(reference, key))
        f = frob(getattr(fd, key), getattr(reference, key))
        assert g < f / 2, (key, g, f)


# == 6. batches and chunks =====================================================================
def _strands(count: int, base: DiskBSpline):
    """Different curves on the basis of ``base``."""
    rng = np.random.default_rng(3)
    out = []
    for s in range(count):
        disks = base.disks.copy()
        disks[:, 1] *= 1.0 + 0.3 * s
        disks[:, :2] += rng.normal(scale=0.05, size=disks[:, :2].shape)
        disks[:, 2] *= 1.0 + 0.1 * s
        out.append(DiskBSpline(disks, base.degree, base.knots))
    return out


@pytest.mark.parametrize("kernel", KERNELS)
@pytest.mark.parametrize("name", ["quadratic", "repeated", "quintic"])
@pytest.mark.parametrize("chunked", [False, True])
def test_batched_gauss_plan_equals_single_assemblies(name, chunked, kernel, monkeypatch):
    curves = _strands(5, CURVES[name])
    material = MATERIALS["callable"]
    grid = Grid.gauss(curves[0].knots, 4, 3)
    single = [Assembly(AssemblyPlan(c, material, grid, kernel=kernel), c.p) for c in curves]
    if chunked:
        nu, nv = grid.shape
        per_strand = nu * nv * 2 * 3 * (curves[0].degree + 1) * 40
        monkeypatch.setattr(AssemblyPlan, "CHUNK_FLOATS", 2 * per_strand)
    plan = AssemblyPlan(curves[0], material, grid, strands=5, kernel=kernel)
    assert len(plan.chunks()) == (3 if chunked else 1), plan.chunks()
    batch = Assembly(plan, np.concatenate([c.p for c in curves]))
    n = 3 * curves[0].n_disks
    for key in "MDK":
        a = getattr(batch, key).toarray()
        for i, one in enumerate(single):
            block = slice(i * n, (i + 1) * n)
            b = getattr(one, key).toarray()
            assert rel(a[block, block], b) <= 1e-12, (key, i)
            assert not np.delete(a[block], np.arange(block.start, block.stop), axis=1).any()
    force = batch.distributed_force(lambda u, v, t: np.stack([u * v, np.cos(u)], -1))
    for i, one in enumerate(single):
        block = slice(i * n, (i + 1) * n)
        want = one.distributed_force(lambda u, v, t: np.stack([u * v, np.cos(u)], -1))
        np.testing.assert_allclose(force[block], want, rtol=0, atol=1e-13 * np.abs(want).max())
    assert batch.potential_energy() == pytest.approx(
        sum(one.potential_energy() for one in single), rel=1e-12
    )
    pdot = np.random.default_rng(1).normal(size=batch.p.size)
    inertia = batch.inertia(pdot)
    for i, one in enumerate(single):
        block = slice(i * n, (i + 1) * n)
        want = one.inertia(pdot[block])
        np.testing.assert_allclose(inertia[block], want, rtol=0, atol=1e-12 * np.abs(want).max())


def test_chunked_gauss_plan_is_bitwise_the_unchunked_one(monkeypatch):
    curves = _strands(4, CURVES["cubic"])
    p = np.concatenate([c.p for c in curves])
    whole = Assembly(AssemblyPlan(curves[0], ALL, strands=4, kernel="numpy"), p)
    monkeypatch.setattr(AssemblyPlan, "CHUNK_FLOATS", 1)
    plan = AssemblyPlan(curves[0], ALL, strands=4, kernel="numpy")
    assert plan.chunk == 1 and len(plan.chunks()) == 4
    chunked = Assembly(plan, p)
    for key in "MDK":
        assert abs(getattr(whole, key) - getattr(chunked, key)).max() == 0.0


def test_batched_simulation_on_the_gauss_default_equals_single_runs():
    curves = _strands(3, CURVES["cubic"])
    material = Material(mu=2.0, gamma=_dens(1.0, 0.0), alpha=3.0, beta=0.2)
    kw = dict(forces=[Gravity([0.5, -9.8])], dt=4e-3)
    batch = Simulation(curves, material, **kw)
    assert batch.plan.grid.exact and batch.plan.strands == 3
    states = list(batch.run(5))
    for i, c in enumerate(curves):
        # on the batch's grid: the default gives the batch its most demanding strand's rule
        alone = list(Simulation(c, material, grid=batch.plan.grid, **kw).run(5))
        for state, one in zip(states, alone, strict=True):
            scale = np.abs(one.p).max()
            np.testing.assert_allclose(state.strands[i], one.p, rtol=0, atol=1e-12 * scale)


# == 7. the envelope check on Gauss grids ======================================================
BAD_QUADRATIC = np.array([[0, 0, 0.5], [5, 0, 0.5], [2, 0, 0.5]], dtype=float)  # c'(5/8) = 0


def test_state_check_finds_a_vanishing_tangent_between_gauss_points():
    good = DiskBSpline([[0, 0, 0.5], [5, 0, 0.5], [10, 0, 0.5]], degree=2)
    with pytest.raises(CurveError):
        DiskBSpline(BAD_QUADRATIC, degree=2)
    plan = AssemblyPlan(good, ALL, Grid.gauss(good.knots, 4, 4))
    # at the Gauss points themselves the bad curve looks fine: |c'| >= 0.7, r' = 0
    gauss_u = plan.grid.u
    assert np.all(np.abs(5.0 / 8.0 - gauss_u) > 0.04)
    bad_speed = np.abs(10.0 - 16.0 * gauss_u)
    assert bad_speed.min() > 0.7
    check = StateCheck(good.knots, good.degree)
    check.check(good.p)  # no error
    with pytest.raises(CurveError, match="envelope does not exist|zero-length tangent"):
        check.check(BAD_QUADRATIC.ravel())
    batch = StateCheck(good.knots, good.degree, strands=2)
    batch.check(np.concatenate([good.p, good.p]))
    with pytest.raises(CurveError, match="strand 1"):
        batch.check(np.concatenate([good.p, BAD_QUADRATIC.ravel()]))


def test_state_check_finds_a_lost_envelope_between_gauss_points():
    """A hairpin: x' = 2 (1 - 2 u), y' = 0.2, r' = 0.3, so |r'| > |c'| for |u - 1/2| < 0.056,
    a stretch that holds no Gauss point of a 2-point rule (u = 0.21, 0.79)."""
    good = DiskBSpline([[0, 0, 0.5], [1, 0, 0.5], [2, 0, 0.5]], degree=2)
    plan = AssemblyPlan(good, ALL, Grid.gauss(good.knots, 2, 2))
    bad = np.array([[0.0, 0.0, 0.5], [1.0, 0.1, 0.65], [0.0, 0.2, 0.8]])
    with pytest.raises(CurveError):
        DiskBSpline(bad, degree=2)
    u = plan.grid.u
    speed, slope = np.hypot(2 * (1 - 2 * u), 0.2), np.full(u.size, 0.3)
    np.testing.assert_allclose(good.with_p(good.p).skeleton(u, 1)[:, 0], 2.0)  # sanity
    assert np.all(slope < 0.5 * speed)  # fine at the Gauss points
    check = StateCheck(good.knots, good.degree)
    check.check(good.p)
    with pytest.raises(CurveError, match="envelope does not exist"):
        check.check(bad.ravel())


# == 8. argument checks ========================================================================
KNOTS = wave(7).knots


@pytest.mark.parametrize("bad", [1, 0, -2, 65, 2.5, True, False, np.float64(3.5), "4"])
@pytest.mark.parametrize("which", ["per_span", "nv"])
def test_gauss_grid_refuses_bad_counts(bad, which):
    kwargs = {"per_span": 4, "nv": 4, which: bad}
    with pytest.raises(ParameterError, match=which):
        Grid.gauss(KNOTS, **kwargs)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf, None, [4], 4 + 0j])
@pytest.mark.parametrize("which", ["per_span", "nv"])
def test_gauss_grid_refuses_non_numbers_with_parameter_error(bad, which):
    """(6a07d87 called int(n) first: nan raised a bare ValueError, inf an OverflowError,
    None a TypeError.)"""
    kwargs = {"per_span": 4, "nv": 4, which: bad}
    with pytest.raises(ParameterError, match=which):
        Grid.gauss(KNOTS, **kwargs)


@pytest.mark.parametrize("good", [2, MAX_GAUSS, np.int64(4), 4.0])
def test_gauss_grid_accepts_integral_counts(good):
    g = Grid.gauss(KNOTS, good, good)
    spans = np.unique(KNOTS).size - 1
    assert (
        g.shape == (spans * int(good), int(good))
        and isinstance(g, GaussGrid)
        and g.per_span == int(good)
    )
    np.testing.assert_allclose(g.weights.sum(), 2.0 * (KNOTS[-1] - KNOTS[0]), rtol=1e-13)
    # exact for polynomials of degree 2 q - 1 in u and (even) 2 q - 2 in v
    pu, pv = 2 * int(good) - 1, 2 * int(good) - 2
    uu, vv = np.meshgrid(g.u, g.v, indexing="ij")
    lo, hi = KNOTS[0], KNOTS[-1]
    want = (hi ** (pu + 1) - lo ** (pu + 1)) / (pu + 1) * 2.0 / (pv + 1)
    assert np.sum(g.weights * uu**pu * vv**pv) == pytest.approx(want, rel=1e-12)
