"""The hostile-input corpus of the command line: every case ends as the README promises.

Each case is one ``ddbsc`` command in a fresh folder, run in a forked child of a warmed
process (``tests/cli_server.py``) within a time bound (:data:`cli_corpus.TIMEOUT_S`) and an
address-space bound (:data:`cli_corpus.MEMORY`), and must end with exit code 0, 1, 2, 130
or 143, at most one error line, no traceback, and nothing written beside its folder
(:func:`cli_corpus.assert_promise`).

- :data:`REGRESSIONS`: hostile command lines, by class, each with the wrong outcome it
  must not have;
- the generated cases: command lines drawn over every command's options (hostile numbers,
  folders that are files, links, missing or damaged run folders, key paths...), not only
  scene files. ``DDBSC_FUZZ_SCALE=N`` multiplies their number.

The fault tests (concurrent runs, a full disk, signals, tampered checkpoints) are in
``tests/output/test_faults.py``.
"""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path

import numpy as np
import pytest
from cli_corpus import MEMORY, Server, assert_promise, tree
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

SCALE = max(1, int(os.environ.get("DDBSC_FUZZ_SCALE", "1")))

TINY = """
[scene]
name = "tiny"

[material]
mu = 1
gamma = 1
alpha = 1

[simulation]
dt = 0.01
steps = 4

[[curves]]
disks = [[0, 0, 0.05], [1, 0, 0.05], [2, 0, 0.05], [3, 0, 0.05], [4, 0, 0.05]]

[[constraints]]
type = "fix_ends"

[[forces]]
type = "gravity"
g = [0, -1]
"""


@pytest.fixture(scope="module")
def server(tmp_path_factory):
    s = Server(tmp_path_factory.mktemp("corpus"))
    yield s
    s.close()


@pytest.fixture(scope="module")
def run_folder(tmp_path_factory) -> Path:
    """A completed run of TINY (5 frames), copied into cases that need one."""
    from ddbsc.cli import main

    folder = tmp_path_factory.mktemp("run")
    (folder / "tiny.toml").write_text(TINY)
    assert main(["run", str(folder / "tiny.toml"), "-q", "-o", str(folder / "out")]) == 0
    return folder / "out"


def copy_run(source: Path, to: Path) -> Path:
    import shutil

    shutil.copytree(source, to, ignore=shutil.ignore_patterns(".ddbsc*"))
    return to


def scene(text: str, name: str = "scene.toml"):
    def setup(work: Path) -> None:
        (work / name).write_text(text, encoding="utf-8")

    return setup


def disks_scene(n: int) -> str:
    rows = ", ".join(f"[{i}, 0, 0.1]" for i in range(n))
    return TINY.replace(
        "disks = [[0, 0, 0.05], [1, 0, 0.05], [2, 0, 0.05], [3, 0, 0.05], [4, 0, 0.05]]",
        f"disks = [{rows}]",
    )


def summary_without(key: str):
    """A summary of before energies.csv (energy lists in it) that lacks one of them."""

    def change(summary, out: Path):
        energies = {k: [0.0, 1.0] for k in ("time", "kinetic", "potential", "total", "work")}
        summary["energies"] = energies | {"dissipated": [0.0, 0.5]}
        del summary["energies"][key]
        (out / "energies.csv").unlink()

    return change


def edit_summary(run_folder, change):
    def setup(work: Path) -> None:
        out = copy_run(run_folder, work / "out")
        summary = json.loads((out / "summary.json").read_text())
        change(summary, out)
        (out / "summary.json").write_text(json.dumps(summary))

    return setup


def sweep_index(run_folder, runs):
    def setup(work: Path) -> None:
        sweep = work / "sweep"
        sweep.mkdir()
        copy_run(run_folder, sweep / "a")
        (sweep / "sweep.json").write_text(json.dumps({"runs": runs}))
        (work / "victim").mkdir()

    return setup


def with_link(run_folder, name: str):
    def setup(work: Path) -> None:
        out = copy_run(run_folder, work / "out")
        (work / "target.txt").write_text("precious")
        (out / "render").mkdir()
        (out / "render" / name).symlink_to(work / "target.txt")

    return setup


