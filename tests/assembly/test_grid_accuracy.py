"""The default grid's accuracy check (``ddbsc.assembly.default_grid(curve, tolerance, ...)``).

The estimate (K on the rule against K on twice its points in both directions) is held
against the true error, K against a converged rule (``Grid.gauss(knots, 48, 64)``), on the
thin, fat and quartic curves of ``validation.common``; the tolerance is met where it can
be, the warning fires where the cap stops the rule short, and where the heuristic rule
already meets the tolerance the grid is the heuristic one, unchanged.

Cost (measured on this machine, the compiled kernels loaded): the check takes 4-5 ms where
the heuristic rule meets the tolerance (two assemblies of one strand) and 12-18 ms where it
raises the rule (about eight); a batch checks at most two of its strands.
"""

from __future__ import annotations

import json
import warnings

import numpy as np
import pytest

from ddbsc import DiskBSpline, Material, Simulation, assemble
from ddbsc.assembly import (
    GRID_TOLERANCE,
    Grid,
    default_grid,
    defaults,
    envelope_ratio,
    grid_accuracy,
    span_turning,
)
from ddbsc.errors import AccuracyWarning, ParameterError
from ddbsc.scenes import load_scene
from ddbsc.scenes.runner import run_scene
from validation.common import bent_curve, fat_curve, full_material

MATERIAL = full_material()
CURVES = {"thin": bent_curve(3), "fat": fat_curve(), "quartic": bent_curve(4)}
#: Heuristic rule and its true error of K, measured (docstring of ``default_grid``).
HEURISTIC = {
    "thin": ("gauss:7,4", 2.2e-5),
    "fat": ("gauss:7,8", 3.0e-3),
    "quartic": ("gauss:10,4", 1.3e-6),
}


def converged_k(curve):
    return assemble(curve, MATERIAL, Grid.gauss(curve.knots, 48, 64)).K


def true_error(curve, grid) -> float:
    """``||K - K_converged||_F / ||K_converged||_F``."""
    ref = converged_k(curve).toarray()
    return float(
        np.linalg.norm(assemble(curve, MATERIAL, grid).K.toarray() - ref) / np.linalg.norm(ref)
    )


