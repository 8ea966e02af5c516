"""The exact tangent stiffness ``H = d(K(p) p)/dp`` and what is built on it.

The pointwise Hessian of ``Lambda = sum_J lambda_J . D_J s`` (generated with sympy by
``tools/generate_tangent.py``) against complex steps through the jets of
``ddbsc.assembly.integrands`` (an independent derivation).
"""

from __future__ import annotations

import numpy as np
import pytest
from reference import rel

from ddbsc.assembly import default_grid
from ddbsc.assembly import integrands as I

#: (u-order, v-order) of the lambda pairs, in the order of ``lambda_hessian``'s ``lam``.
ORDERS = ((0, 0), (1, 0), (0, 1), (2, 0), (1, 1), (0, 2))


def gradient_of_lambda(d, v, lam):
    """``d Lambda / dX`` (12,) from the jets: ``sum_J lambda_J . row_J``."""
    shape = d.shape[2:]
    a0 = np.zeros((6, 2, 3) + shape, dtype=d.dtype)
    a1 = np.zeros_like(a0)
    I.point_coefficients(I.u_factors(d), v, a0, a1)
    g = np.zeros((12,) + shape, dtype=d.dtype)
    for k, (a, b) in enumerate(ORDERS):
        for r in range(2):
            for i in range(a + 2):
                for c in range(3):
                    g[3 * i + c] += lam[2 * k + r] * I.derivative_row(a0, a1, a, b, r, i, c)
    return g


def random_jet(rng, fat: bool):
    d = 0.5 * rng.standard_normal((4, 3))
    angle = rng.uniform(-np.pi, np.pi)
    d[1, :2] = rng.uniform(0.5, 2.0) * np.array([np.cos(angle), np.sin(angle)])
    d[0, 2] = rng.uniform(0.05, 0.6)
    speed = np.hypot(*d[1, :2])
    d[1, 2] = rng.uniform(-1, 1) * (0.9 if fat else 0.1) * speed
    return d


