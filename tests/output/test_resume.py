"""Resuming an interrupted run (``ddbsc run SCENE --resume DIR``), atomic output under SIGKILL,
and repeatability of a run."""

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

from ddbsc import cli
from ddbsc.errors import CheckpointError
from ddbsc.output.energies import read_energies
from ddbsc.output.export import SERIES, read_pvd
from ddbsc.output.layout import CHECKPOINT
from ddbsc.scenes import load_scene, run_scene

ROOT = Path(__file__).resolve().parents[2]

# Experiment 2's stroke on a coarse grid: about 20 ms per saved frame, so that a run of 61
# frames lasts long enough to be killed in the middle.
SCENE = """
[scene]
name = "resume-test"

[material]
mu = 30
gamma = 10
alpha = 40
beta = 10

[simulation]
scheme = "implicit"
dt = 0.008
steps = 300
grid = [41, 7]

[output]
every = 5
grid = [21, 5]

[[curves]]
degree = 3
disks = [[100, 500, 30], [260, 500, 42.9], [420, 500, 50.9], [580, 500, 50.9],
         [740, 500, 42.9], [900, 500, 30]]

[[constraints]]
type = "fix_ends"
coords = "xy"

[[constraints]]
type = "constant_radii"

[[forces]]
type = "distributed"
value = [0, -1e5]
profile = { type = "ramp", duration = 0.5 }
"""
N_FRAMES = 300 // 5 + 1


@pytest.fixture
def scene(tmp_path) -> Path:
    path = tmp_path / "scene.toml"
    path.write_text(SCENE)
    return path


def ddbsc_subprocess(*args) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "ddbsc", *map(str, args)],
        cwd=ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    )


def frames_listed(outdir: Path) -> int:
    try:
        return len(read_pvd(outdir / "region.pvd"))
    except (OSError, ET.ParseError):
        return 0


def kill_after(proc: subprocess.Popen, outdir: Path, frames: int, timeout: float = 30.0):
    """SIGKILL ``proc`` as soon as ``outdir`` lists ``frames`` frames; it must still run."""
    deadline = time.monotonic() + timeout
    while frames_listed(outdir) < frames:
        assert proc.poll() is None, proc.communicate()[1].decode()
        assert time.monotonic() < deadline, "no frames appeared"
        time.sleep(0.005)
    proc.send_signal(signal.SIGKILL)
    proc.communicate()
    assert proc.returncode == -signal.SIGKILL, "the run ended before it could be killed"


def assert_complete(outdir: Path) -> int:
    """Every collection parses and every frame it lists reads completely; returns the count
    of ``region.pvd``.

    The collections are rewritten one after another (at most every 0.1 s), so a kill
    between two of them leaves the others ahead of ``region.pvd``, the last one rewritten
    (each still lists only complete frames).
    """
    counts = set()
    for series in SERIES:
        ET.parse(outdir / f"{series}.pvd")  # well-formed XML
        entries = read_pvd(outdir / f"{series}.pvd")
        counts.add(len(entries))
        for _, name in entries:
            mesh = meshio.read(outdir / name)
            assert len(mesh.points) > 0 and len(mesh.cells[0].data) > 0
    region = len(read_pvd(outdir / "region.pvd"))
    assert region == min(counts), counts
    return region


def final_state(outdir: Path) -> dict:
    with np.load(outdir / CHECKPOINT) as data:
        return {key: data[key] for key in data.files}


def max_difference(a: Path, b: Path) -> float:
    ca, cb = final_state(a), final_state(b)
    assert ca.keys() == cb.keys()
    return max(
        float(np.max(np.abs(ca[k] - cb[k]))) for k in ca if k.startswith("batch") and ca[k].size
    )


def test_sigkill_twice_then_resume_equals_an_uninterrupted_run(scene, tmp_path, capsys):
    reference, out = tmp_path / "reference", tmp_path / "out"
    assert cli.main(["run", str(scene), "-o", str(reference), "-q"]) == 0

    kill_after(ddbsc_subprocess("run", scene, "-o", out, "-q"), out, 8)
    first = assert_complete(out)
    assert 7 <= first < N_FRAMES  # the last collections may be a frame behind region.pvd

    kill_after(ddbsc_subprocess("run", scene, "--resume", out, "-q"), out, first + 8)
    second = assert_complete(out)
    assert first + 7 <= second < N_FRAMES

    assert cli.main(["run", str(scene), "--resume", str(out), "-q"]) == 0
    assert "more frames" in capsys.readouterr().out
    assert assert_complete(out) == N_FRAMES
    assert all(len(read_pvd(out / f"{series}.pvd")) == N_FRAMES for series in SERIES)

    # the same files as the uninterrupted run, no temporary ones left over
    assert sorted(p.name for p in out.iterdir()) == sorted(p.name for p in reference.iterdir())
    difference = max_difference(reference, out)
    assert difference <= 1e-12, difference
    ref, res = (json.loads((d / "summary.json").read_text()) for d in (reference, out))
    assert res["status"] == "completed" and res["frames"] == ref["frames"]
    e_ref, e_res = (read_energies(d / "energies.csv") for d in (reference, out))
    assert e_res.keys() == e_ref.keys() and len(e_ref["step"]) == 301
    for key, values in e_ref.items():
        np.testing.assert_allclose(
            e_res[key], values, rtol=0, atol=1e-12 * max(1, abs(values).max())
        )
    last = read_pvd(reference / "region.pvd")[-1][1]
    np.testing.assert_allclose(
        meshio.read(out / last).points, meshio.read(reference / last).points, rtol=0, atol=1e-12
    )


