"""Textbook benchmarks (``docs/math.md``, "Analytic benchmarks") for a thin straight D-DBSC on
u in [0, 1].

With tiny constant radii, s ~ c(u) and J no longer depends on p: the system is linear and
x and y decouple with the same operator, so every frequency appears once per axis. With the
end disks' positions fixed (pinned ends) the transverse modes satisfy
``omega_n^2 = (alpha (n pi)^2 + beta (n pi)^4) / mu``; the static sag of a string under a load
q per unit parameter area is ``w = -q u (1 - u) / (2 alpha)``; damped modes decay with
``zeta_n = gamma / (2 mu omega_n)``.
"""

from __future__ import annotations

import numpy as np
import pytest

from ddbsc import (
    DiskBSpline,
    Distributed,
    Material,
    PointForce,
    Simulation,
    SimulationError,
    modes,
    static_solve,
)
from ddbsc.assembly import assemble, default_grid
from ddbsc.dynamics.constraints import ConstantRadii, FixEnds

CONS = (FixEnds(), ConstantRadii())


def straight(n: int = 12, degree: int = 3, radius: float = 1e-4) -> DiskBSpline:
    """Control points at the Greville abscissae, so that c(u) = (u, 0) exactly."""
    knots = DiskBSpline(np.c_[np.arange(n), np.zeros((n, 2))] + [0, 0, 1], degree).knots
    x = np.array([knots[i + 1 : i + degree + 1].mean() for i in range(n)])
    return DiskBSpline(np.c_[x, np.zeros(n), np.full(n, radius)], degree)


def test_straight_curve_is_parametrised_by_arc_length():
    curve = straight()
    u = np.linspace(0.0, 1.0, 33)
    np.testing.assert_allclose(curve.skeleton(u), np.c_[u, np.zeros_like(u)], atol=1e-15)


@pytest.mark.parametrize(
    "alpha,beta", [(1.0, 0.0), (0.0, 1.0), (1.0, 0.05)], ids=["string", "beam", "both"]
)
def test_transverse_mode_frequencies(alpha, beta):
    curve = straight()
    material = Material(mu=1.7, alpha=alpha, beta=beta)
    result = modes(curve, material, constraints=CONS, count=8)
    omega, shapes = result.frequencies, result.shapes
    m = assemble(curve, material, default_grid(curve)).M.toarray()
    np.testing.assert_allclose(shapes.T @ m @ shapes, np.eye(8), atol=1e-9)
    y_share = np.sum(shapes[1::3] ** 2, axis=0) / np.sum(shapes**2, axis=0)
    n = np.arange(1, 4)
    exact = np.sqrt((alpha * (n * np.pi) ** 2 + beta * (n * np.pi) ** 4) / 1.7)
    found = []
    for k in range(3):
        pair = slice(2 * k, 2 * k + 2)
        # Each frequency twice, once for each axis; the pair spans one x- and one y-shape.
        assert omega[2 * k + 1] == pytest.approx(omega[2 * k], rel=1e-6)
        assert y_share[pair].sum() == pytest.approx(1.0, abs=1e-6)
        found.append(omega[2 * k + int(np.argmax(y_share[pair]))])
    found = np.array(found)
    print(f"alpha={alpha}, beta={beta}: omega {found} vs {exact}, rel. err {found / exact - 1}")
    np.testing.assert_allclose(found, exact, rtol=1e-2)


def test_string_sag_is_the_parabola_at_second_order():
    curve, q, alpha = straight(), 0.3, 2.0
    material = Material(mu=1.0, alpha=alpha)
    u = np.linspace(0.0, 1.0, 201)
    exact = -q * u * (1 - u) / (2 * alpha)
    peak = q / (8 * alpha)

    def error(grid):
        eq = static_solve(
            curve, material, constraints=CONS, forces=[Distributed([0.0, -q])], grid=grid
        )
        assert eq.residual < 1e-10
        xy = eq.curve.skeleton(u)
        return np.abs(xy[:, 1] - exact).max() / peak

    at_default = error(None)
    spans = np.unique(curve.knots).size - 1
    nus = spans * 4 * 2 ** np.arange(4) + 1  # nodes on the knots
    errs = [error((int(nu), 5)) for nu in nus]
    slope = float(np.polyfit(np.log(1.0 / (nus - 1)), np.log(errs), 1)[0])
    print(
        f"string sag: error/peak {at_default:.2e} at the default grid; "
        f"{np.array(errs)} on nu = {nus}, order {slope:.2f}"
    )
    assert at_default < 1e-2
    assert 1.7 < slope < 2.5


