"""Exported files: the fields (exact derivatives), the meshes, VTU files that meshio,
pyvista and ParaView's filters read, energies.csv, a small summary; atomic writes, Ctrl-C
and the writer process."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import meshio
import numpy as np
import pytest

from ddbsc import DiskBSpline, Material, Simulation
from ddbsc.geometry.region import outline
from ddbsc.output import writer as writer_module
from ddbsc.output.energies import CurveEnergies, read_energies, truncate_energies
from ddbsc.output.export import (
    COLLECTION,
    SERIES,
    FrameWriter,
    atomic_write,
    read_pvd,
    region_frame,
    region_velocity,
    svg_animation,
    svg_outline,
    write_json,
)
from ddbsc.output.fields import ENERGIES, Sampler, energy_densities
from ddbsc.output.meshes import FrameGeometry
from ddbsc.output.vtk import VERTEX, Piece, VTUFormat
from ddbsc.scenes import load_scene, run_scene

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def curves():
    a = DiskBSpline([[0, 0, 0.1], [1, 0.5, 0.2], [2, 0, 0.2], [3, 0.5, 0.1]])
    b = DiskBSpline([[0, 2, 0.1], [1, 2, 0.15], [2, 2.2, 0.15], [3, 2, 0.1], [4, 2.5, 0.1]])
    return [a, b]


MATERIALS = [Material(mu=1.5, alpha=(2.0, 0.5), beta=(1.0, 2.0, 3.0)), Material(mu=1.0, beta=4.0)]


# -- fields ---------------------------------------------------------------------------------
def test_region_velocity_is_j_pdot(curves):
    curve = curves[0]
    pdot = np.random.default_rng(0).normal(size=3 * curve.n_disks)
    u, v = np.array([0.0, 0.3, 1.0]), np.array([-1.0, 0.2, 1.0])
    expected = np.einsum("kij,j->ki", curve.jacobian(u, v), pdot)
    assert np.allclose(region_velocity(curve, pdot, u, v), expected, atol=1e-13)


def test_energy_densities_against_differences(curves):
    """The formula of the paper, checked against derivatives by differences of s."""
    curve, material = curves[0], MATERIALS[0]
    pdot = np.random.default_rng(1).normal(size=3 * curve.n_disks)
    u, v = np.meshgrid(np.linspace(0.05, 0.95, 7), np.linspace(-0.9, 0.9, 5), indexing="ij")
    e = energy_densities(curve, material, pdot, u, v)
    h = 1e-4

    def s(du=0.0, dv=0.0):
        return curve.evaluate(u + du, v + dv)

    su, sv = (s(h) - s(-h)) / (2 * h), (s(0, h) - s(0, -h)) / (2 * h)
    suu, svv = (s(h) - 2 * s() + s(-h)) / h**2, (s(0, h) - 2 * s() + s(0, -h)) / h**2
    suv = (s(h, h) - s(h, -h) - s(-h, h) + s(-h, -h)) / (4 * h * h)
    sq = {k: np.sum(x**2, axis=-1) for k, x in dict(u=su, v=sv, uu=suu, uv=suv, vv=svv).items()}
    vel = np.einsum("...ij,j->...i", curve.jacobian(u, v), pdot)
    np.testing.assert_allclose(e["tension"], 0.5 * (2.0 * sq["u"] + 0.5 * sq["v"]), rtol=1e-6)
    rigidity = 0.5 * (sq["uu"] + 2.0 * sq["uv"] + 3.0 * sq["vv"])
    np.testing.assert_allclose(e["rigidity"], rigidity, rtol=1e-4, atol=1e-8 * rigidity.max())
    np.testing.assert_allclose(e["kinetic"], 0.75 * np.sum(vel**2, axis=-1), rtol=1e-12)
    np.testing.assert_allclose(e["potential"], e["tension"] + e["rigidity"], rtol=1e-14)
    np.testing.assert_allclose(e["total"], e["potential"] + e["kinetic"], rtol=1e-14)


@pytest.mark.parametrize("compiled", [True, False])
def test_many_curves_at_once_equal_the_curve_methods(curves, compiled):
    """The batched path of the frame writer (basis kept, jets at d + i h rates) against
    DiskBSpline.derivatives and J pdot, curve by curve."""
    a = curves[0]
    b = a.with_p(1.1 * a.p + 0.05)
    rng = np.random.default_rng(2)
    pdot = rng.normal(size=(2, 4, 3)) * 1e3
    u, v = np.linspace(0, 1, 9), np.linspace(-1, 1, 5)
    d, sdot, _ = Sampler(3, a.knots, u).fields(
        np.stack([a.disks, b.disks]), pdot, v, compiled=compiled
    )
    uu, vv = np.meshgrid(u, v, indexing="ij")
    for k, c in enumerate([a, b]):
        np.testing.assert_allclose(d[k], c.derivatives(uu, vv), rtol=0, atol=1e-13)
        vel = region_velocity(c, pdot[k].ravel(), uu, vv)
        np.testing.assert_allclose(sdot[k], vel, rtol=0, atol=1e-12 * np.abs(vel).max())


def test_the_compiled_pass_equals_numpy(curves):
    """Jets, J pdot and densities in one compiled loop against the numpy arithmetic."""
    a = curves[0]
    rng = np.random.default_rng(6)
    disks = np.stack([a.disks, a.with_p(a.p * 0.9 + 0.1).disks])
    pdot = rng.normal(size=disks.shape)
    sampler = Sampler(3, a.knots, np.linspace(0, 1, 11))
    v = np.linspace(-1, 1, 5)
    uu, vv = np.meshgrid(sampler.u, v, indexing="ij")
    coef = {k: MATERIALS[0].density(k, uu, vv) for k in ("mu", "alpha11", "alpha22")}
    coef |= {"beta11": 1.0 + uu, "beta12": np.stack([vv**2, 2 * vv**2]), "beta22": 3.0}
    fast = sampler.fields(disks, pdot, v, coef)
    slow = sampler.fields(disks, pdot, v, coef, compiled=False)
    for x, y in zip(fast[:2], slow[:2], strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-13, atol=1e-13 * np.abs(y).max())
    for name in ENERGIES:
        np.testing.assert_allclose(fast[2][name], slow[2][name], rtol=1e-12)


def test_frame_densities_are_the_engine_facing_function(curves):
    geometry = FrameGeometry(curves, MATERIALS, grid=(17, 5))
    pdot = [np.random.default_rng(3).normal(size=3 * c.n_disks) for c in curves]
    region = geometry.region([c.disks for c in curves], pdot)
    for k, (c, m) in enumerate(zip(curves, MATERIALS, strict=True)):
        sel = region.point_data["curve"] == k
        e = energy_densities(
            c, m, pdot[k], region.point_data["u"][sel], region.point_data["v"][sel]
        )
        for name in ENERGIES:
            got = region.point_data[f"{name}_energy_density"][sel]
            np.testing.assert_allclose(got, e[name], rtol=1e-12, atol=1e-12 * e[name].max())


def test_per_curve_energies_add_up_to_the_engines(curves):
    """On the default (Gauss) grid the quadrature of the densities is the engine's own."""
    from ddbsc import FixEnds, Gravity

    strands = [curves[0], curves[0].with_p(curves[0].p + 0.3)]
    sim = Simulation(strands, MATERIALS[0], constraints=[FixEnds()], forces=[Gravity([0, -9])])
    for _ in range(5):
        state = sim.step()
    per = CurveEnergies([sim], [1, 0])([state.p], [state.velocity])
    assert per[:, 0].sum() == pytest.approx(state.kinetic, rel=1e-12)
    assert per[:, 3].sum() == pytest.approx(state.potential, rel=1e-11)
    alone = Simulation(strands[1], MATERIALS[0], constraints=[FixEnds()], forces=[Gravity([0, -9])])
    for _ in range(5):
        single = alone.step()
    assert per[0, 0] == pytest.approx(single.kinetic, rel=1e-10)  # output order: strand 1 first
    assert per[0, 3] == pytest.approx(single.potential, rel=1e-10)