def test_resume_of_a_sweep_continues_the_interrupted_run_and_starts_the_others(
    scene, tmp_path, monkeypatch
):
    path = tmp_path / "sweep.toml"
    text = SCENE.replace("steps = 300", "steps = 12").replace("every = 5", "every = 2")
    path.write_text(text + '\n[sweep]\n"material.alpha" = [40, 80, 160]\n')
    reference, out = tmp_path / "reference", tmp_path / "out"
    run_scene(load_scene(path), reference, progress=False)

    def interrupt(frame):
        if frame["index"] == 3 and interrupt.runs == 2:
            raise KeyboardInterrupt
        if frame["index"] == 0:
            interrupt.runs += 1

    interrupt.runs = 0
    with pytest.raises(KeyboardInterrupt):
        run_scene(load_scene(path), out, progress=False, on_frame=interrupt)
    assert not (out / "alpha=160").exists()
    summaries = run_scene(load_scene(path), out, progress=False, resume=True)
    assert [s["status"] for s in summaries] == ["completed"] * 3
    for label in ("alpha=40", "alpha=80", "alpha=160"):
        assert max_difference(reference / label, out / label) <= 1e-12


def test_same_scene_twice_is_bitwise_identical(scene, tmp_path):
    text = SCENE.replace("steps = 300", "steps = 40")
    path = tmp_path / "short.toml"
    path.write_text(text)
    runs = [run_scene(load_scene(path), tmp_path / f"run{i}", progress=False)[0] for i in (0, 1)]
    assert runs[0]["final"] == runs[1]["final"]  # floats compared exactly
    energies = [(tmp_path / f"run{i}" / "energies.csv").read_bytes() for i in (0, 1)]
    assert energies[0] == energies[1]
    a, b = (final_state(tmp_path / f"run{i}") for i in (0, 1))
    assert a.keys() == b.keys()
    for key in a:
        assert np.array_equal(a[key], b[key]), key
        if a[key].dtype.kind == "f":
            assert a[key].tobytes() == b[key].tobytes(), key
    frames = sorted(p.name for p in (tmp_path / "run0").glob("frame_*.vtu"))
    assert len(frames) == 4 * runs[0]["frames"]["count"]
    for name in frames:  # the files themselves, byte for byte
        assert (tmp_path / "run0" / name).read_bytes() == (tmp_path / "run1" / name).read_bytes()


def run_cli(capsys, *args):
    code = cli.main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.err


def test_resume_of_a_folder_without_checkpoint_exits_2(scene, tmp_path, capsys):
    code, err = run_cli(capsys, "run", scene, "--resume", tmp_path / "missing", "-q")
    assert code == 2 and "no such folder" in err
    (tmp_path / "empty").mkdir()
    code, err = run_cli(capsys, "run", scene, "--resume", tmp_path / "empty", "-q")
    assert code == 2 and "no checkpoint to resume from" in err and "Traceback" not in err


@pytest.mark.parametrize("damage", ["garbage", "truncated", "missing key"])
def test_resume_from_a_damaged_checkpoint_exits_2(scene, tmp_path, capsys, damage):
    text = SCENE.replace("steps = 300", "steps = 4").replace("every = 5", "every = 1")
    scene.write_text(text)
    out = tmp_path / "out"
    assert run_cli(capsys, "run", scene, "-o", out, "-q")[0] == 0
    path = out / CHECKPOINT
    if damage == "garbage":
        path.write_text("garbage\n")
    elif damage == "truncated":
        path.write_bytes(path.read_bytes()[:300])
    else:
        data = final_state(out)
        del data["batch0.p_prev"]
        with open(path, "wb") as fh:
            np.savez(fh, **data)
    code, err = run_cli(capsys, "run", scene, "--resume", out, "-q")
    assert code == 2 and "damaged checkpoint" in err and "Traceback" not in err


def test_resume_with_another_scene_or_options_exits_2(scene, tmp_path, capsys):
    text = SCENE.replace("steps = 300", "steps = 4").replace("every = 5", "every = 1")
    scene.write_text(text)
    out = tmp_path / "out"
    assert run_cli(capsys, "run", scene, "-o", out, "-q")[0] == 0
    code, err = run_cli(capsys, "run", scene, "--resume", out, "--dt", "0.004", "-q")
    assert code == 2 and "belongs to another scene or other options" in err
    other = tmp_path / "other.toml"
    other.write_text(text.replace("alpha = 40", "alpha = 41"))
    code, err = run_cli(capsys, "run", other, "--resume", out, "-q")
    assert code == 2 and "belongs to another scene or other options" in err
    code, err = run_cli(capsys, "run", scene, "--resume", out, "-o", tmp_path / "x", "-q")
    assert code == 2 and "give one output folder" in err
    # the refused resumes left the finished run alone
    assert json.loads((out / "summary.json").read_text())["status"] == "completed"


def test_checkpoint_error_is_a_ddbsc_error(scene, tmp_path):
    with pytest.raises(CheckpointError, match="no checkpoint"):
        run_scene(load_scene(scene), tmp_path, progress=False, resume=True)
