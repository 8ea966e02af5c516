"""Faults: concurrent runs, a full disk, signals at random moments, tampered checkpoints.

Whatever happens to a run, nothing finished is lost, nothing outside its folder is touched,
and a resume either ends bit-identical to an uninterrupted run or is refused (exit code 2).
The runs here are real ``ddbsc`` processes (``python -m ddbsc``), started with the default
SIGINT handling (a suite run in a background job would otherwise pass an ignored SIGINT
on). ``DDBSC_FUZZ_SCALE=N`` multiplies the number of random signal moments.
"""

from __future__ import annotations

import json
import os
import random
import shutil
import signal
import subprocess
import sys
import time
import tracemalloc
import zipfile
from pathlib import Path

import numpy as np
import pytest
from test_resume import SCENE, assert_complete, final_state, frames_listed

from ddbsc import cli
from ddbsc.output.folder import FolderLock
from ddbsc.output.layout import CHECKPOINT

ROOT = Path(__file__).resolve().parents[2]
SCALE = max(1, int(os.environ.get("DDBSC_FUZZ_SCALE", "1")))

#: SCENE of test_resume (about 2 ms a step), a frame every 25 steps: 61 frames, about 3 s.
STEPS, EVERY = 1500, 25
FRAMES = STEPS // EVERY + 1
TEXT = SCENE.replace("steps = 300", f"steps = {STEPS}").replace("every = 5", f"every = {EVERY}")


def default_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def start(*args, cwd: Path | None = None, env=None) -> subprocess.Popen:
    return subprocess.Popen(
        [sys.executable, "-m", "ddbsc", *map(str, args)],
        cwd=cwd or ROOT,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=default_sigint,
        env=env,
    )


def wait_for_frames(proc, folder: Path, frames: int, timeout: float = 60.0) -> None:
    deadline = time.monotonic() + timeout
    while frames_listed(folder) < frames:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, "no frames appeared"
        time.sleep(0.01)


@pytest.fixture
def scene(tmp_path) -> Path:
    path = tmp_path / "scene.toml"
    path.write_text(TEXT)
    return path


@pytest.fixture(scope="module")
def reference(tmp_path_factory) -> Path:
    """An uninterrupted run of the scene: the final state every resume must equal."""
    folder = tmp_path_factory.mktemp("reference")
    path = folder / "scene.toml"
    path.write_text(TEXT)
    assert cli.main(["run", str(path), "-q", "-o", str(folder / "out")]) == 0
    return folder / "out"


def assert_identical(reference: Path, out: Path) -> None:
    """The same final checkpoint entries and frames, to the last bit."""
    a, b = final_state(reference), final_state(out)
    for key in a:
        if key.startswith(("batch", "frame")):
            assert a[key].tobytes() == b[key].tobytes(), key
    ref = json.loads((reference / "summary.json").read_text())
    res = json.loads((out / "summary.json").read_text())
    assert res["status"] == "completed" and res["final"] == ref["final"]
    energies = [(d / "energies.csv").read_bytes() for d in (reference, out)]
    assert energies[0] == energies[1]
    assert (reference / "frame_0060_region.vtu").read_bytes() == (
        out / "frame_0060_region.vtu"
    ).read_bytes()


# -- concurrent runs ---------------------------------------------------------------------
def test_a_second_run_into_a_held_folder_is_refused_naming_the_holder(scene, tmp_path):
    """Two runs into one folder must not mix their frames (or kill the first run)."""
    out = tmp_path / "D"
    first = start("run", scene, "-o", out, "-q")
    wait_for_frames(first, out, 3)
    # stopped, the first run holds the folder for as long as the second takes to start
    first.send_signal(signal.SIGSTOP)
    try:
        second = start("run", "hair", "-o", out, "--steps", "30", "--every", "1", "-q")
        _, err = second.communicate(timeout=120)
    finally:
        first.send_signal(signal.SIGCONT)
    assert second.returncode == 2, err
    assert err.count("\n") == 1 and err.startswith("ddbsc: error: ")
    assert f"in use by process {first.pid}" in err and "scene.toml" in err
    _, err = first.communicate(timeout=120)
    assert first.returncode == 0, err
    assert assert_complete(out) == FRAMES
    summary = json.loads((out / "summary.json").read_text())
    assert summary["scene"] == "resume-test" and summary["status"] == "completed"
    assert not (out / ".ddbsc.holder.json").exists()


