"""The fast paths against the plain ones: compiled kernels against the numpy kernels, dense
per-strand blocks against the sparse matrices, and whole simulations run both ways."""

from __future__ import annotations

import numpy as np
import pytest
from reference import rel

from ddbsc import DiskBSpline, Gravity, Material, Simulation, assembly
from ddbsc.assembly import Assembly, AssemblyPlan, Grid
from ddbsc.assembly.backends import numba_gauss as kernels
from ddbsc.batched import BatchedReduction, BlockDiagonal, combination
from ddbsc.bench import strands_simulation
from ddbsc.dynamics.constraints import ConstantRadii, FixDisks, FixEnds, reduce
from ddbsc.errors import CurveError, ParameterError, SimulationError
from ddbsc.geometry.validity import StateCheck
from ddbsc.scenes.hair import hair_strands

pytestmark = pytest.mark.skipif(not kernels.AVAILABLE, reason="numba is not installed")

MATERIALS = {
    "proportional damping": Material(mu=1.0, gamma=0.5, alpha=5.0, beta=2.0),
    "all terms": Material(mu=1.3, gamma=0.2, alpha=(2.0, 0.7), beta=(0.5, 0.3, 0.2)),
    "callable densities": Material(
        mu=lambda u, v: 1.0 + u + 0.1 * v, gamma=lambda u, v: 0.3 + u * u, alpha=1.0, beta=0.1
    ),
    "tension only": Material(mu=1.0, alpha=1.0),
}


def curves(count: int = 3, degree: int = 3, disks: int = 7):
    rng = np.random.default_rng(7)
    out = []
    for s in range(count):
        x = np.linspace(0.0, 3.0, disks)
        y = 0.4 * np.sin(x + s) + 0.05 * rng.standard_normal(disks)
        r = 0.15 + 0.05 * rng.random(disks)
        out.append(DiskBSpline(np.column_stack([x, y, r]), degree=degree))
    return out


def stacked(cs) -> np.ndarray:
    return np.concatenate([c.p for c in cs])


@pytest.mark.parametrize("degree", [2, 3, 4, 5])
@pytest.mark.parametrize("name", list(MATERIALS))
def test_compiled_matrices_equal_the_numpy_kernels(degree, name):
    cs = curves(3, degree)
    material = MATERIALS[name]
    grid = Grid.gauss(cs[0].knots, 4, 5)
    plain = Assembly(AssemblyPlan(cs[0], material, grid, 3, kernel="numpy"), stacked(cs))
    fast = Assembly(AssemblyPlan(cs[0], material, grid, 3, kernel="numba"), stacked(cs))
    assert plain.plan.kernel == "numpy" and fast.plan.kernel == "numba"
    for m in ("M", "D", "K"):
        assert rel(getattr(fast, m), getattr(plain, m)) < 1e-12, m
    a0, a1 = plain.coefficients
    np.testing.assert_allclose(fast.coefficients[0], a0, atol=1e-13)
    np.testing.assert_allclose(fast.coefficients[1], a1, atol=1e-13)


@pytest.mark.parametrize("name", ["all terms", "callable densities"])
def test_compiled_vectors_equal_the_numpy_kernels(name):
    cs = curves(4)
    material = MATERIALS[name]
    rng = np.random.default_rng(3)
    pdot = rng.standard_normal(4 * 21)
    plain = Assembly(AssemblyPlan(cs[0], material, strands=4, kernel="numpy"), stacked(cs))
    fast = Assembly(AssemblyPlan(cs[0], material, strands=4), stacked(cs))
    # The inertia term: jets along p' against the complex step of the numpy path.
    assert rel(fast.inertia(pdot), plain.inertia(pdot)) < 1e-12
    assert (
        rel(fast.mass_projection(np.array([0.3, -9.81])), plain.mass_projection([0.3, -9.81]))
        < 1e-13
    )
    field = lambda u, v, t: np.stack([np.cos(3 * u) * v, u + 0 * v], axis=-1)  # noqa: E731
    assert rel(fast.distributed_force(field), plain.distributed_force(field)) < 1e-13
    values = rng.standard_normal((4,) + fast.grid.shape + (2,))
    assert rel(fast.field_force(values), plain.field_force(values)) < 1e-13
    assert fast.kinetic_energy(pdot) == pytest.approx(plain.kinetic_energy(pdot), rel=1e-12)
    assert fast.potential_energy() == pytest.approx(plain.potential_energy(), rel=1e-12)


