"""Grid spellings and command-line overrides: scene files, sweeps and ``ddbsc run``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from ddbsc import cli
from ddbsc.assembly import Grid, default_grid, finite_difference_grid
from ddbsc.errors import SceneError
from ddbsc.scenes import load_scene, run_scene
from ddbsc.scenes.build import build_grid
from ddbsc.scenes.gridspec import GridSpec, describe, parse_grid
from ddbsc.sweep import parse_sets


@pytest.mark.parametrize(
    ("value", "spec"),
    [
        ("gauss", GridSpec("gauss")),
        (" gauss:6, 4 ", GridSpec("gauss", (6, 4))),
        ("85,21", GridSpec("uniform", (85, 21))),
        ([85, 21], GridSpec("uniform", (85, 21))),
        ("uniform:41,11", GridSpec("uniform", (41, 11))),
        ("aligned", GridSpec("aligned")),
        ("aligned:8,21", GridSpec("aligned", (8, 21))),
    ],
)
def test_spellings(value, spec):
    assert parse_grid(value) == spec
    assert parse_grid(spec.text) == spec  # the canonical spelling reads back


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("gauss:1,4", "2 to 64 Gauss points"),
        ("gauss:65,4", "2 to 64 Gauss points"),
        ("gauss:6", "'gauss:Q,NV' with two integers"),
        ("aligned:3,21", "at least 4 intervals"),
        ("aligned:8,1000", "at most [4001, 201]"),
        ("uniform", "'uniform:NU,NV'"),
        ("2,21", "nu, nv >= 3"),
        ("1000000000,21", "at most"),
        ("fine", "must be one of"),
        ([85.0, 21], "two integers"),
        (5, "must be [nu, nv] or one of"),
    ],
)
def test_bad_spellings(value, message):
    with pytest.raises(ValueError, match=message.replace("[", r"\[")):
        parse_grid(value)


def test_each_spelling_builds_its_grid():
    curve = load_scene("experiment-1").runs[0].bodies[0].curve
    for spec, grid in (
        (GridSpec("gauss"), default_grid(curve)),
        (GridSpec("gauss", (6, 4)), Grid.gauss(curve.knots, 6, 4)),
    ):
        built = build_grid(spec, curve)
        assert built.rule == grid.rule and np.array_equal(built.weights, grid.weights)
    assert np.array_equal(build_grid(GridSpec("uniform", (41, 11)), curve).u, np.linspace(0, 1, 41))
    aligned = build_grid(GridSpec("aligned"), curve)
    assert aligned.shape == finite_difference_grid(curve).shape
    assert describe(aligned)["rule"] == "aligned:16,21"
    assert describe(build_grid(GridSpec("aligned", (8, 21)), curve)) == {
        "kind": "knot-aligned",
        "shape": [45, 21],
        "points": 945,
        "rule": "aligned:8,21",
    }


@pytest.mark.parametrize(
    ("grid", "kind", "rule"),
    [
        (None, "gauss", "gauss:4,4"),
        ("gauss:6,4", "gauss", "gauss:6,4"),
        ([41, 11], "uniform", "41,11"),
        ("aligned:8,11", "knot-aligned", "aligned:8,11"),
    ],
)
def test_summary_records_the_grid_used(tmp_path, grid, kind, rule):
    overrides = {"simulation.steps": 2} | ({} if grid is None else {"simulation.grid": grid})
    scene = load_scene("experiment-1", overrides)
    summary = run_scene(scene, tmp_path)[0]
    record = summary["parameters"]["grid"]
    assert record["kind"] == kind and record["rule"] == rule
    assert record["requested"] == ("gauss" if grid is None else parse_grid(grid).text)
    assert record["points"] == record["shape"][0] * record["shape"][1]
    on_disk = json.loads((tmp_path / "summary.json").read_text())["parameters"]["grid"]
    assert on_disk == record
    # what the summary says rebuilds the grid the run used
    curve = scene.runs[0].bodies[0].curve
    assert build_grid(parse_grid(rule), curve).shape == tuple(record["shape"])


def test_batches_on_other_knots_are_recorded_each(tmp_path):
    text = """