# -- hostile command lines, by class ------------------------------------------------------
#: id -> (argv, setup or None, expected exit code, the wrong outcome it must not have)
REGRESSIONS = {
    # 2. output escapes its folder
    "scene-name-absolute": (
        ["run", "scene.toml", "-q", "--steps", "1"],
        scene(TINY.replace('name = "tiny"', 'name = "/tmp/ddbsc-escape-test"')),
        0,
        "wrote (and cleaned) /tmp/ddbsc-escape-test",
    ),
    "scene-name-dotdot": (
        ["run", "scene.toml", "-q", "--steps", "1"],
        scene(TINY.replace('name = "tiny"', 'name = "../../../x"')),
        0,
        "wrote ../../../x beside the working folder",
    ),
    "sweep-label-dotdot": (
        ["render", "sweep", "--backend", "matplotlib"],
        None,  # set in the test (needs run_folder)
        2,
        "render wrote its SVGs to ../../../../x",
    ),
    # 4. unbounded work
    "ten-million-frames": (
        ["run", "experiment-1", "-o", "out", "--steps", "10000000", "--every", "1"],
        None,
        2,
        "started writing without end, summary and checkpoint rewritten whole",
    ),
    "million-disks": (
        ["run", "scene.toml", "-q", "-o", "out"],
        scene(disks_scene(10**6)),
        2,
        "MemoryError traceback after 33 s",
    ),
    "hundred-thousand-disks": (
        ["run", "scene.toml", "-q", "-o", "out"],
        scene(disks_scene(10**5)),
        2,
        "2.7 GB and 50 s for one step (more than the memory bound of the corpus)",
    ),
    "sweep-of-1e8-variants": (
        ["sweep", "experiment-1", "-o", "out"]
        + [f"--set=material.{k}=1,2,3,4,5,6,7,8,9,10" for k in ("mu", "gamma", "alpha", "beta")]
        + [f"--set=simulation.{k}=1,2,3,4,5,6,7,8,9,10" for k in ("dt", "steps")]
        + [f"--set=output.{k}=1,2,3,4,5,6,7,8,9,10" for k in ("every", "grid")],
        None,
        2,
        "hung before any check building 1e8 variants",
    ),
    "bench-nan-seconds": (
        ["bench", "strands", "--strands", "1", "--pyelastica-seconds", "nan"],
        None,
        2,
        "looped forever",
    ),
    "bench-huge": (
        ["bench", "strands", "--strands", "100000000"],
        None,
        2,
        "MemoryError",
    ),
    # 5. tracebacks where one line is promised
    "nested-tables-500": (
        ["run", "scene.toml", "-q", "-o", "out"],
        scene(TINY + "\n[" + ".".join(["t"] * 500) + "]\nx = 1\n"),
        2,
        "RecursionError in the loader's deepcopy",
    ),
    "dotted-keys-500": (
        ["run", "scene.toml", "-q", "-o", "out"],
        scene(".".join(["k"] * 500) + " = 1\n" + TINY),
        2,
        "RecursionError in the loader's deepcopy",
    ),
    "nested-arrays-500": (
        ["run", "scene.toml", "-q", "-o", "out"],
        scene(TINY.replace("g = [0, -1]", "g = " + "[" * 500 + "]" * 500)),
        2,
        "RecursionError",
    ),
    "nul-in-scene-name": (
        ["run", "scene.toml", "-q", "--steps", "1"],
        scene(TINY.replace('name = "tiny"', 'name = "a\\u0000b"')),
        0,
        "ValueError: embedded null byte (mkdir)",
    ),
    "sweep-bad-scheduler": (
        ["sweep", "experiment-1", "--set", "material.alpha=1,2", "--scheduler", "garbage::"],
        None,
        2,
        "ValueError traceback from dask",
    ),
    "render-fps-0": (["render", "out", "--fps", "0"], None, 2, "ZeroDivisionError"),
    "render-fps-negative": (["render", "out", "--fps", "-5"], None, 2, "imageio ValueError"),
    "render-fps-nan": (["render", "out", "--fps", "nan"], None, 2, "imageio ValueError"),
    "render-summary-without-kinetic": (
        ["render", "out", "--backend", "matplotlib"],
        None,
        2,
        "KeyError 'kinetic' in the energy plot",
    ),
    "validate-into-a-file": (
        ["validate", "-o", "afile/report"],
        lambda work: (work / "afile").write_text("x"),
        2,
        "NotADirectoryError after 11 s of studies",
    ),
    "warnings-before-the-error": (
        ["run", "scene.toml", "-q", "-o", "out"],
        scene(TINY.replace("[4, 0, 0.05]]", "[4e200, 0, 0.05]]")),
        2,
        "numpy RuntimeWarnings printed before the error line",
    ),
    # 6. sweeps
    "sweep-unknown-key": (
        ["sweep", "experiment-1", "--set", "material.nope=1,2", "-o", "out", "--steps", "1"],
        None,
        2,
        "started the cluster and failed every variant with exit 1",
    ),
    "sweep-missing-curve": (
        ["sweep", "experiment-1", "--set", "curves.5.x=1,2", "-o", "out", "--steps", "1"],
        None,
        2,
        "started the cluster and failed every variant with exit 1",
    ),
}


