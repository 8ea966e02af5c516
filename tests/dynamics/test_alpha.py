"""The second-order implicit scheme (generalized-alpha, ``scheme="alpha"``).

Held against a reference solution of the engine's own ODE, eq. (19), computed by
``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-12): an integrator that shares nothing with
the scheme but the right-hand side (M, D, K, f and the inertia term of the assembly).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ddbsc import (
    ConstantRadii,
    DiskBSpline,
    FixEnds,
    Gravity,
    Material,
    ParameterError,
    Simulation,
    modes,
    static_solve,
)
from ddbsc.assembly import Assembly, AssemblyPlan
from ddbsc.dynamics.constraints import reduce

MATERIAL = Material(mu=1.0, gamma=0.0, alpha=1.0, beta=0.2)
CONSTRAINTS = (FixEnds(), ConstantRadii())


def curves() -> dict[str, DiskBSpline]:
    x6, x7 = np.linspace(0, 3, 6), np.linspace(0, 3, 7)
    fat = [[0, 0, 0.3], [1, 0.3, 0.6], [2, -0.2, 1.0], [3, 0.3, 0.6], [4, 0.0, 0.3]]
    return {
        "thin": DiskBSpline(np.c_[x6, 0.05 * np.sin(x6), np.full(6, 0.05)]),
        "fat": DiskBSpline(fat),
        "quartic": DiskBSpline(np.c_[x7, 0.1 * np.sin(x7), 0.08 + 0.02 * np.cos(x7)], 4),
    }


@functools.cache
def release(name: str):
    """A smooth release: the force-free equilibrium displaced along its first mode by 5 %
    of the length, at rest; and the first mode's period T."""
    curve = curves()[name]
    equilibrium = static_solve(curve, MATERIAL, constraints=CONSTRAINTS).curve
    m = modes(equilibrium, MATERIAL, constraints=CONSTRAINTS, count=1)
    phi = m.shapes[:, 0]
    start = equilibrium.with_p(equilibrium.p + 0.15 * phi / np.abs(phi).max())
    return start, 2 * np.pi / m.frequencies[0]


def reference(curve, times) -> np.ndarray:
    """Positions (len(times), 3N) by solve_ivp on M q'' = G^T (f - K p - D p' - I p')."""
    red, plan = reduce(CONSTRAINTS, curve), AssemblyPlan(curve, MATERIAL)

    def rhs(t, y):
        q, qdot = np.split(y, 2)
        p, v = red.expand(q), red.expand_velocity(qdot)
        asm = Assembly(plan, p)
        force = -(asm.K @ p) - asm.D @ v - asm.inertia(v)
        mass = red.reduce_matrix(asm.M).toarray()
        return np.concatenate([qdot, np.linalg.solve(mass, red.reduce_vector(force))])

    y0 = np.concatenate([red.project(curve.p), np.zeros(red.free)])
    sol = solve_ivp(rhs, (0, times[-1]), y0, "DOP853", times, rtol=1e-12, atol=1e-13)
    assert sol.success
    return np.array([red.expand(q) for q in np.split(sol.y, 2)[0].T])


@pytest.mark.slow
@pytest.mark.parametrize("rho_inf", [1.0, 0.8])
@pytest.mark.parametrize("name", ["thin", "fat", "quartic"])
def test_alpha_is_second_order_against_a_tight_reference(name, rho_inf):
    start, period = release(name)
    divisions = (160, 320, 640)
    want = reference(start, np.linspace(0, period / 2, divisions[-1] // 2 + 1))
    motion = np.abs(want - want[0]).max()
    errors = []
    for n in divisions:
        sim = Simulation(
            start, MATERIAL, constraints=CONSTRAINTS, scheme="alpha", dt=period / n, rho_inf=rho_inf
        )
        got = np.array([sim.state.p] + [s.p for s in sim.run(n // 2)])
        errors.append(np.abs(got - want[:: divisions[-1] // n]).max() / motion)
        assert sim.newton_iterations / sim.state.step < 3.0
    order = np.polyfit(np.log(1.0 / np.array(divisions)), np.log(errors), 1)[0]
    assert order >= 1.8, (errors, order)
    assert errors[0] < 1e-2


def test_alpha_without_dissipation_conserves_energy_at_second_order():
    """rho_inf = 1, no damping, no load: the spread of T + U shrinks as dt^2."""
    start, period = release("fat")
    spreads = []
    for n in (80, 160, 320):
        sim = Simulation(
            start, MATERIAL, constraints=CONSTRAINTS, scheme="alpha", dt=period / n, rho_inf=1.0
        )
        energy = np.array([sim.state.energy] + [s.energy for s in sim.run(n)])
        spreads.append(np.ptp(energy) / energy[0])
    order = np.polyfit(np.log([1 / 80, 1 / 160, 1 / 320]), np.log(spreads), 1)[0]
    assert order >= 1.8, (spreads, order)


def test_alpha_dissipation_grows_as_rho_inf_falls():
    start, period = release("thin")
    loss = []
    for rho in (1.0, 0.6, 0.0):
        sim = Simulation(
            start, MATERIAL, constraints=CONSTRAINTS, scheme="alpha", dt=period / 20, rho_inf=rho
        )
        e0 = sim.state.energy
        loss.append(e0 - list(sim.run(60))[-1].energy)
    assert loss[0] < loss[1] < loss[2]


def test_alpha_resumes_from_a_checkpoint_exactly():
    start, period = release("thin")
    kwargs = {"constraints": CONSTRAINTS, "scheme": "alpha", "dt": period / 50,
              "forces": [Gravity([0, -1])]}  # fmt: skip
    sim = Simulation(start, MATERIAL, **kwargs)
    for _ in sim.run(7):
        pass
    saved = sim.checkpoint()
    tail = [s.p for s in sim.run(5)]
    other = Simulation(start, MATERIAL, **kwargs)
    other.restore(saved)
    assert np.array_equal(np.array(tail), np.array([s.p for s in other.run(5)]))


@pytest.mark.parametrize(
    "kwargs",
    [
        {"rho_inf": 1.5},
        {"rho_inf": -0.1},
        {"rho_inf": float("nan")},
        {"newton_tol": 0},
        {"max_newton": 0},
        {"inertia": "paper"},
        {"mass": "extrapolate"},
    ],
)
def test_alpha_refuses_bad_options(kwargs):
    with pytest.raises(ParameterError):
        Simulation(curves()["thin"], MATERIAL, scheme="alpha", **kwargs)