@pytest.mark.parametrize("fat", [False, True])
@pytest.mark.parametrize("seed", range(6))
def test_generated_hessian_equals_complex_steps_through_the_jets(seed, fat):
    rng = np.random.default_rng(seed)
    d, v, lam = random_jet(rng, fat), rng.uniform(-1, 1), rng.standard_normal(12)
    step = 1e-30
    want = np.zeros((12, 12))
    for m in range(12):
        dc = d.astype(complex)
        dc[m // 3, m % 3] += 1j * step
        want[:, m] = gradient_of_lambda(dc, v, lam).imag / step
    got = np.zeros((12, 12))
    I.lambda_hessian(d, v, lam, np.empty(12), got)
    scale = np.abs(want).max()
    assert np.abs(got - want).max() <= 1e-12 * scale
    assert np.abs(got - got.T).max() <= 1e-14 * scale
    # the skeleton position enters s linearly: no second derivatives there
    assert not got[:2].any() and not got[:, :2].any()


@pytest.mark.parametrize("fat", [False, True])
@pytest.mark.parametrize("seed", range(4))
def test_load_hessian_is_the_lambda_hessian_of_a_load_alone(seed, fat):
    """The shorter generated code of a load alone (no stiffness terms) against the full
    Hessian with the other lambdas zero, on the block it writes (rows and columns 2..5)."""
    rng = np.random.default_rng(100 + seed)
    d, v, load = random_jet(rng, fat), rng.uniform(-1, 1), rng.standard_normal(2)
    lam = np.zeros(12)
    lam[:2] = load
    want = np.zeros((12, 12))
    I.lambda_hessian(d, v, lam, np.empty(12), want)
    got = np.full((12, 12), np.nan)
    I.load_hessian(d, v, load[0], load[1], got)
    block = slice(2, 6)
    assert np.abs(got[block, block] - want[block, block]).max() <= 1e-14 * np.abs(want).max()
    outside = np.ones((12, 12), dtype=bool)
    outside[block, block] = False
    assert not want[outside].any()


# -- the assembled tangent --------------------------------------------------------------------
from conftest import valid_curves  # noqa: E402
from hypothesis import HealthCheck, given, settings  # noqa: E402
from hypothesis import strategies as st  # noqa: E402

from ddbsc import (  # noqa: E402
    ConstantRadii,
    DiskBSpline,
    Distributed,
    FixEnds,
    Gravity,
    Material,
    NormalLoad,
    PointForce,
    modes,
    static_solve,
)
from ddbsc.assembly import Assembly, AssemblyPlan, Grid  # noqa: E402
from ddbsc.dynamics.analysis import residual_tangent  # noqa: E402
from ddbsc.dynamics.constraints import reduce  # noqa: E402
from validation.common import release_fat_curve  # noqa: E402
from validation.references import simulated_frequency  # noqa: E402

MATERIAL = Material(mu=1.0, gamma=0.3, alpha=(1.0, 0.8), beta=(0.5, 0.3, 0.2))
GRIDS = {
    "gauss numba": lambda c: (None, "auto"),
    "gauss numpy": lambda c: (None, "numpy"),
    "uniform FD": lambda c: ((31, 9), "auto"),
    "aligned FD": lambda c: (Grid.knot_aligned(c.knots, 6, 7), "auto"),
}


def central_jacobian(f, p, h=1e-6):
    """Central differences of ``f`` at ``p``, column by column."""
    cols = []
    for j in range(p.size):
        e = np.zeros(p.size)
        e[j] = h
        cols.append((f(p + e) - f(p - e)) / (2 * h))
    return np.column_stack(cols)


@settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(curve=valid_curves(max_extra=3), name=st.sampled_from(sorted(GRIDS)))
def test_tangent_is_the_derivative_of_the_elastic_force(curve, name):
    """H = d(K(p) p)/dp on random curves of degrees 2-5 (fat and thin), every backend."""
    grid, kernel = GRIDS[name](curve)
    plan = AssemblyPlan(curve, MATERIAL, grid, kernel=kernel)
    asm = Assembly(plan, curve.p, tangent=True)
    want = central_jacobian(lambda p: Assembly(plan, p).K @ p, curve.p)
    assert rel(asm.H, want) < 1e-6
    assert rel(asm.H, asm.H.T) < 1e-13
    np.testing.assert_allclose(asm.H @ curve.p, asm.K @ curve.p, atol=1e-12 * np.abs(asm.K).max())


@pytest.mark.parametrize("scale", [0.15, 1.0])
@pytest.mark.parametrize("degree", [2, 3, 5])
def test_compiled_tangent_equals_the_numpy_reference(degree, scale):
    """Generated code (kernels) against complex steps through the jets (numpy): 1e-12."""
    x = np.linspace(0.0, 6.0, 8)
    curve = DiskBSpline(np.c_[x, 0.7 * np.sin(x), scale * (0.3 + 0.2 * np.cos(x))], degree)
    for material in (MATERIAL, Material(mu=1.0, beta=(0.0, 0.0, 1.0))):
        fast = Assembly(AssemblyPlan(curve, material, kernel="numba"), curve.p, tangent=True)
        plain = Assembly(AssemblyPlan(curve, material, kernel="numpy"), curve.p, tangent=True)
        assert rel(fast.H, plain.H) < 1e-12
        assert rel(fast.H - fast.K, plain.H - plain.K) < 1e-11  # the geometric part alone


@pytest.mark.parametrize(
    "force",
    [
        Gravity([0.3, -1.0]),
        Distributed(lambda u, v, t: np.stack([np.cos(3 * u) + v, 0.5 * u * v - 1], -1)),
        PointForce(0.37, 0.6, [1.0, -2.0]),
        NormalLoad([1.0, -0.5, 2.0]),
    ],
    ids=["gravity", "distributed", "point", "follower"],
)
@pytest.mark.parametrize("kernel", ["numba", "numpy"])
@pytest.mark.parametrize("stiff", [True, False], ids=["stiffness", "load-alone"])
def test_residual_tangent_includes_the_load_stiffness(force, kernel, stiff):
    """d(K(p) p - f(p))/dp for loads that depend on the shape (through J, or a turning N);
    also without stiffness terms (as with a rest shape), where the kernel takes the load's
    own Hessian."""
    curve = release_fat_curve(0.5)
    material = MATERIAL if stiff else Material(mu=1.0, gamma=0.3)
    plan = AssemblyPlan(curve, material, kernel=kernel)
    lin = residual_tangent(plan, curve.p, [force], curve, 0.0)
    want = central_jacobian(
        lambda p: residual_tangent(plan, p, [force], curve, 0.0).residual, curve.p
    )
    assert rel(lin.tangent, want) < 1e-6


def test_static_solve_is_newton_and_converges_quadratically():
    curve, cons = release_fat_curve(), [FixEnds(), ConstantRadii()]
    material = Material(mu=1.0, alpha=1.0, beta=(0.3, 0.2, 0.1))
    eq = static_solve(curve, material, constraints=cons)
    assert eq.iterations <= 8 and eq.residual < 1e-12
    h = np.array(eq.history)
    assert np.all(h[1:-1] <= 10 * h[:-2] ** 2 / h[0])  # quadratic: e_{k+1} ~ e_k^2
    loaded = static_solve(curve, material, constraints=cons, forces=[Gravity([0.0, -0.5])])
    assert loaded.iterations <= 8 and loaded.residual < 1e-12
    # the equilibrium: K(p) p = f(p) on the free coordinates
    plan = AssemblyPlan(curve, material, default_grid(curve, material=material))  # the solver's
    lin = residual_tangent(plan, loaded.curve.p, [Gravity([0.0, -0.5])], curve, 0.0)
    free = reduce(cons, curve).reduce_vector(lin.residual)
    assert np.abs(free).max() < 1e-10 * np.abs(lin.force).max()


@pytest.mark.parametrize("scale", [0.15, 1.0], ids=["thin", "fat"])
def test_modes_are_the_frequencies_the_simulation_oscillates_at(scale):
    """About the force-free equilibrium of a curve with fixed ends and constant radii; the
    explicit scheme's own error at dt = T/400 is (omega dt)^2/24 = 1e-5."""
    cons = [FixEnds(), ConstantRadii()]
    material = Material(mu=1.0, alpha=1.0, beta=(0.3, 0.2, 0.1))
    eq = static_solve(release_fat_curve(scale), material, constraints=cons)
    m = modes(eq.curve, material, constraints=cons, count=1)
    omega = m.frequencies[0]
    simulated = simulated_frequency(eq.curve, material, m.shapes[:, 0], omega, 400, 5, cons)
    assert abs(simulated - omega) / omega < 1e-4
    old = modes(eq.curve, material, constraints=cons, count=1, tangent=False).frequencies[0]
    if scale == 1.0:  # holding K at the shape is measurably wrong on a fat curve
        assert abs(old - simulated) / simulated > 5e-3


def test_modes_of_a_follower_load_solve_the_general_eigenproblem():
    curve, cons = release_fat_curve(0.5), [FixEnds(), ConstantRadii()]
    material = Material(mu=1.0, alpha=1.0, beta=(0.3, 0.2, 0.1))
    m = modes(curve, material, constraints=cons, forces=[NormalLoad([0.5])], count=3)
    assert m.growth is not None and m.frequencies.shape == (3,)
    assert np.all(np.diff(m.frequencies) >= 0)


@pytest.mark.parametrize("count", [0, -1, 2.5, "3"])
def test_modes_refuses_a_bad_count(count):
    from ddbsc.errors import ParameterError

    with pytest.raises(ParameterError, match="count"):
        modes(release_fat_curve(), MATERIAL, count=count)
