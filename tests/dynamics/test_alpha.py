"""The second-order implicit scheme (generalized-alpha, ``scheme="alpha"``).

Held against a reference solution of the engine's own ODE, eq. (19), computed by
``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-12;
:func:`validation.references.reference_solution`): an integrator that shares nothing with
the scheme but the right-hand side (M, D, K, f and the inertia term of the assembly).
"""

from __future__ import annotations

import functools

import numpy as np
import pytest

from ddbsc import (
    ConstantRadii,
    DiskBSpline,
    FixEnds,
    Gravity,
    Material,
    ParameterError,
    Simulation,
    SimulationError,
    modes,
    static_solve,
)
from ddbsc.dynamics.schemes import GeneralizedAlpha
from validation.common import release_curves
from validation.references import reference_solution

MATERIAL = Material(mu=1.0, gamma=0.0, alpha=1.0, beta=0.2)
CONSTRAINTS = (FixEnds(), ConstantRadii())


@functools.cache
def release(name: str):
    """A smooth release: the force-free equilibrium displaced along its first mode by 5 %
    of the length, at rest; and the first mode's period T."""
    curve = release_curves()[name]
    equilibrium = static_solve(curve, MATERIAL, constraints=CONSTRAINTS).curve
    m = modes(equilibrium, MATERIAL, constraints=CONSTRAINTS, count=1)
    phi = m.shapes[:, 0]
    start = equilibrium.with_p(equilibrium.p + 0.15 * phi / np.abs(phi).max())
    return start, 2 * np.pi / m.frequencies[0]


@pytest.mark.slow
@pytest.mark.parametrize("rho_inf", [1.0, 0.8])
@pytest.mark.parametrize("name", ["thin", "fat", "quartic"])
def test_alpha_is_second_order_against_a_tight_reference(name, rho_inf):
    start, period = release(name)
    divisions = (160, 320, 640)
    times = np.linspace(0, period / 2, divisions[-1] // 2 + 1)
    want = reference_solution(start, MATERIAL, times, constraints=CONSTRAINTS)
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
        Simulation(release_curves()["thin"], MATERIAL, scheme="alpha", **kwargs)


# -- the stiff transient: a whip Newton on the fast Jacobian cannot follow ----------------------
TRANSIENT_MATERIAL = Material(mu=1.0, gamma=0.0, alpha=1.0, beta=0.01)


def transient(**kw) -> Simulation:
    """The stiff transient of the validation report (the second-order scheme), at rest
    from 10 cubic disks on [0, 3]; ``dt`` a fraction of the first period at the start."""
    x = np.linspace(0.0, 3.0, 10)
    curve = DiskBSpline(np.c_[x, 0.5 * np.sin(np.pi * x / 3.0), np.full(10, 0.05)])
    period = 2 * np.pi / modes(curve, TRANSIENT_MATERIAL, constraints=CONSTRAINTS).frequencies[0]
    kw.setdefault("dt", period / 160)
    return Simulation(curve, TRANSIENT_MATERIAL, constraints=CONSTRAINTS, scheme="alpha", **kw)


@pytest.mark.parametrize("rho_inf", [1.0, 0.5])
def test_whole_jacobian_correction_is_newtons_on_central_differences(rho_inf):
    """The correction of a stalled step (directional differences of ``M a + D v + I v``,
    GMRES) against Newton's on the central-difference Jacobian of the whole residual,
    during the whip (where the fast Jacobian's left-out terms matter most)."""
    sim = transient(rho_inf=rho_inf)
    for _ in sim.run(40):
        pass
    red, dt = sim.step_reduction, sim.dt
    p0, v0, a0, t = sim._p, sim.state.velocity, sim._a, sim.state.time + dt

    def residual(p):
        asm, f, _ = sim._assemble_tangent(p, t)
        return sim._scheme.inertial_force(sim, p, p0, v0, a0, t, red) + asm.elastic_force - f

    p = p0 + dt * v0
    asm, f, tangent = sim._assemble_tangent(p, t)
    mats = sim._matrices(asm, f)
    jacobian = sim._alpha.jacobian(mats.M, mats.D, tangent, dt)
    r = residual(p)
    dq = sim._scheme.exact_correction(sim, red, jacobian, tangent, p, p0, v0, a0, t, r)
    h, basis = 1e-6, np.eye(dq.size)
    directions = [red.expand_velocity(e) for e in basis]
    columns = [red.reduce_vector(residual(p + h * g) - residual(p - h * g)) / (2 * h)
               for g in directions]  # fmt: skip
    whole = np.array(columns).T
    expected = np.linalg.solve(whole, -red.reduce_vector(r))
    fast = np.linalg.solve(red.reduce_matrix(jacobian).toarray(), -red.reduce_vector(r))
    error = np.abs(dq - expected).max() / np.abs(expected).max()
    assert error < 1e-5, error  # measured 1.8e-7 (rho_inf 1), 2.0e-7 (0.5)
    # the fast Jacobian's correction differs by 9e-3 and 4e-3 of it
    assert np.abs(fast - expected).max() / np.abs(expected).max() > 100 * error


def _run_past_the_whip(sim, steps):
    """Run; a stop may come from the monitor (the scheme's own error at this dt creates
    energy at the whip), never from Newton. Returns the step reached."""
    try:
        for _ in sim.run(steps):
            pass
    except SimulationError as err:
        assert "Newton" not in str(err) and "created energy" in str(err), str(err)
    return sim.state.step


@pytest.mark.parametrize(("rho_inf", "divisions"), [(1.0, 160), (0.8, 160), (1.0, 640)], ids=str)
def test_newton_gets_through_the_whip_of_the_stiff_transient(rho_inf, divisions):
    """Before: Newton failed at the whip (t ~ 0.49, omega_max 24 times its start; step 45
    of 80 at T/160, 164 at T/640), with or without the left-out Jacobian terms. Now the
    stalled steps take the whole Jacobian and a step Newton cannot solve is taken in halves;
    what may still stop the run is the monitor (at T/160 the scheme's own error is 5.6 % of
    the motion at step 10 and 13 % before the whip, against a DOP853 reference). Where the
    run stops depends on the grid and on round-off (the whip amplifies differences), so the
    test asks only that it gets past the whip and that Newton is not what stops it."""
    sim = transient(rho_inf=rho_inf)
    if divisions != 160:
        sim = transient(rho_inf=rho_inf, dt=sim.dt * 160 / divisions)
    reached = _run_past_the_whip(sim, divisions // 2)
    assert reached * sim.dt > 0.48  # at least up to the whip


def test_smooth_release_keeps_the_fast_path(monkeypatch):
    """Where Newton contracts quickly, no step takes the whole Jacobian or substeps."""
    calls = []
    original = GeneralizedAlpha.exact_correction

    def counted(self, sim, *args):
        calls.append(sim.state.step)
        return original(self, sim, *args)

    monkeypatch.setattr(GeneralizedAlpha, "exact_correction", counted)
    start, period = release("fat")
    sim = Simulation(start, MATERIAL, constraints=CONSTRAINTS, scheme="alpha", dt=period / 160)
    for _ in sim.run(80):
        pass
    assert calls == [] and sim.substeps == sim.rejected == 0
