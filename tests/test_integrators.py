"""Time stepping (section 6.2): rest states, energy, convergence orders, constraints, failures."""

from __future__ import annotations

import copy
import itertools

import numpy as np
import pytest
import scipy.sparse as sp

from ddbsc import DiskBSpline, DiskForce, Gravity, Material, Simulation, SimulationError, modes
from ddbsc.assembly import Assembly, assemble
from ddbsc.dynamics.constraints import ConstantRadii, FixEnds, PinPoint, reduce
from ddbsc.dynamics.integrators import INERTIA, MASS, SCHEMES
from ddbsc.dynamics.simulation import HINT

GRID = (41, 11)


def wave(n: int = 6, radius: float = 0.5) -> DiskBSpline:
    x = np.linspace(0.0, 5.0, n)
    return DiskBSpline(np.c_[x, 0.3 * np.sin(x), np.full(n, radius)], 3)


def order(hs, errs) -> float:
    return float(np.polyfit(np.log(hs), np.log(errs), 1)[0])


# -- rest state (erratum 2) ----------------------------------------------------------------
CONSTRAINTS = {
    "free": lambda: [],
    "ends": lambda: [FixEnds()],
    "radii": lambda: [ConstantRadii()],
    "pin": lambda: [PinPoint(0.37)],
    "ends+radii": lambda: [FixEnds("xyr"), ConstantRadii()],
}


@pytest.mark.parametrize("gamma", [0.0, 0.7])
@pytest.mark.parametrize("constraints", list(CONSTRAINTS))
def test_rest_state_stays_at_rest_under_every_integrator(constraints, gamma):
    curve = wave()
    material = Material(mu=1.3, gamma=gamma, alpha=0.0, beta=0.0)
    scale = np.abs(curve.p).max()
    variants = [
        v
        for v in itertools.product(SCHEMES, INERTIA, MASS)
        if v[0] != "alpha" or v[1:] == ("consistent", "current")  # alpha has one form
    ]
    for scheme, inertia, mass in variants:
        sim = Simulation(
            curve,
            material,
            constraints=CONSTRAINTS[constraints](),
            scheme=scheme,
            inertia=inertia,
            mass=mass,
            dt=0.01,
            grid=GRID,
        )
        moved = max(np.abs(s.p - curve.p).max() for s in sim.run(6))
        assert moved < 1e-12 * scale, (scheme, inertia, mass, moved)
        assert sim.state.kinetic < 1e-20


def _implicit_paper_step(asm, red, p, p_prev, dt, sign):
    """Eq. (23), the implicit step in generalized coordinates, written out from M, D, K.

    With ``p = G q + q0`` substituted into eq. (22) (paper's inertia term S), the terms in
    q0 collect to ``(8 - 3 - 4) M q0 = + M q0`` and ``- 4 dt^2 K q0``. ``sign=+1`` is that
    derivation; ``sign=-1`` is the sign printed in the paper.
    """
    g, q0 = red.G, red.q0
    m, d, k = asm.M, asm.D, asm.K
    q, q_prev = red.project(p), red.project(p_prev)
    s_prev = asm.mass_projection(asm.plan.region_points(p_prev))
    lhs = g.T @ (4 * m + 2 * dt * d + 4 * dt**2 * k) @ g
    rhs = g.T @ (
        8 * m @ (g @ q)
        - 3 * m @ (g @ q_prev)
        + 2 * dt * d @ (g @ q_prev)
        - s_prev
        + sign * (m @ q0)
        - 4 * dt**2 * (k @ q0)
    )
    return red.expand(sp.linalg.spsolve(sp.csc_matrix(lhs), rhs))


