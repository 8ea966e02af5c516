"""Rest shapes: the elastic energy measured from the shape a curve was drawn in.

The properties every rest-shape energy must have (rigid motions cost nothing, the rest
shape is an equilibrium, the force is the gradient and the tangent its Jacobian, energy
behaves under each scheme), every backend against a plain reference, the independent
``fem_reference`` implementation, and a rod from ``Material.rod`` against Euler-Bernoulli.
"""

from __future__ import annotations

import numpy as np
import pytest
from conftest import valid_curves
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import fem_reference as fr
from ddbsc import (
    ConstantRadii,
    DiskBSpline,
    FixDisks,
    FixEnds,
    Gravity,
    Material,
    ParameterError,
    PinPoint,
    PointForce,
    Simulation,
    modes,
    static_solve,
)
from ddbsc.assembly import Assembly, AssemblyPlan, Grid
from validation.references import greville

MATERIAL = Material(mu=1.0, gamma=0.0, alpha=(2.0, 0.7), beta=(0.5, 0.3, 0.0))
BACKENDS = {
    "gauss numba": (None, "numba"),
    "gauss numpy": (None, "numpy"),
    "uniform FD": ((41, 11), "auto"),
    "aligned FD": ("aligned", "auto"),
}


def plan_for(curve, rest, backend, material=MATERIAL):
    grid, kernel = BACKENDS[backend]
    if grid == "aligned":
        grid = Grid.knot_aligned(curve.knots, 8, 9)
    return AssemblyPlan(curve, material, grid, kernel=kernel, rest=[rest])


def tail(n: int = 7) -> DiskBSpline:
    x = np.linspace(0.0, 3.0, n)
    return DiskBSpline(np.c_[x, 0.5 * np.sin(x), 0.1 + 0.02 * np.cos(x)])


def rigid(curve: DiskBSpline, angle: float, shift=(3.0, -1.0)) -> DiskBSpline:
    d = curve.disks.copy()
    if angle == 90:
        d[:, :2] = np.c_[-d[:, 1], d[:, 0]]  # exactly, no rounding of cos and sin
    elif angle == 180:
        d[:, :2] = -d[:, :2]
    else:
        c, s = np.cos(angle), np.sin(angle)
        d[:, :2] = d[:, :2] @ np.array([[c, s], [-s, c]])
    d[:, :2] += shift
    return DiskBSpline(d, curve.degree, curve.knots)


@pytest.mark.parametrize("angle", [0.0, 0.7, -2.9, 90, 180])
@pytest.mark.parametrize("backend", sorted(BACKENDS))
def test_a_rigid_motion_of_the_rest_shape_costs_nothing(backend, angle):
    rest = tail()
    moved = rigid(rest, angle)
    plan = plan_for(rest, rest, backend)
    asm = Assembly(plan, moved.p)
    deformed = Assembly(plan, rest.p + 0.05 * np.cos(np.arange(rest.p.size)))
    scale_e = deformed.potential_energy()
    scale_f = np.abs(deformed.elastic_force).max()
    assert asm.potential_energy() <= 1e-24 * scale_e + 1e-30
    assert np.abs(asm.elastic_force).max() <= 1e-12 * scale_f


def finite_difference(f, p, h=1e-6):
    cols = []
    for j in range(p.size):
        e = np.zeros(p.size)
        e[j] = h
        cols.append((f(p + e) - f(p - e)) / (2 * h))
    return np.array(cols).T


@settings(max_examples=10, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    rest=valid_curves(max_extra=3),
    backend=st.sampled_from(sorted(BACKENDS)),
    seed=st.integers(0, 2**32 - 1),
)
def test_force_is_the_gradient_and_tangent_its_jacobian(rest, backend, seed):
    """Random curves of degrees 2-5, fat and thin, deformed at random: central differences."""
    p = rest.p + 0.05 * np.random.default_rng(seed).standard_normal(rest.p.size)
    p[2::3] = np.abs(p[2::3])
    try:
        DiskBSpline(p.reshape(-1, 3), rest.degree, rest.knots)
    except ValueError:
        return
    plan = plan_for(rest, rest, backend)
    asm = Assembly(plan, p)
    force = finite_difference(lambda x: np.array([Assembly(plan, x).potential_energy()]), p)[0]
    tangent = finite_difference(lambda x: Assembly(plan, x).elastic_force, p)
    scale = np.abs(asm.elastic_force).max()
    assert np.abs(asm.elastic_force - force).max() <= 1e-6 * scale
    assert np.abs(asm.H.toarray() - tangent).max() <= 1e-6 * np.abs(tangent).max()