def quiet_default(curve, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter("error", AccuracyWarning)  # none expected here
        return default_grid(curve, material=MATERIAL, **kw)


@pytest.mark.parametrize("name", list(CURVES))
def test_the_estimate_is_the_true_error_within_a_factor_of_two(name):
    curve = CURVES[name]
    heuristic = default_grid(curve, tolerance=None)
    rule, measured = HEURISTIC[name]
    assert heuristic.rule == rule
    for grid in (heuristic, quiet_default(curve)):
        true = true_error(curve, grid)
        estimate = grid_accuracy(curve, grid, MATERIAL)
        assert true / 2 <= estimate <= 2 * true, (grid.rule, estimate, true)
    assert true_error(curve, heuristic) == pytest.approx(measured, rel=0.05)


@pytest.mark.parametrize("name", list(CURVES))
@pytest.mark.parametrize("tolerance", [1e-4, 1e-6, 1e-8])
def test_the_tolerance_is_met_where_it_can_be(name, tolerance):
    curve = CURVES[name]
    grid = quiet_default(curve, tolerance=tolerance)
    accuracy = grid.accuracy
    assert accuracy.met and accuracy.error <= tolerance and accuracy.tolerance == tolerance
    assert accuracy.rule == grid.rule and accuracy.heuristic == HEURISTIC[name][0]
    assert true_error(curve, grid) <= 2 * tolerance
    assert max(grid.per_span, grid.v.size) <= 32


def test_the_default_tolerance_raises_all_three_heuristic_rules():
    """The figures of the docstring of ``default_grid``: 1e-6 is met on each curve."""
    for name, curve in CURVES.items():
        grid = quiet_default(curve)
        assert grid.rule != HEURISTIC[name][0] and grid.accuracy.error <= GRID_TOLERANCE
        assert true_error(curve, grid) <= GRID_TOLERANCE


def test_where_the_heuristic_meets_the_tolerance_the_grid_is_unchanged():
    x6, x7 = np.linspace(0, 3, 6), np.linspace(0, 3, 7)
    met = [
        DiskBSpline(np.c_[x6, 0.05 * np.sin(x6), np.full(6, 0.05)]),  # thin, constant radii
        DiskBSpline(np.c_[x7, 0.1 * np.sin(x7), 0.08 + 0.02 * np.cos(x7)], 4),
        load_scene("experiment-1").runs[0].bodies[0].curve,
    ]
    for curve in met:
        before = default_grid(curve, tolerance=None)
        after = quiet_default(curve)
        assert after.accuracy.met and after.accuracy.heuristic == after.rule == before.rule
        for a, b in zip(
            (after.u, after.v, after.weights), (before.u, before.v, before.weights), strict=True
        ):
            assert np.array_equal(a, b)
    # a looser tolerance keeps the heuristic rule of the thin cubic (error 2.2e-5)
    assert quiet_default(CURVES["thin"], tolerance=1e-4).rule == HEURISTIC["thin"][0]


def test_a_warning_names_the_error_reached_and_the_ratio_where_the_cap_stops_it():
    curve = CURVES["fat"]
    with pytest.warns(AccuracyWarning, match=r"error of K is .* above the tolerance 1e-06.*0\.876"):
        grid = default_grid(curve, max_points=8, material=MATERIAL)
    accuracy = grid.accuracy
    assert not accuracy.met and grid.rule == "gauss:8,8" and accuracy.max_points == 8
    assert accuracy.error == pytest.approx(true_error(curve, grid), rel=0.5)
    # as max |r'|/|c'| approaches 1 the cap is reached across v
    x = np.linspace(0, 3, 6)
    wide = DiskBSpline(np.c_[x, 0.1 * np.sin(x), 0.05 + 0.99 * x])
    assert envelope_ratio(wide) == pytest.approx(0.99, abs=1e-3)
    with pytest.warns(AccuracyWarning, match=r"0\.990; across v limits"):
        grid = default_grid(wide)
    assert grid.v.size == 32 and not grid.accuracy.met and grid.accuracy.error > 1e-3
    assert grid.accuracy.error_v > grid.accuracy.error_u


def count_assemblies(monkeypatch) -> list:
    """The plans the accuracy check assembles K of, from now on."""
    plans = []
    real = defaults.Assembly

    def counting(plan, *args, **kwargs):
        plans.append(plan)
        return real(plan, *args, **kwargs)

    monkeypatch.setattr(defaults, "Assembly", counting)
    return plans


def test_a_batch_checks_its_most_demanding_strands_only_and_cheaply(monkeypatch):
    x = np.arange(8.0)
    strands = [
        DiskBSpline(np.column_stack([x, 0.1 * k * x**1.2, 0.05 + 0.01 * (k % 3) * x]))
        for k in range(40)
    ]
    ratios = [envelope_ratio(c) for c in strands]
    plans = count_assemblies(monkeypatch)
    grid = default_grid(strands)
    turning = int(np.argmax([span_turning(c) for c in strands]))
    assert set(grid.accuracy.strands) == {int(np.argmax(ratios)), turning}  # widest, most turning
    assert 1 <= len(grid.accuracy.strands) <= 2
    assert grid.accuracy.ratio == max(ratios) and grid.accuracy.met
    # the 40 strands cost what the batch of the checked ones alone does: the same
    # assemblies (measured: 9), each of one strand
    assembled = len(plans)
    plans.clear()
    alone = default_grid([strands[i] for i in grid.accuracy.strands])
    assert alone.rule == grid.rule and len(plans) == assembled <= 12
    assert all(plan.strands == 1 for plan in plans)
    # the strand that was not checked is within the tolerance too
    assert grid_accuracy(strands[20], grid) <= 10 * GRID_TOLERANCE


def test_the_check_costs_a_few_assemblies(monkeypatch):
    curve = CURVES["thin"]
    plans = count_assemblies(monkeypatch)
    met = quiet_default(curve, tolerance=1e-4)
    assert met.rule == met.accuracy.heuristic and len(plans) == 2  # the rule and its double
    plans.clear()
    raised = quiet_default(curve)
    assert raised.rule != raised.accuracy.heuristic and len(plans) <= 8  # measured: 7
    assert all(plan.strands == 1 for plan in plans)
    assert met.accuracy.seconds >= 0 and raised.accuracy.seconds >= 0


def test_the_simulation_exposes_the_accuracy_and_estimates_it_again():
    curve = CURVES["fat"]
    sim = Simulation(curve, MATERIAL, dt=1e-3)
    assert sim.grid_accuracy.met and sim.grid_accuracy.tolerance == GRID_TOLERANCE
    assert sim.plan.grid.rule == sim.grid_accuracy.rule == quiet_default(curve).rule
    assert sim.grid_error() == pytest.approx(sim.grid_accuracy.error, rel=1e-9)
    loose = Simulation(curve, MATERIAL, dt=1e-3, grid_tolerance=1e-3)
    assert loose.grid_accuracy.tolerance == 1e-3 and loose.grid_accuracy.error <= 1e-3
    assert Simulation(curve, MATERIAL, dt=1e-3, grid_tolerance=None).grid_accuracy is None
    assert Simulation(curve, MATERIAL, dt=1e-3, grid=(41, 11)).grid_accuracy is None
    with pytest.warns(AccuracyWarning):
        capped = Simulation(curve, MATERIAL, dt=1e-3, grid_max_points=6)
    assert not capped.grid_accuracy.met


def test_summary_records_the_tolerance_and_the_error_reached(tmp_path):
    scene = load_scene("experiment-1", {"simulation.steps": 1, "simulation.grid_tolerance": 1e-9})
    summary = run_scene(scene, tmp_path)[0]
    record = json.loads((tmp_path / "summary.json").read_text())["parameters"]["grid"]
    assert record == summary["parameters"]["grid"]
    accuracy = record["accuracy"]
    assert accuracy["tolerance"] == 1e-9 and accuracy["met"] and accuracy["error"] <= 1e-9
    assert accuracy["heuristic"] == "gauss:4,4" and record["rule"] != "gauss:4,4"
    fd = run_scene(
        load_scene("experiment-1", {"simulation.steps": 1, "simulation.grid": "41,11"}),
        tmp_path / "fd",
    )[0]
    assert "accuracy" not in fd["parameters"]["grid"]


@pytest.mark.parametrize(
    "kw, match",
    [
        ({"tolerance": 0.0}, "tolerance must be a number > 0"),
        ({"tolerance": float("nan")}, "tolerance must be a number > 0"),
        ({"max_points": 33}, "max_points must be an integer from 2 to 32"),
        ({"max_points": 4.5}, "max_points must be an integer"),
    ],
)
def test_bad_arguments_are_refused(kw, match):
    with pytest.raises(ParameterError, match=match):
        default_grid(CURVES["thin"], **kw)


def test_a_material_on_a_grid_or_without_stiffness_is_handled():
    curve = CURVES["thin"]
    assert default_grid(curve, material=Material(mu=1.0)).accuracy.error == 0.0  # K = 0
    on_grid = Material(alpha=np.ones((28, 4)), beta=1.0)  # values on a grid: unit material
    assert default_grid(curve, material=on_grid).rule == default_grid(curve).rule


# -- three points across v where the radii are held -------------------------------------------
def _hair(n: int = 5, taper: float = 1.0):
    from ddbsc.scenes.hair import hair_strands

    return hair_strands(n, length=1.0, disks=8, spread=0.5, radius=0.02, direction=0.0,
                        fan=30.0, taper=taper)  # fmt: skip


HAIR_MATERIAL = Material(mu=1.0, gamma=0.5, alpha=(5.0, 2.0), beta=(20.0, 1.0, 0.5))


def _hair_sim(curves, grid=None, constraints=None, forces=None, **kw):
    from ddbsc import ConstantRadii, FixDisks, Gravity

    held = [FixDisks([0, 1], "xy"), ConstantRadii()]
    kw = {"dt": 0.004} | kw
    return Simulation(
        curves,
        HAIR_MATERIAL,
        constraints=held if constraints is None else constraints,
        forces=[Gravity([0.0, -9.81])] if forces is None else forces,
        grid=grid,
        **kw,
    )


SCHEMES = {
    "implicit": {},
    "explicit": {"scheme": "explicit", "dt": 1e-4},
    "alpha, rest": {"scheme": "alpha", "rest": "initial"},
    "implicit, rest": {"rest": "initial"},
}


@pytest.mark.parametrize("options", list(SCHEMES))
def test_held_radii_take_three_points_across_v_and_the_same_numbers(options):
    """With every radius held and r' = 0, M, D, K, the tangent, the inertia term and
    gravity are polynomials of degree <= 5 in v: 3 Gauss points give the numbers of 4."""
    from ddbsc.assembly import Assembly

    curves = _hair()
    sim = _hair_sim(curves, **SCHEMES[options])
    grid = sim.plan.grid
    assert grid.v.size == 3 and sim.grid_accuracy is not None
    four = Grid.gauss(curves[0].knots, grid.per_span, 4)
    ref = _hair_sim(curves, grid=four, **SCHEMES[options])
    assert ref.plan.grid.v.size == 4
    p = ref.state.p + 1e-3 * np.random.default_rng(0).standard_normal(ref.state.p.size)
    p[2::3] = ref.state.p[2::3]  # radii held
    pdot = np.random.default_rng(1).standard_normal(p.size)
    pdot[2::3] = 0.0
    a = Assembly(sim.plan, p, tangent=True)
    b = Assembly(ref.plan, p, tangent=True)
    for name in ("M", "D", "K", "H"):
        x, y = getattr(a, name), getattr(b, name)
        x = x.toarray() if hasattr(x, "toarray") else x
        y = y.toarray() if hasattr(y, "toarray") else y
        assert np.abs(x - y).max() <= 1e-13 * np.abs(y).max(), name
    assert np.abs(a.inertia(pdot) - b.inertia(pdot)).max() <= 1e-13 * np.abs(b.inertia(pdot)).max()
    for _ in range(20):
        sim.step()
        ref.step()
    assert np.abs(sim.state.p - ref.state.p).max() <= 1e-12 * np.abs(ref.state.p).max()


def test_three_points_across_v_only_where_they_are_exact():
    from ddbsc import Distributed, FixDisks

    curves = _hair()
    assert _hair_sim(curves, constraints=[FixDisks([0, 1], "xy")]).plan.grid.v.size == 4
    assert _hair_sim(_hair(taper=0.5)).plan.grid.v.size == 4  # r' != 0
    wind = Distributed(lambda u, v, t: np.stack([np.cos(v) + 0 * u, 0 * u], -1))
    assert _hair_sim(curves, forces=[wind]).plan.grid.v.size == 4
    given = Grid.gauss(curves[0].knots, 6, 4)  # a grid given is used as given
    assert _hair_sim(curves, grid=given).plan.grid.v.size == 4
    layered = Material(mu=lambda u, v: 1.0 + 0.1 * v, gamma=0.5, alpha=5.0, beta=20.0)
    from ddbsc import ConstantRadii, Gravity

    sim = Simulation(curves, layered, constraints=[FixDisks([0, 1], "xy"), ConstantRadii()],
                     forces=[Gravity([0.0, -9.81])], dt=0.004)  # fmt: skip
    assert sim.plan.grid.v.size == 4