def test_dense_blocks_equal_the_sparse_matrices():
    cs = curves(3)
    material = MATERIALS["all terms"]
    for kernel in ("numpy", "numba"):
        asm = Assembly(AssemblyPlan(cs[0], material, strands=3, kernel=kernel), stacked(cs))
        assert asm.plan.dense and asm.blocks is not None
        for name, block in zip("MDK", asm.blocks, strict=True):
            assert np.abs(block.toarray() - getattr(asm, name).toarray()).max() < 1e-13, name
    # Long curves and finite-difference grids keep only the sparse matrices.
    long = DiskBSpline(np.column_stack([np.linspace(0, 9, 40), np.zeros(40), np.full(40, 0.1)]))
    assert not AssemblyPlan(long, material).dense
    assert not AssemblyPlan(cs[0], material, (41, 11)).dense
    assert Assembly(AssemblyPlan(cs[0], material, (41, 11)), cs[0].p).blocks is None


def test_state_check_finds_a_vanishing_tangent_the_curve_refuses():
    good = DiskBSpline([[0, 0, 0.5], [1, 0, 0.5], [2, 0, 0.5]], degree=2)
    bad = np.array([0, 0, 0.5, 5, 0, 0.5, 2, 0, 0.5])  # c'(5/8) = 0
    check = StateCheck(good.knots, good.degree)
    check.check(good.p)
    with pytest.raises(CurveError, match="at u = 0.625") as err:
        check.check(bad)
    with pytest.raises(CurveError) as direct:
        DiskBSpline(bad.reshape(-1, 3), degree=2)
    assert str(direct.value) in str(err.value)  # the curve's own message


def test_block_diagonal_algebra_against_dense():
    rng = np.random.default_rng(0)
    a, b = rng.standard_normal((2, 3, 4, 4))
    A, B = BlockDiagonal(a), BlockDiagonal(b)
    dense = A.toarray()
    x = rng.standard_normal(12)
    np.testing.assert_allclose(A @ x, dense @ x, atol=1e-14)
    np.testing.assert_allclose((2.0 * A - B * 0.5 + A).toarray(), 3 * dense - 0.5 * B.toarray())
    spd = BlockDiagonal(np.matmul(a, a.transpose(0, 2, 1)) + 4 * np.eye(4))
    np.testing.assert_allclose(spd.toarray() @ spd.solve(x), x, atol=1e-12)
    G = rng.standard_normal((3, 4, 2))
    red = BatchedReduction(G, rng.standard_normal(12))
    gd = np.zeros((12, 6))
    for s in range(3):
        gd[4 * s : 4 * s + 4, 2 * s : 2 * s + 2] = G[s]
    np.testing.assert_allclose(red.reduce_matrix(A).toarray(), gd.T @ dense @ gd, atol=1e-13)
    np.testing.assert_allclose(red.reduce_vector(x), gd.T @ x, atol=1e-14)
    q = rng.standard_normal(6)
    np.testing.assert_allclose(red.expand(q), gd @ q + red.q0, atol=1e-14)


def test_singular_blocks_are_a_simulation_error_naming_the_block():
    blocks = np.stack([np.eye(3), np.zeros((3, 3)), np.eye(3)])
    with pytest.raises(SimulationError, match=r"singular \(block 1 of 3\)"):
        BlockDiagonal(blocks).solve(np.ones(9))
    many = np.stack([np.eye(3)] * 40)  # on numba's threads, and LAPACK's the same verdicts
    many[17, 1] = many[17, 0]
    many[23, 2, 2] = np.inf
    many[31] = 0.0
    for solve in (BlockDiagonal(many).solve, BlockDiagonal(many)._solve_lapack):
        with pytest.raises(SimulationError, match=r"non-finite entries \(block 23 of 40\)"):
            solve(np.ones(120))
    many[23, 2, 2] = 1.0
    for solve in (BlockDiagonal(many).solve, BlockDiagonal(many)._solve_lapack):
        with pytest.raises(SimulationError, match=r"singular \(block 17 of 40\)"):
            solve(np.ones(120))