@pytest.mark.parametrize("case", list(REGRESSIONS), ids=list(REGRESSIONS))
def test_regressions(case, server, run_folder):
    argv, setup, expected, _before = REGRESSIONS[case]
    if case == "sweep-label-dotdot":
        setup = sweep_index(run_folder, [{"dir": "../../../../x", "label": "../../../../x"}])
    elif case.startswith("render-fps"):
        setup = lambda work: copy_run(run_folder, work / "out")  # noqa: E731
    elif case == "render-summary-without-kinetic":
        setup = edit_summary(run_folder, summary_without("kinetic"))
    escape = Path("/tmp/ddbsc-escape-test")
    before = escape.exists()
    prepared = {}

    def prepare(work: Path) -> None:
        if setup is not None:
            setup(work)
        prepared.update(tree(work))

    outcome = server.run(argv, setup=prepare)
    assert_promise(outcome)
    assert outcome.code == expected, outcome.describe()
    assert escape.exists() == before
    if expected == 2:  # refused before the work, not after: nothing written but a lock
        after = {k: v for k, v in tree(outcome.root / "work").items() if ".ddbsc.lock" not in k}
        assert after == prepared, outcome.describe()
    if case == "warnings-before-the-error":
        assert "Warning" not in outcome.err, outcome.err
    if case.startswith("scene-name") or case == "nul-in-scene-name":
        (made,) = (outcome.root / "work" / "results").iterdir()
        assert (made / "summary.json").is_file() and "/" not in made.name


@pytest.mark.parametrize("name", ["animation.gif", "energy.png", "frame_0000.png"])
def test_render_does_not_write_through_a_link(name, server, run_folder):
    """render followed a link planted in DIR/render and overwrote its target."""
    outcome = server.run(
        ["render", "out", "--backend", "matplotlib"], setup=with_link(run_folder, name)
    )
    assert_promise(outcome, {0})
    work = outcome.root / "work"
    assert (work / "target.txt").read_text() == "precious"
    assert not (work / "out" / "render" / name).is_symlink()


def test_render_refuses_a_linked_render_folder(server, run_folder):
    def setup(work):
        copy_run(run_folder, work / "out")
        (work / "elsewhere").mkdir()
        (work / "out" / "render").symlink_to(work / "elsewhere")

    outcome = server.run(["render", "out", "--backend", "matplotlib"], setup=setup)
    assert_promise(outcome, {2})
    assert "symbolic link" in outcome.err
    assert list((outcome.root / "work" / "elsewhere").iterdir()) == []


def test_sweep_does_not_write_through_a_link(server):
    """sweep followed a link planted at sweep.csv and overwrote its target."""

    def setup(work):
        (work / "out").mkdir()
        (work / "target.txt").write_text("precious")
        (work / "out" / "sweep.csv").symlink_to(work / "target.txt")

    argv = ["sweep", "experiment-1", "--set", "material.alpha=40", "--workers", "1"]
    outcome = server.run([*argv, "-o", "out", "--steps", "1"], setup=setup)
    assert_promise(outcome, {0})
    work = outcome.root / "work"
    assert (work / "target.txt").read_text() == "precious"
    assert "alpha=40" in (work / "out" / "sweep.csv").read_text()


def test_limits_can_be_raised(server):
    """A refused run goes with its limit raised (here: frames)."""
    argv = ["run", "experiment-1", "-q", "-o", "out", "--steps", "12", "--every", "1"]
    refused = server.run(argv, env={"DDBSC_MAX_FRAMES": "5"})
    assert_promise(refused, {2})
    assert "DDBSC_MAX_FRAMES" in refused.err
    allowed = server.run(argv, env={"DDBSC_MAX_FRAMES": "inf"})
    assert_promise(allowed, {0})
    bad = server.run(argv, env={"DDBSC_MAX_FRAMES": "many"})
    assert_promise(bad, {2})