def test_printed_sign_of_eq23_does_not_stay_at_rest():
    curve = wave()
    material = Material(mu=1.0, gamma=0.5)
    constraints = [FixEnds(), ConstantRadii()]
    red = reduce(constraints, curve)
    asm = assemble(curve, material, GRID)
    p, dt = curve.p, 0.01
    derived = _implicit_paper_step(asm, red, p, p, dt, +1.0)
    printed = _implicit_paper_step(asm, red, p, p, dt, -1.0)
    scale = np.abs(p).max()
    sim = Simulation(curve, material, constraints=constraints, dt=dt, inertia="paper", grid=GRID)
    engine = sim.step().p
    print(
        f"eq. (23) at rest: derived sign moves {np.abs(derived - p).max():.2e}, "
        f"printed sign moves {np.abs(printed - p).max():.2e}"
    )
    assert np.abs(derived - p).max() < 1e-12 * scale
    np.testing.assert_allclose(engine, derived, rtol=0, atol=1e-12 * scale)
    assert np.abs(printed - p).max() > 1e-2 * scale


# -- energy --------------------------------------------------------------------------------
CONS = (FixEnds(), ConstantRadii())
MATERIAL = Material(mu=1.0, gamma=0.0, alpha=1.0, beta=0.01)


@pytest.fixture(scope="module")
def mode_velocity():
    """Initial velocity: the first transverse (y-dominant) mode, peak speed 1.5."""
    curve = wave()
    shapes = modes(curve, MATERIAL, constraints=CONS, grid=GRID, count=4).shapes
    ydom = [k for k in range(4) if np.abs(shapes[1::3, k]).sum() > np.abs(shapes[0::3, k]).sum()]
    v = shapes[:, ydom[0]]
    return 1.5 * v / np.abs(v).max()


def _run(scheme, dt, steps, velocity, **kw):
    sim = Simulation(
        wave(), MATERIAL, constraints=CONS, scheme=scheme, dt=dt, grid=GRID, velocity=velocity, **kw
    )
    return sim, [sim.state, *sim.run(steps)]


def _spread(e) -> float:
    e = np.asarray(e)
    return float((e.max() - e.min()) / e[0])


def _central_energy(sim, states, dt) -> np.ndarray:
    """T + U with the central velocity (p+ - p-) / (2 dt): the same measure for every scheme."""
    out = []
    for a, b, c in zip(states, states[1:], states[2:], strict=False):
        asm = Assembly(sim.plan, b.p)
        out.append(asm.kinetic_energy((c.p - a.p) / (2 * dt)) + asm.potential_energy())
    return np.array(out)


def test_explicit_consistent_conserves_energy(mode_velocity):
    _, states = _run("explicit", 1e-3, 1000, mode_velocity)
    energy = [s.energy for s in states]
    print(
        f"explicit consistent, 1000 steps of 1e-3: relative spread of T + U {_spread(energy):.2e}"
    )
    assert energy[0] > 0.1
    assert _spread(energy) < 1e-3


def test_explicit_energy_error_shrinks_at_second_order_and_papers_does_not(mode_velocity):
    """Erratum 3: eq. (24) keeps half of I p', so its energy error has a limit as dt -> 0."""
    dts = np.array([2e-3, 1e-3, 5e-4])
    ours, paper = [], []
    for dt in dts:
        steps = int(round(0.15 / dt))
        _, states = _run("explicit", dt, steps, mode_velocity)
        ours.append(_spread([s.energy for s in states]))
        sim, states = _run("explicit", dt, steps, mode_velocity, inertia="paper")
        paper.append(_spread(_central_energy(sim, states, dt)))
    print(f"explicit consistent: energy spreads {np.array(ours)}, order {order(dts, ours):.2f}")
    print(f"explicit paper (24): energy spreads {np.array(paper)}, order {order(dts, paper):.2f}")
    assert 1.7 < order(dts, ours) < 2.5
    assert paper[-1] > 0.8 * paper[0] and abs(order(dts, paper)) < 0.3
    assert paper[-1] > 50 * ours[-1]