# -- meshes and files -------------------------------------------------------------------------
def signed_areas(points, cells):
    p = points[cells][..., :2]
    x, y = p[..., 0], p[..., 1]
    return 0.5 * np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)


def test_region_is_quads_with_caps_counterclockwise(curves):
    mesh = region_frame(curves, grid=(21, 9))
    assert [c.type for c in mesh.cells] == ["quad", "triangle"]
    for block in mesh.cells:
        assert np.all(signed_areas(mesh.points, block.data) > 0)
    grid = 21 * 9
    first = mesh.point_data["curve"] == 0
    assert np.allclose(
        mesh.points[first][:grid, :2],
        curves[0]
        .evaluate(*np.meshgrid(np.linspace(0, 1, 21), np.linspace(-1, 1, 9), indexing="ij"))
        .reshape(-1, 2),
    )
    caps = np.concatenate(mesh.cell_data["cap"])
    assert set(caps) == {0, 1, 2}
    # the caps fill the end disks: the region's area is the outline polygon's
    polygon = outline(curves[0])
    x, y = polygon[:, 0], polygon[:, 1]
    area = 0.5 * abs(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    total = sum(
        signed_areas(mesh.points, b.data[np.all(first[b.data], axis=1)]).sum() for b in mesh.cells
    )
    assert total == pytest.approx(area, rel=2e-3)


def test_region_cells_are_good_quads():
    pv = pytest.importorskip("pyvista")
    curve = DiskBSpline([[0, 0, 0.3], [1, 0.6, 0.4], [2, 0, 0.5], [3, 0.6, 0.4], [4, 0, 0.3]])
    grid = pv.from_meshio(region_frame([curve]))
    quality = grid.cell_quality("scaled_jacobian").cell_data["scaled_jacobian"]
    assert np.median(quality) > 0.95 and quality.min() > 0  # the triangulation's was 0.29


def test_vtu_files_read_back_exactly_in_meshio_and_pyvista(tmp_path):
    """Raw appended data in every layout (meshio's reader once took one array for another)."""
    pv = pytest.importorskip("pyvista")
    rng = np.random.default_rng(4)
    for trial in range(25):
        n = int(rng.integers(1, 30))
        point_data = {}
        for i in range(int(rng.integers(0, 6))):
            kind = rng.integers(3)
            shape = (n, 3) if kind == 0 else (n,)
            value = rng.integers(0, 9, n).astype(np.int32) if kind == 2 else rng.normal(size=shape)
            point_data[f"a{i}"] = value
        field_data = {f"f{i}": rng.normal(size=int(rng.integers(1, 4))) for i in range(3)}
        piece = Piece(
            rng.normal(size=(n, 3)), [(VERTEX, np.arange(n)[:, None])], point_data, {}, field_data
        )
        path = tmp_path / f"{trial}.vtu"
        path.write_bytes(VTUFormat(piece).tobytes(piece))
        for mesh in (meshio.read(path), pv.read(path)):
            assert np.array_equal(np.asarray(mesh.points, dtype=float), piece.points)
            for key, value in point_data.items():
                assert np.array_equal(np.asarray(mesh.point_data[key]).reshape(value.shape), value)
            for key, value in field_data.items():
                assert np.array_equal(mesh.field_data[key], value)


def test_frames_round_trip_with_meshio_and_pyvista(curves, tmp_path):
    pv = pytest.importorskip("pyvista")
    rng = np.random.default_rng(5)
    velocities = [rng.normal(size=3 * c.n_disks) for c in curves]
    writer = FrameWriter(tmp_path, grid=(21, 5))
    record = writer.write(0.25, curves, velocities, MATERIALS, step=7)
    assert record == {
        "index": 0,
        "step": 7,
        "time": 0.25,
        "files": {s: f"frame_0000_{s}.vtu" for s in SERIES},
    }
    written = region_frame(curves, velocities, MATERIALS, grid=(21, 5))
    back = meshio.read(tmp_path / "frame_0000_region.vtu")
    grid = pv.read(tmp_path / "frame_0000_region.vtu")
    assert np.allclose(back.points, written.points) and np.allclose(grid.points, written.points)
    assert back.point_data["velocity"].shape == (len(written.points), 3)
    for key, value in written.point_data.items():
        assert np.allclose(back.point_data[key], value), key
        assert np.allclose(grid.point_data[key], value), key
    assert float(back.field_data["TimeValue"][0]) == 0.25 and int(grid.field_data["step"][0]) == 7
    outline_mesh = meshio.read(tmp_path / "frame_0000_outline.vtu")
    first = outline_mesh.points[outline_mesh.point_data["curve"] == 0, :2]
    assert np.allclose(first, outline(curves[0]), rtol=0, atol=1e-13)
    assert len(outline_mesh.cells_dict["line"]) == len(outline_mesh.points)  # closed loops
    disks = meshio.read(tmp_path / "frame_0000_disks.vtu")
    assert list(disks.cells_dict) == ["vertex"]
    centres = np.concatenate([c.disks for c in curves])
    assert np.allclose(disks.points[:, :2], centres[:, :2])
    assert np.allclose(disks.point_data["radius"], centres[:, 2])
    assert np.allclose(
        disks.point_data["velocity"][:, :2], np.concatenate(velocities).reshape(-1, 3)[:, :2]
    )
    assert disks.point_data["disk"].tolist() == [0, 1, 2, 3, 0, 1, 2, 3, 4]
    collection = pv.read(tmp_path / "region.pvd")
    assert collection.n_blocks == 1


def run_short(tmp_path, name="experiment-1", steps=4, every=2, **kwargs):
    scene = load_scene(name, {"simulation.steps": steps, "output.every": every})
    return run_scene(scene, tmp_path, progress=False, **kwargs)


def test_paraview_filters_on_a_run(tmp_path):
    """What a ParaView user does with a run, through pyvista (VTK's own filters)."""
    pv = pytest.importorskip("pyvista")
    run_short(tmp_path, steps=6, every=3)
    everything = pv.PVDReader(str(tmp_path / COLLECTION))
    assert everything.time_values == [0.0, 0.024, 0.048]
    everything.set_active_time_value(0.048)
    blocks = everything.read()
    region, _, _, disks = (blocks[i] for i in range(4))
    first = pv.read(tmp_path / "frame_0000_region.vtu")
    arrows = region.glyph(orient="velocity", scale=False, factor=0.05)
    assert arrows.n_points > region.n_points
    assert np.abs(region.point_data["velocity"][:, :2]).max() > 0
    back = region.warp_by_vector("displacement", factor=-1.0)  # back to the first frame
    np.testing.assert_allclose(back.points, first.points, atol=1e-9)
    assert region.threshold(0.5, scalars="cap", invert=True).n_cells == np.sum(
        region.cell_data["cap"] == 0
    )
    dense = region.threshold(
        np.median(region.point_data["total_energy_density"]), scalars="total_energy_density"
    )
    assert 0 < dense.n_cells < region.n_cells
    circles = disks.glyph(geom=pv.Circle(radius=0.5, resolution=32), scale="diameter", orient=False)
    x0, x1, y0, y1 = circles.bounds[:4]
    centres, radius = disks.points[:, :2], disks.point_data["radius"]
    np.testing.assert_allclose([x0, y0], (centres - radius[:, None]).min(axis=0), rtol=1e-3)
    np.testing.assert_allclose([x1, y1], (centres + radius[:, None]).max(axis=0), rtol=1e-3)
    for name in ("kinetic", "potential", "tension", "rigidity", "total"):
        assert f"{name}_energy" in region.field_data
    assert region.field_data["curve_potential_energy"].shape == (1,)


def test_pvd_lists_completed_frames_in_order(curves, tmp_path):
    writer = FrameWriter(tmp_path, grid=(11, 3))
    for k in range(3):
        writer.write(0.1 * k, curves, step=k)
    for series in SERIES:
        entries = read_pvd(tmp_path / f"{series}.pvd")
        assert entries == [(0.1 * k, f"frame_{k:04d}_{series}.vtu") for k in range(3)]
    root = ET.parse(tmp_path / COLLECTION).getroot()
    parts = [(d.get("timestep"), d.get("part"), d.get("file")) for d in root.iter("DataSet")]
    assert len(parts) == 12 and parts[5] == (repr(0.1), "1", "frame_0001_outline.vtu")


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
    path = svg_outline(
        tmp_path / "o.svg", [outline(c) for c in curves], fill=["#ff0000", "#00ff00"]
    )
    root = ET.parse(path).getroot()
    paths = root.findall("{http://www.w3.org/2000/svg}path")
    assert [p.get("fill") for p in paths] == ["#ff0000", "#00ff00"]
    d = paths[0].get("d")
    assert d.startswith("M ") and d.endswith(" Z")
    assert d.count(" L ") == len(outline(curves[0])) - 1


def test_svg_animation_steps_through_the_frames(curves, tmp_path):
    frames = [[outline(c.with_p(c.p + 0.1 * k)) for c in curves] for k in range(3)]
    bounds = (-1.0, 5.0, -1.0, 3.0)
    path = svg_animation(tmp_path / "a.svg", frames, [0.1, 0.2, 0.1], bounds, background=None)
    root = ET.parse(path).getroot()
    ns = "{http://www.w3.org/2000/svg}"
    assert root.find(f"{ns}rect") is None  # transparent
    animations = root.findall(f"{ns}path/{ns}animate")
    assert len(animations) == 2
    assert animations[0].get("dur") == "0.4000s" and animations[0].get("calcMode") == "discrete"
    assert animations[0].get("keyTimes") == "0.000000;0.250000;0.750000"
    assert len(animations[1].get("values").split(";")) == 3


# -- runs -------------------------------------------------------------------------------------
def test_summary_is_small_and_energies_csv_holds_every_step(tmp_path):
    (summary,) = run_short(tmp_path / "a", steps=4, every=2)
    run_short(tmp_path / "b", steps=40, every=20)
    on_disk = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert on_disk["status"] == "completed" and on_disk["format"] == 2
    assert on_disk["frames"] == {"count": 3, "every": 2, "last_step": 4, "last_time": 0.032}
    assert "energies" not in on_disk and on_disk["final"]["step"] == 4
    sizes = [(tmp_path / d / "summary.json").stat().st_size for d in "ab"]
    assert abs(sizes[1] - sizes[0]) < 64  # ten times the steps, the same size
    e = read_energies(tmp_path / "a" / "energies.csv")
    assert e["step"].tolist() == [0, 1, 2, 3, 4] and e["frame"].tolist() == [0, -1, 1, -1, 2]
    assert np.allclose(e["total"], e["kinetic"] + e["potential"])
    np.testing.assert_allclose(e["tension"] + e["rigidity"], e["potential"], rtol=1e-10)
    assert e["kinetic"][-1] == on_disk["final"]["kinetic"]
    np.testing.assert_allclose(e["potential[stroke]"], e["potential"], rtol=1e-10)
    assert on_disk["parameters"]["dt"] == 0.008
    assert {"ddbsc", "numpy", "meshio"} <= set(on_disk["versions"])


def test_truncate_energies_keeps_the_rows_up_to_a_step(tmp_path):
    run_short(tmp_path, steps=4, every=2)
    path = tmp_path / "energies.csv"
    whole = path.read_text()
    truncate_energies(path, 2)
    assert path.read_text() == "".join(whole.splitlines(keepends=True)[:4])
    with pytest.raises(ValueError, match="3 rows, the checkpoint is at step 5"):
        truncate_energies(path, 5)


@pytest.mark.parametrize("writer", ["inline", "background"])
def test_ctrl_c_keeps_the_finished_frames(tmp_path, writer):
    # 31 frames: a writer process is never more than MAX_PENDING frames behind, so the
    # interruption at its third frame comes while the run is still going
    scene = load_scene("experiment-2", {"simulation.steps": 60, "output.every": 2})
    done = []

    def interrupt_after_three(frame):
        done.append(frame["index"])
        if len(done) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_scene(scene, tmp_path, progress=False, on_frame=interrupt_after_three, writer=writer)
    listed = {len(read_pvd(tmp_path / f"{s}.pvd")) for s in SERIES}
    n = listed.pop()
    assert not listed and (n == 3 if writer == "inline" else n >= 3)
    for series in SERIES:
        entries = read_pvd(tmp_path / f"{series}.pvd")
        assert [name for _, name in entries] == [f"frame_{k:04d}_{series}.vtu" for k in range(n)]
        for _, name in entries:
            meshio.read(tmp_path / name)
    assert not list(tmp_path.glob(".*.tmp"))
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["status"] == "interrupted" and summary["frames"]["count"] == n
    assert read_energies(tmp_path / "energies.csv")["frame"].max() == n - 1


def test_the_writer_process_writes_what_the_stepping_process_would(tmp_path):
    for writer in ("inline", "background"):
        (summary,) = run_short(tmp_path / writer, steps=6, every=2, writer=writer)
        assert summary["timings"]["writer"] == writer
    names = sorted(p.name for p in (tmp_path / "inline").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "background").iterdir())
    for name in names:
        if name.endswith((".vtu", ".pvd", ".csv")):
            a, b = ((tmp_path / w / name).read_bytes() for w in ("inline", "background"))
            assert a == b, name