# -- generated command lines ---------------------------------------------------------------
NUMBERS = st.sampled_from(
    ["0", "-1", "1", "2", "1.5", "nan", "inf", "-inf", "1e308", "1e-320", "9" * 30, "x", "", " "]
)
BUILTINS = st.sampled_from(["experiment-1", "hair", "bow", "metal-pole", "no-such-scene"])
KEYS = st.sampled_from(
    [
        "material.alpha",
        "material.mu",
        "material.nope",
        "simulation.dt",
        "simulation.steps",
        "output.every",
        "output.grid",
        "curves.0.degree",
        "curves.9.degree",
        "curves.0.disks.0.2",
        "scene.name",
        "a..b",
        "",
        ".",
        "=",
    ]
)
VALUES = st.lists(
    st.sampled_from(["1", "-1", "0", "nan", "inf", "[1, 2]", '"x"', "[", "1e400", "40", "{a=1}"]),
    min_size=1,
    max_size=3,
).map(",".join)
#: What the folder argument names: fresh, a file, in a file, a link, a damaged run, a run.
FOLDERS = st.sampled_from(["out", "afile", "afile/out", "link", "damaged", "run", "", "."])


def prepare(work: Path, run_folder: Path) -> None:
    """Everything a generated argument may name."""
    (work / "afile").write_text("not a folder")
    (work / "target.txt").write_text("precious")
    (work / "link").symlink_to(work / "target.txt")
    copy_run(run_folder, work / "run")
    damaged = copy_run(run_folder, work / "damaged")
    (damaged / "region.pvd").write_text("<broken")
    (damaged / "checkpoint.npz").write_bytes(b"PK\x03\x04garbage")
    (work / "scene.toml").write_text(TINY)


@st.composite
def run_argv(draw):
    argv = ["run", draw(st.one_of(BUILTINS, st.just("scene.toml"), st.just("afile")))]
    for option in ("--steps", "--dt", "--every"):
        if draw(st.booleans()):
            argv += [f"{option}={draw(NUMBERS)}"]
    if "--steps" not in " ".join(argv):
        argv += ["--steps", "2"]  # keep a valid run short
    if draw(st.booleans()):
        argv += ["-o", draw(FOLDERS)]
    else:
        argv += ["-o", "fresh"]
    if draw(st.integers(0, 3)) == 0:
        argv += ["--resume", draw(FOLDERS)]
    if draw(st.booleans()):
        argv.append("-q")
    return argv


@st.composite
def render_argv(draw):
    argv = ["render", draw(FOLDERS), "--backend", draw(st.sampled_from(["matplotlib", "x"]))]
    if draw(st.booleans()):
        argv += [f"--fps={draw(NUMBERS)}"]
    return argv


@st.composite
def sweep_argv(draw):
    argv = ["sweep", draw(st.one_of(BUILTINS, st.just("scene.toml")))]
    for _ in range(draw(st.integers(0, 3))):
        argv.append(f"--set={draw(KEYS)}={draw(VALUES)}")
    if draw(st.booleans()):
        argv += [f"--workers={draw(NUMBERS)}"]
    if draw(st.integers(0, 4)) == 0:
        argv += ["--scheduler", draw(st.sampled_from(["garbage::", "x:y:z", "", "tcp://"]))]
    argv += ["-o", draw(FOLDERS), "--steps", "1"]
    return argv


@st.composite
def bench_argv(draw):
    argv = ["bench", draw(st.sampled_from(["strands", "nope"])), "--pyelastica", "off"]
    for option in ("--strands", "--repeats", "--steps", "--warmup", "--pyelastica-seconds"):
        if draw(st.booleans()):
            argv += [f"{option}={draw(NUMBERS)}"]
    return argv + ["--repeats=1", "--steps=1"] if draw(st.booleans()) else argv


@st.composite
def other_argv(draw):
    return draw(
        st.sampled_from(
            [
                ["scenes"],
                ["scenes", "extra"],
                ["validate", "-o", "afile"],
                ["validate", "-o", "afile/x"],
                [],
                ["--help"],
                ["frobnicate"],
                ["run"],
                ["render"],
            ]
        )
    )


COMMAND_LINES = st.one_of(run_argv(), render_argv(), sweep_argv(), bench_argv(), other_argv())
GENERATED = settings(
    max_examples=40 * SCALE,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    derandomize=True,
)


@GENERATED
@given(argv=COMMAND_LINES)
def test_generated_command_lines(argv, server, run_folder):
    outcome = server.run(argv, setup=lambda work: prepare(work, run_folder))
    assert_promise(outcome)
    work = outcome.root / "work"
    assert (work / "target.txt").read_text() == "precious"
    assert (work / "afile").read_text() == "not a folder"


