"""Driven anchors: disks moved along a prescribed rigid motion (``FixDisks(path=RigidPath)``).

The motion of a carried strand is checked against things the schemes do not share:

- the path's own velocity and acceleration against central differences of its positions;
- the equivalence principle: a root carried with constant acceleration ``A`` moves the strand,
  relative to the root, exactly as gravity ``-A`` does with the root held (the region's
  translation is ``J e = d`` for a translation ``e`` of every disk, so gravity's generalized
  force is ``M e``; the equations in the carried frame are the same);
- ``scipy.integrate.solve_ivp`` (DOP853, rtol 1e-12) on the free coordinates' equations with
  the driven ones' exact accelerations, reached at second order by the explicit scheme and by
  alpha (fitted slopes);
- the energy balance ``E + dissipated - work = E(0)`` with the driving's work counted,
  closing at second order under alpha.
"""

from __future__ import annotations

import functools

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from ddbsc import (
    ConstantRadii,
    ConstraintError,
    DiskBSpline,
    FixDisks,
    Gravity,
    LinearConstraint,
    Material,
    RigidPath,
    Simulation,
)
from ddbsc.assembly import Assembly

x6 = np.linspace(0.0, 1.0, 6)
STRAND = DiskBSpline(np.c_[1.0 + x6, 0.1 * x6**2, np.full(6, 0.03)])
MATERIAL = Material.rod(STRAND, mass=1.0, stretching=100.0, bending=0.05, damping=0.0)
TURN = RigidPath([0.0, 0.4, 1.0], x=[0.0, 0.1, 0.1], angle=[0.0, 45.0, 30.0], center=(0, 0))
T_END = 0.3


PAPER = Material(mu=1.0, gamma=0.0, alpha=0.5, beta=0.01)  # the paper's energy, no rest shape


def carried(path=TURN, material=MATERIAL, **options):
    constraints = [FixDisks([0, 1], "xy", path=path), ConstantRadii()]
    options.setdefault("rest", "initial")
    return Simulation(STRAND, material, constraints=constraints, **options)


# -- the path ---------------------------------------------------------------------------


@pytest.mark.parametrize("interpolation", ["smooth", "linear"])
def test_path_passes_through_its_keyframes(interpolation):
    path = RigidPath([0, 1, 3], x=[0, 2, 1], y=[1, 0, 0], angle=[0, 90, 45],
                     interpolation=interpolation)  # fmt: skip
    keys = ((0, (0, 1, 0)), (1, (2, 0, 90)), (3, (1, 0, 45)), (-1, (0, 1, 0)), (9, (1, 0, 45)))
    for t, want in keys:
        assert path.at(t) == pytest.approx(want, abs=1e-14)


def test_smooth_path_starts_and_stops_at_rest_without_acceleration():
    path = RigidPath([0, 1, 3], x=[0, 2, 1], angle=[0, 90, 45])
    for t in (0.0, 3.0, -1.0, 5.0):
        assert np.abs(path.at(t, 1)).max() < 1e-12
        assert np.abs(path.at(t, 2)).max() < 1e-12
    # monotone between keys that rise then fall (no overshoot past a key)
    xs = [path.at(t)[0] for t in np.linspace(0, 3, 301)]
    assert max(xs) <= 2.0 + 1e-12 and min(xs) >= -1e-12


@pytest.mark.parametrize(
    "path",
    [
        RigidPath([0, 1, 3], x=[0, 2, 1], y=[0, -1, 0.5], angle=[0, 90, 45], center=(0.3, -0.2)),
        RigidPath([0, 2], angle=[0, 180]),  # centre: the held disks' centroid
        RigidPath(motion=lambda t: (np.sin(t), t**2, 30 * np.cos(2 * t))),
    ],
)
def test_path_velocity_and_acceleration_are_the_derivatives_of_its_positions(path):
    rest = np.array([[1.0, 0.0], [1.2, 0.3], [0.7, -0.4]])
    h = 1e-4
    for t in (0.37, 0.9, 1.6):
        x = [path.positions(rest, t + k * h) for k in (-2, -1, 0, 1, 2)]
        velocity = (x[0] - 8 * x[1] + 8 * x[3] - x[4]) / (12 * h)
        acceleration = (-x[0] + 16 * x[1] - 30 * x[2] + 16 * x[3] - x[4]) / (12 * h**2)
        assert np.allclose(path.positions(rest, t, 1), velocity, rtol=0, atol=1e-7)
        assert np.allclose(path.positions(rest, t, 2), acceleration, rtol=0, atol=1e-4)