@pytest.mark.parametrize("strands", [1, 300])
def test_compiled_lu_solves_as_lapack_does(strands):
    """The blocks' compiled LU (partial pivoting) against numpy's LAPACK solve, on step
    matrices of the benchmark strands and on random blocks conditioned up to 1e10: the
    same solutions to round-off times the condition number."""
    rng = np.random.default_rng(8)
    n = 12
    q, _ = np.linalg.qr(rng.standard_normal((strands, n, n)))
    cond = np.logspace(0, 10, strands) if strands > 1 else np.array([1e6])
    scales = np.exp(np.linspace(0.0, 1.0, n)[None, :] * np.log(cond)[:, None])
    blocks = np.einsum("sij,sj,skj->sik", q, scales, q)  # symmetric, cond up to 1e10
    blocks[:, 0] += rng.standard_normal((strands, n))  # and not symmetric: pivoting
    b = rng.standard_normal(strands * n)
    A = BlockDiagonal(blocks)
    got, want = A.solve(b), A._solve_lapack(b)
    error = np.abs(got - want).reshape(strands, n).max(axis=1)
    size = np.abs(want).reshape(strands, n).max(axis=1)
    conds = np.linalg.cond(blocks)
    assert np.all(error <= 1e-14 * conds * size)
    sim = strands_simulation(40)
    list(sim.run(3))
    a, rhs = sim.step_reduction.reduce_system(
        sim._asm.blocks[0] * 4.0 + sim._asm.blocks[2], sim.state.p
    )
    np.testing.assert_allclose(a.solve(rhs), a._solve_lapack(rhs), rtol=1e-12, atol=0)


def _run(n_steps: int, **kwargs) -> np.ndarray:
    cs = hair_strands(
        5, length=1.0, disks=8, spread=0.5, radius=0.02, direction=0.0, fan=30.0, taper=1.0
    )
    sim = Simulation(
        cs,
        Material(mu=1.0, gamma=0.5, alpha=5.0, beta=20.0),  # no folding: well conditioned
        constraints=[FixDisks([0, 1], "xy"), ConstantRadii()],
        forces=[Gravity([0.0, -9.81])],
        **kwargs,
    )
    states = list(sim.run(n_steps))
    return np.array([s.p for s in states]), np.array([[s.kinetic, s.potential] for s in states])