@pytest.mark.parametrize("degree", [2, 3, 5])
def test_compiled_rest_terms_equal_the_numpy_reference(degree):
    x = np.linspace(0.0, 3.0, 8)
    rest = DiskBSpline(np.c_[x, 0.5 * np.sin(x), np.full(8, 0.1)], degree)
    p = rest.p + 0.03 * np.sin(np.arange(rest.p.size))
    fast = Assembly(plan_for(rest, rest, "gauss numba"), p)
    plain = Assembly(plan_for(rest, rest, "gauss numpy"), p)
    assert abs(fast.potential_energy() - plain.potential_energy()) <= 1e-13
    np.testing.assert_allclose(fast.elastic_force, plain.elastic_force, atol=1e-12)
    np.testing.assert_allclose(fast.H.toarray(), plain.H.toarray(), atol=1e-11)


@pytest.mark.parametrize("degree", [2, 3, 4])
def test_rest_terms_equal_fem_reference_at_the_same_gauss_rule(degree):
    """fem_reference derives a, kappa and their derivatives symbolically on its own."""
    x = np.linspace(0.0, 3.0, 7)
    rest = DiskBSpline(np.c_[x, 0.4 * np.sin(x), 0.1 + 0.03 * np.cos(x)], degree)
    curve = rest.with_p(rest.p + 0.04 * np.cos(np.arange(rest.p.size)))
    q = 5
    grid = Grid.gauss(rest.knots, q, 4)
    asm = Assembly(AssemblyPlan(rest, MATERIAL, grid, rest=[rest]), curve.p)
    args = (curve, rest, MATERIAL, 2 * q - 1, 0, 1)
    assert asm.potential_energy() == pytest.approx(fr.rest_energy(*args), rel=1e-12)
    np.testing.assert_allclose(asm.elastic_force, fr.rest_force(*args), rtol=0, atol=1e-11)
    np.testing.assert_allclose(asm.H.toarray(), fr.rest_tangent(*args), rtol=0, atol=1e-10)


CONSTRAINTS = {
    "free": lambda: [],
    "clamped": lambda: [FixDisks([0, 1])],
    "clamped, radii": lambda: [FixDisks([0, 1]), ConstantRadii()],
    "ends": lambda: [FixEnds("xyr")],
    "pin": lambda: [PinPoint(0.37)],
}


@pytest.mark.parametrize("constraints", sorted(CONSTRAINTS))
@pytest.mark.parametrize("scheme, dt", [("implicit", 0.01), ("explicit", 5e-4), ("alpha", 0.01)])
def test_the_rest_shape_stays_at_rest(scheme, dt, constraints):
    rest = tail()
    sim = Simulation(
        rest,
        MATERIAL,
        constraints=CONSTRAINTS[constraints](),
        scheme=scheme,
        dt=dt,
        rest="initial",
    )
    moved = max(np.abs(s.p - rest.p).max() for s in sim.run(10))
    assert moved <= 1e-12 * np.abs(rest.p).max()


def released(gamma: float) -> dict:
    rest = tail()
    material = Material(mu=1.0, gamma=gamma, alpha=(2.0, 0.7), beta=(0.5, 0.3, 0.0))
    start = rest.with_p(rest.p + 0.05 * np.sin(np.arange(rest.p.size)))
    return dict(
        curve=start,
        material=material,
        constraints=[FixDisks([0, 1]), ConstantRadii()],
        rest=[rest],
    )


@pytest.mark.parametrize("gamma", [0.0, 0.4])
def test_energy_never_rises_under_the_implicit_scheme(gamma):
    sim = Simulation(**released(gamma), scheme="implicit", dt=0.01)
    energy = np.array([sim.state.energy] + [s.energy for s in sim.run(150)])
    assert np.all(np.diff(energy) <= 1e-12 * energy[0])
    assert energy[-1] < energy[0]


def test_the_implicit_step_iterates_newton_to_its_tolerance():
    """With a rest shape the implicit scheme's elastic force is taken at t + dt (nonlinear):
    the step iterates Newton on the exact tangent until what is left is below newton_tol of
    the step's motion (it once stopped after the first linear solve)."""
    runs = {}
    for tol in (1e-6, 1e-13):
        sim = Simulation(**released(0.0), scheme="implicit", dt=0.02, newton_tol=tol,
                         max_newton=40)  # fmt: skip
        runs[tol] = (np.array([s.p for s in sim.run(5)]), sim.newton_iterations)
    (loose, iterations), (tight, more) = runs[1e-6], runs[1e-13]
    assert 5 <= iterations < more
    motion = np.abs(tight[0] - released(0.0)["curve"].p).max()
    assert np.abs(loose - tight).max() <= 1e-5 * motion


