"""``static_solve`` from the straight strand: a clamped, nearly inextensible cantilever
(EA L^2 / EI = 1e6) under a dead tip load P L^2 / EI and its own weight q L^3 / EI of 1, 3
and 10, from 4 to 48 disks, degrees 2 to 4, Greville and evenly spaced disks. Every case
converges with the default tolerance and iterations, and its tip approaches the
inextensible elastica (``validation.references.elastica_reference``) as disks are added."""

from __future__ import annotations

import functools

import numpy as np
import pytest

from ddbsc import CurveError, DiskBSpline, Gravity, Material, PointForce, static_solve
from ddbsc.assembly import AssemblyPlan
from ddbsc.assembly.defaults import resolve_grid
from ddbsc.dynamics.analysis import _AxialForce
from ddbsc.dynamics.rest import rest_curves
from ddbsc.geometry.bspline import clamped_uniform_knots
from validation.common import clamp
from validation.references import elastica_reference

LOADS = (1.0, 3.0, 10.0)
GRID = [
    pytest.param(n, degree, spacing, marks=[pytest.mark.slow] if n >= 48 else [])
    for n in (4, 5, 6, 8, 12, 24, 48)
    for degree in (2, 3, 4)
    if n > degree
    for spacing in ("greville", "even")
]


def strand(n: int, degree: int, spacing: str) -> DiskBSpline:
    """A straight strand of length 1 along +x, disks at the Greville abscissae of the
    clamped uniform knots (constant parameter speed) or evenly spaced."""
    if spacing == "greville":
        t = clamped_uniform_knots(n, degree)
        u = np.array([t[i + 1 : i + degree + 1].mean() for i in range(n)])
    else:
        u = np.linspace(0.0, 1.0, n)
    return DiskBSpline(np.c_[u, np.zeros(n), np.full(n, 0.005)], degree)


@functools.cache
def elastica_tip(kind: str, load: float) -> np.ndarray:
    return elastica_reference(load, distributed=kind == "weight").y[2:, -1]


def tip_bound(n: int, degree: int, spacing: str) -> float:
    """|tip - tip_elastica| / L allowed: first order in 1 / disks for every case (evenly
    spaced disks and quadratics converge slowly); third order from 12 disks for cubic and
    quartic Greville strands (measured: 1.2e-2, 1.3e-4 and 1.4e-5 at 12, 24, 48 disks)."""
    bound = 5.0 / n
    if spacing == "greville" and degree >= 3 and n >= 12:
        bound = min(bound, 0.02 * (12 / n) ** 3)
    return bound


@pytest.mark.parametrize("n, degree, spacing", GRID)
def test_the_cantilever_bends_from_the_straight_strand(n, degree, spacing):
    rest = strand(n, degree, spacing)
    material = Material.rod(rest, mass=1.0, stretching=1e6, bending=1.0)
    for kind in ("tip", "weight"):
        for load in LOADS:
            force = PointForce(1.0, 0.0, [0.0, -load]) if kind == "tip" else Gravity([0.0, -load])
            eq = static_solve(rest, material, constraints=clamp(), forces=[force], rest="initial")
            assert eq.iterations <= 30 and eq.residual < 1e-6, (kind, load)
            error = np.hypot(*(eq.curve.skeleton(1.0) - elastica_tip(kind, load)))
            assert error < tip_bound(n, degree, spacing), (kind, load, error)


def test_too_few_disks_for_the_degree_say_so():
    with pytest.raises(CurveError, match="needs at least 5 disks"):
        strand(4, 4, "greville")


def test_six_disks_converge_by_newton_from_the_straight_strand():
    """P L^2 / EI = 1 on 6 cubic Greville disks: the whole load in one Newton solve (its
    first step stretches no edge by a quarter), quadratic at the end."""
    rest = strand(6, 3, "greville")
    material = Material.rod(rest, mass=1.0, stretching=1e6, bending=1.0)
    forces = [PointForce(1.0, 0.0, [0.0, -1.0])]
    eq = static_solve(rest, material, constraints=clamp(), forces=forces, rest="initial")
    assert eq.iterations <= 10 and eq.residual < 1e-8
    assert eq.history[-1] < 1e-8 < eq.history[-3]


def test_the_axial_force_of_the_mixed_step_is_the_energys_at_no_step():
    """With the axial force the stretch term has at the shape itself, the mixed tangent is
    the exact one; along a step the linearised force is w (a - a0) to first order."""
    rest = strand(6, 3, "greville")
    material = Material.rod(rest, mass=1.0, stretching=1e6, bending=1.0)
    plan = AssemblyPlan(
        rest, material, resolve_grid(rest, None, material), rest=rest_curves("initial", (rest,))
    )
    axial = _AxialForce(plan)
    p = rest.p.copy()
    u = rest.disks[:, 0]
    p[0::3], p[1::3] = 0.97 * u, -0.3 * u**2
    zero = np.zeros_like(p)
    assert abs(axial.tangent_change(p, axial.extrapolate(p, zero))).max() == 0.0
    dp = np.random.default_rng(1).normal(size=p.size) * 1e-6
    n = axial.extrapolate(p, zero)
    drift = axial.extrapolate(p + dp, zero) - axial.extrapolate(p, dp)
    assert np.abs(drift).max() < 1e-9 * np.abs(n).max()
    # linear in the force: n + dn and n - dn change the tangent by opposite amounts
    plus, minus = axial.tangent_change(p, 2 * n), axial.tangent_change(p, 0 * n)
    assert abs(plus + minus).max() < 1e-9 * abs(minus).max()
