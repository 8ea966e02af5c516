"""The compiled / dense fast paths: regression tests of the bugs found in them (fixed)
and coverage of the direct path (kernel-written full matrices) on the shapes the other
tests do not reach."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from ddbsc import DiskBSpline, Gravity, Material, Simulation, assembly
from ddbsc.assembly import Assembly, AssemblyPlan
from ddbsc.assembly.backends import numba_gauss as kernels
from ddbsc.batched import BlockDiagonal
from ddbsc.dynamics.constraints import ConstantRadii, FixDisks
from ddbsc.errors import CurveError, SimulationError
from ddbsc.geometry.validity import StateCheck
from ddbsc.scenes.hair import hair_strands

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")


def _strands(count: int, degree: int, disks: int, knots=None):
    rng = np.random.default_rng(11)
    out = []
    for s in range(count):
        x = np.linspace(0.0, 3.0, disks)
        y = 0.4 * np.sin(x + s) + 0.05 * rng.standard_normal(disks)
        r = 0.15 + 0.05 * rng.random(disks)
        out.append(DiskBSpline(np.column_stack([x, y, r]), degree=degree, knots=knots))
    return out


def _rel(a, b) -> float:
    a = a.toarray() if hasattr(a, "toarray") else np.asarray(a)
    b = b.toarray() if hasattr(b, "toarray") else np.asarray(b)
    return float(np.abs(a - b).max() / max(np.abs(b).max(), 1e-300))


def _hair_sim(count: int, **kwargs) -> Simulation:
    cs = hair_strands(
        count, length=1.0, disks=8, spread=0.5, radius=0.02, direction=0.0, fan=30.0, taper=1.0
    )
    material = kwargs.pop("material", Material(mu=1.0, gamma=0.5, alpha=5.0, beta=20.0))
    return Simulation(cs, material, constraints=[FixDisks([0, 1], "xy"), ConstantRadii()], **kwargs)


# -- bugs found in review (fixed; regression tests) ----------------------------------------


def test_non_finite_right_hand_side_is_reported_as_non_finite_not_singular():
    # The force profile becomes infinite after two steps: a non-finite state, not a
    # singular matrix. DENSE_MAX = 0 (sparse path) says "non-finite coordinate x of disk 2".
    sim = _hair_sim(2, forces=[Gravity([0.0, -9.81], scale=lambda t: np.inf if t > 0.015 else 1)])
    assert sim._dense
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        with pytest.raises(SimulationError, match="non-finite coordinate"):
            list(sim.run(5))


def test_non_finite_block_raises_simulation_error():
    blocks = np.stack([np.eye(3), np.full((3, 3), np.nan)])
    with pytest.raises(SimulationError):
        BlockDiagonal(blocks).solve(np.ones(6))


def test_state_check_refuses_coordinates_whose_squares_overflow():
    """|r'| = 2 |c'| at u = 0, at a scale where |c'|^2 overflows: refused either way."""
    good = DiskBSpline([[0, 0, 1.0], [1, 0, 1.0], [2, 0, 1.0]], degree=2)
    check = StateCheck(good.knots, good.degree)
    for scale in (1e155, 1e149):
        bad = np.array([0, 0, 1.0, 1, 0, 3.0, 2, 0, 1.0]) * scale
        with pytest.raises(CurveError, match="passed 1e\\+150|envelope does not exist"):
            check.check(bad)


# -- coverage -----------------------------------------------------------------------------

MATERIALS = {
    "beta22 only": Material(mu=1.0, beta=(0.0, 0.0, 1.0)),
    "massless, damped": Material(mu=0.0, gamma=0.7, alpha=1.0, beta=0.1),
    "no stiffness": Material(mu=1.0, gamma=0.2),
}