def test_alpha_without_dissipation_conserves_energy_at_second_order():
    spreads = []
    for dt in (4e-3, 2e-3, 1e-3):
        sim = Simulation(**released(0.0), scheme="alpha", rho_inf=1.0, dt=dt)
        energy = np.array([sim.state.energy] + [s.energy for s in sim.run(int(0.4 / dt))])
        spreads.append(np.ptp(energy) / energy[0])
    order = np.polyfit(np.log([4e-3, 2e-3, 1e-3]), np.log(spreads), 1)[0]
    assert order >= 1.8, spreads


@pytest.mark.parametrize("radius", [0.005, 0.1], ids=["thin", "a tenth of the length"])
def test_a_rod_bends_as_euler_bernoulli_says(radius):
    """Small tip load and own weight on a clamped straight strand (Greville disks): within
    0.5 % of P L^3/(3 EI) and q L^4/(8 EI), whatever the width (stretch is measured on the
    skeleton, so the width adds nothing to EI)."""
    n, length, ei = 10, 1.0, 2.0
    strand = DiskBSpline(np.c_[length * greville(n), np.zeros(n), np.full(n, radius)])
    material = Material.rod(strand, mass=1.0, stretching=1e5, bending=ei)
    cons = [FixDisks([0, 1]), ConstantRadii()]
    load = 1e-5
    tip = static_solve(
        strand, material, constraints=cons, forces=[PointForce(1.0, 0.0, [0, -load])], rest=strand
    ).curve.skeleton(1.0)
    assert -tip[1] == pytest.approx(load * length**3 / (3 * ei), rel=5e-3)
    sag = static_solve(
        strand, material, constraints=cons, forces=[Gravity([0, -load])], rest=strand
    ).curve.skeleton(1.0)
    assert -sag[1] == pytest.approx(load * length**4 / (8 * ei), rel=5e-3)


def test_a_rod_vibrates_at_the_cantilever_frequencies():
    n, ei, rho_a = 16, 2.0, 0.5
    strand = DiskBSpline(np.c_[greville(n), np.zeros(n), np.full(n, 0.005)])
    material = Material.rod(strand, mass=rho_a, stretching=1e6, bending=ei)
    m = modes(strand, material, constraints=[FixDisks([0, 1]), ConstantRadii()], rest="initial")
    exact = np.array([1.8751, 4.6941, 7.8548]) ** 2 * np.sqrt(ei / rho_a)
    # the first three bending modes (the axial ones lie far above at this EA)
    np.testing.assert_allclose(m.frequencies[:3], exact, rtol=1e-2)


@pytest.mark.parametrize(
    "rest, match",
    [
        ("drawn", "rest must be"),
        (3, "rest must be"),
        ([tail(), tail()], "one DiskBSpline per strand"),
        (DiskBSpline([[0, 0, 0.1], [1, 0, 0.1], [2, 0, 0.1], [3, 0, 0.1]]), "another basis"),
    ],
)
def test_bad_rest_arguments_are_refused(rest, match):
    with pytest.raises(ParameterError, match=match):
        Simulation(tail(), MATERIAL, rest=rest)


def test_strands_that_do_not_batch_step_with_their_rest_shapes():
    """Strands whose constraints reduce to different sizes take the sparse path (dense
    blocks still kept): the rest-shape tangent is then sparse too, and each strand moves
    as it does alone."""
    from ddbsc.bench import rest_strands, rod_properties

    curves = rest_strands(4)
    material = Material.rod(curves[0], **rod_properties())
    fixes = [[FixDisks([0, 1], "xy"), ConstantRadii()]] * 2 + [
        [FixDisks([0], "xy"), ConstantRadii()]
    ] * 2
    common = {"forces": [Gravity([0.0, -9.81])], "dt": 0.008, "rest": "initial"}
    sim = Simulation(curves, material, constraints=fixes, **common)
    assert not sim._dense and sim.plan.dense
    last = list(sim.run(3))[-1]
    for i, curve in enumerate(curves):
        alone = Simulation(curve, material, constraints=fixes[i], grid=sim.plan.grid, **common)
        want = list(alone.run(3))[-1].p
        np.testing.assert_allclose(last.strands[i], want, rtol=0, atol=1e-12)