def test_damped_mode_decays_at_the_modal_damping_ratio():
    """Proportional damping (D = gamma/mu M): mode 1 stays mode 1 and decays as exp(-zeta w t).

    The explicit scheme (central differences, no numerical damping) is used, and the peaks of
    the modal amplitude are located by parabolic interpolation."""
    curve, mu, gamma, grid = straight(), 1.0, 0.2, (37, 5)
    material = Material(mu=mu, gamma=gamma, alpha=1.0)
    result = modes(curve, material, constraints=CONS, count=2, grid=grid)
    k = int(np.argmax(np.sum(result.shapes[1::3] ** 2, axis=0)))
    phi, omega = result.shapes[:, k], result.frequencies[k]
    start = curve.with_p(curve.p + 0.01 * phi / np.abs(phi).max())
    dt = 0.005
    sim = Simulation(start, material, constraints=CONS, scheme="explicit", dt=dt, grid=grid)
    m = assemble(curve, material, grid).M
    amp = np.array([phi @ (m @ (s.p - curve.p)) for s in sim.run(int(5.0 / dt))])
    y = np.abs(amp)
    peaks = []
    for i in np.flatnonzero((y[1:-1] >= y[:-2]) & (y[1:-1] > y[2:])) + 1:
        y0, y1, y2 = y[i - 1 : i + 2]
        shift = 0.5 * (y0 - y2) / (y0 - 2 * y1 + y2)
        peaks.append(((i + 1 + shift) * dt, y1 - 0.25 * (y0 - y2) * shift))
    peaks = np.array(peaks)
    zeta = -np.polyfit(peaks[:, 0], np.log(peaks[:, 1]), 1)[0] / omega
    expected = gamma / (2 * mu * omega)
    print(
        f"damped mode 1: {len(peaks)} peaks, zeta {zeta:.6f} vs gamma/(2 mu omega) "
        f"{expected:.6f}, omega {omega:.5f} vs pi"
    )
    assert len(peaks) >= 4
    assert zeta == pytest.approx(expected, rel=0.03)
    assert omega == pytest.approx(np.pi, rel=1e-2)


def test_static_solve_with_free_radii_under_tension_fails_clearly():
    curve = DiskBSpline(np.c_[np.linspace(0, 3, 5), np.zeros(5), np.full(5, 0.3)], 3)
    with pytest.raises(SimulationError, match="static solve") as info:
        static_solve(curve, Material(alpha=1.0), constraints=[FixEnds()])
    print(f"static solve, free radii: {info.value}")
    assert "ConstantRadii" in str(info.value)


@pytest.mark.parametrize("load", [1.0, 10.0])
def test_static_solve_bends_the_elastica_from_the_straight_rod(load):
    """A clamped, nearly inextensible rod (EA L^2 / EI = 1e6) under a dead tip load
    P L^2 / EI = 10 (the tip turns 82 degrees), from the straight rod: Newton's first step
    would stretch it fivefold, so the solve raises the load in steps of its own."""
    from validation.common import clamp, straight_strand
    from validation.references import elastica_reference

    strand = straight_strand(16, 1.0, 0.005)
    material = Material.rod(strand, mass=1.0, stretching=1e6, bending=1.0)
    eq = static_solve(
        strand,
        material,
        constraints=clamp(),
        forces=[PointForce(1.0, 0.0, [0.0, -load])],
        rest="initial",
    )
    tip = elastica_reference(load).y[2:, -1]
    assert np.hypot(*(eq.curve.skeleton(1.0) - tip)) < (1e-4 if load == 1.0 else 1e-2)
    assert eq.iterations <= (8 if load == 1.0 else 30) and eq.residual < 1e-8
    assert len(eq.history) == eq.iterations
