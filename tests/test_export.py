"""Exported files round-trip through meshio and pyvista; writes are atomic; Ctrl-C is safe."""

from __future__ import annotations

import json
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from ddbsc import DiskBSpline, Material
from ddbsc.geometry.region import outline
from ddbsc.output.export import (
    SERIES,
    FrameWriter,
    atomic_write,
    read_pvd,
    region_frame,
    region_velocity,
    svg_outline,
    write_json,
)
from ddbsc.scenes import load_scene, run_scene


@pytest.fixture
def curves():
    a = DiskBSpline([[0, 0, 0.1], [1, 0.5, 0.2], [2, 0, 0.2], [3, 0.5, 0.1]])
    b = DiskBSpline([[0, 2, 0.1], [1, 2, 0.15], [2, 2.2, 0.15], [3, 2, 0.1], [4, 2.5, 0.1]])
    return [a, b]


def test_region_velocity_is_j_pdot(curves):
    curve = curves[0]
    pdot = np.random.default_rng(0).normal(size=3 * curve.n_disks)
    u, v = np.array([0.0, 0.3, 1.0]), np.array([-1.0, 0.2, 1.0])
    expected = np.einsum("kij,j->ki", curve.jacobian(u, v), pdot)
    assert np.allclose(region_velocity(curve, pdot, u, v), expected, atol=1e-13)


def test_energy_densities(curves):
    curve = curves[0]
    pdot = np.random.default_rng(1).normal(size=3 * curve.n_disks)
    mesh = region_frame([curve], [pdot], [Material(mu=2.0, alpha=(3.0, 0.0))], grid=(31, 7))
    u, v = mesh.point_data["u"], mesh.point_data["v"]
    vel = np.einsum("kij,j->ki", curve.jacobian(u, v), pdot)
    assert np.allclose(mesh.point_data["kinetic_energy_density"], np.sum(vel**2, axis=-1))
    h = 1e-5
    inner = (u > h) & (u < 1 - h)
    su = (curve.evaluate(u[inner] + h, v[inner]) - curve.evaluate(u[inner] - h, v[inner])) / (2 * h)
    tension = 0.5 * 3.0 * np.sum(su**2, axis=-1)
    assert np.allclose(mesh.point_data["tension_density"][inner], tension, rtol=1e-6)


def test_frames_round_trip_with_meshio_and_pyvista(curves, tmp_path):
    pv = pytest.importorskip("pyvista")
    rng = np.random.default_rng(2)
    velocities = [rng.normal(size=3 * c.n_disks) for c in curves]
    materials = [Material(mu=1.5, alpha=2.0), Material(mu=1.0)]
    writer = FrameWriter(tmp_path, grid=(21, 5))
    written = region_frame(curves, velocities, materials, grid=(21, 5))
    record = writer.write(0.25, curves, velocities, materials, step=7)
    assert record == {
        "index": 0,
        "step": 7,
        "time": 0.25,
        "files": {s: f"frame_0000_{s}.vtu" for s in SERIES},
    }
    back = meshio.read(tmp_path / "frame_0000_region.vtu")
    grid = pv.read(tmp_path / "frame_0000_region.vtu")
    assert np.allclose(back.points, written.points)
    assert np.array_equal(back.cells_dict["triangle"], written.cells_dict["triangle"])
    assert np.allclose(grid.points, written.points)
    for key in ("u", "v", "radius", "velocity", "kinetic_energy_density", "tension_density"):
        assert np.allclose(back.point_data[key], written.point_data[key]), key
        assert np.allclose(grid.point_data[key], written.point_data[key]), key
    assert back.point_data["velocity"].shape == (len(written.points), 2)
    assert set(np.unique(back.point_data["curve"])) == {0, 1}
    outline_mesh = meshio.read(tmp_path / "frame_0000_outline.vtu")
    first = outline_mesh.points[outline_mesh.point_data["curve"] == 0, :2]
    assert np.allclose(first, outline(curves[0]))
    assert len(outline_mesh.cells_dict["line"]) == len(outline_mesh.points)  # closed loops
    disks = meshio.read(tmp_path / "frame_0000_disks.vtu")
    mask = (disks.point_data["disk"] == 0) & (disks.point_data["curve"] == 1)
    assert np.allclose(disks.points[mask, :2].mean(axis=0), curves[1].disks[0, :2])
    assert np.allclose(disks.point_data["radius"][mask], curves[1].disks[0, 2])
    collection = pv.read(tmp_path / "region.pvd")
    assert collection.n_blocks == 1


def test_pvd_lists_completed_frames_in_order(curves, tmp_path):
    writer = FrameWriter(tmp_path, grid=(11, 3))
    for k in range(3):
        writer.write(0.1 * k, curves, step=k)
    for series in SERIES:
        entries = read_pvd(tmp_path / f"{series}.pvd")
        assert entries == [(0.1 * k, f"frame_{k:04d}_{series}.vtu") for k in range(3)]
    ET.parse(tmp_path / "region.pvd")  # well-formed XML


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "data.json"
    write_json(target, {"a": np.float64(1.5), "b": np.arange(2)})
    assert json.loads(target.read_text()) == {"a": 1.5, "b": [0, 1]}

    def broken(tmp):
        with open(tmp, "w") as fh:
            fh.write("partial")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, broken)
    assert json.loads(target.read_text()) == {"a": 1.5, "b": [0, 1]}
    assert sorted(p.name for p in tmp_path.iterdir()) == ["data.json"]


def test_svg_outline_is_a_closed_path(curves, tmp_path):
    path = svg_outline(tmp_path / "o.svg", [outline(c) for c in curves])
    root = ET.parse(path).getroot()
    paths = root.findall("{http://www.w3.org/2000/svg}path")
    assert len(paths) == 2
    d = paths[0].get("d")
    assert d.startswith("M ") and d.endswith(" Z")
    assert d.count(" L ") == len(outline(curves[0])) - 1


def test_ctrl_c_keeps_exactly_the_finished_frames(tmp_path):
    scene = load_scene("experiment-2", {"simulation.steps": 12, "output.every": 2})
    done = []

    def interrupt_after_three(frame):
        done.append(frame["index"])
        if len(done) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_scene(scene, tmp_path, progress=False, on_frame=interrupt_after_three)
    for series in SERIES:
        entries = read_pvd(tmp_path / f"{series}.pvd")
        assert [name for _, name in entries] == [f"frame_{k:04d}_{series}.vtu" for k in range(3)]
        for _, name in entries:
            meshio.read(tmp_path / name)
    assert not list(tmp_path.glob(".*.tmp"))
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    assert len(summary["frames"]) == 3


def test_summary_records_energies_and_versions(tmp_path):
    scene = load_scene("experiment-1", {"simulation.steps": 4, "output.every": 2})
    (summary,) = run_scene(scene, tmp_path, progress=False)
    on_disk = json.loads((tmp_path / "summary.json").read_text())
    assert on_disk["status"] == "completed"
    e = on_disk["energies"]
    assert e["step"] == [0, 1, 2, 3, 4] and len(e["kinetic"]) == 5
    assert np.allclose(e["total"], np.add(e["kinetic"], e["potential"]))
    assert on_disk["parameters"]["dt"] == 0.008
    assert {"ddbsc", "numpy", "meshio"} <= set(on_disk["versions"])
    assert [f["step"] for f in on_disk["frames"]] == [0, 2, 4]
