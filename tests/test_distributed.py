"""One scene in chunks of strands (issue 17): in this process, on a LocalCluster of two
workers, with a failing chunk, resumed per chunk; [[strands]] tables; the memory limit."""

from __future__ import annotations

import json
import subprocess
import sys

import numpy as np
import pytest

from ddbsc.distributed import partition, run_chunks
from ddbsc.errors import SceneError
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


def test_chunks_in_this_process_equal_the_single_run(single, tmp_path):
    scene = load_scene("hair", FAST)
    summary = run_chunks(scene, tmp_path, source="hair", overrides=FAST, chunk=5)
    assert summary["status"] == "completed" and len(summary["chunks"]) == 5
    _close(_states(tmp_path, True), _states(single, False))
    ref = json.loads((single / "summary.json").read_text())["energies"]
    for key in ("kinetic", "potential", "total"):
        _close(summary["energies"][key], ref[key])
    # every frame is one .vtm over the pieces, listed by the .pvd collections
    vtm = (tmp_path / summary["frames"][-1]["files"]["disks"]).read_text()
    assert vtm.count("<DataSet ") == 5 and "pieces/chunk-0004/frame_0003_disks.vtu" in vtm
    pvd = (tmp_path / "region.pvd").read_text()
    assert pvd.count(".vtm") == len(summary["frames"]) == 4
    import pyvista as pv

    whole = pv.read(single / ref_frame(single))
    blocks = pv.read(tmp_path / summary["frames"][-1]["files"]["disks"])
    assert sum(b.n_points for b in blocks) == whole.n_points


def ref_frame(folder) -> str:
    return json.loads((folder / "summary.json").read_text())["frames"][-1]["files"]["disks"]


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
    assert calm["status"] == "completed" and len(calm["frames"]) == 5
    assert (out / "frame_0004_region.vtm").read_text().count("<DataSet ") == 1


def test_an_interrupted_chunk_resumes_from_its_checkpoint(single, tmp_path, monkeypatch):
    from ddbsc.output import export

    scene = load_scene("hair", FAST)
    write = export.FrameWriter.write

    def interrupted(self, *args, **kwargs):
        if self.outdir.name == "chunk-0002" and len(self.frames) == 2:
            raise KeyboardInterrupt
        return write(self, *args, **kwargs)

    monkeypatch.setattr(export.FrameWriter, "write", interrupted)
    with pytest.raises(KeyboardInterrupt):
        run_chunks(scene, tmp_path, source="hair", overrides=FAST, chunk=10)
    index = json.loads((tmp_path / "chunks.json").read_text())
    assert [c["status"] for c in index["chunks"]] == ["completed", "completed", "interrupted"]
    monkeypatch.setattr(export.FrameWriter, "write", write)
    done = (tmp_path / "pieces/chunk-0000/frame_0000_region.vtu").stat().st_mtime_ns
    summary = run_chunks(scene, tmp_path, source="hair", overrides=FAST, chunk=10, resume=True)
    assert summary["status"] == "completed"
    assert (tmp_path / "pieces/chunk-0000/frame_0000_region.vtu").stat().st_mtime_ns == done
    _close(_states(tmp_path, True), _states(single, False))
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


def test_a_scene_that_would_not_fit_is_refused_naming_the_scheduler(monkeypatch):
    from ddbsc import limits

    monkeypatch.setenv("DDBSC_MAX_MEMORY_GB", "8")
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
