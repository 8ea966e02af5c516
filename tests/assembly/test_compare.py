"""``ddbsc compare``: the report's numbers on the report's curves, the integrand map, frames."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ddbsc import assemble, cli
from ddbsc.assembly import Grid, finite_difference_grid
from ddbsc.cli import compare as compare_command
from validation.common import fat_curve, full_material
from validation.compare import energy_density, paper_grid
from validation.studies.gauss import CURVES, QS, FineReference, _run_curve

MATERIAL = """
[material]
mu = 1.3
gamma = 0.7
alpha = [1.0, 0.8]
beta = [0.5, 0.3, 0.2]
"""


def scene_of(tmp_path, name, curve) -> str:
    """A scene file holding ``curve`` (exact digits) with the studies' full_material()."""
    rows = ", ".join("[" + ", ".join(repr(float(x)) for x in d) + "]" for d in curve.disks)
    knots = ", ".join(repr(float(t)) for t in curve.knots)
    path = tmp_path / f"{name}.toml"
    path.write_text(
        f'[scene]\nname = "{name}"\n{MATERIAL}\n[[curves]]\nname = "{name}"\n'
        f"degree = {curve.degree}\nknots = [{knots}]\ndisks = [{rows}]\n"
    )
    return str(path)


@pytest.mark.slow
@pytest.mark.parametrize("study_name", ["bench strand", "fat cubic"])
def test_compare_reproduces_the_validation_report(tmp_path, capsys, study_name):
    curve = CURVES[study_name][0]()
    path = scene_of(tmp_path, study_name.replace(" ", "-"), curve)
    code = cli.main(["compare", path, "-o", str(tmp_path / "out")])
    assert code == 0, capsys.readouterr().err
    (result,) = json.loads((tmp_path / "out" / "compare.json").read_text())["curves"]
    grids = {g["name"]: g for g in result["grids"]}
    report = _run_curve(study_name, FineReference(), QS, full_material())
    for key in ("M", "D", "K", "f"):
        got = grids["gauss"]["errors"][key]
        assert got == pytest.approx(report.default["errors"][key], rel=1e-12, abs=0)
        got = grids["knot-aligned"]["errors"][key]
        assert got == pytest.approx(report.fd["errors"][key], rel=1e-12, abs=0)
        ladder = result["ladders"]["gauss"]["errors"][key]
        assert ladder == pytest.approx(report.errors[key], rel=1e-12, abs=0)
    assert grids["gauss"]["grid"]["rule"] == f"gauss:{report.default_q},{report.default_nv}"
    assert grids["knot-aligned"]["grid"]["shape"][0] == finite_difference_grid(curve).shape[0]
    text = (tmp_path / "out" / "compare.md").read_text()
    assert "fitted order" not in text or "order (last 3)" in text
    assert (tmp_path / "out" / f"error_map_{study_name.replace(' ', '-')}.png").stat().st_size > 0
    # the finite-difference ladders converge at second order on the knot-aligned grid
    aligned = result["ladders"]["knot-aligned"]["tail_orders"]
    assert min(aligned[k] for k in ("M", "K", "f")) > 1.8


@pytest.mark.parametrize("make", [fat_curve, lambda: CURVES["bench strand"][0]()])
@pytest.mark.parametrize("which", ["uniform", "aligned"])
def test_the_mapped_integrand_is_what_the_engine_integrates(make, which):
    """Summed with the grid's weights, the finite-difference energy density is the engine's
    U on that grid, and the exact density gives the reference U up to the rule's error."""
    curve, material = make(), full_material()
    grid = paper_grid(curve) if which == "uniform" else finite_difference_grid(curve)
    dens = energy_density(curve, material, grid)
    engine = assemble(curve, material, grid=grid).potential_energy()
    assert np.sum(grid.weights * dens["fd"]) == pytest.approx(engine, rel=1e-11)
    fine = assemble(curve, material, grid=Grid.gauss(curve.knots, 12, 12)).potential_energy()
    assert np.sum(grid.weights * dens["exact"]) == pytest.approx(fine, rel=2e-2)  # trapezoid


def test_compare_a_builtin_scene_quick_with_frames(tmp_path, capsys):
    out = tmp_path / "out"
    argv = ["compare", "experiment-1", "-o", str(out), "--quick", "--frames", "3"]
    code = cli.main(argv + ["--steps", "4", "--set", "simulation.grid=aligned:8,21"])
    assert code == 0, capsys.readouterr().err
    (result,) = json.loads((out / "compare.json").read_text())["curves"]
    names = [g["name"] for g in result["grids"]]
    assert names == ["uniform", "knot-aligned", "gauss", "scene"]  # the scene's own grid too
    assert [f["step"] for f in result["frames"]] == [0, 2, 4]
    k = [f["errors"]["gauss"]["K"] for f in result["frames"]]
    assert all(0 < e < 1e-6 for e in k) and len(set(k)) == 3  # K changes with the shape
    fd = [f["errors"]["uniform"]["K"] for f in result["frames"]]
    assert all(1e-4 < e < 1e-1 for e in fd)
    assert "Along the run" in (out / "compare.md").read_text()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--frames", "-1"], "--frames must be 0 to 50"),
        (["--curve", "nope"], "no curve 'nope' in experiment-1 (curves: stroke)"),
        (["--set", "x"], "expected KEY=VALUE"),
    ],
)
def test_compare_bad_input_exits_2(tmp_path, capsys, argv, message):
    code = cli.main(["compare", "experiment-1", "-o", str(tmp_path), *argv])
    err = capsys.readouterr().err
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1


def test_compare_without_the_suite_exits_2(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(compare_command, "suite_roots", lambda: [tmp_path])
    code = cli.main(["compare", "experiment-1", "-o", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and err.startswith("ddbsc: error: compare needs the validation suite")
    assert len(err.strip().splitlines()) == 1