@pytest.mark.parametrize("scheme", ["implicit", "explicit"])
def test_simulation_fast_path_equals_the_plain_path(scheme, monkeypatch):
    dt = 0.008 if scheme == "implicit" else 1e-4
    fast, fast_e = _run(30, scheme=scheme, dt=dt)
    plain, plain_e = _run(30, scheme=scheme, dt=dt, kernel="numpy")
    monkeypatch.setattr(assembly.plan, "DENSE_MAX", 0)  # sparse matrices and LU, compiled kernels
    sparse, sparse_e = _run(30, scheme=scheme, dt=dt)
    scale = np.abs(plain).max()
    assert np.abs(fast - plain).max() < 1e-12 * scale
    assert np.abs(sparse - plain).max() < 1e-12 * scale
    np.testing.assert_allclose(fast_e, plain_e, rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(sparse_e, plain_e, rtol=1e-9, atol=1e-12)
    assert np.abs(fast[-1] - fast[0]).max() > 1e-3  # the strands did move


def test_strands_with_different_constraint_sizes_fall_back_to_sparse():
    cs = curves(2)
    sim = Simulation(
        cs,
        MATERIALS["all terms"],
        constraints=[[FixEnds()], [FixDisks([0], "xy")]],
        forces=[Gravity([0.0, -1.0])],
    )
    assert not sim._dense
    sim.step()


def test_kernel_choice_is_checked():
    with pytest.raises(ParameterError, match="kernel must be"):
        AssemblyPlan(curves(1)[0], MATERIALS["all terms"], kernel="fortran")


def test_threaded_kernel_equals_the_serial_one(monkeypatch):
    cs = curves(30)  # 30 strands x 4 spans: above and below the threshold
    material = MATERIALS["all terms"]
    plan = AssemblyPlan(cs[0], material, strands=30)
    p = stacked(cs).reshape(30, -1)
    monkeypatch.setattr(kernels, "PARALLEL_JOBS", 10**9)
    serial = plan.backend.compiled(p)
    monkeypatch.setattr(kernels, "PARALLEL_JOBS", 1)
    threaded = plan.backend.compiled(p)
    for a, b in zip(serial[0], threaded[0], strict=True):
        np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(serial[1], threaded[1])


@pytest.mark.parametrize("threads", [True, False])
def test_full_matrices_written_by_the_kernel_equal_the_plain_ones(threads, monkeypatch):
    """From PARALLEL_JOBS strands on, the kernel writes each strand's full matrices (one
    thread per strand: neighbouring spans add into the same entries)."""
    cs = curves(12)
    material = MATERIALS["callable densities"]
    plain = Assembly(AssemblyPlan(cs[0], material, strands=12, kernel="numpy"), stacked(cs))
    if not threads:  # the serial loop
        monkeypatch.setattr(kernels.numba, "get_num_threads", lambda: 1)
    fast = Assembly(AssemblyPlan(cs[0], material, strands=12), stacked(cs))
    assert fast.plan.backend.direct  # the direct path
    for name, a, b in zip("MDK", plain.blocks, fast.blocks, strict=True):
        assert np.abs(a.blocks - b.blocks).max() <= 1e-12 * np.abs(a.blocks).max(), name
        assert rel(getattr(fast, name), getattr(plain, name)) < 1e-12, name


def test_batch_default_grid_is_the_most_demanding_strands_rule():
    """The grid of a batch does not depend on the order of its strands."""
    thin = DiskBSpline([[0, 0, 0.1], [1, 0.2, 0.1], [2, 0, 0.1], [3, 0.2, 0.1]])
    fat = DiskBSpline([[0, 0, 0.2], [1, 0.3, 0.5], [2, 0, 1.0], [3, 0.3, 0.3]])
    m = MATERIALS["all terms"]
    shapes = {Simulation(cs, m).plan.grid.shape for cs in ([thin, fat], [fat, thin])}
    assert shapes == {assembly.default_grid(fat).shape}


def test_a_grid_of_another_knot_vector_is_refused():
    a = DiskBSpline([[0, 0, 0.1], [1, 0.2, 0.1], [2, 0, 0.1], [3, 0.2, 0.1], [4, 0, 0.1]])
    b = DiskBSpline(a.disks, knots=[0, 0, 0, 0, 0.8, 1, 1, 1, 1])
    for grid in (Grid.gauss(a.knots, 4, 4), Grid.knot_aligned(a.knots, 8, 5)):
        with pytest.raises(ParameterError, match="another knot vector"):
            AssemblyPlan(b, MATERIALS["all terms"], grid)
        AssemblyPlan(a, MATERIALS["all terms"], grid)


def test_simulations_in_several_python_threads_agree_with_one_alone():
    """Threaded callers (a threaded Dask worker) share the compiled kernels safely."""
    import threading

    def run(sims):
        for sim in sims:
            for _ in range(5):
                sim.step()

    ref = _hair_simulation()
    run([ref])
    sims = [_hair_simulation() for _ in range(4)]
    threads = [threading.Thread(target=run, args=([s],)) for s in sims]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for sim in sims:
        np.testing.assert_array_equal(sim.state.p, ref.state.p)


def _hair_simulation() -> Simulation:
    cs = hair_strands(
        8, length=1.0, disks=8, spread=0.5, radius=0.02, direction=0.0, fan=30.0, taper=1.0
    )
    return Simulation(
        cs,
        Material(mu=1.0, gamma=0.5, alpha=5.0, beta=20.0),
        constraints=[FixDisks([0, 1], "xy"), ConstantRadii()],
        forces=[Gravity([0.0, -9.81])],
    )


@pytest.mark.parametrize("strands", [1, 50])
def test_combination_is_the_sum_it_replaces_to_the_last_bit(strands):

    rng = np.random.default_rng(5)
    M, D, K = (BlockDiagonal(rng.standard_normal((strands, 24, 24))) for _ in range(3))
    dt = 0.0123
    three = combination(((4.0, M), (2.0 * dt, D), (4.0 * dt**2, K)))
    summed = 4.0 * M + (2.0 * dt) * D + (4.0 * dt**2) * K
    np.testing.assert_array_equal(three.blocks, summed.blocks)
    two = combination(((1.0, M), (0.5 * dt, D)))
    np.testing.assert_array_equal(two.blocks, (M + (0.5 * dt) * D).blocks)
    sparse = combination(((4.0, M.tocsr()), (2.0 * dt, D.tocsr())))
    np.testing.assert_array_equal(sparse.toarray(), (4.0 * M + (2.0 * dt) * D).toarray())


def test_proportional_damping_is_a_scaled_mass_never_written():
    """D = (gamma/mu) M of proportional damping: a ScaledBlockDiagonal of M whose blocks,
    products and sums are those of the written matrix (to round-off where the scaling
    moves), and the batched assembly's D equals the sparse assembly's."""
    from ddbsc.batched import ScaledBlockDiagonal, applied

    rng = np.random.default_rng(9)
    M, K = (BlockDiagonal(rng.standard_normal((120, 24, 24))) for _ in range(2))
    D = ScaledBlockDiagonal(M, 0.37)
    written = BlockDiagonal(0.37 * M.blocks)
    np.testing.assert_array_equal(D.blocks, written.blocks)
    x, y = rng.standard_normal((2, 120 * 24))
    np.testing.assert_allclose(D @ x, written @ x, rtol=0, atol=1e-14 * np.abs(written @ x).max())
    dt = 0.01
    got = combination(((4.0, M), (2.0 * dt, D), (4.0 * dt**2, K)))
    want = combination(((4.0, M), (2.0 * dt, written), (4.0 * dt**2, K)))
    np.testing.assert_allclose(got.blocks, want.blocks, rtol=0, atol=1e-15 * 8)
    got = applied(((8.0, M, x), (-4.0, M, y), (2.0 * dt, D, y)))
    want = 8.0 * (M @ x) - 4.0 * (M @ y) + (2.0 * dt) * (written @ y)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * np.abs(want).max())
    sparse = applied(((8.0, M.tocsr(), x), (2.0 * dt, written.tocsr(), y)))
    np.testing.assert_allclose(sparse, 8.0 * (M @ x) + 2.0 * dt * (written @ y), atol=1e-12)
    # the batched path of the benchmark strands keeps D as the scaled M: equal to assembled
    sim = strands_simulation(6)
    d = sim._asm.blocks[1]
    assert isinstance(d, ScaledBlockDiagonal) and d.base is sim._asm.blocks[0]
    np.testing.assert_allclose(d.toarray(), sim._asm.D.toarray(), rtol=0, atol=0)
    plan = AssemblyPlan(sim.state.curves[0], sim.material, sim.plan.grid, kernel="numpy")
    alone = Assembly(plan, sim.state.strands[0]).D.toarray()
    np.testing.assert_allclose(d.blocks[0], alone, rtol=0, atol=1e-13 * np.abs(alone).max())


