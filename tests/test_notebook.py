"""In a notebook: a State and a run folder show as pictures and give their meshes in memory."""

from __future__ import annotations

import io

import numpy as np
import pytest

from ddbsc import DiskBSpline, FixEnds, Gravity, Material, RunFolder, Simulation
from ddbsc.output.fields import energy_densities
from ddbsc.scenes import load_scene, run_scene

pytest.importorskip("matplotlib")
iio = pytest.importorskip("imageio.v3")

MATERIAL = Material(mu=30, gamma=10, alpha=40, beta=10)


@pytest.fixture(scope="module")
def states():
    curve = DiskBSpline([[0, 0, 0.05], [1, 0.3, 0.08], [2, 0.3, 0.08], [3, 0, 0.05]])
    batch = [curve, curve.with_p(curve.p + np.tile([0.0, 1.0, 0.0], 4))]
    out = []
    for body in (curve, batch):
        sim = Simulation(body, MATERIAL, constraints=[FixEnds()], forces=[Gravity([0, -5])])
        out.append(list(sim.run(10))[-1])
    return out


def test_a_state_shows_as_a_png(states):
    for state in states:
        png = state._repr_png_()
        image = iio.imread(io.BytesIO(png))
        assert image.shape[1] == 480 and image.shape[0] >= 120
        assert np.any(np.all(np.abs(image[..., :3].astype(int) - [0xF4, 0xA6, 0xC0]) < 40, -1))


def test_a_state_gives_its_meshes(states):
    pv = pytest.importorskip("pyvista")
    one, two = states
    meshes = one.to_meshio(MATERIAL, grid=(21, 5))
    assert set(meshes) == {"region", "outline", "skeleton", "disks"}
    region = meshes["region"]
    u, v = region.point_data["u"], region.point_data["v"]
    expected = energy_densities(one.curve, MATERIAL, one.velocity, u, v)
    np.testing.assert_allclose(region.point_data["total_energy_density"], expected["total"])
    np.testing.assert_allclose(meshes["disks"].points[:, :2], one.curve.disks[:, :2])
    blocks = two.to_pyvista()
    assert isinstance(blocks, pv.MultiBlock) and blocks.keys() == [
        "region",
        "outline",
        "skeleton",
        "disks",
    ]
    assert set(np.unique(blocks["region"].point_data["curve"])) == {0, 1}
    assert blocks["disks"].n_points == 8


def test_a_run_folder_reads_back_and_shows_its_last_frame(tmp_path):
    scene = load_scene("experiment-1", {"simulation.steps": 4, "output.every": 2})
    run_scene(scene, tmp_path, progress=False)
    run = RunFolder(tmp_path)
    assert len(run) == 3 and run.times == [0.0, 0.016, 0.032]
    assert run.energies["step"].tolist() == [0, 1, 2, 3, 4]
    assert run.summary["status"] == "completed" and "3 frames" in repr(run)
    assert set(run.frame()) == {"region", "outline", "skeleton", "disks"}
    image = iio.imread(io.BytesIO(run._repr_png_()))
    assert image.shape[1] == 480
    pytest.importorskip("pyvista")
    assert run.to_pyvista(0)["disks"].n_points == scene.runs[0].bodies[0].curve.n_disks