@settings(max_examples=15 * SCALE, deadline=None, derandomize=True)
@given(
    name=st.text(min_size=1, max_size=30),
    description=st.text(max_size=20),
)
def test_any_scene_name_stays_inside(name, description, server):
    """Any scene name (slashes, dots, NUL, control characters): one folder in results/."""
    text = TINY.replace(
        'name = "tiny"', f"name = {toml_string(name)}\ndescription = {toml_string(description)}"
    )
    outcome = server.run(["run", "scene.toml", "-q", "--steps", "1"], setup=scene(text))
    assert_promise(outcome, {0})
    made = list((outcome.root / "work" / "results").iterdir())
    assert len(made) == 1 and (made[0] / "summary.json").is_file(), made


def toml_string(text: str) -> str:
    """A TOML basic string: quotes, backslashes and control characters escaped."""
    escaped = (
        "\\" + ch if ch in '"\\' else f"\\u{ord(ch):04x}" if ord(ch) < 32 or ord(ch) == 127 else ch
        for ch in text
    )
    return '"' + "".join(escaped) + '"'


def test_cases_are_bounded(server):
    """The bounds themselves: a case past its time is killed, past its memory gets none."""
    slow = server.run(
        ["run", "hair", "-q", "-o", "out", "--steps", "100000", "--every", "1000"], timeout=1.0
    )
    assert slow.timed_out and slow.code == -signal.SIGKILL and slow.seconds >= 1.0
    hungry = server.run(
        ["run", "scene.toml", "-q", "-o", "out", "--steps", "1"],
        setup=scene(TINY.replace("steps = 4", "steps = 4\ngrid = [4001, 201]")),
        memory=MEMORY // 4,
        env={"DDBSC_MAX_MEMORY_GB": "inf"},
    )
    assert hungry.code == 1 and "out of memory" in hungry.err, hungry.describe()
    assert hungry.maxrss_mb < MEMORY / 4 / 2**20
    assert_promise(hungry)  # a MemoryError is one line too


def test_sigterm_and_sigint_in_a_case(server):
    """SIGTERM ends like Ctrl-C with 143, SIGINT with 130; both keep a true summary."""
    argv = ["run", "hair", "-q", "-o", "out", "--steps", "20000", "--every", "100"]
    for signum, code in ((signal.SIGTERM, 143), (signal.SIGINT, 130)):
        # once the second frame is written, the first is in the collections
        outcome = server.run(argv, signal_when=("out/frame_0001_region.vtu", signum))
        assert_promise(outcome, {code})
        summary = json.loads((outcome.root / "work" / "out" / "summary.json").read_text())
        assert summary["status"] == "interrupted", summary["status"]
        assert summary["message"].startswith("terminated" if code == 143 else "interrupted")
        assert summary["frames"]["count"] >= 1


def test_corpus_files_are_left_alone(server, run_folder):
    """A run into a folder keeps everything in it that ddbsc did not write."""

    def setup(work):
        out = copy_run(run_folder, work / "out")
        for name in (".notes.txt.swp", ".x.tmp", "frame_notes_region.vtu", "notes.txt"):
            (out / name).write_text("mine")
        (out / ".region.pvd.abcd1234.tmp").write_text("left by a killed run")

    outcome = server.run(["run", "experiment-1", "-q", "-o", "out", "--steps", "1"], setup=setup)
    assert_promise(outcome, {0})
    files = tree(outcome.root / "work" / "out")
    for name in (".notes.txt.swp", ".x.tmp", "frame_notes_region.vtu", "notes.txt"):
        assert files[name] == b"mine"
    assert ".region.pvd.abcd1234.tmp" not in files
    assert "frame_0004_region.vtu" not in files  # the earlier run's frames beyond this one's


def test_every_builtin_scene_is_within_the_limits():
    from ddbsc.scenes import builtin_scenes, load_scene

    for name in builtin_scenes():
        load_scene(name)


def test_the_corpus_pays_no_start_up(server):
    """The harness costs what the command costs: a case runs in a fork of the warmed server,
    and imports neither the engine nor its libraries again."""
    outcome = server.run(["run", "experiment-1", "-q", "-o", "out", "--steps", "1"])
    assert_promise(outcome, {0})
    heavy = {"ddbsc", "numpy", "scipy", "numba", "llvmlite", "meshio"}
    assert not heavy & set(outcome.imported), outcome.imported
    assert np.isfinite(outcome.seconds)