def test_a_failing_writer_process_fails_the_run(tmp_path, monkeypatch, capsys):
    """A full disk in the writer process: the run stops with the writer's error, exit 2."""
    from ddbsc import cli

    real = writer_module.RunWriter.frame

    def frame(self, *args):
        if len(self.frames) == 2:
            raise OSError(28, "No space left on device")
        return real(self, *args)

    monkeypatch.setattr(writer_module.RunWriter, "frame", frame)  # forked: the child has it
    with pytest.raises(OSError, match="No space left on device"):
        run_short(tmp_path / "api", steps=40, every=1, writer="background")
    argv = ["run", "experiment-1", "--steps", "40", "--every", "1", "-q", "-o", str(tmp_path)]
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.strip() == f"ddbsc: error: cannot write to {tmp_path}: No space left on device"


@pytest.mark.skipif(not writer_module.background_available(), reason="no writer process here")
def test_a_killed_run_takes_its_writer_along(tmp_path):
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "ddbsc",
            "run",
            "experiment-1",
            "--steps",
            "4000",
            "--every",
            "1",
            "-q",
            "-o",
            str(tmp_path),
        ],
        cwd=ROOT,
        stderr=subprocess.PIPE,
    )
    psutil = pytest.importorskip("psutil")
    deadline = time.monotonic() + 120  # guards against a hang only
    while len(list(tmp_path.glob("frame_*_disks.vtu"))) < 5:
        assert proc.poll() is None and time.monotonic() < deadline
        time.sleep(0.01)
    writers = psutil.Process(proc.pid).children(recursive=True)
    assert writers, "no writer process"
    proc.send_signal(signal.SIGKILL)
    proc.communicate()

    def gone(p) -> bool:  # a zombie writes nothing, whoever reaps it
        try:
            return p.status() == psutil.STATUS_ZOMBIE
        except psutil.NoSuchProcess:
            return True

    while not all(gone(p) for p in writers):  # nobody writes on
        assert time.monotonic() < deadline, "the writer outlived its run"
        time.sleep(0.01)


def test_outline_and_skeleton_sampling_follow_the_region_grid():
    from ddbsc.output.meshes import (
        CAP_ARC,
        OUTLINE_SAMPLES,
        REGION_GRID,
        SKELETON_SAMPLES,
        sampling,
    )

    assert sampling(REGION_GRID) == {"outline_samples": OUTLINE_SAMPLES, "cap_arc": CAP_ARC,
                                     "skeleton_samples": SKELETON_SAMPLES}  # fmt: skip
    coarse = sampling((9, 3))
    assert coarse == {"outline_samples": 23, "cap_arc": 5, "skeleton_samples": 23}
    assert sampling((400, 41)) == sampling(REGION_GRID)  # never above the defaults
    assert sampling((3, 3))["outline_samples"] >= 3  # never below the grid's nodes