@pytest.mark.parametrize("mass", MASS)
def test_implicit_never_gains_energy(mode_velocity, mass):
    """The consistent implicit scheme. (The paper's literal eq. (22), with an eighth of I p',
    is left out: in this run its T + U rises by up to 6e-4 in one step.)"""
    inertia = "consistent"
    _, states = _run("implicit", 2e-3, 250, mode_velocity, inertia=inertia, mass=mass)
    energy = np.array([s.energy for s in states])
    rise = np.diff(energy).max() / energy[0]
    print(
        f"implicit {inertia}/{mass}: lost {1 - energy[-1] / energy[0]:.3f} of T + U, "
        f"largest step rise {rise:.2e}"
    )
    assert rise <= 1e-12
    assert energy[-1] < energy[0]


@pytest.mark.parametrize("scheme,expected", [("explicit", (1.8, 2.3)), ("implicit", (0.8, 1.3))])
def test_energy_balance_with_damping_and_work(scheme, expected):
    """T + U + dissipated - work stays constant up to the scheme's order (State bookkeeping)."""
    material = Material(mu=1.0, gamma=0.5, alpha=1.0, beta=0.01)
    dts = np.array([2e-3, 1e-3, 5e-4])
    drifts = []
    for dt in dts:
        sim = Simulation(
            wave(),
            material,
            constraints=CONS,
            forces=[Gravity([0.0, -2.0])],
            scheme=scheme,
            dt=float(dt),
            grid=GRID,
        )
        states = [sim.state, *sim.run(int(round(0.15 / dt)))]
        balance = np.array([s.energy + s.dissipated - s.work for s in states])
        drifts.append(np.abs(balance - balance[0]).max() / states[-1].work)
        assert states[-1].work > 0.1 and states[-1].dissipated > 0.1
    slope = order(dts, drifts)
    print(f"{scheme}: energy balance drift / work {np.array(drifts)}, order {slope:.2f}")
    assert expected[0] < slope < expected[1]


# -- trajectory convergence ----------------------------------------------------------------
@pytest.mark.parametrize(
    "scheme,inertia,mass,expected",
    [
        ("explicit", "consistent", "current", (1.8, 2.3)),
        ("implicit", "consistent", "current", (0.8, 1.3)),
        ("implicit", "consistent", "extrapolate", (0.8, 1.3)),
    ],
)
def test_trajectory_converges_at_the_order_of_the_scheme(
    mode_velocity, scheme, inertia, mass, expected
):
    """Richardson differences |p(dt) - p(dt/2)| at t = 0.4, under gravity."""
    dts = np.array([8e-3, 4e-3, 2e-3, 1e-3])
    finals = []
    for dt in dts:
        sim = Simulation(
            wave(),
            MATERIAL,
            constraints=CONS,
            forces=[Gravity([0.0, -1.0])],
            scheme=scheme,
            inertia=inertia,
            mass=mass,
            dt=float(dt),
            grid=GRID,
            velocity=mode_velocity,
        )
        finals.append(list(sim.run(int(round(0.4 / dt))))[-1].p)
    diffs = [np.abs(a - b).max() for a, b in zip(finals, finals[1:], strict=False)]
    slope = order(dts[:-1], diffs)
    print(f"{scheme} {inertia}/{mass}: differences {np.array(diffs)}, order {slope:.2f}")
    assert expected[0] < slope < expected[1]