def test_a_selecting_reduction_gathers_what_the_products_give():
    """Coordinate fixes alone: G only selects, and the reduction's gathers and scatters
    give the matrix products' numbers exactly; any other G takes the products."""
    from ddbsc import PinPoint

    rng = np.random.default_rng(6)
    cs = curves(4, 3, 7)
    fixes = [FixDisks([0, 1], "xy"), ConstantRadii()]
    parts = [reduce(fixes, c) for c in cs]
    red = BatchedReduction.from_parts(parts)
    assert red._free is not None
    plain = BatchedReduction.from_parts(parts)
    plain._free = None
    n = red.G.shape[1]
    A = BlockDiagonal(rng.standard_normal((4, n, n)))
    x = rng.standard_normal(4 * n)
    q = rng.standard_normal(4 * red.G.shape[2])
    np.testing.assert_array_equal(red.reduce_matrix(A).blocks, plain.reduce_matrix(A).blocks)
    np.testing.assert_array_equal(red.reduce_vector(x), plain.reduce_vector(x))
    np.testing.assert_array_equal(red.expand(q), plain.expand(q))
    for got, want in zip(red.reduce_system(A, x), plain.reduce_system(A, x), strict=True):
        np.testing.assert_array_equal(getattr(got, "blocks", got), getattr(want, "blocks", want))
    many = BatchedReduction.from_parts([reduce(fixes, cs[0])] * 120)  # on numba's threads
    A = BlockDiagonal(rng.standard_normal((120, n, n)))
    x = rng.standard_normal(120 * n)
    got_a, got_b = many.reduce_system(A, x)
    np.testing.assert_array_equal(got_a.blocks, many.reduce_matrix(A).blocks)
    np.testing.assert_array_equal(got_b, many.reduce_vector(x - A @ many.q0))
    # a combination not yet summed: its gathered entries summed in the same pass (the same
    # numbers), b - A q0 to round-off; its blocks, once read, are those of the sum
    from ddbsc.batched import ScaledBlockDiagonal

    K = BlockDiagonal(rng.standard_normal((120, n, n)))
    for terms in (
        ((4.0, A), (0.02, ScaledBlockDiagonal(A, 0.5)), (4e-4, K)),
        ((4.0, A), (0.02, K), (4e-4, BlockDiagonal(rng.standard_normal((120, n, n))))),
    ):
        lazy = combination(terms)
        got_a, got_b = many.reduce_system(lazy, x)
        assert lazy._blocks is None  # never summed whole
        summed = BlockDiagonal(sum(c * m.blocks for c, m in lazy.terms))
        want_b = many.reduce_vector(x - summed @ many.q0)
        np.testing.assert_allclose(got_a.blocks, many.reduce_matrix(summed).blocks, atol=1e-14)
        np.testing.assert_allclose(got_b, want_b, rtol=0, atol=1e-13 * np.abs(want_b).max())
        np.testing.assert_allclose(lazy @ x, summed @ x, atol=1e-12)
        np.testing.assert_array_equal(lazy.blocks, combination(lazy.terms).blocks)
    pinned = BatchedReduction.from_parts([reduce([FixEnds(), PinPoint(0.5)], c) for c in cs])
    assert pinned._free is None