@pytest.mark.parametrize("name", list(MATERIALS))
@pytest.mark.parametrize(
    "degree, disks, uniform",
    [(2, 3, True), (5, 6, True), (2, 7, False), (5, 9, False)],
    ids=["quadratic-one-span", "quintic-one-span", "quadratic-nonuniform", "quintic-nonuniform"],
)
def test_direct_path_full_matrices_equal_the_numpy_kernels(degree, disks, uniform, name):
    """From PARALLEL_JOBS strands the kernel writes each strand's full matrices; against the
    numpy kernels for degrees other than 3, a single span, non-uniform knots, and terms or
    densities that are missing (no K, no M, D not proportional)."""
    knots = None
    if not uniform:
        inner = np.sort(np.random.default_rng(1).random(disks - degree - 1)) ** 2
        knots = np.concatenate([np.zeros(degree + 1), inner, np.ones(degree + 1)])
    strands = max(kernels.PARALLEL_JOBS, 5)
    cs = _strands(strands, degree, disks, knots)
    p = np.concatenate([c.p for c in cs])
    material = MATERIALS[name]
    plain = Assembly(AssemblyPlan(cs[0], material, strands=strands, kernel="numpy"), p)
    fast = Assembly(AssemblyPlan(cs[0], material, strands=strands, kernel="numba"), p)
    assert fast.plan.backend.direct and fast.blocks is not None  # the direct path
    for i, m in enumerate("MDK"):
        assert _rel(fast.blocks[i].toarray(), getattr(plain, m)) < 1e-12, m
        assert _rel(getattr(fast, m), getattr(plain, m)) < 1e-12, m
    pdot = np.random.default_rng(3).standard_normal(p.size)
    assert _rel(fast.inertia(pdot), plain.inertia(pdot)) < 1e-12


def test_singular_batched_step_is_a_simulation_error_with_a_plain_message():
    sim = _hair_sim(3, material=Material(mu=0.0, gamma=0.0, alpha=0.0))
    assert sim._dense
    with pytest.raises(SimulationError, match=r"step 1 .*singular \(block 0 of 3\)") as err:
        sim.step()
    assert err.value.__cause__ is None and "LinAlgError" not in str(err.value)


def test_batched_and_sparse_paths_agree_with_extrapolated_mass_and_paper_inertia(monkeypatch):
    def run():
        sim = _hair_sim(5, forces=[Gravity([0.0, -9.81])], mass="extrapolate")
        a = np.array([s.p for s in sim.run(6)])
        sim = _hair_sim(5, forces=[Gravity([0.0, -9.81])], inertia="paper")
        return a, np.array([s.p for s in sim.run(6)]), sim._dense

    fast_x, fast_p, batched = run()
    monkeypatch.setattr(assembly.plan, "DENSE_MAX", 0)
    sparse_x, sparse_p, unbatched = run()
    assert batched and not unbatched
    np.testing.assert_allclose(fast_x, sparse_x, rtol=0, atol=1e-12 * np.abs(sparse_x).max())
    np.testing.assert_allclose(fast_p, sparse_p, rtol=0, atol=1e-12 * np.abs(sparse_p).max())


def test_damping_proportional_to_varying_mass_is_found_and_gives_the_same_d(monkeypatch):
    """Densities that vary along u in a constant ratio (a rod's on a rest curve of varying
    speed) take the product D = (gamma / mu) M; it equals D integrated from gamma."""
    curve = _strands(1, 3, 8, None)[0]
    mass = lambda u, v: 1.0 + 0.5 * np.sin(3.0 * u)  # noqa: E731
    proportional = Material(mu=mass, gamma=lambda u, v: 0.3 * mass(u, v), alpha=1.0)
    other = Material(mu=mass, gamma=lambda u, v: 0.3 * mass(u, v) * (1.0 + 0.01 * u), alpha=1.0)
    assert AssemblyPlan(curve, other).damping_ratio is None
    plan = AssemblyPlan(curve, proportional)
    assert plan.damping_ratio == pytest.approx(0.3, rel=1e-14)
    fast = Assembly(plan, curve.p).D
    monkeypatch.setattr(assembly.plan, "_damping_ratio", lambda material, densities: None)
    direct = Assembly(AssemblyPlan(curve, proportional), curve.p).D
    assert _rel(fast, direct) < 1e-14


# -- an Assembly without matrices (the alpha scheme's Newton iterates) ---------------------

LIGHT_MATERIALS = {
    "proportional damping": Material(mu=1.0, gamma=0.4, alpha=1.0, beta=0.2),
    "damping of its own": Material(
        mu=1.0, gamma=lambda u, v: 0.3 + 0.2 * u + 0.1 * v, alpha=1.0, beta=0.2
    ),
}


