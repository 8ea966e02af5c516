"""Scene files: schema errors name the file and key path; built-in scenes load and run."""

from __future__ import annotations

import numpy as np
import pytest

from ddbsc import Material, SceneError
from ddbsc.output.energies import read_energies
from ddbsc.scenes import builtin_scenes, load_scene, run_scene
from ddbsc.scenes.loader import density_function

BASE = """
[scene]
name = "test"
description = "a small scene for tests"

[material]
mu = 1
gamma = 1
alpha = 1
beta = 0.1

[simulation]
dt = 0.01
steps = 3

[[curves]]
disks = [[0, 0, 0.05], [1, 0, 0.05], [2, 0, 0.05], [3, 0, 0.05], [4, 0, 0.05]]

[[constraints]]
type = "fix_ends"

[[forces]]
type = "gravity"
g = [0, -1]
"""


def write(tmp_path, text, name="scene.toml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def error_of(tmp_path, text) -> str:
    path = write(tmp_path, text)
    with pytest.raises(SceneError) as info:
        load_scene(path)
    message = str(info.value)
    assert str(path) in message
    return message


def test_base_scene_loads(tmp_path):
    scene = load_scene(write(tmp_path, BASE))
    (run,) = scene.runs
    assert (scene.name, run.steps, run.dt, run.every, run.scheme) == (
        "test",
        3,
        0.01,
        1,
        "implicit",
    )
    assert run.bodies[0].curve.n_disks == 5
    assert run.bodies[0].material.alpha22 == 1.0


@pytest.mark.parametrize(
    ("change", "expected"),
    [
        (("[simulation]", "[simulation]\ncolour = 3"), "simulation.colour: unknown key"),
        (("dt = 0.01", "dt = -0.01"), "simulation.dt: must be > 0"),
        (("dt = 0.01", "dt = 0"), "simulation.dt: must be > 0"),
        (("dt = 0.01", 'dt = "fast"'), "simulation.dt: must be a number, got string"),
        (("steps = 3", "steps = 2.5"), "simulation.steps: must be an integer"),
        (("mu = 1", "mu = -1"), "material.mu: density must be >= 0"),
        (("mu = 1", "mu = { along_u = [1, -2] }"), "material.mu.along_u: entry 1 must be >= 0"),
        (("alpha = 1", "alpha = [1, 2, 3]"), "material.alpha: must be one density or a list of 2"),
        (('type = "fix_ends"', 'type = "fix_everything"'), "constraints[0].type: unknown type"),
        (("g = [0, -1]", "g = [0, -1, 0]"), "forces[0].g: must have 2 numbers"),
        (("g = [0, -1]", "g = [0, true]"), "forces[0].g: must be a list of numbers"),
        (("steps = 3", 'steps = 3\nscheme = "rk4"'), "simulation.scheme: must be one of"),
        (("[[curves]]", "[[curves]]\ndegree = 0"), "curves[0]: degree must be a positive integer"),
        ((", 0.05], [4", ", -0.05], [4"), "curves[0]: radius must be > 0"),
    ],
)
def test_bad_values_name_the_key_path(tmp_path, change, expected):
    old, new = change
    assert old in BASE
    message = error_of(tmp_path, BASE.replace(old, new, 1))
    assert expected in message


def test_malformed_toml_gives_the_line(tmp_path):
    text = BASE.replace("dt = 0.01", "dt = = 0.01")
    line = text.splitlines().index("dt = = 0.01") + 1
    message = error_of(tmp_path, text)
    assert "invalid TOML" in message and f"line {line}," in message


def test_missing_file_and_unknown_name():
    with pytest.raises(SceneError, match="no such scene file"):
        load_scene("/nonexistent/scene.toml")
    with pytest.raises(SceneError, match="experiment-1"):  # lists the built-in names
        load_scene("no-such-scene")


def test_references_are_checked(tmp_path):
    bad_disk = BASE + '\n[[forces]]\ntype = "disk"\ndisk = 7\nforce = [0, 0, 1]\n'
    assert "forces[1]: disk index 7 out of range" in error_of(tmp_path, bad_disk)
    bad_u = BASE + '\n[[forces]]\ntype = "point"\nu = 1.5\nforce = [0, 1]\n'
    assert "forces[1].u: must lie in the curve's domain" in error_of(tmp_path, bad_u)
    bad_a = BASE + '\n[[constraints]]\ntype = "linear"\nA = [[1, 0]]\nb = [0]\n'
    assert "constraints[1].A: needs 15 columns" in error_of(tmp_path, bad_a)


def test_steps_and_duration(tmp_path):
    text = BASE.replace("steps = 3", "duration = 0.1")
    assert load_scene(write(tmp_path, text)).runs[0].steps == 10
    both = BASE.replace("steps = 3", "steps = 3\nduration = 0.1")
    assert "steps or duration, not both" in error_of(tmp_path, both)
    over = load_scene(write(tmp_path, text), {"simulation.steps": 4, "simulation.dt": 0.02})
    assert (over.runs[0].steps, over.runs[0].dt) == (4, 0.02)


def test_density_along_u_interpolates():
    f = density_function({"along_u": [1.0, 3.0]}, (0.0, 2.0))
    u = np.array([[0.0, 1.0, 2.0]])
    assert np.allclose(f(u, 0 * u), [[1.0, 2.0, 3.0]])
    m = Material(mu=f, alpha=(f, 1.0))
    assert np.allclose(m.density("alpha11", u, 0 * u), [[1, 2, 3]])
    g = density_function({"along_u": [0.0, 4.0, 0.0], "u": [0.0, 0.5, 2.0]}, (0.0, 2.0))
    assert np.allclose(g(np.array([0.25, 1.25]), 0.0), [2.0, 2.0])


def test_sweep_makes_one_run_per_value(tmp_path):
    text = BASE + '\n[sweep]\n"material.alpha" = [1, 2, 4]\n'
    scene = load_scene(write(tmp_path, text))
    assert [r.label for r in scene.runs] == ["alpha=1", "alpha=2", "alpha=4"]
    assert [r.bodies[0].material.alpha11 for r in scene.runs] == [1.0, 2.0, 4.0]
    bad = BASE + '\n[sweep]\n"material.alpha" = [1, -2]\n'
    message = error_of(tmp_path, bad)
    assert "material.alpha: density must be >= 0" in message and "sweep value 1" in message


def test_every_constraint_and_force_type_builds(tmp_path):
    text = (
        BASE
        + """
[[constraints]]
type = "pin_point"
u = 0.5

[[curves.constraints]]
type = "linear"
A = [[0, 0, 1, 0, 0, -1, 0, 0, 0, 0, 0, 0, 0, 0, 0]]
b = [0]

[[curves.forces]]
type = "point"
u = 0.25
force = [0, -1]
profile = { type = "ramp", duration = 0.02 }

[[curves.forces]]
type = "disk"
disk = -2
force = [0, 0, -0.01]

[[curves.forces]]
type = "normal"
along_u = [0, 1, 0]
profile = { type = "sinusoid", frequency = 2, amplitude = 0.5, offset = 0.5 }

[[curves.forces]]
type = "distributed"
value = [0.1, 0]
profile = { type = "constant", value = 2 }
"""
    )
    scene = load_scene(write(tmp_path, text))
    summaries = run_scene(scene, tmp_path / "out", progress=False)
    assert summaries[0]["status"] == "completed"
    assert summaries[0]["frames"]["count"] == 4


@pytest.mark.parametrize("name", sorted(builtin_scenes()))
def test_builtin_scene_runs_a_few_steps(name, tmp_path):
    scene = load_scene(name, {"simulation.steps": 2, "output.every": 2})
    assert scene.description
    summaries = run_scene(scene, tmp_path, progress=False)
    for summary in summaries:
        assert summary["status"] == "completed"
        assert summary["frames"]["count"] == 2
        energies = read_energies(tmp_path / summary["run"] / "energies.csv")
        assert energies["step"].tolist() == [0, 1, 2]
        assert np.all(np.isfinite(energies["total"]))


# -- physics direction of the paper's figures (Table 1, Figs. 3 and 4) ----------------------
def final_states(name, overrides):
    """Step every run of a built-in scene without writing files; the last state of each."""
    scene = load_scene(name, overrides)
    finals = []
    for run in scene.runs:
        (sim,) = run.simulations()
        for _ in range(run.steps):
            state = sim.step()
        finals.append(state)
    return scene, finals


def test_higher_tension_gives_a_tighter_bowstring():
    fast = {"simulation.dt": 0.04, "simulation.steps": 30, "simulation.grid": [41, 5]}
    scene, finals = final_states("bow", fast)
    assert [r.values["material.alpha"] for r in scene.runs] == [40, 80, 160]
    pull = [500.0 - s.curve.skeleton(0.5)[0] for s in finals]  # pulled right-to-left
    assert pull[0] > pull[1] > pull[2] > 10.0
    assert pull[0] / pull[2] > 2.5  # roughly 1 / alpha


def test_higher_rigidity_gives_a_smaller_pole_deflection():
    fast = {"simulation.dt": 0.02, "simulation.steps": 40, "simulation.grid": [41, 5]}
    scene, finals = final_states("metal-pole", fast)
    assert [r.values["material.beta"] for r in scene.runs] == [100, 200, 400]
    sag = [500.0 - s.curve.skeleton(0.0)[1] for s in finals]  # ends pushed down
    assert sag[0] > sag[1] > sag[2] > 10.0
    assert sag[0] / sag[2] > 2.5  # roughly 1 / beta
    for s in finals:  # the middle stays where it was
        assert np.allclose(s.p.reshape(-1, 3)[4, :2], [500.0, 500.0])


def test_radii_move_in_experiment_1_and_stay_in_experiment_2():
    start = load_scene("experiment-1").runs[0].bodies[0].curve.disks[:, 2]
    _, (free,) = final_states("experiment-1", {})
    _, (held,) = final_states("experiment-2", {})
    r_free, r_held = free.p[2::3], held.p[2::3]
    assert np.max(np.abs(r_free - start) / start) > 0.3
    assert np.allclose(r_held, start, rtol=0, atol=1e-9)
    sag = [500.0 - s.curve.skeleton(0.5)[1] for s in (free, held)]
    assert min(sag) > 50.0  # both sag visibly under the load


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ('type = "fix_ends"', 'type = ["fix_ends"]', "constraints[0].type: must be a string"),
        ("dt = 0.01", "dt = 1" + "0" * 400, "simulation.dt: must be a finite number"),
        ("g = [0, -1]", "g = [0, -1" + "0" * 400 + "]", "forces[0].g: entry 1 must be finite"),
        ("steps = 3", "duration = 1e300", "more than"),
        ("mu = 1", "mu = 0", "material.mu: the mass density is zero everywhere"),
        ("[simulation]", "[simulation]\ngrid = [1000000000, 5]", "simulation.grid: at most"),
        ("[simulation]", '[simulation]\n"bad\\nkey" = 1', 'simulation."bad\\nkey": unknown key'),
        ("dt = 0.01", "dt = 1" + "0" * 5000, "invalid TOML"),
        ("dt = 0.01", "dt = " + "[" * 5000 + "]" * 5000, "invalid TOML"),
    ],
)
def test_hostile_values_give_scene_errors(tmp_path, old, new, expected):
    message = error_of(tmp_path, BASE.replace(old, new, 1))
    assert expected in message
    assert "\n" not in message


