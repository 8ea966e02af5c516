"""One scene in chunks of strands: in this process, on a LocalCluster of two
workers, with a failing chunk, resumed per chunk; [[strands]] tables; the memory limit."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from ddbsc.distributed import partition, run_chunks
from ddbsc.errors import SceneError
from ddbsc.output.energies import read_energies
from ddbsc.output.export import read_pvd
from ddbsc.output.render import read_frame, render
from ddbsc.scenes import load_scene, run_scene
from ddbsc.scenes.hair import grow_strands

FAST = {"simulation.steps": 6, "output.every": 2}


def _states(folder, chunked: bool) -> np.ndarray:
    """The final coordinates of every strand, in body order, from the checkpoints."""
    if not chunked:
        with np.load(folder / "checkpoint.npz") as data:
            return data["batch0.p"]
    index = json.loads((folder / "chunks.json").read_text())
    parts = []
    for chunk in index["chunks"]:
        with np.load(folder / chunk["dir"] / "checkpoint.npz") as data:
            parts += [data[k] for k in sorted(data.files) if k.endswith(".p")]
    return np.concatenate(parts)


def _close(a, b, tol=1e-12) -> float:
    err = float(np.max(np.abs(np.asarray(a) - np.asarray(b))) / np.max(np.abs(b)))
    assert err <= tol, err
    return err


@pytest.fixture(scope="module")
def single(tmp_path_factory):
    """The hair scene (24 strands) run in one process."""
    out = tmp_path_factory.mktemp("single")
    run_scene(load_scene("hair", FAST), out)
    return out


def test_partition_keeps_order_and_size():
    run = load_scene("hair", FAST).runs[0]
    chunks = partition(run, 7)
    assert [len(c) for c in chunks] == [7, 7, 7, 3]
    assert sum(chunks, []) == list(range(24))
    with pytest.raises(SceneError, match="--chunk"):
        partition(run, 0)


def _energies(folder):
    return read_energies(folder / "energies.csv")


def test_chunks_in_this_process_equal_the_single_run(single, tmp_path):
    scene = load_scene("hair", FAST)
    summary = run_chunks(scene, tmp_path, source="hair", overrides=FAST, chunk=5)
    assert summary["status"] == "completed" and len(summary["chunks"]) == 5
    _close(_states(tmp_path, True), _states(single, False))
    ref, got = _energies(single), _energies(tmp_path)
    assert np.array_equal(got["step"], ref["step"]) and np.array_equal(got["frame"], ref["frame"])
    for key in ("kinetic", "potential", "total", "tension", "rigidity", "dissipated", "work"):
        _close(got[key], ref[key])
    final = json.loads((single / "summary.json").read_text())["final"]
    assert summary["final"]["step"] == final["step"] == 6
    for key in ("kinetic", "potential", "total"):
        _close(summary["final"][key], final[key])
    assert summary["frames"] == {"count": 4, "every": 2, "last_step": 6, "last_time": final["time"]}
    assert [c["steps_done"] for c in summary["chunks"]] == [6] * 5
    # every frame is one .vtm over the pieces, listed by the .pvd collections and run.pvd
    last = read_pvd(tmp_path / "disks.pvd")[-1][1]
    vtm = (tmp_path / last).read_text()
    assert vtm.count("<DataSet ") == 5 and "pieces/chunk-0004/frame_0003_disks.vtu" in vtm
    assert [f for _, f in read_pvd(tmp_path / "region.pvd")] == [
        f"frame_{k:04d}_region.vtm" for k in range(4)
    ]
    assert len(read_pvd(tmp_path / "run.pvd")) == 4 * 4
    import pyvista as pv

    whole = pv.read(single / ref_frame(single))
    blocks = pv.read(tmp_path / last)
    assert sum(b.n_points for b in blocks) == whole.n_points
    # read as one mesh (what ddbsc render draws), a frame is the single run's
    for series in ("region", "outline", "skeleton", "disks"):
        a = read_frame(single / read_pvd(single / f"{series}.pvd")[-1][1])
        b = read_frame(tmp_path / read_pvd(tmp_path / f"{series}.pvd")[-1][1])
        assert np.array_equal(a.points, b.points)
        assert np.array_equal(a.point_data["curve"], b.point_data["curve"])
        assert all(np.array_equal(x.data, y.data) for x, y in zip(a.cells, b.cells, strict=True))
    written = render(tmp_path, backend="matplotlib")
    assert len(written["png"]) == 4 and written["energy"]


def ref_frame(folder) -> str:
    return read_pvd(folder / "disks.pvd")[-1][1]


def test_a_local_cluster_of_two_workers_equals_the_single_run(single, tmp_path):
    pytest.importorskip("dask.distributed")
    from dask.distributed import Client, LocalCluster

    scene = load_scene("hair", FAST)
    with LocalCluster(n_workers=2, threads_per_worker=1, dashboard_address=":0") as cluster:
        with Client(cluster) as client:
            summary = run_chunks(
                scene, tmp_path, source="hair", overrides=FAST, chunk=8, client=client
            )
    assert summary["status"] == "completed" and len(summary["chunks"]) == 3
    _close(_states(tmp_path, True), _states(single, False))
    ref, got = _energies(single), _energies(tmp_path)
    for key in ("kinetic", "potential", "total"):
        _close(got[key], ref[key])


FAILING = """
[scene]
name = "two"
[material]
mu = 1
alpha = 1
beta = 0.1
[simulation]
steps = 8
dt = 0.01
[output]
every = 2
grid = [9, 3]
[[constraints]]
type = "fix_ends"
[[curves]]
name = "calm"
disks = [[0, 0, 0.1], [1, 0, 0.1], [2, 0, 0.1], [3, 0, 0.1]]
[[curves]]
name = "crushed"
disks = [[0, 1, 0.1], [1, 1, 0.1], [2, 1, 0.1], [3, 1, 0.1]]
forces = [{ type = "disk", disk = 1, force = [0, 0, -1e7] }]
"""


def test_a_failed_chunk_is_reported_with_its_curves_and_the_others_kept(tmp_path):
    path = tmp_path / "two.toml"
    path.write_text(FAILING)
    out = tmp_path / "out"
    code = subprocess.run(
        [sys.executable, "-m", "ddbsc", "run", str(path), "-o", str(out), "--chunk", "1", "-q"],
        capture_output=True,
        text=True,
        check=False,
    )
    assert code.returncode == 1, code.stderr
    lines = [x for x in code.stderr.splitlines() if x.startswith("ddbsc: error: ")]
    assert len(lines) == 1 and "chunk 1 (crushed) failed" in lines[0], code.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "failed"
    assert [c["status"] for c in summary["chunks"]] == ["completed", "failed"]
    calm = json.loads((out / "pieces/chunk-0000/summary.json").read_text())
    assert calm["status"] == "completed" and calm["frames"]["count"] == 5
    assert (out / "frame_0004_region.vtm").read_text().count("<DataSet ") == 1
    # the sums stop where the failed chunk stopped: the steps every chunk has
    crushed = read_energies(out / "pieces/chunk-0001/energies.csv")
    assert len(read_energies(out / "energies.csv")["step"]) == len(crushed["step"]) < 9


def test_an_interrupted_chunk_resumes_from_its_checkpoint(single, tmp_path, monkeypatch):
    from ddbsc.dynamics.simulation import Simulation

    scene = load_scene("hair", FAST)
    step = Simulation.step

    def interrupted(self, *args, **kwargs):
        if self.n_strands == 4 and self.state.step == 3:  # chunk 2 (24 = 10 + 10 + 4)
            raise KeyboardInterrupt
        return step(self, *args, **kwargs)

    monkeypatch.setattr(Simulation, "step", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_chunks(scene, tmp_path, source="hair", overrides=FAST, chunk=10)
    index = json.loads((tmp_path / "chunks.json").read_text())
    assert [c["status"] for c in index["chunks"]] == ["completed", "completed", "interrupted"]
    stopped = json.loads((tmp_path / "summary.json").read_text())
    assert stopped["status"] == "interrupted" and stopped["final"]["step"] == 3
    assert len(_energies(tmp_path)["step"]) == 4
    monkeypatch.setattr(Simulation, "step", step)
    done = (tmp_path / "pieces/chunk-0000/frame_0000_region.vtu").stat().st_mtime_ns
    summary = run_chunks(scene, tmp_path, source="hair", overrides=FAST, chunk=10, resume=True)
    assert summary["status"] == "completed" and summary["frames"]["count"] == 4
    assert (tmp_path / "pieces/chunk-0000/frame_0000_region.vtu").stat().st_mtime_ns == done
    _close(_states(tmp_path, True), _states(single, False))
    ref, got = _energies(single), _energies(tmp_path)
    for key in ("kinetic", "potential", "total"):
        _close(got[key], ref[key])
    with pytest.raises(Exception, match="another --chunk"):
        run_chunks(scene, tmp_path, source="hair", overrides=FAST, chunk=9, resume=True)


def test_strands_are_grown_reproducibly_and_validly():
    kw = dict(roots={"line": [[0, 0], [1, 0], [1, 1]]}, length=0.2, radius=0.01, seed=3)
    a = grow_strands(50, bend=20, bend_spread=10, curl=0.1, length_spread=0.3, **kw)
    b = grow_strands(50, bend=20, bend_spread=10, curl=0.1, length_spread=0.3, **kw)
    assert a.shape == (50, 8, 3) and np.array_equal(a, b)
    assert not np.array_equal(a, grow_strands(50, bend=20, **(kw | {"seed": 4})))
    roots = a[:, 0, :2]  # evenly along the polyline: first leg, then the second
    assert np.all(roots[:25, 1] == 0) and np.all(roots[25:, 0] == 1)
    box = grow_strands(30, roots={"box": [[2, 3], [4, 5]]}, length=1, radius=0.01)
    assert np.all((box[:, 0, 0] >= 2) & (box[:, 0, 0] <= 4) & (box[:, 0, 1] >= 3))
    assert np.all(np.diff(box[:, 0, 0]) >= 0)
    straight = grow_strands(1, roots={"arc": [0, 0, 1, 90, 90]}, length=2, radius=0.1, taper=0.5)
    assert np.allclose(straight[0, :, 0], 0) and np.isclose(straight[0, -1, 1], 3)
    assert np.isclose(straight[0, -1, 2], 0.05)


def test_a_strands_table_loads_and_refuses_what_cannot_grow(tmp_path):
    scene = load_scene("grass-field", {"simulation.steps": 2})
    assert len(scene.runs[0].bodies) == 10_000
    assert scene.runs[0].bodies[-1].name == "blade-9999"
    assert "strands" in scene.runs[0].document and "curves" not in scene.runs[0].document
    with pytest.raises(SceneError, match=r"strands\[0\]: .*exactly one of line, arc, box"):
        load_scene("grass-field", {"strands.0.roots.box": [[0, 0], [1, 1]]})
    with pytest.raises(SceneError, match=r"strands\[0\]: region lost|strands\[0\]: .*radius"):
        load_scene("grass-field", {"strands.0.radius": 5.0, "strands.0.taper": 0.01})
    # found by test_hostile_input's mutations (were an IndexError and a ValueError)
    with pytest.raises(SceneError, match=r"strands\[0\]: .*roots.line must be .* two points"):
        load_scene("grass-field", {"strands.0.roots.line": [[0, 0]]})
    one_corner = {"strands.0.roots": {"box": [[0, 0]]}}
    with pytest.raises(SceneError, match=r"strands\[0\]: .*roots.box must be two corners"):
        load_scene("grass-field", one_corner)


@pytest.mark.parametrize(
    ("roots", "words"),
    [
        ({"line": [[0, 0]]}, "roots.line must be"),
        ({"line": [0, 0, 1, 0]}, "roots.line must be"),
        ({"line": [[0, 0, 5], [1, 0, 5]]}, "roots.line must be"),
        ({"line": [[np.nan, 0], [1, 0]]}, "must be finite"),
        ({"box": [0, 0, 1, 1]}, "roots.box must be two corners"),
        ({"box": [[0, 0], [1, np.nan]]}, "must be finite"),
        ({"arc": [0, 0, 1, 0]}, r"roots.arc must be \[cx, cy"),
        ({"arc": [0, 0, 0, 0, 90]}, "radius must be > 0"),
        ({"line": "a line"}, "roots.line must be"),
    ],
)
def test_grow_strands_refuses_roots_it_cannot_grow_from(roots, words):
    """The Python API gives the ParameterError a scene file gets from its schema (found in
    review: IndexError, ValueError, or NaN strands)."""
    from ddbsc.errors import ParameterError

    with pytest.raises(ParameterError, match=words):
        grow_strands(3, roots=roots, length=1, radius=0.01)


def test_a_scene_that_would_not_fit_is_refused_naming_the_scheduler(monkeypatch):
    from ddbsc import limits

    monkeypatch.setenv("DDBSC_MAX_MEMORY_GB", "8")
    monkeypatch.setenv("DDBSC_MAX_OUTPUT_GB", "1000")  # two frames of 100,000 are 12 GB
    big = {"strands.0.count": 100_000, "strands.0.disks": 32, "simulation.steps": 2}
    with pytest.raises(SceneError, match=r"--scheduler ADDRESS --chunk S"):
        load_scene("grass-field", big)
    assert len(load_scene("grass-field", big, chunk=2048).runs[0].bodies) == 100_000
    # the engine's part of 100,000 strands of 8 disks stepped in one process; the frames'
    # meshes of so many come on top, bounded by chunks
    assert 100_000 * limits.strand_memory(8) < 6e9
    fits = {"strands.0.count": 100_000, "strands.0.disks": 8, "simulation.steps": 2}
    doc = load_scene("grass-field", fits, chunk=2048).runs[0].document
    assert limits.run_estimate(doc, 2, strands=2048).memory < 1e9