[material]
mu = 1
alpha = 1
[simulation]
steps = 1
[[curves]]
name = "short"
disks = [[0, 0, 0.05], [1, 0, 0.05], [2, 0, 0.05], [3, 0, 0.05]]
[[curves]]
name = "long"
disks = [[0, 1, 0.05], [1, 1, 0.05], [2, 1, 0.05], [3, 1, 0.05], [4, 1, 0.05], [5, 1, 0.05]]
"""
    path = tmp_path / "two.toml"
    path.write_text(text)
    summary = run_scene(load_scene(path, {"simulation.grid": "aligned:4,5"}), tmp_path / "o")[0]
    record = summary["parameters"]["grid"]
    assert [b["curves"] for b in record["batches"]] == [["short"], ["long"]]
    assert [b["shape"][0] for b in record["batches"]] == [5, 15]


def test_a_knot_aligned_grid_too_large_for_the_curve_is_a_scene_error():
    with pytest.raises(SceneError, match="curves\\[0\\]: grid 'aligned:2000,21'.*more than 4001"):
        load_scene("experiment-1", {"simulation.grid": "aligned:2000,21"}).runs[0].simulations()


def test_sweep_values_keep_grid_spellings_whole():
    sets = parse_sets(["simulation.grid=gauss,gauss:6,4,aligned:8,21,[85,21]", "x.y=1,2"])
    assert sets == {"simulation.grid": ["gauss", "gauss:6,4", "aligned:8,21", [85, 21]],
                    "x.y": [1, 2]}  # fmt: skip
    assert parse_sets(["simulation.grid=85,21"], single=True) == {"simulation.grid": ["85,21"]}


def test_a_scene_sweep_over_grids(tmp_path):
    path = tmp_path / "sweep.toml"
    text = (load_scene("experiment-1").source).read_text()
    path.write_text(text + '\n[sweep]\n"simulation.grid" = ["gauss", "gauss:6,4", [41, 11]]\n')
    scene = load_scene(path, {"simulation.steps": 1})
    assert [r.grid.text for r in scene.runs] == ["gauss", "gauss:6,4", "41,11"]


def run(capsys, *argv):
    code = cli.main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err


def test_run_set_grid_and_scheme(capsys, tmp_path):
    out = tmp_path / "out"
    code, _, err = run(
        capsys,
        "run",
        "experiment-1",
        "-o",
        str(out),
        "--steps",
        "2",
        "--grid",
        "85,21",
        "--scheme",
        "explicit",
        "--set",
        "material.alpha=80",
        "--set",
        "simulation.inertia=paper",
        "--set",
        "simulation.dt=0.002",  # stable: at 0.008 the monitor stops the explicit run
    )
    assert code == 0, err
    params = json.loads((out / "summary.json").read_text())["parameters"]
    assert params["grid"]["rule"] == "85,21" and params["scheme"] == "explicit"
    assert params["scene"]["material"]["alpha"] == 80 and params["inertia"] == "paper"


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--set", "material.alpha"], "--set 'material.alpha': expected KEY=VALUE"),
        (["--set", "material.alpha=1", "--set", "material.alpha=2"], "material.alpha: given twice"),
        (["--set", "simulation.steps=3", "--steps", "3"], "also given by its own option"),
        (["--set", "curves.5.degree=2"], '"curves.5.degree": cannot set it, curves has no key 5'),
        (["--set", "material.alpha=fast"], "material.alpha: must be a number"),
        (["--grid", "gauss:0,4"], "simulation.grid: needs 2 to 64 Gauss points"),
        (["--scheme", "leapfrog"], "invalid choice: 'leapfrog'"),
    ],
)
def test_run_bad_overrides_exit_2(capsys, tmp_path, argv, message):
    code, _, err = run(capsys, "run", "experiment-1", "-o", str(tmp_path), *argv)
    assert code == 2 and message in err and "Traceback" not in err
    if "invalid choice" not in message:  # argparse's own errors come with the usage
        assert err.startswith("ddbsc: error: ") and len(err.strip().splitlines()) == 1