# -- constrained solve == removal of the fixed coordinates ---------------------------------
def test_constrained_implicit_equals_deleting_fixed_rows():
    curve = wave(7, radius=0.3)
    material = Material(mu=1.2, gamma=0.3, alpha=2.0, beta=0.05)
    forces = [Gravity([0.0, -3.0]), DiskForce(3, [0.5, 0.0, 0.0])]
    dt, steps = 0.01, 15
    sim = Simulation(curve, material, constraints=[FixEnds()], forces=forces, dt=dt, grid=GRID)
    engine = [s.p for s in sim.run(steps)]

    n = curve.p.size
    fixed = np.array([0, 1, n - 3, n - 2])
    free = np.setdiff1d(np.arange(n), fixed)
    p_prev, p = curve.p.copy(), curve.p.copy()
    for k in range(steps):
        c = curve.with_p(p)
        asm = assemble(c, material, GRID)
        f = sum(force.generalized(c, asm, k * dt) for force in forces)
        m, d, kk = (x.toarray() for x in (asm.M, asm.D, asm.K))
        a = 4 * m + 2 * dt * d + 4 * dt**2 * kk
        b = 4 * dt**2 * (f - asm.inertia((p - p_prev) / dt)) + 8 * m @ p - 4 * m @ p_prev
        b += 2 * dt * d @ p_prev
        p_new = p.copy()
        rhs = b[free] - a[np.ix_(free, fixed)] @ p[fixed]
        p_new[free] = np.linalg.solve(a[np.ix_(free, free)], rhs)
        p_prev, p = p, p_new
        np.testing.assert_allclose(engine[k], p, rtol=0, atol=1e-11 * np.abs(p).max())
    assert np.abs(p - curve.p).max() > 1e-3  # it did move


# -- failures ------------------------------------------------------------------------------
def _collect(sim, steps):
    kept = []
    with pytest.raises(SimulationError) as info:
        for state in sim.run(steps):
            kept.append((state, copy.deepcopy(state.p)))
    return info.value, kept


@pytest.mark.filterwarnings("ignore::RuntimeWarning")
def test_explicit_instability_is_reported_with_step_time_and_hint():
    dt = 0.2
    sim = Simulation(
        wave(),
        Material(mu=1.0, alpha=50.0, beta=1.0),
        constraints=[FixEnds(), ConstantRadii()],
        scheme="explicit",
        dt=dt,
        grid=GRID,
        velocity=0.1 * np.tile([0.0, 1.0, 0.0], 6),
        monitor=False,  # the state checks alone (the monitor stops it at step 1: test_monitor)
    )
    err, kept = _collect(sim, 500)
    print(f"explicit blow-up: {err}")
    assert err.step == len(kept) + 1 and err.step > 1
    assert err.time == pytest.approx(err.step * dt)
    assert f"step {err.step}" in str(err) and f"t = {err.time:.6g}" in str(err)
    assert HINT in str(err)
    for i, (state, p_copy) in enumerate(kept):
        assert state.step == i + 1 and np.all(np.isfinite(state.p))
        np.testing.assert_array_equal(state.p, p_copy)
    assert sim.state.step == err.step - 1


def test_radius_driven_to_zero_names_the_disk():
    dt = 0.01
    sim = Simulation(
        wave(radius=0.2),
        Material(mu=1.0, gamma=1.0, alpha=0.5),
        constraints=[FixEnds()],
        forces=[DiskForce(3, [0.0, 0.0, -5.0])],
        dt=dt,
        grid=GRID,
    )
    err, kept = _collect(sim, 200)
    print(f"radius failure: {err}")
    assert "radius of disk 3" in str(err) and "<= 0" in str(err)
    assert f"step {err.step}" in str(err) and HINT in str(err)
    assert all(np.all(s.p[2::3] > 0) for s, _ in kept)
    assert err.step == len(kept) + 1 and err.step > 2


def test_free_radii_under_strong_tension_lose_the_region():
    """docs/math.md, "Free radii contract": tension shrinks the radii until the envelope is lost."""
    sim = Simulation(
        wave(),
        Material(mu=1.0, alpha=20.0),
        constraints=[FixEnds()],
        scheme="explicit",
        dt=0.002,
        grid=GRID,
    )
    err, kept = _collect(sim, 2000)
    print(f"free radii under tension: {err}")
    assert "region lost" in str(err) and "u = " in str(err) and HINT in str(err)
    assert f"step {err.step}" in str(err) and err.step == len(kept) + 1 > 2
    assert kept[-1][0].p[2::3].min() < 0.5  # the radii did contract