def test_path_rotates_rigidly_about_its_centre():
    rest = np.array([[1.0, 0.0], [2.0, 0.0]])
    path = RigidPath([0, 1], angle=[0, 90], center=(0, 0))
    assert np.allclose(path.positions(rest, 1.0), [[0, 1], [0, 2]], atol=1e-15)
    distances = np.linalg.norm(np.diff(path.positions(rest, 0.4), axis=0))
    assert distances == pytest.approx(1.0, rel=1e-15)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"times": [0, 1], "angle": [0, 1], "interpolation": "cubic"}, "interpolation"),
        ({"times": [0, 0], "angle": [0, 1]}, "increasing"),
        ({"times": [0, np.nan]}, "increasing"),
        ({"times": [0, 1], "x": [0, 1, 2]}, "x needs 2 finite values"),
        ({"times": [0, 1], "angle": [0, np.inf]}, "angle needs 2"),
        ({"motion": 3}, "callable"),
        ({"times": [0, 1], "center": (1, 2, 3)}, "center"),
    ],
)
def test_path_refuses_bad_keyframes(kwargs, match):
    with pytest.raises(ConstraintError, match=match):
        RigidPath(**kwargs)


def test_fix_disks_refuses_a_path_of_another_kind():
    with pytest.raises(ConstraintError, match="RigidPath"):
        FixDisks([0], "xy", path=lambda t: (0, 0, 0))


def test_a_path_may_not_move_coordinates_a_general_equation_uses():
    a = np.zeros((1, STRAND.p.size))
    a[0, 0], a[0, 3] = 1.0, -1.0  # x0 = x1
    cons = [FixDisks([0], "x", path=TURN), LinearConstraint(a, [0.0])]
    with pytest.raises(ConstraintError, match="general equation"):
        Simulation(STRAND, MATERIAL, constraints=cons)


# -- carried strands --------------------------------------------------------------------


@pytest.mark.parametrize("scheme, dt", [("explicit", 2e-4), ("implicit", 1e-3), ("alpha", 1e-3)])
def test_driven_disks_are_where_their_path_is_at_every_step(scheme, dt):
    sim = carried(scheme=scheme, dt=dt)
    rest = STRAND.disks[:2, :2]
    for state in sim.run(60):
        want = TURN.positions(rest, state.time)
        assert np.array_equal(state.p[[0, 1, 3, 4]], want.ravel())
        assert np.array_equal(state.p[2::3], STRAND.p[2::3])  # radii held


@pytest.mark.parametrize("scheme, dt", [("explicit", 2e-4), ("implicit", 1e-3), ("alpha", 1e-3)])
@pytest.mark.parametrize("rest", [None, "initial"])
def test_a_root_carried_with_constant_acceleration_is_gravity_the_other_way(scheme, dt, rest):
    accel = np.array([3.0, -2.0])
    carry = RigidPath(motion=lambda t: (0.5 * accel[0] * t * t, 0.5 * accel[1] * t * t, 0.0))
    material = MATERIAL if rest else PAPER
    sim = carried(carry, material, scheme=scheme, dt=dt, rest=rest)
    held = Simulation(STRAND, material, constraints=[FixDisks([0, 1], "xy"), ConstantRadii()],
                      forces=[Gravity(-accel)], scheme=scheme, dt=dt, rest=rest)  # fmt: skip
    for a, b in zip(sim.run(80), held.run(80), strict=True):
        shift = np.tile([*(0.5 * accel * a.time**2), 0.0], STRAND.n_disks)
        gap = np.abs(a.p - shift - b.p).max()
        if scheme == "implicit":
            # Its start p- = p - dt v holds the free coordinates without acceleration for
            # the first step: in the carried frame a velocity A dt / 2 (first order, as is
            # the scheme), which the held frame does not have.
            assert gap < 0.6 * np.abs(accel).max() * dt * a.time
        else:
            assert gap < 1e-9 * np.abs(b.p).max()