def test_missing_tables_get_their_defaults(tmp_path):
    text = BASE.replace("[simulation]\ndt = 0.01\nsteps = 3\n", "")
    run = load_scene(write(tmp_path, text)).runs[0]
    assert (run.dt, run.every, run.steps) == (0.008, 1, 100)


def test_non_utf8_file(tmp_path):
    path = tmp_path / "latin1.toml"
    path.write_bytes(BASE.replace("a small scene", "une sc\xe8ne").encode("latin-1"))
    with pytest.raises(SceneError, match="not UTF-8"):
        load_scene(path)


def test_strands_are_batched_and_match_separate_simulations():
    run = load_scene("hair", {"simulation.steps": 3, "simulation.grid": [25, 5]}).runs[0]
    ((batch, members),) = run.batches()
    assert members == list(range(len(run.bodies)))
    singles = run.simulations()
    for _ in range(3):
        together = batch.step()
        apart = [sim.step() for sim in singles]
    assert np.allclose(together.p, np.concatenate([s.p for s in apart]), rtol=0, atol=1e-9)
    assert together.kinetic == pytest.approx(sum(s.kinetic for s in apart))


def test_bodies_with_other_knots_or_material_get_their_own_batch(tmp_path):
    text = (
        BASE
        + """
[[curves]]
disks = [[0, 1, 0.05], [1, 1, 0.05], [2, 1, 0.05], [3, 1, 0.05], [4, 1, 0.05]]

[[curves]]
disks = [[0, 2, 0.05], [1, 2, 0.05], [2, 2, 0.05], [3, 2, 0.05], [4, 2, 0.05]]
material = { mu = 2 }

[[curves]]
disks = [[0, 3, 0.05], [1, 3, 0.05], [2, 3, 0.05], [3, 3, 0.05]]
"""
    )
    run = load_scene(write(tmp_path, text)).runs[0]
    assert sorted(members for _, members in run.batches()) == [[0, 1], [2], [3]]
    summaries = run_scene(load_scene(write(tmp_path, text)), tmp_path / "out", progress=False)
    import meshio

    mesh = meshio.read(tmp_path / "out" / "frame_0003_disks.vtu")
    centres = [mesh.points[mesh.point_data["curve"] == c, 1].mean() for c in range(4)]
    assert np.allclose(centres, [0, 1, 2, 3], atol=0.2)  # body order kept in the export
    assert summaries[0]["status"] == "completed"


def test_region_lost_while_stepping_is_a_simulation_failure(tmp_path, monkeypatch):
    """A CurveError out of a step (the region lost) must end the run like any simulation
    failure. (Frames are not rebuilt as checked curves: the step's StateCheck accepts
    exactly what DiskBSpline accepts.)"""
    import json

    from ddbsc import CurveError, Simulation, SimulationError

    real = Simulation.step

    def step(self):
        if self.state.step >= 0:  # the first step
            raise CurveError("the envelope does not exist at u = 0.5")
        return real(self)

    monkeypatch.setattr(Simulation, "step", step)
    scene = load_scene("experiment-1", {"simulation.steps": 4, "output.every": 1})
    with pytest.raises(SimulationError, match="step 1 .*region lost.*u = 0.5"):
        run_scene(scene, tmp_path, progress=False)
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "failed" and "region lost" in summary["message"]