def test_a_killed_holder_frees_the_folder(scene, tmp_path, reference):
    """The lock is the kernel's: SIGKILL releases it, and the resume goes on."""
    out = tmp_path / "D"
    first = start("run", scene, "-o", out, "-q")
    wait_for_frames(first, out, 5)
    first.kill()
    first.communicate()
    resumed = start("run", scene, "--resume", out, "-q")
    _, err = resumed.communicate(timeout=120)
    assert resumed.returncode == 0, err
    assert_identical(reference, out)


def test_a_held_folder_refuses_run_resume_render_and_sweep(scene, tmp_path, capsys):
    out = tmp_path / "D"
    assert cli.main(["run", str(scene), "-q", "-o", str(out), "--steps", "2"]) == 0
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    capsys.readouterr()
    with FolderLock(out):
        for argv in (
            ["run", str(scene), "-q", "-o", str(out)],
            ["run", str(scene), "-q", "--steps", "2", "--resume", str(out)],
            ["sweep", str(scene), "--set", "material.alpha=1", "-o", str(out)],
        ):
            assert cli.main(argv) == 2
            err = capsys.readouterr().err.strip().splitlines()
            assert [x for x in err if "error" in x] == err[-1:], err  # sweep says what first
            assert f"in use by process {os.getpid()}" in err[-1], err
    (out / "render").mkdir()
    with FolderLock(out / "render"):
        assert cli.main(["render", str(out), "--backend", "matplotlib"]) == 2
        assert "in use by process" in capsys.readouterr().err
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file()}
    assert after == before