@pytest.mark.parametrize("scheme", ["explicit", "alpha"])
def test_several_carried_strands_step_as_each_alone(scheme):
    """The batched path (several strands) drives each strand's own disks."""
    other = STRAND.with_p(STRAND.p + np.tile([0.0, 0.5, 0.0], STRAND.n_disks))
    spin = RigidPath([0.0, 0.3], angle=[0.0, -40.0], center=(0, 0))
    paths = [TURN, spin]
    dt = 2e-4 if scheme == "explicit" else 1e-3
    both = Simulation(
        [STRAND, other],
        MATERIAL,
        constraints=[[FixDisks([0, 1], "xy", path=p), ConstantRadii()] for p in paths],
        scheme=scheme,
        dt=dt,
        rest="initial",
    )
    alone = [
        Simulation(
            c,
            MATERIAL,
            constraints=[FixDisks([0, 1], "xy", path=p), ConstantRadii()],
            scheme=scheme,
            dt=dt,
            rest="initial",
        )  # fmt: skip
        for c, p in zip([STRAND, other], paths, strict=True)
    ]
    last = list(both.run(40))[-1]
    ends = [list(s.run(40))[-1] for s in alone]
    assert np.allclose(last.p, np.concatenate([e.p for e in ends]), rtol=0, atol=1e-11)
    assert last.work == pytest.approx(sum(e.work for e in ends), rel=1e-9)


@functools.cache
def reference() -> np.ndarray:
    """The carried strand at T_END by solve_ivp on the free coordinates:
    ``M_ff a_f = -(F(p) + I(p, v) v + M a_driven)_f``, ``a_driven`` the path's exact one."""
    sim = carried(scheme="explicit", dt=1e-3)
    red, plan = sim.reduction, sim.plan
    ((cols, values),) = red.driven
    G = red.G.toarray()

    def rhs(t, y):
        q, qdot = np.split(y, 2)
        p = red.at(t).expand(q)
        v = G @ qdot
        v[cols] = values(t, 1)
        asm = Assembly(plan, p)
        driven = np.zeros_like(p)
        driven[cols] = values(t, 2)
        force = -asm.elastic_force - asm.inertia(v) - asm.M @ driven
        mass = red.reduce_matrix(asm.M).toarray()
        return np.concatenate([qdot, np.linalg.solve(mass, red.reduce_vector(force))])

    y0 = np.concatenate([red.project(STRAND.p), np.zeros(red.free)])
    sol = solve_ivp(rhs, (0.0, T_END), y0, "DOP853", [T_END], rtol=1e-12, atol=1e-13)
    assert sol.success
    return red.at(T_END).expand(sol.y[: red.free, -1])


def slope(dts, errors) -> float:
    return float(np.polyfit(np.log(dts), np.log(errors), 1)[0])


@pytest.mark.slow
@pytest.mark.parametrize(
    "scheme, dts, tolerance",
    [("explicit", [4e-4, 2e-4, 1e-4], 1e-5), ("alpha", [2e-3, 1e-3, 5e-4], 2e-3)],
)
def test_carried_strand_converges_at_second_order_to_a_tight_reference(scheme, dts, tolerance):
    want = reference()
    errors = []
    for dt in dts:
        sim = (
            carried(scheme=scheme, dt=dt, rho_inf=1.0)
            if scheme == "alpha"
            else carried(scheme=scheme, dt=dt)
        )
        state = list(sim.run(round(T_END / dt)))[-1]
        assert state.time == pytest.approx(T_END, rel=1e-12)
        errors.append(np.abs(state.p - want).max())
    assert errors[-1] < tolerance * np.abs(want).max()
    assert 1.8 < slope(dts, errors) < 2.4, errors


@pytest.mark.slow
def test_driving_work_closes_the_energy_balance_at_second_order():
    """``E + dissipated - work - E(0)``, ``work`` counting the reactions at the driven disks."""
    dts, gaps = [2e-3, 1e-3, 5e-4], []
    for dt in dts:
        sim = carried(scheme="alpha", dt=dt, rho_inf=1.0)
        e0 = sim.state.energy
        states = list(sim.run(round(0.6 / dt)))
        gaps.append(max(abs(s.energy + s.dissipated - s.work - e0) for s in states))
        assert states[-1].work > 10 * gaps[-1]  # the driving does real work
    assert 1.7 < slope(dts, gaps) < 2.4, gaps


def test_alpha_resumes_a_carried_strand_exactly():
    straight = carried(scheme="alpha", dt=1e-3)
    whole = list(straight.run(40))[-1]
    first = carried(scheme="alpha", dt=1e-3)
    list(first.run(17))
    saved = first.checkpoint()
    assert "reaction" in saved
    second = carried(scheme="alpha", dt=1e-3)
    second.restore(saved)
    resumed = list(second.run(23))[-1]
    assert np.array_equal(resumed.p, whole.p)
    assert resumed.work == whole.work