def test_cubic_congruences_give_exactly_symmetric_blocks():
    """The fixed-size congruences of cubics take each pair (c', c) as the transpose of
    (c, c'): M and K come out exactly symmetric, and equal the generic congruence's (every
    pair computed) to round-off."""
    sim = strands_simulation(6)
    M, _, K = sim._asm.blocks[:3]
    for blocks in (M.blocks, K.blocks):
        np.testing.assert_array_equal(blocks, blocks.transpose(0, 2, 1))
    plan = AssemblyPlan(sim.state.curves[0], sim.material, sim.plan.grid, kernel="numpy")
    alone = Assembly(plan, sim.state.strands[0])
    for got, want in ((M.blocks[0], alone.M.toarray()), (K.blocks[0], alone.K.toarray())):
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-13 * np.abs(want).max())


def test_the_compiled_screen_of_states_agrees_with_the_numpy_checks():
    """``StateCheck.problem`` screens the usual state in one compiled pass: it passes
    exactly the coordinates the numpy checks pass, and the messages are theirs."""
    from ddbsc.geometry.curve import MAX_COORDINATE
    from ddbsc.geometry.validity import _plain_compiled

    rng = np.random.default_rng(10)
    cs = curves(3, 3, 6)
    check = StateCheck(cs[0].knots, 3, 3)
    good = np.concatenate([c.p for c in cs])
    assert _plain_compiled(good, MAX_COORDINATE) and check.problem(good) is None
    for value in (np.nan, np.inf, -np.inf, 0.0, -1e-3, 2 * MAX_COORDINATE, -2 * MAX_COORDINATE):
        for index in rng.choice(good.size, 4, replace=False):
            p = good.copy()
            p[index] = value
            plain = _plain_compiled(p, MAX_COORDINATE)
            numpy_ok = check._coordinate_problem(p) is None
            assert plain == numpy_ok, (value, index)
            if not numpy_ok:
                assert check.problem(p) == check._coordinate_problem(p)


def test_serial_and_threaded_kernels_are_cached_apart():
    """numba keys its cache on a function's name and line, not on ``parallel``: every
    threaded kernel is compiled from a function of its own name, or the first compile of
    either would be loaded for both (a serial kernel on numba's threads breaks the rule
    that keeps forked processes alive)."""
    import ddbsc.batched as batched

    for module in (batched, kernels):
        pairs = [n[: -len("_serial")] for n in dir(module) if n.endswith("_serial")]
        assert pairs
        for name in pairs:
            serial, threaded = (
                getattr(module, f"{name}_serial"),
                getattr(module, f"{name}_parallel", None),
            )
            if threaded is None:  # a kernel that only runs serially
                continue
            assert serial.py_func.__qualname__ != threaded.py_func.__qualname__, name
            assert threaded.targetoptions.get("parallel"), name
            assert not serial.targetoptions.get("parallel"), name