@pytest.mark.parametrize("name", list(LIGHT_MATERIALS))
@pytest.mark.parametrize(
    "kernel, strands, grid",
    [("numba", 1, None), ("numba", 5, None), ("numpy", 3, None), ("auto", 2, (31, 7))],
    ids=["numba", "numba-direct", "numpy", "differences"],
)
def test_inertial_force_without_matrices_is_m_a_plus_d_v_plus_i_v(kernel, strands, grid, name):
    """``Assembly(..., matrices=False)``: the point coefficients alone (the compiled ones
    from the closed form, not the jets), and ``M acc + D v + I v`` from them, against the
    products of the assembled matrices; the matrices themselves when asked for."""
    material = LIGHT_MATERIALS[name]
    cs = _strands(strands, 3, 7)
    p = np.concatenate([c.p for c in cs])
    plan = AssemblyPlan(cs[0], material, grid, strands=strands, kernel=kernel)
    assert (plan.damping_ratio is None) == (name == "damping of its own")
    full, light = Assembly(plan, p), Assembly(plan, p, matrices=False)
    assert _rel(light.coefficients, full.coefficients) < 1e-14
    rng = np.random.default_rng(5)
    acc, v = rng.standard_normal(p.size), rng.standard_normal(p.size)
    plain = full.M @ acc + full.D @ v + full.inertia(v)
    assert _rel(light.inertial_force(acc, v), plain) < 1e-13
    assert _rel(plan.inertial_force(p, acc, v), plain) < 1e-13
    gravity = Gravity([0.3, -9.81])
    assert _rel(gravity.generalized(cs, light, 0.0), gravity.generalized(cs, full, 0.0)) < 1e-14
    assert _rel(light.M, full.M) < 1e-15 and _rel(light.D @ v, full.D @ v) < 1e-15  # on demand


def test_alpha_with_a_rest_shape_solves_its_equations_with_every_matrix_at_the_state(
    monkeypatch,
):
    """The alpha step with a rest shape evaluates its iterates without matrices and freezes
    M, D and the loads' stiffness in the Jacobian: the state it accepts satisfies the
    scheme's equations assembled in full at that state, to Newton's tolerance (batched and
    sparse paths)."""
    from ddbsc.dynamics.alpha import AlphaParameters

    for dense_max in (None, 0):
        if dense_max is not None:
            monkeypatch.setattr(assembly.plan, "DENSE_MAX", dense_max)
        sim = _hair_sim(3, forces=[Gravity([0.0, -9.81])], scheme="alpha", dt=0.01, rest="initial")
        assert (sim._dense) == (dense_max is None)
        par = AlphaParameters.from_rho(sim._alpha.rho_inf)
        red = sim.step_reduction
        for _ in range(25):
            p0, v0, a0 = sim._p.copy(), sim.state.velocity.copy(), sim._a.copy()
            state = sim.step()
            a = par.acceleration(state.p, p0, v0, a0, sim.dt)
            v = par.velocity(a, v0, a0, sim.dt)
            asm = Assembly(sim.plan, state.p)
            f = Gravity([0.0, -9.81]).generalized(state.curves, asm, state.time)
            inertial = asm.M @ ((1 - par.alpha_m) * a + par.alpha_m * a0) + asm.D @ v
            residual = inertial + asm.inertia(v) + asm.elastic_force - f
            scale = np.abs(asm.M @ a).max() + np.abs(f).max()
            assert np.abs(red.reduce_vector(residual)).max() <= 1e-6 * scale


class _MassBodyForce:
    """A custom force that reads a matrix: ``f = M e``, a body force per unit mass."""

    def __init__(self, g):
        self.g = np.asarray(g, dtype=float)

    def generalized(self, curve, asm, t):
        e = np.zeros((asm.plan.strands, asm.plan.n_disks, 3))
        e[..., :2] = self.g
        return asm.M @ e.ravel()


def test_alpha_with_a_rest_shape_takes_custom_forces_that_read_matrices():
    """The iterates' Assembly without matrices builds them for a force that asks (found in
    review: a ParameterError at the first step); M e is gravity's own generalized force."""
    runs = [
        _hair_sim(3, forces=[force], scheme="alpha", dt=0.01, rest="initial")
        for force in (_MassBodyForce([0.0, -9.81]), Gravity([0.0, -9.81]))
    ]
    custom, gravity = (np.array([s.p for s in sim.run(10)]) for sim in runs)
    assert np.abs(custom - gravity).max() <= 1e-10 * np.abs(gravity).max()