# -- a full disk ---------------------------------------------------------------------------
@pytest.fixture
def small_disk(tmp_path):
    """A 1 MB tmpfs, where a run of the scene writes 2.7 MB (root may mount one here;
    elsewhere the test is skipped, saying why)."""
    mount = tmp_path / "small"
    mount.mkdir()
    result = subprocess.run(
        ["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(mount)],
        capture_output=True,
        text=True,
    )
    if result.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs here: {result.stderr.strip() or 'not root'}")
    try:
        yield mount
    finally:
        subprocess.run(["umount", "-l", str(mount)], check=False)


def test_a_full_disk_keeps_the_finished_frames(small_disk, tmp_path, reference):
    out = small_disk / "out"
    path = tmp_path / "scene.toml"
    path.write_text(TEXT)
    proc = start("run", path, "-o", out, "-q")
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 2, err
    assert err.count("\n") == 1 and "No space left on device" in err and "Traceback" not in err, err
    frames = assert_complete(out)  # every listed frame is whole
    assert 1 <= frames < FRAMES
    assert not [p for p in out.iterdir() if p.name.endswith(".tmp")]
    # with room again, the run is resumed from its checkpoint, or refused if it had none
    moved = tmp_path / "moved"
    shutil.copytree(out, moved)
    proc = start("run", path, "--resume", moved, "-q")
    _, err = proc.communicate(timeout=120)
    assert proc.returncode in (0, 2), err
    if proc.returncode == 0:
        assert_identical(reference, moved)
    else:
        assert err.startswith("ddbsc: error: ") and err.count("\n") == 1


# -- signals at random moments -------------------------------------------------------------
def test_signals_at_random_moments(scene, tmp_path, reference):
    """SIGKILL, SIGTERM or SIGINT at a random moment (start-up included), then a resume:
    complete collections, a true summary, then the uninterrupted result or a refusal."""
    rng = random.Random(20261216)
    for i in range(3 * SCALE):
        cwd = tmp_path / f"cwd{i}"
        cwd.mkdir()
        shutil.copy(scene, cwd / "scene.toml")
        signum = rng.choice([signal.SIGKILL, signal.SIGTERM, signal.SIGINT])
        delay = rng.uniform(0.0, 3.5)
        proc = start("run", "scene.toml", "-o", "out", "-q", cwd=cwd)
        time.sleep(delay)
        proc.send_signal(signum)
        _, err = proc.communicate(timeout=120)
        what = f"{signal.Signals(signum).name} after {delay:.2f} s: exit {proc.returncode}, {err}"
        # -SIGINT/-SIGTERM: the signal came before the interpreter could handle it
        assert proc.returncode in (0, -signum, 130, 143, -9), what
        assert "Traceback" not in err, what
        left = sorted(p.name for p in cwd.iterdir())
        assert left in (["scene.toml"], ["out", "scene.toml"]), (what, left)
        out = cwd / "out"
        if (out / "region.pvd").exists():
            assert_complete(out)
        if proc.returncode in (130, 143) and (out / "summary.json").exists():
            summary = json.loads((out / "summary.json").read_text())
            assert summary["status"] == "interrupted", what
            listed = frames_listed(out)
            assert summary["frames"]["count"] == listed, what
        resumed = start("run", "scene.toml", "--resume", "out", "-q", cwd=cwd)
        _, err = resumed.communicate(timeout=120)
        assert resumed.returncode in (0, 2), (what, err)
        if resumed.returncode == 0:
            assert_identical(reference, out)
        else:  # killed before its first checkpoint (or even its folder)
            assert err.count("\n") == 1 and err.startswith("ddbsc: error: "), (what, err)
            assert not (out / CHECKPOINT).exists(), (what, err)


def test_double_ctrl_c_still_leaves_a_true_summary(scene, tmp_path):
    out = tmp_path / "out"
    proc = start("run", scene, "-o", out, "-q")
    wait_for_frames(proc, out, 5)
    proc.send_signal(signal.SIGINT)
    time.sleep(0.002)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130 and "Traceback" not in err, err
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"] == "interrupted"
    count = summary["frames"]["count"]
    assert count == frames_listed(out) == assert_complete(out)
    # the checkpoint is that of the last frame saved before the signal (or of one before:
    # a resume recomputes the frames after it)
    with np.load(out / CHECKPOINT) as data:
        assert count - 1 <= len(data["frame_steps"]) <= count


def wait_for_library(proc, marker: str) -> None:
    """Return once a file whose path holds ``marker`` is mapped into ``proc``."""
    deadline = time.monotonic() + 120  # a guard against a hang only
    while True:
        assert proc.poll() is None, proc.communicate()
        assert time.monotonic() < deadline, f"{marker} was never loaded"
        try:
            with open(f"/proc/{proc.pid}/maps") as fh:
                if marker in fh.read():
                    return
        except FileNotFoundError:  # the process has just ended: poll() says how
            pass
        time.sleep(0.001)


@pytest.mark.skipif(not Path("/proc/self/maps").exists(), reason="no /proc/PID/maps here")
@pytest.mark.parametrize("library", ["numpy", "scipy", "llvmlite"])
def test_ctrl_c_during_start_up(library, tmp_path):
    """Ctrl-C while numpy, scipy and numba load: one line, exit 130, no traceback.

    The signal comes as the library's first file is mapped into the process (the command
    loads them after setting its handlers; the interpreter's own start-up, site imports
    included, is out of ddbsc's reach)."""
    proc = start("run", "experiment-1", "-o", tmp_path / "out", "-q", "--steps", "5000")
    wait_for_library(proc, f"/{library}/")
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode in (130, -signal.SIGINT), err
    assert "Traceback" not in err and len(err.strip().splitlines()) <= 1, err


def test_sweep_interrupted_leaves_an_index_that_render_reads(tmp_path):
    path = tmp_path / "scene.toml"
    path.write_text(SCENE.replace("every = 5", "every = 50"))
    out = tmp_path / "S"
    # a short variant, then one long enough to be still running when Ctrl-C comes
    sets = "simulation.steps=300,100000"
    proc = start("sweep", path, "--set", sets, "--workers", "1", "-o", out)
    # the sweep reports a variant once it has recorded it (the index written after Ctrl-C
    # holds the variants recorded so far)
    lines = []
    while not any(line.startswith("  done    steps=300 ") for line in lines):
        line = proc.stderr.readline()
        assert line, (proc.wait(), "".join(lines))
        lines.append(line)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    err = "".join(lines) + err
    assert proc.returncode == 130, err
    assert "Traceback" not in err and not [x for x in err.splitlines() if "rror" in x], err
    runs = json.loads((out / "sweep.json").read_text())["runs"]
    assert [r["status"] for r in runs] == ["completed", "pending"]
    render = start("render", out, "--backend", "matplotlib")
    _, err = render.communicate(timeout=120)
    assert render.returncode == 0, err


# -- tampered checkpoints ------------------------------------------------------------------
@pytest.fixture(scope="module")
def interrupted(tmp_path_factory):
    """A run stopped after 10 frames (its checkpoint) and one with another --dt."""
    from ddbsc.scenes import load_scene, run_scene

    folder = tmp_path_factory.mktemp("tamper")
    path = folder / "scene.toml"
    path.write_text(TEXT)

    def stop(frame):
        if frame["index"] == 10:
            raise KeyboardInterrupt

    for name, overrides in (("out", {}), ("other-dt", {"simulation.dt": 0.004})):
        with pytest.raises(KeyboardInterrupt):
            run_scene(load_scene(path, overrides), folder / name, progress=False, on_frame=stop)
    return path, folder


def files(folder: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in folder.iterdir() if p.is_file()}


def resume_with(interrupted, tmp_path, capsys, change, *extra) -> tuple[int, str, bool]:
    """Resume a copy of the interrupted run with its checkpoint changed: the exit code,
    stderr, and whether the folder was left as it was."""
    path, folder = interrupted
    out = tmp_path / "out"
    shutil.copytree(folder / "out", out)
    contents = final_state(out)
    change(contents, final_state(folder / "other-dt"))
    with open(out / CHECKPOINT, "wb") as fh:
        np.savez(fh, **contents)
    before = files(out)
    capsys.readouterr()
    code = cli.main(["run", str(path), "-q", "--resume", str(out), *extra])
    return code, capsys.readouterr().err, files(out) == before


def _edit_p(contents, other):
    contents["batch0.p"] = (
        contents["batch0.p"] + np.r_[1e-3, np.zeros(contents["batch0.p"].size - 1)]
    )


def _swap_state(contents, other):
    for key in other:
        if key.startswith("batch"):
            contents[key] = other[key]


def _shorten_frames(contents, other):
    for key in ("frame_steps", "frame_times"):
        contents[key] = contents[key][:-3]


def _huge_batches(contents, other):
    contents["batches"] = np.array(10**8)


def _extra_entry(contents, other):
    contents["batch0.extra"] = np.zeros(10)


@pytest.mark.parametrize(
    "change",
    [_edit_p, _swap_state, _shorten_frames, _huge_batches],
    ids=["edited-p", "arrays-of-another-dt", "shortened-frames", "batches=1e8"],
)
def test_a_tampered_checkpoint_is_refused(change, interrupted, tmp_path, capsys):
    """Each was resumed with exit 0 and a wrong final state (off by 18 to 4e9), or hung.
    The refusal comes before any step: the folder is left as it was."""
    code, err, untouched = resume_with(interrupted, tmp_path, capsys, change)
    assert code == 2 and err.count("\n") == 1, err
    assert "digest does not match" in err, err
    assert untouched


def test_an_unknown_entry_is_not_read(interrupted, tmp_path, capsys):
    """Entries a checkpoint does not have are not loaded (nor covered by the digest)."""
    code, err, _ = resume_with(interrupted, tmp_path, capsys, _extra_entry)
    assert code == 0, err


def test_a_whole_checkpoint_of_other_options_is_refused(interrupted, tmp_path, capsys):
    path, folder = interrupted
    out = tmp_path / "out"
    shutil.copytree(folder / "out", out)
    shutil.copy(folder / "other-dt" / CHECKPOINT, out / CHECKPOINT)
    code = cli.main(["run", str(path), "-q", "--resume", str(out)])
    assert code == 2 and "belongs to another scene or other options" in capsys.readouterr().err


def test_a_zip_bomb_is_refused_before_it_is_read(interrupted, tmp_path, capsys):
    """A 40 kB zipped entry that unpacks to 40 MB: refused from its declared size, before a
    byte of it is inflated (a larger bomb is refused from the size of the file already)."""
    path, folder = interrupted
    out = tmp_path / "out"
    shutil.copytree(folder / "out", out)
    contents = final_state(out)
    bomb = out / CHECKPOINT
    with zipfile.ZipFile(bomb, "w", zipfile.ZIP_DEFLATED) as archive:
        for key, value in contents.items():
            if key != "batch0.p":
                with archive.open(f"{key}.npy", "w") as fh:
                    np.lib.format.write_array(fh, value)
        n = 5_000_000
        with archive.open("batch0.p.npy", "w", force_zip64=True) as fh:
            np.lib.format.write_array_header_1_0(
                fh, {"descr": "<f8", "fortran_order": False, "shape": (n,)}
            )
            zeros = bytes(8 * 1_000_000)
            for _ in range(n // 1_000_000):
                fh.write(zeros)
    assert bomb.stat().st_size < 100_000
    before = files(out)
    capsys.readouterr()
    tracemalloc.start()
    code = cli.main(["run", str(path), "-q", "--resume", str(out)])
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    err = capsys.readouterr().err
    assert code == 2 and "declares" in err, err
    assert peak < 5e6, peak
    assert files(out) == before


# -- numba without a writable cache --------------------------------------------------------
def test_numba_without_a_writable_package_folder_or_home(tmp_path):
    """numba must compile (not fail with "cannot cache function ... no locator available", a
    RuntimeError as the engine is imported) where neither the package folder nor HOME could
    be written (an installed ddbsc run by a user without a home). The kernels are decorated
    as the engine is imported: importing it, and compiling one cached function, shows the
    private cache folder at work without compiling every kernel (about 30 s)."""
    package = ROOT / "ddbsc"
    code = (
        "import numba, ddbsc.jit as j, ddbsc.geometry.validity; "
        "import ddbsc.assembly.backends.numba_gauss; "
        "f = numba.njit(cache=True)(j._probe); assert f(1) == 1; "
        "print(j.NUMBA_CACHE, numba.config.CACHE_DIR)"
    )
    script = (
        f"mount --bind {package} {package} && mount -o remount,ro,bind {package} && "
        f"HOME=/proc/nonexistent XDG_CACHE_HOME=/proc/nonexistent TMPDIR={tmp_path} "
        f'{sys.executable} -c "{code}"'
    )
    probe = subprocess.run(["unshare", "-m", "true"], capture_output=True, text=True)
    if probe.returncode != 0:
        pytest.skip(f"cannot make a mount namespace here: {probe.stderr.strip()}")
    result = subprocess.run(
        ["unshare", "-m", "sh", "-c", script], capture_output=True, text=True, timeout=300
    )
    assert result.returncode == 0, result.stderr
    assert "Traceback" not in result.stderr
    assert result.stdout.split() == ["True", str(tmp_path / f"ddbsc-numba-cache-{os.getuid()}")]


@pytest.mark.parametrize("scheme", ["implicit", "explicit", "alpha"])
def test_resume_is_bit_identical_for_every_scheme(scheme, tmp_path):
    """The checkpoint holds what each scheme's simulation saves (the alpha scheme its
    acceleration and linearisation point too), under the digest."""
    from ddbsc.scenes import load_scene, run_scene

    text = TEXT.replace('scheme = "implicit"', f'scheme = "{scheme}"')
    if scheme == "explicit":
        text = text.replace("dt = 0.008", "dt = 0.0005")
    path = tmp_path / "scene.toml"
    path.write_text(
        text.replace(f"steps = {STEPS}", "steps = 12").replace(f"every = {EVERY}", "every = 1")
    )
    run_scene(load_scene(path), tmp_path / "reference", progress=False)

    def stop(frame):
        if frame["index"] == 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):  # inline: on_frame comes with each frame
        run_scene(
            load_scene(path), tmp_path / "out", progress=False, on_frame=stop, writer="inline"
        )
    run_scene(load_scene(path), tmp_path / "out", progress=False, resume=True)
    a, b = final_state(tmp_path / "reference"), final_state(tmp_path / "out")
    assert a.keys() == b.keys()
    for key in a:
        assert a[key].tobytes() == b[key].tobytes(), key
